"""Exact answers for small networks in plain numpy: no compilation, no solver start-up.

Why: a network of a few atoms (the smokers example, a classroom model) is answered
exactly by enumerating its worlds in milliseconds, while importing numba and
loading compiled kernels takes a second or more. So when the caller leaves the
method to mlnlite (``infer_map(solver="auto")``, ``infer_marginals(sampler="auto")``,
the command line without a sampler flag), a network of at most
:data:`MAX_WORLDS` worlds is enumerated here, vectorised over all worlds at once.
The answer is the exact one that MC-SAT estimates and that the anytime MAP solver
proves; :mod:`mlnlite.inference.kernels.enumerate` (compiled, per component) is the
oracle it is tested against.
"""

from __future__ import annotations

import time

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.results import MapResult, Marginals

MAX_WORLDS = 4096  # 12 free atoms; well under a millisecond per clause
MAX_CELLS = 1 << 22  # worlds x literals of the truth table (4 MB of booleans)


def world_count(network: GroundNetwork) -> float:
    """Return the number of worlds: 2 per free atom times the size of each block.

    Counted in log2 and returned as ``inf`` beyond a float's range (a network of
    thousands of atoms is simply not small; ``2.0**n`` would overflow).
    """
    n_free = network.n_atoms - len(network.block_atoms)
    log2 = n_free + float(np.log2(np.diff(network.block_ptr).astype(float)).sum())
    return float(2.0**log2) if log2 < 1000 else float("inf")


def is_small(network: GroundNetwork) -> bool:
    """Return whether :func:`enumerate_small` answers ``network`` (see :data:`MAX_WORLDS`)."""
    worlds = world_count(network)
    return worlds <= MAX_WORLDS and worlds * max(len(network.clause_lits), 1) <= MAX_CELLS


def _worlds(network: GroundNetwork) -> np.ndarray:
    """Return every world as a row of truth values, in the compiled kernel's order.

    Mixed radix with the first free atom as the fastest digit, then one digit per block.
    """
    free = np.flatnonzero(network.atom_block() < 0)
    sizes = np.diff(network.block_ptr).astype(np.int64)
    radix = np.concatenate([np.full(len(free), 2, dtype=np.int64), sizes])
    n_worlds = int(np.prod(radix)) if len(radix) else 1
    place = np.concatenate([[1], np.cumprod(radix)[:-1]]).astype(np.int64)
    index = np.arange(n_worlds, dtype=np.int64)[:, None]
    digits = (index // place[None, :]) % radix[None, :] if len(radix) else index[:, :0]
    truth = np.zeros((n_worlds, network.n_atoms), dtype=bool)
    truth[:, free] = digits[:, : len(free)] == 1
    for b in range(len(sizes)):
        lo, hi = network.block_ptr[b], network.block_ptr[b + 1]
        members = network.block_atoms[lo:hi]
        truth[:, members] = digits[:, len(free) + b, None] == np.arange(hi - lo)[None, :]
    return truth


def enumerate_small(network: GroundNetwork) -> tuple[float, np.ndarray, np.ndarray, int]:
    """Return ``(log Z, marginals, a best world, number of valid worlds)`` by enumeration.

    A best world is the first of maximal log-weight (sum of the weights of its
    satisfied soft clauses; a world breaking a hard clause is invalid). With no
    valid world, ``log Z`` is ``-inf`` and the marginals are zero.
    """
    truth = _worlds(network)
    lits = network.clause_lits.astype(np.int64)
    lit_true = truth[:, np.abs(lits) - 1] == (lits > 0)[None, :]
    if network.n_clauses:
        sat = np.logical_or.reduceat(lit_true, network.clause_ptr[:-1], axis=1)
    else:
        sat = np.zeros((len(truth), 0), dtype=bool)
    soft = ~network.hard
    log_w = sat[:, soft].astype(np.float64) @ network.weights[soft]
    valid = np.all(sat[:, network.hard], axis=1)
    n_valid = int(valid.sum())
    if n_valid == 0:
        return -np.inf, np.zeros(network.n_atoms), truth[0], 0
    log_w = np.where(valid, log_w, -np.inf)
    top = float(log_w.max())
    p = np.exp(log_w - top)
    z = float(p.sum())
    return top + float(np.log(z)), (p @ truth) / z, truth[int(np.argmax(log_w))], n_valid


def small_marginals(network: GroundNetwork) -> Marginals | None:
    """Return exact marginals of a small network, or None (not small, or unsatisfiable)."""
    if not is_small(network):
        return None
    t0 = time.perf_counter()
    log_z, probs, _, n_valid = enumerate_small(network)
    if n_valid == 0:
        return None  # the general path names a clause of the conflict
    stats: dict[str, object] = {
        "sampler": "exact", "log_z": log_z, "worlds": world_count(network),
        "small_network": True, "seconds": time.perf_counter() - t0,
    }
    return Marginals(probs, stats)


def small_map(network: GroundNetwork) -> MapResult | None:
    """Return a proved optimal state of a small network, or None (not small, or unsatisfiable)."""
    if not is_small(network):
        return None
    t0 = time.perf_counter()
    _, _, best, n_valid = enumerate_small(network)
    if n_valid == 0:
        return None
    cost = network.cost(best)
    stats: dict[str, object] = {
        "solver": "enumerate", "worlds": world_count(network), "small_network": True,
        "hard_violations": 0, "hard_groundings_broken": 0, "blocks_respected": True,
        "timed_out": False, "interrupted": False, "seconds": time.perf_counter() - t0,
    }
    return MapResult(best, cost, cost, 0.0, True, stats)
