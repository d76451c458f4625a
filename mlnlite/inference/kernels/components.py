"""Connected components by union-find over the clauses and blocks, compiled, in chunks.

MaxWalkSAT keeps its best state per component. :func:`atom_components` gives
the same labels as :func:`mlnlite.grounding.components.component_labels` (by
smallest atom first) in one pass over the literals with one ``int32`` per atom
of working memory, between clock checks; the scipy graph there builds four
``int64`` arrays as long as the literals (~1 GB on 24 M literals) and runs
seconds no deadline can cut. (The grounding layer keeps scipy: ``mlnlite
ground`` does not load numba.)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from mlnlite.grounding.network import GroundNetwork

# Literals per compiled call between two looks at the clock (~10-50 ms).
CHUNK_LITERALS = 2_000_000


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
def _union(parent: np.ndarray, a: int, b: int) -> None:
    ra = _find(parent, a)
    rb = _find(parent, b)
    if ra != rb:
        if ra < rb:  # the smaller id is the root: deterministic
            parent[rb] = ra
        else:
            parent[ra] = rb


@njit(cache=True)
def union_rows(parent: np.ndarray, ptr: np.ndarray, members: np.ndarray, lo: int,
               hi: int, signed: bool) -> None:
    """Join the atoms of rows ``lo..hi-1`` of a CSR (clause literals when ``signed``, else ids)."""
    for r in range(lo, hi):
        start = ptr[r]
        end = ptr[r + 1]
        if end - start < 2:
            continue
        first = abs(members[start]) - 1 if signed else members[start]
        for k in range(start + 1, end):
            a = abs(members[k]) - 1 if signed else members[k]
            _union(parent, first, a)


@njit(cache=True)
def labels_from_parents(parent: np.ndarray) -> tuple[int, np.ndarray]:
    """Return ``(k, label per atom)``, labels numbered by each component's smallest atom."""
    n = len(parent)
    label = np.full(n, -1, dtype=np.int32)
    k = 0
    for a in range(n):
        root = _find(parent, a)
        if label[root] < 0:
            label[root] = k
            k += 1
        label[a] = label[root]
    return k, label


def warm_up() -> None:
    """Load the compiled kernels (from numba's cache) so a caller's timing of a pass excludes it."""
    parent = np.arange(2, dtype=np.int32)
    union_rows(parent, np.array([0, 2], dtype=np.int64), np.array([1, -2], dtype=np.int32), 0, 1,
               True)
    labels_from_parents(parent)


def atom_components(
    network: GroundNetwork, stop: Callable[[], bool] | None = None
) -> tuple[int, np.ndarray] | None:
    """Return ``(number of components, label per atom)``, labels by smallest atom first.

    In chunks of about :data:`CHUNK_LITERALS` literals; with ``stop`` (e.g. a
    budget's ``expired``) it returns None as soon as ``stop()`` is true between chunks.
    """
    n = network.n_atoms
    if n == 0:
        return 0, np.zeros(0, dtype=np.int32)
    parent = np.arange(n, dtype=np.int32)
    for ptr, members, signed in (
        (network.clause_ptr, network.clause_lits, True),
        (network.block_ptr, network.block_atoms, False),
    ):
        ptr = np.ascontiguousarray(ptr, dtype=np.int64)
        members = np.ascontiguousarray(members, dtype=np.int32)
        rows = len(ptr) - 1
        lo = 0
        while lo < rows:
            if stop is not None and stop():
                return None
            hi = int(np.searchsorted(ptr, ptr[lo] + CHUNK_LITERALS, side="right")) - 1
            hi = min(max(hi, lo + 1), rows)
            union_rows(parent, ptr, members, lo, hi, signed)
            lo = hi
    k, labels = labels_from_parents(parent)
    return int(k), labels
