"""Gibbs sampling with blocks sampled jointly, compiled (Geman and Geman 1984).

The engine's ``delta[a]`` is the cost change of flipping ``a``, i.e. minus the
log-odds of the flipped value given the rest, so each conditional is one lookup.
A block is resampled as one variable: its true atom is switched off and each
member's cost of being switched on gives the conditional over members. Hard
clauses carry a weight far above any soft change, so moves that break them have
probability ``exp(-H)`` = 0 in floating point.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mlnlite.inference.kernels.engine import (
    clique_cost,
    count_at,
    flip_atom,
    move_cost,
    weight_at,
)


@njit(cache=True)
def pair_links(net: tuple, pairs: np.ndarray) -> tuple:
    """Return, per pair ``(a, b)``, the clauses holding both atoms and each one's literal sign.

    ``(ptr, clause, sign_a, sign_b)`` as CSR over the pairs: what
    :func:`pair_cost` needs to price flipping both without flipping either.
    """
    clause_ptr, clause_lits, occ_ptr, occ_clause, _ = net
    n = len(pairs)
    ptr = np.zeros(n + 1, dtype=np.int64)
    for p in range(n):
        a = pairs[p, 0]
        b = pairs[p, 1]
        m = 0
        for k in range(occ_ptr[a], occ_ptr[a + 1]):
            c = occ_clause[k]
            for j in range(clause_ptr[c], clause_ptr[c + 1]):
                if abs(clause_lits[j]) - 1 == b:
                    m += 1
                    break
        ptr[p + 1] = ptr[p] + m
    clause = np.empty(ptr[n], dtype=np.int64)
    sign_a = np.empty(ptr[n], dtype=np.bool_)
    sign_b = np.empty(ptr[n], dtype=np.bool_)
    for p in range(n):
        a = pairs[p, 0]
        b = pairs[p, 1]
        i = ptr[p]
        for k in range(occ_ptr[a], occ_ptr[a + 1]):
            c = occ_clause[k]
            for j in range(clause_ptr[c], clause_ptr[c + 1]):
                if abs(clause_lits[j]) - 1 == b:
                    clause[i] = c
                    sign_b[i] = clause_lits[j] > 0
                    for q in range(clause_ptr[c], clause_ptr[c + 1]):
                        if abs(clause_lits[q]) - 1 == a:
                            sign_a[i] = clause_lits[q] > 0
                    i += 1
                    break
    return ptr, clause, sign_a, sign_b


@njit(cache=True)
def pair_cost(p: int, a: int, b: int, da: float, db: float, st: tuple, links: tuple) -> float:
    """Return the cost change of flipping both ``a`` and ``b`` (pair ``p``), flipping neither.

    The single changes ``da`` and ``db`` add up except in the clauses (and the
    clique) holding both: a clause costs ``w [n == 0]`` up to a constant for
    either sign of ``w``, so its share is corrected from its true-literal count.
    """
    truth, cq = st[0], st[10]
    ptr, clause, sign_a, sign_b = links
    dab = da + db
    ea = -1 if truth[a] else 1
    eb = -1 if truth[b] else 1
    for i in range(ptr[p], ptr[p + 1]):
        c = clause[i]
        wc = weight_at(st[1], st[8], c)
        if wc == 0.0:
            continue
        n = count_at(st[2], c)
        # A literal of a becomes true when a turns to its sign.
        ga = 1 if (ea > 0) == sign_a[i] else -1
        gb = 1 if (eb > 0) == sign_b[i] else -1
        corr = 0
        if n + ga + gb == 0:
            corr += 1
        if n + ga == 0:
            corr -= 1
        if n + gb == 0:
            corr -= 1
        if n == 0:
            corr += 1
        dab += wc * corr
    s = cq[0][a]
    if s >= 0 and cq[0][b] == s:
        t = cq[5][s]
        dab += (clique_cost(s, t + ea + eb, cq[3], cq[4]) - clique_cost(s, t + ea, cq[3], cq[4])
                - clique_cost(s, t + eb, cq[3], cq[4]) + clique_cost(s, t, cq[3], cq[4]))
    return dab


@njit(cache=True)
def gibbs_chunk(
    net: tuple,
    st: tuple,
    blk: tuple,
    free_atoms: np.ndarray,
    n_sweeps: int,
    record: bool,
    rb_sum: np.ndarray,
    ind_sum: np.ndarray,
    pairs: np.ndarray,
    links: tuple,
) -> None:
    """Run ``n_sweeps`` sweeps; when ``record`` accumulate conditionals and indicators.

    ``rb_sum[a]`` gathers ``P(a | rest)`` at each visit (Rao-Blackwellised
    estimate); ``ind_sum[a]`` gathers the sampled value after each sweep (used
    for the convergence diagnostic). After the single-site moves each sweep
    resamples every pair ``pairs[k]`` of free atoms jointly from its four
    values given the rest: two atoms tied by a strong clause (``!a v !b`` of
    weight 1.4 on UW-CSE's ``advisedBy(a, b)``, ``advisedBy(b, a)``) can swap
    their values only through a low-probability state one atom at a time.
    A sweep is :func:`free_moves` over ``free_atoms`` then :func:`joint_moves`
    (which a network on disk calls in pieces, the same draws in the same order).
    """
    probs = np.empty(joint_buffer_size(blk, st))
    for _ in range(n_sweeps):
        free_moves(net, st, free_atoms, record, rb_sum)
        joint_moves(net, st, blk, record, rb_sum, ind_sum, pairs, links, probs)


@njit(cache=True)
def joint_buffer_size(blk: tuple, st: tuple) -> int:
    """Return the length of :func:`joint_moves`'s scratch buffer (largest block or clique + 1)."""
    block_ptr = blk[1]
    cq_ptr = st[10][1]
    size = 1
    for b in range(len(block_ptr) - 1):
        size = max(size, block_ptr[b + 1] - block_ptr[b])
    for s in range(len(cq_ptr) - 1):
        size = max(size, cq_ptr[s + 1] - cq_ptr[s] + 1)
    return size


@njit(cache=True)
def free_moves(net: tuple, st: tuple, atoms: np.ndarray, record: bool,
               rb_sum: np.ndarray) -> None:
    """Resample each of ``atoms`` (free atoms, in order) given the rest: a sweep's first part."""
    truth = st[0]
    for a in atoms:
        p_flip = 1.0 / (1.0 + np.exp(move_cost(a, st)))
        if record:
            rb_sum[a] += (1.0 - p_flip) if truth[a] else p_flip
        if np.random.random() < p_flip:
            flip_atom(a, net, st)


@njit(cache=True)
def joint_moves(net: tuple, st: tuple, blk: tuple, record: bool, rb_sum: np.ndarray,
                ind_sum: np.ndarray, pairs: np.ndarray, links: tuple,
                probs: np.ndarray) -> None:
    """Resample the blocks, coupled pairs and cliques, then record values: a sweep's rest."""
    truth, delta = st[0], st[3]
    _, block_ptr, block_atoms, block_true = blk
    cq = st[10]
    cq_ptr, cq_atoms, cq_t = cq[1], cq[2], cq[5]
    for b in range(len(block_ptr) - 1):
        lo = block_ptr[b]
        hi = block_ptr[b + 1]
        flip_atom(block_true[b], net, st)
        m = np.inf
        for k in range(lo, hi):
            m = min(m, move_cost(block_atoms[k], st))
        total = 0.0
        for k in range(lo, hi):
            probs[k - lo] = np.exp(-(move_cost(block_atoms[k], st) - m))
            total += probs[k - lo]
        r = np.random.random() * total
        chosen = block_atoms[hi - 1]
        for k in range(lo, hi):
            r -= probs[k - lo]
            if r < 0.0:
                chosen = block_atoms[k]
                break
        if record:
            for k in range(lo, hi):
                rb_sum[block_atoms[k]] += probs[k - lo] / total
        flip_atom(chosen, net, st)
        block_true[b] = chosen
    for k in range(len(pairs)):
        a = pairs[k, 0]
        b = pairs[k, 1]
        da = move_cost(a, st)
        db = move_cost(b, st)
        dab = pair_cost(k, a, b, da, db, st, links)
        m = min(0.0, da, db, dab)
        p0 = np.exp(m)
        p1 = np.exp(m - da)
        p2 = np.exp(m - db)
        p3 = np.exp(m - dab)
        r = np.random.random() * (p0 + p1 + p2 + p3)
        if r < p0:
            continue
        if r < p0 + p1:
            flip_atom(a, net, st)
        elif r < p0 + p1 + p2:
            flip_atom(b, net, st)
        else:
            flip_atom(a, net, st)
            flip_atom(b, net, st)
    for s in range(len(cq_ptr) - 1):
        if cq_t[s] > 1:
            continue
        lo = cq_ptr[s]
        hi = cq_ptr[s + 1]
        for k in range(lo, hi):
            if truth[cq_atoms[k]]:
                flip_atom(cq_atoms[k], net, st)
                break
        # From "none true" each member's cost of being the one true atom;
        # probs[hi - lo] is "none" (cost 0).
        m = 0.0
        for k in range(lo, hi):
            m = min(m, delta[cq_atoms[k]])  # (t = 0: the clique adds nothing)
        total = np.exp(m)
        probs[hi - lo] = total
        for k in range(lo, hi):
            probs[k - lo] = np.exp(-(delta[cq_atoms[k]] - m))
            total += probs[k - lo]
        r = np.random.random() * total - probs[hi - lo]
        if r >= 0.0:
            for k in range(lo, hi):
                r -= probs[k - lo]
                if r < 0.0 or k == hi - 1:
                    flip_atom(cq_atoms[k], net, st)
                    break
    if record:
        for a in range(len(truth)):
            if truth[a]:
                ind_sum[a] += 1.0
