"""The one numba decorator every kernel uses, where its machine code is cached, and the LLVM
settings it relies on.

``kernel`` is ``numba.njit`` with ``cache=True`` (compiled machine code is kept on disk, so a
warm start compiles nothing), ``nogil=True`` (a kernel runs without the interpreter lock,
so ``spraysolver.threads`` can run several at once) and ``error_model="numpy"`` (division
by zero gives inf/nan as in IEEE arithmetic instead of a Python exception; this removes a
branch per division and lets loops vectorise; blow-ups are caught by the state checks
instead). ``fastmath`` is not
used anywhere: results must be reproducible bit for bit.

**Cache directory (per kernel).** numba's on-disk cache checks only the timestamp of the file
that defines a kernel, but the stage kernels inline functions from several modules (fluxes,
limiters, thermodynamics), so an edit there would leave stale machine code in use. The cache
of spraysolver's kernels therefore lives in a directory named after a hash of every source
file of the package (``$XDG_CACHE_HOME/spraysolver/numba-<hash>``, ``~/.cache`` by default):
any edit selects a fresh directory. That directory is given to each kernel through its own
cache locator (``_SourceHashLocator``); ``numba.config.CACHE_DIR`` is not touched, so other
numba code in the process caches where it did. When ``numba.config.CACHE_DIR`` is set
(``NUMBA_CACHE_DIR``), spraysolver's kernels cache there as numba's own would.

**Vectorisation settings (process-wide, at the first kernel).** Two things cannot be given
to one kernel only, because numba compiles every kernel of a process with one LLVM instance
and one CPU code generator. Each is applied once, by spraysolver's first kernel (importing
``spraysolver`` does not):

* LLVM options (``llvmlite.binding.set_option``, LLVM's global ``cl::opt`` values), set when
  the first kernel compiles or loads from the cache (``_Kernel.compile``), and in force from
  then on for every numba kernel compiled in the process. The finite-volume face loop
  reads twenty rows (five variables at four stencil positions) and writes five. LLVM
  vectorises such a loop only after proving at run time that the rows do not overlap, and
  by default it gives up beyond 8 pointer comparisons ("too many memory checks needed").
  Raising that limit to ``_MEMORY_CHECKS`` lets the face loop run in SIMD registers (about
  2-3x faster on AVX2/AVX-512 hardware); the checks themselves run once per row. Small
  kernels called from a loop (the fuel properties, ``spraysolver.vecmath``) are left to
  LLVM to inline rather than inlined by numba (``inline="always"`` copies the callee's IR at
  every call site, recursively: for the droplet models that took most of a half-minute
  compilation). A call left in a loop keeps it scalar, so LLVM's inlining threshold is
  raised from 225 to ``_INLINE_THRESHOLD``, enough for every such function (the droplet
  loop then compiles in 12 s instead of 31 s and runs faster).
* The CPU features of numba's code generator. On AVX-512 hardware LLVM prefers 256-bit
  vectors by default (the ``prefer-256-bit`` tuning of recent Intel cores); the face loop
  is compute-bound and runs 10-20 % faster with 512-bit vectors, so that preference is
  switched off. numba creates its code generator, with its features fixed for the life of
  the process, when the first numba kernel of the process is defined (decorated), so this
  is done then (``choose_cpu_features``), only if spraysolver's kernel is that first one and
  ``numba.config.CPU_FEATURES`` (``NUMBA_CPU_FEATURES``) is unset, and leaves
  ``numba.config.CPU_FEATURES`` as it was. A numba kernel defined earlier, or
  ``NUMBA_CPU_FEATURES`` set, keeps numba's choice.

Neither changes a result: vector width does not change results because no floating-point
reduction is vectorised, so every number is computed by the same operations in the same
order; inlining does not reorder floating-point operations without ``fastmath``.
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path

import llvmlite.binding as llvm
import numba
from numba.core import caching
from numba.core.registry import CPUDispatcher, cpu_target

_MEMORY_CHECKS = 256
_INLINE_THRESHOLD = 1000
LLVM_OPTIONS = (
    f"-runtime-memory-check-threshold={_MEMORY_CHECKS}",
    f"-vectorize-memory-check-threshold={_MEMORY_CHECKS}",
    f"-inline-threshold={_INLINE_THRESHOLD}",
)
"""The LLVM command-line options set, process-wide, before the first kernel compiles."""

try:
    _UserProvidedLocator = caching.UserProvidedCacheLocator
except AttributeError:  # older numba names it with a leading underscore
    _UserProvidedLocator = caching._UserProvidedCacheLocator


@functools.cache
def _source_hash() -> str:
    """sha256 over the package's Python sources (names and contents), 12 hex digits."""
    package = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


def cache_directory() -> Path:
    """Where spraysolver's kernels are cached when ``numba.config.CACHE_DIR`` is unset."""
    root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return root / "spraysolver" / f"numba-{_source_hash()}"


class _SourceHashLocator(_UserProvidedLocator):
    """numba's locator for a user-given cache directory, given ``cache_directory()``
    instead of ``numba.config.CACHE_DIR`` (the same layout below it)."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        subpath = self.get_suitable_cache_subpath(py_file)
        self._cache_path = str(cache_directory() / subpath)

    @classmethod
    def from_function(cls, py_func, py_file):
        if numba.config.CACHE_DIR:  # the user chose a directory: numba's locator takes it
            return None
        return super(_UserProvidedLocator, cls).from_function(py_func, py_file)


class _KernelCacheImpl(caching.CompileResultCacheImpl):
    _locator_classes = [_SourceHashLocator, *caching.CompileResultCacheImpl._locator_classes]


class _KernelCache(caching.FunctionCache):
    """numba's function cache with ``_SourceHashLocator`` tried first."""

    _impl_class = _KernelCacheImpl


class _Kernel(CPUDispatcher):
    """numba's CPU dispatcher, cached through ``_KernelCache``, that sets ``LLVM_OPTIONS``
    before it compiles or loads its first signature."""

    def enable_caching(self) -> None:
        self._cache = _KernelCache(self.py_func)

    def compile(self, sig):
        set_llvm_options()
        return super().compile(sig)


@functools.cache
def set_llvm_options() -> None:
    """Set ``LLVM_OPTIONS`` (process-wide, once)."""
    for option in LLVM_OPTIONS:
        llvm.set_option("spraysolver", option)


@functools.cache
def choose_cpu_features() -> None:
    """512-bit vectors on AVX-512 hardware, if numba's code generator does not exist yet and
    ``numba.config.CPU_FEATURES`` is unset (process-wide, once; the config is left as it was)."""
    if numba.config.CPU_FEATURES is not None or "_toplevel_target_context" in vars(cpu_target):
        return  # the user's features, or numba's code generator already made
    features = llvm.get_host_cpu_features().flatten()
    if "+avx512f" not in features.split(","):
        return
    numba.config.CPU_FEATURES = features + ",-prefer-256-bit"
    try:
        cpu_target.target_context.codegen()  # made now, with these features
    finally:
        numba.config.CPU_FEATURES = None


def is_kernel(dispatcher: object) -> bool:
    """Whether ``dispatcher`` is one of spraysolver's kernels (made by ``kernel``)."""
    return isinstance(dispatcher, _Kernel)


def kernel(function: Callable | None = None, /, **options) -> Callable:
    """Decorator for numba kernels: ``@kernel`` or ``@kernel(inline="always")``; the
    ``options`` are ``numba.njit``'s."""
    if function is None:
        return functools.partial(kernel, **options)
    if numba.config.DISABLE_JIT:
        return function
    choose_cpu_features()
    targetoptions = {
        "nopython": True, "boundscheck": None, "error_model": "numpy", "nogil": True, **options
    }  # fmt: skip
    dispatcher = _Kernel(py_func=function, locals={}, targetoptions=targetoptions)
    dispatcher.enable_caching()
    return dispatcher
