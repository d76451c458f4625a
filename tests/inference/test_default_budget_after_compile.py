"""A default MAP budget starts after the kernels are compiled, so compiling never eats it.

On a fresh install the first MAP compiled MaxWalkSAT for longer than a small
network's default budget (10 s), the exact phase never started and the answer came
back unproved (seen in CI: ``test_ground_prints_statistics_and_exports_wcnf``).
"""

from __future__ import annotations

import time

import mlnlite.inference.map as map_front
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.map import map_state


def _conflict() -> GroundNetwork:
    # a0 wanted by 1.0 and unwanted by 2.0: cost 1 at best, which MaxWalkSAT cannot
    # prove, so only the exact phase makes the answer optimal.
    return GroundNetwork.from_clauses(2, [([1], 1.0), ([-1], 2.0), ([1, 2], 0.5)])


def test_the_default_budget_starts_after_compiling(monkeypatch):
    called = []

    def slow_compile() -> None:  # longer than the whole default budget below
        called.append(1)
        time.sleep(2.0)

    monkeypatch.setattr(map_front, "compile_map_kernels", slow_compile)
    monkeypatch.setattr(map_front, "default_time_budget", lambda network: 1.5)
    res = map_state(_conflict(), solver="rc2")
    assert called
    assert res.optimal and res.cost == 1.0


def test_a_given_time_limit_still_counts_everything(monkeypatch):
    called = []
    monkeypatch.setattr(map_front, "compile_map_kernels", lambda: called.append(1))
    res = map_state(_conflict(), solver="rc2", time_limit=30.0)
    assert not called  # the user's limit is wall time from the call on
    assert res.optimal and res.cost == 1.0
