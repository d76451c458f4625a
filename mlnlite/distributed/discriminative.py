"""Discriminative weight learning with each training database's moments on a worker.

The moments of the clause counts (:class:`~mlnlite.learning.oracles.Moments`:
mean, covariance, log-likelihood) are sums over the training databases, so each
database's network is sent to a worker once (a :class:`DatabasePart`) and, per
oracle call, the driver sends the weights (and, when sampling, the chain's start
state, its seeds and the seconds left) and receives that database's moments. The
driver sums them in database order and runs the optimiser of
:class:`~mlnlite.learning.learner.DiscriminativeLearner` unchanged.

Same weights as one process: the exact oracle's moments are the same sums
(rounding aside); the sampling oracle gives database ``i`` the seeds the
single-process :class:`~mlnlite.learning.oracles.SamplingOracle` gives it (one
seed per piece of samples, the databases in order: see
:meth:`~mlnlite.learning.oracles.SamplingOracle.draws`) and continues its chain
from the state the previous call ended in, which the driver keeps. Tasks are
stateless (the chain state travels), so a lost worker's call is re-sent with the
same inputs and gives the same answer. When the time limit cuts a call short the
samples drawn depend on timing, in one process as here.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mlnlite.distributed.workers import ExecutorLearner
from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning.counts import check_labels, true_counts
from mlnlite.learning.exact import DEFAULT_MAX_WORLDS, log2_worlds
from mlnlite.learning.learner import DiscriminativeLearner
from mlnlite.learning.oracles import ExactOracle, Moments, SamplingOracle


@dataclass(eq=False)
class DatabasePart:
    """One training database's network (an executor's "part"); its oracle is built on the worker."""

    part: int
    net: GroundNetwork
    cache: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def n_inner(self) -> int:
        """Atoms of the network (its size, for placing parts on workers)."""
        return int(self.net.n_atoms)

    @property
    def cost(self) -> int:
        """Estimated work of a call: the network's literals plus atoms (for dealing).

        A sampler's sweep visits every literal, and so does counting the worlds.
        """
        return int(len(self.net.clause_lits) + self.net.n_atoms)

    @property
    def nbytes(self) -> int:
        """Bytes of the network's arrays."""
        return int(sum(v.nbytes for v in vars(self.net).values() if isinstance(v, np.ndarray)))

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the worker's cached oracle (it is rebuilt where it is needed)."""
        return {"part": self.part, "net": self.net, "cache": {}}


def _exact(part: DatabasePart, n_origins: int, max_worlds: int) -> ExactOracle:
    if "exact" not in part.cache:
        part.cache["exact"] = ExactOracle([part.net], n_origins, max_worlds=max_worlds)
    return part.cache["exact"]


def exact_moments(part: DatabasePart, w: np.ndarray, n_origins: int,
                  max_worlds: int) -> Moments:
    """Return the database's exact moments at ``w`` (runs on a worker)."""
    return _exact(part, n_origins, max_worlds).moments(w)


def exact_map_counts(part: DatabasePart, w: np.ndarray, n_origins: int,
                     max_worlds: int) -> np.ndarray:
    """Return the counts of a most probable world of the database (runs on a worker)."""
    return _exact(part, n_origins, max_worlds).map_counts(w)


def sampled_moments(part: DatabasePart, w: np.ndarray, start: np.ndarray, seed: int,
                    deadline_epoch: float, n_origins: int, n_samples: int, sampler: str,
                    max_steps: int) -> tuple[Moments, np.ndarray, int, float]:
    """Sample the database at ``w`` from ``start`` with seeds after ``seed`` (runs on a worker).

    Returns the moments, the chain's last state, the seeds used and the seconds
    spent sampling. ``deadline_epoch`` is the driver's deadline as a
    ``time.time()`` reading (a wall clock, which the machines of a cluster share
    to within their clock synchronisation, unlike ``perf_counter``), so a task
    that waited for its worker gets only the time that is left.
    """
    key = f"sampling:{n_samples}:{sampler}:{max_steps}"
    if key not in part.cache:
        part.cache[key] = SamplingOracle([part.net], n_origins, n_samples=n_samples,
                                         sampler=sampler, max_steps=max_steps)
    oracle: SamplingOracle = part.cache[key]
    oracle.seed = int(seed)
    oracle._starts[0] = np.asarray(start, dtype=bool).copy()
    oracle.deadline = np.inf if not np.isfinite(deadline_epoch) else \
        time.perf_counter() + (deadline_epoch - time.time())
    oracle.sample_seconds = 0.0
    mom = oracle.moments(w)
    return mom, oracle._starts[0], oracle.seed - int(seed), oracle.sample_seconds


def sampled_map_counts(part: DatabasePart, w: np.ndarray, n_origins: int) -> np.ndarray:
    """Return the counts of the MAP state :func:`mlnlite.inference.map_state` finds (worker)."""
    from mlnlite.inference import map_state

    res = map_state(part.net.with_origin_weights(w))
    return true_counts(part.net, np.asarray(res.state, dtype=bool), n_origins)


class DistributedOracle:
    """An exact or sampling oracle whose per-database moments are computed on an executor.

    Parameters
    ----------
    networks : sequence of GroundNetwork
        Training networks (``truth`` on every atom).
    n_origins : int
        Number of first-order clauses.
    executor_factory : callable
        ``executor_factory(parts)`` returns the executor (local or Ray) holding the parts.
    exact : bool
        Enumerate (:class:`~mlnlite.learning.oracles.ExactOracle`) or sample.
    max_worlds, n_samples, sampler, seed, max_steps
        As in the single-process oracles.
    """

    def __init__(self, networks: Sequence[GroundNetwork], n_origins: int,
                 executor_factory: Any, *, exact: bool,
                 max_worlds: int = DEFAULT_MAX_WORLDS, n_samples: int = 100,
                 sampler: str = "mcsat", seed: int = 0, max_steps: int = 2_000_000) -> None:
        """Check the labels, send every database to the executor once."""
        self.n_origins = n_origins
        self.exact = bool(exact)
        self.max_worlds = int(max_worlds)
        self.deadline = np.inf
        self.sample_seconds = 0.0
        labels = [check_labels(n, what=f"training database {i + 1}")
                  for i, n in enumerate(networks)]
        self.observed = sum((true_counts(n, x, n_origins) for n, x in
                             zip(networks, labels, strict=True)), np.zeros(n_origins))
        # The driver's copy plans the seeds (it never samples).
        self._plan = None if exact else SamplingOracle(
            networks, n_origins, n_samples=n_samples, sampler=sampler, seed=seed,
            max_steps=max_steps)
        self._starts = [x.copy() for x in labels]
        self.seed = int(seed)
        self.n_samples, self.sampler, self.max_steps = int(n_samples), sampler, int(max_steps)
        self.parts = [DatabasePart(i, net) for i, net in enumerate(networks)]
        self.executor = executor_factory(self.parts)

    def moments(self, w: np.ndarray) -> Moments:
        """Return the moments at ``w``, summed over the databases in order."""
        w = np.asarray(w, dtype=np.float64)
        if self.exact:
            res = self.executor.map(exact_moments, [
                (p.part, (w, self.n_origins, self.max_worlds)) for p in self.parts])
            moms = list(res)
        else:
            assert self._plan is not None
            self._plan.deadline = self.deadline
            first, calls = self.seed, []
            epoch = time.time() + (self.deadline - time.perf_counter()) \
                if np.isfinite(self.deadline) else np.inf
            for p in self.parts:
                calls.append((p.part, (w, self._starts[p.part], first, epoch, self.n_origins,
                                       self.n_samples, self.sampler, self.max_steps)))
                first += self._plan.draws(p.part)
            moms = []
            used = 0
            for p, (mom, last, n_seeds, seconds) in zip(
                    self.parts, self.executor.map(sampled_moments, calls), strict=True):
                self._starts[p.part] = last
                used += n_seeds
                self.sample_seconds += seconds
                moms.append(mom)
            # Uncut calls use the planned seeds, as one process would; cut ones use fewer.
            self.seed += used
        mean = np.zeros(self.n_origins)
        cov = np.zeros((self.n_origins, self.n_origins))
        ll = 0.0
        for m in moms:
            mean += m.mean
            cov += m.cov
            ll += m.log_likelihood
        return Moments(mean, cov, float(ll), exact=self.exact)

    def map_counts(self, w: np.ndarray) -> np.ndarray:
        """Return the summed counts of the databases' MAP states."""
        w = np.asarray(w, dtype=np.float64)
        if self.exact:
            res = self.executor.map(exact_map_counts, [
                (p.part, (w, self.n_origins, self.max_worlds)) for p in self.parts])
        else:
            res = self.executor.map(sampled_map_counts, [
                (p.part, (w, self.n_origins)) for p in self.parts])
        return sum(res, np.zeros(self.n_origins))


class DistributedDiscriminativeLearner(ExecutorLearner, DiscriminativeLearner):
    """:class:`~mlnlite.learning.learner.DiscriminativeLearner` with its oracle on workers.

    Parameters
    ----------
    backend : {"ray", "local"}, default "ray"
        Ray actors (a local Ray unless ``address``), or this process (tests).
    workers : int, optional
        Ray actors (default: the CPUs of the Ray cluster; never more than databases).
    address : str, optional
        A Ray cluster's address.
    max_restarts : int, default 2
        Restarts of a dead worker before the fit stops
        (:class:`~mlnlite.distributed.workers.WorkerLostError`).
    **kwargs
        As in :class:`~mlnlite.learning.learner.DiscriminativeLearner`.
    """

    _owner = "DistributedDiscriminativeLearner"

    def __init__(self, *, backend: str = "ray", workers: int | None = None,
                 address: str | None = None, max_restarts: int = 2, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.backend = backend
        self.workers = workers
        self.address = address
        self.max_restarts = max_restarts

    def _oracle(self, networks: list[GroundNetwork], n: int) -> DistributedOracle:
        from mlnlite.distributed.workers import make_executor

        use_exact = self.counts == "exact"
        if self.counts == "auto":
            limit = np.log2(self.max_worlds)
            use_exact = all(log2_worlds(net).max(initial=0.0) <= limit for net in networks)

        def factory(parts: list[DatabasePart]) -> Any:
            ex = make_executor(self.backend, parts, workers=self.workers,
                               address=self.address, max_restarts=self.max_restarts)
            self.executor_ = ex
            return ex

        oracle = DistributedOracle(
            networks, n, factory, exact=use_exact, max_worlds=self.max_worlds,
            n_samples=self.n_samples, sampler="gibbs" if self.counts == "gibbs" else "mcsat",
            seed=self.seed)
        self.n_parts_ = len(oracle.parts)
        return oracle


def _full_signature() -> inspect.Signature:
    """Return the keyword arguments of both constructors (read by get_params and repr)."""
    base = inspect.signature(DiscriminativeLearner.__init__)
    own = [p for p in inspect.signature(DistributedDiscriminativeLearner.__init__)
           .parameters.values() if p.kind is p.KEYWORD_ONLY]
    return base.replace(parameters=[*base.parameters.values(), *own])


DistributedDiscriminativeLearner.__init__.__signature__ = _full_signature()  # type: ignore[attr-defined]


__all__ = ["DatabasePart", "DistributedDiscriminativeLearner", "DistributedOracle",
           "exact_map_counts", "exact_moments", "sampled_map_counts", "sampled_moments"]
