"""One time budget and one stop request shared by every solver of an inference call.

A :class:`Budget` holds the deadline of the whole call (``--time-limit`` bounds
all of inference, not each component or phase) and a stop flag that Ctrl-C
sets. Solvers poll :meth:`Budget.expired` between chunks of compiled work;
solvers that block inside a C library (RC2's SAT oracle, HiGHS) run in a worker
thread through :func:`run_interruptible`, which waits on the main thread (where
Python delivers signals) and calls the solver's own interrupt when the budget
runs out or a stop is requested. So an interrupted or timed-out call still
returns the best state found so far, marked as such.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

T = TypeVar("T")


class Budget:
    """A deadline (``None``: no limit) and a stop request, shared by the solvers of one call.

    Parameters
    ----------
    time_limit : float, optional
        Seconds from now; ``None`` means no deadline.
    default_later : bool, default False
        With no ``time_limit``: let the front door set its default deadline
        (scaled to the network it grounds) through :meth:`use_default`.
    """

    def __init__(self, time_limit: float | None = None, default_later: bool = False) -> None:
        self.start = time.perf_counter()
        self.deadline = None if time_limit is None else self.start + float(time_limit)
        self.default_later = bool(default_later and time_limit is None)
        self._stop = threading.Event()
        self._flags = {"interrupted": False}  # shared with child budgets
        # The memory budget of the call in bytes (``--max-memory``; None: 80% of the
        # memory available), read by the solvers that estimate their memory first
        # (:func:`mlnlite.grounding.memory.check_memory`).
        self.max_memory: float | None = None

    @property
    def interrupted(self) -> bool:
        """Whether :meth:`stop` was called (Ctrl-C), on this budget or a relative."""
        return self._flags["interrupted"]

    def child(self, seconds: float | None) -> Budget:
        """Return a budget ending in ``seconds`` or at this one's deadline, sharing its stop."""
        out = Budget(seconds)
        if self.deadline is not None:
            dl = self.deadline
            out.deadline = dl if out.deadline is None else min(out.deadline, dl)
        out._stop = self._stop
        out._flags = self._flags
        out.max_memory = self.max_memory
        return out

    def use_default(self, seconds: float | None) -> None:
        """Set the deadline to ``seconds`` from now if this budget waits for a default."""
        if self.default_later:
            self.default_later = False
            self.start = time.perf_counter()
            self.deadline = None if seconds is None else self.start + float(seconds)

    def elapsed(self) -> float:
        """Return seconds since the budget was made."""
        return time.perf_counter() - self.start

    def remaining(self) -> float:
        """Return the seconds left (``inf`` without a deadline, 0 once stopped)."""
        if self._stop.is_set():
            return 0.0
        if self.deadline is None:
            return float("inf")
        return max(0.0, self.deadline - time.perf_counter())

    def expired(self) -> bool:
        """Return whether the deadline passed or a stop was requested."""
        return self._stop.is_set() or (
            self.deadline is not None and time.perf_counter() >= self.deadline
        )

    @property
    def timed_out(self) -> bool:
        """Whether the deadline (not a stop request) ended the work."""
        return (
            not self.interrupted
            and self.deadline is not None
            and time.perf_counter() >= self.deadline
        )

    def stop(self) -> None:
        """Request every solver using this budget to stop (as on Ctrl-C)."""
        self._flags["interrupted"] = True
        self._stop.set()

    def slice(self, fraction: float, at_most: float | None = None) -> float | None:
        """Return ``fraction`` of the remaining seconds (capped), or ``at_most`` without a limit."""
        left = self.remaining()
        if left == float("inf"):
            return at_most
        part = left * fraction
        return part if at_most is None else min(part, at_most)

    @contextmanager
    def catch_sigint(self) -> Iterator[None]:
        """Turn the first Ctrl-C into :meth:`stop` while the block runs (main thread only).

        A second Ctrl-C raises :class:`KeyboardInterrupt` as usual.
        """
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum: int, frame: object) -> None:
            if self._stop.is_set():
                raise KeyboardInterrupt
            self.stop()

        previous = signal.signal(signal.SIGINT, handler)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)


def run_interruptible(
    work: Callable[[], T], budget: Budget | None, interrupt: Callable[[], None], poll: float = 0.05
) -> T:
    """Run ``work()`` in a worker thread; call ``interrupt()`` once when ``budget`` expires.

    The main thread waits in short joins, so a signal handler (Ctrl-C) runs
    promptly even while ``work`` is inside a C extension that released the GIL.
    Exceptions of ``work`` are re-raised here.
    """
    if budget is None:
        return work()
    out: dict[str, object] = {}

    def target() -> None:
        try:
            out["value"] = work()
        except BaseException as err:  # re-raised in the caller's thread
            out["error"] = err

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    fired = False
    while thread.is_alive():
        thread.join(poll)
        if not fired and budget.expired():
            fired = True
            interrupt()
    if "error" in out:
        raise out["error"]  # type: ignore[misc]
    return out["value"]  # type: ignore[return-value]


__all__ = ["Budget", "run_interruptible"]
