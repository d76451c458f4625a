"""Exact marginals of a liftable model from its cell decomposition.

Term ``t`` of the partition function (a vector of cell counts) has probability
``p_t = term_t / Z``. Given the counts, which constants of a group take which
effective cell is uniform, a constant's cell within an effective cell follows
the cells' weights, and the binary atoms of a pair follow the pairwise factor
of the two cells. So a unary (or reflexive) atom's marginal is
``sum_k E[n_k] / n_g * P(atom | cell k)`` and a binary atom's is
``sum_{k,l} E[n_k (n_l - [k = l])] / (n_g (n_h - [g = h])) * P(atom | cells k, l)``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
from scipy.special import logsumexp

from mlnlite.inference.lifted.cells import Decomposition, decompose, unsatisfiable_error
from mlnlite.inference.lifted.liftable import LiftedTheory


@dataclass(frozen=True, eq=False)
class LiftedMarginals:
    """Exact marginals of every query atom, per group of interchangeable constants.

    ``unary[p][g]`` is ``P(p(a))`` for a constant ``a`` of group ``g`` of
    ``p``'s type (reflexive binary predicates: ``P(p(a, a))``, in
    ``reflexive``); ``binary[p][g, h]`` is ``P(p(a, b))`` for ``a != b`` of
    groups ``g`` and ``h``. ``log_z`` is the log partition function over every
    unknown atom, the groundings that evidence decides included.
    """

    theory: LiftedTheory
    log_z: float
    unary: dict[str, np.ndarray]
    reflexive: dict[str, np.ndarray]
    binary: dict[str, np.ndarray]
    stats: dict[str, object] = field(default_factory=dict)

    def probability(self, predicate: str, args: tuple[str, ...]) -> float:
        """Return ``P(predicate(args))`` for constant names ``args``."""
        th = self.theory
        if predicate in self.unary:
            ty = th.groups[self._type(predicate, 0)]
            return float(self.unary[predicate][ty.group_of[ty.constants.index(args[0])]])
        ta, tb = th.binary[predicate]
        ga, gb = th.groups[ta], th.groups[tb]
        ia, ib = ga.constants.index(args[0]), gb.constants.index(args[1])
        if ta == tb and ia == ib:
            return float(self.reflexive[predicate][ga.group_of[ia]])
        return float(self.binary[predicate][ga.group_of[ia], gb.group_of[ib]])

    def _type(self, predicate: str, pos: int) -> str:
        for t, preds in self.theory.unary.items():
            if predicate in preds:
                return t
        return self.theory.binary[predicate][pos]

    def per_constant(self, predicate: str) -> np.ndarray:
        """Marginals of a unary query predicate for every constant of its type, in order."""
        ty = self.theory.groups[self._type(predicate, 0)]
        return self.unary[predicate][ty.group_of]

    def rows(self) -> Iterator[tuple[str, float]]:
        """Yield ``(atom text, probability)`` for every query atom (n^2 for binary ones)."""
        th = self.theory
        for q_pred, keys in th.query_keys.items():
            if q_pred in self.unary:
                ty = th.groups[self._type(q_pred, 0)]
                probs = self.unary[q_pred][ty.group_of]
                idx = range(len(ty.constants)) if keys is None else keys
                for i in idx:
                    yield f"{q_pred}({ty.constants[int(i)]})", float(probs[int(i)])
                continue
            if q_pred in th.false_predicates:
                continue
            ta, tb = th.binary[q_pred]
            ga, gb = th.groups[ta], th.groups[tb]
            nb = len(gb.constants)
            pair = self.binary[q_pred][np.ix_(ga.group_of, gb.group_of)]
            if ta == tb:
                np.fill_diagonal(pair, self.reflexive[q_pred][ga.group_of])
            flat = pair.reshape(-1)
            idx = range(len(flat)) if keys is None else keys
            for k in idx:
                i, j = divmod(int(k), nb)
                yield f"{q_pred}({ga.constants[i]},{gb.constants[j]})", float(flat[int(k)])


def _expectations(dec: Decomposition) -> tuple[np.ndarray, np.ndarray]:
    """``E[n_k]`` and ``E[n_k (n_l - [k = l])]`` under the terms' distribution."""
    # Shift by the largest term and normalise by the sum itself: log terms reach 1e12 at
    # 10^6 constants, and subtracting log Z there leaves an error of 1e-4 in their sum.
    p = dec.signs * np.exp(dec.log_terms - np.max(dec.log_terms))
    p = p / p.sum()
    N = dec.counts
    e1 = p @ N
    e2 = (N * p[:, None]).T @ N - np.diag(e1)
    return e1, e2


def lifted_marginals(theory: LiftedTheory) -> LiftedMarginals:
    """Return the exact marginals of the query atoms of ``theory`` (and ``log Z``).

    Raises
    ------
    UnsatisfiableError
        No world satisfies the hard clauses given the evidence.
    """
    t0 = time.perf_counter()
    dec = decompose(theory, "sum")
    log_z = dec.log_z + theory.constant_log_weight
    if not np.isfinite(log_z):
        raise unsatisfiable_error(theory, "lifted count 0")
    e1, e2 = _expectations(dec)
    K = len(dec.eff_members)
    # Per effective cell and pooled cell: the cell's weight within its effective cell.
    total = len(dec.log_r)
    within = np.zeros((K, total))
    for k, (members, w) in enumerate(zip(dec.eff_members, dec.eff_weights, strict=True)):
        within[k, members] = w
    group_index = {}
    for k, (t, g) in enumerate(dec.eff_group):
        group_index.setdefault((t, g), []).append(k)
    unary: dict[str, np.ndarray] = {}
    reflexive: dict[str, np.ndarray] = {}
    binary: dict[str, np.ndarray] = {}
    wanted = set(theory.query_keys)
    for t in theory.types:
        space, tg = dec.spaces[t], theory.groups[t]
        sizes = tg.sizes
        off = dec.offsets[t]
        for col, pred in enumerate(space.atoms):
            if pred not in wanted:
                continue
            bit = np.zeros(total)
            bit[off:off + len(space.bits)] = space.bits[:, col]
            frac = within @ bit  # P(atom | effective cell)
            probs = np.zeros(len(tg.fixed))
            for g in range(len(tg.fixed)):
                ks = group_index.get((t, g), [])
                if sizes[g]:
                    probs[g] = float(np.sum(e1[ks] * frac[ks]) / sizes[g])
            (reflexive if pred in theory.binary else unary)[pred] = probs
    for pred, (ta, tb) in theory.binary.items():
        if pred not in wanted:
            continue
        key = (ta, tb) if (ta, tb) in dec.tables else (tb, ta)
        ga, gb = theory.groups[ta], theory.groups[tb]
        out = np.zeros((len(ga.fixed), len(gb.fixed)))
        tab = dec.tables.get(key)
        if tab is None:
            binary[pred] = out
            continue
        # The atom pred(a, b) with a in slot 0 of the table (types in the table's order).
        first = 0 if (ta, tb) == key else 1
        col = tab.pair_atoms.index((pred, first))
        with np.errstate(invalid="ignore", divide="ignore"):
            log_all = logsumexp(tab.log_f, axis=2)
            log_true = logsumexp(np.where(tab.bits[:, col][None, None, :], tab.log_f, -np.inf),
                                 axis=2)
            cond = np.where(np.isfinite(log_all), np.exp(log_true - log_all), 0.0)
        # Pooled [total, total] conditional, then between effective cells.
        pooled = np.zeros((total, total))
        oa, ob = dec.offsets[key[0]], dec.offsets[key[1]]
        pooled[oa:oa + cond.shape[0], ob:ob + cond.shape[1]] = cond
        eff = within @ pooled @ within.T  # P(atom | slot-0 cell k, slot-1 cell l)
        if first == 1:
            eff = eff.T
        sa, sb = ga.sizes, gb.sizes
        for g in range(len(ga.fixed)):
            for h in range(len(gb.fixed)):
                pairs = sa[g] * (sb[h] - (1 if (ta == tb and g == h) else 0))
                if pairs <= 0:
                    continue
                ks, ls = group_index.get((ta, g), []), group_index.get((tb, h), [])
                num = np.sum(e2[np.ix_(ks, ls)] * eff[np.ix_(ks, ls)])
                out[g, h] = float(num / pairs)
        binary[pred] = out
    stats: dict[str, object] = {
        "sampler": "lifted",
        "log_z": log_z,
        "cells": int(total),
        "effective_cells": int(K),
        "terms": int(len(dec.log_terms)),
        "seconds": time.perf_counter() - t0,
    }
    return LiftedMarginals(theory, log_z, unary, reflexive, binary, stats)


__all__ = ["LiftedMarginals", "lifted_marginals"]
