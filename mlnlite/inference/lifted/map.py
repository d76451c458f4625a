"""Exact lifted MAP of a liftable model: the cell decomposition in the (max, +) semiring.

Given which cell every constant takes, the binary atoms between two constants
appear in no other grounding, so each pair independently takes its best
assignment: the best world's log weight is, over cell-count vectors ``n``,
``max n . log u + sum_{k<l} n_k n_l log r*_kl + sum_k C(n_k, 2) log r*_kk``
with ``r*`` the pairwise factors maximised (not summed) over the pair's atoms.
That maximum over every count vector is exact, so the state built from it
(the first ``n_k`` constants of a group in cell ``k``, every pair at its best
assignment) is a proved most probable world.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from mlnlite.inference.lifted.cells import Decomposition, decompose, unsatisfiable_error
from mlnlite.inference.lifted.liftable import LiftedTheory


@dataclass(frozen=True, eq=False)
class LiftedMap:
    """A most probable world of a liftable model, stored per constant.

    ``cell_of[t][i]`` is the (pooled) cell of type ``t``'s ``i``-th constant;
    ``log_weight`` is the world's log weight summed over every grounding (the
    groundings that evidence decides included), proved maximal; ``cost`` the
    weight of the positive soft groundings it violates plus ``|w|`` of the
    negative ones it satisfies, over every grounding likewise.
    """

    theory: LiftedTheory
    decomposition: Decomposition
    cell_of: dict[str, np.ndarray]
    log_weight: float
    stats: dict[str, object] = field(default_factory=dict)

    @property
    def cost(self) -> float:
        """Weight of violated positive and satisfied negative soft groundings (all of them)."""
        return float(self.stats["cost"])

    def value(self, predicate: str, args: tuple[str, ...]) -> bool:
        """Return the atom's value in the world."""
        for t, preds in self.theory.unary.items():
            if predicate in preds:
                i = self.theory.groups[t].constants.index(args[0])
                return bool(self._cell_bit(t, predicate)[i])
        return bool(self.binary_values(predicate)[
            self.theory.groups[self.theory.binary[predicate][0]].constants.index(args[0]),
            self.theory.groups[self.theory.binary[predicate][1]].constants.index(args[1]),
        ])

    def _cell_bit(self, t: str, pred: str) -> np.ndarray:
        space = self.decomposition.spaces[t]
        local = self.cell_of[t] - self.decomposition.offsets[t]
        return space.bits[local, space.column(pred)]

    def binary_values(self, pred: str) -> np.ndarray:
        """``[n_a, n_b]`` values of a binary predicate (diagonal: the reflexive atoms)."""
        th, dec = self.theory, self.decomposition
        ta, tb = th.binary[pred]
        na, nb = len(th.groups[ta].constants), len(th.groups[tb].constants)
        if pred in th.false_predicates or (ta, tb) not in dec.tables and (
                tb, ta) not in dec.tables:
            return np.zeros((na, nb), dtype=bool)
        key = (ta, tb) if (ta, tb) in dec.tables else (tb, ta)
        tab = dec.tables[key]
        best = np.argmax(tab.log_f, axis=2)  # [C_a, C_b] best pair assignment
        if ta == tb:
            c = self.cell_of[ta] - dec.offsets[ta]
            v0 = tab.bits[best, tab.pair_atoms.index((pred, 0))]  # pred(s0, s1)
            v1 = tab.bits[best, tab.pair_atoms.index((pred, 1))]  # pred(s1, s0)
            i = np.arange(na)
            # Each unordered pair takes one assignment, the lower index in slot 0.
            out = np.where(i[:, None] < i[None, :], v0[np.ix_(c, c)], v1[np.ix_(c, c)].T)
            np.fill_diagonal(out, self._cell_bit(ta, pred))
            return out
        first = 0 if key == (ta, tb) else 1
        ca = self.cell_of[key[0]] - dec.offsets[key[0]]
        cb = self.cell_of[key[1]] - dec.offsets[key[1]]
        vals = tab.bits[best, tab.pair_atoms.index((pred, first))][np.ix_(ca, cb)]
        return vals if first == 0 else vals.T

    def rows(self) -> Iterator[tuple[str, float]]:
        """Yield ``(atom text, 0/1)`` for every query atom."""
        th = self.theory
        for q_pred, keys in th.query_keys.items():
            for t, preds in th.unary.items():
                if q_pred in preds:
                    names = th.groups[t].constants
                    bits = self._cell_bit(t, q_pred)
                    for i in range(len(names)) if keys is None else keys:
                        yield f"{q_pred}({names[int(i)]})", float(bits[int(i)])
                    break
            else:
                ta, tb = th.binary[q_pred]
                na, nb = th.groups[ta].constants, th.groups[tb].constants
                flat = self.binary_values(q_pred).reshape(-1)
                for k in range(len(flat)) if keys is None else keys:
                    i, j = divmod(int(k), len(nb))
                    yield f"{q_pred}({na[i]},{nb[j]})", float(flat[int(k)])


def lifted_map(theory: LiftedTheory) -> LiftedMap:
    """Return a proved most probable world of ``theory``.

    Raises
    ------
    UnsatisfiableError
        No world satisfies the hard clauses given the evidence.
    """
    t0 = time.perf_counter()
    dec = decompose(theory, "max")
    if not len(dec.log_terms) or not np.isfinite(np.max(dec.log_terms)):
        raise unsatisfiable_error(theory, "lifted MAP")
    best = int(np.argmax(dec.log_terms))
    counts = dec.counts[best].astype(np.int64)
    cell_of: dict[str, np.ndarray] = {}
    for t in theory.types:
        tg = theory.groups[t]
        cells = np.zeros(len(tg.constants), dtype=np.int64)
        for g in range(len(tg.fixed)):
            members = np.flatnonzero(tg.group_of == g)
            start = 0
            for k, (tk, gk) in enumerate(dec.eff_group):
                if (tk, gk) != (t, g):
                    continue
                cell = int(dec.eff_members[k][int(np.argmax(dec.eff_weights[k]))])
                cells[members[start:start + counts[k]]] = cell
                start += counts[k]
        cell_of[t] = cells
    log_weight = float(dec.log_terms[best]) + theory.constant_log_weight
    stats: dict[str, object] = {
        "solver": "lifted",
        "log_weight": log_weight,
        "cost": theory.positive_weight_total - log_weight,
        "effective_cells": len(dec.eff_members),
        "terms": int(len(dec.log_terms)),
        "seconds": time.perf_counter() - t0,
    }
    return LiftedMap(theory, dec, cell_of, log_weight, stats)


__all__ = ["LiftedMap", "lifted_map"]
