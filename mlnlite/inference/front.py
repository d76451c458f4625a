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
from typing import TYPE_CHECKING

from mlnlite.errors import GroundingTooLargeError, MLNValueError
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget
from mlnlite.inference.results import MapResult, Marginals

if TYPE_CHECKING:  # the solvers import numba: only when a network needs them
    from mlnlite.inference.map.anytime import Report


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
    # The exact lifted answer (``lifted="auto"/"on"`` on a liftable model): a
    # LiftedMap; then ``atoms`` and ``network`` are None and ``result.state`` empty.
    lifted: object | None = None


@dataclass(frozen=True, eq=False)
class MarginalAnswer:
    """Marginals and the network whose atoms they belong to."""

    marginals: Marginals
    network: GroundNetwork
    grounding_seconds: float
    inference_seconds: float
    notes: list[str] = field(default_factory=list)
    # The exact lifted answer (``lifted="auto"/"on"`` on a liftable model): a
    # LiftedMarginals; then ``network`` is None and ``marginals.probabilities`` empty.
    lifted: object | None = None


def _ground(
    mln: object, db: object, query: object, closed_world: Iterable[str],
    open_world: Iterable[str], break_hard: bool, max_clauses: float | None,
    max_memory: float | None,
    budget: Budget | None = None,
    grounder: str = "memory",
) -> GroundNetwork:
    import inspect

    from mlnlite.grounding import ground

    kwargs: dict[str, object] = {"break_hard": break_hard}
    if budget is not None and budget.deadline is not None:
        # A caller's time limit bounds grounding too (a join stops between chunks).
        kwargs["deadline"] = budget.deadline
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
    lifted: str = "off",
    on_note: Callable[[str], None] | None = None,
    network: GroundNetwork | str | None = None,
    grounder: str = "memory",
    backend: object | None = None,
    separation: str = "auto",
    windows: str = "auto",
    window_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    walk_options: object | None = None,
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
        the solver is cutting-plane inference (``cpi``). ``auto`` enumerates a
        network of at most 4,096 worlds in numpy (:mod:`mlnlite.inference.small`).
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
    lifted : {"off", "auto", "on"}, default "off"
        ``"auto"``: exact lifted MAP (:mod:`mlnlite.inference.lifted`) when the
        model and evidence are liftable, else the ground path with a note saying
        why not; ``"on"``: raise :class:`~mlnlite.inference.lifted.NotLiftableError`
        instead of grounding. The answer's ``lifted`` then holds the world.
    on_note : callable, optional
        Receives the line saying why the model is not lifted, before grounding
        (instead of it being in the answer's ``notes``).
    network : GroundNetwork or str, optional
        A network ground before (in memory, or a ``.mlnnet`` path written by
        ``mlnlite ground --out``): no grounding; ``mln`` and ``db`` may be None.
    grounder : str, default "memory"
        ``"memory"``, ``"duckdb"`` or ``"auto"`` (see :func:`mlnlite.grounding.ground`).
    backend : object, optional
        Where the ground network is solved: None, this process; a
        :class:`mlnlite.distributed.RayBackend` (a Ray cluster's address or a local
        Ray, workers): partitioned MaxWalkSAT on Ray workers (never proved
        optimal), progress lines to ``on_note``.
    separation : {"auto", "memory", "duckdb"}, default "auto"
        Where lazy cutting-plane MAP finds the clauses a state violates:
        ``"memory"``, joins in numpy (:class:`~mlnlite.inference.map.lazy.LazyClauseSource`);
        ``"duckdb"``, SQL over the state kept in DuckDB
        (:class:`~mlnlite.inference.map.sql_cpi.SqlClauseSource`); ``"auto"``, DuckDB
        when the grounder is ``"duckdb"``/``"auto"`` or the evidence came from
        tables (a DuckDB file, a Parquet/CSV folder, frames), else numpy.
    windows : {"auto", "on", "off"}, default "auto"
        For a ``network`` given: ``"on"``, MaxWalkSAT window by window
        (:func:`~mlnlite.inference.disk_windows.windowed_walksat`: one window of
        components in memory at a time, the atoms outside held fixed; never
        proved optimal unless its cost is 0); ``"auto"``, so when the network
        is on disk and the global walk's working set does not fit ``max_memory``
        (:func:`~mlnlite.inference.disk_windows.windows_needed`); ``"off"``, never.
        The flips are ``walk_options.max_flips`` in all.
    window_size : int, optional
        Clause occurrences a window may hold (default from ``max_memory``).
    progress : callable, optional
        Receives the flips made, window by window (the windowed path only).
    walk_options : WalksatOptions, optional
        The windowed walk's flips, noise, tabu (default: ``options`` when it is a
        ``WalksatOptions``, else the defaults), whatever ``solver`` is.

    Returns
    -------
    MapAnswer
    """
    if separation not in ("auto", "memory", "duckdb"):
        raise MLNValueError(f"separation {separation!r}: expected 'auto', 'memory' or 'duckdb'",
                            suggestion="--separation auto|memory|duckdb")
    _check_windows(windows, window_size, network)
    notes: list[str] = []
    # Lifting breaks no hard clause; a network given is answered as ground.
    if network is None and not (break_hard and lifted == "auto"):
        lifted_ans, notes = _lifted_first("map", mln, db, query, closed_world, open_world,
                                          lifted, on_note)
        if lifted_ans is not None:
            return lifted_ans  # type: ignore[return-value]
    t0 = time.perf_counter()
    given, network = _given_network(network, max_memory), None
    in_ram_bound = True  # the LP bound of MaxWalkSAT's result needs the network in memory
    if given is not None:
        network, lazy = given, False
        said: list[str] = []  # why windows: said once the network is reported
        if _use_windows(network, windows, "map", solver, max_memory, backend, said):
            if on_grounded is not None:
                on_grounded(network, False)
            for line in said:
                (on_note or notes.append)(line)
            return _windowed_map(network, walk_options or options, budget, time_limit, seed,
                                 max_memory, window_size, break_hard, on_note, progress,
                                 notes, time.perf_counter() - t0)
        notes.extend(said)
        solver, in_ram_bound = _disk_solver(network, solver, max_memory, notes)
    elif lazy is not True:
        try:
            network = _ground(
                mln, db, query, closed_world, open_world, break_hard, max_clauses, max_memory,
                budget, grounder,
            )
        except GroundingTooLargeError as err:
            if lazy is False:
                raise
            notes.append(
                f"{err.message}: grounding lazily for cutting-plane inference"
            )
    source = None
    if network is None:
        if _separate_in_duckdb(separation, grounder, db):
            from mlnlite.inference.map.sql_cpi import SqlClauseSource

            source = SqlClauseSource(mln, db, query, closed_world, open_world,
                                     break_hard=break_hard, max_memory=max_memory)
            notes.append("cutting planes: violated clauses found by SQL in DuckDB")
        else:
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
    if backend is not None:
        return _on_backend_map(network, backend, budget, time_limit, seed, on_note, t_ground,
                               notes)
    if network is not None and solver == "auto" and not break_hard:
        from mlnlite.inference.small import small_map

        t1 = time.perf_counter()
        small = small_map(network)
        if small is not None:
            broken = float(network.stats.get("evidence_violated_hard_groundings", 0.0))
            return MapAnswer(small, network, network, False, t_ground,
                             time.perf_counter() - t1, broken, notes)
    from mlnlite.inference.map import default_time_budget, map_state
    from mlnlite.inference.map.anytime import compile_map_kernels

    default = time_limit
    if default is None:
        compile_map_kernels()  # the default budget starts once the kernels are ready
        default = default_time_budget(network) if network is not None else 300.0
    budget = _with_default(budget, default)
    if max_memory is not None:
        budget.max_memory = max_memory  # the solvers' memory estimates answer to it too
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




def _separate_in_duckdb(separation: str, grounder: str, db: object) -> bool:
    """Whether lazy MAP's separation runs in DuckDB (see ``infer_map``'s ``separation``)."""
    import importlib.util

    installed = all(importlib.util.find_spec(m) is not None for m in ("duckdb", "pyarrow"))
    if separation == "duckdb" and not installed:
        raise MLNValueError("separation 'duckdb' needs duckdb and pyarrow, not installed",
                            suggestion="pip install 'mlnlite[tables]', or --separation memory")
    if separation != "auto" or not installed:
        return separation == "duckdb"
    if grounder in ("duckdb", "auto"):
        return True
    source = str(getattr(db, "source", ""))
    from pathlib import Path

    return source == "<tables>" or source.lower().endswith((".duckdb", ".ddb")) or \
        Path(source).is_dir()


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
    lifted: str = "off",
    on_note: Callable[[str], None] | None = None,
    network: GroundNetwork | str | None = None,
    grounder: str = "memory",
    backend: object | None = None,
    windows: str = "auto",
    window_size: int | None = None,
) -> MarginalAnswer:
    """Return the marginal probability of every query atom of ``mln`` given ``db``.

    Grounds the full network within the grounder's limits (``max_clauses``, and
    ``max_memory``: by default 80% of the memory available): lazy grounding is
    for MAP only, so a network above them raises
    :class:`~mlnlite.errors.GroundingTooLargeError` located at the largest
    formula, with what to do instead.
    ``chains`` is a :class:`~mlnlite.inference.options.ChainOptions` (default:
    4 chains until every R-hat is below 1.01, every ESS at least 400 and every
    MCSE at most 0.005, or the time budget, 60 s by default, ends; with a fixed
    number of samples no default time budget applies); ``options`` the sampler's options object. See
    :func:`mlnlite.inference.marginals`. ``sampler="auto"``: exact enumeration
    in numpy for a network of at most 4,096 worlds (:mod:`mlnlite.inference.small`),
    else MC-SAT.
    ``lifted``: ``"auto"`` answers exactly without grounding when the model and
    evidence are liftable (FO^2, unary evidence; the answer's ``lifted`` is a
    :class:`~mlnlite.inference.lifted.LiftedMarginals`, ``network`` None), else
    grounds with a note saying why not; ``"on"`` raises instead of grounding;
    ``"bp"`` grounds and runs approximate lifted belief propagation.
    ``on_note`` receives the line saying why not lifted before grounding (then
    it is not in the answer's ``notes``).
    ``network`` (a network or a ``.mlnnet`` path) skips grounding, as in
    :func:`infer_map`.
    ``backend`` (a :class:`mlnlite.distributed.RayBackend`, as in :func:`infer_map`):
    partitioned Gibbs sampling on Ray workers.
    ``windows`` and ``window_size`` (a ``network`` given), as in :func:`infer_map`:
    Gibbs sweeps window by window
    (:func:`~mlnlite.inference.disk_windows.windowed_gibbs`, one chain of
    ``chains.samples`` sweeps after ``chains.burn_in``, or until the time
    budget without ``samples``; MC-SAT has no windowed form).
    """
    _check_windows(windows, window_size, network)
    notes: list[str] = []
    if network is None:
        lifted_ans, notes = _lifted_first("marginal", mln, db, query, closed_world, open_world,
                                          lifted, on_note)
        if lifted_ans is not None:
            return lifted_ans  # type: ignore[return-value]
    t0 = time.perf_counter()
    given = _given_network(network, max_memory)
    try:
        network = given if given is not None else _ground(
            mln, db, query, closed_world, open_world, False, max_clauses, max_memory, budget,
            grounder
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
    if given is not None and _use_windows(network, windows, "marginal", sampler, max_memory,
                                          backend, notes, on_note):
        return _windowed_marginals(network, options, chains, budget, time_limit, seed,
                                   max_memory, window_size, on_note, progress, notes, t_ground)
    if backend is not None:
        return _on_backend_marginals(network, backend, budget, time_limit, seed, on_note,
                                     t_ground, notes, chains, sampler)
    if sampler == "auto" and lifted != "bp":
        from mlnlite.inference.small import small_marginals

        t1 = time.perf_counter()
        small = small_marginals(network)
        if small is not None:
            return MarginalAnswer(small, network, t_ground, time.perf_counter() - t1, notes)
        sampler = "mcsat"
    from mlnlite.inference.marginal import DEFAULT_SAMPLING_SECONDS, marginals, warm_up

    # A fixed number of samples (-maxSteps) is what the user asked for: no default
    # deadline cuts it short; only their own time limit may.
    fixed = getattr(chains, "samples", None) is not None
    default = time_limit if time_limit is not None else (
        None if sampler == "exact" or fixed else DEFAULT_SAMPLING_SECONDS)
    if sampler in ("mcsat", "gibbs"):
        from mlnlite.inference.marginal.chains import check_chain_memory
        from mlnlite.inference.options import ChainOptions

        plan = chains if isinstance(chains, ChainOptions) else ChainOptions()
        # Refused before compiling or allocating anything (the samplers check again).
        check_chain_memory(network, plan, max_memory, "MC-SAT" if sampler == "mcsat" else
                           "Gibbs sampling", 2 if sampler == "mcsat" else 1)
    if lifted != "bp":
        warm_up(sampler)  # compiling is not sampling: before a default deadline starts
    budget = _with_default(budget, default)
    if max_memory is not None:
        budget.max_memory = max_memory  # the solvers' memory estimates answer to it too
    t1 = time.perf_counter()
    if lifted == "bp":
        from mlnlite.inference.lifted.bp import lifted_bp

        marg = lifted_bp(network, seed=seed, budget=budget)
    else:
        marg = marginals(
            network, sampler, chains=chains, options=options, budget=budget, seed=seed,
            progress=progress,
        )
    return MarginalAnswer(marg, network, t_ground, time.perf_counter() - t1, notes)


def _lifted_first(
    kind: str, mln: object, db: object, query: object, closed_world: Iterable[str],
    open_world: Iterable[str], lifted: str, on_note: Callable[[str], None] | None,
) -> tuple[object | None, list[str]]:
    """Return ``(the exact lifted answer or None, notes)`` for ``lifted=`` (``kind``: map/marginal).

    With ``on_note`` the line saying why the model is not lifted goes there at once,
    before grounding, instead of into the notes returned.
    """
    if lifted == "off":
        return None, []
    from mlnlite.inference.lifted import dispatch

    answer = dispatch.lifted_map_answer if kind == "map" else dispatch.lifted_marginal_answer
    ans, notes = answer(mln, db, query, closed_world, open_world, lifted)
    if ans is None and on_note is not None:
        for note in notes:
            on_note(note)
        notes = []
    return ans, notes


def _given_network(network: GroundNetwork | str | None,
                   max_memory: float | None = None) -> GroundNetwork | None:
    """Return ``network``, opening a ``.mlnnet`` path (memory-mapped, not loaded).

    Inference over a network on disk keeps its resident set under ``max_memory``.
    """
    if network is not None and max_memory is not None:
        from mlnlite.inference.disk_state import set_memory_budget

        set_memory_budget(max_memory)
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


# Rounds of the windowed walk when a component is cut across windows (block
# coordinate descent: a clause across a cut is improved from one side at a time);
# windows that are unions of components need one round (each is walked as a whole).
CUT_WINDOW_ROUNDS = 4


def _check_windows(windows: str, window_size: int | None, network: object) -> None:
    if windows not in ("auto", "on", "off"):
        raise MLNValueError(f"windows {windows!r}: expected 'auto', 'on' or 'off'",
                            suggestion="--windows auto|on|off")
    if window_size is not None and (not isinstance(window_size, int) or window_size < 1):
        raise MLNValueError(f"window size {window_size!r}: expected a whole number >= 1 of "
                            "clause occurrences", suggestion="--window-size 1000000")
    if network is None and (windows == "on" or window_size is not None):
        raise MLNValueError(
            "windowed inference is over a ground network given (network=, --network "
            "NET.mlnnet written by `mlnlite ground --out`), not over a model",
            suggestion="ground with `mlnlite ground ... --out net.mlnnet`, then `mlnlite "
            "infer --network net.mlnnet --windows`")


def _use_windows(network: GroundNetwork, windows: str, kind: str, method: str,
                 max_memory: float | None, backend: object | None, notes: list[str],
                 on_note: Callable[[str], None] | None = None) -> bool:
    """Whether a given network is solved window by window (``windows=``), with a note why.

    The note goes to ``on_note`` at once when given (before the long work), else to ``notes``.
    """
    say = on_note if on_note is not None else notes.append
    if windows == "off":
        return False
    from mlnlite.grounding.grounder import format_bytes
    from mlnlite.inference.disk_windows import windows_needed

    needed, need, limit = windows_needed(network, max_memory)
    if windows == "auto" and not needed:
        return False
    allowed = ("auto", "walksat") if kind == "map" else ("auto", "mcsat", "gibbs")
    what = "the windowed path runs MaxWalkSAT" if kind == "map" else \
        "the windowed path samples by Gibbs sweeps"
    if method not in allowed or backend is not None:
        asked = f"solver {method!r}" if kind == "map" else f"sampler {method!r}"
        if backend is not None:
            asked = f"backend {backend}"
        if windows == "on":
            raise MLNValueError(f"windowed inference cannot use {asked}: {what}",
                                suggestion="drop --windows, or the other option")
        say(f"the global state (about {format_bytes(need)}) does not fit the budget "
                     f"({format_bytes(limit)}), but {asked} was asked for: not windowed "
                     "(--windows on would refuse it)")
        return False
    if windows == "auto":
        say(f"the global state (about {format_bytes(need)}) does not fit the budget "
                     f"({format_bytes(limit)}): windowed inference, one window of the "
                     "network in memory at a time (--windows off: the global path)")
    if kind == "marginal" and method == "mcsat":
        say("MC-SAT has no windowed form: Gibbs sampling window by window instead")
    return True


def _count(n: int, what: str) -> str:
    return f"{n:,} {what}{'' if n == 1 else 's'}"


def _plan(network: GroundNetwork, window_size: int | None, max_memory: float | None,
          what: str, on_note: Callable[[str], None] | None, notes: list[str]) -> object:
    """Plan the windows (a union-find pass over the network) and say how many."""
    from mlnlite.inference.disk_windows import PageDropper, plan_windows, window_budget

    cap = window_size or window_budget(max_memory, network.n_atoms)
    plan = plan_windows(network, cap, between=PageDropper(network).release)
    cut = f", {plan.cut_components:,} cut across windows" if plan.cut_components else ""
    line = (f"windowed {what}: {_count(plan.n_windows, 'window')} of at most {cap:,} clause "
            f"occurrences ({plan.n_components:,} components{cut}) over {network.n_atoms:,} "
            f"atoms and {network.n_clauses:,} clauses")
    if on_note is not None:
        on_note(line)
    else:
        notes.append(line)
    return plan


def _windowed_map(network: GroundNetwork, options: object | None, budget: Budget | None,
                  time_limit: float | None, seed: int, max_memory: float | None,
                  window_size: int | None, break_hard: bool,
                  on_note: Callable[[str], None] | None,
                  progress: Callable[[int], None] | None, notes: list[str],
                  t_ground: float) -> MapAnswer:
    """MAP of a given network by :func:`~mlnlite.inference.disk_windows.windowed_walksat`."""
    from mlnlite.inference.disk_windows import windowed_walksat
    from mlnlite.inference.map.anytime import finish
    from mlnlite.inference.options import WalksatOptions

    opts = options if isinstance(options, WalksatOptions) else WalksatOptions()
    if opts.tries > 1:
        notes.append(f"windowed MaxWalkSAT makes one try ({opts.tries} tries asked): its "
                     f"{opts.max_flips:,} flips are spread over the windows")
    # The flips bound the walk; only the caller's limit cuts it (as --solver walksat).
    budget = _with_default(budget, time_limit)
    t1 = time.perf_counter()
    plan = _plan(network, window_size, max_memory, "MaxWalkSAT", on_note, notes)
    rounds = CUT_WINDOW_ROUNDS if plan.cut_components else 1  # type: ignore[attr-defined]
    out = windowed_walksat(
        network, max_flips=opts.max_flips, rounds=rounds, seed=seed, noise=opts.noise,
        tabu_length=opts.tabu_length, hard_weight=opts.hard_weight, descent=opts.descent,
        budget=budget, plan=plan, progress=progress,  # type: ignore[arg-type]
    )
    stats: dict[str, object] = {
        "solver": "windowed walksat", "flips": out.flips, "rounds": out.rounds,
        "rounds_planned": rounds, "windows": out.windows, "components": out.components,
        "cut_components": out.cut_components, "timed_out": budget.timed_out,
        "interrupted": budget.interrupted, "break_hard": break_hard,
        "search_seconds": out.seconds,
    }
    # A windowed search proves nothing: lower bound 0 (a cost is never negative), so
    # only a state of cost 0 that breaks no hard clause is called optimal.
    res = finish(network, out.state, 0.0, False, stats, scorer=lambda _s: out.checked)
    res.stats["seconds"] = time.perf_counter() - t1
    broken = float(network.stats.get("evidence_violated_hard_groundings", 0.0))
    return MapAnswer(res, network, network, False, t_ground, time.perf_counter() - t1,
                     broken, notes)


def _windowed_marginals(network: GroundNetwork, options: object | None, chains: object | None,
                        budget: Budget | None, time_limit: float | None, seed: int,
                        max_memory: float | None, window_size: int | None,
                        on_note: Callable[[str], None] | None,
                        progress: Callable[[int], None] | None, notes: list[str],
                        t_ground: float) -> MarginalAnswer:
    """Marginals of a given network by :func:`~mlnlite.inference.disk_windows.windowed_gibbs`."""
    from mlnlite.inference.disk_windows import windowed_gibbs
    from mlnlite.inference.marginal import DEFAULT_SAMPLING_SECONDS
    from mlnlite.inference.options import ChainOptions, GibbsOptions

    plan_opts = chains if isinstance(chains, ChainOptions) else ChainOptions()
    samples = plan_opts.samples
    default = time_limit if time_limit is not None else (
        None if samples is not None else DEFAULT_SAMPLING_SECONDS)
    budget = _with_default(budget, default)
    t1 = time.perf_counter()
    plan = _plan(network, window_size, max_memory, "Gibbs sampling", on_note, notes)
    out = windowed_gibbs(
        network, sweeps=samples, burn_in=plan_opts.burn_in, seed=seed,
        options=options if isinstance(options, GibbsOptions) else None, budget=budget,
        plan=plan, progress=progress,  # type: ignore[arg-type]
    )
    if not out.timed_out:
        reason = "samples"
    else:
        reason = "interrupted" if budget.interrupted else "time limit"
    stats: dict[str, object] = {
        "sampler": "windowed gibbs", "samples": out.sweeps, "chains": 1,
        "burn_in": plan_opts.burn_in, "windows": out.windows, "components": out.components,
        "cut_components": out.cut_components, "stop_reason": reason,
        "interrupted": budget.interrupted, "timed_out": budget.timed_out,
        "seconds": out.seconds,
    }
    marg = Marginals(out.marginals, stats)  # type: ignore[arg-type]
    return MarginalAnswer(marg, network, t_ground, time.perf_counter() - t1, notes)


def _with_default(budget: Budget | None, seconds: float | None) -> Budget:
    """Return ``budget`` with its default deadline set (``seconds`` from now), or a new one."""
    if budget is None:
        return Budget(seconds)
    budget.use_default(seconds)
    return budget


def _warm(backend: object, kind: str, budget: Budget | None) -> None:
    """Start the backend's workers; the seconds it takes are not inference (the limit moves)."""
    t0 = time.perf_counter()
    backend.warm(kind)  # type: ignore[attr-defined]
    if budget is not None and budget.deadline is not None:
        budget.deadline += time.perf_counter() - t0


def _on_backend_map(network: GroundNetwork | None, backend: object, budget: Budget | None,
                    time_limit: float | None, seed: int,
                    on_note: Callable[[str], None] | None, t_ground: float,
                    notes: list[str]) -> MapAnswer:
    """Return MAP from another backend (``backend.map``, e.g. partitioned on Ray workers)."""
    if network is None:
        raise MLNValueError(f"{backend} needs the full network; lazy grounding (--lazy) runs "
                            "in one process")
    from mlnlite.inference.map import default_time_budget

    _warm(backend, "map", budget)
    default = time_limit if time_limit is not None else default_time_budget(network)
    budget = _with_default(budget, default)
    t1 = time.perf_counter()
    res = backend.map(network, budget, seed, on_note)  # type: ignore[attr-defined]
    broken = float(network.stats.get("evidence_violated_hard_groundings", 0.0))
    return MapAnswer(res, network, network, False, t_ground, time.perf_counter() - t1,
                     broken, notes)


def _on_backend_marginals(network: GroundNetwork, backend: object, budget: Budget | None,
                          time_limit: float | None, seed: int,
                          on_note: Callable[[str], None] | None, t_ground: float,
                          notes: list[str], chains: object | None,
                          sampler: str) -> MarginalAnswer:
    """Return marginals from another backend (``backend.marginals``)."""
    from mlnlite.inference.marginal import DEFAULT_SAMPLING_SECONDS

    _warm(backend, "marginal", budget)
    fixed = getattr(chains, "samples", None) is not None
    default = time_limit if time_limit is not None else (
        None if fixed else DEFAULT_SAMPLING_SECONDS)
    budget = _with_default(budget, default)
    t1 = time.perf_counter()
    marg, more = backend.marginals(  # type: ignore[attr-defined]
        network, budget, seed, on_note, chains, sampler)
    return MarginalAnswer(marg, network, t_ground, time.perf_counter() - t1, notes + more)


__all__ = ["MapAnswer", "MarginalAnswer", "infer_map", "infer_marginals"]
