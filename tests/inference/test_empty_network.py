"""Networks with no atoms and/or no clauses (every query atom fixed by evidence)."""

from __future__ import annotations

import numpy as np
import pytest

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference import map_state, marginals
from mlnlite.inference.map import SOLVERS
from mlnlite.inference.marginal import SAMPLERS

EMPTY = {
    "no atoms": (GroundNetwork.from_clauses(0, []), []),
    "no clauses": (GroundNetwork.from_clauses(3, []), [0.5, 0.5, 0.5]),
    "only a tautology": (GroundNetwork.from_clauses(1, [([1, -1], 1.0)]), [0.5]),
    "blocks, no clauses": (
        GroundNetwork.from_clauses(4, [], blocks=[[0, 1, 2]]),
        [1 / 3, 1 / 3, 1 / 3, 0.5],
    ),
    "one-atom blocks": (GroundNetwork.from_clauses(2, [], blocks=[[0], [1]]), [1.0, 1.0]),
}


@pytest.mark.parametrize("chains", [1, 2])
@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("case", list(EMPTY))
def test_samplers_accept_empty_networks(case: str, sampler: str, chains: int) -> None:
    net, want = EMPTY[case]
    res = marginals(net, sampler=sampler, n_samples=400, burn_in=5, chains=chains, seed=1)
    assert res.probabilities.shape == (net.n_atoms,)
    assert np.allclose(res.probabilities, want, atol=0.12), res.probabilities
    if sampler != "exact":
        assert res.stats["samples"] == 400


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("case", list(EMPTY))
def test_map_solvers_accept_empty_networks(case: str, solver: str) -> None:
    net, _ = EMPTY[case]
    res = map_state(net, solver=solver, time_limit=10.0)
    assert res.state.shape == (net.n_atoms,)
    assert res.cost == 0.0 and res.optimal and res.gap == 0.0
    assert net.blocks_respected(res.state)
