"""From a model and training databases to labelled ground networks with aligned weights.

What Alchemy's ``learnwts`` does before optimising, in one place:

* check the non-evidence predicates (they must be declared) and the databases
  (not empty; no ``?`` atom among the labels);
* add a unit clause for every predicate that has none (``-noAddUnitClauses``
  turns it off), so each predicate's base rate gets a weight;
* merge the databases into one domain, or keep one network per database
  (``-multipleDatabases``);
* ground every database with ``training=True`` and align the networks' clause
  origins by clause text, because ``+`` expands per database domain;
* decide which weights are learned: not hard ones (unless asked; then their rows
  become soft) and not Tuffy's ``@`` fixed ones.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from mlnlite.errors import MLNEvidenceError, MLNTimeLimitError, MLNValueError
from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning.pll_moves import MoveMatrix, move_matrix, supported
from mlnlite.logic.cnf import FOClause, model_clauses
from mlnlite.logic.database import Database
from mlnlite.logic.model import MLN, Domains
from mlnlite.logic.syntax import Atom, Not, Var, WeightedFormula

__all__ = ["TrainingSet", "add_unit_clauses", "merge_databases", "prepare", "query_predicates"]


@dataclass(frozen=True, eq=False)
class TrainingSet:
    """Labelled networks sharing one weight vector.

    Attributes
    ----------
    model : MLN
        The model learned (with the added unit clauses).
    clause_texts : list of str
        The first-order clauses, one weight each (index = origin).
    networks : list of GroundNetwork
        One per training database (or one for all), origins re-numbered to
        ``clause_texts``; rows of learned hard clauses made soft.
    init : ndarray
        Starting weights (the file's weight for fixed clauses, 0 otherwise).
    learnable : ndarray of bool
        Which weights are learned.
    hard : ndarray of bool
        Which clauses stay hard (written with a final period).
    fixed : ndarray of bool
        Which clauses have a fixed (``@``) weight.
    clause_formula : list of int
        Index in ``model.formulas`` of each clause's formula (-1 when unknown).
    n_user_formulas : int
        Formulas of the input model; later ones are the added unit clauses.
    clauses : tuple of FOClause
        The first-order clause of each weight (its first occurrence).
    moves : tuple of MoveMatrix
        With ``pll_moves``: the pseudo-likelihood moves of each database, computed
        from join plans instead of ``networks`` (then empty).
    """

    model: MLN
    clause_texts: list[str]
    networks: list[GroundNetwork]
    init: np.ndarray
    learnable: np.ndarray
    hard: np.ndarray
    fixed: np.ndarray
    clause_formula: list[int]
    n_user_formulas: int
    clauses: tuple[FOClause, ...] = ()
    moves: tuple[MoveMatrix, ...] = ()

    @property
    def n_origins(self) -> int:
        """Number of first-order clauses."""
        return len(self.clause_texts)


def _is_unit(f: WeightedFormula, pred: str) -> bool:
    """Whether ``f`` is ``P(x, y)`` or ``!P(x, y)`` over distinct variables.

    ``!P(x)`` with weight ``w`` is ``P(x)`` with weight ``-w``: one base-rate
    weight per predicate, so no ``P(x)`` is added beside it.
    """
    g = f.formula.arg if isinstance(f.formula, Not) else f.formula
    if not isinstance(g, Atom) or g.predicate != pred:
        return False
    names = [a.name for a in g.args if isinstance(a, Var) and not a.per_constant]
    return len(names) == len(g.args) == len(set(names))


def add_unit_clauses(mln: MLN) -> MLN:
    """Return a copy of ``mln`` with a unit clause (weight to learn) per predicate lacking one."""
    formulas = list(mln.formulas)
    types = list(mln.formula_types)
    for name, decl in mln.predicates.items():
        if any(_is_unit(f, name) for f in mln.formulas):
            continue
        vs = tuple(Var(f"a{i + 1}") for i in range(decl.arity))
        formulas.append(WeightedFormula(Atom(name, vs), None))
        types.append({v.name: t for v, t in zip(vs, decl.arg_types, strict=True)})
    return replace(mln, formulas=formulas, formula_types=types)


def query_predicates(mln: MLN, names: Sequence[str] | None) -> list[str]:
    """Return the validated non-evidence predicates (all predicates when ``names`` is empty)."""
    if not names:
        return list(mln.predicates)
    return [mln.predicate(n.strip()).name for n in names if n.strip()]


def merge_databases(databases: Sequence[Database]) -> Database:
    """Return one database holding every atom and function value (Alchemy's single domain)."""
    out = Database(source="+".join(db.source for db in databases))
    for db in databases:
        for pred, table in db.atoms.items():
            out.atoms.setdefault(pred, {}).update(table)
        for f, table in db.functions.items():
            out.functions.setdefault(f, {}).update(table)
    return out


def _check_database(db: Database, query: Sequence[str], index: int) -> None:
    name = f"training database {index + 1} ({db.source})"
    if db.n_atoms == 0 and not db.functions:
        raise MLNEvidenceError(f"{name} is empty: it has no ground atom to learn from")
    for pred in query:
        for args, value in db.atoms.get(pred, {}).items():
            if value is None:
                raise MLNEvidenceError(
                    f"{name} has the unknown atom ?{pred}({', '.join(args)}); learning "
                    "needs every atom of a non-evidence predicate true or false",
                    suggestion="remove the '?' line (absent atoms are false)",
                )


def prepare(
    mln: MLN,
    databases: Sequence[Database],
    query: Sequence[str] | None = None,
    *,
    add_units: bool = True,
    multiple_databases: bool = False,
    learn_hard: bool = False,
    pll_moves: bool = False,
    deadline: float = math.inf,
    max_memory: float | None = None,
) -> TrainingSet:
    """Ground the training databases and line up one weight per first-order clause.

    Parameters
    ----------
    mln : MLN
        The model as read.
    databases : sequence of Database
        Training databases: the non-evidence predicates' atoms are labels, the
        rest evidence (closed world).
    query : sequence of str, optional
        Non-evidence predicates (``-ne``); all predicates when empty.
    add_units : bool, default True
        Add a unit clause per predicate lacking one.
    multiple_databases : bool, default False
        One network per database; otherwise the databases form one domain.
    learn_hard : bool, default False
        Learn the weights of hard clauses as well (their rows become soft).
    deadline : float, default inf
        A ``time.perf_counter()`` value: grounding stops between clauses once it
        is past, raising :class:`~mlnlite.errors.MLNTimeLimitError`.
    max_memory : float, optional
        The grounder's memory budget in bytes (default 80% of the memory available).
    pll_moves : bool, default False
        Compute the pseudo-likelihood's moves (:mod:`mlnlite.learning.pll_moves`)
        instead of grounding the networks, where that applies (no blocks among
        the query predicates, no soft evidence): memory in the size of the moves,
        not of the groundings.

    Returns
    -------
    TrainingSet
    """
    from mlnlite.grounding import ground

    if not databases:
        raise MLNValueError("weight learning needs at least one training database")
    preds = query_predicates(mln, query)
    for i, db in enumerate(databases):
        _check_database(db, preds, i)
    model = add_unit_clauses(mln) if add_units else mln
    dbs = list(databases) if multiple_databases else [merge_databases(databases)]
    index: dict[str, int] = {}
    meta: list[tuple[bool, bool, float, int]] = []  # hard, fixed, weight, formula
    first: list[FOClause] = []
    networks: list[GroundNetwork] = []
    local_moves: list[tuple[MoveMatrix, np.ndarray]] = []
    use_moves = pll_moves and all(supported(model, db, preds) for db in dbs)
    for db in dbs:
        domains = _domains(model, db)
        clauses = model_clauses(model, domains)
        local_to_global = np.empty(max(len(clauses), 1), dtype=np.int32)
        for k, cl in enumerate(clauses):
            if cl.text not in index:
                index[cl.text] = len(index)
                first.append(cl)
                meta.append(
                    (bool(cl.hard), bool(cl.fixed), float(cl.weight or 0.0), _formula_of(cl))
                )
            local_to_global[k] = index[cl.text]
        if use_moves:
            mm = move_matrix(
                model,
                db,
                preds,
                clauses,
                np.arange(len(clauses)),
                len(clauses),
                learn_hard=learn_hard,
                domains=domains,
                check=_deadline_check(deadline) or None,
            )
            local_moves.append((mm, local_to_global[: len(clauses)].copy()))
            continue
        # Training databases are complete (Alchemy without -withEM): every evidence
        # predicate is closed world, even one the database never mentions.
        closed = [p for p in model.predicates if p not in preds]
        try:
            net = ground(
                model,
                db,
                query=preds,
                closed_world=closed,
                training=True,
                domains=domains,
                progress=_deadline_check(deadline),
                max_memory=max_memory,
                deadline=deadline,
            )
        except MLNTimeLimitError as err:
            if "no weights learned" in err.message:
                raise
            raise MLNTimeLimitError(
                err.message.replace("while grounding", "while grounding the training data", 1)
                + ": no weights learned",
                suggestion=err.suggestion,
            ) from None
        networks.append(net)
        networks[-1] = replace(
            net,
            clause_origin=local_to_global[net.clause_origin]
            if net.n_clauses
            else net.clause_origin,
            origin_text=tuple(index),
        )
    hard = np.array([m[0] for m in meta], dtype=bool)
    fixed = np.array([m[1] for m in meta], dtype=bool)
    init = np.array([0.0 if (h or not f) else w for h, f, w, _ in meta])
    learnable = ~fixed & (~hard | learn_hard)
    if learn_hard and hard.any():
        networks = [_soften(n) for n in networks]
        hard = np.zeros_like(hard)
    texts = list(index)
    networks = [replace(n, origin_text=tuple(texts)) for n in networks]
    formula_of = [m[3] for m in meta]
    moves = tuple(_to_global(mm, cols, len(texts)) for mm, cols in local_moves)
    return TrainingSet(
        model,
        texts,
        networks,
        init,
        learnable,
        hard,
        fixed,
        formula_of,
        len(mln.formulas),
        tuple(first),
        moves,
    )


def _deadline_check(deadline: float) -> Callable[[int, int, str], None] | bool:
    """Return a grounding progress callback that stops at ``deadline`` (or False)."""
    if not math.isfinite(deadline):
        return False

    def check(done: int, total: int, text: str) -> None:
        if time.perf_counter() > deadline and done < total:
            raise MLNTimeLimitError(
                f"the time limit was reached while grounding the training data "
                f"({done} of {total} first-order clauses ground): no weights learned",
                suggestion="raise --time-limit, or learn from fewer databases",
            )

    return check


def _to_global(mm: MoveMatrix, local_to_global: np.ndarray, n_origins: int) -> MoveMatrix:
    """Re-number a move matrix's columns from one database's clauses to the shared weights."""
    coo = mm.D.tocoo()
    D = sp.csr_matrix(
        (coo.data, (coo.row, local_to_global[coo.col])), shape=(mm.D.shape[0], n_origins)
    )
    return replace(mm, D=D)


def _formula_of(clause: object) -> int:
    """Return the index of the formula a first-order clause came from, or -1."""
    for name in ("formula_index", "formula"):
        v = getattr(clause, name, None)
        if isinstance(v, int):
            return v
    return -1


def _domains(mln: MLN, db: Database) -> Domains:
    return Domains.build(mln, [db])


def _soften(net: GroundNetwork) -> GroundNetwork:
    return replace(net, hard=np.zeros(net.n_clauses, dtype=bool), weights=np.zeros(net.n_clauses))
