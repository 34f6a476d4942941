"""Numba kernels of fastfeat (installed as ``fastfeat.kernels``).

Every function here is ``@njit``-compiled and works on plain arrays and
scalars only: no validation, no I/O, no Python objects.  The public, validated
entry points live in :mod:`fastfeat`.
"""
