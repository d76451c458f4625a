"""MaxWalkSAT's LP lower bound answers to the memory budget, as the exact phase does."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.grounding.memory import process_rss
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference import map_state
from mlnlite.inference.budget import Budget
from mlnlite.inference.map.mip import clique_lp_bound, mip_memory_estimate
from mlnlite.inference.options import WalksatOptions


def _frustrated(n: int, seed: int) -> GroundNetwork:
    """A chain of atoms each pulled both ways: no state costs 0, so a bound is wanted."""
    rng = np.random.default_rng(seed)
    clauses = []
    for a in range(1, n + 1):
        clauses.append(([a], float(rng.uniform(0.5, 2.0))))
        clauses.append(([-a], float(rng.uniform(0.5, 2.0))))
        if a < n:
            clauses.append(([-a, a + 1], float(rng.uniform(0.5, 2.0))))
    return GroundNetwork.from_clauses(n, clauses)


def _walk(net: GroundNetwork, max_memory: float | None):
    budget = Budget(None)
    budget.max_memory = max_memory
    return map_state(net, "walksat", options=WalksatOptions(max_flips=2_000, tries=1),
                     budget=budget, seed=0)


@settings(max_examples=15, deadline=None)
@given(n=st.integers(2, 8), seed=st.integers(0, 10_000))
def test_room_for_the_relaxation_gives_its_bound(n: int, seed: int) -> None:
    net = _frustrated(n, seed)
    res = _walk(net, None)
    assert "lp_skipped" not in res.stats
    assert res.stats["lp_bound"] == pytest.approx(clique_lp_bound(net))
    assert 0.0 < res.lower_bound <= res.cost + 1e-9


@settings(max_examples=15, deadline=None)
@given(n=st.integers(2, 8), seed=st.integers(0, 10_000))
def test_no_room_skips_the_relaxation_and_says_why(n: int, seed: int) -> None:
    net = _frustrated(n, seed)
    # A budget the process already fills: the relaxation's estimate cannot fit.
    res = _walk(net, process_rss() + 0.5 * mip_memory_estimate(net))
    assert "lp_bound" not in res.stats
    assert res.lower_bound == 0.0 and not res.optimal
    reason = res.stats["lp_skipped"]
    assert "LP relaxation" in reason and "--max-memory" in reason
    assert res.cost == pytest.approx(net.cost(res.state))
