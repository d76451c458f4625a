"""The Alchemy tutorial's biased die on a hand-built network (no grounder needed).

20 throws x 6 faces, ``Outcome(throw, face!)`` as 20 blocks; ``Outcome(t, +f)`` gives
one unit clause per face (origins 0-5) and the added unit clause ``Outcome(t, f)``
is origin 6. Throws land only on one or six.
"""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from scipy.special import softmax

from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning.learner import DiscriminativeLearner, GenerativeLearner

N_THROWS, N_FACES = 20, 6


def die_network():
    atom = lambda t, f: t * N_FACES + f  # noqa: E731
    clauses, origin = [], []
    for t in range(N_THROWS):
        for f in range(N_FACES):
            clauses += [([atom(t, f) + 1], 1.0), ([atom(t, f) + 1], 1.0)]
            origin += [f, 6]
    blocks = [[atom(t, f) for f in range(N_FACES)] for t in range(N_THROWS)]
    net = GroundNetwork.from_clauses(N_THROWS * N_FACES, clauses, blocks=blocks)
    truth = np.zeros(N_THROWS * N_FACES, dtype=np.int8)
    for t in range(N_THROWS):
        truth[atom(t, 0 if t % 2 else 5)] = 1
    return replace(net, clause_origin=origin, truth=truth, origin_text=tuple(map(str, range(7))))


@pytest.mark.parametrize(
    "learner",
    [
        GenerativeLearner(),
        # Exact per throw: the 20 blocks are independent components of 6 worlds.
        DiscriminativeLearner(),
    ],
    ids=["pll", "scg-exact"],
)
def test_faces_one_and_six_get_half_the_mass(learner):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MC-SAT runs to its iteration limit
        learner.fit_networks([die_network()], 7)
    w = learner.weights_
    p = softmax(w[:6] + w[6])
    assert p[0] == pytest.approx(0.5, abs=0.03) and p[5] == pytest.approx(0.5, abs=0.03)
    assert np.all(p[1:5] < 0.03), p


def test_sampled_counts_reach_the_exact_discriminative_optimum():
    # The prior (stddev 2) keeps the exact optimum at 0.47 / 0.014; Gibbs-sampled
    # counts must land there too.
    exact = DiscriminativeLearner().fit_networks([die_network()], 7)
    sampled = DiscriminativeLearner(counts="gibbs", n_samples=200, max_iter=40, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sampled.fit_networks([die_network()], 7)
    p_exact = softmax(exact.weights_[:6] + exact.weights_[6])
    p_sampled = softmax(sampled.weights_[:6] + sampled.weights_[6])
    np.testing.assert_allclose(p_sampled, p_exact, atol=0.03)
