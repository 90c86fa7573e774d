"""The first run compiles what its scene needs in-process (no warm-up), and its results are bitwise
those of a later run that loads the same kernels from Numba's cache: LLVM inlines the helpers
(`kernels._jit.specialise`), so the code that is compiled and the code that is cached are the same.
Each scene runs in a fresh process on an empty cache, then again in another process on that cache."""
import os
import subprocess
import sys

import pytest

SCENES = """
import hashlib, sys
import segdrop
from segdrop.inputs.schema import Case, Numerics
base = dict(N0=60, Re_d=10.0, beta=0.5, population="two_kinds", eps=0.04)  # St 9e-4: overdamped
scenes = {
    "mixed, contacts, ab2": (base, dict(precision="mixed", contact_steps="ab2")),
    "particle convection, inertial": ({**base, "oseen_velocity": "particle", "dynamics": "inertial"}, {}),
    "tree, float32 terms": ({**base, "N0": 400, "eps": 0.02}, dict(pair_sum="tree", tree_tol=1e-4)),
    "stokesian, phi 0.3": ({**base, "N0": 40, "eps": 0.195, "Re_d": 0.7, "hydrodynamics": "stokesian"}, {}),
}
for name in sys.argv[1:]:
    case, numerics = scenes[name]
    ds = segdrop.simulate(Case(**case), 1, Numerics(**{"t_end": 0.2, "output_every": 0.1, **numerics}))
    digest = hashlib.sha256(b"".join(ds[k].values.tobytes() for k in ("x", "y", "z", "vx", "vy", "vz")))
    print(name, "|", digest.hexdigest(), "|", int(ds["kernel_evaluations"].values[-1]), flush=True)
"""


def run(names, cache):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    out = subprocess.run([sys.executable, "-c", SCENES, *names], env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    return [line.split(" | ") for line in out.stdout.splitlines()]


@pytest.mark.parametrize("names", [
    ["mixed, contacts, ab2"],  # the kernels whose fresh and cached code once differed (1.7e-5 in a run)
    pytest.param(["particle convection, inertial", "tree, float32 terms", "stokesian, phi 0.3"], marks=pytest.mark.slow)])
def test_fresh_compile_equals_cached_code_bitwise(tmp_path, names):
    first = run(names, tmp_path / "cache")  # empty cache: every kernel compiled in this process
    second = run(names, tmp_path / "cache")  # the same kernels loaded from the cache
    assert [row[0] for row in first] == names
    assert first == second
    assert len({row[1] for row in first}) == len(names)  # the scenes really differ
    assert all(int(row[2]) > 0 for row in first)
