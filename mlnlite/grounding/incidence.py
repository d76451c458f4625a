"""The atom-to-clause incidence of a network on disk, by a compiled counting sort.

The incidence is the CSR ``(occ_ptr, occ_clause, occ_positive)``: for atom ``a``
(0-based) the clauses it occurs in, in clause order, and the sign of each
occurrence. It is built from the clause arrays in two compiled passes over
memory-mapped files, chunk by chunk (counts per atom, then every literal placed
at its atom's next free slot), so memory stays at the per-atom counters plus one
chunk's pages. The NumPy version this replaces sorted every chunk and spent most
of a 10^8-clause network's write time there; placing into a memory-mapped output
re-faulted every page per chunk, so the slots are now filled one range of atoms at
a time in memory and written sequentially.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def count_atoms(lits: np.ndarray, counts: np.ndarray, lo: int) -> int:  # pragma: no cover
    """Add to ``counts[|lit|]`` one per literal of ``lits`` whose ``lo <= |lit| < len(counts)``.

    Returns the largest ``|lit|`` (a caller grows ``counts`` past it and calls again
    with ``lo`` = the old length, so each literal is counted once).
    """
    top = 0
    n = len(counts)
    for i in range(len(lits)):
        a = lits[i]
        a = a if a > 0 else -a
        if a > top:
            top = a
        if lo <= a < n:
            counts[a] += 1
    return top


@njit(cache=True, nogil=True)
def place_atom_range(ptr: np.ndarray, lits: np.ndarray, first_clause: int, lit0: int,
                     a0: int, a1: int, fill: np.ndarray, occ_clause: np.ndarray,
                     occ_positive: np.ndarray) -> None:  # pragma: no cover - compiled
    """Place each literal of atoms ``a0 <= a < a1`` of a run of clauses at its atom's next slot.

    The clauses are ``first_clause ..`` (``len(ptr) - 1`` of them, ``ptr`` their
    slice of the pointer array), their literals ``lits`` starting at literal
    ``lit0``. ``fill[a - a0]`` is atom ``a``'s next slot within the buffers
    ``occ_clause``, ``occ_positive`` (just this range's slots, so they fit in
    memory and go to the file in one sequential write); clauses are visited in
    order, so each atom's clauses come out in clause order.
    """
    for c in range(len(ptr) - 1):
        for i in range(ptr[c] - lit0, ptr[c + 1] - lit0):
            lit = lits[i]
            a = (lit if lit > 0 else -lit) - 1
            if a0 <= a < a1:
                d = fill[a - a0]
                occ_clause[d] = first_clause + c
                occ_positive[d] = lit > 0
                fill[a - a0] = d + 1
