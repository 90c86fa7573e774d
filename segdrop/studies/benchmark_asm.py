"""What LLVM emits for the pair loops, and what the divider costs — the per-pair instruction budget
behind `segdrop bench kernel`'s percentages (`segdrop bench asm`). Prints numbers, asserts nothing.

* `inner_loop_mix`: the direct sum's loop (two targets per pass over the sources, `kernels.loops`;
  staged in three loops for the Oseen fields where loop fission is on)
  compiled serially for this CPU — or for another, with NUMBA_CPU_NAME / NUMBA_CPU_FEATURES set in
  the environment (compiled, never run, so any x86 target can be inspected on any machine) — and the
  instruction mix of its innermost vectorised loop: vector width, multiply/FMA count (the FMA pipes'
  work), square roots and divisions (the divider's), loads and stores (register spills among them),
  per pair.
* `divider_cycles`: cycles per element of a vectorised 1/√x loop, this machine's divider throughput
  (the floor of any kernel that takes one square root and one division per pair).
"""
from __future__ import annotations

import collections
import math
import re
import time

import numpy as np

FIELDS = {"stokes": "STOKES", "oseen": "OSEEN_SLIP", "particle": "OSEEN_PARTICLE"}
RANGES = {"short": "EXP_SHORT", "medium": "EXP_MEDIUM", "full": "EXP_FULL"}


def _serial_loop_asm(kernel: str, exp_range: str, precision: str) -> str:
    import numba

    from ..kernels import fields, special
    from ..kernels._jit import jit
    from ..kernels.direct import _target
    from ..kernels.loops import VELOCITY, blocked_near_sum

    loop = blocked_near_sum(getattr(fields, FIELDS[kernel]), precision, getattr(special, RANGES[exp_range]), VELOCITY)

    def serial(sources, n, nu, out):
        inv_two_nu = 0.5 / nu
        for b in range(n // 2):
            r = loop(_target(sources, 2 * b), 2 * b, _target(sources, 2 * b + 1), 2 * b + 1, sources, n, nu, inv_two_nu)
            for k in range(6):  # every output used, so that LLVM keeps the whole pair term
                out[k, b] = r[k]

    dispatcher = jit(serial, cache=False)
    element = numba.float32 if precision == "float32" else numba.float64
    signature = (numba.types.Array(element, 2, "C"), numba.int64, numba.float64,
                 numba.types.Array(numba.float64, 2, "C"))
    dispatcher.compile(signature)
    return dispatcher.inspect_asm(signature)


def _innermost_loops(asm: str) -> list[list[str]]:
    """Instruction lists of the loops (label … backward jump) that contain no other loop."""
    lines = asm.splitlines()
    labels = {m.group(1): i for i, line in enumerate(lines) if (m := re.match(r"^(\.?L\w+):", line.strip()))}
    spans = []
    for i, line in enumerate(lines):
        m = re.match(r"\s*j\w+\s+(\.?L\w+)", line)
        if m and m.group(1) in labels and labels[m.group(1)] < i:
            spans.append((labels[m.group(1)], i))
    inner = [(a, b) for a, b in spans if not any(a <= c and d <= b and (c, d) != (a, b) for c, d in spans)]
    return [[x.strip() for x in lines[a:b + 1] if x.strip() and not x.strip().startswith((".", "#"))
             and not x.strip().endswith(":")] for a, b in inner]


def _register_kind(lines: list[str]) -> str:
    """The vector registers the instructions use most: "z" (512-bit), "y" (256), "x" (128), or "" for none."""
    registers = collections.Counter(r for x in lines for r in re.findall(r"%([xyz])mm", x))
    return max(registers, key=registers.get) if registers else ""


def inner_loop_mix(kernel: str = "stokes", exp_range: str = "full", precision: str = "float64") -> dict:
    """The instruction mix of the pair loop's vectorised body (the innermost loop with a packed
    square root; for a staged loop, `kernels.loops.staged_pair_loop`, the three stages' vectorised
    loops together) and per pair: its lanes × 2 targets pairs per iteration."""
    from ..kernels import fields, special
    from ..kernels.loops import VELOCITY, runs_staged

    loops = _innermost_loops(_serial_loop_asm(kernel, exp_range, precision))
    staged = runs_staged(getattr(fields, FIELDS[kernel]), precision, getattr(special, RANGES[exp_range]), VELOCITY, 0)
    if staged:
        # `kernels.loops.staged_pair_loop`: one vectorised loop per stage, in source order, each followed by
        # its narrower remainder loop; the stages' main loops are those in the widest registers
        top = max((_register_kind(loop) for loop in loops), key="xyz".find, default="")
        stages = [loop for loop in loops if top and _register_kind(loop) == top
                  and any(re.match(r"v(mul|f[n]?m(add|sub)\d*)p[sd]", x) for x in loop)]
        body = [x for loop in stages for x in loop]
    else:
        stages = []
        body = max((loop for loop in loops if any("sqrtp" in x for x in loop)), key=len, default=[])
    counts = collections.Counter(x.split()[0] for x in body)
    kind = _register_kind(body)
    width = {"z": 512, "y": 256, "x": 128}[kind] if kind else 0
    lanes = width // (32 if precision == "float32" else 64)
    pairs = 2 * lanes  # two targets per pass (`kernels.loops.near_pair_loop`)

    def count(pattern):
        return sum(v for k, v in counts.items() if re.fullmatch(pattern, k))

    mix = {"instructions": len(body), "vector_bits": width, "pairs_per_iteration": pairs,
           "mul_fma": count(r"v(mul|f[n]?m(add|sub)\d*)p[sd]"), "add_sub_min_max": count(r"v(add|sub|min|max)p[sd]"),
           "sqrt": count(r"vsqrtp[sd]"), "div": count(r"vdivp[sd]"), "rsqrt_estimates": count(r"vrsqrt\w*"),
           "moves_loads_stores": count(r"vmov\w+")}
    mix["per_pair"] = {k: round(v / pairs, 2) for k, v in mix.items() if k not in ("vector_bits", "pairs_per_iteration")} \
        if pairs else {}
    mix["staged"] = staged
    mix["instructions_per_stage"] = [len(loop) for loop in stages]
    return mix


def divider_cycles(n: int = 4096, repeats: int = 2000) -> float:
    """Cycles (at the clock /proc/cpuinfo reports) per element of a vectorised loop of 1/√x: one
    square root and one division per element, as a pair term needs."""
    from ..io.provenance import cpu_info
    from ..kernels._jit import jit

    @jit(cache=False)
    def inverse_roots(x, reps):
        acc = 0.0
        for r in range(reps):
            for i in range(x.shape[0]):
                acc += 1.0 / math.sqrt(x[i] + r)
        return acc

    x = np.random.default_rng(0).uniform(0.5, 1.5, n)
    inverse_roots(x, 1)
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        inverse_roots(x, repeats)
        best = min(best, time.perf_counter() - start)
    return best / (n * repeats) * cpu_info().get("mhz", 2500.0) * 1e6
