"""The one numba decorator every kernel uses, and the LLVM setting it relies on.

``kernel`` is ``numba.njit`` with ``cache=True`` (compiled machine code is kept beside the
sources, so a warm start compiles nothing) and ``error_model="numpy"`` (division by zero
gives inf/nan as in IEEE arithmetic instead of a Python exception; this removes a branch
per division and lets loops vectorise; blow-ups are caught by the state checks instead).

The finite-volume face loop reads twenty rows (five variables at four stencil positions)
and writes five. LLVM vectorises such a loop only after proving at run time that the
rows do not overlap, and by default it gives up beyond 8 pointer comparisons ("too many
memory checks needed"). Raising that limit lets the face loop run in SIMD registers
(about 2-3x faster on AVX2/AVX-512 hardware); the checks themselves run once per row.
On AVX-512 hardware LLVM still prefers 256-bit vectors by default (the ``prefer-256-bit``
tuning of recent Intel cores); the face loop is compute-bound and runs 10-20 % faster
with 512-bit vectors, so that preference is switched off (``NUMBA_CPU_FEATURES``, when
set, is respected). Vector width does not change results: no floating-point reduction
is vectorised, so every number is computed by the same operations in the same order.
``fastmath`` is not used anywhere: results must be reproducible bit for bit.

Small kernels called from a loop (the fuel properties, ``spraysolver.vecmath``) are left
to LLVM to inline rather than inlined by numba (``inline="always"`` copies the callee's IR
at every call site, recursively: for the droplet models that took most of a half-minute
compilation). A call left in a loop keeps it scalar, so LLVM's inlining threshold is raised
from 225 to ``_INLINE_THRESHOLD``, enough for every such function (the droplet loop then
compiles in 12 s instead of 31 s and runs faster).

numba's on-disk cache checks only the timestamp of the file that defines a kernel, but the
stage kernels inline functions from several modules (fluxes, limiters, thermodynamics), so
an edit there would leave stale machine code in use. The cache therefore lives in a
directory named after a hash of every source file of the package: any edit selects a fresh
directory. ``NUMBA_CACHE_DIR``, when set, is respected as it is.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import llvmlite.binding as llvm
import numba
from numba import njit


def _source_hash() -> str:
    """sha256 over the package's Python sources (names and contents), 12 hex digits."""
    package = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


if "NUMBA_CPU_FEATURES" not in os.environ:
    _features = llvm.get_host_cpu_features().flatten()
    if "+avx512f" in _features.split(","):
        numba.config.CPU_FEATURES = _features + ",-prefer-256-bit"

if "NUMBA_CACHE_DIR" not in os.environ:
    _cache_root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    numba.config.CACHE_DIR = str(_cache_root / "spraysolver" / f"numba-{_source_hash()}")

_MEMORY_CHECKS = 256
for _option in ("-runtime-memory-check-threshold", "-vectorize-memory-check-threshold"):
    llvm.set_option("spraysolver", f"{_option}={_MEMORY_CHECKS}")
_INLINE_THRESHOLD = 1000
llvm.set_option("spraysolver", f"-inline-threshold={_INLINE_THRESHOLD}")

kernel = functools.partial(njit, cache=True, error_model="numpy")
"""Decorator for numba kernels: ``@kernel`` or ``@kernel(inline="always")``."""
