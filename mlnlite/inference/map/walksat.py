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

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import (
    SETUP_PASSES,
    default_state,
    kernel_blocks,
    kernel_memory_estimate,
    kernel_net,
    search_weights,
    soft_total,
)
from mlnlite.inference.budget import Budget
from mlnlite.inference.disk_order import atom_ordered_net, weight_codes
from mlnlite.inference.disk_state import (
    ChunkSizer,
    disk_component_labels,
    on_disk,
    state_files_for,
)
from mlnlite.inference.kernels.components import atom_components
from mlnlite.inference.kernels.components import warm_up as warm_up_labels
from mlnlite.inference.kernels.engine import init_block_true, make_state, random_state
from mlnlite.inference.kernels.engine import seed as seed_kernels
from mlnlite.inference.kernels.walksat import component_costs, descend, mws_chunk
from mlnlite.inference.scores import score

# Bytes per atom of the driver's own arrays (labels, component order, blocks, tabu
# clock, best and start states) and per clause of a score's masks (scores.score).
WALKSAT_BYTES_PER_ATOM = 48
SCORE_BYTES_PER_CLAUSE = 6

# Flips of the first kernel call of a try, and the seconds each later call aims at
# (the clock is read between calls; a flip's cost varies with the atom's clauses).
FIRST_CHUNK = 1_000
CHUNK_SECONDS = 0.05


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
    skipped: str = ""  # why the walk did not start, when a set-up pass could not fit


def walksat_memory_estimate(network: GroundNetwork) -> float:
    """Return the bytes :func:`solve_walksat` allocates on ``network``, before allocating.

    The kernels' occurrence lists and one engine state (priced from their arrays'
    dtypes, :func:`~mlnlite.inference.arrays.kernel_memory_estimate`: the
    polishing descent's state replaces the walk's), the per-atom bookkeeping
    (components, blocks, tabu clock, best state) and the masks of a state's score.
    """
    in_ram = WALKSAT_BYTES_PER_ATOM * network.n_atoms + SCORE_BYTES_PER_CLAUSE * network.n_clauses
    if on_disk(network):
        # The occurrence lists are the file's and the state's per-clause arrays are
        # file-backed (mlnlite.inference.disk_state): only the per-atom part stays in RAM.
        return in_ram
    return kernel_memory_estimate(network, states=1) + in_ram


def check_walksat_memory(network: GroundNetwork, max_memory: float | None) -> None:
    """Refuse MaxWalkSAT, before it allocates, when its estimate is above the memory budget."""
    from mlnlite.grounding.memory import check_memory, memory_limit

    # Over a network on disk the process's resident set is mostly the file's pages,
    # which disk_state drops as the process nears the budget; what the walk adds
    # for good is its per-atom state, so that alone must fit.
    if on_disk(network) and walksat_memory_estimate(network) <= memory_limit(max_memory)[0]:
        return
    origin = ""
    if network.n_clauses and len(network.origin_text):
        counts = np.bincount(network.clause_origin, minlength=len(network.origin_text))
        top = int(counts.argmax())
        if top < len(network.origin_text):
            origin = (f"; {counts[top]:,} of them ground from `{network.origin_text[top]}`")
    check_memory(
        walksat_memory_estimate(network), max_memory,
        f"MaxWalkSAT over {network.n_clauses:,} ground clauses ({len(network.clause_lits):,} "
        f"literals{origin})",
        "add evidence or make predicates closed-world (-cw) so fewer groundings remain, use "
        "--lazy (cutting-plane inference grounds only the clauses the state needs), or raise "
        "--max-memory if the machine has the memory",
    )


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

    def left() -> float:
        if budget is not None:
            return budget.remaining()
        return float("inf") if deadline is None else deadline - time.perf_counter()

    start = default_state(network) if init is None else np.asarray(init, np.bool_).copy()
    why: list[str] = []

    def unstarted() -> WalksatOutcome:
        # The time ran out, or could not cover a set-up pass (each linear in the
        # literals, seconds on millions under load): the start state, unwalked.
        state = start.astype(bool)
        got = score(network, state, between)
        return WalksatOutcome(state, got.hard_rows, got.cost, 0, 0, True,
                              time.perf_counter() - t0, 0, why[0] if why else "")

    def cannot_cover(what: str, seconds: float) -> bool:
        # A set-up pass is not cut once started: start it only if the time left covers it.
        if seconds <= left():
            return False
        why.append(f"the time left ({max(left(), 0.0):.1f} s) could not cover {what} "
                   f"(about {seconds:.1f} s on {len(network.clause_lits):,} literals)")
        return True

    check_walksat_memory(network, None if budget is None else budget.max_memory)
    # A network on disk: the state's big arrays on disk too, resident pages
    # dropped between short chunks once the process nears ``max_memory``.
    store = state_files_for(network, max_memory)
    alloc = None if store is None else store.alloc
    between = None if store is None else store.release
    try:
        warm_up_labels()  # loading the kernels is not the pass the clock measures
        t_lab = time.perf_counter()
        # compiled, in chunks between clock checks (a disk network's pages dropped between them)
        labelled = (atom_components(network, stop=late) if store is None
                    else disk_component_labels(network, store, stop=late))
        if labelled is None or late():
            return unstarted()
        per_literal = (time.perf_counter() - t_lab) / max(len(network.clause_lits), 1)
        n_comp, labels = labelled
        if store is not None:  # each set-up phase starts with the last one's pages out:
            store.release(force=True)  # its per-atom arrays then land under the budget
        if cannot_cover("MaxWalkSAT's occurrence lists", SETUP_PASSES["occurrences"] * per_literal
                        * len(network.clause_lits)):
            return unstarted()
        t_net = time.perf_counter()
        clause_order = None
        if store is None:
            net = kernel_net(network)
        else:  # clauses in atom order, renumbered (mlnlite.inference.disk_order): same moves
            net, clause_order = atom_ordered_net(network, store.alloc_kept, store.release)
            store.release(force=True)
        t_net = time.perf_counter() - t_net
        state_seconds = SETUP_PASSES["state"] / SETUP_PASSES["occurrences"] * t_net
        if late() or cannot_cover("MaxWalkSAT's state", state_seconds):
            return unstarted()
        if store is None:
            w = search_weights(network, hard_weight)
        else:  # the same values as codes in atom order, in pieces (10^8 clauses: 0.1 GB)
            hw = float(hard_weight) if hard_weight is not None else (
                10.0 if network.n_hard == 0 else soft_total(network) + 10.0)  # (no pass unneeded)
            w = weight_codes(network.n_clauses, lambda lo, hi: np.where(
                network.hard[lo:hi], hw * network.multiplicity[lo:hi],
                network.weights[lo:hi]).astype(np.float64), clause_order, store.alloc_kept,
                store.release)
            store.release(force=True)
        seed_kernels(int(seed) % (2**32))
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
            if t > 0 and (late() or cannot_cover("another try's state", state_seconds)):
                break
            blk = kernel_blocks(network)
            truth = start.copy() if t == 0 else random_state(network.n_atoms, blk)
            init_block_true(truth, blk)
            t_state = time.perf_counter()
            if store is not None:
                store.renew()
            st = make_state(truth, w, net, alloc=alloc, between=between, order=clause_order)
            if store is not None:  # the set-up's pages out before the walk's per-atom arrays
                store.release(force=True)
            state_seconds = time.perf_counter() - t_state  # measured: the next ones are alike
            if descent:
                made, stopped = _descend_in_time(net, st, blk, network.n_atoms, late)
                descents += made
                timed_out = timed_out or stopped
            best_truth = st[0].copy()
            cc = component_costs(st, net, comp_of, n_comp)
            comp = (comp_of, comp_ptr, comp_atoms, cc, cc.copy())
            last_flip = np.full(network.n_atoms, -(10**9), dtype=np.int64)
            if store is not None:
                store.release(force=True)
            step = 0
            piece = min(chunk, FIRST_CHUNK)  # flips per call, grown to ~CHUNK_SECONDS each
            sizer = None if store is None else ChunkSizer(chunk)
            while step < max_flips and not timed_out:
                n = min(piece if sizer is None else sizer.next(), max_flips - step)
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
                if (deadline is not None and time.perf_counter() > deadline) or late():
                    timed_out = True  # this phase's share of the time, or the whole budget
                    break
                took = time.perf_counter() - t_chunk
                piece = int(min(chunk, max(1, piece * min(4.0, CHUNK_SECONDS / max(took, 1e-6)))))
            done_tries += 1
            if descent and not late() and not cannot_cover("the polishing descent's state",
                                                            state_seconds):
                # polish: the walk's best state, then down to a local minimum
                init_block_true(best_truth, blk)
                st = None  # one state at a time (its arrays are as long as the literals)
                if store is not None:
                    store.renew()
                st = make_state(best_truth, w, net, alloc=alloc, between=between,
                                order=clause_order)
                made, stopped = _descend_in_time(net, st, blk, network.n_atoms, late)
                descents += made
                timed_out = timed_out or stopped
                best_truth = st[0]
            state = best_truth.astype(bool)
            got = score(network, state, between)
            key = (got.hard_rows, got.cost)
            if best is None or key < best[:2]:
                best = (key[0], key[1], state)
            if timed_out or (key[0] == 0 and key[1] == 0.0):
                break
        if best is None:
            return unstarted()
        return WalksatOutcome(
            best[2], best[0], best[1], flips, done_tries, timed_out, time.perf_counter() - t0,
            descents, why[0] if why else "",
        )
    finally:
        if store is not None:
            store.close()


def _descend_in_time(net: tuple, st: tuple, blk: tuple, n_atoms: int,
                     late: Callable[[], bool]) -> tuple[int, bool]:
    """Steepest descent (at most ``n_atoms`` moves) in calls of ~CHUNK_SECONDS; (moves, timed out).

    Each move scans every atom, so one uncut descent on a large frustrated
    network ran for minutes past any deadline.
    """
    made = 0
    piece = 1
    while made < n_atoms:
        t = time.perf_counter()
        want = min(piece, n_atoms - made)
        got = descend(net, st, blk, want)
        made += got
        if got < want:
            return made, False
        if late():
            return made, True
        took = time.perf_counter() - t
        piece = int(max(1, piece * min(4.0, CHUNK_SECONDS / max(took, 1e-6))))
    return made, False

