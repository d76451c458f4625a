"""Gibbs sampling marginals with blocks sampled jointly, several chains and R-hat.

Each chain starts in its own random state satisfying the hard clauses (see
:func:`~mlnlite.inference.marginal.common.hard_start`); hard clauses weigh
``1000 + 2 * sum |soft w|`` (``GibbsOptions.hard_weight``), so a move that
breaks one has probability ``exp(-H)`` = 0: the sampler targets the
distribution conditioned on them, but may mix poorly when they carve the space
into pieces, which the split R-hat of the shared chain loop
(:mod:`mlnlite.inference.marginal.chains`) reveals. Marginals are
Rao-Blackwellised (the average of each atom's conditional probability).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import kernel_blocks, kernel_net, soft_total
from mlnlite.inference.budget import Budget
from mlnlite.inference.disk_order import atom_ordered_net, weight_codes
from mlnlite.inference.disk_state import state_files_for
from mlnlite.inference.kernels.engine import make_state
from mlnlite.inference.kernels.engine import seed as seed_kernels
from mlnlite.inference.kernels.gibbs import (
    free_moves,
    gibbs_chunk,
    joint_buffer_size,
    joint_moves,
    pair_links,
)
from mlnlite.inference.marginal.chains import check_chain_memory, run_chains, summarize_precision
from mlnlite.inference.marginal.common import engine_cliques, hard_start, sampling_network
from mlnlite.inference.options import ChainOptions, GibbsOptions
from mlnlite.inference.results import Marginals


class GibbsKernel:
    """One network's Gibbs sweep, shared by :func:`gibbs` and :func:`sample_worlds`."""

    def __init__(self, network: GroundNetwork, options: GibbsOptions | None = None,
                 net: tuple | None = None, factored: tuple | None = None) -> None:
        """Set up the sweeps of ``network``.

        ``factored``: ``(network without the clique rows, cliques)`` when the
        caller has it (MC-SAT shares its own); else found here when
        ``options.cliques``. ``net`` is the kernel net of the network sampled.
        """
        opts = options or GibbsOptions()
        if opts.hard_weight is not None:
            hw = opts.hard_weight
        elif network.n_hard == 0:  # no hard clause to weigh: skip a pass over every weight
            hw = 1000.0
        else:
            hw = 1000.0 + 2.0 * soft_total(network)
        if factored is None:
            factored = sampling_network(network, opts.cliques)
        if factored[0] is not network:
            net = None  # (the kernel net given was the unfactored network's)
        network, self.cliques = factored
        self.network = network
        # A network on disk: chain states file-backed and compact over a copy of its
        # clauses in atom order (mlnlite.inference.disk_order), pages dropped between
        # pieces of a sweep once the process nears the memory budget (same results).
        self.store = state_files_for(network)
        self.order: np.ndarray | None = None
        # the network's own kernel net (hard_start's, whose weights are in its order)
        self.start_net = kernel_net(network) if net is None else net
        if self.store is None:
            self.net = self.start_net
            self.w: np.ndarray | tuple = np.where(network.hard, hw, network.weights).astype(
                np.float64)
        elif net is not None:  # the caller's net (MC-SAT's sweeps share it): a full state
            self.net = net
            self.w = self.store.per_clause(network.n_clauses, lambda lo, hi: np.where(
                network.hard[lo:hi], hw, network.weights[lo:hi]).astype(np.float64))
        else:  # the same values, as codes of the clauses in atom order
            store = self.store
            self.net, self.order = atom_ordered_net(network, store.alloc_kept, store.release)
            self.w = weight_codes(network.n_clauses, lambda lo, hi: np.where(
                network.hard[lo:hi], hw, network.weights[lo:hi]).astype(np.float64),
                self.order, store.alloc_kept, store.release)
        self.free = np.flatnonzero(network.atom_block() < 0).astype(np.int64)
        self.pairs = coupled_pairs(network, opts.pair_weight) if opts.pair_moves else np.zeros(
            (0, 2), np.int64)
        self.links = pair_links(self.net, self.pairs)
        self.rb = np.zeros(network.n_atoms)
        # The deadline sweeps are cut to (set by :func:`gibbs`), and the measured
        # seconds per sweep.
        self.budget: Budget | None = None
        self._sweep_seconds: float | None = None

    def chain(self, truth: np.ndarray) -> tuple:
        """Return a chain ``(state, blocks)`` at ``truth`` (hard part satisfied)."""
        truth = np.ascontiguousarray(truth, dtype=np.bool_)
        blk = kernel_blocks(self.network, truth)
        cq = engine_cliques(self.network, self.cliques, soft=True)
        if self.store is None:
            return make_state(truth, self.w, self.net, cq), blk
        st = make_state(truth, self.w, self.net, cq, alloc=self.store.alloc,
                        between=self.store.release, order=self.order)
        self.store.release(force=True)  # the set-up's pages out before the sweeps' arrays
        return st, blk

    def advance(self, chain: object, k: int, counts: np.ndarray | None) -> int:
        """Run ``k`` sweeps; with ``counts``, add values to it and conditionals to ``rb``.

        With a deadline (:attr:`budget`) the sweeps run in pieces sized by the
        measured seconds per sweep, and stop once the deadline is past, so a
        batch of sweeps over a large network does not overrun the time limit.
        Returns the sweeps made.
        """
        st, blk = chain  # type: ignore[misc]
        dummy = counts is None
        rb = np.zeros(self.network.n_atoms) if dummy else self.rb
        out = rb if dummy else counts
        budget = self.budget
        done = 0
        while done < k:
            piece = k - done
            if budget is not None and budget.deadline is not None:
                if done and budget.expired():
                    break
                if self._sweep_seconds is not None:
                    fit = int(budget.remaining() / max(self._sweep_seconds, 1e-9))
                    piece = max(1, min(piece, fit))
                else:
                    piece = 1
            t0 = time.perf_counter()
            if self.store is None:
                gibbs_chunk(self.net, st, blk, self.free, piece, not dummy, rb, out,
                            self.pairs, self.links)
            else:
                piece = 1
                self._sweep_in_pieces(st, blk, not dummy, rb, out)
            self._sweep_seconds = (time.perf_counter() - t0) / piece
            done += piece
        if self.store is not None:  # the sweeps' pages out before the caller's per-atom sums
            self.store.release(force=True)
        return done


    # Free atoms per kernel call of a sweep over a network on disk: the resident set is
    # checked between pieces, so one sweep's pages need not fit in the budget.
    SWEEP_PIECE = 1 << 18

    def _sweep_in_pieces(self, st: tuple, blk: tuple, record: bool, rb: np.ndarray,
                         out: np.ndarray) -> None:
        """One sweep as :func:`gibbs_chunk` makes it, its free moves in pieces (the same draws)."""
        free, step = self.free, self.SWEEP_PIECE
        for lo in range(0, len(free), step):
            free_moves(self.net, st, free[lo:lo + step], record, rb)
            self.store.release()  # type: ignore[union-attr]
        probs = np.empty(joint_buffer_size(blk, st))
        joint_moves(self.net, st, blk, record, rb, out, self.pairs, self.links, probs)
        self.store.release()  # type: ignore[union-attr]


def coupled_pairs(network: GroundNetwork, min_weight: float) -> np.ndarray:
    """Return the pairs of free atoms sharing a soft two-literal clause of ``|w| >= min_weight``."""
    from mlnlite.inference.disk_state import select_rows

    # (over a network on disk, in pieces: one pass's temporaries and pages not in RAM)
    two = select_rows(network, lambda lo, hi, sizes: ~network.hard[lo:hi] & (sizes == 2) & (
        np.abs(network.weights[lo:hi]) >= min_weight))
    if len(two) == 0:
        return np.zeros((0, 2), np.int64)
    starts = network.clause_ptr[two]
    a = np.abs(network.clause_lits[starts]).astype(np.int64) - 1
    b = np.abs(network.clause_lits[starts + 1]).astype(np.int64) - 1
    free = network.atom_block() < 0
    keep = free[a] & free[b]
    pairs = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)[keep], axis=0)
    return np.ascontiguousarray(pairs, dtype=np.int64)


def gibbs(
    network: GroundNetwork,
    plan: ChainOptions | None = None,
    options: GibbsOptions | None = None,
    budget: Budget | None = None,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
) -> Marginals:
    """Estimate marginals by Gibbs sampling (parameters as in MC-SAT's :func:`mcsat`).

    Returns
    -------
    Marginals
        Rao-Blackwellised marginals, split R-hat per atom (from sampled values).
    """
    t0 = time.perf_counter()
    plan = plan or ChainOptions()
    budget = budget or Budget(None)
    check_chain_memory(network, plan, budget.max_memory, "Gibbs sampling", 1)
    seed_kernels(int(seed) % (2**32))
    kernel = GibbsKernel(network, options)
    kernel.budget = budget
    run = run_chains(
        network.n_atoms, plan, budget,
        lambda i: kernel.chain(hard_start(kernel.network, kernel.start_net)),
        kernel.advance, progress,
    )
    probs = kernel.rb / max(run.samples, 1)
    stats: dict[str, object] = {
        "sampler": "gibbs",
        "samples": run.samples,
        "chains": run.sums.shape[0],  # fewer than asked when the time ran out first
        "burn_in": plan.burn_in,
        "stop_reason": run.stop_reason,
        # Atoms whose written probability is strictly between 0 and 1.
        "varied_atoms": int(((probs > 0.0) & (probs < 1.0)).sum()),
        "timed_out": run.stop_reason == "time limit",
        "interrupted": run.stop_reason == "interrupted",
        "seconds": time.perf_counter() - t0,
    }
    stats.update(summarize_precision(run, plan))
    return Marginals(probs, stats, run.r_hat)
