"""Distributed pseudo-likelihood learning gives the single-process learner's weights."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import mlnlite
from mlnlite.distributed.learning import DistributedGenerativeLearner, shard_objective
from mlnlite.io import read_db, read_mln
from mlnlite.learning.learner import GenerativeLearner
from mlnlite.learning.pll import PseudoLikelihood

EXAMPLES = Path(mlnlite.__file__).parent / "examples"


def _smokers():
    mln = read_mln(EXAMPLES / "smokers.mln")
    return mln, read_db(EXAMPLES / "smokers.db", mln)


@pytest.mark.parametrize("n_shards", [1, 2, 5])
def test_shards_sum_to_the_objective(n_shards: int) -> None:
    mln, db = _smokers()
    g = GenerativeLearner().fit(mln, [db])
    ts = g.training_
    full = PseudoLikelihood.from_moves(ts.moves, ts.n_origins)
    shards = shard_objective(full, n_shards)
    assert len(shards) == min(n_shards, len(full.move_term))
    rng = np.random.default_rng(n_shards)
    for _ in range(3):
        w = rng.normal(0, 1, ts.n_origins)
        v, grad = full.value_and_grad(w)
        parts = [s.pll.value_and_grad(w) for s in shards]
        assert abs(sum(p[0] for p in parts) - v) <= 1e-9 * max(1.0, abs(v))
        np.testing.assert_allclose(sum(p[1] for p in parts), grad, atol=1e-9)


@pytest.mark.parametrize("multiple", [False, True])
def test_local_shards_learn_the_single_process_weights(multiple: bool) -> None:
    mln, db = _smokers()
    dbs = [db, db] if multiple else [db]
    one = GenerativeLearner(multiple_databases=multiple).fit(mln, dbs)
    many = DistributedGenerativeLearner(backend="local", shards=3,
                                        multiple_databases=multiple).fit(mln, dbs)
    np.testing.assert_allclose(many.weights_, one.weights_, atol=1e-6)
    assert many.n_shards_ == 3 and many.executor_ is None

