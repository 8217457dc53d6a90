"""What importing spraysolver changes in the process (``spraysolver/jit.py``): nothing in
``numba.config``; spraysolver's kernels cache in their own directory; the LLVM options wait
for the first kernel to compile. Each check runs in a fresh interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import llvmlite.binding as llvm

PROBE = """
import json, numba
from numba.core.registry import cpu_target
before = {"cache_dir": numba.config.CACHE_DIR, "cpu_features": numba.config.CPU_FEATURES}
import spraysolver, spraysolver.jit as jit
options_after_import = jit.set_llvm_options.cache_info().currsize
import spraysolver.case.load
after_import = {"cache_dir": numba.config.CACHE_DIR, "cpu_features": numba.config.CPU_FEATURES}
from spraysolver.vecmath import exp
exp(1.0)
print(json.dumps({
    "before": before, "after_import": after_import,
    "after_compile": {"cache_dir": numba.config.CACHE_DIR,
                      "cpu_features": numba.config.CPU_FEATURES},
    "options_after_import": options_after_import,
    "options_after_compile": jit.set_llvm_options.cache_info().currsize,
    "kernel_cache": exp.stats.cache_path,
    "own_cache": str(jit.cache_directory()),
    "codegen_features": cpu_target.target_context.codegen()._tm_features,
}))
"""


def _probe(tmp_path, **env: str) -> dict:
    environ = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    environ.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), **env)
    done = subprocess.run(
        [sys.executable, "-c", PROBE], env=environ, capture_output=True, text=True, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_importing_and_running_a_kernel_leave_numba_config_alone(tmp_path):
    seen = _probe(tmp_path)
    assert seen["before"] == seen["after_import"] == seen["after_compile"]
    assert seen["before"]["cache_dir"] == ""  # numba's default: beside the sources
    # the kernel still caches under spraysolver's source-hash directory
    assert seen["kernel_cache"].startswith(seen["own_cache"])
    assert seen["own_cache"].startswith(str(tmp_path / "xdg" / "spraysolver" / "numba-"))
    assert (seen["options_after_import"], seen["options_after_compile"]) == (0, 1)
    # spraysolver's kernel was the process's first: on AVX-512, its code generator has 512-bit
    # vectors preferred (not in numba.config, checked above)
    avx512 = llvm.get_host_cpu_features().get("avx512f", False)
    assert ("-prefer-256-bit" in seen["codegen_features"]) == avx512


def test_a_user_cache_directory_is_respected(tmp_path):
    seen = _probe(tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "mine"))
    mine = str(tmp_path / "mine")
    assert seen["before"]["cache_dir"] == mine == seen["after_compile"]["cache_dir"]
    assert seen["kernel_cache"].startswith(mine)
