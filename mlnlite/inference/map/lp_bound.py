"""A certified lower bound on the MAP cost: the LP relaxation of the MaxSAT encoding.

Atoms become ``x in [0, 1]``; a literal's value is ``x`` or ``1 - x``. A positive
soft clause of weight ``w`` gets ``z <= sum of its literal values``, ``z <= 1``
and costs ``w (1 - z)``; a negative one (``|w|`` when satisfied) gets
``y >= each literal value`` and costs ``|w| y``; unit clauses are priced
directly; hard clauses need literal values summing to at least 1; blocks sum to
exactly 1. Any 0/1 state is feasible at its own cost, so the LP optimum is a
lower bound (Goemans and Williamson 1994 study this relaxation). Solved with
cvxpy and Clarabel (the ``lp`` extra), or SciPy's HiGHS when cvxpy is missing;
a small tolerance is subtracted so solver accuracy cannot overstate it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from mlnlite.grounding.network import GroundNetwork


def _problem(
    network: GroundNetwork,
) -> tuple[np.ndarray, float, sp.csr_matrix, np.ndarray, sp.csr_matrix]:
    """Return ``(c, const, A, b, E)``: minimise ``c v + const`` s.t. ``A v >= b``, ``E v = 1``.

    Built with array operations over the clause CSR (no loop over clauses).
    """
    n = network.n_atoms
    ptr = network.clause_ptr
    lits = network.clause_lits.astype(np.int64)
    sizes = np.diff(ptr)
    w = network.weights
    hard = network.hard
    lit_clause = np.repeat(np.arange(network.n_clauses), sizes)
    atoms = np.abs(lits) - 1
    sign = np.where(lits > 0, 1.0, -1.0)
    n_neg = np.bincount(lit_clause, weights=(lits < 0).astype(float), minlength=network.n_clauses)
    unit = ~hard & (sizes == 1)
    pos = ~hard & (sizes > 1) & (w > 0)
    neg = ~hard & (sizes > 1) & (w < 0)
    # Unit clauses: cost w (1 - val) for w > 0, |w| val for w < 0 (val = x or 1 - x):
    # the coefficient of x is -w * sign either way.
    ul = unit[lit_clause]
    c_obj = np.bincount(atoms[ul], weights=-w[lit_clause[ul]] * sign[ul], minlength=n)
    uw, us = w[lit_clause[ul]], sign[ul]
    const = float(uw[(uw > 0) & (us > 0)].sum() - uw[(uw < 0) & (us < 0)].sum())
    # One auxiliary variable per multi-literal soft clause.
    aux_of = np.full(network.n_clauses, -1, dtype=np.int64)
    multi = pos | neg
    aux_of[multi] = n + np.arange(int(multi.sum()))
    extra_obj = -w[multi]  # -w for z (positive), |w| for y (negative)
    const += float(w[pos].sum())
    # Row blocks: hard clauses, positive soft clauses, literals of negative soft clauses.
    row_of = np.full(network.n_clauses, -1, dtype=np.int64)
    one_row = hard | pos
    row_of[one_row] = np.arange(int(one_row.sum()))
    n1 = int(one_row.sum())
    l1 = one_row[lit_clause]
    rows = [row_of[lit_clause[l1]]]
    cols = [atoms[l1]]
    vals = [sign[l1]]
    pos_ids = np.flatnonzero(pos)
    rows.append(row_of[pos_ids])
    cols.append(aux_of[pos_ids])
    vals.append(-np.ones(len(pos_ids)))
    rhs1 = np.where(hard, 1.0 - n_neg, -n_neg)[one_row]
    ln = np.flatnonzero(neg[lit_clause])
    r2 = n1 + np.arange(len(ln))
    rows += [r2, r2]
    cols += [aux_of[lit_clause[ln]], atoms[ln]]
    vals += [np.ones(len(ln)), -sign[ln]]
    rhs2 = np.where(sign[ln] > 0, 0.0, 1.0)
    n_var = n + int(multi.sum())
    n_rows = n1 + len(ln)
    A = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(n_rows, n_var),
    )
    b_rows = np.repeat(np.arange(network.n_blocks), np.diff(network.block_ptr))
    E = sp.csr_matrix(
        (np.ones(len(b_rows)), (b_rows, network.block_atoms)), shape=(network.n_blocks, n_var)
    )
    return np.concatenate([c_obj, extra_obj]), const, A, np.concatenate([rhs1, rhs2]), E


def lp_lower_bound(network: GroundNetwork, method: str = "auto") -> float:
    """Return a lower bound on the optimal MAP cost from the LP relaxation.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    method : {"auto", "clarabel", "highs"}, default "auto"
        ``clarabel`` (through cvxpy), ``highs`` (SciPy); ``auto`` is HiGHS.

    Returns
    -------
    float
        The LP optimum minus ``1e-6 * (1 + |optimum|)``, never below 0; ``inf``
        when even the relaxation is infeasible (then no state satisfies the hard part).
    """
    c, const, A, b, E = _problem(network)
    if len(c) == 0:
        return max(const, 0.0)
    if method == "auto":
        method = "highs"
    if method == "clarabel":
        import cvxpy as cp

        v = cp.Variable(len(c))
        cons = [v >= 0, v <= 1]
        if A.shape[0]:
            cons.append(A @ v >= b)
        if E.shape[0]:
            cons.append(E @ v == 1)
        prob = cp.Problem(cp.Minimize(c @ v), cons)
        prob.solve(solver=cp.CLARABEL)
        if prob.status in ("infeasible", "infeasible_inaccurate"):
            return float("inf")
        value = float(prob.value)
    else:
        from scipy.optimize import linprog

        res = linprog(
            c,
            A_ub=-A if A.shape[0] else None,
            b_ub=-b if A.shape[0] else None,
            A_eq=E if E.shape[0] else None,
            b_eq=np.ones(E.shape[0]) if E.shape[0] else None,
            bounds=(0, 1),
            method="highs",
        )
        if res.status == 2:
            return float("inf")
        value = float(res.fun)
    opt = value + const
    return max(0.0, opt - 1e-6 * (1.0 + abs(opt)))
