"""Where parts run: in this process, or on Ray actors (a local Ray or a cluster).

Each worker receives its parts once (:class:`~mlnlite.distributed.parts.PartNetwork`)
and afterwards only the small per-round inputs (boundary values, the part's
current state); a task is a pure function of what it receives, so a worker
that dies is restarted by Ray (its parts are re-sent from the driver's object
store by re-running the actor's constructor) and the task retried with the
same inputs and seed, giving the same answer. When the retries are used up,
:class:`WorkerLostError` says so and the caller stops with a partial result rather
than presenting one as complete.

Actors are pooled: the next run in the same process (a notebook, the tests)
reuses them instead of starting processes again. A pooled actor keeps its CPU
reserved until Ray shuts down (``ray.shutdown()``, or the process ends).

The :class:`LocalExecutor` runs the same task functions in this process, in
the same order, for the tests and for a user without Ray: a partitioned run's
answer does not depend on where its parts ran.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mlnlite.errors import MLNError

#: Bytes of the object store of a local Ray started here (small: parts are sent once).
LOCAL_OBJECT_STORE = 300 * 1024 * 1024


class WorkerLostError(MLNError):
    """A Ray worker died more often than it may be restarted."""


@dataclass
class Traffic:
    """Bytes sent to and received from workers, and the seconds workers computed."""

    sent: int = 0
    received: int = 0
    setup_sent: int = 0  # the parts, sent once when the run starts
    compute_seconds: float = 0.0
    tasks: int = 0
    per_round: list[dict[str, float]] = field(default_factory=list)

    def close_round(self, wall: float) -> None:
        """Record this round's totals (since the previous call) and its wall time."""
        before = self.per_round[-1]["cum"] if self.per_round else (0, 0, 0.0)
        sent0, recv0, comp0 = before  # type: ignore[misc]
        self.per_round.append({
            "sent": self.sent - sent0, "received": self.received - recv0,
            "compute_seconds": self.compute_seconds - comp0, "wall_seconds": wall,
            "cum": (self.sent, self.received, self.compute_seconds),  # type: ignore[dict-item]
        })

    def rounds_summary(self) -> dict[str, float]:
        """Return mean bytes and seconds per round."""
        if not self.per_round:
            return {}
        k = len(self.per_round)
        return {
            "min_wall_seconds_per_round": min(r["wall_seconds"] for r in self.per_round),
            "bytes_per_round": sum(r["sent"] + r["received"] for r in self.per_round) / k,
            "compute_seconds_per_round": sum(r["compute_seconds"] for r in self.per_round) / k,
            "wall_seconds_per_round": sum(r["wall_seconds"] for r in self.per_round) / k,
        }


def _nbytes(obj: Any) -> int:
    if isinstance(obj, np.ndarray):
        return int(obj.nbytes)
    if isinstance(obj, (tuple, list)):
        return sum(_nbytes(o) for o in obj)
    if isinstance(obj, dict):
        return sum(_nbytes(o) for o in obj.values())
    return 8


class PartWorker:
    """The parts of one worker and the task functions it runs on them."""

    def __init__(self, parts: Sequence[Any] = ()) -> None:
        """Keep ``parts`` (a list of :class:`~mlnlite.distributed.parts.PartNetwork`)."""
        self.parts = {p.part: p for p in parts}

    def load(self, parts: Sequence[Any]) -> int:
        """Replace the parts held (a pooled actor starting a new run); return their number."""
        self.parts = {p.part: p for p in parts}
        return len(self.parts)

    def run(self, fn: Callable[..., Any], part: int, *args: Any) -> tuple[Any, float]:
        """Return ``(fn(part network, *args), seconds)``."""
        t0 = time.perf_counter()
        out = fn(self.parts.get(part), *args)
        return out, time.perf_counter() - t0

    def pid(self) -> int:
        """Return the worker's process id (tests kill it)."""
        return os.getpid()


class LocalExecutor:
    """Runs every part's tasks in this process, one after the other."""

    name = "local"

    def __init__(self, parts: Sequence[Any], workers: int = 1) -> None:
        """Hold ``parts``; ``workers`` is recorded only (tasks run sequentially)."""
        self.worker = PartWorker(parts)
        self.n_workers = 1
        self.traffic = Traffic()

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple[int, tuple]],
            poll: Callable[[], bool] | None = None) -> list[Any]:
        """Return ``fn(part, *args)`` for every ``(part, args)`` (in order)."""
        out = []
        for part, args in calls:
            res, sec = self.worker.run(fn, part, *args)
            self.traffic.compute_seconds += sec
            self.traffic.tasks += 1
            out.append(res)
        return out

    def close(self) -> None:
        """Nothing to release."""


class ExecutorLearner:
    """Mixin of the learners whose objective or oracle runs on an executor (``executor_``).

    After a fit, successful or not, the executor is closed and its traffic kept in
    ``traffic_``: actor handles are not part of a fitted learner.
    """

    def _fit(self, *args: Any, **kwargs: Any) -> None:
        try:
            super()._fit(*args, **kwargs)  # type: ignore[misc]
        finally:
            executor = getattr(self, "executor_", None)
            if executor is not None:
                self.traffic_ = executor.traffic
                executor.close()
                self.executor_ = None


def start_ray(address: str | None = None, workers: int | None = None) -> Any:
    """Return the ``ray`` module, initialised: the cluster at ``address`` or a local Ray.

    A local Ray gets ``workers`` CPUs (default: this machine's), no dashboard and
    a small object store (:data:`LOCAL_OBJECT_STORE`). An already initialised
    Ray (a notebook's, the tests') is used as it is.
    """
    try:
        import ray
    except ImportError:
        raise MLNError(
            "--backend ray needs Ray: pip install 'mlnlite[ray]' (or pip install ray)"
        ) from None
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        try:
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=workers or os.cpu_count() or 1,
                         object_store_memory=LOCAL_OBJECT_STORE, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as err:
            where = f"the Ray cluster at {address}" if address else "a local Ray"
            raise MLNError(
                f"could not start {where}: {err}",
                suggestion="check the address (ray status on the head node prints it) "
                "or leave --address out for a local Ray",
            ) from None
    return ray


class RayExecutor:
    """Runs parts on Ray actors, one CPU each; each actor owns a fixed set of parts."""

    name = "ray"

    def __init__(self, parts: Sequence[Any], workers: int | None = None,
                 address: str | None = None, colour: np.ndarray | None = None,
                 max_restarts: int = 2) -> None:
        """Start (or join) Ray and place ``parts`` on ``workers`` actors.

        Parts are dealt out colour by colour, largest first, so that every colour
        of a round gives each worker a share. ``max_restarts``: how often a dead
        actor is restarted and its task retried before :class:`WorkerLostError`.
        """
        ray = start_ray(address, workers)
        self.ray = ray
        if workers is None:
            workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        n = max(1, min(int(workers), len(parts)))
        self.n_workers = n
        self.max_restarts = int(max_restarts)
        col = np.zeros(len(parts), np.int64) if colour is None else np.asarray(colour)
        sizes = np.array([p.n_inner for p in parts])
        order = np.lexsort((-sizes, col))
        owner = np.empty(len(parts), np.int64)
        for k, p in enumerate(order):
            owner[p] = k % n
        self.owner = owner
        # Restarts are done here, not by Ray's max_restarts: a new actor gets the
        # parts again from the references kept below and the lost calls are re-sent.
        self._remote = _remote_worker(ray)
        self.traffic = Traffic()
        self.restarts = [0] * n
        # Actors outlive a run (starting one costs seconds: a process importing numba and
        # the kernels): the next run in this process loads its parts into the same ones.
        pool = _POOL.setdefault("actors", [])
        while len(pool) < n:
            pool.append(self._remote.remote())
        self.actors = pool[:n]
        # The parts stay referenced here for the run: a replacement actor reads them again.
        self._part_refs = []
        for w in range(n):
            mine = [parts[p] for p in np.flatnonzero(owner == w)]
            self.traffic.setup_sent += sum(p.nbytes for p in mine)
            self._part_refs.append(ray.put(mine))
        try:
            ray.get([a.load.remote(ref) for a, ref in zip(self.actors, self._part_refs,
                                                          strict=True)])
        except ray.exceptions.RayActorError:
            # A pooled actor died between runs: start this run with fresh ones.
            for w in range(n):
                self.actors[w] = self._remote.remote(self._part_refs[w])
            pool[:n] = self.actors

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple[int, tuple]],
            poll: Callable[[], bool] | None = None) -> list[Any]:
        """Return ``fn(part, *args)`` for every ``(part, args)``, run on the parts' actors.

        ``poll`` is called while waiting; when it returns True the results not yet
        in are given up (``None`` in their place). A call whose actor died is sent
        again to a new actor (at most ``max_restarts`` new actors per worker).
        """
        ray = self.ray
        generation = list(self.restarts)
        # ref -> (call index, worker, the worker's generation when sent)
        info: dict[Any, tuple[int, int, int]] = {}

        def submit(i: int) -> None:
            part, args = calls[i]
            w = int(self.owner[part])
            self.traffic.sent += _nbytes(args)
            ref = self.actors[w].run.remote(fn, part, *args)
            info[ref] = (i, w, generation[w])

        for i in range(len(calls)):
            submit(i)
        out: list[Any] = [None] * len(calls)
        pending = list(info)
        while pending:
            done, pending = ray.wait(pending, num_returns=len(pending), timeout=0.05)
            for ref in done:
                i, w, gen = info.pop(ref)
                try:
                    res, sec = ray.get(ref)
                except ray.exceptions.RayActorError as err:
                    if gen == generation[w]:  # the first loss seen on this actor
                        if self.restarts[w] >= self.max_restarts:
                            raise WorkerLostError(
                                f"Ray worker {w + 1} of {self.n_workers} died and was "
                                f"restarted {self.restarts[w]} times already "
                                f"({type(err).__name__}); the run stops",
                                suggestion="look at the worker's log (ray logs) for an "
                                "out-of-memory kill; give the workers more memory or "
                                "use smaller parts",
                            ) from None
                        self.restarts[w] += 1
                        generation[w] += 1
                        self.actors[w] = self._remote.remote(self._part_refs[w])
                        _POOL["actors"][w] = self.actors[w]
                    submit(i)
                    pending = list(info)
                    continue
                self.traffic.received += _nbytes(res)
                self.traffic.compute_seconds += sec
                self.traffic.tasks += 1
                out[i] = res
            if pending and poll is not None and poll():
                break
        return out

    def pids(self) -> list[int]:
        """Return the actors' process ids."""
        return [int(p) for p in self.ray.get([a.pid.remote() for a in self.actors])]

    def close(self) -> None:
        """Release this run's parts; the actors stay in the pool for the next run."""
        try:
            self.ray.get([a.load.remote([]) for a in self.actors])
        except self.ray.exceptions.RayActorError:
            _POOL.pop("actors", None)
        self.actors = []
        self._part_refs = []


# The pooled actors of this process, valid while the Ray instance they run on lives.
_POOL: dict[str, list[Any]] = {}


def _remote_worker(ray: Any) -> Any:
    """Return the remote actor class, and empty the pool if Ray was restarted since."""
    node = ray.get_runtime_context().get_job_id()
    if _POOL.get("job") != [node]:
        _POOL.clear()
        _POOL["job"] = [node]
    return ray.remote(num_cpus=1, max_restarts=0)(PartWorker)


def _warm_task(kind: str) -> int:
    """Load the kernels a run will call (numba's cache) on a worker; return its pid."""
    from mlnlite.grounding.network import GroundNetwork

    net = GroundNetwork.from_clauses(3, [([1, -2], 1.0), ([2, 3], 0.5)], blocks=[[0, 1]])
    if kind == "map":
        from mlnlite.inference.map.walksat import solve_walksat

        solve_walksat(net, max_flips=10)
    else:
        from mlnlite.inference.marginal.gibbs import GibbsKernel

        kernel = GibbsKernel(net)
        kernel.advance(kernel.chain(kernel.network.atom_block() == 0), 1, None)
    return os.getpid()


def warm_workers(kind: str, workers: int | None = None, address: str | None = None) -> int:
    """Start Ray and the pooled actors and load the kernels there; return the actors started.

    Called before a default deadline starts (starting processes and loading compiled
    kernels is not inference, as :func:`mlnlite.inference.marginal.warm_up` in one
    process). ``kind``: ``"map"`` or ``"marginal"``.
    """
    ray = start_ray(address, workers)
    remote = _remote_worker(ray)
    n = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    pool = _POOL.setdefault("actors", [])
    while len(pool) < n:
        pool.append(remote.remote())
    try:
        ray.get([a.run.remote(lambda _p, k: _warm_task(k), -1, kind) for a in pool[:n]])
    except ray.exceptions.RayActorError:
        _POOL.pop("actors", None)
    return n


def default_workers(backend: str, workers: int | None, address: str | None) -> int:
    """Return ``workers``, or the CPUs of the Ray cluster (``backend="ray"``), or 2 (local)."""
    if workers is not None:
        return int(workers)
    if backend != "ray":
        return 2
    ray = start_ray(address, None)
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def make_executor(backend: str, parts: Sequence[Any], *, workers: int | None = None,
                  address: str | None = None, colour: np.ndarray | None = None,
                  max_restarts: int = 2) -> LocalExecutor | RayExecutor:
    """Return the executor of ``backend`` (``"local"`` or ``"ray"``) over ``parts``."""
    if backend == "ray":
        return RayExecutor(parts, workers, address, colour, max_restarts)
    if backend == "local":
        return LocalExecutor(parts, workers or 1)
    raise MLNError(f"unknown backend {backend!r}: expected 'local' or 'ray'")


__all__ = ["LOCAL_OBJECT_STORE", "LocalExecutor", "PartWorker", "RayExecutor", "Traffic",
           "WorkerLostError", "default_workers", "make_executor", "start_ray", "warm_workers"]
