"""MC-SAT with a SampleSAT inner sampler, compiled.

MC-SAT (Poon and Domingos 2006) is a slice sampler: from the current state it
selects every satisfied soft clause with probability ``1 - exp(-|w|)`` (a
clause with ``w < 0`` is read as the conjunction of its negated literals, which
is "satisfied" when all its literals are false), adds every hard clause, and
moves to a (near-)uniform sample of the states satisfying the selection.
SampleSAT (Wei, Erenrich and Selman 2004) draws that sample by mixing WalkSAT
moves, which reach solutions, with simulated-annealing moves at a fixed
temperature (heat-bath acceptance), which spread over them. Selected constraints are encoded as
engine weights ``+1`` (must be satisfied) and ``-1`` (every literal must be
false), so the engine's cost is the number of violated constraints.

**Clique factors.** A soft at-most-one clique (the pair clauses ``!a v !b`` of
weight ``w`` over atoms ``S``; see :mod:`mlnlite.inference.cliques`) is one
factor ``exp(-w t (t - 1) / 2)`` of ``t``, the number of true atoms of ``S``.
Slice sampling works with any factorisation: its auxiliary variable
``u ~ U(0, exp(-w t (t - 1) / 2))`` allows exactly the next states whose ``t'``
satisfies ``t' (t' - 1) / 2 <= t (t - 1) / 2 + E / w`` with ``E = -log(u / ...)``
exponential, i.e. "at most ``cap`` atoms of ``S`` true" (``cap >= max(t, 1)``).
So one exponential draw per clique replaces one coin per pair clause, and the
constraint is one engine clique in cap mode instead of ``|S| (|S| - 1) / 2``
clauses. The chain is a different MC-SAT chain with the same stationary
distribution (tested against exact marginals).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mlnlite.inference.kernels.engine import (
    apply_move,
    block_partner,
    init_block_true,
    move_cost,
    n_costly,
    random_state,
    reset,
)
from mlnlite.inference.kernels.gibbs import gibbs_chunk


def selection_model(soft_w: np.ndarray, hard: np.ndarray, clique_w: np.ndarray) -> tuple:
    """Return the fixed inputs of :func:`select_constraints`.

    ``(soft_w, hard, p_select, clique_w)``: each clause's soft weight (0 for hard
    ones), whether it is hard, its selection probability ``1 - exp(-|w|)``, and
    each clique's pair weight.
    """
    soft_w = np.ascontiguousarray(soft_w, dtype=np.float64)
    return (soft_w, np.ascontiguousarray(hard, dtype=np.bool_), -np.expm1(-np.abs(soft_w)),
            np.ascontiguousarray(clique_w, dtype=np.float64))


@njit(cache=True)
def clique_cap(t: int, w: float, size: int) -> int:
    """Draw the slice cap of a clique of pair weight ``w`` with ``t`` true atoms (see above)."""
    budget = t * (t - 1) / 2.0 - math.log(1.0 - np.random.random()) / w
    k = int((1.0 + math.sqrt(1.0 + 8.0 * budget)) / 2.0)
    while k * (k - 1) / 2.0 > budget:  # guard the float rounding of the root
        k -= 1
    while (k + 1) * k / 2.0 <= budget:
        k += 1
    return min(max(k, t, 1), size)


@njit(cache=True)
def select_constraints(net: tuple, st: tuple, model: tuple, refresh: bool) -> None:
    """Overwrite the engine weights and clique caps with one MC-SAT selection.

    With ``refresh`` the state's derived arrays are recomputed afterwards.
    """
    soft_w, hard, p_sel, clique_w = model
    w = st[1]
    rec = st[2]
    for c in range(len(soft_w)):
        if hard[c]:
            w[c] = 1.0
            continue
        wc = soft_w[c]
        if wc > 0.0:
            w[c] = 1.0 if rec[c, 0] > 0 and np.random.random() < p_sel[c] else 0.0
        elif wc < 0.0:
            w[c] = -1.0 if rec[c, 0] == 0 and np.random.random() < p_sel[c] else 0.0
        else:
            w[c] = 0.0
    cq = st[10]
    cq_ptr, cq_w, cq_cap, cq_t = cq[1], cq[3], cq[4], cq[5]
    for s in range(len(cq_t)):
        cq_w[s] = 1.0
        cq_cap[s] = clique_cap(cq_t[s], clique_w[s], cq_ptr[s + 1] - cq_ptr[s])
    if refresh:
        reset(net, st)


@njit(cache=True)
def restart_cliques(st: tuple, fixed: np.ndarray) -> None:
    """Give each capped clique a uniformly random configuration among those its cap allows.

    The restart's uniform start would put about half of each clique's atoms on,
    where the cap is mostly 1 (at most one advisor): the walk would spend its
    moves switching them off. Sampling the start uniformly among the clique's
    allowed configurations that keep the ``fixed`` atoms (:func:`force_units`)
    instead keeps the start uniform over the solutions of these constraints.
    """
    truth, cq = st[0], st[10]
    cq_ptr, cq_atoms, cq_cap = cq[1], cq[2], cq[4]
    for s in range(len(cq_ptr) - 1):
        lo = cq_ptr[s]
        k = cq_ptr[s + 1] - lo
        # The atoms free to choose first (the order of a clique's atoms means nothing).
        u = 0
        on = 0
        for i in range(k):
            a = cq_atoms[lo + i]
            if fixed[a]:
                on += truth[a]
            else:
                cq_atoms[lo + i] = cq_atoms[lo + u]
                cq_atoms[lo + u] = a
                u += 1
        room = cq_cap[s] - on
        if room >= u or room < 0:
            continue  # no constraint on the free atoms, or none can help
        # P(j more true) is proportional to C(u, j), j = 0..room (in logs: u may be large).
        top = -np.inf
        for j in range(room + 1):
            top = max(top, math.lgamma(u + 1) - math.lgamma(j + 1) - math.lgamma(u - j + 1))
        total = 0.0
        for j in range(room + 1):
            total += math.exp(math.lgamma(u + 1) - math.lgamma(j + 1)
                              - math.lgamma(u - j + 1) - top)
        r = np.random.random() * total
        n_on = room
        for j in range(room + 1):
            r -= math.exp(math.lgamma(u + 1) - math.lgamma(j + 1) - math.lgamma(u - j + 1) - top)
            if r < 0.0:
                n_on = j
                break
        # A uniformly random subset of n_on free atoms: partial Fisher-Yates.
        for i in range(n_on):
            j = lo + i + np.random.randint(0, u - i)
            tmp = cq_atoms[lo + i]
            cq_atoms[lo + i] = cq_atoms[j]
            cq_atoms[j] = tmp
        for i in range(u):
            truth[cq_atoms[lo + i]] = i < n_on


@njit(cache=True)
def _clique_walk_move(s: int, st: tuple, greedy: bool) -> int:
    # A WalkSAT move on a violated clique: switch one of its true atoms off (the
    # best one when greedy, ties at random; else a random one).
    truth, cq = st[0], st[10]
    cq_ptr, cq_atoms = cq[1], cq[2]
    chosen = -1
    best = np.inf
    seen = 0
    for k in range(cq_ptr[s], cq_ptr[s + 1]):
        a = cq_atoms[k]
        if not truth[a]:
            continue
        if greedy:
            d = move_cost(a, st)
            if d < best:
                best = d
                chosen = a
                seen = 1
            elif d == best:
                seen += 1
                if np.random.randint(0, seen) == 0:
                    chosen = a
        else:
            seen += 1
            if np.random.randint(0, seen) == 0:
                chosen = a
    return chosen


@njit(cache=True)
def samplesat(
    net: tuple,
    st: tuple,
    blk: tuple,
    moves: int,
    p_walk: float,
    noise: float,
    temperature: float,
    log: np.ndarray,
    stop_at_solution: bool,
    movable: np.ndarray,
    n_movable: int,
) -> int:
    """Run ``moves`` SampleSAT moves; end on the last solution visited.

    Returns the moves made when a solution was visited, else ``-1 - moves made``
    (so ``result >= 0`` says whether one was, and the caller can charge the
    moves to a budget).

    While some constraint is violated, a move is a WalkSAT move with probability
    ``p_walk`` (a random violated constraint; a random eligible atom with
    probability ``noise``, else the one violating fewest constraints), otherwise
    a simulated-annealing move at fixed temperature: a uniformly random atom of
    ``movable[:n_movable]`` (block-respecting) flips with probability
    ``1 / (1 + exp(delta / T))``. The caller leaves out of ``movable`` the atoms
    every solution agrees on (:func:`force_units`): their flips would only be
    undone.
    ``log`` (size >= 2 * moves) records flips since the last solution so the
    walk can be undone to it. With ``stop_at_solution`` it returns at the first
    solution (the walk from a random start).
    """
    clause_ptr, clause_lits = net[0], net[1]
    truth, w, costly, counters = st[0], st[1], st[4], st[6]
    cq_costly = st[10][6]
    n_atoms = len(truth)
    if n_atoms == 0:
        return 0  # nothing to sample (every atom fixed by evidence)
    found = n_costly(st) == 0
    if found and stop_at_solution:
        return 0
    n_log = 0
    made = 0
    for _ in range(moves):
        made += 1
        n_bad = n_costly(st)
        if n_bad > 0 and np.random.random() < p_walk:
            greedy = np.random.random() >= noise
            r = np.random.randint(0, n_bad)
            chosen = -1
            partner = -1
            if r >= counters[0]:
                chosen = _clique_walk_move(cq_costly[r - counters[0]], st, greedy)
            else:
                c = costly[r]
                lo = clause_ptr[c]
                hi = clause_ptr[c + 1]
                best_d = np.inf
                seen = 0
                for j in range(lo, hi):
                    lit = clause_lits[j]
                    a = abs(lit) - 1
                    if w[c] < 0.0 and truth[a] != (lit > 0):
                        continue
                    d, p = block_partner(a, net, st, blk, greedy)
                    if d == np.inf:
                        continue
                    seen += 1
                    if greedy:
                        if d < best_d or (d == best_d and np.random.randint(0, seen) == 0):
                            best_d = d
                            chosen = a
                            partner = p
                    elif np.random.randint(0, seen) == 0:
                        chosen = a
                        partner = p
            if chosen < 0:
                continue
        else:
            if n_movable == 0:
                continue
            chosen = movable[np.random.randint(0, n_movable)]
            d, partner = block_partner(chosen, net, st, blk, False)
            if d == np.inf:
                continue
            # Barker (heat-bath) acceptance: a move that changes nothing is taken
            # half the time, so the walk is aperiodic (Metropolis would always
            # take it, and an even number of moves would fix the flip parity).
            if np.random.random() * (1.0 + np.exp(min(d / temperature, 700.0))) >= 1.0:
                continue
        apply_move(chosen, partner, net, st, blk)
        log[n_log] = chosen
        n_log += 1
        if partner >= 0:
            log[n_log] = partner
            n_log += 1
        if n_costly(st) == 0:
            n_log = 0
            found = True
            if stop_at_solution:
                return made
        elif n_log >= len(log) - 2:
            n_log = 0  # (only without a solution so far: nothing to undo to)
    if n_costly(st) > 0 and found:
        for i in range(n_log - 1, -1, -1):
            apply_move(log[i], -1, net, st, blk)
        init_block_true(truth, blk)
    return made if found else -1 - made


@njit(cache=True)
def force_units(net: tuple, st: tuple, block_of: np.ndarray, movable: np.ndarray,
                fixed: np.ndarray) -> int:
    """Set the free atoms every solution of the selection agrees on (before the walk).

    A selected negative constraint (all its literals false) fixes each of its
    atoms, a selected unit clause its one atom; every solution has those
    values, so setting them keeps the start uniform over the rest and spares
    the walk most of its moves (on UW-CSE the selected ``!advisedBy`` units fix
    about 95% of the atoms). Atoms of blocks are left to the walk. Marks the
    atoms it sets in ``fixed``, writes the others to ``movable`` and returns
    their number.
    """
    clause_ptr, clause_lits = net[0], net[1]
    truth, w = st[0], st[1]
    fixed[:] = False
    for c in range(len(clause_ptr) - 1):
        wc = w[c]
        if wc == 0.0:
            continue
        lo = clause_ptr[c]
        hi = clause_ptr[c + 1]
        if wc < 0.0:
            for j in range(lo, hi):
                lit = clause_lits[j]
                a = abs(lit) - 1
                if block_of[a] < 0:
                    truth[a] = lit < 0
                    fixed[a] = True
        elif hi - lo == 1:
            lit = clause_lits[lo]
            a = abs(lit) - 1
            if block_of[a] < 0:
                truth[a] = lit > 0
                fixed[a] = True
    m = 0
    for a in range(len(truth)):
        if not fixed[a]:
            movable[m] = a
            m += 1
    return m


# Passes over all the clauses one MC-SAT step makes besides its SampleSAT moves
# (mcsat_chunk: selection, restart's units and reset, two syncs, a Gibbs sweep).
STEP_PASSES = 8


@njit(cache=True)
def mcsat_chunk(
    net: tuple,
    st: tuple,
    blk: tuple,
    model: tuple,
    n_steps: int,
    record: bool,
    moves: int,
    p_walk: float,
    noise: float,
    temperature: float,
    counts: np.ndarray,
    log: np.ndarray,
    restart: bool,
    max_walk: int,
    fallback: np.ndarray,
    movable: np.ndarray,
    tally: np.ndarray,
    gst: tuple,
    gblk: tuple,
    gibbs: tuple,
    sweeps: int,
    work_budget: int = -1,
) -> tuple[int, int]:
    """Run ``n_steps`` MC-SAT steps; when ``record``, add each sample's truth to ``counts``.

    Returns the steps completed and the work spent. ``work_budget >= 0`` caps the work of the call
    (SampleSAT moves, plus ``STEP_PASSES * n_atoms + 1`` per step for its passes
    over the clauses: selection, restart, resets, Gibbs sweep; a step that would
    overrun the cap is not started): the caller derives it from the time left
    (the kernel cannot read a clock), and a step it would overrun is abandoned
    with the previous state kept, so one call ends near the deadline even when
    one SampleSAT walk of a large network takes minutes. ``-1``: no cap.

    ``model`` comes from :func:`selection_model`. With ``restart`` each
    SampleSAT call starts from a uniformly random (block-respecting) state,
    walks to a solution of the selected constraints (at most ``max_walk``
    moves) and then makes its ``moves``: SampleSAT must sample near-uniformly
    among the solutions, and starting from the current state, which satisfies
    every selected constraint already, leaves near-deterministic models frozen
    where they are. When no solution is reached the step keeps the previous
    state (a valid MC-SAT move: the previous state satisfies the selection).

    ``moves < 0`` means ``max(100, atoms not fixed by the selection)``: one
    annealing proposal per atom that solutions can differ in, as the fixed
    ``max(100, n_atoms)`` gave every atom before the fixed ones were left out.
    ``tally[0]`` counts the steps without a solution, ``tally[1]`` the moves made.

    With ``sweeps > 0`` each step ends with that many Gibbs sweeps
    (:func:`~mlnlite.inference.kernels.gibbs.gibbs_chunk`) from the SampleSAT
    state, run on the soft-weighted state ``gst`` (blocks ``gblk``; ``gibbs =
    (free atoms, pairs, pair links, scratch)``), and the sample is the sweeps'
    result: both moves leave the distribution invariant, so their composition
    does too. One compiled loop, so a step costs no call from Python.
    """
    truth = st[0]
    n_atoms = len(truth)
    fixed = np.zeros(n_atoms, dtype=np.bool_)
    for a in range(n_atoms):
        movable[a] = a
    capped = work_budget >= 0
    spent = 0
    done = 0
    # A step's passes over every clause (selection, restart, resets, the Gibbs sweep)
    # in units of moves: one move reads an atom's clauses, so one pass over all the
    # literals costs about n_atoms moves.
    step_work = STEP_PASSES * n_atoms + 1
    for _ in range(n_steps):
        if capped and spent + step_work > work_budget:
            break
        spent += step_work
        if restart:
            select_constraints(net, st, model, False)
            fallback[:] = truth
            truth[:] = random_state(n_atoms, blk)
            m = force_units(net, st, blk[0], movable, fixed)
            restart_cliques(st, fixed)
            init_block_true(truth, blk)
            reset(net, st)
            k = moves if moves >= 0 else max(100, m)
            walk = max_walk
            if capped:
                walk = max(0, min(max_walk, work_budget - spent))
            r = samplesat(net, st, blk, walk, 1.0, noise, temperature, log, True,
                          movable, m)
            spent += r if r >= 0 else -1 - r
            # Cut short by the budget (the walk capped, or no work left for the
            # sampling moves): abandon the step, which is not a failed walk.
            cut = capped and ((r < 0 and walk < max_walk) or (r >= 0 and spent + k > work_budget))
            if cut:
                truth[:] = fallback
                init_block_true(truth, blk)
                reset(net, st)
                break
            if r >= 0:
                samplesat(net, st, blk, k, p_walk, noise, temperature, log, False, movable, m)
                tally[1] += k
                spent += k
            else:
                tally[0] += 1
                truth[:] = fallback
                init_block_true(truth, blk)
                reset(net, st)
        else:
            select_constraints(net, st, model, True)
            k = moves if moves >= 0 else max(100, n_atoms)
            if capped and spent + k > work_budget:
                break
            samplesat(net, st, blk, k, p_walk, noise, temperature, log, False, movable, n_atoms)
            tally[1] += k
            spent += k
        if sweeps > 0:
            _sync(net, st, gst, gblk)
            free, pairs, links, scratch = gibbs
            gibbs_chunk(net, gst, gblk, free, sweeps, False, scratch, scratch, pairs, links)
            _sync(net, gst, st, blk)
        if record:
            for a in range(n_atoms):
                if truth[a]:
                    counts[a] += 1.0
        done += 1
    return done, spent


@njit(cache=True)
def _sync(net: tuple, src: tuple, dst: tuple, dst_blk: tuple) -> None:
    # Copy src's truth into dst and refresh dst (its own weights and cliques).
    dst[0][:] = src[0]
    init_block_true(dst[0], dst_blk)
    reset(net, dst)
