"""The one jit wrapper used by every kernel.

Fast-math is curated rather than blanket: ``reassoc``/``contract``/``arcp``/``nsz``/``afn``
let LLVM vectorise the pair sums, while ``nnan`` and ``ninf`` are deliberately *left out* so
that ``math.isfinite`` / NaN checks in the integrator and solver keep working (with full
``fastmath=True`` LLVM may fold them to constants).
"""
from __future__ import annotations

import numba

FASTMATH_FLAGS = frozenset({"reassoc", "contract", "arcp", "nsz", "afn"})


def jit(*args, parallel: bool = False, inline: str = "never", **kwargs):
    """``numba.njit`` with the project's flags: cached, curated fastmath, no NaN assumptions."""
    options = dict(cache=True, fastmath=set(FASTMATH_FLAGS), parallel=parallel, inline=inline, error_model="numpy")
    options.update(kwargs)
    if args and callable(args[0]):
        return numba.njit(**options)(args[0])
    return numba.njit(*args, **options)


prange = numba.prange
