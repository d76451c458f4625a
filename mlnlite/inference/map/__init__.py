"""MAP inference: one front door, :func:`map_state`, over pluggable solvers.

Solvers
-------
``rc2``
    Exact weighted partial MaxSAT with RC2, per connected component
    (:mod:`mlnlite.inference.map.rc2`). On time-out, components not yet
    solved get a MaxWalkSAT state and RC2's core bound.
``walksat``
    MaxWalkSAT with tabu (:mod:`mlnlite.inference.map.walksat`); the lower
    bound comes from the LP relaxation (:mod:`mlnlite.inference.map.lp_bound`).
``cpi``
    Cutting-plane inference with RC2 inside (:mod:`mlnlite.inference.map.cpi`).
``enumerate``
    Exhaustive enumeration per component (small networks only; the test oracle).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mlnlite.errors import MLNValueError, check_param
from mlnlite.grounding.components import components
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import default_state
from mlnlite.inference.map.cpi import ClauseSource, NetworkClauseSource, solve_cpi
from mlnlite.inference.map.lp_bound import lp_lower_bound
from mlnlite.inference.map.rc2 import solve_rc2
from mlnlite.inference.map.walksat import solve_walksat
from mlnlite.inference.results import MapResult
from mlnlite.inference.sat import hard_model, unsatisfiable

SOLVERS = ("rc2", "walksat", "cpi", "enumerate")

# Components smaller than this are solved together in one call (they remain
# independent; batching saves per-call overhead on networks with many tiny ones).
_BATCH_ATOMS = 64


def _finish(
    network: GroundNetwork,
    state: np.ndarray,
    lower: float,
    optimal: bool,
    stats: dict[str, object],
) -> MapResult:
    state = np.asarray(state, dtype=bool)
    cost = network.cost(state)
    broken = network.hard_violations(state)
    hv = len(broken)
    stats["hard_violations"] = hv
    # Groundings, not merged rows: the count Alchemy and Tuffy report.
    stats["hard_groundings_broken"] = int(network.multiplicity[broken].sum())
    stats["blocks_respected"] = network.blocks_respected(state)
    lower = min(lower, cost) if optimal else lower
    if hv or not stats["blocks_respected"]:
        optimal = optimal and bool(stats.get("break_hard", False))
    if not optimal and hv == 0 and cost - lower <= 2e-6 * (1.0 + cost):
        optimal = True  # the bound meets the cost: proved optimal after all
    gap = 0.0 if optimal else max(cost - lower, 0.0)
    return MapResult(state, cost, cost if optimal else lower, gap, optimal, stats)


def solve_components_rc2(
    network: GroundNetwork,
    time_limit: float | None = None,
    break_hard: bool = False,
    default: np.ndarray | None = None,
    seed: int = 0,
    fallback_flips: int = 200_000,
) -> MapResult:
    """Solve every connected component with RC2 within a shared time limit.

    Components still unsolved at the deadline get a MaxWalkSAT state (RC2's
    cores found so far give their lower bound).
    """
    t0 = time.perf_counter()
    state = default_state(network) if default is None else np.asarray(default, dtype=bool).copy()
    lower = 0.0
    optimal = True
    timed_out = False
    comps = components(network, min_atoms=_BATCH_ATOMS)
    for comp in comps:
        if comp.network.n_clauses == 0:
            continue
        remaining = None if time_limit is None else time_limit - (time.perf_counter() - t0)
        sub_default = state[comp.atoms]
        if remaining is not None and remaining <= 0:
            out_state, bound, ok = None, 0.0, False
        else:
            out = solve_rc2(comp.network, remaining, break_hard, sub_default)
            out_state, bound, ok = out.state, out.lower_bound, out.optimal
        if out_state is None:
            timed_out = True
            ws = solve_walksat(comp.network, max_flips=fallback_flips, seed=seed, time_limit=1.0)
            out_state = ws.state
        if ok:
            bound = comp.network.cost(out_state)
        lower += bound
        optimal = optimal and ok
        state[comp.atoms] = out_state
    stats: dict[str, object] = {
        "solver": "rc2",
        "components": len(comps),
        "timed_out": timed_out,
        "break_hard": break_hard,
        "seconds": time.perf_counter() - t0,
    }
    return _finish(network, state, lower, optimal, stats)


def _enumerate(network: GroundNetwork, max_worlds: int) -> MapResult:
    from mlnlite.inference.marginal.exact import exact_map

    t0 = time.perf_counter()
    state = exact_map(network, max_worlds=max_worlds)
    cost = network.cost(state)
    return _finish(
        network, state, cost, True, {"solver": "enumerate", "seconds": time.perf_counter() - t0}
    )


def map_state(
    network: GroundNetwork | None,
    solver: str = "rc2",
    *,
    time_limit: float | None = None,
    seed: int = 0,
    max_flips: int = 1_000_000,
    tries: int = 1,
    noise: float = 0.5,
    tabu_length: int = 10,
    lower_bound: bool | None = None,
    break_hard: bool = False,
    init: np.ndarray | None = None,
    source: ClauseSource | None = None,
    max_worlds: int = 2**20,
    progress: Callable[[int], None] | None = None,
) -> MapResult:
    """Return a most probable state of ``network``.

    Parameters
    ----------
    network : GroundNetwork or None
        The network; ``None`` for ``cpi`` with a lazy ``source`` (the result's
        cost is then computed on the clauses the rounds grounded, which hold
        every clause the final state makes costly).
    solver : {"rc2", "walksat", "cpi", "enumerate"}, default "rc2"
        See the module docstring.
    time_limit : float, optional
        Seconds; on time-out the best state found is returned with
        ``stats["timed_out"]`` set and ``optimal`` false.
    seed : int, default 0
        Seed of MaxWalkSAT (used also as the RC2 fallback).
    max_flips, tries, noise, tabu_length
        MaxWalkSAT settings (see :func:`~mlnlite.inference.map.walksat.solve_walksat`).
    lower_bound : bool, optional
        Compute the LP relaxation bound for approximate answers; default on for
        ``walksat`` and after a time-out.
    break_hard : bool, default False
        Allow hard clauses to break (fewest first with ``rc2``); otherwise an
        unsatisfiable hard part raises.
    init : numpy.ndarray, optional
        Start state (``walksat``, ``cpi``).
    source : ClauseSource, optional
        Clause source for ``cpi``; default all of ``network``'s clauses.
    max_worlds : int, default 2**20
        Size limit per component for ``enumerate``.
    progress : callable, optional
        Called with flip counts as MaxWalkSAT proceeds.

    Returns
    -------
    MapResult
        State, cost, proved lower bound, gap, optimality and statistics.

    Raises
    ------
    UnsatisfiableError
        No state satisfies the hard clauses and blocks (unless ``break_hard``).
    MLNValueError
        An unknown solver or a parameter out of range.
    """
    check_param("solver", "map_state", solver, solver in SOLVERS, f"one of {SOLVERS}")
    check_param(
        "time_limit", "map_state", time_limit,
        time_limit is None or time_limit > 0, "None or a float in the range (0, inf)",
    )
    check_param("max_flips", "map_state", max_flips, max_flips >= 1, "an int in the range [1, inf)")
    check_param("tries", "map_state", tries, tries >= 1, "an int in the range [1, inf)")
    check_param("noise", "map_state", noise, 0.0 <= noise <= 1.0, "a float in the range [0, 1]")
    t0 = time.perf_counter()
    if network is None and solver != "cpi":
        raise MLNValueError(f"solver {solver!r} needs a ground network (only cpi grounds lazily)")
    if solver == "enumerate":
        return _enumerate(network, max_worlds)
    if solver == "rc2":
        res = solve_components_rc2(network, time_limit, break_hard, None, seed)
        if res.stats["timed_out"] and lower_bound is not False:
            res = _with_lp(network, res)
        return res
    if solver == "cpi":
        if source is None and network is None:
            raise MLNValueError("map_state needs a network, or a clause source for cpi")
        out = solve_cpi(
            source or NetworkClauseSource(network), init, time_limit, break_hard=break_hard
        )
        stats: dict[str, object] = {
            "solver": "cpi",
            "rounds": out.rounds,
            "active_clauses": out.active_clauses,
            "timed_out": out.timed_out,
            "break_hard": break_hard,
            "seconds": out.seconds,
        }
        target = network if network is not None else out.network
        return _finish(target, out.state, out.lower_bound, out.optimal, stats)
    ws = solve_walksat(
        network, max_flips, tries, noise, tabu_length, seed, time_limit, init, progress=progress
    )
    if ws.hard_violations and not break_hard:
        hard_model(network)  # raises UnsatisfiableError when truly unsatisfiable
    stats = {
        "solver": "walksat",
        "flips": ws.flips,
        "tries": ws.tries,
        "flips_per_second": ws.flips / max(ws.seconds, 1e-9),
        "search_seconds": ws.seconds,
        "timed_out": ws.timed_out,
        "break_hard": break_hard,
    }
    res = _finish(network, ws.state, 0.0, False, stats)
    if lower_bound is not False and not res.optimal:
        res = _with_lp(network, res)
    res.stats["seconds"] = time.perf_counter() - t0
    return res


def _with_lp(network: GroundNetwork, res: MapResult) -> MapResult:
    t0 = time.perf_counter()
    lb = lp_lower_bound(network)
    if lb == float("inf") and not res.stats.get("break_hard"):
        hard_model(network)  # the relaxation is infeasible: name a clause of the conflict
        raise unsatisfiable(network, None)
    stats = dict(res.stats)
    stats["lp_bound"] = lb
    stats["lp_seconds"] = time.perf_counter() - t0
    lower = max(res.lower_bound, lb) if lb != float("inf") else res.lower_bound
    return _finish(network, res.state, lower, res.optimal, stats)


__all__ = ["SOLVERS", "ClauseSource", "NetworkClauseSource", "map_state", "solve_components_rc2"]
