"""The clauses structure learning searches over: plain, typed, canonical up to renaming.

A :class:`Clause` is a tuple of :class:`Lit` (predicate, sign, arguments), where
an argument is a variable (an ``int``, numbered from 0 by first appearance) or a
constant (a ``str``). Only predicate literals appear: no functions, no internal
predicates (``=``, ``<``, ...), which the search neither creates nor refines.

Two clauses are the same when one is the other with its literals reordered and
its variables renamed; :func:`canonical` gives one representative of that class,
so duplicates are found by a dictionary look-up.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

from mlnlite.logic.cnf import FOClause
from mlnlite.logic.model import MLN
from mlnlite.logic.syntax import Const, Var

__all__ = ["Lit", "Clause", "canonical", "clause_text", "from_foclause", "variable_types", "n_vars"]

Arg = int | str


class _LitFields(NamedTuple):
    pred: str
    positive: bool
    args: tuple[Arg, ...]


class Lit(_LitFields):
    """A literal ``[!]pred(args)``; ``int`` arguments are variables, ``str`` ones constants.

    A tuple of its fields: the search hashes and compares clauses (tuples of
    literals) in every look-up of its caches and dedupe sets, and a tuple's hash
    and equality run in C (a dataclass' ran its Python methods, half a million
    calls per Sorter fit). The hash is the field tuple's hash, as it always was,
    and literals order as their field tuples.
    """

    def __reduce__(self) -> tuple:
        # Rebuilt from its fields: string hashes differ between processes.
        return (Lit, (self.pred, self.positive, self.args))

    def negated(self) -> Lit:
        """Return the literal of the other sign."""
        return Lit(self.pred, not self.positive, self.args)

    def variables(self) -> tuple[int, ...]:
        """Return the literal's variables in argument order (with repeats)."""
        # Kept once asked: the grounder and the operators ask at every step, and most
        # literals the operators make are never asked (found in the tried set first).
        out = self.__dict__.get("_vars")  # (not try/except: most literals are asked once)
        if out is None:
            out = tuple([a for a in self.args if isinstance(a, int)])
            object.__setattr__(self, "_vars", out)
        return out


Clause = tuple[Lit, ...]


def n_vars(clause: Clause) -> int:
    """Return the number of distinct variables."""
    return len({v for lit in clause for v in lit.variables()})


def variable_types(clause: Clause, mln: MLN) -> dict[int, str] | None:
    """Return each variable's type, or ``None`` when a variable is used at two types."""
    types: dict[int, str] = {}
    for lit in clause:
        decl = mln.predicates[lit.pred]
        if len(lit.args) != decl.arity:
            return None
        for a, t in zip(lit.args, decl.arg_types, strict=True):
            if isinstance(a, int) and types.setdefault(a, t) != t:
                return None
    return types


def _pattern(lit: Lit) -> tuple[object, ...]:
    # What a renaming cannot change: predicate, sign, constants, repeats within the literal.
    first: dict[int, int] = {}
    shape: list[object] = []
    for a in lit.args:
        if isinstance(a, str):
            shape.append(("c", a))
        else:
            shape.append(("v", first.setdefault(a, len(first))))
    return (lit.pred, not lit.positive, tuple(shape))


def _renamed(lits: tuple[Lit, ...]) -> Clause:
    names: dict[int, int] = {}
    out = []
    for lit in lits:
        args = tuple([a if isinstance(a, str) else names.setdefault(a, len(names))
                      for a in lit.args])  # fmt: skip
        # An unchanged literal is kept as it is (equal, and immutable): no new object.
        out.append(lit if args == lit.args else Lit(lit.pred, lit.positive, args))
    return tuple(out)


# Beyond this many tied orderings the first one is used (clauses that large are not searched).
_MAX_ORDERINGS = 5040


# canonical's results: a pure function of the clause, asked again for the same ordered
# clauses in every round of a search (each round re-derives the unit clauses' refinements).
_CANONICAL: dict[Clause, Clause] = {}
_CANONICAL_LIMIT = 50_000


def canonical(clause: Clause) -> Clause:
    """Return the representative of ``clause`` under literal reordering and variable renaming.

    Literals are sorted by what renaming preserves; among literals that tie, every
    ordering is tried and the lexicographically smallest renamed clause is kept.
    Duplicate literals are merged. Results are remembered (up to 50,000 clauses).
    """
    out = _CANONICAL.get(clause)
    if out is None:
        if len(_CANONICAL) >= _CANONICAL_LIMIT:
            _CANONICAL.clear()
        out = _CANONICAL[clause] = _canonical(clause)
    return out


# _pattern's results per literal: the operators make the same literals again and again.
_PATTERNS: dict[Lit, tuple[object, ...]] = {}


def _canonical(clause: Clause) -> Clause:
    known = _PATTERNS
    if len(known) >= _CANONICAL_LIMIT:
        known.clear()
    pats = []
    for lit in clause:
        p = known.get(lit)
        if p is None:
            p = known[lit] = _pattern(lit)
        pats.append(p)
    if len(set(pats)) == len(clause):
        # No two literals tie (nor repeat): the sort alone decides the order, whatever
        # order the literals come in, and there is one ordering to rename.
        return _renamed(tuple(lit for _, lit in sorted(zip(pats, clause, strict=True), key=_first)))
    return _by_orderings(clause)


def _by_orderings(clause: Clause) -> Clause:
    """Return :func:`canonical` by trying every ordering of tied literals (the general case)."""
    pattern = {lit: _pattern(lit) for lit in set(clause)}  # once per literal, not per use
    lits = sorted(pattern, key=pattern.__getitem__)
    groups = [list(g) for _, g in itertools.groupby(lits, key=pattern.__getitem__)]
    n_orders = math.prod(math.factorial(len(g)) for g in groups)
    if n_orders == 1 or n_orders > _MAX_ORDERINGS:
        return _renamed(tuple(lits))
    best: Clause | None = None
    best_key: tuple[object, ...] = ()
    for perm in itertools.product(*(itertools.permutations(g) for g in groups)):
        cand = _renamed(tuple(lit for g in perm for lit in g))
        key = tuple(_sort_key(lit) for lit in cand)
        if best is None or key < best_key:  # the best's key kept, not rebuilt per ordering
            best, best_key = cand, key
    assert best is not None
    return best


def _first(pair: tuple) -> object:
    return pair[0]


def _sort_key(lit: Lit) -> tuple[object, ...]:
    return (lit.pred, not lit.positive, tuple((isinstance(a, str), str(a)) for a in lit.args))


def is_tautology(clause: Clause) -> bool:
    """Return whether a literal and its negation both occur."""
    s = set(clause)
    return any(lit.negated() in s for lit in clause)


def is_connected(clause: Clause) -> bool:
    """Return whether the literals with variables are linked by shared variables.

    Zero-arity literals (``Pickup``, ``isCarrying``) have no variables to share
    and add no groundings, so they link to any clause; one literal is connected.
    """
    clause = tuple(lit for lit in clause if lit.args)
    if len(clause) <= 1:
        return True
    seen = {0}
    frontier = [0]
    while frontier:
        i = frontier.pop()
        vi = set(clause[i].variables())
        for j, lit in enumerate(clause):
            if j not in seen and vi & set(lit.variables()):
                seen.add(j)
                frontier.append(j)
    return len(seen) == len(clause)


def lit_text(lit: Lit) -> str:
    """Return ``!pred(a1, a2)`` (variables named ``a1, a2, ...`` as Alchemy writes them)."""
    args = ", ".join(a if isinstance(a, str) else f"a{a + 1}" for a in lit.args)
    atom = f"{lit.pred}({args})" if lit.args else lit.pred
    return atom if lit.positive else f"!{atom}"


def clause_text(clause: Clause) -> str:
    """Return the clause as ``.mln`` text, without weight."""
    return " v ".join(lit_text(lit) for lit in clause)


def from_foclause(fc: FOClause, mln: MLN) -> Clause | None:
    """Return a first-order clause in search form, or ``None`` if it has functions/comparisons."""
    names: dict[str, int] = {}
    out = []
    for lit in fc.literals:
        a = lit.atom
        if a.is_internal or a.predicate not in mln.predicates:
            return None
        args: list[Arg] = []
        for t in a.args:
            if isinstance(t, Var):
                args.append(names.setdefault(t.name, len(names)))
            elif isinstance(t, Const):
                args.append(t.name)
            else:
                return None
        out.append(Lit(a.predicate, lit.positive, tuple(args)))
    return tuple(out)
