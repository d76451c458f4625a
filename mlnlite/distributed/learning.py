"""Pseudo-likelihood weight learning with the objective's shards on workers.

The weighted pseudo-log-likelihood (:class:`~mlnlite.learning.pll.PseudoLikelihood`)
is a sum over terms (one per free atom or block of every training database).
The driver grounds the training databases and builds the move matrix as the
single-process learner does, cuts it into shards of whole terms (``shards``,
default one per worker; the term weights, one over the number of terms of each
predicate in each database, are computed before cutting, so cutting changes
nothing) and sends each shard to a worker once. At every L-BFGS-B evaluation
the driver sends the weight vector, each worker returns its shard's value and
gradient, and the driver sums them and steps; the prior, the optimiser and its
settings are those of :class:`~mlnlite.learning.learner.GenerativeLearner`, so
the weights equal the single-process learner's up to the rounding of the sum.

Communication per evaluation: the weight vector out and one value plus one
gradient back per shard (``8 * (n_clauses + 1)`` bytes each way per worker).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mlnlite._sorted_sets import unique
from mlnlite.distributed.workers import ExecutorLearner
from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning.learner import GenerativeLearner
from mlnlite.learning.pll import PseudoLikelihood


@dataclass(frozen=True, eq=False)
class Shard:
    """Some whole terms of the pseudo-likelihood (an executor's "part")."""

    part: int
    pll: PseudoLikelihood

    @property
    def n_inner(self) -> int:
        """Moves in the shard (its size, for placing shards on workers)."""
        return int(len(self.pll.move_term))

    @property
    def cost(self) -> int:
        """Estimated work of an evaluation: the move matrix's nonzeros (for dealing)."""
        return int(self.pll.D.nnz)

    @property
    def nbytes(self) -> int:
        """Bytes of the shard's arrays."""
        d = self.pll.D
        return int(d.data.nbytes + d.indices.nbytes + d.indptr.nbytes
                   + self.pll.move_term.nbytes + self.pll.term_weight.nbytes)


def shard_objective(pll: PseudoLikelihood, n_shards: int) -> list[Shard]:
    """Cut ``pll`` into ``n_shards`` pieces of whole terms with about equal moves."""
    moves = len(pll.move_term)
    n_shards = max(1, min(int(n_shards), max(moves, 1)))
    # Cut points at term boundaries nearest to equal shares of the moves.
    starts = np.flatnonzero(np.r_[True, pll.move_term[1:] != pll.move_term[:-1]]) if moves \
        else np.zeros(1, np.int64)
    want = np.linspace(0, moves, n_shards + 1)[1:-1]
    cuts = unique(np.r_[0, starts[np.clip(np.searchsorted(starts, want), 0,
                                               len(starts) - 1)], moves])
    out = []
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:], strict=True)):
        out.append(Shard(k, PseudoLikelihood(
            D=pll.D[int(a):int(b)], move_term=pll.move_term[int(a):int(b)],
            term_weight=pll.term_weight, n_origins=pll.n_origins,
            constant=pll.constant if k == 0 else 0.0,
        )))
    if not out:
        out.append(Shard(0, pll))
    return out


def shard_value_and_grad(shard: Shard, w: np.ndarray) -> tuple[float, np.ndarray]:
    """Return the shard's pseudo-log-likelihood and gradient at ``w`` (runs on a worker)."""
    return shard.pll.value_and_grad(w)


class ShardedPseudoLikelihood:
    """The pseudo-likelihood evaluated as the sum of its shards on an executor."""

    def __init__(self, shards: list[Shard], executor: Any, n_origins: int) -> None:
        """Evaluate ``shards`` on ``executor`` (local or Ray)."""
        self.shards = shards
        self.executor = executor
        self.n_origins = n_origins
        self.evaluations = 0

    def value_and_grad(self, w: np.ndarray) -> tuple[float, np.ndarray]:
        """Return the summed value and gradient at ``w``."""
        w = np.asarray(w, dtype=np.float64)
        res = self.executor.map(shard_value_and_grad, [(s.part, (w,)) for s in self.shards])
        self.evaluations += 1
        value = 0.0
        grad = np.zeros(self.n_origins)
        for v, g in res:  # in shard order: the same sum every time
            value += v
            grad += g
        return value, grad

    def value(self, w: np.ndarray) -> float:
        """Return the summed value at ``w``."""
        return self.value_and_grad(w)[0]


class DistributedGenerativeLearner(ExecutorLearner, GenerativeLearner):
    """:class:`~mlnlite.learning.learner.GenerativeLearner` with its objective on workers.

    Parameters
    ----------
    backend : {"ray", "local"}, default "ray"
        Ray actors (a local Ray unless ``address``), or this process (tests).
    workers : int, optional
        Ray actors (default: the CPUs of the Ray cluster).
    address : str, optional
        A Ray cluster's address.
    shards : int, optional
        Pieces of the objective (default: one per worker).
    max_restarts : int, default 2
        Restarts of a dead worker before the fit stops
        (:class:`~mlnlite.distributed.workers.WorkerLostError`).
    query_predicates, prior_mean, prior_stddev, no_prior, equal_predicate_weight
        As in :class:`~mlnlite.learning.learner.GenerativeLearner`.
    max_iter, conv_thresh, time_limit, add_unit_clauses, multiple_databases
        As in :class:`~mlnlite.learning.learner.GenerativeLearner`.
    learn_hard, verbose, max_memory
        As in :class:`~mlnlite.learning.learner.GenerativeLearner`.
    """

    _owner = "DistributedGenerativeLearner"

    def __init__(
        self,
        *,
        backend: str = "ray",
        workers: int | None = None,
        address: str | None = None,
        shards: int | None = None,
        max_restarts: int = 2,
        query_predicates: Sequence[str] | None = None,
        prior_mean: float = 0.0,
        prior_stddev: float | None = None,
        no_prior: bool = False,
        equal_predicate_weight: bool = True,
        max_iter: int = 10000,
        conv_thresh: float = 1e-5,
        time_limit: float | None = None,
        add_unit_clauses: bool = True,
        multiple_databases: bool = False,
        learn_hard: bool = False,
        verbose: bool = False,
        max_memory: float | None = None,
    ) -> None:
        super().__init__(
            query_predicates=query_predicates, prior_mean=prior_mean,
            prior_stddev=prior_stddev, no_prior=no_prior,
            equal_predicate_weight=equal_predicate_weight, max_iter=max_iter,
            conv_thresh=conv_thresh, time_limit=time_limit, add_unit_clauses=add_unit_clauses,
            multiple_databases=multiple_databases, learn_hard=learn_hard, verbose=verbose,
            max_memory=max_memory,
        )
        self.backend = backend
        self.workers = workers
        self.address = address
        self.shards = shards
        self.max_restarts = max_restarts

    def _objective(self, networks: list[GroundNetwork], n: int,
                   moves: Sequence[Any]) -> ShardedPseudoLikelihood:
        from mlnlite.distributed.workers import make_executor

        full = super()._objective(networks, n, moves)
        n_shards = self.shards or (self.workers or 2)
        shards = shard_objective(full, n_shards)
        executor = make_executor(self.backend, shards, workers=self.workers,
                                 address=self.address, max_restarts=self.max_restarts)
        self.executor_ = executor
        self.n_shards_ = len(shards)
        return ShardedPseudoLikelihood(shards, executor, n)


__all__ = ["DistributedGenerativeLearner", "Shard", "ShardedPseudoLikelihood",
           "shard_objective", "shard_value_and_grad"]
