"""Search operators: well typed, no duplicate or tautological clauses, limits respected."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.io import parse_mln
from mlnlite.learning.structure.clauses import (
    Lit,
    canonical,
    is_connected,
    is_tautology,
    n_vars,
    variable_types,
)
from mlnlite.learning.structure.operators import refinements, remove_literal

DECL = "P(t1)\nQ(t1, t2)\nR(t2, t2)\nS(t1, t1, t2)\nZ()\n"
MLN = parse_mln(DECL)
PREDS = list(MLN.predicates)


def check(clause, max_vars: int, max_lits: int) -> None:
    assert variable_types(clause, MLN) is not None, clause  # every variable one type
    assert len(set(clause)) == len(clause), clause  # no literal twice
    assert not is_tautology(clause), clause
    assert n_vars(clause) <= max_vars and len(clause) <= max_lits
    assert is_connected(clause), clause


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 5), st.integers(1, 4))
def test_random_operator_chains(seed, max_vars, max_lits):
    rng = random.Random(seed)
    clause = (Lit("Q", rng.random() < 0.5, (0, 1)),)
    for _ in range(6):
        out = list(refinements(clause, MLN, PREDS, max_vars=max(max_vars, 2),
                               max_literals=max(max_lits, 1)))  # fmt: skip
        keys = set()
        for op, child in out:
            check(child, max(max_vars, 2), max(max_lits, 1))
            assert op in ("add", "remove", "flip")
            if op == "add":
                assert child[:-1] == clause  # the parent is a prefix: incremental grounding
            keys.add(canonical(child))
        # Distinct operator results that are the same clause up to renaming collapse.
        assert len(keys) <= len(out)
        if not out:
            break
        clause = rng.choice(out)[1]


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**31))
def test_canonical_form_ignores_order_and_names(seed):
    rng = random.Random(seed)
    clause = (Lit("Q", True, (0, 1)),)
    for _ in range(rng.randint(0, 3)):
        adds = [c for op, c in refinements(clause, MLN, PREDS, max_vars=4, max_literals=4)
                if op == "add"]  # fmt: skip
        clause = rng.choice(adds)
    names = list(range(10))
    rng.shuffle(names)
    renamed = tuple(
        Lit(lit.pred, lit.positive, tuple(names[a] if isinstance(a, int) else a for a in lit.args))
        for lit in clause
    )
    shuffled = list(renamed)
    rng.shuffle(shuffled)
    assert canonical(tuple(shuffled)) == canonical(clause)


def test_canonical_distinguishes_different_clauses():
    a = (Lit("Q", True, (0, 1)), Lit("R", True, (1, 1)))
    b = (Lit("Q", True, (0, 1)), Lit("R", True, (1, 2)))
    c = (Lit("Q", False, (0, 1)), Lit("R", True, (1, 1)))
    assert len({canonical(a), canonical(b), canonical(c)}) == 3


def test_added_literal_shares_a_variable():
    clause = (Lit("P", True, (0,)),)
    for op, child in refinements(clause, MLN, PREDS, max_vars=6, max_literals=3):
        if op == "add" and child[-1].args:
            assert set(child[-1].variables()) & {0}


def test_a_clause_of_zero_arity_literals_takes_any_literal():
    # ``Pickup`` has no variable to share: without this, no rule with a condition
    # on an entity (``Pickup v !Botat(a1) v !isObject(a1)``) could ever be reached.
    clause = (Lit("Z", True, ()),)
    added = [child[-1] for op, child in refinements(clause, MLN, PREDS, max_vars=6,
                                                    max_literals=3) if op == "add"]  # fmt: skip
    assert {lit.pred for lit in added} == set(PREDS) - {"Z"}
    for lit in added:
        assert sorted(set(lit.variables())) == list(range(len(set(lit.variables()))))  # all new
    # Once it has a variable, the next literal must share one again.
    grown = clause + (Lit("P", True, (0,)),)
    for op, child in refinements(grown, MLN, PREDS, max_vars=6, max_literals=3):
        if op == "add" and child[-1].args:
            assert 0 in child[-1].variables()
    # Removing the only literal with variables, or a zero-arity one, keeps it connected.
    assert set(remove_literal(grown)) == {(Lit("P", True, (0,)),), clause}


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(2, 5), st.integers(2, 5))
def test_linked_pairs_are_a_negative_path_step_and_a_closing_literal(seed, max_vars, max_lits):
    rng = random.Random(seed)
    clause = (Lit("Q", rng.random() < 0.5, (0, 1)),)
    evidence = ["R", "S", "P"]
    for _ in range(4):
        out = list(refinements(clause, MLN, PREDS, max_vars=max_vars, max_literals=max_lits,
                               pair_predicates=evidence))  # fmt: skip
        pairs = [child for op, child in out if op == "add2"]
        before = {v for lit in clause for v in lit.variables()}
        for child in pairs:
            check(child, max_vars, max_lits)
            assert child[:-2] == clause  # the parent is a prefix: incremental grounding
            first, second = child[-2], child[-1]
            new = set(first.variables()) - before
            assert first.pred in evidence and not first.positive and new
            assert set(second.variables()) & new  # it links the new variables back
            assert set(second.variables()) <= before | new  # and adds none
        # Exactly the pairs the add operator reaches in two steps with those properties.
        expected = set()
        for op1, c1 in refinements(clause, MLN, PREDS, max_vars=max_vars, max_literals=max_lits):
            if op1 != "add" or c1[-1].positive or c1[-1].pred not in evidence:
                continue
            new = set(c1[-1].variables()) - before
            if not new:
                continue
            for op2, c2 in refinements(c1, MLN, PREDS, max_vars=max_vars, max_literals=max_lits):
                vs = set(c2[-1].variables())
                if op2 == "add" and vs & new and vs <= before | new:
                    expected.add(c2)
        assert set(pairs) == expected
        assert len(pairs) == len(set(pairs))
        if len(clause) + 2 > max_lits:
            assert not pairs
        clause = rng.choice(out)[1]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(2, 5), st.integers(3, 5))
def test_unlinked_pairs_add_world_conditions_and_nothing_else(seed, max_vars, max_lits):
    # unlinked_pairs=True yields the default pairs plus those whose first literal is a
    # negative evidence literal of new variables only, closed by a literal over them.
    rng = random.Random(seed)
    clause = (Lit("Q", rng.random() < 0.5, (0, 1)),)
    evidence = ["R", "S", "P"]
    for _ in range(3):
        kw = dict(max_vars=max_vars, max_literals=max_lits, pair_predicates=evidence)
        default = {c for op, c in refinements(clause, MLN, PREDS, **kw) if op == "add2"}
        out = list(refinements(clause, MLN, PREDS, unlinked_pairs=True, **kw))
        pairs = {c for op, c in out if op == "add2"}
        assert default <= pairs
        before = {v for lit in clause for v in lit.variables()}
        for child in pairs - default:
            first, second = child[-2], child[-1]
            assert child[:-2] == clause
            assert first.pred in evidence and not first.positive
            assert not set(first.variables()) & before  # shares nothing with the clause
            assert len(set(first.args)) == len(first.args)  # one new variable per argument
            new = set(first.variables())
            assert set(second.variables()) & new and set(second.variables()) <= before | new
            assert variable_types(child, MLN) is not None and len(child) <= max_lits
            assert n_vars(child) <= max_vars and not is_tautology(child)
            assert is_connected(child[-2:])  # the pair itself is linked
        assert {c for op, c in out if op != "add2"} == {
            c for op, c in refinements(clause, MLN, PREDS, **kw) if op != "add2"
        }
        clause = rng.choice(sorted(pairs | default, key=str) or [clause])
        if len(clause) + 2 > max_lits:
            break


def test_unlinked_pair_reaches_the_sorter_at_an_object_rule():
    mln = parse_mln("Goto(e)\nBotat(e)\nisObject(e)\n")
    preds = ["Goto", "Botat", "isObject"]
    kw = dict(max_vars=3, max_literals=3, pair_predicates=["Botat", "isObject"])
    start = (Lit("Goto", True, (0,)),)
    on = {c for op, c in refinements(start, mln, preds, unlinked_pairs=True, **kw) if op == "add2"}
    off = {c for op, c in refinements(start, mln, preds, **kw) if op == "add2"}
    rule = (Lit("Goto", True, (0,)), Lit("Botat", False, (1,)), Lit("isObject", False, (1,)))
    assert rule in on and rule not in off


def _add_literal_oracle(clause, mln, predicates, max_vars, max_literals, blocks=None):
    """add_literal before session 11: each literal made, then looked up with its negation."""
    import itertools

    from mlnlite.learning.structure.operators import _next_var, block_conflict

    if len(clause) >= max_literals:
        return
    types = variable_types(clause, mln) or {}
    used = set(clause)
    n_now = len(types)
    fresh0 = _next_var(clause)
    for pred in predicates:
        arg_types = mln.predicates[pred].arg_types
        choices = [[v for v, t in types.items() if t == ty] + [None] for ty in arg_types]
        for combo in itertools.product(*choices):
            n_new = sum(c is None for c in combo)
            if n_now + n_new > max_vars:
                continue
            if types and arg_types and n_new == len(arg_types):
                continue
            fresh = iter(range(fresh0, fresh0 + n_new))
            args = tuple(next(fresh) if c is None else c for c in combo)
            if blocks and pred in blocks and block_conflict(
                clause + (Lit(pred, True, args),), blocks
            ):
                continue
            for positive in (True, False):
                lit = Lit(pred, positive, args)
                if lit in used or lit.negated() in used:
                    continue
                yield clause + (lit,)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 6), st.integers(1, 5), st.booleans())
def test_add_literal_yields_what_it_yielded(seed, max_vars, max_lits, with_blocks):
    from mlnlite.learning.structure.operators import add_literal

    rng = random.Random(seed)
    blocks = {"R": (1,)} if with_blocks else None
    clause: tuple = ()
    for _ in range(rng.randint(0, 4)):  # a random chain of additions, constants too
        options = list(_add_literal_oracle(clause, MLN, PREDS, 6, 5, blocks))
        if not options:
            break
        clause = rng.choice(options)
        if rng.random() < 0.2:
            clause = clause[:-1] + (clause[-1].negated(),)
    got = list(add_literal(clause, MLN, PREDS, max_vars, max_lits, blocks))
    assert got == list(_add_literal_oracle(clause, MLN, PREDS, max_vars, max_lits, blocks))


def _add_linked_pair_oracle(clause, mln, predicates, first_predicates, max_vars, max_literals,
                            blocks=None, unlinked=False):  # fmt: skip
    """add_linked_pair before session 11: every add_literal child of the first, filtered."""
    import itertools

    from mlnlite.learning.structure.operators import _add_unlinked, add_literal

    if len(clause) + 2 > max_literals:
        return
    first = set(first_predicates)
    before = {v for lit in clause for v in lit.variables()}
    firsts = add_literal(clause, mln, [p for p in predicates if p in first], max_vars,
                         max_literals, blocks)  # fmt: skip
    if unlinked and before:
        firsts = itertools.chain(
            firsts, _add_unlinked(clause, mln, [p for p in predicates if p in first], max_vars)
        )
    for c1 in firsts:
        new = set(c1[-1].variables()) - before
        if not new or c1[-1].positive:
            continue
        n1 = len(before | new)
        for c2 in add_literal(c1, mln, predicates, max_vars, max_literals, blocks):
            vs = set(c2[-1].variables())
            if vs & new and len(vs | before | new) == n1:
                yield c2


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 6), st.integers(2, 6), st.booleans(), st.booleans())
def test_add_linked_pair_yields_what_it_yielded(seed, max_vars, max_lits, with_blocks, unlinked):
    from mlnlite.learning.structure.operators import add_linked_pair

    rng = random.Random(seed)
    blocks = {"R": (1,)} if with_blocks else None
    firsts = [p for p in PREDS if rng.random() < 0.6] or ["Q"]
    clause: tuple = ()
    for _ in range(rng.randint(0, 3)):
        options = list(_add_literal_oracle(clause, MLN, PREDS, 6, 5, blocks))
        if not options:
            break
        clause = rng.choice(options)
    args = (clause, MLN, PREDS, firsts, max_vars, max_lits, blocks, unlinked)
    assert list(add_linked_pair(*args)) == list(_add_linked_pair_oracle(*args))
