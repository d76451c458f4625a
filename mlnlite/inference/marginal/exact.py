"""Exact marginals and MAP by enumerating the worlds of each connected component.

The oracle of the test suite. A component with more than ``max_worlds`` worlds
(free atoms count 2, a block counts its size) is refused.
"""

from __future__ import annotations

import time

import numpy as np

from mlnlite.errors import MLNError
from mlnlite.grounding.components import Component, component_labels, components
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.kernels.enumerate import enumerate_components, enumerate_worlds
from mlnlite.inference.results import Marginals
from mlnlite.inference.sat import hard_model

DEFAULT_MAX_WORLDS = 2**20


def _log2_worlds(net: GroundNetwork) -> float:
    # In log2: 2.0 ** n overflows (OverflowError) beyond 1,023 free atoms.
    n_free = net.n_atoms - len(net.block_atoms)
    return float(n_free + np.log2(np.diff(net.block_ptr).astype(float)).sum())


def _run(comp: Component, max_worlds: int) -> tuple[float, np.ndarray, np.ndarray]:
    net = comp.network
    log2_worlds = _log2_worlds(net)
    if log2_worlds > np.log2(max_worlds):
        shown = f"{2.0**log2_worlds:.3g}" if log2_worlds < 1000 else f"2^{log2_worlds:,.0f}"
        raise MLNError(
            f"exact inference refuses a connected component of {net.n_atoms:,} atoms and "
            f"{shown} worlds (limit {max_worlds:,})",
            suggestion="drop --exact to sample marginals with MC-SAT, or for MAP use "
            "--solver rc2; from Python, sampler='mcsat' or solver='rc2'",
        )
    free = np.flatnonzero(net.atom_block() < 0).astype(np.int64)
    log_z, probs, _, best, n_valid = enumerate_worlds(
        net.n_atoms,
        np.ascontiguousarray(net.clause_ptr, dtype=np.int64),
        np.ascontiguousarray(net.clause_lits, dtype=np.int32),
        np.ascontiguousarray(net.weights),
        np.ascontiguousarray(net.hard),
        free,
        np.ascontiguousarray(net.block_ptr, dtype=np.int64),
        np.ascontiguousarray(net.block_atoms, dtype=np.int64),
    )
    if n_valid == 0:
        hard_model(net)  # raises UnsatisfiableError naming a clause
    return float(log_z), probs, best


def _all_components(network: GroundNetwork, max_worlds: int):
    """Return ``(marginals, log Z, components)`` from one compiled call, or None.

    None when a component has too many worlds or none valid: the caller then
    goes component by component and raises the located error.
    """
    k, labels = component_labels(network)
    if k == 0:
        return np.full(0, 0.5), 0.0, 0
    ab = network.atom_block()
    lab = labels.astype(np.int64)
    n_free = np.bincount(lab[ab < 0], minlength=k).astype(float)
    bsize = np.diff(network.block_ptr).astype(float)
    block_label = lab[network.block_atoms[network.block_ptr[:-1]]] if network.n_blocks else lab[:0]
    log2 = n_free + np.bincount(block_label, np.log2(np.maximum(bsize, 1)), minlength=k)
    if log2.max() > np.log2(max_worlds):
        return None
    first_atom = np.abs(network.clause_lits[network.clause_ptr[:-1]]) - 1
    clause_label = lab[first_atom] if network.n_clauses else lab[:0]

    def order(labs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Per component its items (ascending, a stable sort) and where they start:
        # counts summed up (what a searchsorted of the sorted labels gives, cheaper).
        o = np.argsort(labs, kind="stable").astype(np.int64)
        bounds = np.zeros(k + 1, dtype=np.int64)
        np.cumsum(np.bincount(labs, minlength=k), out=bounds[1:])
        return o, bounds

    ao, abound = order(lab)
    co, cbound = order(clause_label)
    bo, bbound = order(block_label)
    probs, log_z, n_valid = enumerate_components(
        np.ascontiguousarray(network.clause_ptr, dtype=np.int64),
        np.ascontiguousarray(network.clause_lits, dtype=np.int32),
        np.ascontiguousarray(network.weights, dtype=np.float64),
        np.ascontiguousarray(network.hard, dtype=np.bool_),
        np.ascontiguousarray(network.block_ptr, dtype=np.int64),
        np.ascontiguousarray(network.block_atoms, dtype=np.int64),
        ab.astype(np.int64),
        ao, abound, co, cbound, bo, bbound,
    )  # fmt: skip
    if (n_valid == 0).any():
        return None
    # Summed in the order of each component's smallest atom, as the per-component loop.
    first = np.full(k, network.n_atoms, dtype=np.int64)
    np.minimum.at(first, lab, np.arange(network.n_atoms))
    # np.cumsum adds one after another, as the loop's ``log_z += lz`` (a sum() of a list).
    in_order = log_z[np.argsort(first, kind="stable")]
    return probs, float(np.cumsum(in_order)[-1]) if k else 0.0, k


def exact_marginals(network: GroundNetwork, max_worlds: int = DEFAULT_MAX_WORLDS) -> Marginals:
    """Return exact marginals (and ``log_z`` in the stats) by enumeration per component.

    Raises
    ------
    MLNError
        A component has more than ``max_worlds`` worlds.
    UnsatisfiableError
        No world satisfies the hard clauses and blocks.
    """
    t0 = time.perf_counter()
    batched = _all_components(network, max_worlds)
    if batched is not None:
        probs, log_z, n_comps = batched
    else:  # a component too large or without a valid world: the located error
        probs = np.full(network.n_atoms, 0.5)
        log_z = 0.0
        comps = components(network)
        for comp in comps:
            lz, p, _ = _run(comp, max_worlds)
            probs[comp.atoms] = p
            log_z += lz
        n_comps = len(comps)
    stats: dict[str, object] = {
        "sampler": "exact",
        "components": n_comps,
        "log_z": log_z,
        "seconds": time.perf_counter() - t0,
    }
    return Marginals(probs, stats)


def exact_map(network: GroundNetwork, max_worlds: int = DEFAULT_MAX_WORLDS) -> np.ndarray:
    """Return a state of maximal log-weight (minimal cost) by enumeration per component."""
    state = np.zeros(network.n_atoms, dtype=bool)
    for comp in components(network):
        _, _, best = _run(comp, max_worlds)
        state[comp.atoms] = best
    return state
