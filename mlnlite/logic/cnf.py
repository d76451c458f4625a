"""Formulas to weighted first-order clauses, with Alchemy's rules.

For each weighted formula, in order:

1. ``+x`` variables expand into one formula per constant of ``x``'s type, each
   with its own (copy of the) weight.
2. ``*`` atoms expand into every sign combination (``2^k`` formulas).
3. Implications and equivalences are eliminated, negations pushed inward
   (flipping quantifiers), ``EXIST`` expanded into a disjunction over the
   domain (no Skolemisation), ``FORALL`` variables renamed apart and dropped
   (free variables are universally quantified), and ``v`` distributed over ``^``.
4. Duplicate literals are merged, tautologies and clauses made true by a
   comparison of constants dropped, literals made false by one removed.
5. Weights: a hard formula gives hard clauses. A soft formula that is a
   conjunction of two or more literals stays one clause: its negation, with
   the negated weight (``2 P(x) ^ Q(x)`` is ``-2 !P(x) v !Q(x)``). Otherwise the
   weight is divided equally among the formula's clauses.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass, field

from mlnlite.errors import MLNFormulaError
from mlnlite.logic.model import MLN, Domains
from mlnlite.logic.syntax import (
    And,
    Atom,
    Const,
    Equiv,
    Exists,
    Forall,
    Formula,
    Func,
    Implies,
    Not,
    Or,
    Term,
    Var,
    WeightedFormula,
    atoms_of,
    free_variables,
    term_variables,
)

# A formula whose CNF exceeds this many clauses is almost surely a mistake
# (an equivalence chain or a wide EXIST), and would exhaust memory when grounded.
MAX_CLAUSES_PER_FORMULA = 100_000


@dataclass(frozen=True)
class Literal:
    """An atom or its negation."""

    positive: bool
    atom: Atom

    def negated(self) -> Literal:
        """Return the opposite literal."""
        return Literal(not self.positive, self.atom)

    def __str__(self) -> str:
        if self.positive:
            return str(self.atom)
        if self.atom.predicate == "=":
            return f"{self.atom.args[0]} != {self.atom.args[1]}"
        if self.atom.is_internal:
            return f"!({self.atom})"
        return f"!{self.atom}"


@dataclass(frozen=True)
class FOClause:
    """A weighted first-order clause: a disjunction of literals, free variables universal.

    ``formula_index`` points back to the formula of :attr:`MLN.formulas` it came
    from; ``var_types`` gives every variable's type.
    """

    literals: tuple[Literal, ...]
    weight: float
    hard: bool
    fixed: bool
    formula_index: int
    var_types: tuple[tuple[str, str], ...] = field(default=())

    @property
    def variables(self) -> list[str]:
        """The clause's variables, in order of appearance."""
        seen: dict[str, None] = {}
        for lit in self.literals:
            for t in lit.atom.args:
                for v in term_variables(t):
                    seen.setdefault(v.name)
        return list(seen)

    @property
    def types(self) -> dict[str, str]:
        """Map from variable to type."""
        return dict(self.var_types)

    @property
    def text(self) -> str:
        """The clause as ``.mln`` text (without weight)."""
        return " v ".join(map(str, self.literals))

    def __str__(self) -> str:
        return f"{self.text}." if self.hard else f"{self.weight:g} {self.text}"


def model_clauses(mln: MLN, domains: Domains | None = None) -> list[FOClause]:
    """Return the model's first-order clauses (CNF, Alchemy weight rules, expansions).

    ``EXIST`` and ``+`` expand over ``domains`` (by default, the constants the
    model itself names). Index ``k`` of the list is the *origin* ``k`` of the
    ground clauses built from it.
    """
    if domains is None:
        domains = Domains.build(mln)
    out: list[FOClause] = []
    for index, wf in enumerate(mln.formulas):
        out.extend(formula_clauses(wf, mln.formula_types[index], domains, index))
    return out


def formula_clauses(
    wf: WeightedFormula, var_types: dict[str, str], domains: Domains, index: int = 0
) -> list[FOClause]:
    """Return the clauses of one weighted formula (all its ``+`` and ``*`` expansions)."""
    out: list[FOClause] = []
    base_weight = 0.0 if wf.weight is None else wf.weight
    for expanded in _expand_star(_expand_plus(wf.formula, var_types, domains)):
        types = dict(var_types)
        clauses = to_cnf(expanded, types, domains, wf.location)
        if not clauses:
            continue  # a tautology: no clause, no effect
        if wf.hard:
            weights = [0.0] * len(clauses)
        elif (
            len(clauses) > 1
            and all(len(c) == 1 for c in clauses)
            # Only a conjunction over the formula's own (free) variables: a FORALL's
            # renamed variable would turn the negation's EXIST into a FORALL.
            and {v for c in clauses for v in _clause_vars(c)} <= set(free_variables(expanded))
        ):
            clauses = [tuple(c[0].negated() for c in clauses)]
            weights = [-base_weight]
        else:
            weights = [base_weight / len(clauses)] * len(clauses)
        for lits, w in zip(clauses, weights, strict=True):
            used = _clause_vars(lits)
            out.append(
                FOClause(
                    literals=lits,
                    weight=w,
                    hard=wf.hard,
                    fixed=wf.fixed,
                    formula_index=index,
                    var_types=tuple((v, types[v]) for v in used),
                )
            )
    return out


# ------------------------------------------------------------------ expansions
def _expand_plus(f: Formula, var_types: dict[str, str], domains: Domains) -> Iterator[Formula]:
    plus_vars = list(
        dict.fromkeys(
            v.name for a in atoms_of(f) for t in a.args for v in term_variables(t) if v.per_constant
        )
    )
    if not plus_vars:
        yield f
        return
    choices = [domains.constants(var_types[v]) for v in plus_vars]
    for combo in itertools.product(*choices):
        yield substitute(f, {v: Const(c) for v, c in zip(plus_vars, combo, strict=True)})


def _expand_star(formulas: Iterator[Formula]) -> Iterator[Formula]:
    for f in formulas:
        n = sum(1 for a in atoms_of(f) if a.star)
        if n == 0:
            yield f
            continue
        for signs in itertools.product((True, False), repeat=n):
            yield _apply_signs(f, list(signs))


def _apply_signs(f: Formula, signs: list[bool]) -> Formula:
    """Replace the star atoms, left to right, by themselves or their negation."""
    if isinstance(f, Atom):
        if not f.star:
            return f
        plain = Atom(f.predicate, f.args)
        return plain if signs.pop(0) else Not(plain)
    if isinstance(f, Not):
        return Not(_apply_signs(f.arg, signs))
    if isinstance(f, And):
        return And(tuple(_apply_signs(g, signs) for g in f.args))
    if isinstance(f, Or):
        return Or(tuple(_apply_signs(g, signs) for g in f.args))
    if isinstance(f, Implies):
        return Implies(_apply_signs(f.left, signs), _apply_signs(f.right, signs))
    if isinstance(f, Equiv):
        return Equiv(_apply_signs(f.left, signs), _apply_signs(f.right, signs))
    return type(f)(f.variables, _apply_signs(f.body, signs))


# ------------------------------------------------------------------ substitution
def substitute_term(t: Term, theta: dict[str, Term]) -> Term:
    """Apply a substitution to a term."""
    if isinstance(t, Var):
        return theta.get(t.name, t)
    if isinstance(t, Func):
        return Func(t.name, tuple(substitute_term(a, theta) for a in t.args))
    return t


def substitute(f: Formula, theta: dict[str, Term]) -> Formula:
    """Apply a substitution to the free variables of a formula."""
    if not theta:
        return f
    if isinstance(f, Atom):
        return Atom(f.predicate, tuple(substitute_term(a, theta) for a in f.args), f.star)
    if isinstance(f, Not):
        return Not(substitute(f.arg, theta))
    if isinstance(f, And):
        return And(tuple(substitute(g, theta) for g in f.args))
    if isinstance(f, Or):
        return Or(tuple(substitute(g, theta) for g in f.args))
    if isinstance(f, Implies):
        return Implies(substitute(f.left, theta), substitute(f.right, theta))
    if isinstance(f, Equiv):
        return Equiv(substitute(f.left, theta), substitute(f.right, theta))
    inner = {k: v for k, v in theta.items() if k not in f.variables}
    return type(f)(f.variables, substitute(f.body, inner))


# ------------------------------------------------------------------ CNF
Clause = tuple[Literal, ...]


def to_cnf(
    f: Formula, var_types: dict[str, str], domains: Domains, location: object = None
) -> list[Clause]:
    """Return the CNF of ``f`` as simplified clauses; ``var_types`` gains renamed variables."""
    eliminated = _eliminate(f)
    # Estimated before expanding: a chain of 30 <=> would otherwise expand without end.
    size = cnf_size(eliminated, var_types, domains)
    if size > MAX_CLAUSES_PER_FORMULA:
        text = str(f)
        text = text if len(text) <= 80 else text[:77] + "..."
        raise MLNFormulaError(
            f"converting formula '{text}' to CNF would build "
            + ("more than 1e+30" if size >= _SIZE_CAP else f"about {float(size):.3g}")
            + f" clauses, above the limit of {MAX_CLAUSES_PER_FORMULA:,} per formula",
            location if location is not None else None,  # type: ignore[arg-type]
            suggestion="split the formula, or avoid chains of <=> and wide EXIST",
        )
    nnf = _nnf(eliminated, True, var_types, domains, _Fresh(var_types))
    clauses = _distribute(nnf, location)
    out: list[Clause] = []
    seen: set[frozenset[Literal]] = set()
    for c in clauses:
        s = _simplify(c)
        if s is None:
            continue
        key = frozenset(s)
        if key not in seen:
            seen.add(key)
            out.append(s)
    return out


# Sizes above this are "too many" alike: counting stops growing there.
_SIZE_CAP = 10**30


def cnf_size(f: Formula, var_types: dict[str, str], domains: Domains) -> int:
    """Return an upper bound on the clauses of ``f``'s CNF (``f`` without ``=>``/``<=>``).

    Counted per node of the formula as a DAG (``_eliminate`` shares the two
    sides of an equivalence), both for the node and its negation: a
    conjunction's clauses add up, a disjunction's multiply, an ``EXIST`` over
    ``D`` groundings is a disjunction of ``D`` copies. Iterative, so deep
    formulas do not exhaust the stack; linear in the DAG's size.
    """
    memo: dict[int, tuple[int, int]] = {}
    stack: list[tuple[Formula, bool]] = [(f, False)]
    while stack:
        node, ready = stack.pop()
        key = id(node)
        if key in memo:
            continue
        kids = _children(node)
        if not ready:
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in memo)
            continue
        if isinstance(node, Atom) or not kids:
            memo[key] = (1, 1)
            continue
        sizes = [memo[id(k)] for k in kids]
        if isinstance(node, Not):
            pos, neg = sizes[0][1], sizes[0][0]
        elif isinstance(node, And):
            pos, neg = sum(p for p, _ in sizes), _product(n for _, n in sizes)
        elif isinstance(node, Or):
            pos, neg = _product(p for p, _ in sizes), sum(n for _, n in sizes)
        else:  # a quantifier: EXIST expands into a disjunction over its groundings
            d = 1
            for v in node.variables:  # type: ignore[attr-defined]
                t = var_types.get(v)
                d *= max(len(domains.constants(t)), 1) if t else 1
            p, n = sizes[0]
            if isinstance(node, Exists):
                pos, neg = _power(p, d), min(d * n, _SIZE_CAP)
            else:
                pos, neg = p, _power(n, d)
        memo[key] = (min(pos, _SIZE_CAP), min(neg, _SIZE_CAP))
    return memo[id(f)][0]


def _children(f: Formula) -> tuple[Formula, ...]:
    if isinstance(f, Atom):
        return ()
    if isinstance(f, Not):
        return (f.arg,)
    if isinstance(f, And | Or):
        return tuple(f.args)
    if isinstance(f, Exists | Forall):
        return (f.body,)
    if isinstance(f, Implies | Equiv):
        return (f.left, f.right)
    return ()


def _product(values: Iterator[int]) -> int:
    out = 1
    for v in values:
        out = min(out * v, _SIZE_CAP)
    return out


def _power(base: int, exp: int) -> int:
    if base <= 1:
        return base
    return _SIZE_CAP if exp * base.bit_length() > 110 else min(base**exp, _SIZE_CAP)


def _eliminate(f: Formula) -> Formula:
    if isinstance(f, Atom):
        return f
    if isinstance(f, Not):
        return Not(_eliminate(f.arg))
    if isinstance(f, And):
        return And(tuple(_eliminate(g) for g in f.args))
    if isinstance(f, Or):
        return Or(tuple(_eliminate(g) for g in f.args))
    if isinstance(f, Implies):
        return Or((Not(_eliminate(f.left)), _eliminate(f.right)))
    if isinstance(f, Equiv):
        a, b = _eliminate(f.left), _eliminate(f.right)
        return And((Or((Not(a), b)), Or((a, Not(b)))))
    return type(f)(f.variables, _eliminate(f.body))


class _Fresh:
    """Fresh variable names for FORALL variables renamed apart."""

    def __init__(self, var_types: dict[str, str]) -> None:
        self.used = set(var_types)
        self.count = 0

    def __call__(self, base: str) -> str:
        while True:
            self.count += 1
            name = f"{base}_{self.count}"
            if name not in self.used:
                self.used.add(name)
                return name


def _nnf(
    f: Formula, positive: bool, var_types: dict[str, str], domains: Domains, fresh: _Fresh
) -> Formula:
    """Negation normal form with EXIST expanded and FORALL renamed apart (and dropped)."""
    if isinstance(f, Atom):
        return f if positive else Not(f)
    if isinstance(f, Not):
        return _nnf(f.arg, not positive, var_types, domains, fresh)
    if isinstance(f, And | Or):
        parts = tuple(_nnf(g, positive, var_types, domains, fresh) for g in f.args)
        conj = isinstance(f, And) == positive
        return And(parts) if conj else Or(parts)
    assert isinstance(f, Exists | Forall)
    # A quantifier over a variable its body does not use changes nothing.
    used = set(free_variables(f.body))
    live = tuple(v for v in f.variables if v in used)
    if not live:
        return _nnf(f.body, positive, var_types, domains, fresh)
    f = type(f)(live, f.body)
    existential = isinstance(f, Exists) == positive
    if existential:
        choices = []
        for v in f.variables:
            if v not in var_types:
                raise MLNFormulaError(f"cannot tell the type of quantified variable '{v}'")
            consts = domains.constants(var_types[v])
            choices.append(consts)
        disjuncts = tuple(
            _nnf(
                substitute(f.body, {v: Const(c) for v, c in zip(f.variables, combo, strict=True)}),
                positive,
                var_types,
                domains,
                fresh,
            )
            for combo in itertools.product(*choices)
        )
        # EXIST over an empty domain is false.
        return Or(disjuncts) if disjuncts else Or(())
    renaming: dict[str, Term] = {}
    for v in f.variables:
        new = fresh(v)
        var_types[new] = var_types.get(v, "")
        renaming[v] = Var(new)
    return _nnf(substitute(f.body, renaming), positive, var_types, domains, fresh)


def _distribute(f: Formula, location: object) -> list[list[Literal]]:
    if isinstance(f, Atom):
        return [[Literal(True, f)]]
    if isinstance(f, Not):
        assert isinstance(f.arg, Atom)
        return [[Literal(False, f.arg)]]
    if isinstance(f, And):
        out: list[list[Literal]] = []
        for g in f.args:
            out.extend(_distribute(g, location))
            _check_size(len(out), location)
        return out
    assert isinstance(f, Or)
    result: list[list[Literal]] = [[]]
    for g in f.args:
        sub = _distribute(g, location)
        _check_size(len(result) * len(sub), location)
        if len(sub) == 1:
            # The common case (a long plain disjunction): extend in place, linear time.
            # Every list in `result` is this function's own, so none is shared.
            for r in result:
                r.extend(sub[0])
        else:
            result = [r + s for r in result for s in sub]
    return result


def _check_size(n: int, location: object) -> None:
    if n > MAX_CLAUSES_PER_FORMULA:
        raise MLNFormulaError(
            f"the formula's CNF has more than {MAX_CLAUSES_PER_FORMULA:,} clauses",
            location if location is not None else None,  # type: ignore[arg-type]
            suggestion="split the formula, or avoid chains of <=> and wide EXIST",
        )


def _simplify(lits: list[Literal]) -> Clause | None:
    """Merge duplicates; ``None`` for a clause that is always true."""
    out: dict[Literal, None] = {}
    for lit in lits:
        value = _constant_truth(lit.atom)
        if value is not None:
            if value == lit.positive:
                return None
            continue
        if lit.negated() in out:
            return None
        out.setdefault(lit)
    return tuple(out)


def _constant_truth(a: Atom) -> bool | None:
    """Truth of an equality between two constants (decided without grounding)."""
    if a.predicate == "=" and all(isinstance(t, Const) for t in a.args):
        return a.args[0] == a.args[1]
    return None


def _clause_vars(lits: Clause) -> list[str]:
    seen: dict[str, None] = {}
    for lit in lits:
        for t in lit.atom.args:
            for v in term_variables(t):
                seen.setdefault(v.name)
    return list(seen)
