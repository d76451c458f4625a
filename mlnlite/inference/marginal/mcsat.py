"""MC-SAT marginals (Poon and Domingos 2006) with SampleSAT (Wei, Erenrich and Selman 2004).

Every sample satisfies every hard clause and block: each chain starts in such a
state (:func:`~mlnlite.inference.marginal.common.hard_start`) and each step's
selection keeps the hard clauses, so SampleSAT only ends on states that satisfy
them. Negative-weight clauses are read as the conjunction of their negated
literals with weight ``|w|`` (see :mod:`mlnlite.inference.kernels.samplesat`).

Each SampleSAT call starts from a uniformly random state (``McsatOptions.restart``,
as Alchemy does): started from the current state, which satisfies the selection
already, SampleSAT stays near it, and near-deterministic models (transitivity
rules of weight 2-5) freeze: tested against exact marginals in
``tests/inference/test_near_deterministic.py``.

Defaults: 4 chains sampled until every R-hat is below 1.01, ESS >= 400, MCSE <= 0.005 (see
:mod:`mlnlite.inference.marginal.chains`); soft at-most-one cliques as single
factors (``McsatOptions.cliques``); SampleSAT makes ``max(100, free atoms)``
moves per sample, the free atoms being those the selection does not fix, a
WalkSAT move with probability 0.5 while unsatisfied (noise 0.5 inside it),
heat-bath annealing moves at temperature 0.5 otherwise; then one Gibbs sweep.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.arrays import kernel_blocks, kernel_net
from mlnlite.inference.budget import Budget
from mlnlite.inference.kernels.engine import make_state
from mlnlite.inference.kernels.engine import seed as seed_kernels
from mlnlite.inference.kernels.samplesat import STEP_PASSES, mcsat_chunk, selection_model
from mlnlite.inference.marginal.chains import check_chain_memory, run_chains, summarize_precision
from mlnlite.inference.marginal.common import engine_cliques, hard_start, sampling_network
from mlnlite.inference.marginal.gibbs import GibbsKernel
from mlnlite.inference.options import ChainOptions, GibbsOptions, McsatOptions
from mlnlite.inference.results import Marginals

# A chain's set-up (its SampleSAT and Gibbs states, each a pass over the literals and the
# occurrences) as a multiple of building the occurrence lists: measured 4.5-5.3x per
# chain on 10 M literals (trans150, bench/RESULTS.md session 6), rounded up.
CHAIN_SETUP_PER_NET = 8.0
# Passes over the clauses of setting up one engine state (make_state: the other
# atoms, then reset's two).
CHAIN_PASSES = 3


class McsatKernel:
    """One network's MC-SAT step, shared by :func:`mcsat` and :func:`sample_worlds`."""

    def __init__(self, network: GroundNetwork, options: McsatOptions | None = None,
                 net: tuple | None = None, factored: tuple | None = None) -> None:
        """Set up the steps of ``network`` (``net``: its kernel net, when the caller has it).

        With ``options.cliques`` the engine runs on the network without the pair
        clauses of its soft at-most-one cliques, which become clique factors
        (then a given ``net`` is not used). ``factored``: ``(network without the
        clique rows, cliques)`` when the caller chose the cliques itself (a part
        of a partitioned network: only clauses its boundary cannot change);
        ``options.cliques`` is then not read.
        """
        self.opts = options or McsatOptions()
        if factored is None:
            factored = sampling_network(network, self.opts.cliques)
        if factored[0] is not network:
            net = None
        network, self.cliques = factored
        self.network = network
        t_net = time.perf_counter()
        self.net = kernel_net(network) if net is None else net
        # The occurrence lists' pass, timed (0 when given): a chain's set-up is estimated
        # from it before the first chain starts (CHAIN_SETUP_PER_NET).
        self.net_seconds = time.perf_counter() - t_net if net is None else 0.0
        n = network.n_atoms
        # -1: per step, max(100, atoms the selection leaves free) (see mcsat_chunk).
        self.moves = -1 if self.opts.moves is None else int(self.opts.moves)
        walk = max(100, n) if self.moves < 0 else self.moves
        self.max_walk = 20 * walk if self.opts.max_walk is None else int(self.opts.max_walk)
        self.model = selection_model(
            np.where(network.hard, 0.0, network.weights), network.hard, self.cliques.weight
        )
        self.log = np.zeros(2 * max(walk, self.max_walk) + 2, dtype=np.int32)
        self.movable = np.zeros(n, dtype=np.int32)
        self.tally = np.zeros(2, dtype=np.int64)  # steps without a solution, moves
        self.steps = 0
        # The deadline the kernel's work cap follows (set by :func:`mcsat`), and the
        # kernel's measured work per second.
        self.budget: Budget | None = None
        self._rate: float | None = None
        self._none = np.zeros(0)
        self._scratch = np.zeros(n)
        self._free0 = np.zeros(0, np.int64)
        self._pairs0 = np.zeros((0, 2), np.int64)
        self._links0 = (np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.bool_),
                        np.zeros(0, np.bool_))
        self.gibbs = (
            GibbsKernel(network, GibbsOptions(), self.net, factored)
            if self.opts.gibbs_sweeps else None
        )

    def chain(self, truth: np.ndarray) -> tuple:
        """Return a chain ``(state, blocks, fallback, gibbs chain)`` at ``truth``.

        ``truth`` must satisfy every hard clause and block.
        """
        t0 = time.perf_counter()
        truth = np.ascontiguousarray(truth, dtype=np.bool_)
        blk = kernel_blocks(self.network, truth)
        cq = engine_cliques(self.network, self.cliques, soft=False)
        st = make_state(truth, np.zeros(self.network.n_clauses), self.net, cq)
        g = self.gibbs.chain(truth) if self.gibbs is not None else None
        if self._rate is None:
            # The first kernel call's work cap comes from this set-up's speed (its
            # states' passes over the clauses, about n_atoms moves each), so even the
            # first call ends near the deadline: one whole step of a large network
            # took seconds past it.
            passes = CHAIN_PASSES * (2 if g is not None else 1)
            self._rate = passes * (self.network.n_atoms + 1) / max(time.perf_counter() - t0,
                                                                   1e-6)
        return st, blk, np.zeros(len(truth), dtype=np.bool_), g

    def advance(self, chain: object, k: int, counts: np.ndarray | None) -> int:
        """Run ``k`` steps of ``chain``; add each sample to ``counts`` when given.

        Returns the steps made: fewer than ``k`` when :attr:`budget`'s deadline
        came first (the kernel's work cap, see :meth:`_work_budget`).

        A step is one MC-SAT step, then ``gibbs_sweeps`` Gibbs sweeps (with pair
        moves) from its state: both leave the distribution invariant, so their
        composition does too; MC-SAT crosses the near-deterministic barriers,
        the sweeps the many equally good states a strong unit and a soft
        at-most-one leave (UW-CSE's advisors), where MC-SAT's selection keeps
        every true atom true.
        """
        st, blk, fallback, g = chain  # type: ignore[misc]
        o = self.opts
        record = counts is not None
        out = counts if record else self._none
        if g is None:
            gst, gblk, sweeps = st, blk, 0
            gibbs = (self._free0, self._pairs0, self._links0, self._none)
        else:
            (gst, gblk), sweeps = g, o.gibbs_sweeps
            gk = self.gibbs
            gibbs = (gk.free, gk.pairs, gk.links, self._scratch)
        work = self._work_budget()
        t0 = time.perf_counter()
        done, spent = mcsat_chunk(
            self.net, st, blk, self.model, k, record, self.moves, o.p_walk, o.noise,
            o.temperature, out, self.log, o.restart, self.max_walk, fallback, self.movable,
            self.tally, gst, gblk, gibbs, sweeps, work,
        )
        seconds = time.perf_counter() - t0
        if spent > 0 and seconds > 1e-4:
            # Work per second of this network, remembered for the next call's cap.
            rate = spent / seconds
            self._rate = rate if self._rate is None else 0.5 * (self._rate + rate)
        self.steps += done
        return done

    def _work_budget(self) -> int:
        """Return the work cap of the next kernel call from the time left (-1: none).

        The first call, before the kernel's speed is known, gets one step's worth
        of moves; later ones the work the measured speed does in the time left.
        """
        budget = self.budget
        if budget is None or budget.deadline is None:
            return -1
        left = budget.remaining()
        if self._rate is None:
            return int(STEP_PASSES * self.network.n_atoms + 1 + self.max_walk
                       + max(self.moves, 100, self.network.n_atoms))
        return int(max(1.0, self._rate * left))

    @property
    def failed(self) -> int:
        """Steps whose SampleSAT walk reached no solution (the state was kept)."""
        return int(self.tally[0])

    @property
    def mean_moves(self) -> float:
        """SampleSAT moves per step so far (after reaching a solution)."""
        return float(self.tally[1]) / max(self.steps - self.failed, 1)


def mcsat(
    network: GroundNetwork,
    plan: ChainOptions | None = None,
    options: McsatOptions | None = None,
    budget: Budget | None = None,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
) -> Marginals:
    """Estimate marginals with MC-SAT.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    plan : ChainOptions, optional
        Chains, burn-in, fixed samples or sampling until R-hat < target.
    options : McsatOptions, optional
        SampleSAT settings.
    budget : Budget, optional
        Time limit and stop request.
    seed : int, default 0
        Seed of the kernels' generator.
    progress : callable, optional
        Called with the number of samples recorded after each batch.

    Returns
    -------
    Marginals
        Fractions of samples in which each atom was true; split R-hat per atom.
    """
    t0 = time.perf_counter()
    plan = plan or ChainOptions()
    budget = budget or Budget(None)
    check_chain_memory(network, plan, budget.max_memory, "MC-SAT", 2)
    seed_kernels(int(seed) % (2**32))
    kernel = McsatKernel(network, options)
    kernel.budget = budget
    run = run_chains(
        network.n_atoms, plan, budget,
        lambda i: kernel.chain(hard_start(kernel.network, kernel.net)),
        kernel.advance, progress, first_chain_seconds=CHAIN_SETUP_PER_NET * kernel.net_seconds,
    )
    probs = run.indicator_means() if network.n_atoms else np.zeros(0)
    stats: dict[str, object] = {
        "sampler": "mcsat",
        "samples": run.samples,
        "chains": run.sums.shape[0],  # fewer than asked when the time ran out first
        "burn_in": plan.burn_in,
        "moves_per_sample": kernel.moves if kernel.moves >= 0 else round(kernel.mean_moves, 1),
        "restart": kernel.opts.restart,
        "restart_failures": kernel.failed,
        "cliques": kernel.cliques.n_cliques,
        "clique_rows_replaced": len(kernel.cliques.covered),
        "stop_reason": run.stop_reason,
        # Atoms whose written probability is strictly between 0 and 1.
        "varied_atoms": int(((probs > 0.0) & (probs < 1.0)).sum()),
        "timed_out": run.stop_reason == "time limit",
        "interrupted": run.stop_reason == "interrupted",
        "seconds": time.perf_counter() - t0,
    }
    stats.update(summarize_precision(run, plan))
    return Marginals(probs, stats, run.r_hat)
