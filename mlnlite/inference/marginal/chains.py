"""The one chain loop of MC-SAT and Gibbs sampling: burn-in, batches, precision, stopping.

A sampler supplies two functions: ``new_chain(i)`` (a chain in its start state)
and ``advance(chain, k, counts)`` (``k`` steps; when ``counts`` is given, each
sample's 0/1 values are added to it). The loop runs every chain's burn-in, then
records batches of samples per chain, round-robin, until

* a fixed number of samples is reached (``ChainOptions.samples``), or
* (``samples=None``, the default) the precision targets hold for every atom
  that varies, after at least ``min_samples`` per chain and
  :data:`MIN_BATCHES` batches per chain: split R-hat below ``r_hat_target``
  (1.01), effective sample size at least ``ess_target`` (400) and Monte Carlo
  standard error at most ``mcse_target`` (0.005), or
* the budget ends (time limit, Ctrl-C) or ``max_samples`` is reached,

and says which in ``stats["stop_reason"]``, with the precision reached
(``r_hat_max``, ``ess_min``, ``mcse_max``).

The diagnostics follow Vehtari, Gelman, Simpson, Carpenter and Buerkner (2021)
for the quantity each atom is, its 0/1 indicator. Rank-normalising a 0/1 draw
is an affine map of it (ties get one mid-rank), and R-hat is invariant under
affine maps, so their rank-normalised split R-hat (bulk and folded alike) is
the split R-hat of the indicators, computed exactly from counts. The effective
sample size and standard error come from batch means (the chains' batches
compared with the mean over every chain, so disagreeing chains lower the ESS):
``MCSE^2 = sum_k b_k (mean_k - p)^2 / (K - 1) / N`` over the ``K`` batches of
sizes ``b_k``, ``ESS = p (1 - p) / MCSE^2`` (at most ``N``). Each chain keeps
at most :data:`MAX_BATCHES` batches: when it has that many, neighbours merge and
the batch size doubles, so memory does not grow with the samples.

An atom that never changes within a chain but differs between chains has R-hat
``inf``: the chains are frozen, which is reported (``frozen_atoms``), never as a
finite R-hat; an atom constant and equal in every chain has no diagnostics
(``constant_atoms``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mlnlite.grounding.memory import check_memory, memory_headroom
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget
from mlnlite.inference.marginal.common import split_r_hat
from mlnlite.inference.options import ChainOptions

# Batches each chain keeps (neighbours merge beyond), and the fewest per chain
# before the precision targets may declare convergence (batch means need several).
MAX_BATCHES = 32
MIN_BATCHES = 8


@dataclass
class ChainRun:
    """What the loop recorded: per chain its batches of summed 0/1 samples and their sizes."""

    sums: np.ndarray  # [chains, MAX_BATCHES, atoms] true-counts per batch
    sizes: np.ndarray  # [chains, MAX_BATCHES] samples per batch
    filled: list[int]  # batches used per chain
    stop_reason: str
    r_hat: np.ndarray
    ess: np.ndarray
    mcse: np.ndarray

    @property
    def samples(self) -> int:
        """Recorded samples over all chains."""
        return int(self.sizes.sum())

    def indicator_means(self) -> np.ndarray:
        """Return the fraction of recorded samples in which each atom was true."""
        total = self.sums.sum(axis=(0, 1), dtype=np.float64)
        return total / max(self.samples, 1)


def precision(sums: np.ndarray, sizes: np.ndarray, filled: list[int]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return split R-hat, effective sample size and MCSE per atom (see the module docstring)."""
    m, _, n = sums.shape
    halves = np.zeros((m, 2, n))
    counts = np.zeros((m, 2))
    for i in range(m):
        k = filled[i]
        cut = k // 2 if k >= 2 else k
        halves[i, 0] = sums[i, :cut].sum(axis=0)
        halves[i, 1] = sums[i, cut:k].sum(axis=0)
        counts[i, 0] = sizes[i, :cut].sum()
        counts[i, 1] = sizes[i, cut:k].sum()
    rh = split_r_hat(halves, counts)
    b = np.concatenate([sizes[i, : filled[i]] for i in range(m)]).astype(np.float64)
    s = np.concatenate([sums[i, : filled[i]] for i in range(m)], axis=0).astype(np.float64)
    total = float(b.sum())
    ess = np.full(n, np.nan)
    mcse = np.full(n, np.nan)
    if len(b) < 2 or total <= 0:
        return rh, ess, mcse
    p = s.sum(axis=0) / total
    var = p * (1.0 - p)
    dev = s / b[:, None] - p[None, :]
    var_mean = (b[:, None] * dev**2).sum(axis=0) / (len(b) - 1) / total
    varies = var > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(var_mean > 0, var / var_mean, np.inf)
    e = np.minimum(e, total)
    ess[varies] = e[varies]
    mcse[varies] = np.sqrt(var[varies] / e[varies])
    return rh, ess, mcse


def summarize_precision(run: ChainRun, plan: ChainOptions) -> dict[str, object]:
    """Return the precision reached: R-hat, ESS and MCSE statistics and the targets."""
    out = summarize_r_hat(run.r_hat, plan.r_hat_target)
    ok = np.isfinite(run.ess)
    out["ess_min"] = float(run.ess[ok].min()) if ok.any() else None
    out["mcse_max"] = float(run.mcse[ok].max()) if ok.any() else None
    out["ess_target"] = plan.ess_target
    out["mcse_target"] = plan.mcse_target
    out["precise"] = bool(out["converged"]) and _targets_met(run.ess, run.mcse, plan)
    return out


def _targets_met(ess: np.ndarray, mcse: np.ndarray, plan: ChainOptions) -> bool:
    ok = np.isfinite(ess)
    if not ok.any():
        return True
    return bool(ess[ok].min() >= plan.ess_target and mcse[ok].max() <= plan.mcse_target)


def summarize_r_hat(rh: np.ndarray, target: float) -> dict[str, object]:
    """Return R-hat statistics: finite maximum (None if none), frozen and constant atom counts."""
    finite = rh[np.isfinite(rh)]
    frozen = int(np.isinf(rh).sum())
    return {
        "r_hat_max": float(finite.max()) if len(finite) else None,
        "r_hat_median": float(np.median(finite)) if len(finite) else None,
        "frozen_atoms": frozen,
        "constant_atoms": int(np.isnan(rh).sum()),
        "r_hat_target": target,
        "converged": frozen == 0 and (len(finite) == 0 or float(finite.max()) < target),
    }


# Bytes of one local-search state (kernels/engine.py's make_state) per clause, per
# literal and per atom, and of the fixed kernel arrays shared by the chains.
_STATE_BYTES = (24, 12, 40)
_SHARED_BYTES = (48, 24, 80)


def chain_memory_estimate(network: GroundNetwork, chains: int, states_per_chain: int) -> float:
    """Return the bytes the samplers' kernels and ``chains`` chains allocate on ``network``.

    Each chain holds ``states_per_chain`` engine states (MC-SAT: its SampleSAT
    state and its Gibbs sweeps' state) plus its batches of counts (at most
    :data:`MAX_BATCHES` per chain); the clause and occurrence arrays are shared.
    """
    c, n_lits, a = float(network.n_clauses), float(len(network.clause_lits)), float(
        network.n_atoms)
    if getattr(network, "occurrences", None) is not None and getattr(network, "path", ""):
        # A network on disk: its arrays are mapped and the Gibbs states' per-clause
        # arrays file-backed (inference/disk_state.py); in RAM stay the per-atom
        # arrays, the sampler's signed weights (8 bytes a clause) and any further
        # state per chain (MC-SAT's SampleSAT state is in RAM).
        atom_state = _STATE_BYTES[2] * a
        clause_state = _STATE_BYTES[0] * c + _STATE_BYTES[1] * n_lits
        shared = 8.0 * c + _SHARED_BYTES[2] * a
        per_chain = (states_per_chain * atom_state + (states_per_chain - 1) * clause_state
                     + 4.0 * a * (MAX_BATCHES + 2))
        return shared + float(chains) * per_chain
    state = _STATE_BYTES[0] * c + _STATE_BYTES[1] * n_lits + _STATE_BYTES[2] * a
    shared = _SHARED_BYTES[0] * c + _SHARED_BYTES[1] * n_lits + _SHARED_BYTES[2] * a
    return shared + float(chains) * (states_per_chain * state + 4.0 * a * (MAX_BATCHES + 2))


def check_chain_memory(network: GroundNetwork, plan: ChainOptions, max_memory: float | None,
                       sampler: str, states_per_chain: int) -> None:
    """Refuse, before allocating, chains whose memory estimate is above the budget."""
    need = chain_memory_estimate(network, plan.chains, states_per_chain)
    shared = chain_memory_estimate(network, 0, states_per_chain)
    per_chain = (need - shared) / max(plan.chains, 1)
    fits = int((memory_headroom(max_memory) - shared) // max(per_chain, 1.0))
    fewer = max(1, min(plan.chains - 1, fits))
    check_memory(
        need, max_memory, f"{sampler} with {plan.chains:,} chains over "
        f"{network.n_clauses:,} clauses",
        f"use fewer chains (-numChains {fewer}), add evidence so fewer clauses remain, or "
        "raise --max-memory if the machine has the memory",
    )


def run_chains(
    n_atoms: int,
    plan: ChainOptions,
    budget: Budget,
    new_chain: Callable[[int], object],
    advance: Callable[[object, int, np.ndarray | None], int | None],
    progress: Callable[[int], None] | None = None,
    first_chain_seconds: float = 0.0,
) -> ChainRun:
    """Run the chains as the module docstring says; return what they recorded.

    ``first_chain_seconds`` estimates the set-up of the first chain (later ones
    are timed): a chain whose set-up the time left cannot cover is not started.

    ``advance`` may return the number of steps it made when the budget cut a
    batch short (None: all ``k``); the batch then records that many samples.
    """
    chains = []
    per_chain = first_chain_seconds  # a chain's set-up: estimated, then as measured
    for i in range(plan.chains):  # a million chains take minutes to set up: watch the clock
        # A chain's states are set up in passes as long as the literals, which no
        # deadline cuts: a chain is not started when the time left cannot cover it.
        if budget.expired() or per_chain > budget.remaining():
            break
        t_chain = time.perf_counter()
        chains.append(new_chain(i))
        per_chain = time.perf_counter() - t_chain
    m = max(len(chains), 1)
    burn_chunk = max(1, min(plan.check_every, plan.burn_in))
    for ch in chains:
        left = plan.burn_in
        while left > 0 and not budget.expired():
            k = min(burn_chunk, left)
            made = advance(ch, k, None)
            left -= k if made is None else max(int(made), 1)
    sums = np.zeros((m, MAX_BATCHES, n_atoms), dtype=np.float32)
    sizes = np.zeros((m, MAX_BATCHES), dtype=np.int64)
    filled = [0] * m
    if not chains:
        z = np.full(n_atoms, np.nan)
        reason = "interrupted" if budget.interrupted else "time limit"
        return ChainRun(sums[:0], sizes[:0], [], reason, z, z.copy(), z.copy())
    if plan.samples is not None:
        q, r = divmod(plan.samples, m)
        target = [q + (1 if i < r else 0) for i in range(m)]
        # At least two batches per chain so split R-hat has two halves.
        batch = max(1, min(plan.check_every, max(1, (q + 1) // 2)))
    else:
        target = [plan.max_samples // m + 1] * m
        batch = plan.check_every
    done = [0] * m
    reason = ""
    counts = np.zeros(n_atoms)
    while not reason:
        if max(filled) >= MAX_BATCHES:
            _merge(sums, sizes, filled)
            batch *= 2
        for i, ch in enumerate(chains):
            k = min(batch, target[i] - done[i])
            if k <= 0:
                continue
            counts[:] = 0.0
            made = advance(ch, k, counts)
            k = k if made is None else int(made)
            if k > 0:
                sums[i, filled[i]] = counts
                sizes[i, filled[i]] = k
                filled[i] += 1
                done[i] += k
                if progress is not None:
                    progress(k)
            if budget.expired():
                break
        if budget.expired():
            reason = "interrupted" if budget.interrupted else "time limit"
        elif all(d >= t for d, t in zip(done, target, strict=True)):
            reason = "samples" if plan.samples is not None else "max samples"
        elif (plan.samples is None and min(done) >= plan.min_samples
              and min(filled) >= MIN_BATCHES):
            rh, ess, mcse = precision(sums, sizes, filled)
            if summarize_r_hat(rh, plan.r_hat_target)["converged"] and _targets_met(
                    ess, mcse, plan):
                reason = "converged"
    rh, ess, mcse = precision(sums, sizes, filled)
    return ChainRun(sums, sizes, filled, reason, rh, ess, mcse)


def _merge(sums: np.ndarray, sizes: np.ndarray, filled: list[int]) -> None:
    """Merge each chain's neighbouring batches in place (halving the batches kept)."""
    for i in range(len(filled)):
        k = filled[i]
        half = k // 2
        sums[i, :half] = sums[i, 0 : 2 * half : 2] + sums[i, 1 : 2 * half : 2]
        sizes[i, :half] = sizes[i, 0 : 2 * half : 2] + sizes[i, 1 : 2 * half : 2]
        if k % 2:
            sums[i, half] = sums[i, k - 1]
            sizes[i, half] = sizes[i, k - 1]
        sums[i, half + k % 2 : k] = 0.0
        sizes[i, half + k % 2 : k] = 0
        filled[i] = half + k % 2


__all__ = [
    "MAX_BATCHES",
    "ChainRun",
    "chain_memory_estimate",
    "check_chain_memory",
    "precision",
    "run_chains",
    "summarize_precision",
    "summarize_r_hat",
]
