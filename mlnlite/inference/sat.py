"""Satisfiability of the hard part (hard clauses and blocks) with a SAT solver.

Used to start samplers in a state that satisfies every hard clause, and to name
one clause of an unsatisfiable core when no such state exists.
"""

from __future__ import annotations

import numpy as np
from pysat.card import CardEnc, EncType
from pysat.solvers import Solver

from mlnlite.errors import UnsatisfiableError
from mlnlite.grounding.network import GroundNetwork


def block_clauses(network: GroundNetwork, top: int) -> tuple[list[list[int]], int]:
    """Return CNF clauses saying "exactly one atom per block" and the new top variable."""
    out: list[list[int]] = []
    for b in range(network.n_blocks):
        lits = [int(a) + 1 for a in network.block(b)]
        out.append(lits)
        if len(lits) > 1:
            enc = EncType.pairwise if len(lits) <= 6 else EncType.seqcounter
            amo = CardEnc.atmost(lits=lits, bound=1, top_id=top, encoding=enc)
            top = max(top, amo.nv)
            out.extend(amo.clauses)
    return out, top


def unsatisfiable(network: GroundNetwork, clause: int | None) -> UnsatisfiableError:
    """Return the error naming ground clause ``clause`` (None: the blocks alone conflict)."""
    if clause is None:
        return UnsatisfiableError("the mutually exclusive and exhaustive (!) blocks conflict")
    text = network.clause_text(clause)
    origin = network.origin_text[network.clause_origin[clause]] if network.origin_text else ""
    where = f" (from `{origin}`)" if origin else ""
    return UnsatisfiableError(
        f"the hard clauses cannot all be satisfied given the evidence; "
        f"one clause of a conflict: {text}{where}",
        clause=text,
        suggestion="check the evidence against the hard formulas, or let hard clauses break",
    )


def hard_model(network: GroundNetwork, phases: np.ndarray | None = None) -> np.ndarray:
    """Return a state satisfying every hard clause and block, or raise.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    phases : numpy.ndarray, optional
        Preferred value per atom (the solver's decision phases).

    Raises
    ------
    UnsatisfiableError
        No such state exists; the message names one clause of an unsatisfiable core.
    """
    n = network.n_atoms
    top = n
    hard_ids = np.flatnonzero(network.hard)
    blocks, top = block_clauses(network, top)
    selectors = {}
    with Solver(name="cd19") as solver:
        for cl in blocks:
            solver.add_clause(cl)
        for c in hard_ids:
            top += 1
            selectors[top] = int(c)
            solver.add_clause([int(x) for x in network.clause(c)] + [-top])
        if phases is not None:
            solver.set_phases([i + 1 if phases[i] else -(i + 1) for i in range(n)])
        if solver.solve(assumptions=list(selectors)):
            model = solver.get_model() or []
            state = np.zeros(n, dtype=bool)
            for lit in model:
                if 0 < lit <= n:
                    state[lit - 1] = True
            return state
        core = solver.get_core() or []
    named = [selectors[s] for s in core if s in selectors]
    raise unsatisfiable(network, min(named) if named else None)
