"""Partitioned Gibbs marginals against exact enumeration on random networks cut into parts.

Tolerance: the estimate pools ``chains x rounds x sweeps`` Rao-Blackwellised
draws; counting conservatively one effectively independent draw per chain and
round (the boundary is fixed between exchanges), the standard error of a
probability is at most ``0.5 / sqrt(chains * rounds)``; we allow five of them.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.distributed.gibbs import partitioned_gibbs
from mlnlite.distributed.partition import partition_network
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.small import small_marginals
from tests.inference.strategies import block_networks, networks

pytest.importorskip("pymetis", reason="splitting components needs pymetis (mlnlite[ray])")


def _tolerance(chains: int, rounds: int) -> float:
    return 5 * 0.5 / np.sqrt(chains * rounds)


def _check(net: GroundNetwork, size: int, rounds: int, seed: int) -> None:
    exact = small_marginals(net)
    assert exact is not None
    sizes = np.diff(net.block_ptr)
    size = max(size, int(sizes.max()) if len(sizes) else 1)
    p = partition_network(net, size, min_parts=2)
    m = partitioned_gibbs(net, backend="local", partition=p, chains=4, min_rounds=rounds,
                          max_rounds=rounds, r_hat_target=0.0, seed=seed, burn_in_rounds=5)
    assert m.stats["samples"] == rounds * 10 and not m.stats["partial"]
    err = np.abs(m.probabilities - exact.probabilities).max()
    assert err <= _tolerance(4, rounds), (err, p.summary())


@settings(max_examples=7, deadline=None)
@given(networks(max_atoms=8, max_clauses=12, hard=False), st.integers(1, 4), st.integers(0, 99))
def test_marginals_match_enumeration(net: GroundNetwork, size: int, seed: int) -> None:
    _check(net, size, 400, seed)


@settings(max_examples=6, deadline=None)
@given(block_networks(max_atoms=8, hard=False), st.integers(2, 4), st.integers(0, 99))
def test_marginals_match_enumeration_with_blocks(net: GroundNetwork, size: int,
                                                 seed: int) -> None:
    _check(net, size, 400, seed)


def test_a_long_run_is_close() -> None:
    rng = np.random.default_rng(7)
    clauses = []
    for _ in range(16):
        atoms = rng.choice(9, int(rng.integers(1, 4)), replace=False)
        clauses.append(([int((a + 1) * rng.choice([-1, 1])) for a in atoms],
                        float(rng.uniform(-1.5, 1.5))))
    net = GroundNetwork.from_clauses(9, clauses, blocks=[[0, 1, 2]])
    _check(net, 3, 1000, 1)


def test_r_hat_stops_sampling_and_a_time_limit_marks_partial() -> None:
    from mlnlite.inference.budget import Budget

    net = GroundNetwork.from_clauses(6, [([1, -2], 1.0), ([2, -3], 1.0), ([3, 4], 0.5),
                                         ([-4, 5], 0.8), ([5, 6], -0.4)])
    m = partitioned_gibbs(net, backend="local", max_part_atoms=2, r_hat_target=1.05,
                          min_rounds=20, max_rounds=5000)
    assert m.stats["converged"] and m.stats["r_hat_max"] <= 1.05
    b = Budget(0.0)
    m = partitioned_gibbs(net, backend="local", max_part_atoms=2, budget=b)
    assert m.stats["partial"] and m.stats["samples"] == 0


@pytest.mark.parametrize("cliques", [True, False])
def test_partitioned_mcsat_matches_enumeration(cliques: bool) -> None:
    # Tolerance as above with 2 chains and 250 rounds (MC-SAT per part is slower).
    net = GroundNetwork.from_clauses(6, [([1, -2], 1.2), ([2, 3], -0.8), ([-3, 4], 1.5),
                                         ([4, -5, 6], 0.7), ([5], -0.6), ([-1, 6], 0.9),
                                         ([2, -4], 0.0)], hard=[False] * 6 + [True])
    exact = small_marginals(net)
    m = partitioned_gibbs(net, backend="local", sampler="mcsat", max_part_atoms=3, chains=2,
                          min_rounds=250, max_rounds=250, r_hat_target=0.0, seed=5,
                          cliques=cliques)
    assert m.stats["sampler"] == "partitioned-mcsat (local)" and m.stats["parts"] == 2
    assert np.abs(m.probabilities - exact.probabilities).max() <= _tolerance(2, 250)
