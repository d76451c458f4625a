"""Gibbs sampling marginals with blocks sampled jointly, several chains and R-hat.

Each chain starts in its own random state satisfying the hard clauses (see
:func:`~mlnlite.inference.marginal.common.hard_start`); hard clauses weigh
``1000 + 2 * sum |soft w|``, so a move that breaks one has probability
``exp(-H)`` = 0: the sampler targets the distribution conditioned on them, but
may mix poorly when they carve the space into pieces, which the reported
split R-hat reveals (values above about 1.1 mean "not converged"). Marginals are
Rao-Blackwellised (the average of each atom's conditional probability).
Defaults: 4 chains, 100 burn-in sweeps per chain.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import kernel_blocks, kernel_net, soft_total
from mlnlite.inference.kernels.engine import make_state
from mlnlite.inference.kernels.engine import seed as seed_kernels
from mlnlite.inference.kernels.gibbs import gibbs_chunk
from mlnlite.inference.marginal.common import hard_start, split_r_hat
from mlnlite.inference.results import Marginals


def gibbs(
    network: GroundNetwork,
    n_samples: int = 1000,
    burn_in: int = 100,
    seed: int = 0,
    time_limit: float | None = None,
    chains: int = 4,
    progress: Callable[[int], None] | None = None,
) -> Marginals:
    """Estimate marginals by Gibbs sampling.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    n_samples : int, default 1000
        Recorded sweeps in total, split evenly over ``chains``.
    burn_in : int, default 100
        Discarded sweeps per chain.
    seed : int, default 0
        Seed of the kernels' generator.
    time_limit : float, optional
        Seconds; stops early with what it has (``stats["timed_out"]``).
    chains : int, default 4
        Independent chains.
    progress : callable, optional
        Called with the number of sweeps recorded after each chunk.

    Returns
    -------
    Marginals
        Rao-Blackwellised marginals, split R-hat per atom (from sampled values).
    """
    t0 = time.perf_counter()
    deadline = None if time_limit is None else t0 + time_limit
    seed_kernels(int(seed) % (2**32))
    net = kernel_net(network)
    n = network.n_atoms
    w = np.where(network.hard, 1000.0 + 2.0 * soft_total(network), network.weights)
    free = np.flatnonzero(network.atom_block() < 0).astype(np.int64)
    per_chain = [n_samples // chains + (1 if i < n_samples % chains else 0) for i in range(chains)]
    halves = np.zeros((chains, 2, n))
    sizes = np.zeros((chains, 2))
    rb = np.zeros(n)
    chunk = max(1, min(100, 2_000_000 // max(len(network.clause_lits), 1)))
    timed_out = False
    for ch in range(chains):
        truth = hard_start(network, net)
        blk = kernel_blocks(network, truth)
        st = make_state(truth, w.astype(np.float64), net)
        dummy = np.zeros(n)
        left = burn_in
        while left > 0 and not timed_out:
            k = min(chunk, left)
            gibbs_chunk(net, st, blk, free, k, False, dummy, dummy)
            left -= k
            timed_out = deadline is not None and time.perf_counter() > deadline
        target = per_chain[ch]
        done = 0
        while done < target and not timed_out:
            half = 0 if done < target // 2 else 1
            k = min(chunk, target - done, (target // 2 - done) if half == 0 else target - done)
            k = max(k, 1)
            gibbs_chunk(net, st, blk, free, k, True, rb, halves[ch, half])
            sizes[ch, half] += k
            done += k
            if progress is not None:
                progress(k)
            timed_out = deadline is not None and time.perf_counter() > deadline
    total = sizes.sum()
    probs = rb / max(total, 1.0)
    rh = split_r_hat(halves, sizes)
    stats: dict[str, object] = {
        "sampler": "gibbs",
        "samples": int(total),
        "chains": chains,
        "burn_in": burn_in,
        "timed_out": timed_out,
        "r_hat_max": float(np.nanmax(rh)) if np.any(~np.isnan(rh)) else float("nan"),
        "seconds": time.perf_counter() - t0,
    }
    return Marginals(probs, stats, rh)
