"""The kernel cache under processes that compile at the same time (fastfeat.jitcache)."""
import os
import subprocess
import sys
import time

import pytest

from fastfeat import jitcache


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
