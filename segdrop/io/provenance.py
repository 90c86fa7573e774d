"""What produced a result: the source commit, the versions that can change its bits, the CPU.

Every trajectory records `software_versions` and `git_commit`; benchmark tables and reports name the
machine by `machine_description`. The CPU is read from ``/proc/cpuinfo`` here and nowhere else.
"""
from __future__ import annotations

import functools
import os
import platform
import subprocess
import sys
from pathlib import Path

from .._version import __version__

__all__ = ["cpu_info", "git_commit", "machine_description", "software_versions"]

# the folder that holds the package: a git work tree in a source checkout
_SOURCE_TREE = Path(__file__).resolve().parents[2]


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """The git commit of the segdrop source tree (``+dirty`` when modified), or ``unknown``."""
    try:
        sha = subprocess.run(["git", "-C", str(_SOURCE_TREE), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(_SOURCE_TREE), "status", "--porcelain", "--untracked-files=no", "--",
                                "segdrop"], capture_output=True, text=True, timeout=10).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


@functools.lru_cache(maxsize=1)
def cpu_info() -> dict:
    """This machine's CPU.

    Returns
    -------
    dict
        ``machine`` (e.g. x86_64), ``cores`` (logical CPUs), ``model`` (the CPU's name, as the
        trajectories record it), and where ``/proc/cpuinfo`` tells: ``mhz`` (the first core's clock)
        and ``flags`` (which of avx2, fma, avx512f it has: they set the arithmetic limit).
    """
    info = {"machine": platform.machine(), "cores": os.cpu_count(), "model": platform.processor() or platform.machine()}
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return info
    model_seen = False
    for line in text.splitlines():
        if line.startswith("model name") and not model_seen:
            info["model"] = line.split(":", 1)[1].strip()
            model_seen = True
        if line.startswith("cpu MHz") and "mhz" not in info:
            info["mhz"] = float(line.split(":", 1)[1])
        if line.startswith("flags") and "flags" not in info:
            info["flags"] = sorted(set(line.split(":", 1)[1].split()) & {"avx2", "fma", "avx512f"})
    return info


def machine_description() -> str:
    """CPU model and core count, for benchmark tables and reports ("AMD EPYC 7B13, 2 cores")."""
    info = cpu_info()
    return f"{info['model']}, {info['cores']} cores"


@functools.lru_cache(maxsize=1)
def software_versions() -> dict[str, str]:
    """Versions of everything that can change the bits of a result, and the CPU model (the fast-math
    kernels vectorise differently per instruction set)."""
    import llvmlite
    import netCDF4
    import numba
    import numpy

    return {"version_python": platform.python_version(), "version_numpy": numpy.__version__,
            "version_numba": numba.__version__, "version_llvmlite": llvmlite.__version__,
            "version_netcdf4": netCDF4.__version__, "version_segdrop": __version__,
            "cpu_model": cpu_info()["model"],
            "python_implementation": f"{platform.python_implementation()} {sys.version.split()[0]}"}
