import itertools
from dataclasses import replace

import numpy as np
import pytest
from learning_helpers import random_network
from scipy.optimize import minimize
from scipy.special import logsumexp

from mlnlite.learning.optimizers import GaussianPrior, scaled_conjugate_gradient, voted_perceptron
from mlnlite.learning.oracles import ExactOracle

CASES = [
    dict(),
    dict(block_sizes=(3,)),
    dict(block_sizes=(2, 2), n_hard=2),
    dict(n_atoms=7, n_clauses=14, n_origins=4, n_hard=2),
    dict(n_atoms=9, n_clauses=4, n_origins=3, block_sizes=(2, 2), n_hard=1),  # disconnected
]


def brute_cll(net, w):
    """log P(truth) by listing all 2^n worlds with GroundNetwork.log_weight."""
    wnet = net.with_origin_weights(w)
    lws = [
        wnet.log_weight(np.array(s, dtype=bool))
        for s in itertools.product([0, 1], repeat=net.n_atoms)
    ]
    return wnet.log_weight(net.truth.astype(bool)) - logsumexp(lws)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("seed", range(3))
def test_cll_gradient_and_hessian_match_finite_differences(case, seed):
    rng = np.random.default_rng(100 + seed)
    net, k = random_network(rng, **case)
    oracle = ExactOracle([net], k)
    for _ in range(2):
        w = rng.normal(0, 1.5, size=k)
        m = oracle.moments(w)
        assert m.log_likelihood == pytest.approx(brute_cll(net, w), abs=1e-9)
        grad = oracle.observed - m.mean
        eps = 1e-5
        fd = np.array(
            [
                (brute_cll(net, w + eps * e) - brute_cll(net, w - eps * e)) / (2 * eps)
                for e in np.eye(k)
            ]
        )
        np.testing.assert_allclose(grad, fd, atol=1e-6)
        # Hessian of log-likelihood is -Cov: compare with differences of the gradient.
        fh = np.array(
            [
                ((oracle.moments(w + eps * e).mean - oracle.moments(w - eps * e).mean) / (2 * eps))
                for e in np.eye(k)
            ]
        )
        np.testing.assert_allclose(m.cov, fh, atol=1e-5)


def reference_optimum(oracle, k, prior):
    def f(w):
        m = oracle.moments(w)
        return -(m.log_likelihood + prior.log_density(w)), -(
            oracle.observed - m.mean + prior.grad(w)
        )

    return minimize(
        f, np.zeros(k), jac=True, method="L-BFGS-B", options=dict(gtol=1e-10, ftol=1e-15)
    ).x


@pytest.mark.parametrize("conjugate", [True, False])
@pytest.mark.parametrize("seed", range(4))
def test_scg_and_newton_reach_the_exact_optimum(conjugate, seed):
    rng = np.random.default_rng(200 + seed)
    nets = [
        random_network(rng, n_atoms=5, n_clauses=8, n_origins=3, block_sizes=(2,))[0]
        for _ in range(3)
    ]
    # Same structure, different labels: three training databases of one model.
    nets = [replace(nets[0], truth=n.truth) for n in nets]
    oracle = ExactOracle(nets, 3)
    prior = GaussianPrior.of(3, 0.0, 2.0)
    ref = reference_optimum(oracle, 3, prior)
    res = scaled_conjugate_gradient(
        oracle, np.zeros(3), np.ones(3, bool), prior, max_iter=500, tol=1e-7, conjugate=conjugate
    )
    assert res.converged, res.message
    np.testing.assert_allclose(res.w, ref, atol=1e-4)
    # The curve is the exact objective, and accepted steps never make it worse.
    assert np.all(np.diff(res.curve) >= -1e-9)


def test_fixed_weights_are_not_touched_and_the_rest_is_optimal_given_them():
    rng = np.random.default_rng(5)
    net, k = random_network(rng, n_atoms=6, n_clauses=10, n_origins=3)
    oracle = ExactOracle([net], k)
    prior = GaussianPrior.of(k, 0.0, 1.0)
    w0 = np.array([0.0, 1.7, 0.0])
    learn = np.array([True, False, True])
    res = scaled_conjugate_gradient(oracle, w0, learn, prior, max_iter=300, tol=1e-8)
    assert res.w[1] == 1.7
    g = oracle.observed - oracle.moments(res.w).mean + prior.grad(res.w)
    assert np.all(np.abs(g[learn]) < 1e-5)


def test_iteration_limit_is_reported_not_converged():
    rng = np.random.default_rng(6)
    net, k = random_network(rng)
    res = scaled_conjugate_gradient(
        ExactOracle([net], k),
        np.zeros(k),
        np.ones(k, bool),
        GaussianPrior.of(k, 0, 2),
        max_iter=1,
        tol=1e-12,
    )
    assert not res.converged and "iteration limit" in res.message and res.n_iter == 1


def test_voted_perceptron_moves_towards_the_data():
    # 20 independent atoms, unit clause; data: the atom is true iff its evidence
    # literal says so -- modelled by two origins: "E_i => Q_i" (atoms with E_i) and
    # "!E_i => !Q_i". MAP counts equal the data only with both weights positive.
    oracle = ExactOracle.__new__(ExactOracle)
    # 2^20 worlds is too many to enumerate; the MAP of independent unit clauses is
    # known in closed form, so give the perceptron that oracle.
    oracle.n_origins, oracle.observed, oracle.exact = 2, np.array([10.0, 10.0]), False
    oracle.map_counts = lambda w: np.where(np.asarray(w) > 0, 10.0, 0.0)
    res = voted_perceptron(
        oracle, np.zeros(2), np.ones(2, bool), GaussianPrior.of(2, 0, None), max_iter=50
    )
    assert np.all(res.w > 0)
    assert res.converged
