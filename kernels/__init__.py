"""Numba kernels of fastfeat (installed as ``fastfeat.kernels``).

Every function here is ``@njit``-compiled and works on plain arrays and
scalars only: no validation, no I/O, no Python objects.  The public, validated
entry points live in :mod:`fastfeat`.

Compile time is what a user's first run waits for, and Numba compiles a helper once
per argument type.  So parallel loops are written ``prange(0, n)``: a one-argument
``prange(n)``'s index is unsigned in the parallel body but signed where Numba first
types it, and every helper it reaches compiled twice.  Nor is a constant passed where
the same argument is elsewhere a variable (``np.int64(0)``, ``np.bool_(True)``; a
variable's first assignment too): a literal 0 or -1 compiles its own copy of the helper.
``tests/test_jitcache.py`` checks both.  And a large parallel loop's body is a plain
function called once a block of rows (``row_blocks``): Numba's parallel passes analyse
whatever the loop holds, and took 4-6 s over the growth's or the grid search's body.
"""
