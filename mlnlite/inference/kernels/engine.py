"""Incremental clause bookkeeping shared by every local-search kernel.

The engine keeps, for a truth assignment and a vector of *signed* clause
weights ``w``, the number of true literals per clause, the set of costly
clauses and, per atom, the change in cost that flipping it would cause. A
clause of weight ``w > 0`` costs ``w`` when no literal is true; a clause of
weight ``w < 0`` costs ``|w|`` when some literal is true (the convention of
:meth:`mlnlite.grounding.GroundNetwork.cost`); ``w == 0`` switches a clause off.
With that convention the bookkeeping is the same for both signs: flipping an
atom whose literal is the only false-to-true "maker" of a clause changes the
cost by ``-w``; breaking the only true literal changes it by ``+w``.

MaxWalkSAT uses the soft weights; SampleSAT uses weights in ``{-1, 0, +1}``
(the constraints MC-SAT selected); Gibbs sampling uses the soft weights and
reads ``delta`` as a log-odds.

Every function is compiled with numba. Arrays travel in two plain tuples (no
jitclass, so compiled code is cached on disk):

* ``net = (clause_ptr, clause_lits, occ_ptr, occ_clause, occ_positive)``, fixed;
* ``st = (truth, w, ntrue, delta, costly, costly_pos, counters, cost)``, mutable:
  ``costly[:counters[0]]`` lists the costly clauses, ``cost[0]`` is their total.
* ``blk = (block_of, block_ptr, block_atoms, block_true)``: per atom its block or
  -1, the blocks as CSR, and each block's currently true atom.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def build_occurrences(
    n_atoms: int, clause_ptr: np.ndarray, clause_lits: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the atom-to-clause incidence as CSR: ``(occ_ptr, occ_clause, occ_positive)``."""
    counts = np.zeros(n_atoms + 1, dtype=np.int64)
    for k in range(len(clause_lits)):
        counts[abs(clause_lits[k])] += 1
    occ_ptr = np.cumsum(counts)
    fill = occ_ptr[:-1].copy()
    occ_clause = np.empty(len(clause_lits), dtype=np.int32)
    occ_pos = np.empty(len(clause_lits), dtype=np.bool_)
    n_clauses = len(clause_ptr) - 1
    for c in range(n_clauses):
        for k in range(clause_ptr[c], clause_ptr[c + 1]):
            lit = clause_lits[k]
            a = abs(lit) - 1
            occ_clause[fill[a]] = c
            occ_pos[fill[a]] = lit > 0
            fill[a] += 1
    return occ_ptr, occ_clause, occ_pos


@njit(cache=True)
def _add_costly(c: int, costly: np.ndarray, costly_pos: np.ndarray, counters: np.ndarray) -> None:
    costly_pos[c] = counters[0]
    costly[counters[0]] = c
    counters[0] += 1


@njit(cache=True)
def _remove_costly(
    c: int, costly: np.ndarray, costly_pos: np.ndarray, counters: np.ndarray
) -> None:
    # Swap-with-last keeps removal O(1).
    i = costly_pos[c]
    counters[0] -= 1
    last = costly[counters[0]]
    costly[i] = last
    costly_pos[last] = i
    costly_pos[c] = -1


@njit(cache=True)
def reset(net: tuple, st: tuple) -> None:
    """Recompute every derived array of ``st`` from its ``truth`` and ``w`` (O(literals))."""
    clause_ptr, clause_lits, _, _, _ = net
    truth, w, ntrue, delta, costly, costly_pos, counters, cost = st
    delta[:] = 0.0
    counters[0] = 0
    cost[0] = 0.0
    n_clauses = len(clause_ptr) - 1
    for c in range(n_clauses):
        n = 0
        last_true = -1
        for k in range(clause_ptr[c], clause_ptr[c + 1]):
            lit = clause_lits[k]
            a = abs(lit) - 1
            if truth[a] == (lit > 0):
                n += 1
                last_true = a
        ntrue[c] = n
        costly_pos[c] = -1
        wc = w[c]
        if wc == 0.0:
            continue
        if n == 0:
            for k in range(clause_ptr[c], clause_ptr[c + 1]):
                delta[abs(clause_lits[k]) - 1] -= wc
        elif n == 1:
            delta[last_true] += wc
        if (wc > 0.0 and n == 0) or (wc < 0.0 and n > 0):
            _add_costly(c, costly, costly_pos, counters)
            cost[0] += abs(wc)


@njit(cache=True)
def flip(a: int, net: tuple, st: tuple) -> None:
    """Flip atom ``a`` and update the derived arrays incrementally (O(clauses of a))."""
    clause_ptr, clause_lits, occ_ptr, occ_clause, occ_pos = net
    truth, w, ntrue, delta, costly, costly_pos, counters, cost = st
    cost[0] += delta[a]
    truth[a] = not truth[a]
    va = truth[a]
    for k in range(occ_ptr[a], occ_ptr[a + 1]):
        c = occ_clause[k]
        n = ntrue[c]
        wc = w[c]
        if occ_pos[k] == va:  # the literal became true
            ntrue[c] = n + 1
            if wc == 0.0:
                continue
            if n == 0:
                for j in range(clause_ptr[c], clause_ptr[c + 1]):
                    b = abs(clause_lits[j]) - 1
                    if b != a:
                        delta[b] += wc
                delta[a] += 2.0 * wc
                if wc > 0.0:
                    _remove_costly(c, costly, costly_pos, counters)
                else:
                    _add_costly(c, costly, costly_pos, counters)
            elif n == 1:
                for j in range(clause_ptr[c], clause_ptr[c + 1]):
                    lit = clause_lits[j]
                    b = abs(lit) - 1
                    if b != a and truth[b] == (lit > 0):
                        delta[b] -= wc
                        break
        else:  # the literal became false
            ntrue[c] = n - 1
            if wc == 0.0:
                continue
            if n == 1:
                for j in range(clause_ptr[c], clause_ptr[c + 1]):
                    b = abs(clause_lits[j]) - 1
                    if b != a:
                        delta[b] -= wc
                delta[a] -= 2.0 * wc
                if wc > 0.0:
                    _add_costly(c, costly, costly_pos, counters)
                else:
                    _remove_costly(c, costly, costly_pos, counters)
            elif n == 2:
                for j in range(clause_ptr[c], clause_ptr[c + 1]):
                    lit = clause_lits[j]
                    b = abs(lit) - 1
                    if truth[b] == (lit > 0):
                        delta[b] += wc
                        break


@njit(cache=True)
def make_state(truth: np.ndarray, w: np.ndarray, net: tuple) -> tuple:
    """Allocate a state tuple for ``truth`` (copied) and weights ``w`` (copied) and fill it."""
    n_clauses = len(net[0]) - 1
    n_atoms = len(truth)
    st = (
        truth.copy(),
        w.copy(),
        np.zeros(n_clauses, dtype=np.int32),
        np.zeros(n_atoms, dtype=np.float64),
        np.zeros(n_clauses, dtype=np.int32),
        np.full(n_clauses, -1, dtype=np.int32),
        np.zeros(1, dtype=np.int64),
        np.zeros(1, dtype=np.float64),
    )
    reset(net, st)
    return st


@njit(cache=True)
def block_partner(a: int, net: tuple, st: tuple, blk: tuple, greedy: bool) -> tuple[float, int]:
    """Return ``(cost change, partner)`` of the block-respecting move that flips ``a``.

    For an atom in no block the partner is -1 and the change is ``delta[a]``. In
    a block, making ``a`` true turns the block's true atom off (the partner);
    making ``a`` false turns another atom on: the best one when ``greedy`` (ties
    broken uniformly at random), else a uniformly random one. A block of one
    atom cannot move: ``(inf, -1)``.
    """
    truth, _, _, delta, _, _, _, _ = st
    block_of, block_ptr, block_atoms, block_true = blk
    b = block_of[a]
    if b < 0:
        return delta[a], -1
    lo = block_ptr[b]
    hi = block_ptr[b + 1]
    if hi - lo < 2:
        return np.inf, -1
    if not truth[a]:
        t = block_true[b]
        d0 = delta[t]
        flip(t, net, st)
        d = d0 + delta[a]
        flip(t, net, st)
        return d, t
    d0 = delta[a]
    flip(a, net, st)
    if greedy:
        # Ties are broken uniformly at random: taking the first best member would
        # send every greedy move to the block's lowest-numbered atom and bias
        # SampleSAT (and so MC-SAT) towards it.
        best = np.inf
        partner = -1
        ties = 0
        for k in range(lo, hi):
            j = block_atoms[k]
            if j == a:
                continue
            dj = delta[j]
            if dj < best:
                best = dj
                partner = j
                ties = 1
            elif dj == best:
                ties += 1
                if np.random.randint(0, ties) == 0:
                    partner = j
    else:
        r = np.random.randint(0, hi - lo - 1)
        partner = block_atoms[lo + r]
        if partner == a:
            partner = block_atoms[hi - 1]
        best = delta[partner]
    flip(a, net, st)
    return d0 + best, partner


@njit(cache=True)
def apply_move(a: int, partner: int, net: tuple, st: tuple, blk: tuple) -> None:
    """Flip ``a`` and its block partner (if any), keeping ``block_true`` current."""
    if partner >= 0:
        flip(partner, net, st)
        flip(a, net, st)
        b = blk[0][a]
        blk[3][b] = a if st[0][a] else partner
    else:
        flip(a, net, st)


@njit(cache=True)
def init_block_true(truth: np.ndarray, blk: tuple) -> None:
    """Set each block's true atom from ``truth`` (which must respect the blocks)."""
    _, block_ptr, block_atoms, block_true = blk
    for b in range(len(block_ptr) - 1):
        block_true[b] = block_atoms[block_ptr[b]]
        for k in range(block_ptr[b], block_ptr[b + 1]):
            if truth[block_atoms[k]]:
                block_true[b] = block_atoms[k]


@njit(cache=True)
def random_state(n_atoms: int, blk: tuple) -> np.ndarray:
    """Return a uniformly random assignment that has exactly one true atom per block."""
    block_of, block_ptr, block_atoms, _ = blk
    truth = np.zeros(n_atoms, dtype=np.bool_)
    for a in range(n_atoms):
        if block_of[a] < 0:
            truth[a] = np.random.random() < 0.5
    for b in range(len(block_ptr) - 1):
        lo = block_ptr[b]
        truth[block_atoms[lo + np.random.randint(0, block_ptr[b + 1] - lo)]] = True
    return truth


@njit(cache=True)
def seed(s: int) -> None:
    """Seed numba's generator (separate from numpy's)."""
    np.random.seed(s)
