"""Files written whole or not at all: write beside the target, then rename over it.

A reader (or a run killed mid-write) sees the old file or the whole new one, never a part: POSIX
``rename`` replaces a name atomically on one filesystem, so the temporary file is made in the
target's own folder. Every writer of a finished product (trajectory side files, figures, pages,
analysis caches, movies) goes through here.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Iterator

__all__ = ["replaced_atomically", "write_text_atomically"]


@contextlib.contextmanager
def replaced_atomically(target: str | os.PathLike, durable: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``target`` to write; on a clean exit rename it over ``target``,
    on an exception remove it and re-raise.

    Parameters
    ----------
    target : path
        The file to replace. The temporary file is ``<name>.tmp<suffix>`` (it keeps the suffix:
        writers such as meshio and imageio choose the format by it).
    durable : bool
        fsync the written file before the rename (checkpoints: the rename must never expose a file
        whose data is still only in the page cache).

    Yields
    ------
    Path
        The temporary path to write to.
    """
    target = Path(target)
    tmp = target.with_name(target.name + ".tmp" + target.suffix)
    try:
        yield tmp
        if durable:
            with open(tmp, "rb+") as handle:
                os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomically(target: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``target`` whole or not at all (`replaced_atomically`); returns the path."""
    with replaced_atomically(target) as tmp:
        tmp.write_text(text)
    return Path(target)
