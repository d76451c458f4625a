"""Structure learning with a ``!`` block among the non-evidence predicates.

A block is one pseudo-likelihood term over which of its atoms is true (Alchemy's
semantics); its moves swap the truth to each other atom. The oracle is the weight
learner, whose moves come from ground networks by another path
(:func:`mlnlite.learning.pll.build_moves`): on the same clauses and data both must
reach the same objective and the same weights.
"""

from __future__ import annotations

import random
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNError, MLNValueError
from mlnlite.io import parse_db, parse_mln
from mlnlite.learning.learner import GenerativeLearner
from mlnlite.learning.structure import StructureLearner
from mlnlite.learning.structure.clauses import Lit
from mlnlite.learning.structure.operators import block_conflict, refinements

DECL = "Has(item, feat)\nLinked(item, item)\nClass(item, cls!)\n"
ITEMS = [f"I{i}" for i in range(8)]
CLASSES = ["Red", "Blue", "Green"]
FEATS = ["F0", "F1"]


def block_data(seed: int, n_db: int = 1, noise: float = 0.1) -> tuple[object, list]:
    """Items whose class follows their feature (F0: Red, F1: Blue), some linked ones alike."""
    rng = random.Random(seed)
    mln = parse_mln(DECL)
    dbs = []
    for d in range(n_db):
        lines = []
        for it in ITEMS:
            f = rng.randrange(2)
            lines.append(f"Has({it}{d}, {FEATS[f]})")
            c = CLASSES[f] if rng.random() > noise else rng.choice(CLASSES)
            lines.append(f"Class({it}{d}, {c})")
        for _ in range(6):
            a, b = rng.sample(ITEMS, 2)
            lines.append(f"Linked({a}{d}, {b}{d})")
        dbs.append(parse_db("\n".join(lines), mln, filename=f"<block db {d}>"))
    return mln, dbs


@pytest.mark.parametrize("seed", [0, 3])
def test_block_weights_and_objective_equal_the_weight_learners(seed):
    mln, dbs = block_data(seed)
    sl = StructureLearner(
        query_predicates=["Class"], max_rounds=2, tight_conv_thresh=1e-12, penalty=0.001
    ).fit(mln, dbs)
    assert len(sl.added_) >= 1, sl.clauses_
    gen = GenerativeLearner(
        query_predicates=["Class"], add_unit_clauses=False, conv_thresh=1e-12
    ).fit(sl.mln_, dbs)
    ours = dict(zip(sl.clauses_, sl.weights_, strict=True))
    for text, w, hard in zip(gen.clauses_, gen.weights_, gen.hard_, strict=True):
        if not hard:
            assert abs(ours[text] - w) < 1e-3 * max(1.0, abs(w)), (text, ours[text], w)
    # the objective (pseudo-log-likelihood plus log-prior) at the optimum, both ways
    assert abs(sl.pll_ - gen.pll_) < 1e-6 * max(1.0, abs(gen.pll_)), (sl.pll_, gen.pll_)


def test_the_feature_rule_is_found():
    mln, dbs = block_data(1, n_db=2, noise=0.0)
    sl = StructureLearner(query_predicates=["Class"], multiple_databases=True).fit(mln, dbs)
    found = [c for c in sl.added_ if "Has(" in c and "Class(" in c]
    assert found, sl.clauses_


def test_a_block_without_or_with_two_true_atoms_is_a_located_error():
    mln = parse_mln(DECL)
    none = parse_db("Has(A, F0)\nClass(B, Red)\n", mln, filename="none.db")
    with pytest.raises(MLNError, match=r"none\.db.*Class\(A, \*\) has 0 true atoms"):
        StructureLearner(query_predicates=["Class"]).fit(mln, [none])
    two = parse_db("Class(A, Red)\nClass(A, Blue)\n", mln, filename="two.db")
    with pytest.raises(MLNError, match=r"two\.db.*Class\(A, \*\) has 2 true atoms"):
        StructureLearner(query_predicates=["Class"]).fit(mln, [two])


def test_an_input_clause_comparing_two_atoms_of_a_block_is_refused():
    mln = parse_mln(DECL + "1 Class(x, c) ^ Linked(x, y) => Class(y, c)\n"
                    "1 Class(x, Red) => !Class(x, Blue)\n")  # fmt: skip
    _, dbs = block_data(0)
    with pytest.raises(MLNValueError, match="two literals of a '!' block"):
        StructureLearner(query_predicates=["Class"]).fit(mln, dbs)


def test_the_same_block_argument_twice_is_allowed():
    # Class(x, c) and Class(y, c): two atoms of one block would need x = y, the same atom.
    mln = parse_mln(DECL + "1 Class(x, c) ^ Linked(x, y) => Class(y, c)\n")
    _, dbs = block_data(2)
    sl = StructureLearner(query_predicates=["Class"], max_rounds=1).fit(mln, dbs)
    assert any("Linked" in c for c in sl.clauses_)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31))
def test_operators_never_make_a_block_conflict(seed):
    rng = random.Random(seed)
    mln = parse_mln(DECL)
    blocks = {"Class": (1,)}
    clause = (Lit("Class", rng.random() < 0.5, (0, 1)),)
    for _ in range(4):
        out = list(refinements(clause, mln, list(mln.predicates), max_vars=5, max_literals=4,
                               pair_predicates=["Has", "Linked"], blocks=blocks))  # fmt: skip
        for _op, child in out:
            assert not block_conflict(child, blocks), child
        unrestricted = list(refinements(clause, mln, list(mln.predicates), max_vars=5,
                                        max_literals=4,
                                        pair_predicates=["Has", "Linked"]))  # fmt: skip
        # exactly the unrestricted results without a conflict
        assert {c for _, c in out} == {c for _, c in unrestricted if not block_conflict(c, blocks)}
        if not out:
            break
        clause = rng.choice(out)[1]


def test_block_conflict_reads_the_block_positions():
    blocks = {"Class": (1,)}
    same = (Lit("Class", True, (0, 1)), Lit("Class", False, (2, 1)))
    other = (Lit("Class", True, (0, 1)), Lit("Class", False, (0, 2)))
    assert not block_conflict(same, blocks) and block_conflict(other, blocks)
    assert not block_conflict(other, {})


def test_world_has_one_term_per_block_and_a_swap_move_per_other_atom():
    from mlnlite.learning.structure.scoring import Scorer
    from mlnlite.learning.structure.world import build_world

    mln, dbs = block_data(5, n_db=2)
    world = build_world(mln, dbs, ["Class"])
    n_items = 2 * len(ITEMS)  # items of both databases, one block each
    assert len(world.term_predicate) == n_items
    assert world.moves.shape == (world.n_rows - n_items, world.n_rows)
    assert np.all(np.diff(world.move_term) >= 0)
    truth = world.truth["Class"]  # one query predicate: its atoms are the rows
    terms_of_item: dict[tuple[int, int], int] = {}
    for m, (a, b) in enumerate(world.moves.tolil().rows):
        assert truth[a] != truth[b]  # the observed true atom and another one
        d = int(world.row_db[a])
        assert world.row_db[b] == d
        t = world.evs[d].predicates["Class"]
        base = world.row_base["Class"][d]
        (item_a, cls_a), (item_b, cls_b) = t.decode(np.array([a - base, b - base]))
        assert item_a == item_b and cls_a != cls_b  # one block: the same item
        assert terms_of_item.setdefault((d, int(item_a)), int(world.move_term[m])) == int(
            world.move_term[m]
        )
    assert len(set(terms_of_item.values())) == len(terms_of_item)
    # -fractAtoms keeps a fraction of the terms and scales them: weights still sum to one
    sc = Scorer(world, mln, fract_atoms=0.5, seed=1)
    assert np.isclose(sc.term_weight.sum(), 1.0) and (sc.term_weight == 0).sum() == n_items // 2


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31))
def test_scorer_pll_equals_the_weight_learners_on_random_clauses(seed):
    """Random block data and random clauses: the same objective and gradient at random weights."""
    import scipy.sparse as sp

    from mlnlite.learning.pll import PseudoLikelihood
    from mlnlite.learning.structure.clauses import canonical, clause_text, from_foclause
    from mlnlite.learning.structure.scoring import Scorer
    from mlnlite.learning.structure.world import build_world

    rng = random.Random(seed)
    mln = parse_mln(DECL)
    lines = []
    n_items = rng.randint(3, 5)
    for i in range(n_items):
        lines.append(f"Class(I{i}, {rng.choice(CLASSES)})")
        lines += [f"Has(I{i}, {f})" for f in FEATS if rng.random() < 0.5]
    lines += [f"Linked(I{a}, I{b})" for a in range(n_items) for b in range(n_items)
              if rng.random() < 0.4]  # fmt: skip
    lines.append("Class(Z1, Red)\nClass(Z2, Blue)\nClass(Z3, Green)")  # every class constant
    db = parse_db("\n".join(lines), mln, filename="<random block db>")
    blocks = {"Class": (1,)}
    world = build_world(mln, [db], ["Class"])
    scorer = Scorer(world, mln, prior_stddev=None)
    # Random clauses of two or three literals grown by the operators from the unit clause
    # (so none has a conflict), kept when some move changes their count.
    clauses: list = []
    for _ in range(4):
        clause = (Lit("Class", rng.random() < 0.5, (0, 1)),)
        for _ in range(rng.randint(1, 2)):
            out = [c for op, c in refinements(clause, mln, list(mln.predicates), max_vars=4,
                                              max_literals=3, blocks=blocks) if op == "add"]
            clause = rng.choice(out)
        if scorer.column(clause).nnz and canonical(clause) not in {canonical(c) for c in clauses}:
            clauses.append(clause)
    if not clauses:
        return
    texts = [clause_text(c) for c in clauses]
    model = parse_mln(DECL + "".join(f"0 {t}\n" for t in texts), filename="<random clauses>")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gen = GenerativeLearner(query_predicates=["Class"], add_unit_clauses=False, max_iter=1)
        gen.fit(model, [db])
    ts = gen.training_
    oracle = PseudoLikelihood.from_networks(ts.networks, len(ts.clause_texts))
    order = {canonical(from_foclause(fc, model)): k for k, fc in enumerate(ts.clauses)}
    cols = [None] * len(ts.clause_texts)
    for c in clauses:  # the scorer's columns, in the weight learner's clause order
        cols[order[canonical(c)]] = scorer.column(c)
    ours = scorer.pll(sp.hstack(cols, format="csc"))
    w = np.random.default_rng(seed % 1000).normal(0, 2, len(cols))
    v1, g1 = ours.value_and_grad(w)
    v2, g2 = oracle.value_and_grad(w)
    assert np.allclose(g1, g2, atol=1e-9) and np.any(g2 != 0), (texts, g1, g2)
    assert abs(v1 - v2) < 1e-9, (texts, v1, v2)
