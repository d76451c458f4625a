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
    """Return ``(c, const, A, b, E)``: minimise ``c v + const`` s.t. ``A v >= b``, ``E v = 1``."""
    n = network.n_atoms
    c_obj = np.zeros(n)
    const = 0.0
    sizes = np.diff(network.clause_ptr)
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    rhs: list[float] = []
    n_aux = 0
    n_rows = 0
    extra_obj: list[float] = []
    for c in range(network.n_clauses):
        lits = network.clause(c)
        atoms = np.abs(lits) - 1
        sign = np.where(lits > 0, 1.0, -1.0)
        n_neg = float((lits < 0).sum())
        w = float(network.weights[c])
        if network.hard[c]:
            # sum of literal values >= 1
            rows.append(np.full(len(atoms), n_rows))
            cols.append(atoms)
            vals.append(sign)
            rhs.append(1.0 - n_neg)
            n_rows += 1
        elif sizes[c] == 1:
            # Cost is w (1 - val) for w > 0 and |w| val for w < 0, val = x or 1 - x;
            # in both cases the coefficient of x is -w * sign.
            a, s = int(atoms[0]), float(sign[0])
            c_obj[a] += -w * s
            if w > 0 and s > 0:
                const += w
            elif w < 0 and s < 0:
                const += -w
        elif w > 0:
            aux = n + n_aux
            n_aux += 1
            extra_obj.append(-w)
            const += w
            # sum of literal values - z >= 0
            rows.append(np.full(len(atoms) + 1, n_rows))
            cols.append(np.append(atoms, aux))
            vals.append(np.append(sign, -1.0))
            rhs.append(-n_neg)
            n_rows += 1
        elif w < 0:
            aux = n + n_aux
            n_aux += 1
            extra_obj.append(-w)
            # y - val >= 0 for each literal
            for a, s in zip(atoms, sign, strict=True):
                rows.append(np.array([n_rows, n_rows]))
                cols.append(np.array([aux, a]))
                vals.append(np.array([1.0, -s]))
                rhs.append(0.0 if s > 0 else 1.0)
                n_rows += 1
    n_var = n + n_aux
    c_full = np.concatenate([c_obj, np.asarray(extra_obj)])
    if rows:
        A = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(n_rows, n_var),
        )
    else:
        A = sp.csr_matrix((0, n_var))
    b_rows = np.repeat(np.arange(network.n_blocks), np.diff(network.block_ptr))
    E = sp.csr_matrix(
        (np.ones(len(b_rows)), (b_rows, network.block_atoms)), shape=(network.n_blocks, n_var)
    )
    return c_full, const, A, np.asarray(rhs), E


def lp_lower_bound(network: GroundNetwork, method: str = "auto") -> float:
    """Return a lower bound on the optimal MAP cost from the LP relaxation.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    method : {"auto", "clarabel", "highs"}, default "auto"
        ``clarabel`` (through cvxpy), ``highs`` (SciPy); ``auto`` prefers Clarabel.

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
        try:
            import cvxpy  # noqa: F401

            method = "clarabel"
        except ImportError:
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
