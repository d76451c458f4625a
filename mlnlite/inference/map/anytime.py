"""The anytime MAP driver: a good state fast, then an exact solver improving and bounding it.

Phase 1 runs MaxWalkSAT for a share of the budget (``ExactOptions.walksat_share``):
its state is the answer of every part the exact phase does not finish. Phase 2
runs the exact solver on what is left of the budget:

* ``mip``: one mixed-integer program over the whole network, soft at-most-one
  cliques compacted; the better of its state and MaxWalkSAT's is kept
  (:mod:`mlnlite.inference.map.mip`);
* ``rc2``: RC2 per connected component (:mod:`mlnlite.inference.map.rc2`);
* ``auto`` (the default): the MIP.

Progress (phase, best cost, bound) goes to a ``report`` callback; the result
says "optimal" only when the exact phase proved it. Everything honours one
:class:`~mlnlite.inference.budget.Budget` (time limit and Ctrl-C), so the time
limit bounds the whole call and an interrupted call returns its best state.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mlnlite.grounding.components import components
from mlnlite.grounding.memory import format_bytes, memory_headroom, memory_limit
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import default_state, soft_total
from mlnlite.inference.budget import Budget
from mlnlite.inference.options import ExactOptions, WalksatOptions
from mlnlite.inference.results import MapResult
from mlnlite.inference.scores import Scorer, score

# Components smaller than this are solved together in one RC2 call (they remain
# independent; batching saves per-call overhead on networks with many tiny ones).
_BATCH_ATOMS = 64


@dataclass(frozen=True)
class Progress:
    """One progress report of a MAP solve (network cost convention)."""

    phase: str
    cost: float
    lower_bound: float
    hard_broken: float
    seconds: float


Report = Callable[[Progress], None]


def default_time_budget(network: GroundNetwork) -> float:
    """Return the default seconds for MAP: 10 s plus 1 s per 4,000 clauses, at most 300."""
    return float(min(300.0, 10.0 + network.n_clauses / 4000.0))


_KERNELS_READY = False


def compile_map_kernels() -> None:
    """Compile (or load from numba's cache) the kernels of the anytime MAP, once per process.

    A default time budget is for solving, not for compiling: on a fresh install the
    first call compiles MaxWalkSAT and the scorer for ~10-15 s, more than the 10 s a
    small network's default gives, and the exact phase then never started (a tiny
    model's first MAP came back unproved). The callers that fill in the default
    budget call this first and start the clock after it; a time limit the user
    gives still counts every second.
    """
    global _KERNELS_READY
    if _KERNELS_READY:
        return
    from mlnlite.inference.map.walksat import solve_walksat

    tiny = GroundNetwork.from_clauses(2, [([1, 2], 1.0), ([-1], 0.5), ([-2], -0.5)],
                                      hard=[False, False, False])
    ws = solve_walksat(tiny, 10, 1, 0.5, 10, 0, None, default_state(tiny), None)
    Scorer(tiny)(ws.state)
    _KERNELS_READY = True


def broken_groundings(network: GroundNetwork, state: np.ndarray) -> float:
    """Return how many hard *groundings* ``state`` breaks (merged rows count multiply)."""
    return score(network, state).hard_groundings


def finish(
    network: GroundNetwork,
    state: np.ndarray,
    lower: float,
    optimal: bool,
    stats: dict[str, object],
    scorer: Scorer | None = None,
) -> MapResult:
    """Return the MapResult of ``state``: cost recomputed on ``network``, claims checked.

    ``scorer`` (a :class:`~mlnlite.inference.scores.Scorer` of ``network``) saves
    the pass when it scored ``state`` last.
    """
    state = np.asarray(state, dtype=bool)
    checked = (scorer or Scorer(network))(state)  # one compiled pass over the clauses
    cost = checked.cost
    hv = checked.hard_rows
    stats["hard_violations"] = hv
    # Groundings, not merged rows: the count Alchemy and Tuffy report.
    stats["hard_groundings_broken"] = int(checked.hard_groundings)
    stats["blocks_respected"] = checked.blocks_respected
    if hv or not stats["blocks_respected"]:
        optimal = optimal and bool(stats.get("break_hard", False)) and bool(
            stats["blocks_respected"]
        )
    if optimal and lower > cost + 2e-6 * (1.0 + cost):
        raise AssertionError(f"a proved bound {lower} above the state's cost {cost}")
    lower = min(lower, cost)
    met = cost - lower <= 2e-6 * (1.0 + cost)
    if not optimal and hv == 0 and stats["blocks_respected"] and met:
        optimal = True  # the bound meets the cost: proved optimal after all
    gap = 0.0 if optimal else max(cost - lower, 0.0)
    return MapResult(state, cost, cost if optimal else lower, gap, optimal, stats)


def _key(network: GroundNetwork, state: np.ndarray) -> tuple[float, float]:
    return score(network, state).key


def solve_anytime(
    network: GroundNetwork,
    exact: str = "auto",
    *,
    budget: Budget,
    options: ExactOptions | None = None,
    seed: int = 0,
    break_hard: bool = False,
    init: np.ndarray | None = None,
    report: Report | None = None,
    solver_name: str | None = None,
    skip_walksat: bool = False,
) -> MapResult:
    """MaxWalkSAT, then ``exact`` ("auto", "mip" or "rc2") within ``budget`` (see the module).

    Raises
    ------
    UnsatisfiableError
        No state satisfies the hard clauses and blocks (unless ``break_hard``).
    """
    from mlnlite.inference.map.walksat import solve_walksat
    from mlnlite.inference.sat import hard_model

    opts = options or ExactOptions()
    t0 = time.perf_counter()
    stats: dict[str, object] = {"solver": solver_name or exact, "break_hard": break_hard}
    start = default_state(network) if init is None else np.asarray(init, bool).copy()
    if network.n_clauses == 0:
        if not network.blocks_respected(start):
            start = default_state(network)
        stats.update(seconds=time.perf_counter() - t0, timed_out=False, interrupted=False)
        return finish(network, start, 0.0, True, stats)

    scored = Scorer(network)  # the best state is checked several times: one pass each

    def say(phase: str, state: np.ndarray, bound: float) -> None:
        if report is not None:
            got = scored(state)
            report(Progress(phase, got.cost, bound, got.hard_groundings, budget.elapsed()))

    # Phase 1: MaxWalkSAT for a good state fast (skipped when the caller has one).
    best = start
    if budget.expired():
        skip_walksat = True  # the deadline passed while grounding: keep the start state
        stats["walksat_skipped"] = "the time limit had passed before MaxWalkSAT could start"
    if not skip_walksat:
        w = opts.walksat or WalksatOptions(
            max_flips=int(min(300_000, max(10_000, 20 * network.n_clauses)))
        )
        ws = solve_walksat(
            network, w.max_flips, w.tries, w.noise, w.tabu_length, seed,
            budget.slice(opts.walksat_share), start, w.hard_weight, descent=w.descent,
            budget=budget,
        )
        best = ws.state.copy()
        stats["walksat_cost"] = scored(best).cost
        if scored(best).zero:
            # No soft weight lost, no hard clause broken: cost 0 meets the bound 0,
            # so the state is optimal and the exact phase has nothing to prove.
            stats["exact_skipped"] = "MaxWalkSAT reached cost 0, the lower bound"
        stats["walksat_flips"] = ws.flips
        stats["walksat_seconds"] = ws.seconds
        if ws.skipped:
            stats["walksat_skipped"] = ws.skipped
        say("maxwalksat", best, 0.0)
    lower = 0.0
    hard_lower = 0.0
    optimal = False
    if "exact_skipped" not in stats and exact in ("auto", "mip"):
        from mlnlite.inference.map.mip import mip_build_seconds, mip_memory_estimate

        need = mip_memory_estimate(network)
        room = memory_headroom(budget.max_memory)
        build = mip_build_seconds(network)
        if 2.0 * build > budget.remaining():
            # Building is scipy and Python passes no deadline cuts: not started late.
            stats["exact_skipped"] = (
                f"the time left ({budget.remaining():.1f} s) could not cover building the "
                f"integer program and searching it (about {build:.1f} s to build for "
                f"{network.n_clauses:,} clauses, as long again to search): "
                "MaxWalkSAT's state is not proved optimal (raise --time-limit)")
        elif need > room:
            _, source = memory_limit(budget.max_memory)
            stats["exact_skipped"] = (
                f"the integer program would need about {format_bytes(need)}, more than "
                f"{source} leaves ({format_bytes(max(room, 0.0))}): MaxWalkSAT's state "
                "is not proved optimal (raise --max-memory, or --solver rc2)")
    if "exact_skipped" in stats and scored(best).zero:
        lower, optimal = 0.0, True
        say(exact, best, lower)
    elif "exact_skipped" not in stats and not budget.expired():
        if exact in ("auto", "mip"):
            from mlnlite.inference.map.mip import solve_mip

            def improved(what: str, value: float, bound: float) -> None:
                if report is not None:
                    report(Progress(f"mip ({what})", value, max(bound, 0.0), float("nan"),
                                    budget.elapsed()))

            out = solve_mip(network, budget, break_hard, opts.mip_threads, improved)
            stats["mip_status"] = out.status
            stats["mip_seconds"] = out.seconds
            stats["cliques"] = out.cliques
            stats["clique_rows_replaced"] = out.clique_rows_replaced
            if out.status == "Infeasible" and not break_hard:
                hard_model(network)  # raises UnsatisfiableError naming a clause
            if out.state is not None and scored(out.state).key <= scored(best).key:
                best = out.state.copy()
            lower = out.lower_bound if np.isfinite(out.lower_bound) else 0.0
            hard_lower = out.hard_lower_bound
            optimal = out.optimal
        else:
            best, lower, hard_lower, optimal = _rc2_components(
                network, best, budget, break_hard, stats
            )
        say(exact, best, lower)
    if not break_hard and scored(best).hard_groundings > 0 and not optimal:
        hard_model(network)  # raises when truly unsatisfiable
    stats["hard_lower_bound"] = hard_lower
    stats["timed_out"] = budget.timed_out
    stats["interrupted"] = budget.interrupted
    stats["seconds"] = time.perf_counter() - t0
    if break_hard and scored(best).hard_groundings > hard_lower:
        optimal = False
    return finish(network, best, lower, optimal, stats, scored)


def _rc2_components(
    network: GroundNetwork,
    state: np.ndarray,
    budget: Budget,
    break_hard: bool,
    stats: dict[str, object],
) -> tuple[np.ndarray, float, float, bool]:
    """RC2 on every component in turn; unfinished components keep ``state``'s values."""
    from mlnlite.inference.map.rc2 import solve_rc2

    state = state.copy()
    lower = 0.0
    hard_lower = 0.0
    optimal = True
    comps = components(network, min_atoms=_BATCH_ATOMS)
    solved = 0
    for comp in comps:
        sub = comp.network
        if sub.n_clauses == 0:
            continue
        if budget.expired():
            optimal = False
            continue
        out = solve_rc2(sub, budget, break_hard, state[comp.atoms])
        if out.state is not None:
            ours, theirs = _key(sub, out.state), _key(sub, state[comp.atoms])
            if ours <= theirs:
                state[comp.atoms] = out.state
            solved += 1
            if break_hard:
                hard_lower += broken_groundings(sub, out.state)
            lower += sub.cost(out.state)
        else:
            optimal = False
            if break_hard:
                # RC2's bound mixes units: each broken grounding weighs more than all
                # soft clauses together, so the bound's integer part in those units
                # is a bound on the broken groundings; its soft part is unknown.
                hard_lower += np.floor(out.lower_bound / (soft_total(sub) + 1.0))
            else:
                lower += out.lower_bound
    stats["components"] = len(comps)
    stats["components_solved"] = solved
    return state, lower, hard_lower, optimal


__all__ = ["Progress", "default_time_budget", "finish", "solve_anytime"]
