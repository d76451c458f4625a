"""Exact marginals of every component in one compiled call equal the per-component path.

``exact_marginals`` enumerates all components in one kernel call
(``enumerate_components``); the oracle here is the former path, one
``subnetwork`` and one ``enumerate_worlds`` call per component. The networks
are random, with blocks and hard clauses, and split into many components.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNError
from mlnlite.grounding.components import components
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.marginal.exact import _run, exact_marginals

from .strategies import block_networks, networks


def _per_component(net: GroundNetwork) -> tuple[np.ndarray, float]:
    probs = np.full(net.n_atoms, 0.5)
    log_z = 0.0
    for comp in components(net):
        lz, p, _ = _run(comp, 2**20)
        probs[comp.atoms] = p
        log_z += lz
    return probs, log_z


def _disjoint_union(nets: list[GroundNetwork]) -> GroundNetwork:
    """Return the networks side by side (atoms renumbered), a network of many components."""
    clauses, hard, blocks, off = [], [], [], 0
    for net in nets:
        for c in range(net.n_clauses):
            lits = net.clause_lits[net.clause_ptr[c] : net.clause_ptr[c + 1]]
            clauses.append(([int(np.sign(x)) * (abs(int(x)) + off) for x in lits],
                            float(net.weights[c])))  # fmt: skip
            hard.append(bool(net.hard[c]))
        for b in range(net.n_blocks):
            atoms = net.block_atoms[net.block_ptr[b] : net.block_ptr[b + 1]]
            blocks.append([int(a) + off for a in atoms])
        off += net.n_atoms
    return GroundNetwork.from_clauses(off, clauses, hard=hard, blocks=blocks)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(networks(), block_networks(max_worlds=60)), min_size=1, max_size=6))
def test_batched_exact_equals_one_call_per_component(nets):
    net = _disjoint_union(nets)
    try:
        want, want_lz = _per_component(net)
    except MLNError:  # no valid world: both paths raise the same located error
        with pytest.raises(MLNError):
            exact_marginals(net)
        return
    got = exact_marginals(net)
    np.testing.assert_array_equal(got.probabilities, want)
    assert got.stats["log_z"] == pytest.approx(want_lz, rel=1e-12, abs=1e-12)
    assert got.stats["components"] == len(components(net))


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.one_of(networks(), block_networks(max_worlds=60)), min_size=2, max_size=8),
    st.lists(st.integers(0, 7), min_size=10, max_size=60),
)
def test_work_arrays_reused_across_many_components_of_mixed_sizes(nets, picks):
    # Many components, large and small in turn, each renumbered into the work
    # arrays the one before left: nothing of an earlier component may leak.
    net = _disjoint_union([nets[i % len(nets)] for i in picks])
    try:
        want, _ = _per_component(net)
    except MLNError:
        return
    np.testing.assert_array_equal(exact_marginals(net).probabilities, want)
