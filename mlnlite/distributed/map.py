"""Partitioned MAP (Tuffy-style): MaxWalkSAT per part, Gauss-Seidel rounds over the colours.

Every round visits the colours of the part graph in turn; the parts of one
colour share no clause, so they are solved at the same time, each by the
project's MaxWalkSAT (:func:`~mlnlite.inference.map.walksat.solve_walksat`) on
its clauses conditioned on the current values of its boundary atoms
(:func:`~mlnlite.distributed.parts.condition`), starting from its current
state; a part small enough to enumerate (at most 4,096 worlds) is solved
exactly instead. A part keeps its new state only when it is strictly better
(fewer broken hard clauses, then lower cost) under that boundary; since the
clauses the boundary decides cost the same either way, the whole network's
cost never rises from one colour to the next.

Rounds on one partition stop when a round no longer lowers the whole
network's cost: then no part can improve given its boundary, yet a move that
needs atoms of two parts at once may still lower it (on UW-CSE theory,
swapping ``advisedBy(a, b)`` for ``advisedBy(b, a)`` across a cut: 40 where
MaxWalkSAT on the whole network finds 31). So the run alternates *phases*
between the partition and a second one whose METIS weights make cutting the
first one's cut clauses expensive
(:func:`~mlnlite.distributed.partition.shifted_partition`), so that those
moves are one part's there; it stops when a phase (after the first) improves
nothing, i.e. no part of either partition improves alone, at the round limit
(over all phases), or at the time limit / Ctrl-C (then the best state so far
is returned marked partial). The seeds are per round (over all phases) and
part, so a run is the same for a seed.

Each part's state stays on its worker (its slot: :func:`state_start`,
:func:`state_step`): a call receives the part's boundary values and returns
the values of its atoms other parts read and the change of its conditioned
cost, which is the whole network's change (the clauses the boundary decides
cost the same either way), so the driver follows the cost without the states.
The states come to the driver at the end.

The answer is re-scored on the whole network. Block coordinate descent stops
at a state no single part can improve given its neighbours, which need not be
the optimum: the result never claims optimality (``optimal`` False, lower
bound 0, ``stats["optimality"] == "not proved"``).
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mlnlite.distributed.partition import Partition, partition_network, shifted_partition
from mlnlite.distributed.parts import PartNetwork, build_parts, condition, export_atoms
from mlnlite.distributed.workers import (
    CHECKPOINT_ROUNDS,
    Traffic,
    default_workers,
    make_executor,
)
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget
from mlnlite.inference.results import MapResult


@dataclass(frozen=True)
class RoundReport:
    """Progress after one colour or round (passed to ``progress``)."""

    round: int
    parts_done: int
    n_parts: int
    cost: float
    hard_violations: int
    seconds: float

    def line(self) -> str:
        """Return the progress line the command line prints."""
        hv = f", {self.hard_violations} hard broken" if self.hard_violations else ""
        return (f"round {self.round}: {self.parts_done}/{self.n_parts} parts done, "
                f"cost {self.cost:.6g}{hv} ({self.seconds:.1f} s)")


def part_seed(seed: int, round_: int, part: int) -> int:
    """Return the kernel seed of one part in one round (the same wherever it runs)."""
    return zlib.crc32(f"{seed}:{round_}:{part}".encode()) & 0x7FFFFFFF


def _solve(part: PartNetwork, boundary_values: np.ndarray, current: np.ndarray,
           max_flips: int, seed: int, time_limit: float | None,
           exact: bool, restart: bool = False
           ) -> tuple[np.ndarray, bool, tuple[int, float], tuple[int, float]]:
    """Return the part's new state, whether it improved, and its old and new scores.

    ``restart``: besides the search from the part's current state, a second one
    from the part's default state (all false, each block's first atom true), as
    a single-process MaxWalkSAT starts; the better of the two is the candidate.
    A search from a deep local optimum often stays in it (UW-CSE systems: from
    the state the rounds reach, MaxWalkSAT on the whole network with 259,200
    flips stays at 201, where a part's search from the default state finds the
    swap worth 5).
    """
    from mlnlite.inference.map.walksat import solve_walksat
    from mlnlite.inference.small import is_small, small_map

    net, _, _ = condition(part, boundary_values)
    current = np.asarray(current, dtype=bool)
    cand = None
    if exact and net.n_atoms and is_small(net):
        res = small_map(net)
        cand = None if res is None else res.state
    new = None
    if cand is None:
        starts = [current, None] if restart else [current]
        for k, start in enumerate(starts):
            out = solve_walksat(net, max_flips=max_flips, seed=seed if k == 0 else
                                zlib.crc32(f"restart:{seed}".encode()) & 0x7FFFFFFF,
                                init=start, time_limit=time_limit)
            score = (len(net.hard_violations(out.state)), float(net.cost(out.state)))
            if new is None or _better(score, new):
                cand, new = out.state, score
    old = (len(net.hard_violations(current)), float(net.cost(current)))
    if new is None:
        new = (len(net.hard_violations(cand)), float(net.cost(cand)))
    better = new[0] < old[0] or (new[0] == old[0] and new[1] < old[1] - 1e-9)
    return (np.asarray(cand, bool) if better else current), better, old, new


def solve_part(part: PartNetwork, boundary_values: np.ndarray, current: np.ndarray,
               max_flips: int, seed: int, time_limit: float | None,
               exact: bool, restart: bool = False) -> tuple[np.ndarray, bool]:
    """Return ``(the part's new state, whether it improved)`` given its boundary.

    A pure function of its arguments (the stateless form of :func:`state_step`).
    """
    state, better, _, _ = _solve(part, boundary_values, current, max_flips, seed,
                                 time_limit, exact, restart)
    return state, better


def state_start(part: PartNetwork, slot: dict, state: np.ndarray, export: np.ndarray) -> int:
    """Keep a part's start state and which of its atoms others read, in its slot (worker)."""
    slot.update(state=np.array(state, dtype=bool), export=np.asarray(export, np.int64))
    return len(state)


def state_step(part: PartNetwork, slot: dict, boundary_values: np.ndarray, max_flips: int,
               seed: int, time_limit: float | None,
               exact: bool, restart: bool = False) -> tuple[np.ndarray, bool, int, float]:
    """Solve a part from its kept state given its boundary; runs on the part's worker.

    Returns the values of the atoms other parts read, whether the part improved,
    and the change of hard clauses broken and of cost (zero when it did not).
    """
    state, better, old, new = _solve(part, boundary_values, slot["state"], max_flips, seed,
                                     time_limit, exact, restart)
    slot["state"] = state
    dh, dc = (new[0] - old[0], new[1] - old[1]) if better else (0, 0.0)
    return state[slot["export"]], better, int(dh), float(dc)


def state_of(part: PartNetwork, slot: dict) -> np.ndarray:
    """Return a part's kept state (the end of a run)."""
    return slot["state"]


def _score(network: GroundNetwork, state: np.ndarray) -> tuple[int, float]:
    return int(len(network.hard_violations(state))), float(network.cost(state))


@dataclass
class _Run:
    """A partitioned MAP run's state across its phases (one partition each)."""

    state: np.ndarray
    now: list  # [hard clauses broken, cost] of the whole network, followed by the parts
    history: list
    rounds: int = 0
    phases: int = 0
    partial: bool = False
    improved_parts: int = 0
    executor_name: str = "local"
    n_workers: int = 0
    traffic: Traffic = field(default_factory=Traffic)

    @property
    def traffic_stats(self) -> dict[str, object]:
        t = self.traffic
        return {"bytes_sent": t.sent, "bytes_received": t.received,
                "bytes_of_parts": t.setup_sent, "checkpoints": t.checkpoints,
                "checkpoint_bytes": t.checkpoint_received,
                "worker_compute_seconds": t.compute_seconds, **t.rounds_summary()}


def _better(new: tuple[int, float], old: tuple[int, float]) -> bool:
    return new[0] < old[0] or (new[0] == old[0] and new[1] < old[1] - 1e-9)


def _phase(network: GroundNetwork, partition: Partition, run: _Run, *, backend: str,
           workers: int | None, address: str | None, max_restarts: int, max_rounds: int,
           max_flips: int, exact_parts: bool, restarts: bool, seed: int, budget: Budget,
           progress: Callable[[RoundReport], None] | None,
           on_round: Callable[[int, object], None] | None, t0: float) -> bool:
    """Run Gauss-Seidel rounds on one partition until a round improves nothing.

    Updates ``run`` (the whole state at the end, rounds, cost); returns whether
    any round of the phase lowered the whole network's cost.
    """
    parts = build_parts(network, partition)
    exports = export_atoms(parts, network.n_atoms)
    executor = make_executor(backend, parts, workers=workers, address=address,
                             colour=partition.colour, max_restarts=max_restarts)
    run.traffic.setup_sent += executor.traffic.setup_sent
    executor.traffic = run.traffic  # one account over the phases
    run.executor_name, run.n_workers = executor.name, max(run.n_workers, executor.n_workers)
    colours = [np.flatnonzero(partition.colour == c) for c in range(partition.n_colours)]
    state = run.state
    improved = False
    interrupted = False
    try:
        executor.map(state_start, [(p.part, (state[p.atoms], exports[p.part])) for p in parts],
                     stateful=True)
        executor.traffic.begin_rounds()
        # ``state`` holds every part's current values of the atoms others read (the
        # rest is stale until the end); ``now`` follows the whole network's score by
        # the parts' changes, exact since the parts of a colour share no clause.
        now = run.now
        score = (now[0], now[1])
        while run.rounds < max_rounds:
            r = run.rounds
            if budget.expired():
                run.partial = True
                break
            if on_round is not None:
                on_round(r, executor)
            t_round = time.perf_counter()
            done = 0
            for members in colours:
                if budget.expired():  # a stop (Ctrl-C) or the deadline between colours
                    run.partial = True
                    break
                left = budget.remaining()
                tl = None if left == float("inf") else max(left, 1e-3)
                calls = [(int(p), (state[parts[p].boundary], int(max_flips),
                                   part_seed(seed, r, int(p)), tl, bool(exact_parts),
                                   bool(restarts)))
                         for p in members]
                results = executor.map(state_step, calls, poll=budget.expired, stateful=True)
                for p, res in zip(members, results, strict=True):
                    if res is None:  # given up at the deadline: the part keeps its state
                        run.partial = True
                        continue
                    exported, better, dh, dc = res
                    state[parts[p].atoms[exports[p]]] = exported
                    run.improved_parts += int(better)
                    now[0] += dh
                    now[1] += dc
                    done += 1
                if progress is not None:
                    progress(RoundReport(r + 1, done, partition.n_parts, now[1], now[0],
                                         time.perf_counter() - t0))
                if run.partial:
                    break
            executor.traffic.close_round(time.perf_counter() - t_round)
            run.rounds = r + 1
            new_score = (now[0], now[1])
            run.history.append(new_score[1])
            if run.partial:
                break
            gained = _better(new_score, score)
            score = new_score
            if not gained:
                break
            improved = True
            if run.rounds % CHECKPOINT_ROUNDS == 0:
                executor.checkpoint()
    except KeyboardInterrupt:
        interrupted = True
    except BaseException:  # a lost worker: nothing to fetch
        executor.close()
        raise
    try:
        # The parts' states, once per phase: the next partition starts from them, and
        # the answer is re-scored on the whole network.
        for p, st in zip(parts, executor.map(state_of, [(p.part, ()) for p in parts],
                                             stateful=True), strict=True):
            state[p.atoms] = st
    finally:
        executor.close()
    if interrupted:
        raise KeyboardInterrupt
    return improved


def partitioned_map(
    network: GroundNetwork,
    *,
    backend: str = "ray",
    workers: int | None = None,
    address: str | None = None,
    max_part_atoms: int | None = None,
    parts_per_worker: int = 2,
    partition: Partition | None = None,
    max_rounds: int = 50,
    max_flips: int = 100_000,
    exact_parts: bool = True,
    init: np.ndarray | None = None,
    seed: int = 0,
    budget: Budget | None = None,
    progress: Callable[[RoundReport], None] | None = None,
    on_round: Callable[[int, object], None] | None = None,
    max_restarts: int = 2,
    alternate: bool = True,
    restarts: bool = True,
) -> MapResult:
    """Return a MAP state of ``network`` found part by part on workers.

    Parameters
    ----------
    network : GroundNetwork
        The whole network (in memory or on disk).
    backend : {"ray", "local"}, default "ray"
        Ray actors, or this process (same answer, for tests and machines without Ray).
    workers : int, optional
        Ray actors (default: the CPUs of the Ray cluster).
    address : str, optional
        A Ray cluster's address; None starts a local Ray.
    max_part_atoms : int, optional
        Most atoms per part (default: a share of the network such that there are
        ``parts_per_worker`` parts per worker).
    parts_per_worker : int, default 2
        Parts per worker when ``max_part_atoms`` is not given.
    partition : Partition, optional
        A partition made before (:func:`~mlnlite.distributed.partition.partition_network`).
    max_rounds : int, default 50
        Most Gauss-Seidel rounds (over all phases).
    max_flips : int, default 100_000
        MaxWalkSAT flips per part per round.
    exact_parts : bool, default True
        Enumerate parts of at most 4,096 worlds instead of searching.
    init : numpy.ndarray, optional
        Start state (default all false, each block's first atom true).
    seed : int, default 0
        Seed of every part's search (per part and round).
    budget : Budget, optional
        Deadline and Ctrl-C stop; the best state so far is returned, marked partial.
    progress : callable, optional
        Receives a :class:`RoundReport` after every colour.
    on_round : callable, optional
        Called with ``(round, executor)`` before each round (tests kill a worker here).
    max_restarts : int, default 2
        Restarts of a dead Ray worker before the run stops.
    alternate : bool, default True
        When the partition cuts clauses, alternate with a second partition that
        avoids cutting them (:func:`~mlnlite.distributed.partition.shifted_partition`)
        whenever a phase's rounds stop improving; stop when a phase improves nothing.
        False: one partition, stopping after the first round without improvement
        (and no restarts: the rule before Session 7).
    restarts : bool, default True
        Each part's MaxWalkSAT also searches from the part's default state, not
        only from its current one, and keeps the better (twice the flips per call).

    Returns
    -------
    MapResult
        Re-scored on the whole network; ``optimal`` is False (``stats["optimality"]``
        says ``"not proved"``), ``stats["partial"]`` True when stopped early.
    """
    t0 = time.perf_counter()
    budget = budget or Budget(None)
    n_workers = default_workers(backend, workers, address)
    size = max_part_atoms or max(1, -(-network.n_atoms // (n_workers * parts_per_worker)))
    min_parts = 1 if max_part_atoms else n_workers * parts_per_worker
    if partition is None:
        partition = partition_network(network, size, min_parts=min_parts, seed=seed)
    partitions = [partition]
    if alternate and partition.n_cut_clauses:
        partitions.append(shifted_partition(network, partition, max(
            size, int(partition.part_atoms.max())), min_parts=partition.n_parts, seed=seed))
    from mlnlite.inference.arrays import default_state

    state = default_state(network) if init is None else np.asarray(init, bool).copy()
    score = _score(network, state)
    history = [score[1]]
    run = _Run(state=state, now=list(score), history=history)
    try:
        # Phases alternate between the partitions; each runs Gauss-Seidel rounds until
        # a round improves nothing. A phase that improves nothing (after the first) leaves
        # a state no part of either partition can improve: the search stops there.
        phase = 0
        while True:
            p = partitions[phase % len(partitions)]
            improved = _phase(network, p, run, backend=backend, workers=workers,
                              address=address, max_restarts=max_restarts,
                              max_rounds=max_rounds, max_flips=max_flips,
                              exact_parts=exact_parts, restarts=restarts and alternate,
                              seed=seed, budget=budget,
                              progress=progress, on_round=on_round, t0=t0)
            run.phases += 1
            if run.partial or run.rounds >= max_rounds or len(partitions) == 1:
                break
            if not improved and phase > 0:
                break
            phase += 1
    except KeyboardInterrupt:
        run.partial = True
        budget.stop()
    state, rounds, partial = run.state, run.rounds, run.partial
    hv, cost = _score(network, state)
    converged = not partial and rounds < max_rounds
    stats: dict[str, object] = {
        "solver": f"partitioned-walksat ({run.executor_name})",
        "optimality": "not proved",
        "rounds": rounds, "converged": converged, "partial": partial,
        "timed_out": partial and budget.timed_out, "interrupted": budget.interrupted,
        "parts": partition.n_parts, "colours": partition.n_colours,
        "cut_clauses": partition.n_cut_clauses,
        "boundary_atoms": int(partition.boundary_atoms.sum()),
        "workers": run.n_workers, "hard_violations": hv,
        "hard_groundings_broken": hv, "blocks_respected": network.blocks_respected(state),
        "cost_per_round": history, "improved_parts": run.improved_parts,
        "phases": run.phases, "partitions": len(partitions),
        "cut_clauses_per_partition": [q.n_cut_clauses for q in partitions],
        "seconds": time.perf_counter() - t0,
        **run.traffic_stats,
    }
    return MapResult(state, cost, 0.0, cost, False, stats)


__all__ = ["RoundReport", "part_seed", "partitioned_map", "solve_part", "state_of",
           "state_start", "state_step"]
