"""The refits' shortcuts (session 11, issue 23) against the calls they replace.

* The L-BFGS-B loop against ``scipy.optimize.minimize``;
* :func:`~mlnlite.learning.structure.scoring.with_column` (the model's matrix plus a
  candidate's column) against ``scipy.sparse.hstack``: the same arrays and dtypes.


:func:`~mlnlite.learning.structure.scoring.lbfgsb` repeats scipy's L-BFGS-B driver
loop around the same ``setulb`` without ``minimize``'s wrappers. The oracle is
:func:`~mlnlite.learning.structure.scoring.lbfgsb_minimize` (the former code,
``minimize``): on random pseudo-likelihoods with a prior (the refits' objective),
random starts, iteration limits and tolerances, the iterate and the value must be
the same bits; a deadline already past stops both at the first iteration; without
the driver (another scipy) the function is the oracle.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.learning.optimizers import GaussianPrior
from mlnlite.learning.pll import PseudoLikelihood
from mlnlite.learning.structure import scoring
from mlnlite.learning.structure.scoring import (
    column_matrix,
    lbfgsb,
    lbfgsb_minimize,
    with_column,
)


@st.composite
def objectives(draw):
    """A weighted pseudo-likelihood over random moves (some terms of several moves)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k = draw(st.integers(1, 6))
    n_terms = draw(st.integers(1, 40))
    sizes = rng.integers(1, 4, size=n_terms)
    move_term = np.repeat(np.arange(n_terms), sizes)
    n_moves = len(move_term)
    density = draw(st.sampled_from([0.1, 0.4, 0.9]))
    dense = rng.integers(-3, 4, size=(n_moves, k)) * (rng.random((n_moves, k)) < density)
    D = sp.csr_matrix(dense.astype(np.float64))
    term_weight = rng.random(n_terms) + 0.1
    pll = PseudoLikelihood(D, move_term, term_weight, k)
    std = draw(st.sampled_from([None, 100.0, 1.0]))
    prior = GaussianPrior.of(k, 0.0, std)

    def evaluate(w):
        v, g = pll.value_and_grad(w)
        return -(v + prior.log_density(w)), -(g + prior.grad(w))

    w0 = rng.normal(scale=draw(st.sampled_from([0.0, 0.5, 3.0])), size=k)
    return evaluate, w0


@settings(max_examples=150, deadline=None)
@given(
    objectives(),
    st.sampled_from([1, 2, 3, 10, 10000]),
    st.sampled_from([1e-3, 1e-5, 1e-9]),
)
def test_the_driver_gives_minimizes_iterates_bit_for_bit(case, max_iter, ftol):
    evaluate, w0 = case
    calls = {"direct": 0, "minimize": 0}

    def counted(name):
        def f(w):
            calls[name] += 1
            return evaluate(w)

        return f

    f0, g0 = evaluate(w0)
    x1, v1 = lbfgsb(counted("direct"), w0, f0, g0, max_iter=max_iter, ftol=ftol)
    x2, v2 = lbfgsb_minimize(counted("minimize"), w0, f0, g0, max_iter=max_iter, ftol=ftol)
    assert x1.tobytes() == x2.tobytes()
    assert np.float64(v1).tobytes() == np.float64(v2).tobytes()
    assert calls["direct"] == calls["minimize"]  # the same points evaluated


def test_a_past_deadline_stops_both_at_the_first_iteration():
    rng = np.random.default_rng(3)
    D = sp.csr_matrix(rng.integers(-2, 3, size=(30, 3)).astype(np.float64))
    pll = PseudoLikelihood(D, np.arange(30), np.ones(30), 3)

    def evaluate(w):
        v, g = pll.value_and_grad(w)
        return -v, -g

    w0 = np.zeros(3)
    f0, g0 = evaluate(w0)
    full, _ = lbfgsb(evaluate, w0, f0, g0, max_iter=1000, ftol=1e-9)
    one, _ = lbfgsb(evaluate, w0, f0, g0, max_iter=1, ftol=1e-9)
    past = lbfgsb(evaluate, w0, f0, g0, max_iter=1000, ftol=1e-9, deadline=-1.0)
    oracle = lbfgsb_minimize(evaluate, w0, f0, g0, max_iter=1000, ftol=1e-9, deadline=-1.0)
    assert past[0].tobytes() == oracle[0].tobytes() == one.tobytes()
    assert one.tobytes() != full.tobytes()


def test_without_the_driver_the_oracle_runs(monkeypatch):
    calls = []

    def oracle(*a, **k):
        calls.append(1)
        return np.zeros(1), 0.0

    monkeypatch.setattr(scoring, "_SETULB", None)
    monkeypatch.setattr(scoring, "lbfgsb_minimize", oracle)
    lbfgsb(lambda w: (0.0, np.zeros(1)), np.zeros(1), 0.0, np.zeros(1), max_iter=5, ftol=1e-3)
    assert calls == [1]


def test_the_driver_is_in_use_on_the_scipy_it_was_read_for():
    import scipy

    if tuple(int(v) for v in scipy.__version__.split(".")[:2]) != (1, 17):
        pytest.skip(f"scipy {scipy.__version__}: the refits run minimize")
    assert scoring._SETULB is not None


def _random_column(rng, n):
    rows = np.flatnonzero(rng.random(n) < rng.random()).astype(np.int32)
    values = rng.integers(-3, 4, size=len(rows)).astype(np.float64)
    keep = values != 0
    return rows[keep], values[keep]


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 60), st.integers(0, 5), st.booleans())
def test_with_column_is_hstack(seed, n, k, wide_indices):
    rng = np.random.default_rng(seed)
    cols = [column_matrix(*_random_column(rng, n), n) for _ in range(k)]
    D = sp.hstack(cols, format="csc") if cols else sp.csc_matrix((n, 0))
    if wide_indices:  # another index dtype: hstack's own path
        D = sp.csc_matrix(
            (D.data, D.indices.astype(np.int64), D.indptr.astype(np.int64)), shape=D.shape
        )
    rows, values = _random_column(rng, n)
    a = with_column(D, rows, values)
    b = sp.hstack([D, column_matrix(rows, values, n)], format="csc")
    assert a.format == b.format == "csc" and a.shape == b.shape
    for f in ("data", "indices", "indptr"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), f
    w = rng.normal(size=k + 1)
    assert (a.tocsr() @ w).tobytes() == (b.tocsr() @ w).tobytes()


def _old_pll(scorer, D):
    """Scorer.pll as it was: a PseudoLikelihood built whole for every refit."""
    if scorer.moves is None:
        return PseudoLikelihood(D.tocsr(), scorer.move_term, scorer.term_weight, D.shape[1])
    D = D.tocsr()[scorer.alive]
    return PseudoLikelihood(D, scorer.move_term[scorer.alive], scorer.term_weight, D.shape[1])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans(), st.integers(1, 4))
def test_the_refits_pseudo_likelihood_is_the_one_built_whole(seed, blocks, k):
    from mlnlite.io import parse_db, parse_mln
    from mlnlite.learning.structure.clauses import Lit
    from mlnlite.learning.structure.scoring import Scorer
    from mlnlite.learning.structure.world import build_world

    rng = np.random.default_rng(seed)
    decl = "Smokes(person)\nFriends(person, person)\nCheap(food)\n" + (
        "Eats(person, food!)\n" if blocks else "Eats(person, food)\n"
    )
    mln = parse_mln(decl)
    people, foods = ["A", "B", "C"], ["F1", "F2", "F3"]
    lines = [f"Smokes({p})" for p in people if rng.random() < 0.5]
    lines += [f"Friends({p}, {q})" for p in people for q in people if rng.random() < 0.4]
    lines += [f"Eats({p}, {foods[rng.integers(2)]})" for p in people]  # never F3
    lines.append("Cheap(F3)")
    world = build_world(mln, [parse_db("\n".join(lines), mln)], ["Eats"])
    scorer = Scorer(world, mln)
    for step in range(2):
        if step == 1:  # a hard clause changes the live moves or the term weights
            scorer.add_hard((Lit("Eats", False, (0, "F3")),))  # nobody eats F3
        cols = [column_matrix(*_random_column(rng, scorer.n_moves), scorer.n_moves)
                for _ in range(k)]  # fmt: skip
        D = sp.hstack(cols, format="csc")
        if step == 1:
            assert not scorer.alive.all() if blocks else (scorer.term_weight == 0).any()
        w = rng.normal(size=k)
        a, b = scorer.pll(D), _old_pll(scorer, D)
        va, ga = a.value_and_grad(w)
        vb, gb = b.value_and_grad(w)
        assert np.float64(va).tobytes() == np.float64(vb).tobytes()
        assert ga.tobytes() == gb.tobytes()
