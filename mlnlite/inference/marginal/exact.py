"""Exact marginals and MAP by enumerating the worlds of each connected component.

The oracle of the test suite. A component with more than ``max_worlds`` worlds
(free atoms count 2, a block counts its size) is refused.
"""

from __future__ import annotations

import time

import numpy as np

from mlnlite.errors import MLNError
from mlnlite.grounding.components import Component, components
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.kernels.enumerate import enumerate_worlds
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
    probs = np.full(network.n_atoms, 0.5)
    log_z = 0.0
    comps = components(network)
    for comp in comps:
        lz, p, _ = _run(comp, max_worlds)
        probs[comp.atoms] = p
        log_z += lz
    stats: dict[str, object] = {
        "sampler": "exact",
        "components": len(comps),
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
