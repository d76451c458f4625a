"""Derived state files of a network on disk: its clauses in atom order and weight codes.

A network on disk keeps its clauses in the grounder's order (DuckDB's join
order), so the clauses of one atom lie anywhere in the file and a local
search over a network larger than the memory budget re-faults pages on every
flip. :func:`atom_ordered_net` builds, at set-up and in pieces, a copy of the
clause CSR with the clauses sorted by their smallest atom (ties in the
original order: a stable counting sort by atom, one pass to count, one to
place), and the incidence renumbered to it, so the clauses a flip touches are
on a few pages (the clauses of an atom whose neighbours have nearby ids, as
a club's members, are contiguous). The file the grounder wrote is not changed;
the copy lives in the state's scratch folder
(:class:`~mlnlite.inference.disk_state.StateFiles`).

Each atom's occurrences stay in the original order (the original clause ids
ascending), and ``order`` (original clause -> its place in the copy) lets the
state's :func:`~mlnlite.inference.kernels.engine.reset` visit clauses in the
original order: the engine then makes the in-memory network's moves, draw for
draw, on the copy (``tests/inference/test_disk_order.py``).

:func:`weight_codes` stores a clause's weight as a code into a table of the
network's distinct weights (one byte a clause for up to 256 of them: a
network has a few per first-order formula), exact since the table holds the
float64 values themselves. With the compact engine state (integer codes,
one true-literal count per clause, weight and partner read from the sorted
clause) a two-literal clause costs ~29 bytes of working set instead of ~100.
The compact flip finds a clause's true atom by scanning it, which equals the
full state's running XOR when no atom occurs twice in a clause (the grounders'
canonical rows; a hand-built network with a repeated atom may differ).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from mlnlite._sorted_sets import union

# Clauses (or occurrences) per piece of the passes, with the store's release between:
# sequential passes in big pieces; a pass that writes or reads the other order
# anywhere touches up to a page per clause, so its pieces stay within the
# store's headroom (2^16 pages = 256 MB).
PIECE = 1 << 22
SCATTER_PIECE = 1 << 16


@njit(cache=True)
def _count_keys(ptr: np.ndarray, lits: np.ndarray, lo: int, hi: int, n_atoms: int,
                counts: np.ndarray) -> int:
    # counts[key] += 1 per clause lo..hi-1 (key: smallest atom, n_atoms for an empty
    # clause); returns the most literals of a clause.
    longest = 0
    for c in range(lo, hi):
        key = n_atoms
        for k in range(ptr[c], ptr[c + 1]):
            key = min(key, abs(lits[k]) - 1)
        counts[key] += 1
        longest = max(longest, ptr[c + 1] - ptr[c])
    return longest


@njit(cache=True)
def _place(ptr: np.ndarray, lits: np.ndarray, lo: int, hi: int, n_atoms: int,
           fill: np.ndarray, new_id: np.ndarray, new_len: np.ndarray) -> None:
    # Stable counting sort: clause c goes to the next free place of its key.
    for c in range(lo, hi):
        key = n_atoms
        for k in range(ptr[c], ptr[c + 1]):
            key = min(key, abs(lits[k]) - 1)
        j = fill[key]
        fill[key] = j + 1
        new_id[c] = j
        new_len[j + 1] = ptr[c + 1] - ptr[c]


@njit(cache=True)
def _running_sum(a: np.ndarray, lo: int, hi: int, start: int) -> int:
    # a[lo:hi] = start + cumulative sum of a[lo:hi] (in place); returns the last value.
    total = start
    for i in range(lo, hi):
        total += a[i]
        a[i] = total
    return total


@njit(cache=True)
def _copy_clauses(ptr: np.ndarray, lits: np.ndarray, lo: int, hi: int, new_id: np.ndarray,
                  new_ptr: np.ndarray, new_lits: np.ndarray) -> None:
    for c in range(lo, hi):
        at = new_ptr[new_id[c]]
        for k in range(ptr[c], ptr[c + 1]):
            new_lits[at] = lits[k]
            at += 1


@njit(cache=True)
def _renumber(occ_clause: np.ndarray, lo: int, hi: int, new_id: np.ndarray,
              out: np.ndarray) -> None:
    for k in range(lo, hi):
        out[k] = new_id[occ_clause[k]]


def _plain(a: np.ndarray) -> np.ndarray:
    # numba takes ndarrays, not np.memmap (a view, no copy)
    return a.view(np.ndarray) if isinstance(a, np.memmap) else np.asarray(a)


def atom_ordered_net(network: object, alloc: Callable[..., np.ndarray] | None = None,
                     between: Callable[[], object] | None = None) -> tuple[tuple, np.ndarray]:
    """Return ``(net, order)``: the kernel net with clauses in atom order, and the renumbering.

    ``net = (clause_ptr, clause_lits, occ_ptr, occ_clause, occ_positive)`` as
    :func:`~mlnlite.inference.arrays.kernel_net`'s, clause ``order[c]`` of it
    being the network's clause ``c`` (same literals in the same order);
    clauses sorted by smallest atom, stable. ``occ_ptr`` and ``occ_positive``
    are the network's (each atom's occurrences keep their order); offsets are
    int32 when the literals fit. ``alloc(shape, dtype)`` makes the arrays
    (e.g. :meth:`StateFiles.alloc_kept`), ``between()`` runs between pieces.
    """
    from mlnlite.inference.arrays import kernel_net

    make = alloc if alloc is not None else np.zeros
    step = between if between is not None else (lambda: None)
    src = kernel_net(network)
    ptr, lits, occ_ptr, occ_clause, occ_pos = (_plain(a) for a in src)
    n_atoms = len(occ_ptr) - 1
    m = len(ptr) - 1
    nnz = int(ptr[-1]) if m else 0
    counts = np.zeros(n_atoms + 1, dtype=np.int64)
    for lo in range(0, m, PIECE):
        _count_keys(ptr, lits, lo, min(lo + PIECE, m), n_atoms, counts)
        step()
    fill = np.zeros(n_atoms + 1, dtype=np.int64)
    np.cumsum(counts[:-1], out=fill[1:])
    del counts
    off_dtype = np.int32 if nnz < 2**31 - 1 else np.int64
    order = make(m, np.int32)
    new_ptr = make(m + 1, off_dtype)
    for lo in range(0, m, SCATTER_PIECE):
        _place(ptr, lits, lo, min(lo + SCATTER_PIECE, m), n_atoms, fill, order, new_ptr)
        step()
    del fill
    total = 0
    for lo in range(1, m + 1, PIECE):
        total = _running_sum(new_ptr, lo, min(lo + PIECE, m + 1), total)
        step()
    new_lits = make(nnz, np.int32)
    for lo in range(0, m, SCATTER_PIECE):
        _copy_clauses(ptr, lits, lo, min(lo + SCATTER_PIECE, m), order, new_ptr, new_lits)
        step()
    new_occ = make(len(occ_clause), np.int32)
    for lo in range(0, len(occ_clause), SCATTER_PIECE):
        _renumber(occ_clause, lo, min(lo + SCATTER_PIECE, len(occ_clause)), order, new_occ)
        step()
    return (new_ptr, new_lits, occ_ptr, new_occ, occ_pos), order


def weight_codes(n_clauses: int, weights_of: Callable[[int, int], np.ndarray],
                 order: np.ndarray, alloc: Callable[..., np.ndarray] | None = None,
                 between: Callable[[], object] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(codes, table)``: clause ``order[c]`` weighs ``table[codes[order[c]]]``, exactly.

    ``weights_of(lo, hi)`` gives the float64 weights of original clauses
    ``lo..hi-1``; ``table`` holds their distinct values (sorted), ``codes`` is
    uint8, uint16 or uint32 as their number needs. Two passes in pieces.
    """
    make = alloc if alloc is not None else np.zeros
    step = between if between is not None else (lambda: None)
    table = np.zeros(0)
    for lo in range(0, n_clauses, PIECE):
        table = union(table, np.asarray(weights_of(lo, min(lo + PIECE, n_clauses)),
                                      dtype=np.float64))
        step()
    dtype = next(d for d in (np.uint8, np.uint16, np.uint32) if len(table) <= np.iinfo(d).max + 1)
    codes = make(n_clauses, dtype)
    for lo in range(0, n_clauses, SCATTER_PIECE):
        hi = min(lo + SCATTER_PIECE, n_clauses)
        w = np.asarray(weights_of(lo, hi), dtype=np.float64)
        codes[np.asarray(order[lo:hi])] = np.searchsorted(table, w).astype(dtype)
        step()
    return codes, table
