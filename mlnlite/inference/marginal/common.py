"""Shared pieces of the samplers: start states and sample bookkeeping."""

from __future__ import annotations

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import kernel_blocks, kernel_net
from mlnlite.inference.kernels.engine import init_block_true, random_state
from mlnlite.inference.kernels.walksat import mws_chunk, ws_make
from mlnlite.inference.marginal.diagnostics import r_hat
from mlnlite.inference.sat import hard_model


def hard_start(network: GroundNetwork, net: tuple, flips: int = 100_000) -> np.ndarray:
    """Return a random-ish state satisfying every hard clause and block, or raise.

    WalkSAT on the hard clauses alone from a uniformly random state (so chains
    start apart); when it fails within ``flips``, a SAT solver with that state
    as phases decides (and names a clause when none exists).
    """
    blk = kernel_blocks(network)
    truth = random_state(network.n_atoms, blk)
    if network.n_hard == 0:
        return truth
    init_block_true(truth, blk)
    st = ws_make(truth, network.hard.astype(np.float64), net)
    best = st[0].copy()
    n = network.n_atoms
    # One component spanning every atom: only the global best matters here.
    comp = (np.zeros(n, np.int32), np.array([0, n]), np.arange(n, dtype=np.int32),
            np.array([st[7][0]]), np.array([st[7][0]]))
    last = np.full(n, -(10**9), dtype=np.int64)
    mws_chunk(net, st, blk, comp, flips, 0.5, 10, last, 0, best)
    if comp[4][0] <= 1e-9:
        return best.astype(bool)
    return hard_model(network, phases=best)


def split_r_hat(halves: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Return split R-hat from ``[chains, 2, n_atoms]`` true-counts and ``[chains, 2]`` sizes."""
    c = counts.reshape(-1).astype(float)
    # Explicit shape: ``-1`` is ambiguous when there are no atoms.
    sums = halves.reshape(len(c), halves.shape[-1])
    means = sums / np.maximum(c, 1.0)[:, None]
    return r_hat(means, c)


__all__ = ["hard_start", "kernel_net", "split_r_hat"]
