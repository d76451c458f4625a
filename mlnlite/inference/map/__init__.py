"""MAP inference over a ground network: :func:`map_state` over pluggable solvers.

Solvers (each with its own immutable options object, :mod:`mlnlite.inference.options`)
--------------------------------------------------------------------------------------
``auto`` (the default), ``mip``, ``rc2`` — :class:`ExactOptions`
    Anytime (:mod:`mlnlite.inference.map.anytime`): MaxWalkSAT first, then an
    exact solver improving and bounding its state within the time budget (by
    default scaled to the network): a HiGHS integer program with soft
    at-most-one cliques compacted (``auto``, ``mip``) or RC2 per component
    (``rc2``). "Optimal" only when the exact phase proved it.
``walksat`` — :class:`WalksatOptions`
    MaxWalkSAT with tabu; the lower bound is the LP relaxation with clique rows.
``cpi`` — :class:`CpiOptions`
    Cutting-plane inference (:mod:`mlnlite.inference.map.cpi`), over a full
    network or a lazy clause source.
``enumerate`` — :class:`EnumerateOptions`
    Exhaustive enumeration per component (small networks only; the test oracle).

Every solver shares one :class:`~mlnlite.inference.budget.Budget`: the time
limit bounds the whole call, and Ctrl-C (``Budget.catch_sigint``) stops it with
the best state so far (``stats["interrupted"]``).
"""

from __future__ import annotations

import time

import numpy as np

from mlnlite.errors import MLNValueError, check_param
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget
from mlnlite.inference.map.anytime import (
    Report,
    compile_map_kernels,
    default_time_budget,
    finish,
    solve_anytime,
)
from mlnlite.inference.map.cpi import (
    ClauseSource,
    NetworkClauseSource,
    _with_rows,
    solve_cpi,
)
from mlnlite.inference.map.walksat import solve_walksat
from mlnlite.inference.options import (
    CpiOptions,
    EnumerateOptions,
    ExactOptions,
    WalksatOptions,
)
from mlnlite.inference.results import MapResult
from mlnlite.inference.sat import hard_model, unsatisfiable

SOLVERS = ("auto", "mip", "rc2", "walksat", "cpi", "enumerate")

_OPTIONS: dict[str, type] = {
    "auto": ExactOptions,
    "mip": ExactOptions,
    "rc2": ExactOptions,
    "walksat": WalksatOptions,
    "cpi": CpiOptions,
    "enumerate": EnumerateOptions,
}


def map_state(
    network: GroundNetwork | None,
    solver: str = "auto",
    *,
    options: object | None = None,
    time_limit: float | None = None,
    budget: Budget | None = None,
    seed: int = 0,
    break_hard: bool = False,
    init: np.ndarray | None = None,
    source: ClauseSource | None = None,
    lower_bound: bool = True,
    report: Report | None = None,
) -> MapResult:
    """Return a most probable state of ``network``.

    Parameters
    ----------
    network : GroundNetwork or None
        The network; ``None`` for ``cpi`` with a lazy ``source``.
    solver : {"auto", "mip", "rc2", "walksat", "cpi", "enumerate"}, default "auto"
        See the module docstring.
    options : object, optional
        The solver's options object (``ExactOptions`` for auto/mip/rc2,
        ``WalksatOptions``, ``CpiOptions``, ``EnumerateOptions``).
    time_limit : float, optional
        Seconds for the whole call. Default: ``auto``/``mip``/``rc2``/``cpi``
        get :func:`default_time_budget` of the network, ``walksat`` its flips.
    budget : Budget, optional
        A budget shared with the caller (overrides ``time_limit``).
    seed : int, default 0
        Seed of every random choice (MaxWalkSAT, also inside ``cpi`` and ``auto``).
    break_hard : bool, default False
        Allow hard clauses to break, fewest groundings first; otherwise an
        unsatisfiable hard part raises.
    init : numpy.ndarray, optional
        Start state (must respect the blocks).
    source : ClauseSource, optional
        Clause source for ``cpi``; default all of ``network``'s clauses.
    lower_bound : bool, default True
        ``walksat``: compute the LP bound (with clique rows).
    report : callable, optional
        Called with :class:`~mlnlite.inference.map.anytime.Progress` reports.

    Returns
    -------
    MapResult
        State, cost (recomputed on the network for the returned state), proved
        lower bound, gap, optimality and statistics (``timed_out``,
        ``interrupted``, ``hard_groundings_broken``, ``hard_lower_bound``).

    Raises
    ------
    UnsatisfiableError
        No state satisfies the hard clauses and blocks (unless ``break_hard``).
    MLNValueError
        An unknown solver, options of the wrong type, or a parameter out of range.
    """
    check_param("solver", "map_state", solver, solver in SOLVERS, f"one of {SOLVERS}")
    check_param(
        "time_limit", "map_state", time_limit,
        time_limit is None or time_limit > 0, "None or a float in the range (0, inf)",
    )
    kind = _OPTIONS[solver]
    opts = kind() if options is None else options
    if not isinstance(opts, kind):
        raise MLNValueError(
            f"The 'options' parameter of map_state must be a {kind.__name__} for solver "
            f"{solver!r}. Got {type(options).__name__} instead."
        )
    if network is None and solver != "cpi":
        raise MLNValueError(f"solver {solver!r} needs a ground network (only cpi grounds lazily)")
    if network is None and source is None:
        raise MLNValueError("map_state needs a network, or a clause source for cpi")
    if budget is None:
        limit = time_limit
        if limit is None and solver in ("auto", "mip", "rc2", "cpi"):
            compile_map_kernels()  # the default budget starts once the kernels are ready
            limit = default_time_budget(network) if network is not None else 300.0
        budget = Budget(limit)
    t0 = time.perf_counter()
    if solver == "enumerate":
        from mlnlite.inference.marginal.exact import exact_map

        state = exact_map(network, max_worlds=opts.max_worlds)  # type: ignore[attr-defined]
        cost = network.cost(state)
        return finish(network, state, cost, True,
                      {"solver": "enumerate", "seconds": time.perf_counter() - t0})
    if solver in ("auto", "mip", "rc2"):
        return solve_anytime(
            network, solver, budget=budget, options=opts, seed=seed,  # type: ignore[arg-type]
            break_hard=break_hard, init=init, report=report,
        )
    if solver == "cpi":
        src = source or NetworkClauseSource(network)  # type: ignore[arg-type]
        out = solve_cpi(src, init, budget, opts, break_hard, seed)  # type: ignore[arg-type]
        stats: dict[str, object] = {
            "solver": "cpi",
            "rounds": out.rounds,
            "active_clauses": out.active_clauses,
            "timed_out": budget.timed_out,
            "interrupted": budget.interrupted,
            "break_hard": break_hard,
            "seconds": out.seconds,
        }
        if network is not None:
            return finish(network, out.state, out.lower_bound, out.optimal, stats)
        # Lazy: the cost is that of every row the source calls costly in the returned
        # state (so the printed cost is the network's cost of that state, not of the
        # active rows only).
        template = src.template()
        costly = _with_rows(template, src.violated(out.state))
        return finish(costly, out.state, out.lower_bound, out.optimal, stats)
    w: WalksatOptions = opts  # type: ignore[assignment]
    ws = solve_walksat(
        network, w.max_flips, w.tries, w.noise, w.tabu_length, seed,
        None if budget.deadline is None else budget.remaining(), init, w.hard_weight,
        descent=w.descent, budget=budget,
    )
    if ws.hard_violations and not break_hard:
        hard_model(network)  # raises UnsatisfiableError when truly unsatisfiable
    stats = {
        "solver": "walksat",
        "flips": ws.flips,
        "tries": ws.tries,
        "flips_per_second": ws.flips / max(ws.seconds, 1e-9),
        "search_seconds": ws.seconds,
        **({"walksat_skipped": ws.skipped} if ws.skipped else {}),
        "timed_out": budget.timed_out,
        "interrupted": budget.interrupted,
        "break_hard": break_hard,
    }
    res = finish(network, ws.state, 0.0, False, stats)
    if lower_bound and not res.optimal and not budget.expired():
        res = _with_lp(network, res, budget)
    res.stats["seconds"] = time.perf_counter() - t0
    return res


_WARM: set[str] = set()


def warm_up(solver: str = "auto") -> None:
    """Load ``solver``'s compiled kernels (numba's disk cache) and libraries, once per process.

    On a tiny frustrated network, so MaxWalkSAT, the score pass and (for ``auto``,
    ``mip``) HiGHS all run once: a caller that does this before its time limit's
    clock starts keeps seconds of loading under load out of the limit.
    """
    if solver in _WARM or solver not in ("auto", "mip", "rc2", "walksat"):
        return
    _WARM.add(solver)
    tiny = GroundNetwork.from_clauses(3, [([1], 1.0), ([-1], 0.5), ([-2, 3], 1.0)])
    map_state(tiny, solver, budget=Budget(None))


def _with_lp(network: GroundNetwork, res: MapResult, budget: Budget) -> MapResult:
    """Add the clique-LP bound (valid for the soft cost when the state breaks nothing hard)."""
    from mlnlite.grounding.memory import format_bytes, memory_headroom, memory_limit
    from mlnlite.inference.map.mip import clique_lp_bound, mip_memory_estimate

    if res.stats.get("hard_violations"):
        return res  # a bound on states that keep every hard clause says nothing here
    # HiGHS holds the relaxation in memory (the model and its presolved copy), so it
    # answers to --max-memory as the exact phase does (anytime.py): the integer
    # program's estimate is an upper estimate of the LP's (no search tree).
    need = mip_memory_estimate(network)
    room = memory_headroom(budget.max_memory)
    if need > room:
        _, source = memory_limit(budget.max_memory)
        res.stats["lp_skipped"] = (
            f"the LP relaxation would need about {format_bytes(need)}, more than {source} "
            f"leaves ({format_bytes(max(room, 0.0))}): no lower bound (raise --max-memory)")
        return res
    t0 = time.perf_counter()
    lb = clique_lp_bound(network, budget)
    if lb == float("inf") and not res.stats.get("break_hard"):
        hard_model(network)  # the relaxation is infeasible: name a clause of the conflict
        raise unsatisfiable(network, None)
    stats = dict(res.stats)
    stats["lp_bound"] = lb
    stats["lp_seconds"] = time.perf_counter() - t0
    lower = max(res.lower_bound, lb) if lb != float("inf") else res.lower_bound
    return finish(network, res.state, lower, res.optimal, stats)


__all__ = [
    "SOLVERS",
    "ClauseSource",
    "NetworkClauseSource",
    "default_time_budget",
    "map_state",
    "warm_up",
]
