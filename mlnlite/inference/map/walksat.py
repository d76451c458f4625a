"""MaxWalkSAT (Kautz, Selman and Jiang 1997) with Alchemy's tabu rule, over compiled kernels.

Defaults follow Alchemy's ``infer``: noise 0.5, tabu length 10, one try, hard
clauses weighted at the sum of the soft ``|w|`` plus 10. Moves respect blocks
(making an atom of a block true turns its partner off; making one false turns
the best other member on). The best state is kept per connected component,
so the answer combines each component's best. Each try first descends
steepest to a local minimum and its best state is polished the same way (the
walk alone drifts far above all-false on UW-CSE). The flip budget is per try;
the time limit covers all tries; the driver runs the kernel in chunks of
``chunk`` flips between clock checks.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mlnlite.grounding.components import component_labels
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import default_state, kernel_blocks, kernel_net, search_weights
from mlnlite.inference.budget import Budget
from mlnlite.inference.disk_state import (
    ChunkSizer,
    StateFiles,
    disk_component_labels,
    state_files_for,
)
from mlnlite.inference.kernels.engine import init_block_true, make_state, random_state
from mlnlite.inference.kernels.engine import seed as seed_kernels
from mlnlite.inference.kernels.walksat import component_costs, descend, mws_chunk


@dataclass(frozen=True)
class WalksatOutcome:
    """Best state over all tries and the search counters."""

    state: np.ndarray
    hard_violations: int
    cost: float
    flips: int
    tries: int
    timed_out: bool
    seconds: float
    descent_moves: int = 0


def solve_walksat(
    network: GroundNetwork,
    max_flips: int = 1_000_000,
    tries: int = 1,
    noise: float = 0.5,
    tabu_length: int = 10,
    seed: int = 0,
    time_limit: float | None = None,
    init: np.ndarray | None = None,
    hard_weight: float | None = None,
    chunk: int = 200_000,
    progress: Callable[[int], None] | None = None,
    descent: bool = True,
    budget: Budget | None = None,
    max_memory: float | None = None,
) -> WalksatOutcome:
    """Run MaxWalkSAT and return the best state found.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    max_flips : int, default 1_000_000
        Flip budget of each try (Alchemy's ``-mwsMaxSteps``).
    tries : int, default 1
        Restarts; the first try starts from ``init`` when given (else all
        false, each block's first atom true), the others from uniformly random
        block-respecting states.
    noise : float, default 0.5
        Probability of a random instead of a greedy move.
    tabu_length : int, default 10
        Moves during which a flipped atom may not flip back (unless it improves
        on the best cost).
    seed : int, default 0
        Seed of the kernel's random generator.
    time_limit : float, optional
        Seconds for all tries together.
    init : numpy.ndarray, optional
        Start state of the first try (must respect the blocks).
    hard_weight : float, optional
        Weight of hard clauses; default sum of soft ``|w|`` + 10.
    chunk : int, default 200_000
        Flips per kernel call between clock checks.
    progress : callable, optional
        Called with the number of flips made after each chunk.
    descent : bool, default True
        Descend steepest to a one-flip local minimum before each try's walk and
        again from its best state after it (not counted in ``max_flips``).
    budget : Budget, optional
        Shared deadline and stop request (Ctrl-C), checked between chunks.
    max_memory : float, optional
        For a network on disk: the resident set the walk keeps under (default
        the grounder's memory budget); its state's per-clause arrays are then
        file-backed (:mod:`mlnlite.inference.disk_state`), same results.

    Returns
    -------
    WalksatOutcome
        Ranked by (broken hard clauses, cost): the best over tries.
    """
    t0 = time.perf_counter()
    deadline = None if time_limit is None else t0 + time_limit

    def late() -> bool:
        # The whole call's budget (not this phase's slice) decides whether to start.
        if budget is not None:
            return budget.expired()
        return deadline is not None and time.perf_counter() > deadline

    start = default_state(network) if init is None else np.asarray(init, np.bool_).copy()

    def unstarted() -> WalksatOutcome:
        # The time ran out while setting up (each set-up pass is linear in the
        # clauses, seconds on millions): the start state is the answer, unwalked.
        state = start.astype(bool)
        return WalksatOutcome(state, len(network.hard_violations(state)), network.cost(state),
                              0, 0, True, time.perf_counter() - t0, 0)

    net = kernel_net(network)
    if late():
        return unstarted()
    # A network on disk: the state's big arrays on disk too, resident pages
    # dropped between short chunks once the process nears ``max_memory``.
    store = state_files_for(network, max_memory)
    try:
        return _walk(network, net, store, start, late, unstarted, t0, deadline, max_flips,
                     tries, noise, tabu_length, seed, hard_weight, chunk, progress, descent,
                     budget)
    finally:
        if store is not None:
            store.close()


def _walk(network: GroundNetwork, net: tuple, store: StateFiles | None, start: np.ndarray,
          late: Callable[[], bool], unstarted: Callable[[], WalksatOutcome], t0: float,
          deadline: float | None, max_flips: int, tries: int, noise: float, tabu_length: int,
          seed: int, hard_weight: float | None, chunk: int,
          progress: Callable[[int], None] | None, descent: bool,
          budget: Budget | None) -> WalksatOutcome:
    alloc = None if store is None else store.alloc
    w = search_weights(network, hard_weight)
    seed_kernels(int(seed) % (2**32))
    n_comp, labels = (component_labels(network) if store is None
                      else disk_component_labels(network, store))
    if late():
        return unstarted()
    comp_of = labels.astype(np.int32)
    order = np.argsort(comp_of, kind="stable").astype(np.int32)
    comp_ptr = np.concatenate([[0], np.cumsum(np.bincount(comp_of, minlength=n_comp))])
    comp_atoms = order
    best: tuple[int, float, np.ndarray] | None = None
    flips = 0
    descents = 0
    timed_out = False
    done_tries = 0
    for t in range(max(1, tries)):
        blk = kernel_blocks(network)
        truth = start.copy() if t == 0 else random_state(network.n_atoms, blk)
        init_block_true(truth, blk)
        if store is not None:
            store.renew()
        st = make_state(truth, w, net, alloc=alloc)
        if descent:
            descents += descend(net, st, blk, network.n_atoms)
        best_truth = st[0].copy()
        cc = component_costs(st, net, comp_of, n_comp)
        comp = (comp_of, comp_ptr, comp_atoms, cc, cc.copy())
        last_flip = np.full(network.n_atoms, -(10**9), dtype=np.int64)
        step = 0
        sizer = None if store is None else ChunkSizer(chunk)
        while step < max_flips:
            n = min(chunk if sizer is None else sizer.next(), max_flips - step)
            t_chunk = time.perf_counter()
            made = mws_chunk(
                net, st, blk, comp, n, noise, tabu_length, last_flip, step, best_truth
            )
            if sizer is not None and store is not None:
                sizer.done(made, time.perf_counter() - t_chunk)
                store.release()
            step += made
            flips += made
            if progress is not None:
                progress(made)
            if made < n:  # cost 0 reached
                break
            if (deadline is not None and time.perf_counter() > deadline) or (
                budget is not None and budget.expired()
            ):
                timed_out = True
                break
        done_tries += 1
        if descent:  # polish: the walk's best state, then down to a local minimum
            init_block_true(best_truth, blk)
            if store is not None:
                store.renew()
            st = make_state(best_truth, w, net, alloc=alloc)
            descents += descend(net, st, blk, network.n_atoms)
            best_truth = st[0]
        state = best_truth.astype(bool)
        key = (len(network.hard_violations(state)), network.cost(state))
        if best is None or key < best[:2]:
            best = (key[0], key[1], state)
        if timed_out or (key[0] == 0 and key[1] == 0.0):
            break
    assert best is not None
    return WalksatOutcome(
        best[2], best[0], best[1], flips, done_tries, timed_out, time.perf_counter() - t0,
        descents,
    )

