"""The kernel cache under processes that compile at the same time (fastfeat.jitcache)."""
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from numba.core import types

import fastfeat
from fastfeat import datasets, jitcache


def test_every_kernel_saves_its_cache_under_the_lock():
    kernels = jitcache.kernel_dispatchers()
    assert len(kernels) > 30
    unlocked = [k.__name__ for k in kernels if not isinstance(k._cache._cache_file, jitcache._LockedCacheFile)]
    assert unlocked == []


def _waiting_on_a_lock(pid):
    with open("/proc/locks") as f:  # a blocked flock shows as "n: -> FLOCK ADVISORY WRITE <pid> ..."
        return any(line.split()[1:3] == ["->", "FLOCK"] and line.split()[5] == str(pid) for line in f)


@pytest.mark.skipif(not os.path.exists("/proc/locks") or jitcache.fcntl is None,
                    reason="needs flock and Linux's /proc/locks to see a process wait for a lock")
def test_a_process_saving_a_kernel_waits_for_the_one_holding_the_lock(tmp_path):
    # a fresh cache: the child compiles a kernel and saves it while this process holds the lock
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    code = ("import sys, numpy as np, fastfeat\n"
            "from fastfeat.kernels.moments import offset\n"
            "print(offset._cache._cache_file._index_path, flush=True)\n"
            "sys.stdin.readline()\n"
            "print(offset(np.arange(6.0).reshape(2, 3), 1, 1.0, 1.0, 1.0), flush=True)\n")
    child = subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        index = child.stdout.readline().strip()
        assert index.endswith(".nbi"), child.stderr.read()
        with jitcache.lock_file(index + ".lock"):
            child.stdin.write("go\n")
            child.stdin.flush()
            deadline = time.monotonic() + 300.0
            while not _waiting_on_a_lock(child.pid):
                assert child.poll() is None, "the child saved its kernel without waiting for the lock"
                assert time.monotonic() < deadline, "the child never reached the lock"
                time.sleep(0.05)
            assert not os.path.exists(index)  # nothing saved while the lock is held
        out, err = child.communicate(timeout=300)
    finally:
        child.kill()
    assert child.returncode == 0, err
    assert out.strip() == "(2.0, 3.0, 4.0)"
    assert os.path.exists(index)



def _plain(t):
    """A Numba argument type with literal values and unsigned 64-bit integers read as the plain
    signed type (types.unliteral; uint64 -> int64)."""
    t = types.unliteral(t)
    return types.int64 if t == types.uint64 else t


def test_no_kernel_compiles_twice_for_an_unsigned_or_literal_argument():
    """A helper reached by a one-argument prange's index (unsigned in the parallel body) or by
    a constant where the same argument is elsewhere a variable compiles once more for that type
    (see fastfeat.kernels): 10 of a cold first detect's 62-70 s until session 33.  Checks every
    kernel this process compiled (the suite's earlier tests', and the paths run here: clean,
    denoised, noise that differs across the cloud, open boundaries, feature lines)."""
    v, f = datasets.generated_mesh("cube")
    for noise in (0.0, 0.3):
        s = datasets.sample_mesh(v, f, 3000, noise=noise, seed=1)
        res = fastfeat.detect(s.points, open_boundaries=True)
        fastfeat.feature_lines(s.points, res.is_feature, res.spacing)
    rough = s.points[:, :1] > 0  # half the cube noisier than the other
    fastfeat.detect(s.points + np.random.default_rng(0).normal(0.0, 0.5 * res.spacing, s.points.shape) * rough)
    compiled = [k for k in jitcache.kernel_dispatchers() if k.stats.cache_misses]
    if not compiled:
        pytest.skip("every kernel came from the on-disk cache: nothing was typed in this process "
                    "(a fresh clone or NUMBA_CACHE_DIR compiles them)")
    twice = []
    for k in compiled:
        seen = {}
        for sig in k.overloads:
            plain = tuple(_plain(t) for t in sig)
            if plain in seen:
                twice.append(f"{k.__module__}.{k.__name__}: {seen[plain]} and {sig}")
            seen[plain] = sig
    assert twice == []
