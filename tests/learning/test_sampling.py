"""MC-SAT moments and MC-SAT-driven learning against exact enumeration."""

import numpy as np
from learning_helpers import random_network

from mlnlite.learning.learner import DiscriminativeLearner
from mlnlite.learning.oracles import ExactOracle, SamplingOracle


def test_mcsat_moments_match_exact_moments():
    rng = np.random.default_rng(1)
    net, k = random_network(rng, n_atoms=6, n_clauses=10, n_origins=3, block_sizes=(3,), n_hard=1)
    w = np.array([0.7, -0.4, 1.2])
    ex = ExactOracle([net], k).moments(w)
    sa = SamplingOracle([net], k, n_samples=4000, seed=3).moments(w)
    sd = np.sqrt(np.diag(ex.cov) / 4000)
    # Generous: MC-SAT samples are correlated, so allow 6 i.i.d. standard errors.
    assert np.all(np.abs(sa.mean - ex.mean) <= 6 * sd + 1e-9), (sa.mean, ex.mean, sd)
    np.testing.assert_allclose(sa.cov, ex.cov, atol=0.15)


def test_scg_with_mcsat_counts_lands_near_the_exact_optimum():
    rng = np.random.default_rng(2)
    net, k = random_network(rng, n_atoms=7, n_clauses=12, n_origins=3)
    exact = DiscriminativeLearner(counts="exact", max_iter=200, tol=1e-6).fit_networks([net], k)
    sampled = DiscriminativeLearner(counts="mcsat", n_samples=400, max_iter=30, tol=0.02, seed=1)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sampled.fit_networks([net], k)
    assert exact.converged_
    np.testing.assert_allclose(sampled.weights_, exact.weights_, atol=0.3)
