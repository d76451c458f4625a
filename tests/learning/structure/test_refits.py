"""The refits' shortcuts (session 11, issue 23) against the calls they replace.

* :func:`~mlnlite.learning.structure.scoring.with_column` (the model's matrix plus a
  candidate's column) against ``scipy.sparse.hstack``: the same arrays and dtypes;
* the refits' pseudo-likelihood, sharing its term structure, against one built whole.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.learning.pll import PseudoLikelihood
from mlnlite.learning.structure.scoring import column_matrix, with_column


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
