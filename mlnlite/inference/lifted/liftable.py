"""Whether a model and its evidence are liftable, and their lifted form.

A model is liftable here when it is a universally quantified two-variable
theory (FO^2) with unary and binary predicates, and the evidence is on unary
atoms only. :func:`lift` returns a :class:`LiftedTheory`, or raises
:class:`NotLiftableError` naming the first formula, declaration or evidence
atom that breaks it (three variables in one clause, a constant or a function in
a formula, an existential, a ``!`` block, arity above 2, binary or soft
evidence, overlapping types ...). The theory keeps, per type, its constants
split into *groups*: constants with the same unary evidence, which are
interchangeable (the symmetry lifted inference uses).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from mlnlite.errors import MLNError, SourceLocation
from mlnlite.grounding.evidence import FALSE, TRUE, QuerySpec, build_evidence, parse_query
from mlnlite.logic.cnf import FOClause, formula_clauses
from mlnlite.logic.database import Database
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
    Var,
    WeightedFormula,
    free_variables,
)


class NotLiftableError(MLNError):
    """The model or evidence is outside what exact lifted inference handles; says why."""


@dataclass(frozen=True)
class LiftedLiteral:
    """A literal of a lifted clause: ``predicate`` over clause variables (indices 0/1).

    ``predicate == "="`` is the equality of the clause's two variables.
    """

    predicate: str
    variables: tuple[int, ...]
    positive: bool


@dataclass(frozen=True)
class LiftedClause:
    """A first-order clause over at most two variables, with its weight (``hard``: infinite)."""

    literals: tuple[LiftedLiteral, ...]
    var_types: tuple[str, ...]
    weight: float
    hard: bool
    text: str


@dataclass
class TypeGroups:
    """The constants of one type split into groups of identical unary evidence.

    ``group_of[i]`` is the group of the type's ``i``-th constant (in the
    grounder's order); ``fixed[g]`` maps a unary predicate to the value
    evidence gives every constant of group ``g`` (absent: unknown).
    """

    constants: list[str]
    group_of: np.ndarray
    fixed: list[dict[str, bool]]

    @property
    def sizes(self) -> np.ndarray:
        """Number of constants per group."""
        return np.bincount(self.group_of, minlength=len(self.fixed))


@dataclass
class LiftedTheory:
    """An FO^2 theory with unary evidence: what every lifted algorithm here reads.

    ``unary[t]`` are the unary predicates over type ``t``; ``binary`` maps each
    binary predicate to its two argument types; ``false_predicates`` are
    closed-world predicates without any true atom (every atom false, so their
    literals are constants).
    """

    types: list[str]
    unary: dict[str, list[str]]
    binary: dict[str, tuple[str, str]]
    clauses: list[LiftedClause]
    groups: dict[str, TypeGroups]
    false_predicates: set[str]
    queries: list[QuerySpec]
    query_keys: dict[str, np.ndarray | None] = field(default_factory=dict)
    # Soft clauses true in every world (a literal of an always-false predicate):
    # sum of weight * groundings, a constant factor of Z.
    constant_log_weight: float = 0.0
    # Sum of weight * groundings over the positive soft clauses (MAP cost = this - log weight).
    positive_weight_total: float = 0.0
    # Skolem predicates: weight 1 when true, -1 when false (Van den Broeck et al. 2014).
    negative_predicates: set[str] = field(default_factory=set)

    @property
    def domain_sizes(self) -> dict[str, int]:
        """Constants per type."""
        return {t: len(g.constants) for t, g in self.groups.items()}


def _refuse(what: str, location: SourceLocation | None = None) -> NotLiftableError:
    return NotLiftableError(
        f"not liftable: {what}", location,
        suggestion="use the ground path (--lifted off or auto) or approximate lifted BP "
        "(--lifted bp)",
    )


def _formula_text(mln: MLN, index: int) -> str:
    text = str(mln.formulas[index])
    return text if len(text) <= 80 else text[:77] + "..."


def _lift_clause(mln: MLN, c: FOClause, false_preds: set[str]) -> LiftedClause | None:
    where = mln.formulas[c.formula_index].location
    ftext = _formula_text(mln, c.formula_index)
    names = c.variables
    if len(names) > 2:
        raise _refuse(
            f"formula `{ftext}` has {len(names)} logical variables in one clause "
            f"({', '.join(names)}): exact lifting needs at most two (FO^2)", where,
        )
    types = c.types
    var_index = {v: i for i, v in enumerate(names)}
    var_types = tuple(types[v] for v in names)
    lits: list[LiftedLiteral] = []
    for lit in c.literals:
        atom = lit.atom
        for t in atom.args:
            if isinstance(t, Func):
                raise _refuse(f"formula `{ftext}` applies the function {t.name}", where)
            if isinstance(t, Const):
                raise _refuse(
                    f"formula `{ftext}` names the constant {t.name} (a `+` variable or an "
                    "EXIST expanded over the domain does the same): it breaks the symmetry "
                    "between constants", where,
                )
        args = tuple(var_index[t.name] for t in atom.args if isinstance(t, Var))
        if atom.is_internal:
            if atom.predicate != "=":
                raise _refuse(
                    f"formula `{ftext}` compares constants with `{atom.predicate}` "
                    "(an order on constants breaks their symmetry)", where,
                )
            if len(set(args)) == 1:  # x = x: a constant truth value
                if lit.positive:
                    return None
                continue
            lits.append(LiftedLiteral("=", args, lit.positive))
            continue
        if len(args) == 0:
            raise _refuse(f"formula `{ftext}` uses the zero-argument predicate {atom.predicate}",
                          where)
        if atom.predicate in false_preds:
            if not lit.positive:
                return None  # a literal true in every world: the clause is always satisfied
            continue
        lits.append(LiftedLiteral(atom.predicate, args, lit.positive))
    return LiftedClause(tuple(lits), var_types, c.weight, c.hard, c.text)


def lift(
    mln: MLN,
    db: Database,
    query: str | Iterable[str] | Iterable[QuerySpec],
    closed_world: Iterable[str] = (),
    open_world: Iterable[str] = (),
) -> LiftedTheory:
    """Return the lifted form of ``mln`` given ``db``, or raise :class:`NotLiftableError`.

    World assumptions are the grounder's (:func:`mlnlite.grounding.evidence.build_evidence`).
    """
    specs = _query_specs(mln, query)
    for decl in mln.predicates.values():
        if decl.arity > 2:
            raise _refuse(f"predicate {decl} has arity {decl.arity} (at most 2)", decl.location)
        if decl.block_args:
            raise _refuse(
                f"predicate {decl} declares a `!` block (exactly one true value is a counting "
                "constraint outside FO^2)", decl.location,
            )
    if db.functions or mln.functions:
        raise _refuse("the model declares functions")
    for name, atoms in db.atoms.items():  # before indexing: the common refusal is cheap
        decl = mln.predicates.get(name)
        if decl is not None and decl.arity == 2:
            for args, value in atoms.items():
                if value == 1.0:
                    raise _refuse(
                        f"evidence on the binary predicate {name} (e.g. {name}("
                        f"{','.join(args)})) breaks the symmetry between constants (only "
                        "unary evidence is lifted)"
                    )
    domains = Domains.build(mln, [db])
    _check_disjoint_types(mln, domains)
    ev = build_evidence(mln, db, specs, closed_world, open_world, domains=domains)
    false_preds: set[str] = set()
    binary: dict[str, tuple[str, str]] = {}
    unary: dict[str, list[str]] = {t: [] for t in mln.types}
    for name, t in ev.predicates.items():
        decl = t.decl
        if len(t.soft_keys):
            raise _refuse(f"soft evidence on {decl.name} (a probability on an atom)")
        if decl.arity == 0:
            raise _refuse(f"the zero-argument predicate {decl.name}", decl.location)
        if decl.arity == 2:
            if t.closed_world:
                if len(t.true_keys) or len(t.unknown_keys):
                    _binary_evidence(ev, t, t.true_keys if len(t.true_keys) else t.unknown_keys)
                false_preds.add(name)
                continue
            if len(t.true_keys) or len(t.false_keys):
                _binary_evidence(ev, t, t.true_keys if len(t.true_keys) else t.false_keys)
            binary[name] = (decl.arg_types[0], decl.arg_types[1])
        else:
            unary.setdefault(decl.arg_types[0], []).append(name)
    clauses = []
    constant, positive = 0.0, 0.0
    skolem = _Skolemiser(mln, domains)
    fo_clauses: list[FOClause] = []
    for index, wf in enumerate(mln.formulas):
        fo_clauses.extend(skolem.clauses(index, wf))
    for name, ty in skolem.new_predicates:
        unary.setdefault(ty, []).append(name)
    for c in fo_clauses:
        lc = _lift_clause(mln, c, false_preds)
        n_groundings = float(np.prod([len(domains.of_type.get(t, [])) for _, t in c.var_types]))
        if not c.hard and c.weight > 0:
            positive += c.weight * n_groundings
        if lc is not None:
            clauses.append(lc)
        elif not c.hard:
            constant += c.weight * n_groundings
    groups: dict[str, TypeGroups] = {}
    for ty in mln.types:
        ids = domains.of_type.get(ty, [])
        names = [domains.constant_names[i] for i in ids]
        preds = [p for p in unary.get(ty, []) if p in ev.predicates]  # fresh ones: no evidence
        n = len(ids)
        keys = np.arange(n, dtype=np.int64)
        sig = np.zeros((n, len(preds)), dtype=np.int8)
        for k, p in enumerate(preds):
            sig[:, k] = ev.predicates[p].values(keys)
        if n:
            uniq, inverse = np.unique(sig, axis=0, return_inverse=True)
        else:
            uniq, inverse = np.zeros((0, len(preds)), np.int8), np.zeros(0, np.int64)
        fixed = [
            {p: bool(row[k] == TRUE) for k, p in enumerate(preds) if row[k] in (TRUE, FALSE)}
            for row in uniq
        ]
        groups[ty] = TypeGroups(names, np.asarray(inverse).reshape(-1).astype(np.int64), fixed)
    theory = LiftedTheory(
        types=list(mln.types), unary={t: unary.get(t, []) for t in mln.types}, binary=binary,
        clauses=clauses, groups=groups, false_predicates=false_preds, queries=specs,
        constant_log_weight=constant, positive_weight_total=positive,
        negative_predicates=set(skolem.negative),
    )
    for name, t in ev.predicates.items():
        if t.is_query:
            theory.query_keys[name] = t.query_keys
    return theory


class _Skolemiser:
    """Existentials to universal clauses with fresh unary predicates, for model counting.

    A positive ``EXIST y psi(x, y)`` becomes a fresh atom ``E(x)`` with the hard
    formulas ``psi(x, y) => E(x)`` and ``S(x) v (E(x) ^ !psi(x, y))``, where the
    Skolem predicate ``S`` weighs 1 when true and -1 when false: summed over
    ``S``, a world where ``E(x)`` holds without a witness ``y`` cancels
    (Van den Broeck, Meert and Darwiche 2014). A negative ``EXIST`` is a
    universal and needs nothing.
    """

    def __init__(self, mln: MLN, domains: Domains) -> None:
        self.mln, self.domains = mln, domains
        self.new_predicates: list[tuple[str, str]] = []
        self.negative: list[str] = []

    def clauses(self, index: int, wf: WeightedFormula) -> list[FOClause]:
        types = dict(self.mln.formula_types[index])
        if not _contains(wf.formula, Exists) and not _contains(wf.formula, Forall):
            return formula_clauses(wf, types, self.domains, index)
        extra: list[Formula] = []
        body = self._replace(wf.formula, True, types, extra, index)
        out = formula_clauses(WeightedFormula(body, wf.weight, wf.hard, wf.fixed, wf.location),
                              types, self.domains, index)
        if not wf.hard and extra:
            ground = formula_clauses(wf, types, self.domains, index)
            if len(ground) != 1 or len(out) != 1 or ground[0].weight != out[0].weight:
                raise _refuse(
                    f"soft formula `{_formula_text(self.mln, index)}` with EXIST has "
                    f"{len(ground)} clauses once EXIST is expanded over the domain (its weight "
                    "is split among them): only a soft EXIST whose expansion is one clause "
                    "is lifted", wf.location,
                )
        for f in extra:
            out.extend(formula_clauses(WeightedFormula(f, None, True, False, wf.location),
                                       types, self.domains, index))
        return out

    def _replace(
        self, f: Formula, positive: bool, types: dict[str, str], extra: list[Formula],
        index: int,
    ) -> Formula:
        where = self.mln.formulas[index].location
        text = _formula_text(self.mln, index)
        if isinstance(f, Atom):
            return f
        if isinstance(f, Not):
            return Not(self._replace(f.arg, not positive, types, extra, index))
        if isinstance(f, And | Or):
            return type(f)(tuple(self._replace(a, positive, types, extra, index)
                                 for a in f.args))
        if isinstance(f, Implies):
            return Implies(self._replace(f.left, not positive, types, extra, index),
                           self._replace(f.right, positive, types, extra, index))
        if isinstance(f, Equiv):
            if _contains(f, Exists) or _contains(f, Forall):
                raise _refuse(f"formula `{text}` has a quantifier inside `<=>` (both an "
                              "existential and a universal)", where)
            return f
        is_exists = isinstance(f, Exists)
        if is_exists != positive:  # a universal: FORALL, or a negated EXIST
            if _contains(f.body, Exists) or _contains(f.body, Forall):
                raise _refuse(f"formula `{text}` nests quantifiers", where)
            return f
        if _contains(f.body, Exists) or _contains(f.body, Forall):
            raise _refuse(f"formula `{text}` nests quantifiers", where)
        if not is_exists:
            raise _refuse(f"formula `{text}` has a FORALL under a negation (an existential "
                          "over several variables)", where)
        outer = [v for v in free_variables(f) if v not in f.variables]
        if len(f.variables) != 1 or len(outer) != 1:
            raise _refuse(
                f"formula `{text}` has EXIST over {', '.join(f.variables)} with "
                f"{len(outer)} free variables: lifted only as EXIST y psi(x, y) with one "
                "free x", where,
            )
        x, y = Var(outer[0]), f.variables[0]
        if not self.domains.of_type.get(types[y], []):
            # Skolemisation assumes a non-empty domain for y (else S would be unconstrained).
            raise _refuse(f"formula `{text}` has EXIST over the empty type {types[y]}", where)
        k = len(self.negative)
        e_name, s_name = f"_exists{k}", f"_skolem{k}"
        self.new_predicates += [(e_name, types[x.name]), (s_name, types[x.name])]
        self.negative.append(s_name)
        e_atom, s_atom = Atom(e_name, (x,)), Atom(s_name, (x,))
        extra.append(Implies(f.body, e_atom))
        extra.append(Or((s_atom, And((e_atom, Not(f.body))))))
        return e_atom


def _contains(f: object, kind: type) -> bool:
    if isinstance(f, kind):
        return True
    fields = getattr(f, "__dataclass_fields__", {})
    for name in fields:
        value = getattr(f, name)
        items = value if isinstance(value, tuple) else (value,)
        for item in items:
            if hasattr(item, "__dataclass_fields__") and _contains(item, kind):
                return True
    return False


def _query_specs(mln: MLN, query: object) -> list[QuerySpec]:
    if isinstance(query, str):
        return parse_query(query, mln)
    out: list[QuerySpec] = []
    for q in query:  # type: ignore[attr-defined]
        out.extend([q] if isinstance(q, QuerySpec) else parse_query(q, mln))
    return out


def _binary_evidence(ev: object, t: object, keys: np.ndarray) -> None:
    cols = t.decode(keys[:1])[0]  # type: ignore[attr-defined]
    names = [ev.domains.constant_names[c] for c in cols]  # type: ignore[attr-defined]
    raise _refuse(
        f"evidence on the binary predicate {t.decl.name} (e.g. "  # type: ignore[attr-defined]
        f"{t.decl.name}({','.join(names)})) breaks the symmetry between "  # type: ignore[attr-defined]
        "constants (only unary evidence is lifted)"
    )


def _check_disjoint_types(mln: MLN, domains: Domains) -> None:
    seen: dict[int, str] = {}
    for ty in mln.types:
        for cid in domains.of_type.get(ty, []):
            other = seen.setdefault(cid, ty)
            if other != ty:
                raise _refuse(
                    f"constant {domains.constant_names[cid]} is of two types ({other}, {ty})"
                )


__all__ = [
    "LiftedClause", "LiftedLiteral", "LiftedTheory", "NotLiftableError", "TypeGroups", "lift",
]
