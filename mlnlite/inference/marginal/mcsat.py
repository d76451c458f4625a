"""MC-SAT marginals (Poon and Domingos 2006) with SampleSAT (Wei, Erenrich and Selman 2004).

Every sample satisfies every hard clause and block: the chain starts in such a
state (:func:`~mlnlite.inference.marginal.common.hard_start`) and each step's
selection keeps the hard clauses, so SampleSAT only ends on states that satisfy
them. Negative-weight clauses are read as the conjunction of their negated
literals with weight ``|w|`` (see :mod:`mlnlite.inference.kernels.samplesat`).

Defaults: SampleSAT makes ``max(100, n_atoms)`` moves per sample, a WalkSAT
move with probability 0.5 while unsatisfied (noise 0.5 inside it), and
Metropolis moves at temperature 0.5 otherwise. Soft evidence needs nothing
special: the grounder turns it into unit clauses of log-odds weight.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import kernel_blocks, kernel_net
from mlnlite.inference.kernels.engine import make_state
from mlnlite.inference.kernels.engine import seed as seed_kernels
from mlnlite.inference.kernels.samplesat import mcsat_chunk
from mlnlite.inference.marginal.common import hard_start, split_r_hat
from mlnlite.inference.results import Marginals


def mcsat(
    network: GroundNetwork,
    n_samples: int = 1000,
    burn_in: int = 100,
    seed: int = 0,
    time_limit: float | None = None,
    chains: int = 1,
    moves: int | None = None,
    p_walk: float = 0.5,
    noise: float = 0.5,
    temperature: float = 0.5,
    progress: Callable[[int], None] | None = None,
) -> Marginals:
    """Estimate marginals with MC-SAT.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    n_samples : int, default 1000
        Recorded samples in total, split evenly over ``chains``.
    burn_in : int, default 100
        Discarded steps at the start of each chain.
    seed : int, default 0
        Seed of the kernels' generator.
    time_limit : float, optional
        Seconds; sampling stops early (``stats["timed_out"]``) with what it has.
    chains : int, default 1
        Independent chains (two or more give an R-hat across chains).
    moves : int, optional
        SampleSAT moves per sample; default ``max(100, n_atoms)``.
    p_walk, noise, temperature : float
        SampleSAT mixture (see module docstring).
    progress : callable, optional
        Called with the number of samples recorded after each chunk.

    Returns
    -------
    Marginals
        Fractions of samples in which each atom was true; split R-hat per atom.
    """
    t0 = time.perf_counter()
    deadline = None if time_limit is None else t0 + time_limit
    seed_kernels(int(seed) % (2**32))
    net = kernel_net(network)
    n = network.n_atoms
    moves = max(100, n) if moves is None else int(moves)
    soft_w = np.where(network.hard, 0.0, network.weights).astype(np.float64)
    hard = np.ascontiguousarray(network.hard)
    per_chain = [n_samples // chains + (1 if i < n_samples % chains else 0) for i in range(chains)]
    halves = np.zeros((chains, 2, n))
    sizes = np.zeros((chains, 2))
    log = np.zeros(2 * moves + 2, dtype=np.int32)
    timed_out = False
    chunk = max(1, min(50, 2_000_000 // max(moves, 1)))
    for ch in range(chains):
        truth = hard_start(network, net)
        blk = kernel_blocks(network, truth)
        st = make_state(truth, np.zeros(network.n_clauses), net)
        dummy = np.zeros(n)
        left = burn_in
        while left > 0 and not timed_out:
            k = min(chunk, left)
            mcsat_chunk(
                net, st, blk, soft_w, hard, k, False, moves, p_walk, noise, temperature,
                dummy, log,
            )
            left -= k
            timed_out = deadline is not None and time.perf_counter() > deadline
        target = per_chain[ch]
        done = 0
        while done < target and not timed_out:
            half = 0 if done < target // 2 else 1
            k = min(chunk, target - done, (target // 2 - done) if half == 0 else target - done)
            k = max(k, 1)
            mcsat_chunk(
                net, st, blk, soft_w, hard, k, True, moves, p_walk, noise, temperature,
                halves[ch, half], log,
            )
            sizes[ch, half] += k
            done += k
            if progress is not None:
                progress(k)
            timed_out = deadline is not None and time.perf_counter() > deadline
    total = sizes.sum()
    probs = halves.sum(axis=(0, 1)) / max(total, 1.0)
    rh = split_r_hat(halves, sizes)
    finite = rh[np.isfinite(rh)]
    stats: dict[str, object] = {
        "sampler": "mcsat",
        "samples": int(total),
        "chains": chains,
        "burn_in": burn_in,
        "moves_per_sample": moves,
        "timed_out": timed_out,
        "r_hat_max": float(np.nanmax(rh)) if np.any(~np.isnan(rh)) else float("nan"),
        "r_hat_median": float(np.median(finite)) if len(finite) else float("nan"),
        "seconds": time.perf_counter() - t0,
    }
    return Marginals(probs, stats, rh)
