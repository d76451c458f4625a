"""Distinct values of 1-d arrays by sorting, where numpy's default is a hash table.

numpy 2.3+ answers a plain ``np.unique(a)`` (no ``return_*`` argument, no
``axis``) from a hash table, and ``np.union1d`` goes through it. Measured here
(numpy 2.4.6; ``bench/RESULTS.md``, "Session 9: the merged main") it is 3-94x
slower than a sort once an array holds thousands of distinct integers (10^6
keys over 10^7 values: 1.49 s against 0.016 s), and the grounder, the evidence
index and the partitioner call it on millions of keys. These functions return
what numpy's do: the sorted distinct values, in numpy's result dtype.
"""

from __future__ import annotations

import numpy as np


def unique(values) -> np.ndarray:
    """Return the sorted distinct values of ``values`` (flattened), as ``np.unique``."""
    a = np.asarray(values)
    if a.dtype.kind in "fc" and np.isnan(a).any():
        return np.unique(a)  # numpy merges NaNs (equal_nan); keep its rule there
    s = np.sort(a, axis=None)
    if len(s) < 2:
        return s
    keep = np.empty(len(s), dtype=bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def union(a, b) -> np.ndarray:
    """Return the sorted distinct values in ``a`` or ``b``, as ``np.union1d``."""
    return unique(np.concatenate((np.ravel(a), np.ravel(b))))
