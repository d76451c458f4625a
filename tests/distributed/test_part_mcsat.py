"""A part's MC-SAT kernel is built once; refreshing its boundary gives the rebuilt kernel's samples.

The reference (:func:`_rebuilt`) is what partitioned MC-SAT did per chain and call
before session 8: condition the part's clauses on the boundary and build an MC-SAT
kernel on the result. Without clique factors the kept kernel must take the same
steps for a seed, bit for bit, whatever the boundary; with them (the default) the
chain differs, so it is checked against exact enumeration instead.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.distributed.gibbs import chain_start, chain_step, partitioned_gibbs
from mlnlite.distributed.part_mcsat import PartMcsat, part_mcsat
from mlnlite.distributed.partition import partition_network
from mlnlite.distributed.parts import PartNetwork, build_parts, condition, export_atoms
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.kernels.engine import seed as seed_kernels
from mlnlite.inference.marginal.mcsat import McsatKernel
from mlnlite.inference.options import McsatOptions
from mlnlite.inference.small import small_marginals
from tests.inference.strategies import networks

pytest.importorskip("pymetis", reason="splitting components needs pymetis (mlnlite[ray])")


def _rebuilt(part: PartNetwork, bvals: np.ndarray, state: np.ndarray, steps: int,
             seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Session 7's step: condition on the boundary, build a kernel, take ``steps`` steps."""
    seed_kernels(seed)
    net, _, _ = condition(part, bvals)
    kernel = McsatKernel(net, McsatOptions(cliques=False))
    counts = np.zeros(part.n_inner)
    chain = kernel.chain(state)
    kernel.advance(chain, steps, counts)
    return chain[0][0].copy(), counts


def _block_respecting(part: PartNetwork, rng: np.random.Generator) -> np.ndarray:
    state = rng.random(part.n_inner) < 0.5
    for b in range(len(part.block_ptr) - 1):
        members = part.block_atoms[part.block_ptr[b]:part.block_ptr[b + 1]]
        state[members] = False
        state[rng.choice(members)] = True
    return state


@settings(max_examples=40, deadline=None)
@given(networks(max_atoms=10, max_clauses=18), st.integers(1, 4), st.integers(0, 10**6))
def test_a_refreshed_boundary_gives_the_rebuilt_kernels_samples(net: GroundNetwork, size: int,
                                                                seed: int) -> None:
    sizes = np.diff(net.block_ptr)
    size = max(size, int(sizes.max()) if len(sizes) else 1)
    parts = build_parts(net, partition_network(net, size, min_parts=2))
    rng = np.random.default_rng(seed)
    for part in parts:
        kept = PartMcsat(part, cliques=False)
        state = _block_respecting(part, rng)
        for r in range(4):  # a new boundary every round, the same kernel
            bvals = rng.random(len(part.boundary)) < 0.5
            want, want_counts = _rebuilt(part, bvals, state, 3, seed + r)
            seed_kernels(seed + r)
            counts = np.zeros(part.n_inner)
            got = kept.advance(state, bvals, 3, counts)
            np.testing.assert_array_equal(got, want)
            np.testing.assert_array_equal(counts, want_counts)
            state = want


def _chain_of_three() -> GroundNetwork:
    rng = np.random.default_rng(3)
    clauses = []
    for a in range(1, 12):
        clauses += [([a, -(a + 1)], float(rng.uniform(0.3, 1.2))), ([-a], 0.4)]
    return GroundNetwork.from_clauses(12, clauses)


def test_the_kernel_is_built_once_per_part_not_per_round(monkeypatch) -> None:
    builds: list[int] = []
    build = PartMcsat.__init__

    def counting(self: PartMcsat, part: PartNetwork, cliques: bool = True) -> None:
        builds.append(part.part)
        build(self, part, cliques)

    monkeypatch.setattr(PartMcsat, "__init__", counting)
    net = _chain_of_three()
    m = partitioned_gibbs(net, backend="local", sampler="mcsat", max_part_atoms=4, chains=2,
                          min_rounds=6, max_rounds=6, burn_in_rounds=2, r_hat_target=0.0)
    assert m.stats["rounds"] == 8 and m.stats["parts"] >= 3
    assert sorted(builds) == list(range(m.stats["parts"]))
    # On the worker: the slot's start builds it, the rounds use that one object.
    builds.clear()
    parts = build_parts(net, partition_network(net, 4, min_parts=3))
    part, slot = parts[1], {}
    export = export_atoms(parts, net.n_atoms)[1]
    chain_start(part, slot, np.zeros((2, part.n_inner), bool), export, "mcsat")
    kept = part_mcsat(part)
    kernel = kept.kernel
    for r in range(3):
        chain_step(part, slot, np.ones((2, len(part.boundary)), bool) if r % 2 else
                   np.zeros((2, len(part.boundary)), bool), r, 5, r, 1000.0, True, "mcsat")
        assert part_mcsat(part) is kept and kept.kernel is kernel
    assert builds == [1]


def _at_most_one(seed: int) -> GroundNetwork:
    """Eight atoms: a soft at-most-one clique over five (advisors), units, a few links."""
    rng = np.random.default_rng(seed)
    w = float(rng.uniform(0.8, 2.0))
    clique = [0, 2, 3, 5, 6]
    clauses = [([-(a + 1), -(b + 1)], w) for i, a in enumerate(clique) for b in clique[i + 1:]]
    clauses += [([a + 1], float(rng.uniform(-0.5, 1.5))) for a in range(8)]
    for _ in range(4):
        a, b = rng.choice(8, 2, replace=False)
        clauses.append(([int(a) + 1, -(int(b) + 1)], float(rng.uniform(-1.0, 1.0))))
    return GroundNetwork.from_clauses(8, clauses)


@pytest.mark.parametrize("seed", [1, 2])
def test_cliques_inside_parts_keep_the_exact_marginals(seed: int) -> None:
    """The clique is cut; each part's share of it is a clique factor, the pairs across stay."""
    net = _at_most_one(seed)
    exact = small_marginals(net)
    partition = partition_network(net, 4, min_parts=2, seed=seed)
    parts = build_parts(net, partition)
    assert any(PartMcsat(p).kernel.cliques.n_cliques for p in parts)
    assert partition.n_cut_clauses > 0
    rounds, chains = 300, 2
    m = partitioned_gibbs(net, backend="local", sampler="mcsat", partition=partition,
                          chains=chains, min_rounds=rounds, max_rounds=rounds,
                          r_hat_target=0.0, seed=seed)
    assert m.stats["cliques"]
    # As in test_partitioned_gibbs: five standard errors of one draw per chain and round.
    tol = 5 * 0.5 / np.sqrt(chains * rounds)
    assert np.abs(m.probabilities - exact.probabilities).max() <= tol
