"""Drawing MC-SAT *worlds* (not just marginals) with the inference package's kernels.

Discriminative learning needs the clause counts of every sample, so it drives
the compiled MC-SAT step of :mod:`mlnlite.inference.kernels.samplesat` one
sample at a time and keeps each world, with the same SampleSAT settings as
:func:`mlnlite.inference.marginal.mcsat.mcsat`. Chains are warm-started from the
caller's state (the training world first, which satisfies every hard clause and
block), as Alchemy does between learning iterations.
"""

from __future__ import annotations

import numpy as np

from mlnlite.grounding.network import GroundNetwork

__all__ = ["gibbs_states", "mcsat_states"]

# Kernel inputs depend only on the clauses, which re-weighting keeps (same arrays).
_CACHE: list[tuple[np.ndarray, tuple]] = []


def _kernel_net(net: GroundNetwork) -> tuple:
    from mlnlite.inference.arrays import kernel_net

    for lits, kn in _CACHE:
        if lits is net.clause_lits:
            return kn
    kn = kernel_net(net)
    _CACHE.append((net.clause_lits, kn))
    del _CACHE[:-8]
    return kn


def mcsat_states(
    net: GroundNetwork,
    n: int,
    start: np.ndarray,
    seed: int,
    *,
    burn_in: int = 10,
    moves: int | None = None,
    p_walk: float = 0.5,
    noise: float = 0.5,
    temperature: float = 0.5,
) -> np.ndarray:
    """Return ``n`` MC-SAT worlds of the weighted network ``net``, after ``burn_in`` steps.

    Parameters
    ----------
    net : GroundNetwork
        Weighted network (hard clauses kept hard).
    n : int
        Worlds to return.
    start : ndarray of bool
        Initial world; must satisfy every hard clause and block.
    seed : int
        Seed of the kernels' generator.
    burn_in : int, default 10
        Steps discarded first (few: the chain continues from the previous weights).
    moves, p_walk, noise, temperature
        SampleSAT settings, defaults as in :func:`mlnlite.inference.marginal.mcsat.mcsat`.

    Returns
    -------
    ndarray of bool, shape (n, n_atoms)
    """
    from mlnlite.inference.arrays import kernel_blocks
    from mlnlite.inference.kernels.engine import make_state
    from mlnlite.inference.kernels.engine import seed as seed_kernels
    from mlnlite.inference.kernels.samplesat import mcsat_chunk

    seed_kernels(int(seed) % (2**32))
    kn = _kernel_net(net)
    truth = np.ascontiguousarray(start, dtype=np.bool_).copy()
    blk = kernel_blocks(net, truth)
    st = make_state(truth, np.zeros(net.n_clauses), kn)
    moves = max(100, net.n_atoms) if moves is None else int(moves)
    soft_w = np.where(net.hard, 0.0, net.weights).astype(np.float64)
    hard = np.ascontiguousarray(net.hard)
    log = np.zeros(2 * moves + 2, dtype=np.int32)
    dummy = np.zeros(net.n_atoms)
    if burn_in > 0:
        mcsat_chunk(
            kn, st, blk, soft_w, hard, burn_in, False, moves, p_walk, noise, temperature, dummy, log
        )
    out = np.empty((n, net.n_atoms), dtype=bool)
    for i in range(n):
        mcsat_chunk(
            kn, st, blk, soft_w, hard, 1, False, moves, p_walk, noise, temperature, dummy, log
        )
        out[i] = st[0]
    return out


def gibbs_states(
    net: GroundNetwork, n: int, start: np.ndarray, seed: int, *, burn_in: int = 10
) -> np.ndarray:
    """Return ``n`` Gibbs-sampling worlds (one sweep apart, blocks jointly), after ``burn_in``.

    Uses :func:`mlnlite.inference.kernels.gibbs.gibbs_chunk` with the hard-clause
    weight of :func:`mlnlite.inference.marginal.gibbs.gibbs`; ``start`` must satisfy
    every hard clause and block.
    """
    from mlnlite.inference.arrays import kernel_blocks, soft_total
    from mlnlite.inference.kernels.engine import make_state
    from mlnlite.inference.kernels.engine import seed as seed_kernels
    from mlnlite.inference.kernels.gibbs import gibbs_chunk

    seed_kernels(int(seed) % (2**32))
    kn = _kernel_net(net)
    truth = np.ascontiguousarray(start, dtype=np.bool_).copy()
    blk = kernel_blocks(net, truth)
    w = np.where(net.hard, 1000.0 + 2.0 * soft_total(net), net.weights).astype(np.float64)
    st = make_state(truth, w, kn)
    free = np.flatnonzero(net.atom_block() < 0).astype(np.int64)
    dummy = np.zeros(net.n_atoms)
    if burn_in > 0:
        gibbs_chunk(kn, st, blk, free, burn_in, False, dummy, dummy)
    out = np.empty((n, net.n_atoms), dtype=bool)
    for i in range(n):
        gibbs_chunk(kn, st, blk, free, 1, False, dummy, dummy)
        out[i] = st[0]
    return out
