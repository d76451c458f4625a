"""Local-search state on disk, for networks on disk: the process's memory bounded.

The kernels' state has a few arrays per clause (signed weights, true-literal
counts, the costly list and its positions) and two per occurrence (the clause
weight and, for two-literal clauses, the other atom): about 24 bytes per
clause plus 12 per literal, 7.6 GB at 10^8 three-literal clauses. For a
network on disk (:class:`~mlnlite.grounding.network_file.DiskNetwork`) a
:class:`StateFiles` backs those arrays with files in a scratch directory
beside the network (sparse files: zero pages cost nothing), mapped shared.
The kernels see ordinary arrays of the same types and contents, so every
result is the in-memory state's, bit for bit (``tests/inference/test_disk_state.py``).

What bounds memory is :meth:`StateFiles.release`, called between kernel
chunks: once the process's resident set passes the budget, the resident pages
of every mapping (the network's and the state's) are dropped from the process
(``madvise(MADV_DONTNEED)``). They stay in the page cache, dirty state pages
included (a shared mapping's pages are the page cache's; the kernel writes
them back), so the next touch is a minor fault, not a disk read, while the
machine has memory to spare; per-atom arrays stay anonymous and resident.
A pass over every clause would touch all its pages before the next check, so
over a disk network the state's set-up runs in pieces
(``kernels.engine.make_state(between=release)``: weight copy, partner array,
``reset``) and a Gibbs sweep in pieces of free atoms
(``GibbsKernel.SWEEP_PIECE``), the same arrays and the same draws as one call.

MaxWalkSAT and Gibbs (its own sweeps, not MC-SAT's) build over a network on
disk a *compact* state over a copy of its clauses in atom order
(:mod:`mlnlite.inference.disk_order`): weight codes, one true-literal count
per clause and no per-occurrence arrays (~28 bytes a two-literal clause of
working set instead of ~100 with the network's pages), and a flip's clauses
on a few pages, so a walk whose state fits the budget does not re-fault.

MC-SAT's SampleSAT state is not file-backed: one MC-SAT step is a single
kernel call that redraws every clause's selection, resets the state and walks,
so all of the state's pages are touched inside the step whether they are
anonymous or file pages; file-backing would not lower the step's peak, only
cutting the step into pieces would (not done). Its chain memory check counts
that state as RAM.

A store's folder holds an ``owner`` file (pid and start time). It is removed
by :meth:`StateFiles.close`, by exit handlers (normal exit or an exception),
and on SIGTERM (a handler installed while stores are live, where the process
had none; the process then still dies of the signal); after a SIGKILL the
next store made in the same directory removes it (:func:`remove_stale`).
"""

from __future__ import annotations

import mmap
import os
import shutil
import signal
import tempfile
import threading
import weakref
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mlnlite.grounding.memory import process_rss

# Headroom kept under the budget: pages a chunk may touch before the next check.
HEADROOM_BYTES = 256 * 2**20
# The budget of inference over a network on disk when a caller names none
# (set by the front door from ``--max-memory``; None: the grounder's default).
_budget: list[float | None] = [None]


def set_memory_budget(max_memory: float | None) -> None:
    """Set the resident-set budget of inference over networks on disk (None: the default)."""
    _budget[0] = None if max_memory is None else float(max_memory)


OWNER_FILE = "owner"


def _start_time(pid: int) -> str | None:
    """Return process ``pid``'s start time (clock ticks since boot), None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # Field 22, counted after the command name (which may hold spaces) closes.
    return stat.rsplit(")", 1)[1].split()[19]


def _owner_tag() -> str:
    pid = os.getpid()
    return f"{pid} {_start_time(pid) or '?'}\n"


def remove_stale(directory: str | os.PathLike[str] | None) -> list[Path]:
    """Remove the ``mlnlite-state-*`` folders in ``directory`` whose owner process is gone.

    A process killed by SIGKILL (or the OOM killer) cannot remove its scratch
    folder, which can hold gigabytes of state; the next store made in the same
    directory removes it. The owner is the pid and start time written in the
    folder's ``owner`` file (a pid reused by another process has another start
    time); a folder without one (being made this instant, or written by an
    older version) is left alone. Returns the folders removed.
    """
    where = Path(tempfile.gettempdir() if directory is None else directory)
    removed = []
    for d in where.glob("mlnlite-state-*"):
        try:
            pid_text, start = (d / OWNER_FILE).read_text().split()
            pid = int(pid_text)
        except (OSError, ValueError):
            continue
        alive = _start_time(pid)
        if alive is not None and (start == "?" or alive == start):
            continue
        shutil.rmtree(d, ignore_errors=True)
        removed.append(d)
    return removed


# Live stores' folders, removed by a SIGTERM that would otherwise end the process
# without running exit handlers; the handler the process had is restored after.
_live: dict[int, weakref.finalize] = {}
_previous_sigterm: list[object] = []


def _on_sigterm(signum: int, frame: object) -> None:
    for fin in list(_live.values()):
        fin()
    _live.clear()
    previous = _previous_sigterm.pop() if _previous_sigterm else signal.SIG_DFL
    signal.signal(signal.SIGTERM, previous)  # type: ignore[arg-type]
    if callable(previous):
        previous(signum, frame)
    else:
        os.kill(os.getpid(), signal.SIGTERM)  # die of the signal, as without us


def _watch_sigterm() -> None:
    # Only where the process has no handler of its own, and from the main thread
    # (Python accepts handlers there only).
    if _previous_sigterm or threading.current_thread() is not threading.main_thread():
        return
    current = signal.getsignal(signal.SIGTERM)
    if current is not signal.SIG_DFL:
        return
    _previous_sigterm.append(current)
    signal.signal(signal.SIGTERM, _on_sigterm)


def _unwatch_sigterm() -> None:
    if _live or not _previous_sigterm:
        return
    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGTERM) is _on_sigterm:
        signal.signal(signal.SIGTERM, _previous_sigterm.pop())  # type: ignore[arg-type]


def _remove(path: str, key: int) -> None:
    _live.pop(key, None)
    shutil.rmtree(path, ignore_errors=True)


class StateFiles:
    """File-backed arrays for a kernel state, and the release of resident pages.

    ``alloc(shape, dtype)`` returns a zeroed array mapped from a new file in
    ``directory`` (a fresh ``mlnlite-state-*`` folder, removed by :meth:`close`).
    ``release()`` drops the resident pages of these maps and of ``others``
    (the network's memory maps) when the resident set is above
    ``max_memory - HEADROOM_BYTES``; it returns whether it did.
    """

    def __init__(self, directory: str | os.PathLike[str] | None, max_memory: float,
                 others: tuple[np.ndarray, ...] = ()) -> None:
        remove_stale(directory)
        self.dir = Path(tempfile.mkdtemp(prefix="mlnlite-state-", dir=directory))
        (self.dir / OWNER_FILE).write_text(_owner_tag())
        # Removed by close(), else when the store is collected, the process exits
        # (normally or by an exception) or gets SIGTERM; after a SIGKILL, by the
        # next store made in the same directory (remove_stale).
        key = id(self)
        self._cleanup = weakref.finalize(self, _remove, str(self.dir), key)
        _live[key] = self._cleanup
        _watch_sigterm()
        self.max_memory = float(max_memory)
        self.others: list[np.memmap] = [m for m in others if isinstance(m, np.memmap)]
        self.maps: list[np.memmap] = []
        self.kept: list[np.memmap] = []
        self.releases = 0
        self._n = 0

    def alloc(self, shape: int | tuple[int, ...], dtype: object) -> np.ndarray:
        """Return a zeroed file-backed array (a plain ``ndarray`` view of the map)."""
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        if int(np.prod(shape)) == 0:
            return np.zeros(shape, dtype=dtype)
        self._n += 1
        m = np.memmap(self.dir / f"a{self._n}.bin", dtype=dtype, mode="w+", shape=shape)
        self.maps.append(m)
        return m.view(np.ndarray)

    def alloc_kept(self, shape: int | tuple[int, ...], dtype: object) -> np.ndarray:
        """Return a zeroed file-backed array that :meth:`renew` keeps (e.g. the weights)."""
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        if int(np.prod(shape)) == 0:
            return np.zeros(shape, dtype=dtype)
        self._n += 1
        m = np.memmap(self.dir / f"k{self._n}.bin", dtype=dtype, mode="w+", shape=shape)
        self.kept.append(m)
        return m.view(np.ndarray)

    def per_clause(self, n: int, fill: Callable[[int, int], np.ndarray],
                   chunk: int = 1 << 22) -> np.ndarray:
        """Return a kept float64 array of ``n`` values, ``fill(lo, hi)`` giving each piece.

        Pieces of ``chunk`` with :meth:`release` between them: a per-clause
        array (the search weights) made without holding it, or one pass's
        pages, in RAM.
        """
        out = self.alloc_kept(n, np.float64)
        for lo in range(0, n, chunk):
            out[lo:lo + chunk] = fill(lo, min(lo + chunk, n))
            self.release()
        return out

    def release(self, force: bool = False) -> bool:
        """Drop the maps' resident pages if the resident set is near the budget."""
        if not force and process_rss() < self.max_memory - HEADROOM_BYTES:
            return False
        for m in (*self.others, *self.kept, *self.maps):
            mm = getattr(m, "_mmap", None)
            if mm is not None and hasattr(mm, "madvise"):
                mm.madvise(mmap.MADV_DONTNEED)
        self.releases += 1
        return True

    def renew(self) -> None:
        """Forget the arrays made so far and remove their files (for a new state)."""
        self.maps.clear()
        for f in self.dir.glob("a*.bin"):
            f.unlink()  # a map still referenced stays valid: the file lives until unmapped

    def close(self) -> None:
        """Unmap the files and remove the scratch directory."""
        self.maps.clear()
        self.kept.clear()
        self.others.clear()
        self._cleanup()
        _unwatch_sigterm()

    def __enter__(self) -> StateFiles:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def on_disk(network: object) -> bool:
    """Whether ``network`` is a network on disk whose kernel state is file-backed here."""
    has_file = bool(getattr(network, "path", None))
    return has_file and getattr(network, "occurrences", None) is not None


def state_files_for(network: object, max_memory: float | None = None,
                    directory: str | os.PathLike[str] | None = None) -> StateFiles | None:
    """Return file-backed state for a network on disk, or None for one in memory.

    The scratch directory is beside the network (where its owner put a big
    file, so there is room) unless ``directory`` is given; ``max_memory``
    defaults to :func:`set_memory_budget`'s, else the grounder's memory budget.
    """
    if not on_disk(network):
        return None
    path = network.path  # type: ignore[attr-defined]
    from mlnlite.grounding.grounder import default_memory_budget
    from mlnlite.grounding.network_file import network_maps

    if max_memory is None:
        max_memory = _budget[0]
    budget = default_memory_budget() if max_memory is None else float(max_memory)
    where = directory if directory is not None else Path(path).resolve().parent
    return StateFiles(where, budget, network_maps(network))


class ChunkSizer:
    """Flips (or sweeps) per kernel call so that a call takes about ``seconds``.

    Over a network on disk the resident set is checked between calls, so a
    call must not touch more than the headroom: short calls keep the check
    frequent whatever a flip costs on this model.
    """

    def __init__(self, limit: int, seconds: float = 0.02, start: int = 1000) -> None:
        self.limit = max(1, int(limit))
        self.seconds = seconds
        self.n = min(start, self.limit)

    def next(self) -> int:
        """Return the size of the next call."""
        return self.n

    def done(self, made: int, elapsed: float) -> None:
        """Adapt to the last call (``made`` units in ``elapsed`` seconds)."""
        if made <= 0:
            return
        rate = made / max(elapsed, 1e-6)
        self.n = int(min(self.limit, max(1, min(4 * self.n, rate * self.seconds))))


def disk_component_labels(network: object, store: StateFiles | None = None,
                          chunk_rows: int = 1 << 20,
                          stop: Callable[[], bool] | None = None) -> tuple[int, np.ndarray] | None:
    """Return :func:`mlnlite.grounding.components.component_labels` of a network on disk.

    The same labels (components numbered by their smallest atom, as SciPy's
    search numbers them), from a union-find over the memory-mapped clauses in
    chunks of ``chunk_rows``, per-atom memory only (SciPy's graph would take
    ~40 bytes per literal: 12 GB at 10^8 three-literal clauses); ``store``
    drops the map's pages between chunks when the budget is near. With
    ``stop`` (a deadline), None as soon as ``stop()`` is true between chunks.
    """
    from mlnlite.inference.kernels.components import labels_from_parents, union_rows

    n = int(network.n_atoms)  # type: ignore[attr-defined]
    if n == 0:
        return 0, np.zeros(0, dtype=np.int32)
    parent = np.arange(n, dtype=np.int32)
    ptr, lits = network.clause_ptr, network.clause_lits  # type: ignore[attr-defined]
    m = len(ptr) - 1
    for s in range(0, m, chunk_rows):
        if stop is not None and stop():
            return None
        e = min(s + chunk_rows, m)
        p = np.asarray(ptr[s:e + 1], dtype=np.int64)
        chunk = np.ascontiguousarray(lits[p[0]:p[-1]], dtype=np.int32)
        union_rows(parent, p - p[0], chunk, 0, e - s, True)  # offsets rebased to the chunk
        if store is not None:
            store.release()
    bptr = np.asarray(network.block_ptr, dtype=np.int64)  # type: ignore[attr-defined]
    batoms = np.ascontiguousarray(network.block_atoms, dtype=np.int32)  # type: ignore[attr-defined]
    union_rows(parent, bptr, batoms, 0, len(bptr) - 1, False)
    k, labels = labels_from_parents(parent)
    return int(k), labels


def select_rows(network: object, keep: Callable[[int, int, np.ndarray], np.ndarray],
                chunk: int = 1 << 22, max_memory: float | None = None) -> np.ndarray:
    """Return the clauses ``c`` (int64, ascending) that ``keep(lo, hi, sizes)`` selects.

    ``keep`` gets a clause range and its clauses' lengths and returns a boolean
    mask over the range. For a network on disk the range is a piece of
    ``chunk`` clauses, with the network's resident pages dropped between pieces
    once the process nears the budget; in memory one piece covers every clause.
    Element-wise masks select the same rows either way.
    """
    ptr = network.clause_ptr  # type: ignore[attr-defined]
    m = len(ptr) - 1
    if not on_disk(network):
        return np.flatnonzero(keep(0, m, np.diff(ptr))).astype(np.int64)
    from mlnlite.grounding.network_file import _drop_pages, network_maps

    budget = _budget[0] if max_memory is None else float(max_memory)
    if budget is None:
        from mlnlite.grounding.grounder import default_memory_budget

        budget = default_memory_budget()
    out = [np.zeros(0, np.int64)]
    for lo in range(0, m, chunk):
        hi = min(lo + chunk, m)
        out.append(np.flatnonzero(keep(lo, hi, np.diff(np.asarray(ptr[lo:hi + 1])))) + lo)
        if process_rss() >= budget - HEADROOM_BYTES:
            _drop_pages(*network_maps(network))  # type: ignore[arg-type]
    return np.concatenate(out).astype(np.int64)
