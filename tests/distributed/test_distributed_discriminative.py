"""Distributed discriminative learning gives the single-process learner's weights.

Each training database's moments come from a worker; the driver sums them. With
exact enumeration the weights agree to rounding; with sampling every database gets
the seeds and warm-started chain it gets in one process, so they agree too.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.distributed.discriminative import DistributedDiscriminativeLearner
from mlnlite.distributed.workers import WorkerLostError
from mlnlite.learning.learner import DiscriminativeLearner

sys.path.insert(0, str(Path(__file__).parents[1] / "learning"))
from learning_helpers import random_network  # noqa: E402


def _databases(seed: int, n: int = 3, k: int = 3):
    """``n`` different labelled random networks over the same ``k`` first-order clauses."""
    rng = np.random.default_rng(seed)
    nets = [random_network(rng, n_atoms=int(rng.integers(4, 8)), n_clauses=10, n_origins=k,
                           block_sizes=(2,) if i == 1 else (), n_hard=i % 2)[0]
            for i in range(n)]
    return nets, k


def _pair(nets, k, backend="local", workers=None, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # iteration limits: both stop at the same place
        one = DiscriminativeLearner(**kw).fit_networks(nets, k)
        many = DistributedDiscriminativeLearner(backend=backend, workers=workers,
                                                **kw).fit_networks(nets, k)
    return one, many


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10**6), method=st.sampled_from(["cg", "newton", "vp"]))
def test_exact_moments_on_workers_give_the_single_process_weights(seed, method):
    nets, k = _databases(seed)
    one, many = _pair(nets, k, counts="exact", method=method, max_iter=40)
    assert many.exact_counts_ and many.n_parts_ == len(nets)
    np.testing.assert_allclose(many.weights_, one.weights_, atol=1e-9, rtol=0)
    assert many.n_iter_ == one.n_iter_ and many.executor_ is None


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10**6), method=st.sampled_from(["cg", "vp"]),
       limit=st.sampled_from([None, 1e4]))
def test_sampled_moments_follow_the_single_process_seeds(seed, method, limit):
    # A time limit (never reached) makes the oracle sample in pieces, one seed each.
    nets, k = _databases(seed)
    one, many = _pair(nets, k, counts="gibbs", method=method, max_iter=6, n_samples=30,
                      seed=seed % 97, time_limit=limit)
    assert not many.exact_counts_
    np.testing.assert_allclose(many.weights_, one.weights_, atol=1e-9, rtol=0)
    assert not np.allclose(one.weights_, 0.0)


def test_mcsat_moments_follow_the_single_process_seeds():
    nets, k = _databases(11)
    one, many = _pair(nets, k, counts="mcsat", max_iter=4, n_samples=20, seed=5)
    np.testing.assert_allclose(many.weights_, one.weights_, atol=1e-9, rtol=0)


def test_swapped_seeds_would_change_the_weights():
    # The databases differ, so the seed schedule matters: the test above can fail.
    from mlnlite.distributed import discriminative as dd

    nets, k = _databases(3)
    one, _ = _pair(nets, k, counts="gibbs", max_iter=6, n_samples=30, seed=2)
    real = dd.SamplingOracle.draws
    try:
        dd.SamplingOracle.draws = lambda self, i: 7  # every database's seeds shifted
        _, shifted = _pair(nets, k, counts="gibbs", max_iter=6, n_samples=30, seed=2)
    finally:
        dd.SamplingOracle.draws = real
    assert not np.allclose(shifted.weights_, one.weights_)


def test_the_deadline_bounds_sampling_on_the_workers(monkeypatch):
    import time

    import mlnlite.learning.oracles as orc

    clock = {"t": 0.0}
    monkeypatch.setattr(time, "perf_counter", lambda: clock["t"])
    monkeypatch.setattr(time, "time", lambda: 1e9 + clock["t"])  # the wall clock, too
    noise = np.random.default_rng(6)

    def slow_gibbs(wnet, n, start, seed, **kw):
        clock["t"] += 1.0 * n  # one unit of time per sample
        return noise.random((n, wnet.n_atoms)) < 0.5

    monkeypatch.setitem(orc._SAMPLERS, "gibbs", slow_gibbs)
    nets, k = _databases(4, n=2)
    learner = DistributedDiscriminativeLearner(
        backend="local", counts="gibbs", n_samples=100, max_iter=50, time_limit=35.0,
        tol=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        learner.fit_networks(nets, k)
    assert learner.message_ == "time limit of 35 s reached", learner.message_
    # Per database at most the piece in flight (10 units) past the limit, then two samples.
    assert clock["t"] <= 35.0 + 2 * (10.0 + 2.0)


def test_ray_workers_give_the_single_process_weights(local_ray):
    nets, k = _databases(7, n=4)
    one, many = _pair(nets, k, backend="ray", workers=2, counts="exact", max_iter=30)
    np.testing.assert_allclose(many.weights_, one.weights_, atol=1e-9, rtol=0)
    one, many = _pair(nets, k, backend="ray", workers=2, counts="gibbs", max_iter=5,
                      n_samples=30, seed=4)
    np.testing.assert_allclose(many.weights_, one.weights_, atol=1e-9, rtol=0)
    assert many.traffic_.tasks >= 4 * many.n_iter_


def _kill_at(local_ray, monkeypatch, call: int) -> None:
    from mlnlite.distributed import discriminative as dd

    real = dd.DistributedOracle.moments
    seen = {"n": 0}

    def moments(self, w):
        seen["n"] += 1
        if seen["n"] == call:
            local_ray.kill(self.executor.actors[0], no_restart=True)
        return real(self, w)

    monkeypatch.setattr(dd.DistributedOracle, "moments", moments)


def test_a_killed_worker_is_replaced_and_the_weights_unchanged(local_ray, monkeypatch):
    nets, k = _databases(8, n=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        one = DiscriminativeLearner(counts="gibbs", max_iter=5, n_samples=30,
                                    seed=1).fit_networks(nets, k)
    _kill_at(local_ray, monkeypatch, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        many = DistributedDiscriminativeLearner(
            backend="ray", workers=2, counts="gibbs", max_iter=5, n_samples=30,
            seed=1).fit_networks(nets, k)
    np.testing.assert_allclose(many.weights_, one.weights_, atol=1e-9, rtol=0)


def test_a_worker_lost_beyond_its_restarts_stops_the_fit(local_ray, monkeypatch):
    nets, k = _databases(9, n=2)
    _kill_at(local_ray, monkeypatch, 2)
    with pytest.raises(WorkerLostError, match="died and was restarted 0 times"):
        DistributedDiscriminativeLearner(backend="ray", workers=2, counts="exact",
                                         max_iter=20, max_restarts=0).fit_networks(nets, k)


def test_parameters_of_both_constructors_are_estimator_parameters():
    d = DistributedDiscriminativeLearner(backend="local", counts="gibbs", workers=3)
    assert repr(d) == "DistributedDiscriminativeLearner(backend='local', counts='gibbs', workers=3)"
    params = d.get_params()
    assert {"backend", "workers", "address", "max_restarts", "method", "seed"} <= set(params)
    assert DistributedDiscriminativeLearner(**params).get_params() == params
