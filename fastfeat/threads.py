"""Thread-count control for Numba kernels and pykdtree's OpenMP queries."""
from __future__ import annotations

import contextlib
import functools
import importlib
import numbers
import threading

import numba

_WORKQUEUE_LOCK = threading.RLock()


def max_threads() -> int:
    """Largest thread count available (``NUMBA_NUM_THREADS``)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def resolve_threads(threads) -> int:
    """Validate ``threads`` (None = Numba's current setting) and return a count."""
    if threads is None:
        return int(numba.get_num_threads())
    if isinstance(threads, bool) or not isinstance(threads, numbers.Integral):
        raise TypeError(f"threads must be an integer or None, got {type(threads).__name__}")
    if not 1 <= threads <= max_threads():
        raise ValueError(f"threads must be in [1, {max_threads()}] (NUMBA_NUM_THREADS), got {threads}")
    return int(threads)


def _layer_is_threadsafe() -> bool:
    try:
        return numba.threading_layer() in ("tbb", "omp")
    except ValueError:  # no parallel kernel has run yet
        return False


@contextlib.contextmanager
def using_threads(threads):
    """Run the body with ``threads`` threads in Numba kernels and pykdtree.

    Numba's default ``workqueue`` threading layer must not be entered from two
    Python threads at once, so calls are serialised unless a thread-safe layer
    (tbb, omp) is active.
    """
    n = resolve_threads(threads)
    lock = contextlib.nullcontext() if _layer_is_threadsafe() else _WORKQUEUE_LOCK
    with lock:
        old = numba.get_num_threads()
        numba.set_num_threads(n)
        try:
            with openmp_limit(n):
                yield n
        finally:
            numba.set_num_threads(old)


@functools.cache
def _openmp_controller():
    """The ThreadpoolController of the OpenMP runtimes loaded (pykdtree's), made once: scanning the
    loaded libraries takes ~1 ms."""
    from threadpoolctl import ThreadpoolController

    importlib.import_module("pykdtree.kdtree")  # its OpenMP runtime must be loaded to be found
    return ThreadpoolController().select(user_api="openmp")


@contextlib.contextmanager
def openmp_limit(n):
    """Run the body with at most ``n`` OpenMP threads (pykdtree's queries)."""
    with _openmp_controller().limit(limits=n):
        yield
