"""One lazy `ti.init` per process, with the precision and thread count of the first run.

Taichi fixes the default float type and the CPU thread pool at `ti.init`; a later run in
the same process that asks for another precision or thread count gets `EngineError`
(run it in another process: the CLI and the benchmarks do).

`ti.init` also sets flush-to-zero and denormals-are-zero in the calling thread's
floating-point control (MXCSR on x86-64), for everything the process computes after it:
numpy, the reference executor, a user's own analysis in the same session (measured:
2e-310 · 0.5 gave 0.0 after it, 1e-310 before). Taichi's kernels compute so in their own
threads whatever the caller's setting, so `ensure_runtime` gives the caller its own
floating-point environment back (`_callers_fp_environment`): the engine's bits are the
same, and the reference computes the same bits with or without a Taichi run before it.

Taichi's own IR passes beyond the basic ones (``advanced_optimization``) trade compile
time for step time and leave the bits as they are: with them a kernel compiled 2.4-5.9x
slower and stepped up to 16 % faster, with the same bits in every case measured (LLVM
optimises the kernel after them either way; docs/engine.md, ``results/scaling/compile.md``,
``python -m scaling.compile``). The first run of a process chooses
(`engine.executors.taichi.executor.choose_optimization`: on for long runs only); a later
run keeps the process's choice.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

from .errors import EngineError


@dataclass(frozen=True)
class RuntimeInfo:
    """How Taichi was initialised in this process."""

    precision: str  #: "f64" or "f32"
    threads: int  #: CPU threads (0 in the request means all cores)
    arch: str
    init_s: float  #: wall time of import + ti.init (s)
    fast_math: bool = False
    advanced_optimization: bool = False  #: Taichi's advanced IR passes (module docstring)


_RUNTIME: RuntimeInfo | None = None
#: The Taichi offline cache's size before Taichi evicts its least recently used kernels.
OFFLINE_CACHE_BYTES = 1 << 30


def ensure_runtime(precision: str = "f64", threads: int = 0, arch: str = "cpu",
                   advanced_optimization: bool = False) -> RuntimeInfo:
    """Initialise Taichi once; check that later requests match the first one.

    ``advanced_optimization`` (Taichi's advanced IR passes) counts at the first call only:
    it changes compile and step time, not the results, so a later request for the other
    setting gets this process's, not an error (`RuntimeInfo.advanced_optimization` says
    which).
    """
    global _RUNTIME
    want_threads = threads or (os.cpu_count() or 1)
    if _RUNTIME is not None:
        if (_RUNTIME.precision, _RUNTIME.threads, _RUNTIME.arch) != (precision, want_threads, arch):
            raise EngineError(
                f"Taichi is already initialised in this process with precision="
                f"{_RUNTIME.precision}, threads={_RUNTIME.threads}, arch={_RUNTIME.arch}; "
                f"requested precision={precision}, threads={want_threads}, arch={arch}. "
                "Run it in a separate process.")
        return _RUNTIME
    start = time.perf_counter()
    with warnings.catch_warnings():
        # taichi 1.7's import calls locale.getdefaultlocale, deprecated since Python 3.11:
        # not the user's to act on, and not ours (the first import happens here)
        warnings.filterwarnings("ignore", ".*getdefaultlocale", DeprecationWarning)
        import taichi as ti

    # ti.init prints "[Taichi] Starting on arch=…" to stdout unconditionally, into anything
    # a user pipes; the arch is in the run's summary line and its provenance instead
    with contextlib.redirect_stdout(io.StringIO()), _callers_fp_environment():
        _init(ti, arch, precision, want_threads, advanced_optimization)
    _RUNTIME = RuntimeInfo(precision, want_threads, arch, time.perf_counter() - start,
                           advanced_optimization=advanced_optimization)
    return _RUNTIME


@contextlib.contextmanager
def _callers_fp_environment() -> Iterator[None]:
    """Restore the calling thread's floating-point environment (C's ``fenv_t``: rounding,
    exception masks, and on x86-64 MXCSR's flush-to-zero and denormals-are-zero bits) after
    the block; where the C library has no ``fegetenv`` (not glibc, musl or macOS), leave
    it as the block left it."""
    try:
        libc = ctypes.CDLL(None)
        get, put = libc.fegetenv, libc.fesetenv
    except (OSError, AttributeError, TypeError):  # (TypeError: no CDLL(None) on Windows)
        yield
        return
    saved = ctypes.create_string_buffer(1024)  # larger than any platform's fenv_t
    kept = get(saved) == 0
    try:
        yield
    finally:
        if kept:
            put(saved)


def _init(ti, arch: str, precision: str, threads: int, advanced_optimization: bool) -> None:
    """`ti.init` for the CPU (or CUDA) with our fixed settings (module ``ti``)."""
    ti.init(
        arch=ti.cuda if arch == "cuda" else ti.cpu,
        default_fp=ti.f64 if precision == "f64" else ti.f32,
        default_ip=ti.i32,
        fast_math=False,  # bitwise reproducibility (docs/engine.md)
        cpu_max_num_threads=threads,
        offline_cache=True,
        # Taichi's default of 100 MB evicts a quarter of the cache once passed; the test
        # suite alone leaves 82 MB of kernels (docs/engine.md)
        offline_cache_max_size_of_files=OFFLINE_CACHE_BYTES,
        advanced_optimization=advanced_optimization,
        log_level=ti.WARN,
    )


def runtime() -> RuntimeInfo | None:
    """The current runtime, or None before the first engine run."""
    return _RUNTIME
