"""One memory budget for a whole command: grounding, inference and learning.

``--max-memory SIZE`` bounds the peak resident memory of the process. Each
stage that allocates in proportion to the network (the grounder's joins, the
samplers' chain states, the MAP integer program) estimates its bytes *before*
allocating and calls :func:`check_memory`, which compares what the process
holds now plus the estimate with the budget and, above it, raises
:class:`~mlnlite.errors.MemoryBudgetError` naming the stage, the estimate and
what to do instead. Without ``--max-memory`` the budget is what the process
holds plus 80% of the memory available when the check runs, so one command
never takes the whole machine.

The stages' bytes-per-unit constants are measured peaks (``bench/RESULTS.md``,
"Session 5: memory and time budgets"), rounded up.
"""

from __future__ import annotations

import math

from mlnlite.errors import MemoryBudgetError, SourceLocation

# The default budget: this share of the memory available when a check runs.
DEFAULT_MEMORY_SHARE = 0.8


def available_memory() -> float:
    """Return the bytes of memory available now (psutil), or infinity if unknown."""
    try:
        import psutil

        return float(psutil.virtual_memory().available)
    except Exception:  # psutil missing or unsupported platform: no memory bound
        return math.inf


def process_rss() -> float:
    """Return the resident bytes of this process now (0 when unknown)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            import os

            return float(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        try:
            import psutil

            return float(psutil.Process().memory_info().rss)
        except Exception:
            return 0.0


def format_bytes(n: float) -> str:
    """Return ``n`` bytes as ``1.5 GB``-style text."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def memory_limit(max_memory: float | None) -> tuple[float, str]:
    """Return the budget in bytes of peak resident memory and where it comes from."""
    if max_memory is not None:
        return float(max_memory), "the --max-memory budget"
    return process_rss() + DEFAULT_MEMORY_SHARE * available_memory(), (
        "80% of the memory available now")


def memory_headroom(max_memory: float | None) -> float:
    """Return the bytes the process may still allocate within the budget."""
    limit, _ = memory_limit(max_memory)
    return limit - process_rss()


def check_memory(
    need: float,
    max_memory: float | None,
    what: str,
    suggestion: str,
    location: SourceLocation | None = None,
) -> None:
    """Raise :class:`~mlnlite.errors.MemoryBudgetError` when ``need`` more bytes do not fit.

    Parameters
    ----------
    need : float
        The estimated bytes the stage will allocate on top of what the process holds.
    max_memory : float, optional
        The ``--max-memory`` budget in bytes (None: 80% of the memory available).
    what : str
        The stage, as the message names it ("MC-SAT's 4 chains").
    suggestion : str
        What the user can do instead.
    location : SourceLocation, optional
        The formula responsible, when one is.
    """
    limit, source = memory_limit(max_memory)
    held = process_rss()
    if held + need <= limit:
        return
    raise MemoryBudgetError(
        f"{what} would need about {format_bytes(need)} of memory on top of the "
        f"{format_bytes(held)} this process holds, above {source} ({format_bytes(limit)})",
        estimate=need, limit=limit, location=location, suggestion=suggestion,
    )


__all__ = [
    "DEFAULT_MEMORY_SHARE",
    "available_memory",
    "check_memory",
    "format_bytes",
    "memory_headroom",
    "memory_limit",
    "process_rss",
]
