"""Union-find over clauses in chunks: connected components without the whole graph in RAM."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _find(parent: np.ndarray, a: int) -> int:
    root = a
    while parent[root] != root:
        root = parent[root]
    while parent[a] != root:  # path compression
        nxt = parent[a]
        parent[a] = root
        a = nxt
    return root


@njit(cache=True)
def union_rows(parent: np.ndarray, ptr: np.ndarray, items: np.ndarray, base: int) -> None:
    """Join the atoms of every row ``ptr[i]..ptr[i+1]`` (offsets minus ``base`` into ``items``).

    ``items`` hold signed 1-based literals; the smaller root becomes the parent,
    so a component's root is its smallest atom.
    """
    for r in range(len(ptr) - 1):
        s, e = ptr[r] - base, ptr[r + 1] - base
        if e - s < 2:
            continue
        ra = _find(parent, abs(items[s]) - 1)
        for k in range(s + 1, e):
            rb = _find(parent, abs(items[k]) - 1)
            if ra != rb:
                if rb < ra:
                    ra, rb = rb, ra
                parent[rb] = ra


@njit(cache=True)
def labels_by_smallest_atom(parent: np.ndarray) -> tuple[int, np.ndarray]:
    """Return ``(count, label per atom)``, components numbered by their smallest atom."""
    n = len(parent)
    label = np.full(n, -1, dtype=np.int32)
    k = 0
    for a in range(n):
        r = _find(parent, a)
        if label[r] < 0:
            label[r] = k
            k += 1
        label[a] = label[r]
    return k, label
