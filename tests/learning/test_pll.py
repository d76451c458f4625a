import numpy as np
import pytest
from learning_helpers import random_network
from scipy.optimize import minimize
from scipy.special import logsumexp

from mlnlite.learning.pll import PseudoLikelihood


def brute_pll(net, w, equal=True):
    """The pseudo-log-likelihood from its definition, via GroundNetwork.log_weight."""
    wnet = net.with_origin_weights(w)
    x = net.truth.astype(bool)
    lw = wnet.log_weight(x)
    block_of = net.atom_block()
    terms = []  # (predicate, log conditional)
    for i in np.flatnonzero(block_of < 0):
        y = x.copy()
        y[i] = ~y[i]
        terms.append((net.atom_predicate[i], lw - np.logaddexp(lw, wnet.log_weight(y))))
    for b in range(net.n_blocks):
        atoms = net.block(b)
        alts = []
        for m in atoms:
            y = x.copy()
            y[atoms] = False
            y[m] = True
            alts.append(wnet.log_weight(y))
        terms.append((net.atom_predicate[atoms[0]], lw - logsumexp(alts)))
    preds = np.array([p for p, _ in terms])
    vals = np.array([v for _, v in terms])
    if not equal:
        return vals.sum()
    _, inv, cnt = np.unique(preds, return_inverse=True, return_counts=True)
    return float((vals / cnt[inv]).sum())


CASES = [
    dict(),
    dict(block_sizes=(3,)),
    dict(block_sizes=(2, 3), n_hard=2),
    dict(n_hard=3, n_atoms=7),
    dict(n_atoms=8, n_clauses=20, n_origins=5, block_sizes=(4,), n_hard=1, n_preds=3),
]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("equal", [True, False])
def test_value_matches_definition_and_gradient_matches_finite_differences(case, seed, equal):
    rng = np.random.default_rng(seed)
    net, k = random_network(rng, **case)
    pll = PseudoLikelihood.from_networks([net], k, equal_predicate_weight=equal)
    for _ in range(3):
        w = rng.normal(0, 2, size=k)
        v, g = pll.value_and_grad(w)
        assert v == pytest.approx(brute_pll(net, w, equal), abs=1e-9)
        eps = 1e-6
        fd = np.array(
            [(pll.value(w + eps * e) - pll.value(w - eps * e)) / (2 * eps) for e in np.eye(k)]
        )
        np.testing.assert_allclose(g, fd, atol=1e-6)


def test_several_networks_add_up():
    rng = np.random.default_rng(7)
    nets = [random_network(rng, block_sizes=(3,))[0] for _ in range(3)]
    w = rng.normal(size=3)
    joint = PseudoLikelihood.from_networks(nets, 3).value(w)
    assert joint == pytest.approx(sum(brute_pll(n, w) for n in nets))


def test_optimum_equals_brute_force_optimisation():
    # A gradient-free optimiser on the definition finds the same optimum as L-BFGS-B
    # on the vectorised objective (with a Gaussian prior so the optimum is finite).
    rng = np.random.default_rng(3)
    net, k = random_network(rng, n_atoms=5, n_clauses=8, n_origins=3, block_sizes=(2,))
    sigma = 2.0

    def brute(w):
        return -(brute_pll(net, w) - (w @ w) / (2 * sigma**2))

    ref = minimize(
        brute,
        np.zeros(k),
        method="Nelder-Mead",
        options=dict(xatol=1e-8, fatol=1e-12, maxiter=20000),
    )
    pll = PseudoLikelihood.from_networks([net], k)

    def f(w):
        v, g = pll.value_and_grad(w)
        return -(v - (w @ w) / (2 * sigma**2)), -(g - w / sigma**2)

    ours = minimize(
        f, np.zeros(k), jac=True, method="L-BFGS-B", options=dict(gtol=1e-10, ftol=1e-14)
    )
    np.testing.assert_allclose(ours.x, ref.x, atol=1e-4)
