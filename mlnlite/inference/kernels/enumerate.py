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

from mlnlite.inference.kernels.evaluate import satisfies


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
            sat = satisfies(clause_ptr, clause_lits, c, truth)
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


@njit(cache=True)
def enumerate_components(
    clause_ptr: np.ndarray,
    clause_lits: np.ndarray,
    weights: np.ndarray,
    hard: np.ndarray,
    block_ptr: np.ndarray,
    block_atoms: np.ndarray,
    atom_block: np.ndarray,
    atom_order: np.ndarray,
    atom_bounds: np.ndarray,
    clause_order: np.ndarray,
    clause_bounds: np.ndarray,
    block_order: np.ndarray,
    block_bounds: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Enumerate every connected component of one network in one call.

    Component ``c`` owns the atoms ``atom_order[atom_bounds[c]:atom_bounds[c+1]]``
    (ascending), the clauses and blocks given the same way (ascending ids).
    Each is renumbered exactly as :func:`mlnlite.grounding.components.subnetwork`
    renumbers it and passed to :func:`enumerate_worlds`, so the results are
    those of one call per component, without building a sub-network object
    per component (a network of many small components, e.g. one per state of
    a batch, spent most of its time there). Returns ``(marginal per atom,
    log Z per component, valid worlds per component)``.
    """
    n_atoms = len(atom_block)
    k = len(atom_bounds) - 1
    probs = np.full(n_atoms, 0.5)
    log_z = np.zeros(k)
    n_valid = np.zeros(k, dtype=np.int64)
    remap = np.full(n_atoms, -1, dtype=np.int64)
    for c in range(k):
        a0, a1 = atom_bounds[c], atom_bounds[c + 1]
        na = a1 - a0
        n_free = 0
        for i in range(a0, a1):
            remap[atom_order[i]] = i - a0
            if atom_block[atom_order[i]] < 0:
                n_free += 1
        free = np.empty(n_free, dtype=np.int64)
        j = 0
        for i in range(a0, a1):
            if atom_block[atom_order[i]] < 0:
                free[j] = i - a0
                j += 1
        c0, c1 = clause_bounds[c], clause_bounds[c + 1]
        n_lits = 0
        for i in range(c0, c1):
            cl = clause_order[i]
            n_lits += clause_ptr[cl + 1] - clause_ptr[cl]
        ptr = np.empty(c1 - c0 + 1, dtype=np.int64)
        lits = np.empty(n_lits, dtype=np.int32)
        w = np.empty(c1 - c0)
        h = np.empty(c1 - c0, dtype=np.bool_)
        ptr[0] = 0
        m = 0
        for i in range(c0, c1):
            cl = clause_order[i]
            for q in range(clause_ptr[cl], clause_ptr[cl + 1]):
                lit = clause_lits[q]
                local = remap[abs(lit) - 1] + 1
                lits[m] = local if lit > 0 else -local
                m += 1
            ptr[i - c0 + 1] = m
            w[i - c0] = weights[cl]
            h[i - c0] = hard[cl]
        b0, b1 = block_bounds[c], block_bounds[c + 1]
        n_batoms = 0
        for i in range(b0, b1):
            b = block_order[i]
            n_batoms += block_ptr[b + 1] - block_ptr[b]
        bptr = np.empty(b1 - b0 + 1, dtype=np.int64)
        batoms = np.empty(n_batoms, dtype=np.int64)
        bptr[0] = 0
        m = 0
        for i in range(b0, b1):
            b = block_order[i]
            for q in range(block_ptr[b], block_ptr[b + 1]):
                batoms[m] = remap[block_atoms[q]]
                m += 1
            bptr[i - b0 + 1] = m
        lz, p, _, _, nv = enumerate_worlds(na, ptr, lits, w, h, free, bptr, batoms)
        for i in range(a0, a1):
            probs[atom_order[i]] = p[i - a0]
            remap[atom_order[i]] = -1
        log_z[c] = lz
        n_valid[c] = nv
    return probs, log_z, n_valid
