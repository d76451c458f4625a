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
def _world_log_weight(
    n_free: int, free_atoms: np.ndarray, n_blocks: int, block_ptr: np.ndarray,
    block_atoms: np.ndarray, digit: np.ndarray, truth: np.ndarray, n_clauses: int,
    clause_ptr: np.ndarray, clause_lits: np.ndarray, weights: np.ndarray, hard: np.ndarray,
) -> float:  # fmt: skip
    """Set ``truth`` to the world of ``digit`` and return its log-weight (``-inf``: invalid).

    The soft clauses' weights are added in clause order; the first broken hard
    clause stops the sum.
    """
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
                return -np.inf
        elif sat:
            lw += weights[c]
    return lw


@njit(cache=True)
def _add_world(
    lw: float, m: float, z: float, truth: np.ndarray, sums: np.ndarray, n_atoms: int
) -> tuple[float, float]:
    """Add a valid world of log-weight ``lw`` to ``z`` and the atoms' ``sums`` (scaled by ``m``).

    Returns the new ``(m, z)``: the sums are kept relative to ``exp(m)``, the largest
    log-weight so far, and rescaled when a larger one comes.
    """
    if lw > m:
        scale = np.exp(m - lw) if m > -np.inf else 0.0
        z *= scale
        for a in range(n_atoms):
            sums[a] *= scale
        m = lw
    e = np.exp(lw - m)
    z += e
    for a in range(n_atoms):
        if truth[a]:
            sums[a] += e
    return m, z


@njit(cache=True)
def _next_world(digit: np.ndarray, radix: np.ndarray, n_digits: int) -> bool:
    """Advance ``digit`` to the next world in mixed radix; False past the last one."""
    i = 0
    while i < n_digits:
        digit[i] += 1
        if digit[i] < radix[i]:
            return True
        digit[i] = 0
        i += 1
    return False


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
        lw = _world_log_weight(
            n_free, free_atoms, n_blocks, block_ptr, block_atoms, digit, truth,
            n_clauses, clause_ptr, clause_lits, weights, hard,
        )  # fmt: skip
        if lw > -np.inf:
            n_valid += 1
            if lw > best_lw:
                best_lw = lw
                best_state[:] = truth
            m, z = _add_world(lw, m, z, truth, sums, n_atoms)
        if not _next_world(digit, radix, n_digits):
            break
    if n_valid == 0:
        return -np.inf, sums, best_lw, best_state, 0
    return m + np.log(z), sums / z, best_lw, best_state, n_valid


@njit(cache=True)
def _enumerate_into(
    n_atoms: int,
    clause_ptr: np.ndarray,
    n_clauses: int,
    clause_lits: np.ndarray,
    weights: np.ndarray,
    hard: np.ndarray,
    free_atoms: np.ndarray,
    n_free: int,
    block_ptr: np.ndarray,
    n_blocks: int,
    block_atoms: np.ndarray,
    radix: np.ndarray,
    digit: np.ndarray,
    truth: np.ndarray,
    sums: np.ndarray,
) -> tuple[float, int]:
    """:func:`enumerate_worlds` on the first entries of work arrays, for many small networks.

    The network is ``n_atoms`` atoms, the first ``n_clauses`` clauses of
    ``clause_ptr``/``clause_lits``, the first ``n_free`` free atoms and
    ``n_blocks`` blocks; ``radix``, ``digit``, ``truth`` and ``sums`` are
    scratch of at least ``n_free + n_blocks`` and ``n_atoms`` entries. The
    same arithmetic in the same order as :func:`enumerate_worlds`, without its
    allocations: on return ``sums[:n_atoms]`` holds the marginals (bit for bit
    ``enumerate_worlds``'s; zero when no world is valid). Returns ``(log Z,
    number of valid worlds)``; the best state is not kept.
    """
    n_digits = n_free + n_blocks
    for i in range(n_free):
        radix[i] = 2
    for b in range(n_blocks):
        radix[n_free + b] = block_ptr[b + 1] - block_ptr[b]
    for i in range(n_digits):
        digit[i] = 0
    for a in range(n_atoms):
        truth[a] = False
        sums[a] = 0.0
    m = -np.inf
    z = 0.0
    n_valid = 0
    while True:
        lw = _world_log_weight(
            n_free, free_atoms, n_blocks, block_ptr, block_atoms, digit, truth,
            n_clauses, clause_ptr, clause_lits, weights, hard,
        )  # fmt: skip
        if lw > -np.inf:
            n_valid += 1
            m, z = _add_world(lw, m, z, truth, sums, n_atoms)
        if not _next_world(digit, radix, n_digits):
            break
    if n_valid == 0:
        return -np.inf, 0
    for a in range(n_atoms):
        sums[a] = sums[a] / z
    return m + np.log(z), n_valid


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
    renumbers it and enumerated as :func:`enumerate_worlds` enumerates it
    (:func:`_enumerate_into`, the same arithmetic), so the results are those
    of one call per component, bit for bit, without building a sub-network
    object per component (a network of many small components, e.g. one per
    state of a batch, spent most of its time there) and without allocating
    per component: every component is renumbered into one set of work arrays
    (a network of 93,600 one- and six-atom components spent 0.08 s on the
    thirteen arrays each component allocated). Returns ``(marginal per atom,
    log Z per component, valid worlds per component)``.
    """
    n_atoms = len(atom_block)
    k = len(atom_bounds) - 1
    probs = np.full(n_atoms, 0.5)
    log_z = np.zeros(k)
    n_valid = np.zeros(k, dtype=np.int64)
    remap = np.full(n_atoms, -1, dtype=np.int64)
    n_all = len(clause_ptr) - 1
    n_all_blocks = len(block_ptr) - 1
    # Work arrays as large as the whole network: every component fits.
    free = np.empty(n_atoms, dtype=np.int64)
    ptr = np.empty(n_all + 1, dtype=np.int64)
    lits = np.empty(len(clause_lits), dtype=np.int32)
    w = np.empty(n_all)
    h = np.empty(n_all, dtype=np.bool_)
    bptr = np.empty(n_all_blocks + 1, dtype=np.int64)
    batoms = np.empty(len(block_atoms), dtype=np.int64)
    radix = np.empty(n_atoms + n_all_blocks, dtype=np.int64)
    digit = np.empty(n_atoms + n_all_blocks, dtype=np.int64)
    truth = np.empty(n_atoms, dtype=np.bool_)
    sums = np.empty(n_atoms)
    for c in range(k):
        a0, a1 = atom_bounds[c], atom_bounds[c + 1]
        na = a1 - a0
        n_free = 0
        for i in range(a0, a1):
            remap[atom_order[i]] = i - a0
            if atom_block[atom_order[i]] < 0:
                free[n_free] = i - a0
                n_free += 1
        c0, c1 = clause_bounds[c], clause_bounds[c + 1]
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
        bptr[0] = 0
        m = 0
        for i in range(b0, b1):
            b = block_order[i]
            for q in range(block_ptr[b], block_ptr[b + 1]):
                batoms[m] = remap[block_atoms[q]]
                m += 1
            bptr[i - b0 + 1] = m
        lz, nv = _enumerate_into(
            na, ptr, c1 - c0, lits, w, h, free, n_free, bptr, b1 - b0, batoms,
            radix, digit, truth, sums,
        )  # fmt: skip
        for i in range(a0, a1):
            probs[atom_order[i]] = sums[i - a0]
            remap[atom_order[i]] = -1
        log_z[c] = lz
        n_valid[c] = nv
    return probs, log_z, n_valid
