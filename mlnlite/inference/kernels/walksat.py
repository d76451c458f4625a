"""MaxWalkSAT with tabu, compiled (Kautz, Selman and Jiang 1997; tabu as in Alchemy).

One call runs up to ``n_flips`` moves from the current state and keeps the best
state seen *per connected component* (components are independent, so the best
global state is the union of each component's best); the Python driver calls
it in chunks so a time limit can be honoured and restarts can be made.

State, flips and block moves are the shared engine's
(:mod:`mlnlite.inference.kernels.engine`), the same as SampleSAT's and Gibbs's;
MaxWalkSAT's states carry no clique factors (its networks keep the pair clauses).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from mlnlite.inference.kernels.engine import block_partner, flip_atom, weight_at


@njit(cache=True)
def _eligible(lit: int, wc: float, truth: np.ndarray) -> bool:
    # A positive clause is fixed by making any literal true; a negative one
    # (costly because satisfied) only by falsifying one of its true literals.
    if wc > 0.0:
        return True
    return truth[abs(lit) - 1] == (lit > 0)


@njit(cache=True)
def mws_chunk(
    net: tuple,
    ws: tuple,
    blk: tuple,
    comp: tuple,
    n_flips: int,
    noise: float,
    tabu_length: int,
    last_flip: np.ndarray,
    step0: int,
    best_truth: np.ndarray,
) -> int:
    """Run at most ``n_flips`` MaxWalkSAT moves; return how many were made.

    Each move picks a random costly clause; with probability ``noise`` it flips
    a random eligible atom of it, otherwise the eligible atom whose (block-
    respecting) move lowers the cost most, skipping atoms flipped in the last
    ``tabu_length`` moves unless the move would beat the best cost of the
    atom's component. ``comp = (comp_of, comp_ptr, comp_atoms, comp_cost,
    best_comp_cost)``: per component its current and best cost, the best
    state being kept in ``best_truth`` (updated in place). Stops early at cost 0.
    """
    clause_ptr, clause_lits = net[0], net[1]
    truth = ws[0]
    costly, counters = ws[4], ws[6]
    comp_of, comp_ptr, comp_atoms, comp_cost, best_cc = comp
    step = step0
    for _ in range(n_flips):
        if counters[0] == 0:  # (no clique factors here: counters[1] stays 0)
            break
        c = costly[np.random.randint(0, counters[0])]
        lo = clause_ptr[c]
        hi = clause_ptr[c + 1]
        wc = weight_at(ws[1], ws[8], c)
        chosen = -1
        partner = -1
        d_chosen = 0.0
        if np.random.random() < noise:
            n_el = 0
            for j in range(lo, hi):
                if _eligible(clause_lits[j], wc, truth):
                    n_el += 1
            r = np.random.randint(0, n_el)
            for j in range(lo, hi):
                if _eligible(clause_lits[j], wc, truth):
                    if r == 0:
                        chosen = abs(clause_lits[j]) - 1
                        break
                    r -= 1
            d_chosen, partner = block_partner(chosen, net, ws, blk, False)
            if d_chosen == np.inf:
                step += 1
                continue
        else:
            best_d = np.inf
            ties = 0
            k = comp_of[abs(clause_lits[lo]) - 1]
            for j in range(lo, hi):
                lit = clause_lits[j]
                if not _eligible(lit, wc, truth):
                    continue
                a = abs(lit) - 1
                d, p = block_partner(a, net, ws, blk, True)
                if d == np.inf:
                    continue
                if step - last_flip[a] < tabu_length and not (
                    comp_cost[k] + d < best_cc[k] - 1e-9
                ):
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
            d_chosen = best_d
        if partner >= 0:
            flip_atom(partner, net, ws)
            flip_atom(chosen, net, ws)
            b = blk[0][chosen]
            blk[3][b] = chosen if truth[chosen] else partner
            last_flip[partner] = step
        else:
            flip_atom(chosen, net, ws)
        last_flip[chosen] = step
        step += 1
        k = comp_of[chosen]
        comp_cost[k] += d_chosen
        if comp_cost[k] < best_cc[k] - 1e-9:
            best_cc[k] = comp_cost[k]
            for i in range(comp_ptr[k], comp_ptr[k + 1]):
                best_truth[comp_atoms[i]] = truth[comp_atoms[i]]
    return step - step0


@njit(cache=True)
def component_costs(
    ws: tuple, net: tuple, comp_of: np.ndarray, n_comp: int
) -> np.ndarray:
    """Return the current cost of each component (costly clauses summed)."""
    clause_lits, clause_ptr = net[1], net[0]
    costly, counters = ws[4], ws[6]
    out = np.zeros(n_comp, dtype=np.float64)
    for i in range(counters[0]):
        c = costly[i]
        out[comp_of[abs(clause_lits[clause_ptr[c]]) - 1]] += abs(weight_at(ws[1], ws[8], c))
    return out


@njit(cache=True)
def descend(net: tuple, ws: tuple, blk: tuple, max_moves: int) -> int:
    """Make the best improving (block-respecting) move until none improves; return moves made.

    Steepest descent in the one-flip neighbourhood: MaxWalkSAT's walk always
    flips an atom of a costly clause, improving or not, so on networks whose
    every costly clause is expensive to repair (UW-CSE) it drifts far above a
    good start; descending first and polishing the best state found after the
    walk keeps the answer at least at the local minimum below its start.
    """
    n_atoms = len(ws[0])
    block_of = blk[0]
    delta = ws[3]
    made = 0
    while made < max_moves:
        best_d = -1e-9
        best_a = -1
        best_p = -1
        for a in range(n_atoms):
            if block_of[a] < 0:
                if delta[a] < best_d:  # (no clique factors: delta is the move's cost)
                    best_d = delta[a]
                    best_a = a
                    best_p = -1
            else:
                d, p = block_partner(a, net, ws, blk, True)
                if d < best_d:
                    best_d = d
                    best_a = a
                    best_p = p
        if best_a < 0:
            break
        if best_p >= 0:
            flip_atom(best_p, net, ws)
            flip_atom(best_a, net, ws)
            b = block_of[best_a]
            blk[3][b] = best_a if ws[0][best_a] else best_p
        else:
            flip_atom(best_a, net, ws)
        made += 1
    return made
