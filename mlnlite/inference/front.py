"""From a model and evidence to answers: :func:`infer_map` and :func:`infer_marginals`.

The policy the command line, the instruction framework and notebooks share
lives here: ground fully, or lazily when the grounder refuses the full network
as too big (:class:`~mlnlite.errors.GroundingTooLargeError`, which carries
its estimate); which solver; the time budget (one
:class:`~mlnlite.inference.budget.Budget` for all of inference, with Ctrl-C
turned into a stop that keeps what was found so far).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from mlnlite.errors import GroundingTooLargeError, MLNValueError
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget
from mlnlite.inference.map.anytime import Report
from mlnlite.inference.results import MapResult, Marginals


@dataclass(frozen=True, eq=False)
class MapAnswer:
    """A MAP result and what it refers to.

    ``atoms`` names the result's atoms (the full network, or the lazy source's
    template); ``network`` is the full network (None when grounded lazily).
    """

    result: MapResult
    atoms: GroundNetwork
    network: GroundNetwork | None
    lazy: bool
    grounding_seconds: float
    inference_seconds: float
    evidence_hard_groundings_broken: float = 0.0
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class MarginalAnswer:
    """Marginals and the network whose atoms they belong to."""

    marginals: Marginals
    network: GroundNetwork
    grounding_seconds: float
    inference_seconds: float
    notes: list[str] = field(default_factory=list)


def _ground(
    mln: object, db: object, query: object, closed_world: Iterable[str],
    open_world: Iterable[str], break_hard: bool, max_clauses: float | None,
    max_memory: float | None, grounder: str = "memory",
) -> GroundNetwork:
    import inspect

    from mlnlite.grounding import ground

    kwargs: dict[str, object] = {"break_hard": break_hard}
    if max_clauses is not None:
        kwargs["max_clauses"] = max_clauses
    if max_memory is not None:
        if "max_memory" not in inspect.signature(ground).parameters:
            raise MLNValueError("this grounder has no memory bound (--max-memory)")
        kwargs["max_memory"] = max_memory
    if grounder != "memory":
        kwargs["grounder"] = grounder
    return ground(
        mln, db, query=query, closed_world=list(closed_world),  # type: ignore[arg-type]
        open_world=list(open_world), **kwargs,  # type: ignore[arg-type]
    )


def infer_map(
    mln: object,
    db: object,
    query: str | Iterable[str],
    *,
    closed_world: Iterable[str] = (),
    open_world: Iterable[str] = (),
    solver: str = "auto",
    lazy: bool | None = None,
    options: object | None = None,
    time_limit: float | None = None,
    budget: Budget | None = None,
    seed: int = 0,
    break_hard: bool = False,
    max_clauses: float | None = None,
    max_memory: float | None = None,
    report: Report | None = None,
    on_grounded: Callable[[GroundNetwork, bool], None] | None = None,
    network: GroundNetwork | str | None = None,
    grounder: str = "memory",
) -> MapAnswer:
    """Return a most probable state of the query atoms of ``mln`` given ``db``.

    Parameters
    ----------
    mln, db
        The model and the evidence (``mlnlite.io.read_mln`` / ``read_db``).
    query
        Query predicates or partly ground atoms.
    closed_world, open_world
        World-assumption overrides.
    solver : str, default "auto"
        A solver of :func:`mlnlite.inference.map_state`; with a lazy grounding
        the solver is cutting-plane inference (``cpi``).
    lazy : bool, optional
        ``True``: ground lazily (cutting planes); ``False``: never; ``None``
        (default): lazily only when the full grounding is refused as too big.
    options : object, optional
        The solver's options object.
    time_limit : float, optional
        Seconds for all of inference (not grounding); default scaled to the network.
    budget : Budget, optional
        A budget the caller shares (e.g. with a Ctrl-C handler); overrides ``time_limit``.
    seed : int, default 0
        Seed of every random choice.
    break_hard : bool, default False
        Fewest broken hard groundings first instead of raising.
    max_clauses, max_memory : float, optional
        The grounder's limits (clauses; bytes where the grounder supports it).
    report : callable, optional
        Receives :class:`~mlnlite.inference.map.anytime.Progress` reports.
    on_grounded : callable, optional
        Called with ``(network or template, lazy)`` once grounding is done.
    network : GroundNetwork or str, optional
        A network ground before (in memory, or a ``.mlnnet`` path written by
        ``mlnlite ground --out``): no grounding; ``mln`` and ``db`` may be None.
    grounder : str, default "memory"
        ``"memory"``, ``"duckdb"`` or ``"auto"`` (see :func:`mlnlite.grounding.ground`).

    Returns
    -------
    MapAnswer
    """
    from mlnlite.inference.map import default_time_budget, map_state

    t0 = time.perf_counter()
    notes: list[str] = []
    given, network = _given_network(network), None
    in_ram_bound = True  # the LP bound of MaxWalkSAT's result needs the network in memory
    if given is not None:
        network, lazy = given, False
        solver, in_ram_bound = _disk_solver(network, solver, max_memory, notes)
    elif lazy is not True:
        try:
            network = _ground(
                mln, db, query, closed_world, open_world, break_hard, max_clauses, max_memory,
                grounder,
            )
        except GroundingTooLargeError as err:
            if lazy is False:
                raise
            notes.append(
                f"{err.message}: grounding lazily for cutting-plane inference"
            )
    source = None
    if network is None:
        from mlnlite.inference.map.lazy import LazyClauseSource

        source = LazyClauseSource(
            mln, db, query, closed_world, open_world, break_hard=break_hard
        )
        atoms = source.template()
    else:
        atoms = network
    t_ground = time.perf_counter() - t0
    if on_grounded is not None:
        on_grounded(atoms, network is None)
    default = time_limit
    if default is None:
        default = default_time_budget(network) if network is not None else 300.0
    if budget is None:
        budget = Budget(default)
    else:
        budget.use_default(default)
    t1 = time.perf_counter()
    if network is None:
        from mlnlite.inference.options import CpiOptions

        res = map_state(
            None, "cpi", source=source, budget=budget, seed=seed, break_hard=break_hard,
            options=options if isinstance(options, CpiOptions) else None,
        )
    else:
        res = map_state(
            network, solver, options=options, budget=budget, seed=seed,
            break_hard=break_hard, report=report,
            **({} if in_ram_bound else {"lower_bound": False}),
        )
    evidence_broken = (
        network.stats.get("evidence_violated_hard_groundings", 0.0)
        if network is not None
        else float(source.evidence_hard_violations)  # type: ignore[union-attr]
    )
    return MapAnswer(
        res, atoms, network, network is None, t_ground, time.perf_counter() - t1,
        float(evidence_broken), notes,
    )




MARGINALS_TOO_LARGE = (
    "add evidence, make predicates closed-world (-cw) or query fewer atoms so fewer "
    "groundings remain, or raise --max-clauses / --max-memory if the machine has the "
    "memory; lazy grounding (--lazy) is for MAP only: -a --lazy grounds only the "
    "clauses the most probable state needs"
)


def infer_marginals(
    mln: object,
    db: object,
    query: str | Iterable[str],
    *,
    closed_world: Iterable[str] = (),
    open_world: Iterable[str] = (),
    sampler: str = "mcsat",
    chains: object | None = None,
    options: object | None = None,
    time_limit: float | None = None,
    budget: Budget | None = None,
    seed: int = 0,
    max_clauses: float | None = None,
    max_memory: float | None = None,
    progress: Callable[[int], None] | None = None,
    on_grounded: Callable[[GroundNetwork, bool], None] | None = None,
    network: GroundNetwork | str | None = None,
    grounder: str = "memory",
) -> MarginalAnswer:
    """Return the marginal probability of every query atom of ``mln`` given ``db``.

    Grounds the full network within the grounder's limits (``max_clauses``, and
    ``max_memory``: by default 80% of the memory available): lazy grounding is
    for MAP only, so a network above them raises
    :class:`~mlnlite.errors.GroundingTooLargeError` located at the largest
    formula, with what to do instead.
    ``chains`` is a :class:`~mlnlite.inference.options.ChainOptions` (default:
    4 chains until every R-hat is below 1.05 or the time budget, 60 s by
    default, ends); ``options`` the sampler's options object. See
    :func:`mlnlite.inference.marginals`. ``network`` (a network or a
    ``.mlnnet`` path) skips grounding, as in :func:`infer_map`.
    """
    from mlnlite.inference.marginal import DEFAULT_SAMPLING_SECONDS, marginals, warm_up

    t0 = time.perf_counter()
    given = _given_network(network)
    try:
        network = given if given is not None else _ground(
            mln, db, query, closed_world, open_world, False, max_clauses, max_memory, grounder
        )
    except GroundingTooLargeError as err:
        raise GroundingTooLargeError(
            f"{err.message}; marginals need the full network",
            estimate=err.estimate, limit=err.limit, location=err.location,
            suggestion=MARGINALS_TOO_LARGE,
        ) from None
    t_ground = time.perf_counter() - t0
    if on_grounded is not None:
        on_grounded(network, False)
    default = time_limit if time_limit is not None else (
        None if sampler == "exact" else DEFAULT_SAMPLING_SECONDS)
    warm_up(sampler)  # compiling is not sampling: before a default deadline starts
    if budget is None:
        budget = Budget(default)
    else:
        budget.use_default(default)
    t1 = time.perf_counter()
    marg = marginals(
        network, sampler, chains=chains, options=options, budget=budget, seed=seed,
        progress=progress,
    )
    return MarginalAnswer(marg, network, t_ground, time.perf_counter() - t1)


def _given_network(network: GroundNetwork | str | None) -> GroundNetwork | None:
    """Return ``network``, opening a ``.mlnnet`` path (memory-mapped, not loaded)."""
    if network is None or isinstance(network, GroundNetwork):
        return network
    from mlnlite.grounding.network_file import open_network

    return open_network(network)


# The MIP and RC2 copy the whole network into their own structures (several times its
# size); over a network on disk bigger than this share of the budget, MaxWalkSAT runs.
MIP_BYTES_PER_DISK_BYTE = 4.0


def _disk_solver(network: GroundNetwork, solver: str, max_memory: float | None,
                 notes: list[str]) -> tuple[str, bool]:
    """Return the solver for a given network and whether an in-memory LP bound fits."""
    path = getattr(network, "path", None)
    if not path or solver not in ("auto", "mip", "rc2", "walksat"):
        return solver, True
    from mlnlite.grounding.grounder import default_memory_budget, format_bytes

    size = float(network.disk_bytes)  # type: ignore[attr-defined]
    budget = default_memory_budget() if max_memory is None else float(max_memory)
    if size * MIP_BYTES_PER_DISK_BYTE <= budget:
        return solver, True
    if solver == "walksat":
        notes.append("no LP lower bound: it needs the whole network in memory")
        return solver, False
    notes.append(
        f"the {'exact MIP' if solver != 'rc2' else 'RC2 MaxSAT solver'} needs the whole "
        f"network in memory (about {format_bytes(size * MIP_BYTES_PER_DISK_BYTE)}, above "
        f"{format_bytes(budget)}): MaxWalkSAT over the network on disk instead (no "
        "optimality proof, no LP bound)"
    )
    return "walksat", False


__all__ = ["MapAnswer", "MarginalAnswer", "infer_map", "infer_marginals"]
