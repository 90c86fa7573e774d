"""The jit wrapper's vector width (`kernels._jit`): 512-bit on AVX-512 hosts, opt-out, user's choice kept."""
import os
import subprocess
import sys

import llvmlite.binding as llvm

SHOW_FEATURES = "import os, segdrop.kernels._jit, numba; print(os.environ.get('NUMBA_CPU_FEATURES', '')); print(numba.config.CPU_FEATURES)"


def features_seen(**env):
    clean = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CPU_FEATURES", "NUMBA_CPU_NAME", "SEGDROP_VECTOR_WIDTH")}
    clean.update(env, SEGDROP_KERNEL_WARMUP="1")  # no kernel warm-up in these subprocesses
    out = subprocess.run([sys.executable, "-c", SHOW_FEATURES], env=clean, capture_output=True, text=True, check=True)
    return out.stdout.splitlines()


def test_vector_width_follows_the_host_and_the_opt_out():
    host = llvm.get_host_cpu_features().flatten()
    env_value, config_value = features_seen()
    if "+avx512f" in host.split(","):
        assert env_value == host + ",-prefer-256-bit" == config_value
    else:
        assert env_value == "" and config_value == "None"
    assert features_seen(SEGDROP_VECTOR_WIDTH="256") == ["", "None"]
    assert features_seen(NUMBA_CPU_FEATURES="+avx2")[0] == "+avx2"  # a user's choice is never overridden
