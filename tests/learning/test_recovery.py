"""Weights recovered from data sampled exactly from a known MLN (within sampling error)."""

from dataclasses import replace

import numpy as np
from scipy.optimize import minimize

from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning.exact import Enumeration
from mlnlite.learning.optimizers import GaussianPrior, scaled_conjugate_gradient
from mlnlite.learning.oracles import ExactOracle
from mlnlite.learning.pll import PseudoLikelihood

# Smokers on two people: atoms S(A) S(B) C(A) C(B) F(A,B) F(B,A).
S_A, S_B, C_A, C_B, F_AB, F_BA = range(1, 7)
CLAUSES = [
    ([S_A], 0),
    ([S_B], 0),  # unit S(x)
    ([C_A], 1),
    ([C_B], 1),  # unit C(x)
    ([-S_A, C_A], 2),
    ([-S_B, C_B], 2),  # S(x) => C(x)
    ([-F_AB, -S_A, S_B], 3),
    ([-F_BA, -S_B, S_A], 3),  # F(x,y) ^ S(x) => S(y)
    ([F_AB], 4),
    ([F_BA], 4),
]
TRUE_W = np.array([-0.5, -1.0, 1.5, 1.0, 0.3])
N = 4000


def model():
    net = GroundNetwork.from_clauses(6, [(lits, 1.0) for lits, _ in CLAUSES])
    net = replace(
        net,
        clause_origin=[k for _, k in CLAUSES],
        atom_predicate=[0, 0, 1, 1, 2, 2],
        origin_text=tuple(f"c{k}" for k in range(5)),
    )
    return net


def sampled_worlds(seed):
    """Distinct worlds of N exact samples and how often each was drawn."""
    net = model()
    enum = Enumeration.of(net, 5)
    p = np.exp(enum.log_probs(TRUE_W))
    draws = np.random.default_rng(seed).multinomial(N, p)
    keep = np.flatnonzero(draws)
    nets = [replace(net, truth=enum.states[i].astype(np.int8)) for i in keep]
    return nets, draws[keep].astype(float), enum


def test_conditional_likelihood_recovers_weights_within_sampling_error():
    nets, counts, enum = sampled_worlds(0)
    oracle = ExactOracle(nets, 5, network_weights=counts)
    res = scaled_conjugate_gradient(
        oracle, np.zeros(5), np.ones(5, bool), GaussianPrior.of(5, 0, None), max_iter=300, tol=1e-7
    )
    assert res.converged
    # Asymptotic standard errors of the MLE: inverse Fisher information N * Cov.
    se = np.sqrt(np.diag(np.linalg.inv(N * enum.moments(TRUE_W)[1])))
    assert np.all(np.abs(res.w - TRUE_W) < 4 * se), (res.w, se)


def test_pseudo_likelihood_recovers_weights():
    # Pseudo-likelihood is consistent (Besag 1975); with 4000 samples its estimate
    # lies well within 0.25 of the truth, while a mistake in the objective would not.
    nets, counts, _ = sampled_worlds(1)
    pll = PseudoLikelihood.from_networks(
        nets, 5, equal_predicate_weight=False, network_weights=counts
    )

    def f(w):
        v, g = pll.value_and_grad(w)
        return -v, -g

    w = minimize(f, np.zeros(5), jac=True, method="L-BFGS-B").x
    assert np.all(np.abs(w - TRUE_W) < 0.25), w
