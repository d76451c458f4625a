"""Exporting a ground network for external MaxSAT and SAT solvers.

WCNF follows the MaxSAT Evaluation 2022+ format: ``h`` before hard clauses,
the weight before soft ones, variables are atom ids + 1. Weights must be
positive integers there, so soft weights are scaled by ``scale`` and rounded;
a clause of negative weight ``-w`` (which costs ``w`` when satisfied) becomes
its negation, one unit clause ``-l`` per literal of weight ``w / k`` each, the
approximation Alchemy also makes. Exactly-one blocks become hard clauses.
"""

from __future__ import annotations

from typing import TextIO

import numpy as np

from mlnlite.grounding.network import GroundNetwork


def _block_clauses(net: GroundNetwork) -> list[list[int]]:
    out: list[list[int]] = []
    for b in range(net.n_blocks):
        atoms = [int(a) + 1 for a in net.block(b)]
        out.append(atoms)
        for i in range(len(atoms)):
            for j in range(i + 1, len(atoms)):
                out.append([-atoms[i], -atoms[j]])
    return out


def write_wcnf(net: GroundNetwork, out: TextIO, scale: float = 1000.0) -> None:
    """Write ``net`` as WCNF (hard clauses with ``h``, soft weights times ``scale``)."""
    out.write(f"c mlnlite ground network: {net.n_atoms} atoms, {net.n_clauses} clauses\n")
    out.write(f"c soft weights scaled by {scale:g} and rounded\n")
    for lits, w, hard in net.clauses():
        body = " ".join(str(int(x)) for x in lits)
        if hard:
            out.write(f"h {body} 0\n")
            continue
        if w >= 0:
            iw = int(round(w * scale))
            if iw > 0:
                out.write(f"{iw} {body} 0\n")
        else:
            iw = int(round(-w * scale / len(lits)))
            if iw > 0:
                for x in lits:
                    out.write(f"{iw} {-int(x)} 0\n")
    for c in _block_clauses(net):
        out.write("h " + " ".join(map(str, c)) + " 0\n")


def write_cnf(net: GroundNetwork, out: TextIO, hard_only: bool = False) -> None:
    """Write DIMACS CNF: every clause (or only the hard ones) and the blocks, weights dropped."""
    rows = [[int(x) for x in lits] for lits, _, hard in net.clauses() if hard or not hard_only]
    rows += _block_clauses(net)
    out.write(f"p cnf {net.n_atoms} {len(rows)}\n")
    for r in rows:
        out.write(" ".join(map(str, r)) + " 0\n")


def soft_weight_total(net: GroundNetwork) -> float:
    """Sum of absolute soft weights (Alchemy's hard weight is this plus 10)."""
    return float(np.abs(net.weights[~net.hard]).sum())
