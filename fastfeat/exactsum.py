"""A running sum that rounds exactly once, so it depends on neither order nor chunking."""
from __future__ import annotations

import math

import numpy as np

from fastfeat.kernels.exactsum import exact_add


class ExactSum:
    """Correctly rounded sum of every value added, equal to ``math.fsum`` of them all.

    Keeps a few dozen float64 partials instead of the values, so a mean over
    billions of points costs no memory (e.g. the mean spacing, which every
    length in spacing units is scaled by).
    """

    def __init__(self):
        self._partials = np.zeros(64, np.float64)
        self._count = 0
        self.n = 0

    def add(self, values) -> None:
        """Add a 1-D array of finite values."""
        v = np.ascontiguousarray(values, dtype=np.float64)
        self._count = exact_add(v, self._partials, self._count)
        self.n += v.size

    def value(self) -> float:
        """The sum, rounded once."""
        return math.fsum(self._partials[:self._count].tolist())
