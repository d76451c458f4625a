"""Partitioned Gibbs marginals: chromatic rounds over parts, boundary atoms exchanged between.

A round visits the colours of the part graph in turn. The parts of one colour
share no clause, so each samples its own atoms at the same time as the
others, with every other atom fixed: ``sweeps`` sweeps of the project's Gibbs
kernel (:class:`~mlnlite.inference.marginal.gibbs.GibbsKernel`, blocks sampled
jointly) over the part's clauses conditioned on its boundary
(:func:`~mlnlite.distributed.parts.condition`). Each such step leaves the
distribution conditioned on the fixed atoms invariant, so their composition,
the round, leaves the whole network's distribution invariant: the chain
targets the same marginals as single-process Gibbs sampling. Between
colours, only the boundary values travel: each part's chains, count sums and
R-hat stay on its worker (its slot, :func:`chain_start`, :func:`chain_step`,
:func:`chain_sums`); a call receives the values of the atoms the part reads
from others and returns the values of its atoms that others read, and the
part's largest R-hat. The sums come to the driver once, at the end (and at
each checkpoint, :data:`CHECKPOINT_ROUNDS`).

Several chains run side by side (each part advances all of them in one call);
marginals are Rao-Blackwellised (the average of each atom's conditional
probability) over the rounds after burn-in, pooled over chains; R-hat is the
Gelman-Rubin statistic over the chains' means of the sampled values
(:func:`~mlnlite.inference.marginal.diagnostics.r_hat`). Sampling stops once
every R-hat is at most ``r_hat_target`` after ``min_rounds``, at
``max_rounds``, or at the time limit / Ctrl-C (marked partial).

Hard clauses weigh ``1000 + 2 * sum |soft w|`` (as in single-process Gibbs) and
chains start from states satisfying them; a network whose hard clauses carve
the space into pieces mixes as badly here as in one process (R-hat shows it).
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mlnlite.distributed.map import part_seed
from mlnlite.distributed.partition import Partition, partition_network
from mlnlite.distributed.parts import PartNetwork, build_parts, export_atoms
from mlnlite.distributed.workers import CHECKPOINT_ROUNDS, default_workers, make_executor
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget
from mlnlite.inference.results import Marginals


@dataclass(frozen=True)
class SampleReport:
    """Progress after one round (passed to ``progress``)."""

    round: int
    samples: int
    r_hat_max: float
    seconds: float

    def line(self) -> str:
        """Return the progress line the command line prints."""
        rh = "n/a" if not np.isfinite(self.r_hat_max) else f"{self.r_hat_max:.4f}"
        return (f"round {self.round}: {self.samples} samples per chain, max R-hat {rh} "
                f"({self.seconds:.1f} s)")


_KERNELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def part_kernel(part: PartNetwork, hard_weight: float) -> object:
    """Return the part's Gibbs kernel, built once per worker and kept with the part.

    The kernel runs over the part's clauses *unconditioned*, its atoms and its
    boundary atoms both present, but sweeps only the part's own atoms (free
    atoms and blocks) and pairs of them: the boundary atoms keep the values the
    round gave them. That is the conditioned sampler without rebuilding a
    network for each boundary.
    """
    from mlnlite.inference.kernels.gibbs import pair_links
    from mlnlite.inference.marginal.gibbs import GibbsKernel
    from mlnlite.inference.options import GibbsOptions

    kernel = _KERNELS.get(part)
    if kernel is not None and kernel.hard_weight == hard_weight:
        return kernel
    n = part.n_inner + len(part.boundary)
    local = GroundNetwork(
        atom_predicate=np.zeros(n, np.int32), atom_args=np.zeros((n, 0), np.int32),
        is_query=np.ones(n, bool), clause_ptr=part.clause_ptr, clause_lits=part.clause_lits,
        weights=part.weights, hard=part.hard,
        clause_origin=np.zeros(len(part.weights), np.int32),
        block_ptr=part.block_ptr, block_atoms=part.block_atoms,
        multiplicity=part.multiplicity,
    )
    kernel = GibbsKernel(local, GibbsOptions(hard_weight=hard_weight, cliques=False))
    kernel.free = kernel.free[kernel.free < part.n_inner]
    inner_pairs = (kernel.pairs < part.n_inner).all(axis=1)
    kernel.pairs = np.ascontiguousarray(kernel.pairs[inner_pairs])
    kernel.links = pair_links(kernel.net, kernel.pairs)
    kernel.hard_weight = hard_weight
    _KERNELS[part] = kernel
    return kernel


def sample_part(part: PartNetwork, boundary_values: np.ndarray, states: np.ndarray,
                sweeps: int, seed: int, hard_weight: float,
                count: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance every chain of one part by ``sweeps`` Gibbs sweeps given its boundary.

    ``boundary_values`` and ``states`` are ``[chains, ...]``. Returns the new
    states, and (when ``count``) the sums over the sweeps of each atom's
    conditional probability and of its value, per chain. Runs on a worker.
    """
    from mlnlite.inference.kernels.engine import seed as seed_kernels

    seed_kernels(seed)
    kernel = part_kernel(part, hard_weight)
    chains, n = states.shape
    out = np.array(states, dtype=bool)
    rb = np.zeros((chains, n))
    values = np.zeros((chains, n))
    local_values = np.zeros(kernel.network.n_atoms)
    for c in range(chains):
        truth = np.concatenate([out[c], np.asarray(boundary_values[c], bool)])
        chain = kernel.chain(truth)
        kernel.rb[:] = 0.0
        local_values[:] = 0.0
        kernel.advance(chain, sweeps, local_values if count else None)
        out[c] = chain[0][0][:n]
        if count:
            rb[c] = kernel.rb[:n]
            values[c] = local_values[:n]
    return out, rb, values


def sample_part_mcsat(part: PartNetwork, boundary_values: np.ndarray, states: np.ndarray,
                      steps: int, seed: int, hard_weight: float, count: bool,
                      cliques: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance every chain of one part by ``steps`` MC-SAT steps given its boundary.

    Each step is a step of the project's MC-SAT kernel
    (:class:`~mlnlite.inference.marginal.mcsat.McsatKernel`, one Gibbs sweep
    after each step, as in one process) on the part's clauses conditioned on the
    chain's boundary (:func:`~mlnlite.distributed.parts.condition`): a step of
    MC-SAT on the conditional distribution, so the round keeps the joint one
    invariant. The kernel is the part's :class:`~mlnlite.distributed.part_mcsat.PartMcsat`,
    built once; a call only refreshes the boundary. ``cliques``: the soft
    at-most-one cliques inside the part are clique factors (one process's
    default). Returns the new states and, when ``count``, the sums of the
    sampled values (twice: MC-SAT's estimate is not Rao-Blackwellised).
    """
    from mlnlite.distributed.part_mcsat import part_mcsat
    from mlnlite.inference.kernels.engine import seed as seed_kernels

    seed_kernels(seed)
    sampler = part_mcsat(part, cliques)
    chains, n = states.shape
    out = np.array(states, dtype=bool)
    values = np.zeros((chains, n))
    for c in range(chains):
        out[c] = sampler.advance(out[c], boundary_values[c], steps,
                                 values[c] if count else None)
    return out, values, values


def _commit(slot: dict, upto: int) -> None:
    """Add the pending round's counts to the sums if that round is before ``upto``."""
    pend = slot.get("pending")
    if pend is None:
        return
    r, prb, pval = pend
    if r < upto:
        slot["rb"] += prb
        slot["values"] += pval
        slot["counted"] += 1
    slot["pending"] = None


def chain_start(part: PartNetwork, slot: dict, states: np.ndarray, export: np.ndarray,
                sampler: str = "gibbs", cliques: bool = True) -> int:
    """Keep a part's start states and which of its atoms others read, in its slot (worker).

    With ``sampler="mcsat"`` the part's MC-SAT kernel is built here, once for the
    run (:func:`~mlnlite.distributed.part_mcsat.part_mcsat`): the rounds then only
    sample. ``cliques`` is kept in the slot for them.
    """
    if sampler == "mcsat":
        from mlnlite.distributed.part_mcsat import part_mcsat

        part_mcsat(part, cliques)
    chains, n = states.shape
    slot.update(cliques=bool(cliques), states=np.array(states, dtype=bool),
                export=np.asarray(export, np.int64),
                rb=np.zeros((chains, n)), values=np.zeros((chains, n)), counted=0,
                pending=None)
    return n


def chain_step(part: PartNetwork, slot: dict, boundary_values: np.ndarray, round_: int,
               sweeps: int, seed: int, hard_weight: float, count: bool,
               sampler: str) -> tuple[np.ndarray, float]:
    """Advance a part's chains one round given its boundary; runs on the part's worker.

    Counts of round ``round_`` wait in the slot until a call of a later round
    shows that the driver finished this one (a round cut short by the deadline is
    not counted). Returns the values of the atoms other parts read and, when
    counting, the part's largest R-hat over its atoms (nan when none is defined).
    """
    from mlnlite.inference.marginal.diagnostics import r_hat

    _commit(slot, round_)
    if sampler == "gibbs":
        out, prb, pval = sample_part(part, boundary_values, slot["states"], sweeps, seed,
                                     hard_weight, count)
    else:
        out, prb, pval = sample_part_mcsat(part, boundary_values, slot["states"], sweeps, seed,
                                           hard_weight, count, slot.get("cliques", True))
    slot["states"] = out
    rmax = float("nan")
    if count:
        slot["pending"] = (round_, prb, pval)
        chains = out.shape[0]
        samples = (slot["counted"] + 1) * sweeps
        if chains >= 2 and out.shape[1]:
            rh = r_hat((slot["values"] + pval) / samples, np.full(chains, samples))
            defined = rh[np.isfinite(rh) | np.isinf(rh)]
            rmax = float(defined.max()) if len(defined) else float("nan")
    return out[:, slot["export"]], rmax


def chain_sums(part: PartNetwork, slot: dict,
               rounds: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Return a part's states, summed probabilities and values over its finished rounds."""
    _commit(slot, rounds)
    return slot["states"], slot["rb"], slot["values"], slot["counted"]


def _start_states(network: GroundNetwork, chains: int, seed: int) -> np.ndarray:
    """Return ``[chains, n_atoms]`` random start states satisfying the hard clauses."""
    from mlnlite.inference.arrays import kernel_blocks, kernel_net
    from mlnlite.inference.kernels.engine import random_state
    from mlnlite.inference.kernels.engine import seed as seed_kernels
    from mlnlite.inference.marginal.common import hard_start

    seed_kernels(int(seed) % (2**32))
    net = kernel_net(network) if network.n_hard else None
    out = np.zeros((chains, network.n_atoms), dtype=bool)
    for c in range(chains):
        if net is not None:
            out[c] = hard_start(network, net)
        else:
            out[c] = random_state(network.n_atoms, kernel_blocks(network))
    return out


def partitioned_gibbs(
    network: GroundNetwork,
    *,
    backend: str = "ray",
    workers: int | None = None,
    address: str | None = None,
    max_part_atoms: int | None = None,
    parts_per_worker: int = 2,
    partition: Partition | None = None,
    chains: int = 4,
    sampler: str = "gibbs",
    cliques: bool = True,
    sweeps_per_round: int = 10,
    burn_in_rounds: int = 10,
    min_rounds: int = 50,
    max_rounds: int = 1000,
    r_hat_target: float = 1.01,
    seed: int = 0,
    budget: Budget | None = None,
    progress: Callable[[SampleReport], None] | None = None,
    on_round: Callable[[int, object], None] | None = None,
    max_restarts: int = 2,
) -> Marginals:
    """Return the marginals of ``network`` sampled part by part on workers.

    Parameters
    ----------
    network : GroundNetwork
        The whole network.
    backend, workers, address, max_part_atoms, parts_per_worker
        As in :func:`~mlnlite.distributed.map.partitioned_map`.
    partition, seed, budget, on_round, max_restarts
        As in :func:`~mlnlite.distributed.map.partitioned_map`.
    chains : int, default 4
        Chains (at least 2 for R-hat).
    sampler : {"gibbs", "mcsat"}, default "gibbs"
        What each part runs: Gibbs sweeps (Rao-Blackwellised) or MC-SAT steps on its
        clauses conditioned on the boundary (:func:`sample_part_mcsat`).
    cliques : bool, default True
        MC-SAT only: the soft at-most-one cliques inside a part are sampled as
        clique factors, as one process does by default (False: as their pair
        clauses, the samples of sessions before 8).
    sweeps_per_round : int, default 10
        Sweeps (or MC-SAT steps) of a part between boundary exchanges.
    burn_in_rounds : int, default 10
        Rounds not counted.
    min_rounds, max_rounds : int
        Counted rounds at least / at most.
    r_hat_target : float, default 1.01
        Stop once every atom's R-hat is at most this (after ``min_rounds``).
    progress : callable, optional
        Receives a :class:`SampleReport` after every round.

    Returns
    -------
    Marginals
        Rao-Blackwellised probabilities; ``r_hat`` per atom; ``stats["partial"]``
        True when stopped by the time limit or Ctrl-C before the R-hat target.
    """
    from mlnlite.inference.arrays import soft_total
    from mlnlite.inference.marginal.diagnostics import r_hat

    t0 = time.perf_counter()
    if sampler not in ("gibbs", "mcsat"):
        from mlnlite.errors import MLNValueError

        raise MLNValueError(f"unknown partitioned sampler {sampler!r}: expected gibbs or mcsat")
    budget = budget or Budget(None)
    chains = max(1, int(chains))
    n_workers = default_workers(backend, workers, address)
    if partition is None:
        size = max_part_atoms or max(1, -(-network.n_atoms // (n_workers * parts_per_worker)))
        partition = partition_network(network, size, min_parts=1 if max_part_atoms else
                                      n_workers * parts_per_worker, seed=seed)
    parts = build_parts(network, partition)
    hard_weight = 1000.0 + 2.0 * soft_total(network)
    states = _start_states(network, chains, seed)
    exports = export_atoms(parts, network.n_atoms)
    n = network.n_atoms
    rb = np.zeros((chains, n))
    values = np.zeros((chains, n))
    counted = 0
    rh = np.full(n, np.nan)
    rmax_round = float("nan")
    executor = make_executor(backend, parts, workers=workers, address=address,
                             colour=partition.colour, max_restarts=max_restarts)
    colours = [np.flatnonzero(partition.colour == c) for c in range(partition.n_colours)]
    partial = False
    converged = False
    rounds = 0
    try:
        executor.map(chain_start, [(p.part, (states[:, p.atoms], exports[p.part], sampler,
                                                           cliques))
                                   for p in parts], stateful=True)
        executor.traffic.begin_rounds()
        for r in range(burn_in_rounds + max_rounds):
            if budget.expired():
                partial = True
                break
            if on_round is not None:
                on_round(r, executor)
            t_round = time.perf_counter()
            count = r >= burn_in_rounds
            round_rh: list[float] = []
            # ``states`` holds every part's current values of the atoms others read
            # (the rest of it is stale until the end); the round's counts stay on the
            # workers and are used only when every colour finished the round.
            for members in colours:
                if budget.expired():  # the round is not finished: its counts are dropped
                    partial = True
                    break
                calls = [(int(p), (states[:, parts[p].boundary], r, int(sweeps_per_round),
                                   part_seed(seed, r, int(p)), hard_weight, count, sampler))
                         for p in members]
                results = executor.map(chain_step, calls, poll=budget.expired, stateful=True)
                if any(res is None for res in results):
                    partial = True
                    break
                for p, (exported, prh) in zip(members, results, strict=True):
                    states[:, parts[p].atoms[exports[p]]] = exported
                    round_rh.append(prh)
            executor.traffic.close_round(time.perf_counter() - t_round)
            if partial:
                break
            rounds = r + 1
            if count:
                counted += 1
                samples = counted * sweeps_per_round
                defined = [x for x in round_rh if not np.isnan(x)]
                rmax_round = max(defined) if defined and chains >= 2 else float("nan")
                if progress is not None:
                    progress(SampleReport(counted, samples, rmax_round,
                                          time.perf_counter() - t0))
                if (chains >= 2 and counted >= min_rounds
                        and not (rmax_round > r_hat_target)):
                    converged = True
                    break
            if rounds % CHECKPOINT_ROUNDS == 0:
                executor.checkpoint()
    except KeyboardInterrupt:
        partial = True
        budget.stop()
    except BaseException:  # a lost worker: nothing to fetch
        executor.close()
        raise
    try:
        # The sums of the finished rounds, once; a round cut short is dropped on the workers.
        sums = executor.map(chain_sums, [(p.part, (rounds,)) for p in parts], stateful=True)
        for p, (st, prb, pval, c) in zip(parts, sums, strict=True):
            states[:, p.atoms] = st
            rb[:, p.atoms] = prb
            values[:, p.atoms] = pval
            if c != counted:
                raise RuntimeError(f"part {p.part} counted {c} rounds, the driver {counted}")
    finally:
        executor.close()
    if counted and chains >= 2:
        rh = r_hat(values / (counted * sweeps_per_round),
                   np.full(chains, counted * sweeps_per_round))
    samples = counted * sweeps_per_round
    probs = rb.sum(axis=0) / max(samples * chains, 1) if samples else np.full(n, 0.5)
    rmax = float(np.nanmax(rh)) if (np.isfinite(rh) | np.isinf(rh)).any() else float("nan")
    stats: dict[str, object] = {
        "sampler": f"partitioned-{sampler} ({executor.name})", "chains": chains,
        "cliques": bool(cliques) if sampler == "mcsat" else False,
        "samples": samples, "samples_per_chain": samples, "rounds": rounds,
        "counted_rounds": counted, "sweeps_per_round": sweeps_per_round,
        "r_hat_max": rmax, "converged": converged, "partial": partial or samples == 0,
        "timed_out": partial and budget.timed_out, "interrupted": budget.interrupted,
        "parts": partition.n_parts, "colours": partition.n_colours,
        "cut_clauses": partition.n_cut_clauses,
        "boundary_atoms": int(partition.boundary_atoms.sum()),
        "workers": executor.n_workers, "seconds": time.perf_counter() - t0,
        "bytes_sent": executor.traffic.sent, "bytes_received": executor.traffic.received,
        "bytes_of_parts": executor.traffic.setup_sent,
        "checkpoints": executor.traffic.checkpoints,
        "checkpoint_bytes": executor.traffic.checkpoint_received,
        "worker_compute_seconds": executor.traffic.compute_seconds,
        "worker_cpu_seconds": executor.traffic.cpu_seconds,
        **executor.traffic.rounds_summary(),
    }
    return Marginals(probs, stats, rh)


__all__ = ["SampleReport", "chain_start", "chain_step", "chain_sums", "partitioned_gibbs",
           "sample_part", "sample_part_mcsat"]
