"""The one jit wrapper used by every kernel.

Fast-math is curated rather than blanket: ``reassoc``/``contract``/``arcp``/``nsz``/``afn``
let LLVM vectorise the pair sums, while ``nnan`` and ``ninf`` are deliberately *left out* so
that ``math.isfinite`` / NaN checks in the integrator and solver keep working (with full
``fastmath=True`` LLVM may fold them to constants).
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import os
from pathlib import Path

VECTOR_WIDTH_ENV = "SEGDROP_VECTOR_WIDTH"


def _prefer_full_vector_width() -> None:
    """Let LLVM use 512-bit vectors on a CPU with AVX-512.

    Why: LLVM tunes Intel cores with AVX-512 (Skylake-SP … Sapphire Rapids) to *prefer 256-bit*
    vectors, so the pair loops ran on 4 doubles per instruction (ymm) on the 2-core Xeon (LLVM
    names it rocketlake); without that preference they run on 8 (zmm). Measured on that Xeon: the
    full-range Oseen sum (the treecode benchmark's exact check) 1.25–1.3x faster, Stokes no faster
    (docs/performance.md). Only a feature string Numba reads
    at start-up changes (NUMBA_CPU_FEATURES = the host's features + "-prefer-256-bit"); a CPU without
    AVX-512, a NUMBA_CPU_FEATURES / NUMBA_CPU_NAME already set by the user, or
    SEGDROP_VECTOR_WIDTH=256 leave Numba's choice alone. Results stay bitwise reproducible on one
    machine (compiled and cached code are the same, see `specialise`); the cache keys on
    the feature string, so code for either width is never mixed. (A process that compiled Numba
    code of its own before importing segdrop keeps Numba's default width; its kernels then differ
    in the last bits from those of processes that imported segdrop first.)
    """
    if os.environ.get(VECTOR_WIDTH_ENV, "") == "256":
        return
    if "NUMBA_CPU_FEATURES" in os.environ or "NUMBA_CPU_NAME" in os.environ:
        return
    features = _host_features()
    if "+avx512f" in features.split(","):
        os.environ["NUMBA_CPU_FEATURES"] = features + ",-prefer-256-bit"


def _host_features() -> str:
    """LLVM's feature string of this CPU ("+avx2,+fma,..."), or "" where llvmlite cannot tell."""
    try:
        import llvmlite.binding as llvm

        return llvm.get_host_cpu_features().flatten()
    except Exception:
        return ""


_prefer_full_vector_width()

LOOP_FISSION_ENV = "SEGDROP_LOOP_FISSION"


def _loop_fission() -> bool:
    """Whether the Oseen fields' direct sums run as staged loops (`kernels.loops.staged_pair_loop`).

    Default: on a CPU without AVX-512 (measured on Zen 3, AVX2: the slip Oseen sum +28%, the
    particle-convected one +20%, docs/performance.md); off with AVX-512, where the fused loop carries
    16 pairs an iteration in 32 registers and reached 61% of the bound on Zen 4 — not measured staged
    there. SEGDROP_LOOP_FISSION=1 or 0 forces it (to measure it on another CPU). The choice is part of
    `kernel_source_digest`, so cached code of either kind is never loaded for the other."""
    forced = os.environ.get(LOOP_FISSION_ENV, "")
    if forced in ("0", "1"):
        return forced == "1"
    features = os.environ.get("NUMBA_CPU_FEATURES", "") or _host_features()
    return bool(features) and "+avx512f" not in features.split(",")


LOOP_FISSION = _loop_fission()

import numba  # noqa: E402  (after the feature string is set: Numba reads it on import)
from numba.core.caching import FunctionCache  # noqa: E402

if os.environ.get("NUMBA_CPU_FEATURES") and numba.config.CPU_FEATURES is None:
    # Numba was imported before segdrop: its config missed the variable; it has compiled nothing for
    # segdrop yet, and its code generator reads config.CPU_FEATURES when it first compiles.
    numba.config.CPU_FEATURES = os.environ["NUMBA_CPU_FEATURES"]

FASTMATH_FLAGS = frozenset({"reassoc", "contract", "arcp", "nsz", "afn"})


def jit(*args, parallel: bool = False, inline: str = "never", **kwargs):
    """``numba.njit`` with the project's flags: cached, curated fastmath, no NaN assumptions."""
    options = dict(cache=True, fastmath=set(FASTMATH_FLAGS), parallel=parallel, inline=inline, error_model="numpy")
    options.update(kwargs)
    if args and callable(args[0]):
        return numba.njit(**options)(args[0])
    return numba.njit(*args, **options)


prange = numba.prange


@contextlib.contextmanager
def numba_threads(count: int):
    """Numba's parallel regions on ``count`` threads (clamped to 1 … NUMBA_NUM_THREADS) inside the
    block, the previous count restored after it, whatever happens inside."""
    previous = numba.get_num_threads()
    numba.set_num_threads(max(1, min(count, numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(previous)


# ----------------------------------------------------------------------------------------------
# kernel factories: one source, one compiled specialisation per (precision, field, range, ...)


@functools.cache
def kernel_source_digest() -> str:
    """SHA-256 (16 hex) of every kernel source file and of the loop-fission choice (`LOOP_FISSION`):
    part of each factory kernel's cache key, so that a change in any kernel module (the inlined helpers
    a specialisation calls live in several files) recompiles every specialisation instead of loading
    stale machine code."""
    kernels = Path(__file__).resolve().parent
    digest = hashlib.sha256(f"loop_fission={LOOP_FISSION}".encode())
    for path in sorted(kernels.rglob("*.py")):
        digest.update(path.relative_to(kernels).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


class _KeyedFunctionCache(FunctionCache):
    """Numba's on-disk cache for a factory-made closure, indexed by the factory's key.

    Numba keys a closure's cache entry on the pickled contents of its cells; a cell holding another
    jitted function pickles differently in every process (measured: a new key each run), so the
    cached machine code was never found again. Here the cells are replaced in the key by the
    factory's ``key`` (its name and arguments, e.g. ``("near_pair_loop", "float32", "oseen_slip",
    "short")``) and the digest of the kernel sources."""

    def __init__(self, py_func, key: tuple):
        self._segdrop_key = repr(key)
        super().__init__(py_func)

    def _index_key(self, sig, codegen):
        code = hashlib.sha256(self._py_func.__code__.co_code).hexdigest()
        key = hashlib.sha256(f"{self._segdrop_key} {kernel_source_digest()}".encode()).hexdigest()
        return (sig, codegen.magic_tuple(), (code, key))


def specialise(key: tuple, *, parallel: bool = False, inline: str = "never", **kwargs):
    """Decorator for a kernel that a factory makes: `jit` with the project's flags, its captured
    values (precision constants, other specialisations) frozen as compile-time constants by Numba,
    and its on-disk cache keyed by ``key`` (`_KeyedFunctionCache`). Factories are memoised
    (functools.cache), so each specialisation is built once per process, and only when first asked
    for: a scene compiles the kernels it reaches and no others."""

    def decorate(func):
        if inline == "always":  # LLVM inlines it (Numba's IR-level inlining costs ~10x the compile time)
            dispatcher = jit(func, parallel=parallel, forceinline=True, **kwargs)
        else:
            dispatcher = jit(func, parallel=parallel, inline=inline, **kwargs)
        dispatcher._cache = _KeyedFunctionCache(dispatcher.py_func, key)
        dispatcher.segdrop_key = key
        return dispatcher

    return decorate
