"""A lazy :class:`~mlnlite.inference.map.cpi.ClauseSource`: ground only what a state makes costly.

Cutting-plane inference (Riedel 2008) needs, for a state of the unknown atoms,
the ground clauses that state violates. :class:`LazyClauseSource` gets them
from the grounder's join plans in ``violated`` mode: the state is written into
a copy of the evidence tables as closed-world evidence (true atoms = evidence
true atoms plus the state's true atoms), and each first-order clause's plan
enumerates the groundings whose literals are all false, by joins, never by a
cross product. So a network too big to ground (Cora ``class``: up to 4e11
groundings) is solved from the few thousand clauses its states violate.

Conventions and limits:

* Atoms are the unknown atoms of open-world predicates (and explicit ``?``
  atoms of closed-world ones), numbered per predicate in key order; blocks as
  in the grounder.
* A negative-weight clause costs when *satisfied*, which ``violated`` mode
  cannot enumerate: such clauses are ground eagerly once (ordinary mode).
* Identical groundings of one clause become one row of weight ``w * count``
  and multiplicity ``count`` (so broken hard clauses are counted per grounding,
  as in the full network); rows of different clauses are kept apart (the cost
  is the same either way).
* Groundings evidence alone violates are constant: soft ones add to
  ``constant_cost``; hard ones raise :class:`UnsatisfiableError` naming the
  clause, unless ``break_hard`` (then they are counted in
  ``evidence_hard_violations``).
* Soft evidence (``0.8 P(A)``) is not supported here: use the full grounder.

This module is the one place in :mod:`mlnlite.inference` that uses the
grounder's evidence tables and join plans (beyond the network contract).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import replace

import numpy as np

from mlnlite._sorted_sets import union
from mlnlite.errors import MLNGroundingError, UnsatisfiableError
from mlnlite.grounding.evidence import (
    EvidenceTables,
    build_evidence,
    fixed_query_atoms,
    is_member,
    parse_query,
)
from mlnlite.grounding.grounder import block_groups
from mlnlite.grounding.joins import ClausePlan, GroundedClause
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.map.cpi import ClauseRows


class LazyClauseSource:
    """Violated ground clauses of a model, grounded on demand for each state.

    Parameters
    ----------
    mln : MLN
        The model (``mlnlite.logic.model.MLN``).
    db : Database
        Evidence.
    query : str or iterable of str
        Query predicates or partly ground atoms, as for :func:`mlnlite.grounding.ground`.
    closed_world, open_world : iterable of str
        World-assumption overrides (``-cw``/``-ow``).
    break_hard : bool, default False
        Count hard groundings evidence alone violates instead of raising.
    max_atoms : int, default 5_000_000
        Refuse when the network would have more unknown atoms than this.
    """

    def __init__(
        self,
        mln: object,
        db: object,
        query: str | Iterable[str] = (),
        closed_world: Iterable[str] = (),
        open_world: Iterable[str] = (),
        *,
        break_hard: bool = False,
        max_atoms: int = 5_000_000,
    ) -> None:
        from mlnlite.logic.cnf import model_clauses
        from mlnlite.logic.model import Domains

        self.mln = mln
        specs = []
        for q in [query] if isinstance(query, str) else list(query):
            specs.extend(parse_query(q, mln))  # type: ignore[arg-type]
        self.domains = Domains.build(mln, [db])  # type: ignore[arg-type]
        self.clauses = model_clauses(mln, self.domains)  # type: ignore[arg-type]
        self.ev = build_evidence(
            mln, db, specs, closed_world, open_world, domains=self.domains  # type: ignore[arg-type]
        )
        if any(len(t.soft_keys) for t in self.ev.predicates.values()):
            raise MLNGroundingError(
                "lazy grounding does not support soft evidence",
                suggestion="ground the full network (without --lazy)",
            )
        self.break_hard = break_hard
        self._number_atoms(max_atoms)
        self.constant_cost = 0.0
        self.evidence_hard_violations = 0
        self._row_ids: dict[int, dict[bytes, int]] = {}
        self._next_key = 0
        self._eager = self._ground_negative()
        self._template = self._build_template()
        self.calls = 0

    # ----------------------------------------------------------------- atoms
    def _number_atoms(self, max_atoms: int) -> None:
        self.unknown: dict[str, np.ndarray] = {}
        self.offset: dict[str, int] = {}
        total = 0
        for name, t in self.ev.predicates.items():
            if t.closed_world:
                keys = t.unknown_keys
            else:
                if t.n_atoms - len(t.true_keys) - len(t.false_keys) > max_atoms:
                    raise MLNGroundingError(
                        f"predicate {t.decl.signature} has {t.n_atoms:.3g} unknown atoms, "
                        f"above the lazy limit of {max_atoms:.3g}"
                    )
                keys = np.arange(t.n_atoms, dtype=np.int64)
                keys = keys[~(is_member(keys, t.true_keys) | is_member(keys, t.false_keys))]
            self.unknown[name] = keys
            self.offset[name] = total
            total += len(keys)
            if total > max_atoms:
                raise MLNGroundingError(
                    f"the network would have more than {max_atoms:.3g} unknown atoms"
                )
        self.n_atoms = total

    def _build_template(self) -> GroundNetwork:
        tables = list(self.ev.predicates.values())
        width = max((t.decl.arity for t in tables), default=0)
        atom_pred = np.zeros(self.n_atoms, np.int32)
        atom_args = np.full((self.n_atoms, width), -1, np.int32)
        is_query = np.zeros(self.n_atoms, bool)
        blocks: list[np.ndarray] = []
        for name, t in self.ev.predicates.items():
            keys, lo = self.unknown[name], self.offset[name]
            if len(keys) == 0:
                continue
            atom_pred[lo : lo + len(keys)] = t.index
            atom_args[lo : lo + len(keys), : t.decl.arity] = t.decode(keys)
            if t.is_query:
                qk = t.query_keys
                is_query[lo : lo + len(keys)] = True if qk is None else is_member(keys, qk)
            if t.decl.block_args and not t.closed_world:
                blocks.extend(block_groups(t, keys, lo, self.ev, False))
        bptr = np.concatenate([[0], np.cumsum([len(b) for b in blocks])]).astype(np.int64)
        return GroundNetwork(
            atom_predicate=atom_pred,
            atom_args=atom_args,
            is_query=is_query,
            clause_ptr=np.zeros(1, np.int64),
            clause_lits=np.zeros(0, np.int32),
            weights=np.zeros(0),
            hard=np.zeros(0, bool),
            clause_origin=np.zeros(0, np.int32),
            block_ptr=bptr,
            block_atoms=np.concatenate(blocks) if blocks else np.zeros(0, np.int64),
            predicate_names=tuple(self.ev.predicates),
            constant_names=tuple(self.ev.domains.constant_names),
            origin_text=tuple(c.text for c in self.clauses),
            fixed_query=fixed_query_atoms(self.ev),
        )

    def template(self) -> GroundNetwork:
        """Return the network's atoms and blocks, without clauses."""
        return self._template

    # --------------------------------------------------------------- clauses
    def _rows(self, origin: int, g: object, signs_lits: list) -> ClauseRows | None:
        """Map a GroundedClause's key matrix to signed atom ids; merge, key, weigh."""
        clause = self.clauses[origin]
        keys = g.keys  # type: ignore[attr-defined]
        if len(keys) == 0 or not g.literals:  # type: ignore[attr-defined]
            return None
        lits = np.zeros(keys.shape, dtype=np.int64)
        for j, p in enumerate(g.literals):  # type: ignore[attr-defined]
            name = p.table.decl.name
            col = keys[:, j]
            unk = self.unknown[name]
            if len(unk) == 0:
                continue
            pos = np.minimum(np.searchsorted(unk, col), len(unk) - 1)
            hit = (col >= 0) & (unk[pos] == col)
            ids = pos + self.offset[name] + 1
            lits[hit, j] = np.where(p.positive, ids[hit], -ids[hit])
        lits = np.sort(lits, axis=1)  # zeros (evidence-false literals) are dropped below
        empty = (lits == 0).all(axis=1)
        if empty.any():
            n_bad = int(empty.sum())
            if clause.hard:
                if not self.break_hard:
                    raise UnsatisfiableError(
                        f"the evidence violates hard clause '{clause.text}' ({n_bad} "
                        f"grounding{'s' if n_bad > 1 else ''} false)",
                        clause=clause.text,
                        location=self.mln.formula_location(clause.formula_index),
                        suggestion="check the evidence against this clause",
                    )
                if self.calls == 0:  # the same groundings come back every call
                    self.evidence_hard_violations += n_bad
            elif clause.weight > 0 and self.calls == 0:
                self.constant_cost += clause.weight * n_bad
            lits = lits[~empty]
        if len(lits) == 0:
            return None
        # Duplicate literals inside a row become zeros; rows are then canonical.
        dup = np.zeros_like(lits, dtype=bool)
        dup[:, 1:] = lits[:, 1:] == lits[:, :-1]
        lits[dup] = 0
        order = np.argsort(np.abs(lits), axis=1, kind="stable")
        lits = np.take_along_axis(lits, order, axis=1)
        uniq, counts = np.unique(lits, axis=0, return_counts=True)
        nz = uniq != 0
        sizes = nz.sum(axis=1)
        flat = uniq[nz].astype(np.int32)  # row-major: each row's literals, sorted by atom
        keys = self._row_keys(origin, uniq)
        if clause.hard:
            weights = np.full(len(uniq), np.inf)
        else:
            weights = clause.weight * counts.astype(np.float64)
        return ClauseRows(
            keys,
            np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
            flat,
            weights,
            np.full(len(uniq), bool(clause.hard)),
            np.full(len(uniq), origin, np.int32),
            counts.astype(np.float64),
        )

    def _row_keys(self, origin: int, uniq: np.ndarray) -> np.ndarray:
        """Return an exact id per row: equal (origin, literals) get equal ids across calls.

        A hash of the literals is not enough: two rows with one key would make the
        cutting-plane driver skip a costly clause it never saw, and then claim an
        optimum it has not proved (seen on Cora ``class``). The ids come from a
        dictionary over the rows' bytes, so distinct rows never share one.
        """
        table = self._row_ids.setdefault(origin, {})
        rows = np.ascontiguousarray(uniq, dtype=np.int64)
        view = rows.view(np.dtype((np.void, rows.shape[1] * 8))).ravel()
        out = np.empty(len(rows), dtype=np.int64)
        for i, b in enumerate(view.tolist()):
            k = table.get(b)
            if k is None:
                k = table[b] = self._next_key
                self._next_key += 1
            out[i] = k
        return out

    def _ground_negative(self) -> list[ClauseRows]:
        out = []
        for origin, clause in enumerate(self.clauses):
            if clause.hard or clause.weight >= 0:
                continue
            rows = self._rows(origin, self._ground_in_full(ClausePlan(clause, self.ev)), [])
            if rows is not None:
                out.append(rows)
        return out

    def _ground_in_full(self, plan: ClausePlan) -> GroundedClause:
        """Every grounding of a (negative-weight) clause's plan on the evidence."""
        return plan.run()

    def _state_tables(self, state: np.ndarray) -> EvidenceTables:
        preds = {}
        for name, t in self.ev.predicates.items():
            keys, lo = self.unknown[name], self.offset[name]
            true = keys[state[lo : lo + len(keys)]] if len(keys) else keys
            preds[name] = replace(
                t,
                closed_world=True,
                true_keys=union(t.true_keys, true).astype(np.int64),
                unknown_keys=np.zeros(0, np.int64),
                soft_keys=np.zeros(0, np.int64),
                soft_probs=np.zeros(0),
            )
        return replace(self.ev, predicates=preds)

    def violated(self, state: np.ndarray) -> ClauseRows:
        """Return the rows ``state`` makes costly (violated positive/hard, eager negative)."""
        state = np.asarray(state, dtype=bool)
        find = self._violated_finder(state)
        parts = list(self._eager)
        for origin, clause in enumerate(self.clauses):
            if not clause.hard and clause.weight <= 0:
                continue
            rows = self._rows(origin, find(origin, clause), [])
            if rows is not None:
                parts.append(rows)
        self.calls += 1
        return _concat_all(parts)

    def _violated_finder(self, state: np.ndarray) -> Callable[[int, object], GroundedClause]:
        """Return ``find(origin, clause)``: the clause's groundings ``state`` violates."""
        ev = self._state_tables(state)
        return lambda origin, clause: ClausePlan(clause, ev, mode="violated").run()


def _concat_all(parts: list[ClauseRows]) -> ClauseRows:
    if not parts:
        return ClauseRows(
            np.zeros(0, np.int64), np.zeros(1, np.int64), np.zeros(0, np.int32),
            np.zeros(0), np.zeros(0, bool), np.zeros(0, np.int32), np.zeros(0),
        )
    ptrs = [parts[0].ptr]
    base = parts[0].ptr[-1]
    for p in parts[1:]:
        ptrs.append(base + p.ptr[1:])
        base += p.ptr[-1]
    return ClauseRows(
        np.concatenate([p.keys for p in parts]),
        np.concatenate(ptrs),
        np.concatenate([p.lits for p in parts]),
        np.concatenate([p.weights for p in parts]),
        np.concatenate([p.hard for p in parts]),
        np.concatenate([p.origin for p in parts]),
        np.concatenate([p.multiplicity for p in parts]),
    )


__all__ = ["LazyClauseSource"]
