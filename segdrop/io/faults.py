"""Chosen crash points, for the fault-injection tests and `segdrop stress --chaos`.

``SEGDROP_FAULT=<point>:<n>`` makes the process SIGKILL itself the n-th time it reaches ``<point>`` — what an
out-of-memory kill, a preemption without grace or a node failure does, at an instant chosen instead of timed,
so that a test of "a kill there loses nothing" is deterministic. ``SEGDROP_FAULT=<point>:<n>:<file>`` kills
once across processes (a Dask worker and the one its job moves to): the first to get there creates
``<file>`` and dies; while ``<file>`` exists nobody else does. The points: ``journal-append`` (half a frame
record written), ``checkpoint-rename`` (the new checkpoint written, not yet renamed over the old),
``checkpoint-done``, ``consolidate`` (the final NetCDF half written), ``finalize-rename`` (the trajectory in
place, the journal not yet removed). Unset (always, outside tests), a point costs one string comparison.
"""
from __future__ import annotations

import os
import signal
from typing import Callable

__all__ = ["FAULT_ENV", "fault_point"]

FAULT_ENV = "SEGDROP_FAULT"
_counts: dict[str, int] = {}


def fault_point(name: str, before: Callable[[], None] | None = None) -> None:
    """SIGKILL this process here if ``SEGDROP_FAULT`` names this point and this is its n-th visit; ``before``
    runs first (e.g. a flush, so that what the kill leaves on disk is what a kill mid-write would)."""
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return
    point, _, rest = spec.partition(":")
    if point != name:
        return
    count, _, once = rest.partition(":")
    _counts[name] = _counts.get(name, 0) + 1
    if _counts[name] != int(count or 1):
        return
    if once:
        try:
            os.close(os.open(once, os.O_CREAT | os.O_EXCL | os.O_WRONLY))  # atomic: one process wins
        except FileExistsError:
            return
    if before is not None:
        before()
    os.kill(os.getpid(), signal.SIGKILL)
