"""The search's shortcuts against the code paths they replace (session 9, issue 23).

* :meth:`Scorer.ground` reuses the intermediate groundings of recent clauses (same
  start, literals and summing out): every table must equal the one grounding from the
  empty clause builds (:meth:`Grounder.ground`), and a row cap must refuse exactly the
  clauses it refuses there;
* :meth:`Scorer.grounded_parts` remembers a scored clause's column by clause and
  start (session 10): scoring it again gives what grounding it again gives, and the
  cap refuses the same clauses (dropping the start or the cap check fails the tests);
* :func:`hide_flags` equals :func:`hideable` literal by literal;
* :func:`canonical` remembers its results: equal to computing them afresh;
* the kernels ``truth_at``, ``atom_rows`` and ``move_sums`` equal the numpy and scipy
  formulas they replace, to the bit.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.io import parse_db, parse_mln
from mlnlite.learning.structure import clauses as clauses_module
from mlnlite.learning.structure.clauses import canonical
from mlnlite.learning.structure.groundings import TooManyRowsError, hide_flags, hideable
from mlnlite.learning.structure.kernels import atom_rows, move_sums, truth_at
from mlnlite.learning.structure.operators import add_linked_pair, add_literal
from mlnlite.learning.structure.scoring import Scorer
from mlnlite.learning.structure.world import build_world

DECL = "Smokes(person)\nCancer(person)\nFriends(person, person)\nLikes(person, food)\n"
PREDS = ["Smokes", "Cancer", "Friends", "Likes"]
PEOPLE = ["A", "B", "C", "D"]
FOODS = ["F1", "F2"]


def _atoms() -> list[str]:
    out = [f"Smokes({p})" for p in PEOPLE] + [f"Cancer({p})" for p in PEOPLE]
    out += [f"Friends({p}, {q})" for p in PEOPLE for q in PEOPLE]
    return out + [f"Likes({p}, {f})" for p in PEOPLE for f in FOODS]


@st.composite
def worlds_and_clauses(draw):
    """Random databases, query predicates, and clauses that share prefixes (as a search's)."""
    mln = parse_mln(DECL)
    atoms = _atoms()
    dbs = []
    for d in range(draw(st.integers(1, 2))):
        pool = atoms if d == 0 else [a for a in atoms if "D" not in a.split("(")[1]]
        bits = draw(st.lists(st.booleans(), min_size=len(pool), max_size=len(pool)))
        dbs.append("\n".join(a for a, b in zip(pool, bits, strict=True) if b) or "Smokes(A)")
    query = draw(st.lists(st.sampled_from(PREDS), min_size=1, max_size=4, unique=True))
    evidence = [p for p in PREDS if p not in query]
    out = []
    for _ in range(draw(st.integers(1, 3))):  # a few parents, each with children
        parent: tuple = ()
        for _ in range(draw(st.integers(1, 2))):
            parent = draw(st.sampled_from(list(add_literal(parent, mln, PREDS, 4, 4))))
        children = list(add_literal(parent, mln, PREDS, 5, 4))
        children += list(add_linked_pair(parent, mln, PREDS, evidence, 5, 4))
        if children:
            out += draw(st.lists(st.sampled_from(children), min_size=1, max_size=12))
    return mln, dbs, query, out


def _tables_equal(a, b) -> None:
    for ta, tb in [(a.t0, b.t0)] + [(a.t1[j], b.t1[j]) for j in a.t1]:
        assert set(ta.cols) == set(tb.cols)
        for v in ta.cols:
            np.testing.assert_array_equal(ta.cols[v], tb.cols[v])
        np.testing.assert_array_equal(ta.db, tb.db)
        np.testing.assert_array_equal(ta.w, tb.w)
        np.testing.assert_array_equal(ta.sample_flags(), tb.sample_flags())
    assert set(a.t1) == set(b.t1)
    assert (a.sampled, a.hidden_vars, a.hidden_preds) == (b.sampled, b.hidden_vars, b.hidden_preds)


@settings(max_examples=60, deadline=None)
@given(
    worlds_and_clauses(),
    st.lists(st.sampled_from([np.inf, 4.0, 12.0, 30.0]), min_size=1, max_size=4),
    st.booleans(),
)
def test_reused_steps_build_the_tables_grounding_from_scratch_builds(case, caps, keep_parent):
    mln, db_texts, query, clauses = case
    dbs = [parse_db(t, mln) for t in db_texts]
    world = build_world(mln, dbs, query)
    reuse, fresh = Scorer(world, mln), Scorer(world, mln)
    if keep_parent:  # a kept prefix is the start, as the beam's clauses are
        c = clauses[0][:1]
        reuse.keep(c, reuse.grounder.ground(c))
        fresh.keep(c, fresh.grounder.ground(c))
    for i, clause in enumerate(clauses):
        cap = caps[i % len(caps)]  # a step built under one cap, reused under another
        for scorer in (reuse, fresh):
            scorer.grounder.row_cap = cap
        try:
            want = fresh.grounder.ground(clause, _start(fresh, clause))
        except TooManyRowsError:
            with pytest.raises(TooManyRowsError):
                reuse.ground(clause)
            continue
        finally:
            fresh.grounder.row_cap = np.inf
        try:
            got = reuse.ground(clause)
        finally:
            reuse.grounder.row_cap = np.inf
        _tables_equal(got, want)
        for a, b in zip(reuse.parts(got), fresh.parts(want), strict=True):
            np.testing.assert_array_equal(a, b)


def _start(scorer: Scorer, clause):
    """The start the former Scorer.ground took: the longest kept, extensible prefix."""
    for k in range(len(clause) - 1, 0, -1):
        prefix = scorer._cache.get(clause[:k])
        if prefix is not None and prefix.extensible_by(clause[k:]):
            return prefix
    return None


@settings(max_examples=60, deadline=None)
@given(worlds_and_clauses(), st.integers(0, 3))
def test_hide_flags_equal_hideable(case, start):
    _, _, query, clauses = case
    for clause in clauses:
        s = min(start, len(clause))
        want = tuple(hideable(clause, i, set(query)) for i in range(s, len(clause)))
        assert hide_flags(clause, set(query), s) == want


@settings(max_examples=40, deadline=None)
@given(worlds_and_clauses())
def test_remembered_canonical_forms_equal_fresh_ones(case):
    _, _, _, clauses = case
    for clause in clauses:
        first = canonical(clause)
        assert canonical(clause) == first == clauses_module._canonical(clause)
        assert canonical(tuple(reversed(clause))) == first  # the class, not the ordering


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 40), st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_truth_at_and_atom_rows_equal_the_numpy_formulas(n, n_atoms, seed):
    rng = np.random.default_rng(seed)
    n_db = int(rng.integers(1, 4))
    truth = rng.random(n_atoms) < 0.5
    keys = rng.integers(-1, n_atoms, n).astype(np.int64)
    db = rng.integers(0, n_db, n).astype(np.int64)
    base = rng.integers(0, 5, n_db).astype(np.int64)
    row_base = rng.integers(0, 50, n_db).astype(np.int64)
    want = np.zeros(n, dtype=bool)  # the former Grounder._values
    ok = keys >= 0
    want[ok] = truth[keys[ok]]
    np.testing.assert_array_equal(truth_at(truth, keys), want)
    rows = np.where(keys >= 0, row_base[db] + (keys - base[db]), -1)  # the former _rows
    np.testing.assert_array_equal(atom_rows(keys, base, row_base, db), rows)


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 30), st.integers(1, 20), st.integers(0, 2**32 - 1))
def test_move_sums_equal_scipys_product_bit_for_bit(n_moves, n_rows, seed):
    rng = np.random.default_rng(seed)
    k = rng.integers(1, 3, n_moves)  # a move flips one atom or two (world.py)
    mi = np.repeat(np.arange(n_moves), k)
    cols = np.concatenate(
        [rng.choice(n_rows, size=int(j), replace=n_rows < 2) for j in k]
    )
    keep = np.ones(len(mi), dtype=bool)
    for m in range(n_moves):  # no atom twice in one move
        idx = np.flatnonzero(mi == m)
        if len(idx) == 2 and cols[idx[0]] == cols[idx[1]]:
            keep[idx[1]] = False
    M = sp.csr_matrix((np.ones(keep.sum()), (mi[keep], cols[keep])), shape=(n_moves, n_rows))
    x = rng.normal(size=n_rows) * 10.0 ** rng.integers(-3, 4, n_rows)
    got = move_sums(M.indptr.astype(np.int64), M.indices.astype(np.int64), x)
    np.testing.assert_array_equal(got, M @ x)


@settings(max_examples=60, deadline=None)
@given(
    worlds_and_clauses(),
    st.lists(st.sampled_from([np.inf, 4.0, 12.0, 30.0]), min_size=1, max_size=4),
    st.lists(st.integers(0, 2), min_size=1, max_size=6),
    st.data(),
)
def test_remembered_columns_equal_grounding_again(case, caps, keeps, data):
    # Session 10: Scorer.grounded_parts remembers a scored clause's column by clause and
    # start; every clause scored again (as every round re-scores the unit clauses'
    # refinements), under changing caps and kept prefixes, must give what grounding it
    # from its start gives, and the cap must refuse the same clauses.
    mln, db_texts, query, clauses = case
    dbs = [parse_db(t, mln) for t in db_texts]
    world = build_world(mln, dbs, query)
    memo, fresh = Scorer(world, mln), Scorer(world, mln)
    order = clauses * 2 + data.draw(st.permutations(clauses))
    for i, clause in enumerate(order):
        cap = caps[i % len(caps)]
        memo.candidate_row_cap = cap
        k = keeps[i % len(keeps)]
        if k and len(clause) > k:  # keep a prefix now and then: a new start
            for scorer in (memo, fresh):
                scorer.keep(clause[:k], scorer.grounder.ground(clause[:k]))
        fresh.grounder.row_cap = cap
        try:  # a kept clause is its kept groundings (as before session 10)
            want = fresh._cache.get(clause) or fresh.grounder.ground(clause, _start(fresh, clause))
        except TooManyRowsError:
            with pytest.raises(TooManyRowsError):
                memo.grounded_parts(clause, capped=True)
            continue
        finally:
            fresh.grounder.row_cap = np.inf
        got, rows, vals = memo.grounded_parts(clause, capped=True)
        _tables_equal(got, want)
        plus, minus = fresh.parts(want)
        v = plus - minus
        np.testing.assert_array_equal(rows, np.flatnonzero(v))
        np.testing.assert_array_equal(vals, v[np.flatnonzero(v)])


def test_a_clause_scored_again_is_not_grounded_again():
    mln = parse_mln(DECL)
    world = build_world(mln, [parse_db("Smokes(A)\nFriends(A, B)\nCancer(B)", mln)], ["Cancer"])
    scorer = Scorer(world, mln)
    unit = next(c for c in add_literal((), mln, PREDS, 4, 4) if c[0].pred == "Cancer")
    clause = next(c for c in add_literal(unit, mln, PREDS, 4, 4) if c[-1].pred == "Smokes")
    _, rows, _ = scorer.grounded_parts(clause, capped=True)
    n = scorer.n_grounded
    _, again, _ = scorer.grounded_parts(clause, capped=True)
    assert again is rows and scorer.n_grounded == n
    scorer.keep(clause[:1], scorer.grounder.ground(clause[:1]))  # a new start: ground again
    scorer.grounded_parts(clause, capped=True)
    assert scorer.n_grounded == n + 1


@settings(max_examples=60, deadline=None)
@given(worlds_and_clauses())
def test_a_literal_hashes_as_its_fields_and_pickles_by_value(case):
    # Session 10: Lit computes its hash once; it must be the field tuple's hash, and a
    # pickled literal (another process has other string hashes) is rebuilt, not copied.
    import pickle

    from mlnlite.learning.structure.clauses import Lit

    for clause in case[3]:
        for lit in clause:
            assert hash(lit) == hash((lit.pred, lit.positive, lit.args))
            back = pickle.loads(pickle.dumps(lit))
            assert back == lit and hash(back) == hash(lit)
            assert back.__reduce__() == (Lit, (lit.pred, lit.positive, lit.args))


@settings(max_examples=30, deadline=None)
@given(worlds_and_clauses(), st.integers(0, 2**32 - 1), st.sampled_from([1, 3, 50]))
def test_fit_reusing_the_start_evaluation_gives_the_former_iterates(case, seed, max_iter):
    # Session 10: Scorer.fit hands L-BFGS-B the start's value and gradient it computed
    # already; the former code evaluated it twice. The result must be the same bits.
    from scipy.optimize import minimize

    from mlnlite.learning.optimizers import GaussianPrior

    mln, db_texts, query, clauses = case
    world = build_world(mln, [parse_db(t, mln) for t in db_texts], query)
    scorer = Scorer(world, mln)
    D = sp.hstack([scorer.column(c) for c in dict.fromkeys(clauses)], format="csc")
    w0 = np.random.default_rng(seed).normal(0, 1, D.shape[1])
    got = scorer.fit(D, w0, max_iter=max_iter, conv_thresh=1e-5)
    pll = scorer.pll(D)
    prior = GaussianPrior.of(D.shape[1], 0.0, 100.0)

    def negative(w):
        v, g = pll.value_and_grad(w)
        return -(v + prior.log_density(w)), -(g + prior.grad(w))

    f0 = negative(w0)[0]
    res = minimize(negative, w0, jac=True, method="L-BFGS-B",
                   options={"maxiter": max_iter, "ftol": 1e-5, "gtol": 1e-8})  # fmt: skip
    want = (w0, -f0) if res.fun > f0 else (np.asarray(res.x), -float(res.fun))
    assert got[0].tobytes() == want[0].tobytes() and got[1] == want[1]
