"""Exact MAP as a mixed-integer program solved by HiGHS, with soft at-most-one cliques compacted.

The integer program is the LP relaxation of :mod:`mlnlite.inference.map.lp_bound`
with the atoms made binary (the auxiliary clause variables stay continuous: at
a 0/1 point of the atoms their optimal values are 0/1 anyway), plus one idea
that makes UW-CSE-like networks tractable:

**Soft at-most-one cliques.** "At most one advisor" grounds to one soft clause
``!x_i v !x_j`` of weight ``w`` for every pair of a clique ``S`` (on Tuffy's
``cse``: 154,904 of the 161,932 clauses). With ``k = sum_{i in S} x_i`` true
atoms they cost ``w k (k - 1) / 2``, a convex function of ``k``; so one
continuous ``t_S`` with the ``|S| - 1`` tangent rows
``t_S >= w (j k - j (j + 1) / 2)``, ``j = 1 .. |S| - 1``, prices the clique
exactly at every integer ``k`` and replaces ``|S| (|S| - 1) / 2`` pair clauses
(and their auxiliaries) by ``|S| - 1`` rows. Its LP relaxation is also much
tighter than the pairwise one (the pairwise relaxation sets every atom of the
clique to 1/2 at cost 0). :func:`find_cliques` groups the pair clauses by
weight and covers them greedily by cliques; pairs left over stay pair clauses.

With ``break_hard`` the optimum is lexicographic, as with RC2: first the fewest
broken hard *groundings* (each hard row gets a slack priced at its
multiplicity), proved by one solve, then the least soft cost with the number
of broken groundings held at that optimum, by a second solve.

HiGHS runs in its own thread (``highspy``), so a time limit or Ctrl-C cancels
it and the incumbent so far is kept; the MIP's dual bound minus a tolerance of
``1e-6 (1 + |bound|)`` is the reported lower bound (HiGHS's own feasibility and
optimality tolerances are about ``1e-7``).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget, run_interruptible
from mlnlite.inference.cliques import Cliques, find_cliques
from mlnlite.inference.map.cpi import _with_rows, rows_of
from mlnlite.inference.map.lp_bound import _problem

_BOUND_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class MipModel:
    """The integer program of a network: ``min c v + const`` over rows ``lo <= A v <= hi``."""

    cost: np.ndarray
    const: float
    A: sp.csr_matrix
    row_lo: np.ndarray
    row_hi: np.ndarray
    col_hi: np.ndarray
    integer: np.ndarray  # bool per column
    n_atoms: int
    slack_cols: np.ndarray  # column of each hard row's slack (break_hard), else empty
    slack_mult: np.ndarray  # groundings each slack stands for
    rest: GroundNetwork  # the network without the clique rows
    cliques: Cliques


# Peak bytes of building and solving the integer program per nonzero of its matrix
# (HiGHS copies the model for presolve and keeps its search tree), and a fixed part:
# measured 820, 500 and 415 bytes per nonzero at 0.1, 0.5 and 2 million nonzeros
# (bench/RESULTS.md, session 5).
MIP_BYTES_PER_NONZERO = 500
MIP_BYTES_FIXED = 40e6


def mip_memory_estimate(network: GroundNetwork) -> float:
    """Return the bytes :func:`solve_mip` may need on ``network``, before building anything.

    The matrix has at most one nonzero per literal plus one per clause (its
    auxiliary column); compacting cliques only removes rows.
    """
    nonzeros = len(network.clause_lits) + network.n_clauses
    return MIP_BYTES_FIXED + MIP_BYTES_PER_NONZERO * float(nonzeros)


# Seconds of building the integer program and handing it to HiGHS per nonzero (scipy,
# Python and pybind copies, no deadline inside): measured 1.3 us at 4 M nonzeros under
# load 10 (trans100 frustrated, bench/RESULTS.md session 6), rounded up; the exact
# phase does not start when the time left is less than twice this (HiGHS then has at
# least as long again to search).
MIP_BUILD_SECONDS_PER_NONZERO = 1.5e-6


def mip_build_seconds(network: GroundNetwork) -> float:
    """Return the estimated seconds of building and passing the integer program of ``network``."""
    return MIP_BUILD_SECONDS_PER_NONZERO * float(len(network.clause_lits) + network.n_clauses)


class _StoppedError(Exception):
    """The budget ran out between two steps of building the integer program."""


def build_model(network: GroundNetwork, break_hard: bool = False,
                stop: Callable[[], bool] | None = None) -> MipModel:
    """Return the integer program of ``network`` (see the module docstring).

    ``stop`` is asked between the building steps (each a pass over the network);
    when it says yes, :class:`_StoppedError` is raised.
    """
    def check() -> None:
        if stop is not None and stop():
            raise _StoppedError

    cliques = find_cliques(network)
    check()
    keep = np.ones(network.n_clauses, bool)
    keep[cliques.covered] = False
    rest = _with_rows(network, rows_of(network, np.flatnonzero(keep)))
    rest = replace(rest, multiplicity=network.multiplicity[keep])
    check()
    c, const, A, b, E = _problem(rest)
    check()
    n_var = len(c) if len(c) else network.n_atoms
    if not len(c):
        c = np.zeros(n_var)
        A = sp.csr_matrix((0, n_var))
        E = sp.csr_matrix((E.shape[0], n_var)) if E.shape[1] != n_var else E
    # Clique columns t_S and their tangent rows.
    n_cl = cliques.n_cliques
    t_col = n_var + np.arange(n_cl)
    rows, cols, vals, lo = [], [], [], []
    r = 0
    for s in range(n_cl):
        atoms = cliques.atoms[cliques.ptr[s] : cliques.ptr[s + 1]]
        w = float(cliques.weight[s])
        for j in range(1, len(atoms)):
            rows.extend([r] * (len(atoms) + 1))
            cols.extend(atoms.tolist())
            cols.append(int(t_col[s]))
            vals.extend([-w * j] * len(atoms))
            vals.append(1.0)
            lo.append(-w * j * (j + 1) / 2.0)
            r += 1
    n_col = n_var + n_cl
    # Hard rows get slacks when they may break.
    hard_rows = np.zeros(0, np.int64)
    slack_cols = np.zeros(0, np.int64)
    slack_mult = np.zeros(0)
    if break_hard:
        sizes = np.diff(rest.clause_ptr)
        pos = ~rest.hard & (sizes > 1) & (rest.weights > 0)
        one_row = rest.hard | pos
        hard_rows = (np.cumsum(one_row) - 1)[rest.hard]
        slack_cols = n_col + np.arange(len(hard_rows))
        slack_mult = rest.multiplicity[rest.hard].astype(np.float64)
        n_col += len(hard_rows)
    A = sp.csr_matrix(A, shape=(A.shape[0], n_col)) if A.shape[0] else sp.csr_matrix((0, n_col))
    if len(hard_rows):
        S = sp.csr_matrix(
            (np.ones(len(hard_rows)), (hard_rows, slack_cols)), shape=(A.shape[0], n_col)
        )
        A = A + S
    E = sp.csr_matrix(E, shape=(E.shape[0], n_col)) if E.shape[0] else sp.csr_matrix((0, n_col))
    C = sp.csr_matrix((vals, (rows, cols)), shape=(r, n_col))
    full = sp.vstack([A, E, C]).tocsr()
    row_lo = np.concatenate([b, np.ones(E.shape[0]), np.asarray(lo, float)])
    row_hi = np.concatenate([np.full(A.shape[0], np.inf), np.ones(E.shape[0]), np.full(r, np.inf)])
    cost = np.concatenate([c, np.ones(n_cl), np.zeros(len(hard_rows))])
    col_hi = np.concatenate([np.ones(n_var), np.full(n_cl, np.inf), np.ones(len(hard_rows))])
    integer = np.zeros(n_col, bool)
    integer[: network.n_atoms] = True
    return MipModel(
        cost, const, full, row_lo, row_hi, col_hi, integer, network.n_atoms,
        slack_cols, slack_mult, rest, cliques,
    )


def _columns(model: MipModel, state: np.ndarray) -> np.ndarray:
    """Return a full column vector for a 0/1 atom state (auxiliaries at their best values)."""
    x = np.zeros(len(model.cost))
    x[: model.n_atoms] = state
    rest = model.rest
    n = model.n_atoms
    sizes = np.diff(rest.clause_ptr)
    pos = ~rest.hard & (sizes > 1) & (rest.weights > 0)
    neg = ~rest.hard & (sizes > 1) & (rest.weights < 0)
    sat = rest.satisfied(state).astype(float) if rest.n_clauses else np.zeros(0)
    multi = pos | neg
    x[n : n + int(multi.sum())] = sat[multi]
    base = n + int(multi.sum())
    cl = model.cliques
    for s in range(cl.n_cliques):
        k = float(state[cl.atoms[cl.ptr[s] : cl.ptr[s + 1]]].sum())
        x[base + s] = cl.weight[s] * k * (k - 1) / 2.0
    if len(model.slack_cols):
        x[model.slack_cols] = 1.0 - sat[rest.hard]
    return x


_BANNER_SHOWN = False


def _highs() -> object:
    """Return a silent ``highspy.Highs`` (its first construction prints a banner on stdout)."""
    global _BANNER_SHOWN
    import highspy

    if _BANNER_SHOWN:
        h = highspy.Highs()
    else:
        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        _BANNER_SHOWN = True
    h.setOptionValue("output_flag", False)
    return h


@dataclass(frozen=True)
class MipOutcome:
    """Best state (None if HiGHS found none), the proved bound and how the solve ended."""

    state: np.ndarray | None
    objective: float
    lower_bound: float
    optimal: bool
    status: str
    seconds: float


def _solve(
    model: MipModel,
    cost: np.ndarray,
    extra_row: tuple[np.ndarray, float] | None,
    budget: Budget | None,
    threads: int,
    on_improve: Callable[[float, float], None] | None,
    relax: bool = False,
) -> MipOutcome:
    import highspy

    t0 = time.perf_counter()
    A, lo, hi = model.A, model.row_lo, model.row_hi
    if extra_row is not None:
        coef, ub = extra_row
        A = sp.vstack([A, sp.csr_matrix(coef.reshape(1, -1))]).tocsr()
        lo = np.concatenate([lo, [-np.inf]])
        hi = np.concatenate([hi, [ub]])
    h = _highs()
    lp = highspy.HighsLp()
    lp.num_col_ = len(cost)
    lp.num_row_ = A.shape[0]
    lp.col_cost_ = np.asarray(cost, float)
    lp.col_lower_ = np.zeros(len(cost))
    lp.col_upper_ = model.col_hi
    lp.row_lower_ = lo
    lp.row_upper_ = hi
    lp.offset_ = 0.0
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = A.indptr.astype(np.int32)
    lp.a_matrix_.index_ = A.indices.astype(np.int32)
    lp.a_matrix_.value_ = A.data.astype(float)
    lp.a_matrix_.num_row_ = A.shape[0]
    lp.a_matrix_.num_col_ = len(cost)
    if not relax:
        kind = highspy.HighsVarType
        lp.integrality_ = [kind.kInteger if i else kind.kContinuous for i in model.integer]
    h.passModel(lp)
    h.setOptionValue("mip_rel_gap", 0.0)
    h.setOptionValue("mip_abs_gap", 1e-9)
    h.setOptionValue("threads", max(1, int(threads)))
    if budget is not None and budget.deadline is not None:
        h.setOptionValue("time_limit", max(budget.remaining(), 0.01))
    # No warm start (``setSolution``): with presolve on, HiGHS 1.16 then reported a
    # wrong objective and "optimal" on a four-atom network (see the tests); the
    # caller keeps its own state and takes the better of the two.
    if on_improve is not None and not relax:

        def improving(e: object) -> None:
            out = e.data_out  # type: ignore[attr-defined]
            on_improve(float(out.objective_function_value), float(out.mip_dual_bound))

        h.cbMipImprovingSolution.subscribe(improving)
    h.HandleUserInterrupt = True

    def work() -> object:
        h.startSolve()
        while not h.wait(0.05)[0]:
            pass
        return None

    run_interruptible(work, budget, h.cancelSolve)
    status = h.modelStatusToString(h.getModelStatus())
    info = h.getInfo()
    seconds = time.perf_counter() - t0
    if status == "Infeasible":
        return MipOutcome(None, np.inf, np.inf, True, status, seconds)
    if relax:
        val = float(info.objective_function_value) if status == "Optimal" else -np.inf
        return MipOutcome(None, val, val, False, status, seconds)
    has = int(info.primal_solution_status) >= 2
    state = None
    obj = np.inf
    optimal = status == "Optimal"
    if has:
        cols = np.asarray(h.getSolution().col_value)
        state = cols[: model.n_atoms] > 0.5
        obj = float(info.objective_function_value)
        # Trust the solver's claim only when its objective is the state's own cost.
        own = float(np.dot(cost, _columns(model, state)))
        if abs(own - obj) > 1e-6 * (1.0 + abs(obj)):
            optimal = False
            status = f"{status} (objective {obj:.6g} disagrees with the state's {own:.6g})"
            obj = own
    bound = float(info.mip_dual_bound) if not optimal else obj
    if not optimal and "disagrees" in status:
        bound = -np.inf
    if not np.isfinite(bound):
        bound = -np.inf
    return MipOutcome(state, obj, bound, optimal, status, seconds)


def _lower(value: float, const: float) -> float:
    if value == -np.inf:
        return 0.0
    v = value + const
    return max(0.0, v - _BOUND_TOL * (1.0 + abs(v)))


@dataclass(frozen=True)
class MipResult:
    """What :func:`solve_mip` proved: the state, soft and broken-hard bounds, how it ended."""

    state: np.ndarray | None
    lower_bound: float  # on the soft cost (given the fewest broken hard groundings)
    hard_lower_bound: float  # on the broken hard groundings (0 without break_hard)
    optimal: bool
    status: str
    seconds: float
    cliques: int
    clique_rows_replaced: int


def solve_mip(
    network: GroundNetwork,
    budget: Budget | None = None,
    break_hard: bool = False,
    threads: int = 1,
    on_improve: Callable[[str, float, float], None] | None = None,
) -> MipResult:
    """Solve MAP on ``network`` with HiGHS; keep the incumbent when the budget ends.

    Parameters
    ----------
    network : GroundNetwork
        The network (any number of components).
    budget : Budget, optional
        Deadline and stop request; default none.
    break_hard : bool, default False
        Fewest broken hard groundings first (two solves, see the module docstring).
    threads : int, default 1
        HiGHS threads.
    on_improve : callable, optional
        Called with ``(what, value, dual bound)`` each time HiGHS improves its
        incumbent: ``what`` is "soft cost" (the network's cost convention) or,
        in the first solve with ``break_hard``, "broken hard groundings".

    Returns
    -------
    MipResult
        ``state`` is None when HiGHS found no state in time (or none exists:
        ``status == "Infeasible"``).
    """
    t0 = time.perf_counter()
    try:
        model = build_model(network, break_hard, None if budget is None else budget.expired)
    except _StoppedError:
        return MipResult(None, -np.inf, 0.0, False, "time limit reached while building",
                         time.perf_counter() - t0, 0, 0)
    user = on_improve

    def shifted(obj: float, bound: float) -> None:
        if user is not None:
            user("soft cost", obj + model.const, bound + model.const)

    def hard_phase(obj: float, bound: float) -> None:
        if user is not None:
            user("broken hard groundings", obj, bound)
    common = dict(model=model, budget=budget, threads=threads, on_improve=shifted)
    n_cl = model.cliques.n_cliques
    replaced = len(model.cliques.covered)
    hard_lb = 0.0
    if break_hard and len(model.slack_cols):
        hard_cost = np.zeros(len(model.cost))
        hard_cost[model.slack_cols] = model.slack_mult
        first = _solve(  # type: ignore[arg-type]
            cost=hard_cost, extra_row=None,
            **{**common, "on_improve": hard_phase},
        )
        if first.state is None or not first.optimal:
            lb = first.lower_bound
            hard_lb = max(0.0, float(np.ceil(lb - 1e-6))) if lb > -np.inf else 0.0
            return MipResult(
                first.state, 0.0, hard_lb, False, first.status,
                time.perf_counter() - t0, n_cl, replaced,
            )
        broken = float(round(first.objective))
        hard_lb = broken
        if not np.any(model.cost):  # nothing soft: the first solve's state is optimal
            return MipResult(
                first.state, 0.0, hard_lb, True, first.status,
                time.perf_counter() - t0, n_cl, replaced,
            )
        second = _solve(
            cost=model.cost, extra_row=(hard_cost, broken + 0.5), **common  # type: ignore[arg-type]
        )
        state = second.state if second.state is not None else first.state
        return MipResult(
            state, _lower(second.lower_bound, model.const), hard_lb, second.optimal,
            second.status, time.perf_counter() - t0, n_cl, replaced,
        )
    out = _solve(cost=model.cost, extra_row=None, **common)  # type: ignore[arg-type]
    if out.status == "Infeasible":
        seconds = time.perf_counter() - t0
        return MipResult(None, np.inf, 0.0, True, out.status, seconds, n_cl, replaced)
    return MipResult(
        out.state, _lower(out.lower_bound, model.const), 0.0, out.optimal, out.status,
        time.perf_counter() - t0, n_cl, replaced,
    )


def clique_lp_bound(network: GroundNetwork, budget: Budget | None = None) -> float:
    """Return the LP-relaxation lower bound with the clique rows (tighter than the pairwise LP)."""
    model = build_model(network)
    out = _solve(
        model=model, cost=model.cost, extra_row=None, budget=budget, threads=1,
        on_improve=None, relax=True,
    )
    if out.status == "Infeasible":
        return float("inf")
    return _lower(out.lower_bound, model.const)


__all__ = ["Cliques", "MipResult", "clique_lp_bound", "find_cliques", "solve_mip"]
