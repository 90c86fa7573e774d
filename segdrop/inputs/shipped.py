"""The sweep files that ship with segdrop: the quickstart, the thesis's sweeps, the large droplets, and the
inputs of the studies (the thesis's experiments, Pignatel et al.'s clouds, the dense droplet).

In a source checkout they are the repository's ``configs/``; an installed wheel carries the same files
inside the package (``segdrop/configs``, pyproject's package-dir mapping), so `segdrop experiments` and
`segdrop configs` work from a wheel alone.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from ..errors import SegdropError

__all__ = ["configs_dir", "copy_configs", "shipped_config"]

_PACKAGE = Path(__file__).resolve().parents[1]


def configs_dir() -> Path:
    """The folder of the shipped sweep files.

    Returns
    -------
    Path
        ``segdrop/configs`` inside an installed wheel, else the source tree's ``configs/`` beside the package.

    Raises
    ------
    SegdropError
        Neither is there (a broken install).
    """
    for candidate, marker in ((_PACKAGE / "configs", None), (_PACKAGE.parent / "configs", _PACKAGE.parent / "pyproject.toml")):
        if (candidate / "quickstart.yaml").is_file() and (marker is None or marker.is_file()):
            return candidate
    raise SegdropError(f"configs: no shipped sweep files found in {_PACKAGE / 'configs'} or {_PACKAGE.parent / 'configs'} "
                       "(reinstall segdrop)")


def shipped_config(relative: str) -> Path:
    """One shipped sweep file, e.g. ``"experiments/faletra_set1.yaml"``."""
    path = configs_dir() / relative
    if not path.is_file():
        raise SegdropError(f"configs: {relative} is not one of the shipped sweep files")
    return path


def copy_configs(destination: Path, overwrite: bool = False) -> list[Path]:
    """Copy every shipped sweep file into ``destination`` (made if missing), keeping the sub-folders.

    Parameters
    ----------
    destination : Path
    overwrite : bool
        Replace files that exist there; without it an existing file is an error and nothing is copied.

    Returns
    -------
    list of Path
        The files written.
    """
    source = configs_dir()
    files = sorted(p for p in source.rglob("*.yaml"))
    destination = Path(destination)
    if not overwrite:
        clashes = [destination / p.relative_to(source) for p in files if (destination / p.relative_to(source)).exists()]
        if clashes:
            raise SegdropError(f"destination: {clashes[0]} exists (and {len(clashes) - 1} more); pass --force to "
                               "overwrite")
    written = []
    for path in files:
        target = destination / path.relative_to(source)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
        written.append(target)
    return written
