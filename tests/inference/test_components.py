from __future__ import annotations

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference import components, map_state
from mlnlite.inference.map.cpi import NetworkClauseSource, rows_of, solve_cpi


def test_components_partition_atoms_and_clauses() -> None:
    net = GroundNetwork.from_clauses(
        7, [([1, 2], 1.0), ([3], -1.0), ([2, -4], 0.5), ([6], 1.0)], blocks=[[4, 5]]
    )
    comps = components(net)
    groups = [list(c.atoms) for c in comps]
    assert groups == [[0, 1, 3], [2], [4, 5], [6]]
    assert sorted(int(c) for comp in comps for c in comp.clauses) == [0, 1, 2, 3]
    first = comps[0].network
    assert first.clause_text(0) == "a0 v a1" and first.clause_text(1) == "a1 v !a3"
    assert comps[2].network.n_blocks == 1
    merged = components(net, min_atoms=10)
    assert len(merged) == 1 and len(merged[0].atoms) == 7


class CountingSource(NetworkClauseSource):
    """Counts what cutting-plane inference asks for."""

    def __init__(self, network: GroundNetwork) -> None:
        super().__init__(network)
        self.calls = 0

    def violated(self, state: np.ndarray):  # type: ignore[no-untyped-def]
        self.calls += 1
        return super().violated(state)


def test_cpi_grounds_only_what_it_needs() -> None:
    # 200 clauses "!x_i v x_{i+1}" hold in all-false; the unit on x_n breaks none.
    n = 200
    clauses = [([-(i + 1), i + 2], 1.0) for i in range(n - 1)] + [([n], 0.5)]
    net = GroundNetwork.from_clauses(n, clauses)
    src = CountingSource(net)
    out = solve_cpi(src)
    assert out.optimal and src.calls >= 2
    assert out.active_clauses < net.n_clauses
    exact = map_state(net, solver="rc2")
    assert net.cost(out.state) == exact.cost
    rows = rows_of(net, np.array([3, 5]))
    assert list(rows.keys) == [3, 5] and len(rows.lits) == 4
