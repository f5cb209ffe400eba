"""One BLAS / OpenMP thread wherever a cell is planned: the same floats on every engine.

Why: a matrix product with a long inner dimension (the re-plan's Gram matrices, N samples deep)
is summed in a different order when OpenBLAS splits it over threads, so its last bits depend
on the thread count. Measured on the bundled 63-point sweep: run in this process with the
machine's default of 2 threads, 3 points' max_distance_error_mm differ from the pool's (which
had one thread) in the 6th digit, e.g. 1.567605067975819e-08 against 1.5676391740271356e-08;
with one thread here too all 63 rows are byte-identical. The thread count must therefore not
depend on the engine, the machine's cores or the user's environment: it is 1 everywhere.

A sweep's parallelism is its worker processes, and the matrices of one cell are far too small
to gain from BLAS threads (on this shared 2-core machine a first run showed 0.50 s a point with
one thread against 0.75-1.0 s with the default; later interleaved runs were within the noise of
the other jobs). A user's OMP_NUM_THREADS / OPENBLAS_NUM_THREADS is overridden
for the same reason: a result that depended on it would not be reproducible.

:func:`pin` sets the variables for libraries not loaded yet (casadi loads its own OpenBLAS at
the repair stage) and, through ctypes, sets the count of every OpenBLAS already loaded (numpy's
and scipy's copies are loaded before any planner code runs). This module is imported first by
the pool's forkserver, before numpy, and pins at import.
"""

from __future__ import annotations

import ctypes
import os

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: The thread-count setters the OpenBLAS builds in use export (numpy's 64-bit-integer copy,
#: scipy's, casadi's and a system OpenBLAS): the first one a library has is called.
_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
            "openblas_set_num_threads64_", "openblas_set_num_threads")
_GETTERS = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads",
            "openblas_get_num_threads64_", "openblas_get_num_threads")


def pin() -> None:
    """One thread for every BLAS of this process, loaded now or later (see the module doc)."""
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    set_blas_threads(1)


def set_blas_threads(n: int) -> None:
    """Set the thread count of every OpenBLAS loaded now (not the variables)."""
    for lib in _libraries():
        fn = _first(lib, _SETTERS)
        if fn is not None:
            fn.argtypes = [ctypes.c_int]
            fn.restype = None
            fn(n)


def blas_threads() -> dict[str, int]:
    """The thread count of every OpenBLAS loaded now, by its file's path."""
    out = {}
    for path, lib in zip(_loaded_openblas(), _libraries()):
        fn = _first(lib, _GETTERS)
        if fn is not None:
            fn.restype = ctypes.c_int
            out[path] = fn()
    return out


def _libraries() -> list:
    libs = []
    for path in _loaded_openblas():
        try:
            libs.append(ctypes.CDLL(path))  # already loaded: a handle, no second copy
        except OSError:
            libs.append(None)
    return libs


def _first(lib, names: tuple[str, ...]):
    return next((getattr(lib, n) for n in names if lib is not None and hasattr(lib, n)), None)


def _loaded_openblas() -> list[str]:
    """Paths of the OpenBLAS libraries mapped into this process (Linux: /proc/self/maps);
    elsewhere none, and only the variables hold (set before numpy loads, in the workers)."""
    try:
        with open("/proc/self/maps", "rb") as f:
            maps = f.read().decode("utf-8", "replace")
    except OSError:
        return []
    found = []
    for line in maps.splitlines():
        path = line.split(maxsplit=5)[-1] if line.count(" ") >= 5 else ""
        if "openblas" in os.path.basename(path).lower() and ".so" in path and path not in found:
            found.append(path)
    return found


pin()
