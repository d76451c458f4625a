"""Where parts run: in this process, or on Ray actors (a local Ray or a cluster).

Each worker receives its parts once (:class:`~mlnlite.distributed.parts.PartNetwork`)
and keeps, beside each part, the part's *state* (a "slot": its chains' values,
count sums, a MAP state) for the whole run, so that a round sends only the
boundary values a part reads and receives only the values of its atoms that
other parts read (:meth:`RayExecutor.map` with ``stateful=True``). Learning's
objective shards and oracles use stateless calls (``stateful=False``).

A worker that dies is replaced: the new actor gets its parts again (from the
driver's object store), its slots from the last checkpoint (:meth:`RayExecutor.checkpoint`,
every few rounds: the slots fetched to the driver) and then every stateful call
it had completed since, in order, with the same inputs and seeds; the lost
calls are sent again. Calls are pure functions of a slot and their inputs, so
the replaced worker's state and answers are those of an undisturbed run. When
the restarts are used up, :class:`WorkerLostError` says so and the caller stops
with a partial result rather than presenting one as complete.

Parts are dealt to workers by their estimated cost (``cost``: literals plus
atoms; the longest first to the least loaded worker, colour by colour, so that
every colour of a round is shared out evenly), not by their number of atoms.

Actors are pooled: the next run in the same process (a notebook, the tests)
reuses them instead of starting processes again. A pooled actor keeps its CPU
reserved until Ray shuts down (``ray.shutdown()``, or the process ends).

The :class:`LocalExecutor` runs the same task functions in this process, in
the same order, for the tests and for a user without Ray: a partitioned run's
answer does not depend on where its parts ran.
"""

from __future__ import annotations

import copy
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mlnlite._sorted_sets import unique
from mlnlite.errors import MLNError

#: Bytes of the object store of a local Ray started here (small: parts are sent once).
LOCAL_OBJECT_STORE = 300 * 1024 * 1024

#: Rounds between checkpoints of the workers' slots (what a replaced worker restarts from;
#: the stateful calls since are replayed).
CHECKPOINT_ROUNDS = 50


class WorkerLostError(MLNError):
    """A Ray worker died more often than it may be restarted."""


_ROUND_FIELDS = ("sent", "received", "compute_seconds", "cpu_seconds", "critical_seconds",
                 "critical_cpu_seconds")


@dataclass
class Traffic:
    """Bytes sent to and received from workers, and the seconds workers computed.

    ``compute_seconds`` / ``cpu_seconds``: the tasks' wall and CPU (thread) time
    summed over workers. ``critical_seconds`` / ``critical_cpu_seconds``: per map
    (one colour of a round) the busiest worker's, summed over the maps: the time
    a round would take with free cores and free messages. CPU time does not grow
    when other jobs share the cores, so it measures the work, not the machine.
    """

    sent: int = 0
    received: int = 0
    setup_sent: int = 0  # the parts, sent once when the run starts
    checkpoint_received: int = 0  # slots fetched for checkpoints (part of ``received``)
    checkpoints: int = 0
    compute_seconds: float = 0.0
    cpu_seconds: float = 0.0
    critical_seconds: float = 0.0
    critical_cpu_seconds: float = 0.0
    tasks: int = 0
    per_round: list[dict[str, float]] = field(default_factory=list)

    def _now(self) -> tuple[float, ...]:
        return tuple(float(getattr(self, f)) for f in _ROUND_FIELDS)

    def add_map(self, per_worker: dict[int, tuple[float, float]]) -> None:
        """Add one map's per-worker ``(wall, cpu)`` seconds to the totals."""
        if not per_worker:
            return
        self.compute_seconds += sum(v[0] for v in per_worker.values())
        self.cpu_seconds += sum(v[1] for v in per_worker.values())
        self.critical_seconds += max(v[0] for v in per_worker.values())
        self.critical_cpu_seconds += max(v[1] for v in per_worker.values())

    def begin_rounds(self) -> None:
        """Count what was sent since the last round (a run's start states) as setup.

        Called again when a run moves its parts to another partition (partitioned
        MAP's phases): the new parts' start states are setup too, not a round's.
        """
        self.setup_sent += self.sent - getattr(self, "_sent_mark", 0)
        self._start = self._now()

    def close_round(self, wall: float) -> None:
        """Record this round's totals (since the previous round or setup) and its wall time."""
        before = getattr(self, "_start", (0.0,) * len(_ROUND_FIELDS))
        now = self._now()
        row: dict = {f: n - b for f, n, b in zip(_ROUND_FIELDS, now, before, strict=True)}
        row.update(wall_seconds=wall, cum=now)
        self.per_round.append(row)
        self._start = now
        self._sent_mark = self.sent

    def rounds_summary(self) -> dict[str, float]:
        """Return mean bytes and seconds per round."""
        if not self.per_round:
            return {}
        k = len(self.per_round)

        def mean(f: str) -> float:
            return sum(r[f] for r in self.per_round) / k

        return {
            "min_wall_seconds_per_round": min(r["wall_seconds"] for r in self.per_round),
            "bytes_per_round": sum(r["sent"] + r["received"] for r in self.per_round) / k,
            "compute_seconds_per_round": mean("compute_seconds"),
            "cpu_seconds_per_round": mean("cpu_seconds"),
            "critical_seconds_per_round": mean("critical_seconds"),
            "critical_cpu_seconds_per_round": mean("critical_cpu_seconds"),
            "wall_seconds_per_round": mean("wall_seconds"),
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
    """The parts of one worker, their slots (per-part state) and the task functions on them."""

    def __init__(self, parts: Sequence[Any] = ()) -> None:
        """Keep ``parts`` (a list of :class:`~mlnlite.distributed.parts.PartNetwork`)."""
        self.load(parts)

    def load(self, parts: Sequence[Any]) -> int:
        """Replace the parts held (a pooled actor starting a new run); return their number."""
        self.parts = {p.part: p for p in parts}
        self.slots: dict[int, dict[str, Any]] = {}
        return len(self.parts)

    def run(self, fn: Callable[..., Any], part: int, *args: Any) -> tuple[Any, tuple]:
        """Return ``(fn(part network, *args), (wall seconds, CPU seconds))``."""
        t0, c0 = time.perf_counter(), time.thread_time()
        out = fn(self.parts.get(part), *args)
        return out, (time.perf_counter() - t0, time.thread_time() - c0)

    def step(self, fn: Callable[..., Any], part: int, *args: Any) -> tuple[Any, tuple]:
        """Return ``(fn(part network, its slot, *args), (wall, CPU seconds))``.

        ``fn`` may change the slot (the part's state kept here between calls).
        """
        t0, c0 = time.perf_counter(), time.thread_time()
        out = fn(self.parts.get(part), self.slots.setdefault(part, {}), *args)
        return out, (time.perf_counter() - t0, time.thread_time() - c0)

    def replay(self, slots: dict[int, dict[str, Any]] | None,
               calls: Sequence[tuple[Callable[..., Any], int, tuple]]) -> int:
        """Set the slots to a checkpoint's and re-run stateful calls in order (a replacement)."""
        # A deep copy: arrays read from Ray's object store are read-only views.
        self.slots = copy.deepcopy(slots or {})
        for fn, part, args in calls:
            self.step(fn, part, *args)
        return len(calls)

    def get_slots(self) -> dict[int, dict[str, Any]]:
        """Return the slots (a checkpoint)."""
        return self.slots

    def pid(self) -> int:
        """Return the worker's process id (tests kill it)."""
        return os.getpid()


def deal(parts: Sequence[Any], n_workers: int, colour: np.ndarray | None = None) -> np.ndarray:
    """Return the worker of every part: by cost, longest first to the least loaded, per colour.

    A part's cost is its ``cost`` attribute (estimated work per call: literals plus
    atoms of a part, nonzeros of a shard), else its ``n_inner``. Within a colour
    (the parts that run at the same time) each part goes to the worker with the
    least cost of that colour so far, ties to the one with the least cost overall:
    the greedy longest-processing-time rule, within 4/3 of the best split.
    """
    n = len(parts)
    col = np.zeros(n, np.int64) if colour is None else np.asarray(colour, np.int64)
    cost = np.array([float(getattr(p, "cost", p.n_inner)) for p in parts])
    owner = np.zeros(n, np.int64)
    total = np.zeros(n_workers)
    for c in unique(col):
        members = np.flatnonzero(col == c)
        members = members[np.argsort(-cost[members], kind="stable")]
        load = np.zeros(n_workers)
        for p in members:
            w = int(np.lexsort((np.arange(n_workers), total, load))[0])
            owner[p] = w
            load[w] += cost[p]
            total[w] += cost[p]
    return owner


class LocalExecutor:
    """Runs every part's tasks in this process, one after the other."""

    name = "local"

    def __init__(self, parts: Sequence[Any], workers: int = 1) -> None:
        """Hold ``parts``; ``workers`` is recorded only (tasks run sequentially)."""
        self.worker = PartWorker(parts)
        self.n_workers = 1
        self.traffic = Traffic()

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple[int, tuple]],
            poll: Callable[[], bool] | None = None, stateful: bool = False) -> list[Any]:
        """Return ``fn(part, *args)`` per call in order; ``stateful``: ``fn(part, slot, *args)``."""
        out = []
        run = self.worker.step if stateful else self.worker.run
        busy = [0.0, 0.0]
        for part, args in calls:
            res, (sec, cpu) = run(fn, part, *args)
            busy[0] += sec
            busy[1] += cpu
            self.traffic.tasks += 1
            out.append(res)
        self.traffic.add_map({0: (busy[0], busy[1])} if calls else {})
        return out

    def checkpoint(self) -> None:
        """Count the checkpoint; nothing to keep: this process does not lose its slots."""
        self.traffic.checkpoints += 1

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
        """Start (or join) Ray and place ``parts`` on ``workers`` actors (see :func:`deal`).

        ``max_restarts``: how often a dead actor is replaced and its calls sent
        again before :class:`WorkerLostError`.
        """
        ray = start_ray(address, workers)
        self.ray = ray
        if workers is None:
            workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        n = max(1, min(int(workers), len(parts)))
        self.n_workers = n
        self.max_restarts = int(max_restarts)
        self.owner = deal(parts, n, colour)
        # Restarts are done here, not by Ray's max_restarts: a new actor gets the
        # parts again from the references kept below, its slots from the last
        # checkpoint and the stateful calls completed since (``_log``), in order.
        self._remote = _remote_worker(ray)
        self.traffic = Traffic()
        self.restarts = [0] * n
        self._checkpoint: list[dict[int, dict[str, Any]] | None] = [None] * n
        self._log: list[list[tuple[Callable[..., Any], int, tuple]]] = [[] for _ in range(n)]
        # Actors outlive a run (starting one costs seconds: a process importing numba and
        # the kernels): the next run in this process loads its parts into the same ones.
        pool = _POOL.setdefault("actors", [])
        while len(pool) < n:
            pool.append(self._remote.remote())
        self.actors = pool[:n]
        # The parts stay referenced here for the run: a replacement actor reads them again.
        self._part_refs = []
        for w in range(n):
            mine = [parts[p] for p in np.flatnonzero(self.owner == w)]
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

    def _replace(self, w: int, err: BaseException) -> None:
        """Start a new actor for worker ``w``: its parts, last checkpoint and calls since."""
        ray = self.ray
        while True:
            if self.restarts[w] >= self.max_restarts:
                raise WorkerLostError(
                    f"Ray worker {w + 1} of {self.n_workers} died and was "
                    f"restarted {self.restarts[w]} times already "
                    f"({type(err).__name__}); the run stops",
                    suggestion="look at the worker's log (ray logs) for an "
                    "out-of-memory kill; give the workers more memory or "
                    "use smaller parts",
                )
            self.restarts[w] += 1
            self.actors[w] = self._remote.remote(self._part_refs[w])
            _POOL["actors"][w] = self.actors[w]
            if self._checkpoint[w] is None and not self._log[w]:
                return
            try:
                ray.get(self.actors[w].replay.remote(self._checkpoint[w], self._log[w]))
                return
            except ray.exceptions.RayActorError as again:
                err = again

    def map(self, fn: Callable[..., Any], calls: Sequence[tuple[int, tuple]],
            poll: Callable[[], bool] | None = None, stateful: bool = False) -> list[Any]:
        """Return ``fn(part, *args)`` for every ``(part, args)``, run on the parts' actors.

        ``stateful``: call ``fn(part, slot, *args)`` where ``slot`` is the part's
        state kept on its worker (calls on one part must not share a map). ``poll``
        is called while waiting; when it returns True the results not yet in are
        given up (``None`` in their place). A call whose actor died is sent again
        to a replacement (at most ``max_restarts`` per worker).
        """
        ray = self.ray
        # ref -> (call index, worker, the worker's restarts when sent)
        info: dict[Any, tuple[int, int, int]] = {}
        out: list[Any] = [None] * len(calls)
        busy: dict[int, tuple[float, float]] = {}  # worker -> (wall, CPU) seconds of this map

        def submit(i: int) -> None:
            part, args = calls[i]
            w = int(self.owner[part])
            self.traffic.sent += _nbytes(args)
            actor = self.actors[w]
            ref = (actor.step if stateful else actor.run).remote(fn, part, *args)
            info[ref] = (i, w, self.restarts[w])

        def accept(ref: Any) -> BaseException | None:
            """Take a finished call's result; return the error instead if its actor died."""
            i, w, _ = info[ref]
            try:
                res, (sec, cpu) = ray.get(ref)
            except ray.exceptions.RayActorError as err:
                return err
            del info[ref]
            if stateful:
                self._log[w].append((fn, calls[i][0], calls[i][1]))
            self.traffic.received += _nbytes(res)
            b = busy.get(w, (0.0, 0.0))
            busy[w] = (b[0] + sec, b[1] + cpu)
            self.traffic.tasks += 1
            out[i] = res
            return None

        for i in range(len(calls)):
            submit(i)
        pending = list(info)
        while pending:
            done, pending = ray.wait(pending, num_returns=len(pending), timeout=0.05)
            for ref in done:
                err = accept(ref) if ref in info else None
                if err is None:
                    continue
                # The actor died. Its calls that finished before are kept (and logged,
                # so that the replacement replays them), the others sent again.
                _, w, gen = info[ref]
                lost = [r for r, (_, ww, g) in info.items() if ww == w and g == gen]
                failed = [info.pop(r)[0] for r in lost if accept(r) is not None]
                if gen == self.restarts[w]:
                    self._replace(w, err)
                for i in sorted(failed):
                    submit(i)
                pending = list(info)
            if pending and poll is not None and poll():
                break
        self.traffic.add_map(busy)
        return out

    def checkpoint(self) -> None:
        """Fetch every worker's slots to the driver (a replacement starts from them)."""
        ray = self.ray
        for w in range(self.n_workers):
            while True:
                try:
                    slots = ray.get(self.actors[w].get_slots.remote())
                    break
                except ray.exceptions.RayActorError as err:
                    self._replace(w, err)
            size = _nbytes(slots)
            self.traffic.received += size
            self.traffic.checkpoint_received += size
            self._checkpoint[w] = slots
            self._log[w] = []
        self.traffic.checkpoints += 1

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
        self._checkpoint = []
        self._log = []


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


__all__ = ["CHECKPOINT_ROUNDS", "LOCAL_OBJECT_STORE", "LocalExecutor", "PartWorker",
           "RayExecutor", "Traffic", "WorkerLostError", "deal", "default_workers",
           "make_executor", "start_ray", "warm_workers"]
