"""Windowed inference over a network on disk (mlnlite.inference.disk_windows).

Oracles: the full network's cost (a direct sum over its clauses), brute force
over every state of tiny networks, and exact marginals by enumeration.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.grounding.network import GroundNetwork
from mlnlite.grounding.network_file import open_network, write_network
from mlnlite.inference.disk_windows import (
    plan_windows,
    share_flips,
    window_network,
    windowed_gibbs,
    windowed_walksat,
)

HARD = 1e4


def random_network(rng: np.random.Generator, n_atoms: int, n_clauses: int,
                   groups: int = 1, hard_p: float = 0.0) -> GroundNetwork:
    """Random clauses of 1-3 literals, each inside one of ``groups`` groups of atoms."""
    bounds = np.linspace(0, n_atoms, groups + 1).astype(int)
    ptr, lits, w, hard = [0], [], [], []
    for _ in range(n_clauses):
        g = rng.integers(groups)
        lo, hi = bounds[g], max(bounds[g + 1], bounds[g] + 1)
        k = int(rng.integers(1, 4))
        atoms = rng.choice(np.arange(lo, hi), size=min(k, hi - lo), replace=False)
        sign = rng.choice([-1, 1], size=len(atoms))
        lits.extend((sign * (atoms + 1)).tolist())
        ptr.append(len(lits))
        w.append(float(rng.choice([-1.5, -0.5, 0.25, 1.0, 2.0])))
        hard.append(bool(rng.random() < hard_p))
    n_c = len(w)
    return GroundNetwork(
        atom_predicate=np.zeros(n_atoms, np.int32), atom_args=np.zeros((n_atoms, 1), np.int32),
        is_query=np.ones(n_atoms, bool), clause_ptr=np.asarray(ptr, np.int64),
        clause_lits=np.asarray(lits, np.int32), weights=np.asarray(w),
        hard=np.asarray(hard), clause_origin=np.zeros(n_c, np.int32),
        block_ptr=np.zeros(1, np.int64), block_atoms=np.zeros(0, np.int32),
        predicate_names=("p",), constant_names=tuple(f"c{i}" for i in range(n_atoms)),
        origin_text=("p(x)",),
    )


def cost(net: GroundNetwork, state: np.ndarray) -> float:
    """Cost by a direct sum: broken hard clauses weigh HARD."""
    total = 0.0
    for c in range(net.n_clauses):
        lits = net.clause_lits[net.clause_ptr[c]:net.clause_ptr[c + 1]]
        sat = bool(np.any(state[np.abs(lits) - 1] == (lits > 0)))
        w = float(net.weights[c])
        if net.hard[c]:
            total += 0.0 if sat else HARD
        elif w > 0 and not sat:
            total += w
        elif w < 0 and sat:
            total -= w
    return total


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10**6), st.integers(2, 12), st.integers(1, 25))
def test_window_network_costs_the_full_cost_less_a_constant(seed, n_atoms, n_clauses):
    rng = np.random.default_rng(seed)
    net = random_network(rng, n_atoms, n_clauses, hard_p=0.2)
    atoms = np.sort(rng.choice(n_atoms, size=int(rng.integers(1, n_atoms + 1)), replace=False))
    outside = rng.random(n_atoms) < 0.5
    sub, clauses = window_network(net, atoms, outside)
    assert sub.n_atoms == len(atoms)
    assert np.all(np.diff(clauses) > 0)
    # every kept clause is the original restricted to the window, signs kept
    for j, c in enumerate(clauses):
        orig = net.clause_lits[net.clause_ptr[c]:net.clause_ptr[c + 1]]
        inside = [lit for lit in orig if abs(lit) - 1 in set(atoms.tolist())]
        mapped = [int(np.sign(lit) * (atoms[abs(lit) - 1] + 1))
                  for lit in sub.clause_lits[sub.clause_ptr[j]:sub.clause_ptr[j + 1]]]
        assert mapped == inside
    diffs = set()
    for _ in range(8):
        y = rng.random(len(atoms)) < 0.5
        full = outside.copy()
        full[atoms] = y
        diffs.add(round(cost(net, full) - cost(sub, y), 9))
    assert len(diffs) == 1


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10**6), st.integers(1, 40), st.integers(0, 60), st.integers(1, 30))
def test_windows_partition_the_atoms_and_keep_components_that_fit(seed, n_atoms, n_clauses,
                                                                 cap):
    from mlnlite.grounding.components import component_labels

    rng = np.random.default_rng(seed)
    net = random_network(rng, n_atoms, n_clauses, groups=int(rng.integers(1, 6)))
    win = plan_windows(net, cap)
    assert np.array_equal(np.sort(win.atoms), np.arange(n_atoms))
    for i in range(win.n_windows):
        a = win.window(i)
        assert len(a) > 0 and np.all(np.diff(a) > 0)
        assert np.all(win.window_of[a] == i)
    n_comp, lab = component_labels(net)
    deg = np.bincount(np.abs(net.clause_lits) - 1, minlength=n_atoms)
    for k in range(n_comp):
        members = np.flatnonzero(lab == k)
        if deg[members].sum() <= cap:  # a component that fits is never cut
            assert len(set(win.window_of[members].tolist())) == 1
    for i in range(win.n_windows):  # a window over the cap is one atom's or one component's
        a = win.window(i)
        a = a[deg[a] > 0]  # (atoms in no clause cost nothing and join any window)
        if deg[a].sum() > cap:
            assert len(a) == 1 or len(set(lab[a].tolist())) == 1


def test_share_flips_sums_and_follows_the_counts():
    got = share_flips(10, np.array([0, 1, 3, 0]))
    assert got.sum() == 10 and got[0] == 0 and got[3] == 0 and got[2] > got[1]
    assert share_flips(5, np.zeros(3)).sum() == 0


def brute_force_best(net: GroundNetwork) -> float:
    return min(cost(net, np.array(s, bool))
               for s in itertools.product([False, True], repeat=net.n_atoms))


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10**6))
def test_windowed_walk_over_components_reaches_the_brute_force_optimum(seed):
    rng = np.random.default_rng(seed)
    n_atoms = int(rng.integers(4, 11))
    net = random_network(rng, n_atoms, int(rng.integers(3, 20)), groups=3, hard_p=0.1)
    # windows of at most a few occurrences: several windows, each a union of components
    from mlnlite.grounding.components import component_labels

    n_comp, lab = component_labels(net)
    deg = np.bincount(np.abs(net.clause_lits) - 1, minlength=n_atoms)
    cap = int(max(np.bincount(lab, weights=deg, minlength=n_comp).max(), 1))
    out = windowed_walksat(net, max_flips=4000, rounds=4, seed=seed, window_occurrences=cap,
                           hard_weight=HARD)
    assert out.windows >= 1
    assert cost(net, out.state) == pytest.approx(brute_force_best(net))


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10**6))
def test_windowed_walk_across_cut_components_never_worsens(seed):
    rng = np.random.default_rng(seed)
    net = random_network(rng, 12, 30, groups=1)
    start = rng.random(12) < 0.5
    out = windowed_walksat(net, max_flips=300, rounds=3, seed=seed, window_occurrences=6,
                           init=start, hard_weight=HARD)
    assert out.windows > 1
    assert cost(net, out.state) <= cost(net, start) + 1e-9
    assert out.cost == pytest.approx(cost(net, out.state))


def test_windowed_walk_over_the_disk_network_equals_the_in_memory_one(tmp_path):
    rng = np.random.default_rng(3)
    net = random_network(rng, 200, 400, groups=20, hard_p=0.05)
    disk = open_network(write_network(net, tmp_path / "n.mlnnet"))
    a = windowed_walksat(net, max_flips=5000, rounds=2, seed=7, window_occurrences=100)
    b = windowed_walksat(disk, max_flips=5000, rounds=2, seed=7, window_occurrences=100)
    assert a.windows > 1 and a.flips == b.flips
    assert np.array_equal(a.state, b.state) and a.cost == b.cost


def exact_marginals(net: GroundNetwork) -> np.ndarray:
    states = np.array(list(itertools.product([False, True], repeat=net.n_atoms)))
    logp = np.array([-cost(net, s) for s in states])
    p = np.exp(logp - logp.max())
    p /= p.sum()
    return p @ states


@pytest.mark.parametrize("cap", [3, 1000])
def test_windowed_gibbs_marginals_match_exact_enumeration(cap):
    rng = np.random.default_rng(11)
    net = random_network(rng, 6, 10, groups=2)
    out = windowed_gibbs(net, sweeps=4000, seed=2, window_occurrences=cap)
    assert out.sweeps == 4000 and (out.windows > 1) == (cap == 3)
    assert np.max(np.abs(out.marginals - exact_marginals(net))) < 0.03


def test_windowed_gibbs_over_disk_equals_in_memory(tmp_path):
    rng = np.random.default_rng(5)
    net = random_network(rng, 60, 120, groups=6)
    disk = open_network(write_network(net, tmp_path / "n.mlnnet"))
    a = windowed_gibbs(net, sweeps=5, seed=1, window_occurrences=40)
    b = windowed_gibbs(disk, sweeps=5, seed=1, window_occurrences=40)
    assert a.windows > 1
    assert np.array_equal(a.state, b.state) and np.array_equal(a.marginals, b.marginals)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(0, 10**6), max_size=60), st.booleans())
def test_distinct_ids_equal_numpy_unique(ids, narrow):
    from mlnlite.inference.disk_windows import _distinct

    a = np.asarray([i % 50 for i in ids] if narrow else ids, dtype=np.int64)
    assert np.array_equal(_distinct(a), np.unique(a))


def test_windowed_walk_passes_a_solved_windows_flips_on():
    # window 0 (atoms 0, 1) reaches cost 0 at once; window 1 (a frustrated pair) never does
    net = GroundNetwork(
        atom_predicate=np.zeros(4, np.int32), atom_args=np.zeros((4, 1), np.int32),
        is_query=np.ones(4, bool), clause_ptr=np.array([0, 1, 2, 3, 4], np.int64),
        clause_lits=np.array([1, 2, 3, -3], np.int32), weights=np.array([1.0, 1.0, 1.0, 1.0]),
        hard=np.zeros(4, bool), clause_origin=np.zeros(4, np.int32),
        block_ptr=np.zeros(1, np.int64), block_atoms=np.zeros(0, np.int32),
        predicate_names=("p",), constant_names=("a", "b", "c", "d"), origin_text=("p(x)",),
    )
    out = windowed_walksat(net, max_flips=1000, seed=1, window_occurrences=2)
    assert out.windows >= 2
    # shares 667 / 333 by costly clauses (2 / 1); window 0 needs 2 of its flips, the
    # rest go to window 1 (without the carry: 2 + 333 flips)
    assert out.flips == 1000
    assert out.cost == pytest.approx(1.0)
