"""The special functions of the Oseen fields, per precision and exponent range: (e^{−y}, 1 − e^{−y})
and the Oseen tensor's m(X) = −(1 − (1 + X)e^{−X})/X² — branch-free, vectorisable, no division.

Why not ``math.exp``: it does not vectorise with the PyPI llvmlite (no SVML), and 1 − e^{−y} must
keep its *relative* accuracy for tiny y (S = 0 gives exactly zero field, small Re loses nothing).

How (SHORT, MEDIUM). Take z = y/2^q, evaluate p(z) = (1 − e^{−z})/z by its Taylor series
Σ_n (−z)^n/(n + 1)! by Estrin's scheme, set w = e^{−z} = 1 − z p(z), then square w q times. The
complement comes from the telescoping product 1 − w^{2^q} = (1 − w) Π_{k<q} (1 + w^{2^k}) with
1 − w = z p(z), so it keeps full relative accuracy for tiny y and needs no division.
How (FULL). A range reduction by powers of two instead of squarings: y = k ln2 + u, |u| ≤ ln2/2,
e^{−y} = 2^{−k} e^{−u} with 2^{−k} put into the float's exponent bits by a bit cast
(`_float64_full_exponential`, `_float32_full_exponential`).

Exponent ranges. How far an evaluation's exponents reach decides how much of that work it needs:
every pair's y = (S + r̂·s) r_eval/2ν is at most S_max max(D, a_max)/ν (D the diagonal of the
particles' bounding box), bounded once per evaluation by `exp_range_for`. A compact droplet's
evaluations stay below 0.125 (the 10^5 droplet: 0.017), the thesis case's near 1, where the full
form wastes most of its work (the 33 flops of the exponential were 60% of an Oseen pair):

=========  ===========  ===============================  ===============================
range      y            float64                          float32
=========  ===========  ===============================  ===============================
SHORT      ≤ 1/8        series to degree 10, q = 0       degree 5 (< 8e-10), q = 0
MEDIUM     ≤ 1          degree 10 at y/8, q = 3          degree 5 at y/8, q = 3 (8 × 3e-8)
FULL       any          y clamped to 40, 2^{−k} e^{−u};  y clamped to 40, 2^{−k} e^{−u};
                        (1 − e^{−u})/u to degree 12,     e^{−u} to degree 7, 1 − e^{−y}
                        1 − e^{−y} = u·that at k = 0     by MEDIUM up to y = 1
=========  ===========  ===============================  ===============================

Truncation: degree 10 leaves < z^11/12! < 1.5e-18 at z ≤ 1/8; degree 12 < 1.2e-17 at |u| ≤ ln2/2. In
float32 seven squarings would grow the rounding of e^{−y/128} 128-fold (to 4e-6), so the float32 full
range reduces y by powers of two instead (`_float32_full_exponential`: ≤ 1.7e-7 relative; it was the
float64 form rounded, which ran in 4-lane halves inside the 8-lane float32 loops: the float32 treecode
at 10^5 particles, ν* = 1.44, is 1.33–1.47× faster without it, 2-core Zen 3). Clamping at 40 is
harmless: e^{−40} = 4e-18 is below every term's precision. A y slightly beyond its range (rounding in
the caller's bound) loses nothing measurable: the series' truncation grows as y^11 (SHORT, MEDIUM).

m(X) (the particle-convected field): −m(X) = Σ_{n≥0} (−X)^n (n + 1)/(n + 2)! (Estrin) — degree 9
in SHORT (truncation < X^10 11/12! < 2e-17 for X ≤ 1/8), degree 18 in MEDIUM (= SERIES_LIMIT, < 1e-17
below X = 1); FULL computes both the series and the direct form (X e^{−X} − (1 − e^{−X}))/X² and
selects by X < SERIES_LIMIT, branch-free.

Each function is made by a factory (`exponential(precision, exp_range)`, `oseen_m(...)`) that
returns an inlined closure with its coefficients and constants frozen in the precision's type.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from numba import types
from numba.extending import intrinsic

from ._jit import specialise

EXP_SHORT = 0  # y ≤ EXP_SHORT_MAX
EXP_MEDIUM = 1  # y ≤ EXP_MEDIUM_MAX
EXP_FULL = 2  # any y
EXP_RANGES = (EXP_SHORT, EXP_MEDIUM, EXP_FULL)
EXP_RANGE_NAMES = {EXP_SHORT: "short", EXP_MEDIUM: "medium", EXP_FULL: "full"}
EXP_SHORT_MAX = 0.125
EXP_MEDIUM_MAX = 8.0 * EXP_SHORT_MAX
EXP_ARG_MAX = 40.0  # exp(−40) = 4e-18: beyond this E is below double precision of every term
SERIES_LIMIT = 1.0  # below this X, m(X) from its Taylor series

PRECISIONS = ("float64", "float32")
_SERIES_DEGREE = {"float64": 10, "float32": 5}  # (1 − e^{−z})/z in the SHORT and MEDIUM ranges


def exp_range_for(bound: float) -> int:
    """The cheapest exponential range (EXP_SHORT, EXP_MEDIUM, EXP_FULL) that covers exponents up to
    ``bound`` (e.g. S_max max(D, a_max)/ν for an Oseen evaluation)."""
    if bound <= EXP_SHORT_MAX:
        return EXP_SHORT
    if bound <= EXP_MEDIUM_MAX:
        return EXP_MEDIUM
    return EXP_FULL


@functools.cache
def _estrin(coefficients: tuple, key: tuple):
    """p(u) = Σ_n c_n u^n, ``coefficients`` lowest first, by Estrin's scheme: the lower and upper halves
    (at the largest power of two below the length) evaluated independently and joined by one
    multiply-add with u^half, recursively — a dependency chain of ⌈log2(n)⌉ multiply-adds instead of
    Horner's n − 1. Why: the pair loops are latency-bound on a CPU whose reorder window holds about one
    iteration of the Oseen loop (Zen 3, AVX2: docs/performance.md), and the series was its longest chain
    (Horner → Estrin, same machine: the slip Oseen sum +15%, the particle-convected one +27%).
    A tree of inlined closures of (u, u², u⁴, u⁸, u¹⁶), not a loop over the coefficients: LLVM does not
    unroll a tuple loop of 19 steps, and the pair loop around it then stops vectorising (measured 8x
    slower for the degree-18 series of m(X)). The powers are made once by the caller, unused ones
    removed by LLVM."""
    n = len(coefficients)
    tag = ("estrin",) + key + (coefficients,)
    if n == 1:
        top = coefficients[0]

        @specialise(tag, inline="always")
        def constant(u, u2, u4, u8, u16):
            return top

        return constant
    if n == 2:
        c0, c1 = coefficients

        @specialise(tag, inline="always")
        def linear(u, u2, u4, u8, u16):
            return c1 * u + c0

        return linear
    half = 1 << ((n - 1).bit_length() - 1)  # the largest power of two below n
    if half > 16:
        raise ValueError("Estrin's scheme here stops at degree 31")
    low = _estrin(coefficients[:half], key)
    high = _estrin(coefficients[half:], key)

    @specialise(tag, inline="always")
    def split(u, u2, u4, u8, u16):
        if half == 2:
            power = u2
        elif half == 4:
            power = u4
        elif half == 8:
            power = u8
        else:
            power = u16
        return high(u, u2, u4, u8, u16) * power + low(u, u2, u4, u8, u16)

    return split


@functools.cache
def _alternating_series(coefficients: tuple, key: tuple):
    """p(z) = Σ_n c_n (−z)^n (`_estrin` at u = −z)."""
    poly = _estrin(coefficients, key)

    @specialise(("alternating",) + key + (len(coefficients),), inline="always")
    def series(z):
        u = -z
        u2 = u * u
        u4 = u2 * u2
        u8 = u4 * u4
        return poly(u, u2, u4, u8, u8 * u8)

    return series


_BITS_OF = {types.float32: types.int32, types.float64: types.int64}  # a float type → the integer of its width
_FLOAT_OF = {bits: real for real, bits in _BITS_OF.items()}


def _bitcast(targets: dict):
    """An intrinsic ``f(x)`` that reinterprets x's bits as ``targets[type of x]`` (a type of the same width):
    an LLVM bitcast, free, and it vectorises — what `.view` would be, which Numba's scalar code lacks."""

    @intrinsic
    def reinterpret(typingctx, x):
        if x not in targets:
            return None
        target = targets[x]

        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], context.get_value_type(target))

        return target(x), codegen

    return reinterpret


_float_bits = _bitcast(_BITS_OF)  # float32 → int32, float64 → int64: the same bits
_bits_float = _bitcast(_FLOAT_OF)  # int32 → float32, int64 → float64


# e^{−u} for |u| ≤ ln2/2 by its Taylor series to degree 7 (truncation < 0.347^8/8! = 5e-9)
_EXP2_DEGREE = 7
FLOAT32_SCALED_FROM = EXP_MEDIUM_MAX  # the float32 full range's 1 − e^{−y} is 1 − e^{−y} from here; below, the MEDIUM form's


@functools.cache
def _float32_full_exponential():
    """Inlined ``f(y) -> (e^{−y}, 1 − e^{−y})`` in float32 for any y ≥ 0, all in float32 lanes.

    e^{−y} by a range reduction by powers of two: y = k ln2 + u with k = round(y/ln2), |u| ≤ ln2/2,
    e^{−u} by its series, and 2^{−k} put into the exponent bits (k ≤ 58, y clamped at 40): measured
    ≤ 1.7e-7 relative at every y. 1 − e^{−y}: beyond y = 1 as 1 − e^{−y} ≥ 0.63 (no cancellation to
    speak of); up to 1 by the MEDIUM form, whose complement keeps relative accuracy at tiny y (≤ 3.5e-7).
    u = y − k ln2 by one fused multiply-add, so its error is u's own rounding (k ln2 ≈ 40 rounded alone
    would cost 2e-6); ln2 in float32 is off by 1.9e-9, at most 1.1e-7 in u at k = 58.
    Branch-free: both forms are computed and one selected, so the pair loops stay vectorised.
    Why not the float64 form rounded (as before): in a loop of 8 float32 lanes the double
    exponential's series and seven squarings ran in 4-lane halves with conversions around them."""
    medium = exponential("float32", EXP_MEDIUM)
    dtype = np.float32
    series = _alternating_series(tuple(dtype(1.0 / math.factorial(n)) for n in range(_EXP2_DEGREE + 1)),
                                 ("exp2", "float32"))
    zero = dtype(0.0)
    one = dtype(1.0)
    lower = dtype(FLOAT32_SCALED_FROM)
    clamp = dtype(EXP_ARG_MAX)
    inv_ln2 = dtype(1.0 / math.log(2.0))
    ln2 = dtype(math.log(2.0))
    half = dtype(0.5)

    @specialise(("exponential", "float32", EXP_FULL), inline="always")
    def exp_neg_and_one_minus(y):
        _, one_minus_small = medium(min(y, lower))
        z = min(max(y, zero), clamp)
        k = np.floor(z * inv_ln2 + half)
        u = z - k * ln2
        shift = np.int32(np.int32(k) << np.int32(23))  # Numba widens int32 arithmetic; LLVM folds the casts
        e = _bits_float(np.int32(_float_bits(series(u)) - shift))
        return e, (one - e if y > lower else one_minus_small)

    return exp_neg_and_one_minus


_RATIO_DEGREE_FLOAT64 = 12  # (1 − e^{−u})/u for |u| ≤ ln2/2: truncation < 0.347^13/14! = 1.2e-17


@functools.cache
def _float64_full_exponential():
    """Inlined ``f(y) -> (e^{−y}, 1 − e^{−y})`` in float64 for any y ≥ 0 (clamped at 40) by one series.

    y = k ln2 + u, k = round(y/ln2), |u| ≤ ln2/2 (u by fused multiply-adds with ln2 split in two);
    q(u) = (1 − e^{−u})/u by its Taylor series (Estrin); e^{−u} = 1 − u q(u), and e^{−y} = 2^{−k} e^{−u}
    with 2^{−k} put into the exponent bits (k ≤ 58: k to int32, widened, shifted by 52 — AVX2 has no
    packed double → int64 conversion). 1 − e^{−y} = u q(u) where k = 0 (y < ln2/2: relative accuracy at
    tiny y), else 1 − e^{−y} ≥ 0.29 (≤ 2 bits lost). Why: the seven squarings of the form it replaces were
    a chain of 7 dependent multiplies after the series, plus 7 for the complement's product."""
    dtype = np.float64
    series = _alternating_series(tuple(dtype(1.0 / math.factorial(n + 1)) for n in range(_RATIO_DEGREE_FLOAT64 + 1)),
                                 ("exp_ratio", "float64"))
    zero = dtype(0.0)
    one = dtype(1.0)
    half = dtype(0.5)
    clamp = dtype(EXP_ARG_MAX)
    inv_ln2 = dtype(1.0 / math.log(2.0))
    ln2_hi = dtype(float.fromhex("0x1.62e42fee00000p-1"))  # 32 significant bits: k ln2_hi is exact for k < 2^21
    ln2_lo = dtype(math.log(2.0) - float.fromhex("0x1.62e42fee00000p-1"))

    @specialise(("exponential", "float64", EXP_FULL), inline="always")
    def exp_neg_and_one_minus(y):
        z = min(max(y, zero), clamp)
        k = np.floor(z * inv_ln2 + half)
        u = (z - k * ln2_hi) - k * ln2_lo
        one_minus_u = u * series(u)  # 1 − e^{−u}
        shift = np.int64(np.int32(k)) << np.int64(52)
        e = _bits_float(_float_bits(one - one_minus_u) - shift)
        return e, (one_minus_u if k == zero else one - e)

    return exp_neg_and_one_minus


@functools.cache
def exponential(precision: str, exp_range: int):
    """Inlined ``f(y) -> (e^{−y}, 1 − e^{−y})`` for 0 ≤ y within ``exp_range``, in ``precision``
    (module docstring: series degree and squarings per range)."""
    if exp_range == EXP_FULL:
        return _float32_full_exponential() if precision == "float32" else _float64_full_exponential()
    dtype = np.dtype(precision).type
    squarings = {EXP_SHORT: 0, EXP_MEDIUM: 3}[exp_range]
    ratio = _alternating_series(tuple(dtype(1.0 / math.factorial(n + 1)) for n in range(_SERIES_DEGREE[precision] + 1)),
                                ("exp", precision, exp_range))
    zero = dtype(0.0)
    one = dtype(1.0)
    scale = dtype(1.0 / 2**squarings)

    @specialise(("exponential", precision, exp_range), inline="always")
    def exp_neg_and_one_minus(y):
        if squarings == 0:
            z = max(y, zero)
            one_minus = z * ratio(z)
            return one - one_minus, one_minus
        z = max(y, zero) * scale
        one_minus_w = z * ratio(z)
        w = one - one_minus_w
        product = one + w
        w = w * w
        for _ in range(squarings - 1):
            product *= one + w
            w = w * w
        return w, one_minus_w * product

    return exp_neg_and_one_minus


@functools.cache
def oseen_m(precision: str, exp_range: int):
    """Inlined ``m(X, e, one_minus_e)``: m(X) = −(1 − (1 + X) e^{−X})/X² for 0 ≤ X within
    ``exp_range``, given e = e^{−X} and 1 − e (module docstring)."""
    dtype = np.dtype(precision).type
    degree = 9 if exp_range == EXP_SHORT else 18
    series = _alternating_series(tuple(dtype((n + 1) / math.factorial(n + 2)) for n in range(degree + 1)),
                                 ("m", precision, exp_range))
    limit = dtype(SERIES_LIMIT)
    direct = exp_range == EXP_FULL

    @specialise(("oseen_m", precision, exp_range), inline="always")
    def m_of(x, e, one_minus_e):
        p = series(x)
        if not direct:
            return -p
        xs = max(x, limit)
        value = (xs * e - one_minus_e) / (xs * xs)
        return -p if x < limit else value

    return m_of
