"""Stokesian dynamics (`case.hydrodynamics: stokesian`): the near field as a layer over the far field.

`layer.StokesianPairSum` has the far-field pair sum's interface, so every integrator runs on it; the
resistance problem is solved densely (`solver`) or matrix-free (`iterative`), with the lubrication
correction table of `tables` (built from the exact two-sphere functions of `series`) and, optionally,
the stresslets of `fts`. `BLAS_THREADS` is the one setting a scheduler needs to know.
"""
from .blas import BLAS_THREADS

__all__ = ["BLAS_THREADS"]
