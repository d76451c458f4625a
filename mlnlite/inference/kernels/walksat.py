"""MaxWalkSAT with tabu, compiled (Kautz, Selman and Jiang 1997; tabu as in Alchemy).

One call runs up to ``n_flips`` moves from the current state and keeps the best
state seen; the Python driver calls it in chunks so a time limit can be honoured
and restarts can be made.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mlnlite.inference.kernels.engine import apply_move, block_partner


@njit(cache=True)
def _eligible(c: int, j: int, net: tuple, st: tuple) -> bool:
    # A positive clause is fixed by making any literal true; a negative one
    # (costly because satisfied) only by falsifying one of its true literals.
    lit = net[1][j]
    if st[1][c] > 0.0:
        return True
    return st[0][abs(lit) - 1] == (lit > 0)


@njit(cache=True)
def mws_chunk(
    net: tuple,
    st: tuple,
    blk: tuple,
    n_flips: int,
    noise: float,
    tabu_length: int,
    last_flip: np.ndarray,
    step0: int,
    best_truth: np.ndarray,
    best_cost: np.ndarray,
) -> int:
    """Run at most ``n_flips`` MaxWalkSAT moves; return how many were made.

    Each move picks a random costly clause; with probability ``noise`` it flips
    a random eligible atom of it, otherwise the eligible atom whose (block-
    respecting) move lowers the cost most, skipping atoms flipped in the last
    ``tabu_length`` moves unless the move would beat the best cost so far.
    ``best_truth``/``best_cost[0]`` are updated in place. Stops early at cost 0.
    """
    clause_ptr = net[0]
    truth, _, _, _, costly, _, counters, cost = st
    step = step0
    for _ in range(n_flips):
        if counters[0] == 0:
            break
        c = costly[np.random.randint(0, counters[0])]
        lo = clause_ptr[c]
        hi = clause_ptr[c + 1]
        chosen = -1
        partner = -1
        if np.random.random() < noise:
            n_el = 0
            for j in range(lo, hi):
                if _eligible(c, j, net, st):
                    n_el += 1
            r = np.random.randint(0, n_el)
            for j in range(lo, hi):
                if _eligible(c, j, net, st):
                    if r == 0:
                        chosen = abs(net[1][j]) - 1
                        break
                    r -= 1
            d, partner = block_partner(chosen, net, st, blk, False)
            if d == np.inf:
                step += 1
                continue
        else:
            best_d = np.inf
            ties = 0
            for j in range(lo, hi):
                if not _eligible(c, j, net, st):
                    continue
                a = abs(net[1][j]) - 1
                d, p = block_partner(a, net, st, blk, True)
                if d == np.inf:
                    continue
                tabu = step - last_flip[a] < tabu_length
                if tabu and not (cost[0] + d < best_cost[0] - 1e-9):
                    continue
                if d < best_d - 1e-12:
                    best_d = d
                    chosen = a
                    partner = p
                    ties = 1
                elif abs(d - best_d) <= 1e-12:
                    ties += 1
                    if np.random.randint(0, ties) == 0:
                        chosen = a
                        partner = p
            if chosen < 0:
                step += 1
                continue
        apply_move(chosen, partner, net, st, blk)
        last_flip[chosen] = step
        if partner >= 0:
            last_flip[partner] = step
        step += 1
        if cost[0] < best_cost[0] - 1e-9:
            best_cost[0] = cost[0]
            best_truth[:] = truth
    return step - step0
