"""Exact floating-point summation (Shewchuk's partials, as in Python's math.fsum)."""
import numpy as np
from numba import njit


@njit(cache=True)
def exact_add(values, partials, count):
    """Add ``values`` exactly into the non-overlapping expansion ``partials[:count]``.

    After any number of calls, ``math.fsum(partials[:count])`` is the correctly
    rounded sum of every value added, the same number ``math.fsum`` gives on
    all the values at once, whatever the order or chunking.  Finite values
    only; ``partials`` needs ~40 slots for any float64 data (64 are plenty).

    Returns
    -------
    int
        The new ``count``.
    """
    for t in range(values.shape[0]):
        x = np.float64(values[t])
        i = 0
        for j in range(count):
            y = partials[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        partials[i] = x
        count = i + 1
    return count
