"""The numpy path for small networks against the compiled enumeration (the oracle)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.kernels.enumerate import enumerate_worlds
from mlnlite.inference.small import MAX_WORLDS, is_small, small_map, small_marginals

from .strategies import block_networks, networks


def _oracle(net: GroundNetwork) -> tuple[float, np.ndarray, float, int]:
    free = np.flatnonzero(net.atom_block() < 0).astype(np.int64)
    log_z, probs, best_lw, _, n_valid = enumerate_worlds(
        net.n_atoms, net.clause_ptr.astype(np.int64), net.clause_lits.astype(np.int32),
        net.weights, net.hard, free, net.block_ptr.astype(np.int64),
        net.block_atoms.astype(np.int64),
    )
    return float(log_z), probs, float(best_lw), int(n_valid)


def _check(net: GroundNetwork) -> None:
    log_z, probs, best_lw, n_valid = _oracle(net)
    marg, best = small_marginals(net), small_map(net)
    if n_valid == 0:  # the general path raises, naming a clause: the numpy path declines
        assert marg is None and best is None
        return
    assert marg is not None and best is not None
    np.testing.assert_allclose(marg.probabilities, probs, atol=1e-9)
    assert abs(float(marg.stats["log_z"]) - log_z) <= 1e-9 * max(1.0, abs(log_z))
    assert best.optimal and best.gap == 0.0 and best.lower_bound == best.cost
    assert not len(net.hard_violations(best.state)) and net.blocks_respected(best.state)
    assert abs(net.log_weight(best.state) - best_lw) <= 1e-9 * max(1.0, abs(best_lw))
    assert best.cost == net.cost(best.state)


@settings(max_examples=150, deadline=None)
@given(networks(max_atoms=9, max_clauses=12))
def test_small_path_matches_the_compiled_enumeration(net: GroundNetwork) -> None:
    _check(net)


@settings(max_examples=80, deadline=None)
@given(block_networks(max_atoms=9, max_worlds=MAX_WORLDS))
def test_small_path_matches_the_compiled_enumeration_with_blocks(net: GroundNetwork) -> None:
    _check(net)


def test_networks_without_atoms_or_clauses() -> None:
    _check(GroundNetwork.from_clauses(0, []))
    _check(GroundNetwork.from_clauses(3, []))
    _check(GroundNetwork.from_clauses(4, [], blocks=[[0, 1, 2]]))


def test_a_network_above_the_limit_is_left_to_the_samplers() -> None:
    n = int(np.log2(MAX_WORLDS)) + 1
    net = GroundNetwork.from_clauses(n, [([a + 1], 0.5) for a in range(n)])
    assert not is_small(net) and small_marginals(net) is None and small_map(net) is None


def test_a_network_of_thousands_of_atoms_is_not_small():
    # 2.0 ** 2500 overflows a float: the world count is taken in log2 (a 50-constant
    # transitive model once raised OverflowError from the default MAP).
    from mlnlite.grounding import ground
    from mlnlite.io import parse_mln

    consts = ", ".join(f"C{i}" for i in range(2500))
    mln = parse_mln(f"t = {{{consts}}}\nP(t)\n1 P(x)\n", filename="big.mln")
    from mlnlite.logic import Database

    net = ground(mln, Database(), query=["P"])
    assert net.n_atoms == 2500 and not is_small(net)
    assert small_map(net) is None and small_marginals(net) is None
