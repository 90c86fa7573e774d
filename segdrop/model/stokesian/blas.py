"""The BLAS thread count of every Stokesian factorisation (`solver`): fixed, so that the same config
and seed give the same bits on any machine (LAPACK's blocked Cholesky rounds differently with the
thread count). A job scheduler needs it to know how many Stokesian jobs fit on the cores
(`run.runner.worker_cap`); ``SEGDROP_BLAS_THREADS`` changes it (and the last bits)."""
from __future__ import annotations

import os

__all__ = ["BLAS_THREADS"]

BLAS_THREADS = int(os.environ.get("SEGDROP_BLAS_THREADS", "2"))
