"""Kernel inputs built from a :class:`GroundNetwork` (tuples of contiguous arrays)."""

from __future__ import annotations

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.kernels.engine import build_occurrences, init_block_true

# The seconds of the kernels' set-up passes, which no deadline can cut once started, as
# multiples of the union-find pass of component_labels over the same literals (measured
# in each run, so the figures follow the machine's load): kernel_net's occurrence lists
# and one engine state (make_state). Measured 2.4x and 4.0x on 24 M literals (trans200,
# bench/RESULTS.md session 6); rounded up, so a pass that cannot fit in the time left is
# not started.
SETUP_PASSES = {"occurrences": 3.0, "state": 5.0}


def kernel_net(network: GroundNetwork) -> tuple:
    """Return the fixed ``net`` tuple: clause CSR and atom-to-clause CSR."""
    ptr = np.ascontiguousarray(network.clause_ptr, dtype=np.int64)
    lits = np.ascontiguousarray(network.clause_lits, dtype=np.int32)
    stored = getattr(network, "occurrences", None)  # a network on disk keeps its incidence
    if stored is not None:
        return (ptr, lits, *(np.ascontiguousarray(a) for a in stored))
    occ_ptr, occ_clause, occ_pos = build_occurrences(network.n_atoms, ptr, lits)
    return (ptr, lits, occ_ptr, occ_clause, occ_pos)


def kernel_blocks(network: GroundNetwork, truth: np.ndarray | None = None) -> tuple:
    """Return the ``blk`` tuple; ``block_true`` is read from ``truth`` when given."""
    blk = (
        network.atom_block().astype(np.int32),
        np.ascontiguousarray(network.block_ptr, dtype=np.int64),
        np.ascontiguousarray(network.block_atoms, dtype=np.int32),
        np.zeros(network.n_blocks, dtype=np.int32),
    )
    if truth is not None:
        init_block_true(np.asarray(truth, dtype=np.bool_), blk)
    return blk


def soft_total(network: GroundNetwork) -> float:
    """Return the sum of ``|w|`` over soft clauses."""
    return float(np.abs(network.weights[~network.hard]).sum())


def search_weights(network: GroundNetwork, hard_weight: float | None = None) -> np.ndarray:
    """Return finite signed weights for local search: hard clauses get ``hard_weight``.

    The default, the sum of soft ``|w|`` plus 10 (Alchemy's choice), makes one
    broken hard grounding cost more than every soft clause together; a merged
    row of ``k`` identical hard groundings weighs ``k`` times that.
    """
    hw = soft_total(network) + 10.0 if hard_weight is None else float(hard_weight)
    return np.where(network.hard, hw * network.multiplicity, network.weights).astype(np.float64)


def default_state(network: GroundNetwork) -> np.ndarray:
    """Return the all-false state with the first atom of every block true."""
    state = np.zeros(network.n_atoms, dtype=bool)
    state[network.block_atoms[network.block_ptr[:-1]]] = True
    return state


def kernel_memory_estimate(network: GroundNetwork, states: int = 1) -> float:
    """Return the bytes :func:`kernel_net` and ``states`` engine states allocate on ``network``.

    Read from the arrays themselves: the two are built once on a small probe
    network whose atoms, clauses and literals number differently, and each array
    the probe's kernels allocate (not the network's own, which they view) is
    priced per atom, clause or literal by its length and dtype. So the estimate
    follows any change of the kernels' arrays. A network that keeps its
    occurrence lists (on disk) is not charged for them. (Clique factors, which
    only the samplers use, are not counted: see ``chains.chain_memory_estimate``.)
    """
    net_units, state_units = _probe_units()
    units = np.array([1.0, network.n_atoms, network.n_clauses, len(network.clause_lits)])
    need = float(states) * float(state_units @ units)
    if getattr(network, "occurrences", None) is None:
        need += float(net_units @ units)
    return need


_PROBE: list[tuple[np.ndarray, np.ndarray]] = []


def _probe_units() -> tuple[np.ndarray, np.ndarray]:
    """Bytes (fixed, per atom, per clause, per literal) of kernel_net's and make_state's arrays."""
    if _PROBE:
        return _PROBE[0]
    from mlnlite.inference.kernels.engine import make_state

    # 7 atoms, 5 clauses, 13 literals: every length (and length + 1) is distinct.
    probe = GroundNetwork.from_clauses(
        7, [([1, 2, 3], 1.0), ([-2, 4], 1.0), ([3, -5, 6], -1.0), ([6, 7], 1.0),
            ([1, -7, 4], 2.0)])
    sizes = {1: 0, 7: 1, 8: 1, 5: 2, 6: 2, 13: 3}
    own = (probe.clause_ptr, probe.clause_lits)

    def price(arrays: tuple) -> np.ndarray:
        # Bytes per unit of each array's first dimension's unit (or fixed bytes).
        out = np.zeros(4)
        for a in arrays:
            if not isinstance(a, np.ndarray) or any(np.shares_memory(a, b) for b in own):
                continue
            unit = sizes.get(a.shape[0] if a.ndim else 1, 0)
            out[unit] += a.nbytes / (1, 7, 5, 13)[unit]
        return out

    net = kernel_net(probe)
    st = make_state(default_state(probe), search_weights(probe), net)
    state = price(st) + price((search_weights(probe),))  # the weights it is given, too
    _PROBE.append((price(net), state))
    return _PROBE[0]
