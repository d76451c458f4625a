"""CNF conversion: on random small formulas, the clauses are logically equivalent to the formula."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from mlnlite.errors import MLNTypeError
from mlnlite.io import parse_mln
from mlnlite.logic.cnf import FOClause, model_clauses
from mlnlite.logic.model import Domains
from mlnlite.logic.syntax import (
    And,
    Atom,
    Const,
    Equiv,
    Exists,
    Formula,
    Implies,
    Not,
    Or,
    Var,
    free_variables,
)

DOMAIN = ("A", "B")
DECLS = "t = {A, B}\nP(t)\nQ(t)\nR(t, t)\n"
GROUND_ATOMS = (
    [f"P({a})" for a in DOMAIN]
    + [f"Q({a})" for a in DOMAIN]
    + [f"R({a},{b})" for a in DOMAIN for b in DOMAIN]
)
VARS = ("x", "y")


# ------------------------------------------------------------------ random formulas as text
def atom_text() -> st.SearchStrategy[str]:
    term = st.sampled_from(VARS + DOMAIN)
    unary = st.builds(lambda p, a: f"{p}({a})", st.sampled_from(["P", "Q"]), term)
    binary = st.builds(lambda a, b: f"R({a}, {b})", term, term)
    eq = st.builds(lambda a, b, op: f"{a} {op} {b}", term, term, st.sampled_from(["=", "!="]))
    return st.one_of(unary, unary, binary, eq)


def formula_text(depth: int = 3) -> st.SearchStrategy[str]:
    base = atom_text()
    return st.recursive(
        base,
        lambda sub: st.one_of(
            st.builds(lambda f: f"!({f})", sub),
            st.builds(
                lambda a, op, b: f"({a}) {op} ({b})",
                sub,
                st.sampled_from(["^", "v", "=>", "<=>"]),
                sub,
            ),
            st.builds(
                lambda q, v, f: f"{q} {v} ({f})",
                st.sampled_from(["EXIST", "FORALL"]),
                st.sampled_from(VARS),
                sub,
            ),
        ),
        max_leaves=6,
    )


# ------------------------------------------------------------------ semantics
def term_value(t, theta):
    return theta[t.name] if isinstance(t, Var) else t.name


def holds(f: Formula, world: dict[str, bool], theta: dict[str, str]) -> bool:
    if isinstance(f, Atom):
        args = [term_value(a, theta) for a in f.args]
        if f.predicate == "=":
            return args[0] == args[1]
        return world[f"{f.predicate}({','.join(args)})"]
    if isinstance(f, Not):
        return not holds(f.arg, world, theta)
    if isinstance(f, And):
        return all(holds(g, world, theta) for g in f.args)
    if isinstance(f, Or):
        return any(holds(g, world, theta) for g in f.args)
    if isinstance(f, Implies):
        return (not holds(f.left, world, theta)) or holds(f.right, world, theta)
    if isinstance(f, Equiv):
        return holds(f.left, world, theta) == holds(f.right, world, theta)
    combos = itertools.product(DOMAIN, repeat=len(f.variables))
    results = (holds(f.body, world, {**theta, **dict(zip(f.variables, c))}) for c in combos)
    return any(results) if isinstance(f, Exists) else all(results)


def clause_holds(c: FOClause, world: dict[str, bool], theta: dict[str, str]) -> bool:
    rest = [v for v in c.variables if v not in theta]
    for combo in itertools.product(DOMAIN, repeat=len(rest)):
        sub = {**theta, **dict(zip(rest, combo))}
        if not any(holds(lit.atom, world, sub) == lit.positive for lit in c.literals):
            return False
    return True


def worlds():
    for bits in itertools.product((False, True), repeat=len(GROUND_ATOMS)):
        yield dict(zip(GROUND_ATOMS, bits))


def clauses_of(text: str) -> tuple[Formula, list[FOClause]]:
    try:
        mln = parse_mln(DECLS + text + "\n")
    except MLNTypeError:
        assume(False)  # "x = y" alone: no type to expand x over (an error, tested elsewhere)
    return mln.formulas[0].formula, model_clauses(mln, Domains.build(mln))


@given(formula_text())
def test_hard_formula_equals_conjunction_of_its_clauses(text):
    f, clauses = clauses_of(text + ".")
    free = free_variables(f)
    for world in itertools.islice(worlds(), 0, None, 7):
        for combo in itertools.product(DOMAIN, repeat=len(free)):
            theta = dict(zip(free, combo))
            expect = holds(f, world, theta)
            got = all(clause_holds(c, world, theta) for c in clauses)
            assert got == expect, (text, [c.text for c in clauses], world, theta)


@given(
    formula_text(),
    st.floats(min_value=-5, max_value=5, allow_nan=False).filter(lambda v: abs(v) > 0.1),
)
def test_soft_weights_follow_alchemy_rules(text, w):
    f, clauses = clauses_of(f"{w!r} {text}")
    if not clauses:
        return  # a tautology
    total = sum(c.weight for c in clauses)
    conj = (
        len(clauses) == 1
        and clauses[0].weight == pytest.approx(-w)
        and len(clauses[0].literals) > 1
    )
    if conj:
        # A conjunction of literals: one clause, its negation is the formula.
        free = free_variables(f)
        for world in itertools.islice(worlds(), 0, None, 11):
            for combo in itertools.product(DOMAIN, repeat=len(free)):
                theta = dict(zip(free, combo))
                assert holds(f, world, theta) == (not clause_holds(clauses[0], world, theta))
    else:
        assert total == pytest.approx(w)
        assert all(c.weight == pytest.approx(w / len(clauses)) for c in clauses)


def test_weighted_conjunction_is_one_negated_clause():
    _, clauses = clauses_of("2 P(x) ^ Q(x)")
    assert len(clauses) == 1 and clauses[0].weight == -2
    assert clauses[0].text == "!P(x) v !Q(x)"


def test_weight_is_divided_among_clauses():
    _, clauses = clauses_of("3 P(x) <=> Q(x)")
    assert [c.weight for c in clauses] == [1.5, 1.5]


def test_exist_expands_over_the_domain():
    _, clauses = clauses_of("1 EXIST y R(x, y)")
    assert [c.text for c in clauses] == ["R(x, A) v R(x, B)"]


def test_plus_gives_one_formula_per_constant():
    mln = parse_mln(DECLS + "1 P(+x) => Q(x)\n")
    clauses = model_clauses(mln)
    assert [c.text for c in clauses] == ["!P(A) v Q(A)", "!P(B) v Q(B)"]
    assert [c.weight for c in clauses] == [1, 1]


def test_star_enumerates_every_sign_combination():
    mln = parse_mln(DECLS + "1 *P(x) ^ *Q(x)\n")
    texts = {c.text for c in model_clauses(mln)}
    assert texts == {"!P(x) v !Q(x)", "!P(x) v Q(x)", "P(x) v !Q(x)", "P(x) v Q(x)"}


def test_tautologies_removed_and_duplicates_merged():
    _, clauses = clauses_of("1 P(x) v !P(x)")
    assert clauses == []
    _, clauses = clauses_of("1 P(x) v Q(x) v P(x)")
    assert [c.text for c in clauses] == ["P(x) v Q(x)"]
    _, clauses = clauses_of("1 P(x) v A = B")
    assert [c.text for c in clauses] == ["P(x)"]


def test_hard_formula_gives_hard_clauses():
    _, clauses = clauses_of("P(x) ^ Q(x).")
    assert len(clauses) == 2 and all(c.hard for c in clauses)


def test_constants_survive():
    _, clauses = clauses_of("1 R(x, A)")
    assert clauses[0].literals[0].atom.args[1] == Const("A")


def test_cnf_size_bounds_the_clauses_built():
    # The estimate (made before expanding) is an upper bound on the clauses the
    # expansion builds before simplification, and exact on plain shapes.
    from mlnlite.io import parse_mln
    from mlnlite.logic.cnf import _distribute, _eliminate, _Fresh, _nnf, cnf_size
    from mlnlite.logic.model import Domains

    text = (
        "t = {A, B, C}\nP(t)\nQ(t)\nR(t)\n"
        "1 P(x) <=> (Q(x) <=> R(x))\n"
        "1 (P(x) ^ Q(x)) v (R(x) ^ P(x)) v Q(x)\n"
        "1 EXIST y (P(y) ^ Q(y)) => R(x)\n"
        "1 !(P(x) => (Q(x) ^ R(x)))\n"
    )
    mln = parse_mln(text)
    domains = Domains.build(mln)
    for wf, types in zip(mln.formulas, mln.formula_types, strict=True):
        types = dict(types)
        elim = _eliminate(wf.formula)
        built = len(_distribute(_nnf(elim, True, types, domains, _Fresh(types)), None))
        assert cnf_size(elim, types, domains) >= built
    f = mln.formulas[1].formula
    assert cnf_size(_eliminate(f), dict(mln.formula_types[1]), domains) == 4
