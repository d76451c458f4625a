"""The pseudo-likelihood's move matrix straight from join plans, without a ground network.

:class:`~mlnlite.learning.pll.PseudoLikelihood` needs, for every query atom
``a`` and first-order clause ``k``, ``D[a, k] = n_k(x) - n_k(x with a flipped)``
in the training world ``x``. Grounding the training network first costs every
grounding of every clause: with all predicates as query predicates that is tens
of millions of rows (13.9 GB on four UW-CSE areas) for a matrix with a few
hundred thousand entries. But a single flip changes a grounding's truth only in
two cases, and both are *violated groundings* of a clause variant, which the
join plans enumerate from the true atoms alone (``violated`` mode, the world as
evidence):

* the grounding is false in ``x``: flipping any of its query atoms satisfies it
  (``D -= 1`` for each distinct atom); these are the violated groundings of
  the clause itself;
* the grounding is true in ``x`` and false after flipping ``a``: the literals on
  ``a`` are all true and every other literal is false. For each set ``S`` of
  literal positions of one query predicate and one sign that can be the same
  atom, the variant with ``S`` negated and their arguments equated enumerates
  exactly these (``D += 1`` for ``a``); rows where another literal is also on
  ``a`` (a tautology) are dropped.

Hard clauses (unless learned) mark the moves that would break them instead. The
enumeration goes chunk by chunk, so memory is bounded by the matrix plus one
chunk. Networks with ``!`` blocks among the query predicates or soft evidence
are not handled here (:func:`supported` says so); the learner then grounds.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from mlnlite.errors import UnsatisfiableError
from mlnlite.grounding.evidence import EvidenceTables, build_evidence
from mlnlite.grounding.joins import ClausePlan
from mlnlite.logic.cnf import FOClause, Literal
from mlnlite.logic.database import Database
from mlnlite.logic.model import MLN, Domains
from mlnlite.logic.syntax import Atom, Const

__all__ = ["MoveMatrix", "move_matrix", "supported"]


@dataclass(frozen=True)
class MoveMatrix:
    """The moves of one training database: one per query atom.

    Attributes
    ----------
    D : scipy.sparse.csr_matrix, shape (n_moves, n_origins)
        Count decrease of each move (rows of hard-breaking moves included).
    move_predicate : ndarray of int64
        Index (in ``model.predicates``) of each move's predicate.
    breaks_hard : ndarray of bool
        Moves that would break a hard clause (probability zero).
    """

    D: sp.csr_matrix
    move_predicate: np.ndarray
    breaks_hard: np.ndarray


def supported(mln: MLN, db: Database, query: Sequence[str]) -> bool:
    """Whether :func:`move_matrix` applies: no query blocks, no soft evidence."""
    if any(mln.predicates[q].block_args for q in query):
        return False
    for table in db.atoms.values():
        for v in table.values():
            if v is not None and v not in (0.0, 1.0):
                return False
    return True


def move_matrix(
    mln: MLN,
    db: Database,
    query: Sequence[str],
    clauses: Sequence[FOClause],
    origin_of: np.ndarray,
    n_origins: int,
    *,
    learn_hard: bool = False,
    domains: Domains | None = None,
    check: Callable[[int, int, str], None] | None = None,
) -> MoveMatrix:
    """Return the pseudo-likelihood moves of ``db`` (every query atom flipped alone).

    Parameters
    ----------
    mln : MLN
        The model (with the unit clauses learnwts adds).
    db : Database
        The training world: every atom of a query predicate absent from it is false.
    query : sequence of str
        The non-evidence predicates.
    clauses : sequence of FOClause
        ``model_clauses(mln, domains)``; clause ``i`` has weight ``origin_of[i]``.
    origin_of : ndarray of int
        Global weight index of each clause.
    n_origins : int
        Number of weights.
    learn_hard : bool, default False
        Count hard clauses like soft ones.
    domains : Domains, optional
        The domains ``clauses`` were expanded over.
    check : callable, optional
        Called as ``check(done, total, clause_text)`` after each clause (progress,
        or a time limit that raises).
    """
    domains = domains or Domains.build(mln, [db])
    ev = build_evidence(mln, db, (), closed_world=list(mln.predicates), domains=domains)
    qset = set(query)
    offsets: dict[str, int] = {}
    total = 0
    move_pred = []
    for index, (name, t) in enumerate(ev.predicates.items()):
        if name in qset:
            offsets[name] = total
            total += t.n_atoms
            move_pred.append(np.full(t.n_atoms, index, dtype=np.int64))
    acc = _Accumulator(total, n_origins)
    breaks = np.zeros(total, dtype=bool)
    for done, (clause, origin) in enumerate(zip(clauses, origin_of, strict=True)):
        if check is not None:
            check(done, len(clauses), clause.text)
        hard = clause.hard and not learn_hard
        # Case 1: false in x; any flip of one of its query atoms satisfies it.
        for atoms in _violated(clause, ev, offsets):
            if hard:
                raise UnsatisfiableError(
                    f"a training database violates hard clause '{clause.text}'",
                    clause=clause.text,
                    suggestion="check the training data against this clause",
                )
            acc.add(_distinct(atoms), int(origin), -1.0)
        # Case 2: true in x, false once the atom of the positions S is flipped.
        for s in _position_sets(clause, qset):
            variant = _variant(clause, s)
            if variant is None:
                continue
            for atoms in _violated(variant, ev, offsets):
                a = atoms[:, s[0]]
                others = np.delete(atoms, list(s), axis=1)
                ok = ~(others == a[:, None]).any(axis=1) if others.shape[1] else None
                if ok is not None:
                    a = a[ok]
                if hard:
                    breaks[a] = True
                else:
                    acc.add(a[:, None], int(origin), 1.0)
    D = acc.matrix()
    move_predicate = np.concatenate(move_pred) if move_pred else np.zeros(0, np.int64)
    return MoveMatrix(D, move_predicate, breaks)


class _Accumulator:
    """Sums ``(move, origin) -> delta`` chunk by chunk into a small sparse matrix."""

    def __init__(self, n_moves: int, n_origins: int) -> None:
        self.n_moves, self.n_origins = n_moves, n_origins
        self.keys: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.pending = 0

    def add(self, atoms: np.ndarray, origin: int, delta: float) -> None:
        """Add ``delta`` for every valid (>= 0) atom id in ``atoms`` (rows x columns)."""
        flat = atoms[atoms >= 0]
        if len(flat) == 0:
            return
        key = flat.astype(np.int64) * self.n_origins + origin
        uk, counts = np.unique(key, return_counts=True)
        self.keys.append(uk)
        self.vals.append(counts * delta)
        self.pending += len(uk)
        if self.pending > 4_000_000:
            self._compact()

    def _compact(self) -> None:
        if len(self.keys) <= 1:
            return
        keys = np.concatenate(self.keys)
        vals = np.concatenate(self.vals)
        uk, inv = np.unique(keys, return_inverse=True)
        self.keys = [uk]
        self.vals = [np.bincount(inv.ravel(), weights=vals, minlength=len(uk))]
        self.pending = len(uk)

    def matrix(self) -> sp.csr_matrix:
        self._compact()
        if not self.keys:
            return sp.csr_matrix((self.n_moves, self.n_origins))
        keys, vals = self.keys[0], self.vals[0]
        nz = vals != 0
        keys, vals = keys[nz], vals[nz]
        return sp.csr_matrix(
            (vals, (keys // self.n_origins, keys % self.n_origins)),
            shape=(self.n_moves, self.n_origins),
        )


def _violated(
    clause: FOClause, ev: EvidenceTables, offsets: dict[str, int]
) -> Iterator[np.ndarray]:
    """Yield, per chunk, the move ids of each predicate literal of the violated groundings.

    Columns of non-query predicates are ``-1``.
    """
    plan = ClausePlan(clause, ev, mode="violated")
    lits = plan.pred_lits
    if not lits:
        return
    for keys in plan.run_chunks():
        atoms = np.full(keys.shape, -1, dtype=np.int64)
        for j, p in enumerate(lits):
            off = offsets.get(p.table.decl.name)
            if off is not None:
                atoms[:, j] = np.where(keys[:, j] >= 0, keys[:, j] + off, -1)
        yield atoms


def _distinct(atoms: np.ndarray) -> np.ndarray:
    """Blank repeated atom ids within each row, so a row counts each atom once."""
    out = atoms.copy()
    for j in range(1, out.shape[1]):
        dup = (out[:, :j] == out[:, j : j + 1]).any(axis=1)
        out[dup, j] = -1
    return out


# Position sets one clause may give before learning refuses it: each set is one join.
MAX_POSITION_SETS = 100_000


def _position_sets(clause: FOClause, query: set[str]) -> list[tuple[int, ...]]:
    """Return the sets of predicate-literal positions that may share one query atom.

    Only sets whose literals never put two different constants in one argument
    can be one atom: an expanded ``EXIST`` (``advisedBy(x, P1) v advisedBy(x, P2)
    v ...``, 68 literals on Tuffy's cse) has no such pair, so it gives 68
    singletons instead of all ``2^68`` subsets (which the enumeration once built,
    growing to 22 GB). Raises :class:`~mlnlite.errors.GroundingTooLargeError`
    when one clause would still give more than :data:`MAX_POSITION_SETS`.
    """
    positions = [
        (j, lit) for j, lit in enumerate(lit for lit in clause.literals if not lit.atom.is_internal)
    ]
    groups: dict[tuple[str, bool], list[tuple[int, tuple[object, ...]]]] = {}
    for j, lit in positions:
        if lit.atom.predicate in query:
            consts = tuple(a if _is_const(a) else None for a in lit.atom.args)
            groups.setdefault((lit.atom.predicate, lit.positive), []).append((j, consts))
    out: list[tuple[int, ...]] = []

    def extend(chosen: tuple[int, ...], fixed: tuple[object, ...], members: list, start: int
               ) -> None:
        for k in range(start, len(members)):
            j, consts = members[k]
            merged = []
            for a, b in zip(fixed, consts, strict=True):
                if a is not None and b is not None and a != b:
                    break
                merged.append(a if a is not None else b)
            else:
                out.append((*chosen, j))
                if len(out) > MAX_POSITION_SETS:
                    from mlnlite.errors import GroundingTooLargeError

                    raise GroundingTooLargeError(
                        f"pseudo-likelihood moves of clause '{clause.text}' need more than "
                        f"{MAX_POSITION_SETS:,} joins (sets of its literals that can be one atom)",
                        estimate=float(len(out)), limit=float(MAX_POSITION_SETS),
                        suggestion="split the clause into shorter ones, or learn "
                        "discriminatively (-d)",
                    )
                extend((*chosen, j), tuple(merged), members, k + 1)

    for members in groups.values():
        arity = len(members[0][1])
        extend((), (None,) * arity, members, 0)
    return out


def _variant(clause: FOClause, s: tuple[int, ...]) -> FOClause | None:
    """Return the clause with the predicate literals at positions ``s`` negated and equated.

    Its violated groundings are those where the literals of ``s`` are true, on
    one atom, and every other literal is false. ``None`` when the positions can
    never be one atom (different constants).
    """
    pred_positions = [i for i, lit in enumerate(clause.literals) if not lit.atom.is_internal]
    chosen = [pred_positions[j] for j in s]
    first = clause.literals[chosen[0]].atom
    extra: list[Literal] = []
    for i in chosen[1:]:
        other = clause.literals[i].atom
        for a, b in zip(first.args, other.args, strict=True):
            if a == b:
                continue
            if _is_const(a) and _is_const(b):
                return None
            # The literal `a != b` is false exactly where a = b.
            extra.append(Literal(False, Atom("=", (a, b))))
    lits = [lit.negated() if i in chosen else lit for i, lit in enumerate(clause.literals)]
    return FOClause(
        tuple(lits) + tuple(extra),
        clause.weight,
        clause.hard,
        clause.fixed,
        clause.formula_index,
        clause.var_types,
    )


def _is_const(t: object) -> bool:
    return isinstance(t, Const)
