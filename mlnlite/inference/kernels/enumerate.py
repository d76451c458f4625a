"""Exhaustive enumeration of the worlds of a small network, compiled.

Worlds are counted in mixed radix: one binary digit per atom in no block, one
digit of base ``|block|`` per block. The log-weight of a world is the sum of
the weights of its satisfied soft clauses (``-inf`` if a hard clause fails);
its MAP cost is ``W_pos - log-weight`` with ``W_pos`` the sum of positive soft
weights (see :meth:`mlnlite.grounding.GroundNetwork.cost`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def enumerate_worlds(
    n_atoms: int,
    clause_ptr: np.ndarray,
    clause_lits: np.ndarray,
    weights: np.ndarray,
    hard: np.ndarray,
    free_atoms: np.ndarray,
    block_ptr: np.ndarray,
    block_atoms: np.ndarray,
) -> tuple[float, np.ndarray, float, np.ndarray, int]:
    """Return ``(log Z, marginals, best log-weight, best state, number of valid worlds)``.

    The best state is the first world of maximal log-weight in enumeration order.
    ``log Z`` is ``-inf`` (and the marginals zero) when no world satisfies the
    hard clauses and blocks.
    """
    n_free = len(free_atoms)
    n_blocks = len(block_ptr) - 1
    n_digits = n_free + n_blocks
    radix = np.empty(n_digits, dtype=np.int64)
    for i in range(n_free):
        radix[i] = 2
    for b in range(n_blocks):
        radix[n_free + b] = block_ptr[b + 1] - block_ptr[b]
    digit = np.zeros(n_digits, dtype=np.int64)
    truth = np.zeros(n_atoms, dtype=np.bool_)
    sums = np.zeros(n_atoms)
    best_state = np.zeros(n_atoms, dtype=np.bool_)
    best_lw = -np.inf
    m = -np.inf
    z = 0.0
    n_valid = 0
    n_clauses = len(clause_ptr) - 1
    while True:
        for i in range(n_free):
            truth[free_atoms[i]] = digit[i] == 1
        for b in range(n_blocks):
            for k in range(block_ptr[b], block_ptr[b + 1]):
                truth[block_atoms[k]] = k - block_ptr[b] == digit[n_free + b]
        lw = 0.0
        for c in range(n_clauses):
            sat = False
            for k in range(clause_ptr[c], clause_ptr[c + 1]):
                lit = clause_lits[k]
                if truth[abs(lit) - 1] == (lit > 0):
                    sat = True
                    break
            if hard[c]:
                if not sat:
                    lw = -np.inf
                    break
            elif sat:
                lw += weights[c]
        if lw > -np.inf:
            n_valid += 1
            if lw > best_lw:
                best_lw = lw
                best_state[:] = truth
            if lw > m:
                scale = np.exp(m - lw) if m > -np.inf else 0.0
                z *= scale
                sums *= scale
                m = lw
            e = np.exp(lw - m)
            z += e
            for a in range(n_atoms):
                if truth[a]:
                    sums[a] += e
        # next world
        i = 0
        while i < n_digits:
            digit[i] += 1
            if digit[i] < radix[i]:
                break
            digit[i] = 0
            i += 1
        if i == n_digits:
            break
    if n_valid == 0:
        return -np.inf, sums, best_lw, best_state, 0
    return m + np.log(z), sums / z, best_lw, best_state, n_valid
