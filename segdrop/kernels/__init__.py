"""Pure Numba kernels over arrays and floats: no I/O, no objects, no segdrop imports outside `segdrop.kernels`."""
