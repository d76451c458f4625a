"""Partitioning and partitioned MAP against brute force and exact enumeration."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.distributed.map import partitioned_map
from mlnlite.distributed.partition import partition_network
from mlnlite.distributed.parts import build_parts, condition
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.small import small_map
from tests.inference.strategies import networks

pytest.importorskip("pymetis", reason="splitting components needs pymetis (mlnlite[ray])")


def _worlds(n: int) -> np.ndarray:
    return np.array(list(itertools.product([False, True], repeat=n)), dtype=bool).reshape(-1, n)


@settings(max_examples=40, deadline=None)
@given(networks(max_atoms=10, max_clauses=14), st.integers(1, 5), st.integers(1, 4))
def test_partition_covers_keeps_blocks_and_counts_the_cut(net: GroundNetwork, size: int,
                                                          min_parts: int) -> None:
    sizes = np.diff(net.block_ptr)
    size = max(size, int(sizes.max()) if len(sizes) else 1)
    p = partition_network(net, size, min_parts=min_parts)
    assert len(p.part_of) == net.n_atoms and p.part_of.min() >= 0
    if p.split_components == 0:  # packing whole components never overfills a part
        assert int(p.part_atoms.max()) <= size
    assert p.part_atoms.sum() == net.n_atoms
    # Components within the bound are never split; a split one's parts respect the bound.
    for b in range(net.n_blocks):
        assert len(set(p.part_of[net.block(b)].tolist())) == 1
    # Brute force: cut clauses, boundary atoms, and a proper colouring.
    cut_total = 0
    cut = np.zeros(p.n_parts, int)
    boundary: list[set[int]] = [set() for _ in range(p.n_parts)]
    for c in range(net.n_clauses):
        atoms = np.abs(net.clause(c)) - 1
        ps = set(p.part_of[atoms].tolist())
        if len(ps) > 1:
            cut_total += 1
            for q in ps:
                cut[q] += 1
                boundary[q].update(int(a) for a in atoms if p.part_of[a] != q)
            for a, b in itertools.combinations(ps, 2):
                assert p.colour[a] != p.colour[b]
    assert p.n_cut_clauses == cut_total
    np.testing.assert_array_equal(p.cut_clauses, cut)
    np.testing.assert_array_equal(p.boundary_atoms, [len(s) for s in boundary])


@settings(max_examples=40, deadline=None)
@given(networks(max_atoms=9, max_clauses=14), st.integers(1, 4), st.integers(0, 2**31))
def test_conditioning_keeps_the_cost_up_to_a_constant(net: GroundNetwork, size: int,
                                                      seed: int) -> None:
    sizes = np.diff(net.block_ptr)
    size = max(size, int(sizes.max()) if len(sizes) else 1)
    p = partition_network(net, size, min_parts=2)
    rng = np.random.default_rng(seed)
    state = rng.random(net.n_atoms) < 0.5
    for part in build_parts(net, p):
        sub, const, const_hard = condition(part, state[part.boundary])
        # The clauses of the part, scored directly on the whole state.
        touching = [c for c in range(net.n_clauses)
                    if (p.part_of[np.abs(net.clause(c)) - 1] == part.part).any()]
        sat = net.satisfied(state)
        w = net.weights
        direct = sum(abs(w[c]) for c in touching if not net.hard[c]
                     and ((w[c] > 0 and not sat[c]) or (w[c] < 0 and sat[c])))
        hard_direct = sum(1 for c in touching if net.hard[c] and not sat[c])
        inner = state[part.atoms]
        assert abs(sub.cost(inner) + const - direct) < 1e-9
        assert len(sub.hard_violations(inner)) + const_hard == hard_direct


def _part_optimal(net: GroundNetwork, state: np.ndarray, partition) -> bool:
    """Whether no part can lower (broken hard, cost) by changing only its own atoms."""
    for part in build_parts(net, partition):
        sub, _, _ = condition(part, state[part.boundary])
        now = (len(sub.hard_violations(state[part.atoms])), sub.cost(state[part.atoms]))
        for world in _worlds(part.n_inner):
            if not sub.blocks_respected(world):
                continue
            alt = (len(sub.hard_violations(world)), sub.cost(world))
            if alt[0] < now[0] or (alt[0] == now[0] and alt[1] < now[1] - 1e-9):
                return False
    return True


@settings(max_examples=30, deadline=None)
@given(networks(max_atoms=9, max_clauses=14), st.integers(1, 4))
def test_partitioned_map_is_rescored_partwise_optimal_and_never_claims_optimality(
        net: GroundNetwork, size: int) -> None:
    sizes = np.diff(net.block_ptr)
    size = max(size, int(sizes.max()) if len(sizes) else 1)
    p = partition_network(net, size, min_parts=2)
    res = partitioned_map(net, backend="local", partition=p, max_rounds=200)
    assert res.cost == net.cost(res.state)
    assert res.stats["hard_violations"] == len(net.hard_violations(res.state))
    assert net.blocks_respected(res.state)
    assert not res.optimal and res.lower_bound == 0.0 and res.stats["optimality"] == "not proved"
    assert res.stats["converged"]
    # Costs over rounds never rise; the end is a state no part improves alone.
    hist = res.stats["cost_per_round"]
    assert _part_optimal(net, res.state, p)
    exact = small_map(net)
    if exact is not None and res.stats["hard_violations"] == 0:
        assert res.cost >= exact.cost - 1e-9
    if not net.n_hard:
        assert all(b <= a + 1e-9 for a, b in itertools.pairwise(hist))


@st.composite
def planted_networks(draw: st.DrawFn) -> tuple[GroundNetwork, float]:
    """Networks whose optimum is known: a planted state satisfies every clause.

    Each atom's unit clause toward its planted value outweighs the other clauses
    on it, so any part's best answer is the planted values whatever its boundary:
    the optimum (cost 0) is reachable part by part.
    """
    n = draw(st.integers(2, 11))
    planted = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    clauses = []
    load = np.zeros(n)
    for _ in range(draw(st.integers(1, 3 * n))):
        k = draw(st.integers(2, min(3, n)))
        atoms = draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k, unique=True))
        signs = [draw(st.booleans()) for _ in atoms]
        # Make one literal agree with the planted state so the clause is satisfied there.
        signs[0] = planted[atoms[0]]
        w = draw(st.floats(0.1, 2.0).map(lambda x: round(x, 2)))
        clauses.append(([(a + 1) * (1 if s else -1) for a, s in zip(atoms, signs, strict=True)],
                        w))
        load[atoms] += w
    for a in range(n):
        clauses.append(([(a + 1) * (1 if planted[a] else -1)], float(load[a]) + 1.0))
    return GroundNetwork.from_clauses(n, clauses), 0.0


@settings(max_examples=25, deadline=None)
@given(planted_networks(), st.integers(1, 4), st.integers(0, 3))
def test_partitioned_map_reaches_a_known_optimum(case: tuple[GroundNetwork, float], size: int,
                                                 seed: int) -> None:
    net, optimum = case
    exact = small_map(net)
    assert exact is not None and abs(exact.cost - optimum) < 1e-9
    # Exact parts and MaxWalkSAT parts both reach it.
    for exact_parts in (True, False):
        res = partitioned_map(net, backend="local", max_part_atoms=size, seed=seed,
                              exact_parts=exact_parts)
        assert abs(res.cost - exact.cost) < 1e-9
        assert not res.optimal


def test_a_single_part_is_the_whole_network() -> None:
    net = GroundNetwork.from_clauses(4, [([1, 2], 1.0), ([-1, 3], 2.0), ([-3], 0.5),
                                         ([2, -4], -1.5), ([4], 0.7)])
    res = partitioned_map(net, backend="local", max_part_atoms=10)
    exact = small_map(net)
    assert res.stats["parts"] == 1 and abs(res.cost - exact.cost) < 1e-9


def test_a_stop_request_returns_the_best_state_so_far_marked_partial() -> None:
    from mlnlite.inference.budget import Budget

    rng = np.random.default_rng(3)
    clauses = [([int(a) + 1, -(int(a) + 2)], float(rng.uniform(0.5, 1))) for a in range(29)]
    clauses += [([int(a) + 1], float(rng.uniform(-1, 1))) for a in range(30)]
    net = GroundNetwork.from_clauses(30, clauses)
    budget = Budget(None)
    seen = []

    def stop_after_first(rep) -> None:  # as Ctrl-C does (Budget.catch_sigint)
        seen.append(rep.cost)
        budget.stop()

    res = partitioned_map(net, backend="local", max_part_atoms=5, budget=budget,
                          progress=stop_after_first, exact_parts=False)
    assert res.stats["partial"] and res.stats["interrupted"] and not res.stats["converged"]
    assert res.cost == net.cost(res.state) == seen[-1]


def _swap_across_a_cut() -> tuple[GroundNetwork, np.ndarray]:
    """A network with a boundary local optimum that is known by construction.

    Atoms a=1, b=2 must swap together: exactly one of them true (weight 10 each
    way), b preferred (weight 1). From a true, b false (cost 1) flipping either
    alone costs 10 or 11, both together cost 0 (the optimum). c=3 and d=4 are
    tied to a and b by three clauses each (satisfied with c, d true), so METIS
    cuts the two a-b clauses rather than the six others: a and b land in
    different parts, and no part alone can make the swap.
    """
    clauses = [([-1, -2], 10.0), ([1, 2], 10.0), ([2], 1.0),
               ([3, 1], 1.0), ([3, -1], 1.0), ([3], 1.0),
               ([4, 2], 1.0), ([4, -2], 1.0), ([4], 1.0)]
    return GroundNetwork.from_clauses(4, clauses), np.array([True, False, True, True])


@pytest.mark.parametrize("exact_parts", [True, False])
def test_a_move_across_the_cut_is_made_by_the_second_partition(exact_parts: bool) -> None:
    net, init = _swap_across_a_cut()
    assert net.cost(init) == 1.0 and small_map(net).cost == 0.0
    p = partition_network(net, 2, min_parts=2)
    assert p.part_of[0] != p.part_of[1]  # the swap crosses the cut
    assert _part_optimal(net, init, p)  # the start is a boundary local optimum
    # One partition (the old rule: stop after a round without improvement) stays there.
    old = partitioned_map(net, backend="local", partition=p, init=init, alternate=False,
                          exact_parts=exact_parts)
    assert old.cost == 1.0 and old.stats["phases"] == 1
    # Alternating with a partition that avoids the first one's cut finds the optimum.
    res = partitioned_map(net, backend="local", partition=p, init=init,
                          exact_parts=exact_parts)
    assert res.cost == 0.0 and res.stats["partitions"] == 2 and res.stats["phases"] >= 2
    assert res.stats["converged"] and not res.optimal
    assert res.stats["optimality"] == "not proved"


def test_alternating_phases_are_the_same_for_a_seed() -> None:
    rng = np.random.default_rng(5)
    clauses = [([int(a) + 1, -(int(b) + 1)], float(rng.uniform(-1, 2)))
               for a, b in rng.integers(0, 40, (120, 2)) if a != b]
    clauses += [([a + 1], float(rng.uniform(-1, 1))) for a in range(40)]
    net = GroundNetwork.from_clauses(40, clauses)
    runs = [partitioned_map(net, backend="local", max_part_atoms=10, seed=2,
                            exact_parts=False, max_flips=200) for _ in range(2)]
    assert runs[0].stats["partitions"] == 2
    assert np.array_equal(runs[0].state, runs[1].state)
    assert runs[0].stats["cost_per_round"] == runs[1].stats["cost_per_round"]
