"""Session 12's shortcuts against the code they replace (issue 23).

* :func:`canonical`'s fast path for clauses without tied literals equals the search
  over every ordering;
* :class:`Lit` is a tuple of its fields: its hash, equality and order are the field
  tuple's (the dataclass' were);
* a refit's pseudo-likelihood on the CSC matrix as it is gives the bits of the CSR
  one (the former conversion).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from clause_strategies import DECL, clauses
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.io import parse_db, parse_mln
from mlnlite.learning.pll import PseudoLikelihood
from mlnlite.learning.structure import clauses as clauses_module
from mlnlite.learning.structure.clauses import Lit
from mlnlite.learning.structure.scoring import Scorer, column_matrix
from mlnlite.learning.structure.world import build_world


@settings(max_examples=300, deadline=None)
@given(clauses(max_literals=5), st.randoms(use_true_random=False))
def test_canonical_fast_path_equals_the_search_over_orderings(clause, rnd):
    shuffled = list(clause)
    rnd.shuffle(shuffled)
    for c in (clause, tuple(shuffled)):
        assert clauses_module._canonical(c) == clauses_module._by_orderings(c)
    assert clauses_module._canonical(tuple(shuffled)) == clauses_module._canonical(clause)


def _refit_case(n: int, k: int, seed: int) -> tuple:
    """Return a scorer, an ``n x k`` CSC move matrix as the search builds it, and a rng."""
    rng = np.random.default_rng(seed)
    mln = parse_mln(DECL)
    world = build_world(mln, [parse_db("Smokes(A)", mln)], ["Smokes"])
    cols = []
    for _ in range(k):  # columns as the search builds them: ascending rows, no zeros
        rows = np.flatnonzero(rng.random(n) < 0.5).astype(np.int32)
        cols.append(column_matrix(rows, rng.normal(size=len(rows)) * 3, n))
    return Scorer(world, mln), sp.hstack(cols, format="csc"), rng


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 40), st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_refit_objective_on_the_csc_matrix_equals_the_csr_one_bit_for_bit(n, k, seed):
    scorer, D, rng = _refit_case(n, k, seed)
    mt = np.arange(n, dtype=np.int64)
    a = rng.random(n)
    scorer.move_term, scorer.term_weight = mt, a
    scorer.moves, scorer.alive = None, np.ones(n, dtype=bool)
    scorer._terms = None
    w = rng.normal(size=k)
    got = scorer.pll(D).value_and_grad(w)
    want = PseudoLikelihood(D.tocsr(), mt, a, k).value_and_grad(w)
    assert got[0] == want[0]
    np.testing.assert_array_equal(got[1], want[1])


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 40), st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_refit_objective_of_live_block_moves_equals_the_csr_one_bit_for_bit(n, k, seed):
    # With blocks a refit reads the live rows of the CSC matrix (scoring._live_rows); the
    # former path took them from the CSR matrix (D.tocsr()[alive]).
    scorer, D, rng = _refit_case(n, k, seed)
    mt = np.sort(rng.integers(0, max(1, n // 2), n)).astype(np.int64)  # terms of 1+ moves
    alive = rng.random(n) < 0.7
    a = rng.random(int(mt.max()) + 1)
    scorer.move_term, scorer.term_weight = mt, a
    scorer.moves, scorer.alive = sp.identity(n, format="csr"), alive  # blocks: any moves
    scorer._terms = None
    w = rng.normal(size=k)
    got = scorer.pll(D).value_and_grad(w)
    want = PseudoLikelihood(D.tocsr()[alive], mt[alive], a, k).value_and_grad(w)
    assert got[0] == want[0]
    np.testing.assert_array_equal(got[1], want[1])


@settings(max_examples=200, deadline=None)
@given(clauses(max_literals=2), clauses(max_literals=2))
def test_a_literal_compares_hashes_and_orders_as_its_field_tuple(c1, c2):
    for a in c1:
        for b in c2:
            fa, fb = (a.pred, a.positive, a.args), (b.pred, b.positive, b.args)
            assert hash(a) == hash(fa)
            assert (a == b) == (fa == fb)
            try:  # a variable and a constant at one place do not order, either way
                want = fa < fb
            except TypeError:
                with pytest.raises(TypeError):
                    _ = a < b
            else:
                assert (a < b) == want
            assert a.negated() == Lit(a.pred, not a.positive, a.args)
