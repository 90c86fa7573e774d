"""Pure Numba kernels over arrays and floats: no I/O, no objects, no segdrop imports but `_jit`."""

from ._jit import ensure_cached as _ensure_cached

_ensure_cached()
