"""Numba's on-disk kernel cache, made safe for processes that compile at the same time.

Numba numbers the cached signatures of a function in the order one process saw them
(numba#4807, numba#10128): two processes compiling different signatures of one kernel at once
(Dask workers on a fresh install, a CLI run beside a notebook) can both claim data file 1, and
the index one of them leaves then names the other's machine code, which crashes whoever loads
it.  fastfeat's kernels save under an exclusive lock on a file beside the index, re-read the
index inside it, and write the data file before the index that names it, so a data file only
ever holds the code its index names.  Loading takes no lock.
"""
from __future__ import annotations

import contextlib
import importlib
import pkgutil

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: numba's own behaviour
    fcntl = None

from numba.core import caching


class _LockedCacheFile(caching.IndexDataCacheFile):
    """numba's index + data cache file, saved under a file lock (see the module docstring)."""

    def save(self, key, data):
        with lock_file(self._index_path + ".lock"):
            overloads = self._load_index()
            name = overloads.get(key)
            if name is None:
                taken = set(overloads.values())
                number = 1
                while self._data_name(number) in taken:
                    number += 1
                name = self._data_name(number)
            self._save_data(name, data)
            if overloads.get(key) != name:
                overloads[key] = name
                self._save_index(overloads)


@contextlib.contextmanager
def lock_file(path):
    """Hold an exclusive ``flock`` on ``path`` (created if missing) for the body."""
    with open(path, "a+b") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def kernel_dispatchers():
    """Every Numba dispatcher defined in the modules of :mod:`fastfeat.kernels`."""
    import fastfeat.kernels as pkg

    found = []
    for info in pkgutil.iter_modules(pkg.__path__):
        mod = importlib.import_module(f"{pkg.__name__}.{info.name}")
        for obj in vars(mod).values():
            if getattr(obj, "__module__", None) == mod.__name__ and hasattr(obj, "py_func"):
                found.append(obj)
    return found


def lock_kernel_caches() -> int:
    """Make every cached fastfeat kernel save under a lock; returns how many now do.

    A no-op where there is no ``fcntl`` or numba's cache is not the index + data layout this
    was written against (numba 0.59-0.68)."""
    if fcntl is None:  # pragma: no cover
        return 0
    n = 0
    for disp in kernel_dispatchers():
        cache_file = getattr(getattr(disp, "_cache", None), "_cache_file", None)
        if type(cache_file) is caching.IndexDataCacheFile:
            cache_file.__class__ = _LockedCacheFile
        n += isinstance(cache_file, _LockedCacheFile)
    return n
