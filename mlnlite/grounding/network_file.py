"""The ground network on disk (``net.mlnnet``): memory-mapped arrays and a small header.

A ``.mlnnet`` is a directory: ``header.json`` (sizes, dtypes, the names of
predicates, constants and first-order clauses, statistics) and one raw
little-endian array file per :class:`~mlnlite.grounding.network.GroundNetwork`
array, plus the atom-to-clause incidence (``occ_ptr``, ``occ_clause``,
``occ_positive``) the local-search kernels read. :func:`open_network` maps
the files read-only (numpy memmaps) into a :class:`DiskNetwork`, which *is* a
``GroundNetwork``: every solver and sampler reads it unchanged, and the
operating system pages its arrays in and out; only per-atom state and the
solvers' own per-clause bookkeeping are allocated.

:class:`NetworkWriter` appends clause chunks as grounding streams them (the
network is never whole in memory) into a directory with a temporary name and
renames it to the final name only once every file and the header are
written and flushed: an interrupted write leaves a ``.partial-*`` directory
that :func:`open_network` never takes for a network.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from mlnlite.errors import MLNFileError
from mlnlite.grounding.network import FixedAtoms, GroundNetwork

FORMAT = "mlnlite-network"
VERSION = 1
HEADER = "header.json"
_CLAUSE_ARRAYS = {
    "clause_lits": np.int32,
    "weights": np.float64,
    "hard": np.bool_,
    "clause_origin": np.int32,
    "multiplicity": np.float64,
}
_ATOM_ARRAYS = {
    "atom_predicate": np.int32,
    "atom_args": np.int32,
    "is_query": np.bool_,
    "block_ptr": np.int64,
    "block_atoms": np.int32,
}


@dataclass(frozen=True, eq=False)
class DiskNetwork(GroundNetwork):
    """A :class:`GroundNetwork` whose arrays are memory-mapped from a ``.mlnnet`` directory.

    ``occurrences`` is the stored atom-to-clause CSR ``(occ_ptr, occ_clause,
    occ_positive)``, so the kernels need not build it in memory.
    """

    path: str = ""
    occurrences: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def satisfied(self, state: np.ndarray, chunk: int = 1 << 22) -> np.ndarray:
        """Return per clause whether ``state`` satisfies it, reading the clauses in chunks.

        The in-memory method's per-literal temporaries (~10 bytes a literal) would
        hold gigabytes at 10^8 clauses; here they are one chunk's, and the map's
        pages are dropped from the process after each chunk.
        """
        state = np.asarray(state, dtype=bool)
        n = self.n_clauses
        out = np.zeros(n, dtype=bool)
        for s in range(0, n, chunk):
            e = min(s + chunk, n)
            p = np.asarray(self.clause_ptr[s:e + 1], dtype=np.int64)
            lits = np.asarray(self.clause_lits[p[0]:p[-1]])
            if len(lits) == 0:
                continue
            lit_true = state[np.abs(lits) - 1] == (lits > 0)
            starts = np.minimum(p[:-1] - p[0], len(lits) - 1)
            out[s:e] = np.logical_or.reduceat(lit_true, starts) & (np.diff(p) > 0)
            _drop_pages(self.clause_lits, self.clause_ptr)
        return out

    @property
    def disk_bytes(self) -> int:
        """Bytes of the files on disk."""
        return sum(f.stat().st_size for f in Path(self.path).iterdir())


def _partial_name(path: Path) -> Path:
    return path.with_name(f"{path.name}.partial-{os.getpid()}")


class NetworkWriter:
    """Write a network to ``path`` in chunks; :meth:`close` makes it appear, complete.

    Use as a context manager: leaving it by an exception removes the partial
    directory and leaves any older network at ``path`` untouched.
    """

    def __init__(self, path: str | Path, incidence_bytes: float = 1 << 29) -> None:
        self.path = Path(path)
        # RAM for the incidence's slots, filled one range of atoms at a time (5 bytes a slot)
        self.incidence_bytes = float(incidence_bytes)
        self.tmp = _partial_name(self.path)
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.tmp.mkdir(parents=True)
        self._files = {
            name: (self.tmp / f"{name}.bin").open("wb") for name in _CLAUSE_ARRAYS
        }
        self._ptr = (self.tmp / "clause_ptr.bin").open("wb")
        self._ptr.write(np.zeros(1, np.int64).tobytes())
        self.n_clauses = 0
        self.nnz = 0
        self.max_atom = 0
        self._atom_counts = np.zeros(1, np.int64)  # literals per atom (index |lit|) so far
        self.closed = False

    def __enter__(self) -> NetworkWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is not None or not self.closed:
            self.abort()

    def add(self, lengths: np.ndarray | int, lits: np.ndarray, weights: np.ndarray,
            hard: np.ndarray, origin: np.ndarray, multiplicity: np.ndarray) -> None:
        """Append clauses: ``lengths[i]`` literals each, ``lits`` concatenated (signed, 1-based).

        ``lengths`` may be one int: every clause of the chunk has that many literals.
        """
        from mlnlite.grounding.incidence import count_atoms

        if np.ndim(lengths) == 0:
            n = len(weights)
            ptr = np.arange(1, n + 1, dtype=np.int64)
            ptr *= int(lengths)  # type: ignore[arg-type]
        else:
            n = len(lengths)  # type: ignore[arg-type]
            ptr = np.cumsum(np.asarray(lengths, np.int64))
        if n == 0:
            return
        ptr += self.nnz
        self._ptr.write(memoryview(ptr))
        lits = np.asarray(lits)
        arrays = {"clause_lits": lits, "weights": weights, "hard": hard,
                  "clause_origin": origin, "multiplicity": multiplicity}
        for name, arr in arrays.items():
            # little-endian, the header's dtype; written from the array's buffer (no copy)
            arr = np.ascontiguousarray(arr, np.dtype(_CLAUSE_ARRAYS[name]).newbyteorder("<"))
            self._files[name].write(memoryview(arr).cast("B"))
        self.n_clauses += n
        self.nnz = int(ptr[-1])
        if len(lits):
            # The incidence's counts, as we go (one pass that also finds the largest atom);
            # atoms beyond the counters are counted after they grow.
            top = int(count_atoms(lits, self._atom_counts, 0))
            if top >= len(self._atom_counts):
                old = len(self._atom_counts)
                grown = np.zeros(max(2 * old, top + 1), np.int64)
                grown[:old] = self._atom_counts
                self._atom_counts = grown
                count_atoms(lits, self._atom_counts, old)
            self.max_atom = max(self.max_atom, top)

    def close(self, atoms: GroundNetwork, extra_stats: dict[str, float] | None = None) -> Path:
        """Write the atom table (from ``atoms``), the incidence and the header; rename into place.

        ``atoms`` is a network whose atom arrays, blocks and names are this
        network's (its clauses are ignored).
        """
        for f in (*self._files.values(), self._ptr):
            f.flush()
            os.fsync(f.fileno())
            f.close()
        n_atoms = atoms.n_atoms
        if self.max_atom > n_atoms:
            raise ValueError("a clause refers to an atom beyond the atom table")
        for name, dtype in _ATOM_ARRAYS.items():
            _write(self.tmp / f"{name}.bin", np.ascontiguousarray(getattr(atoms, name), dtype))
        shapes = {"atom_args": list(atoms.atom_args.shape)}
        fixed = atoms.fixed_query
        if fixed is not None:
            _write(self.tmp / "fixed_predicate.bin", fixed.predicate.astype(np.int32))
            _write(self.tmp / "fixed_args.bin", fixed.args.astype(np.int32))
            _write(self.tmp / "fixed_value.bin", fixed.value.astype(np.bool_))
            shapes["fixed_args"] = list(fixed.args.shape)
        if atoms.truth is not None:
            _write(self.tmp / "truth.bin", atoms.truth.astype(np.int8))
        started = time.perf_counter()
        self._write_occurrences(n_atoms)
        stats = dict(atoms.stats)
        stats.update(extra_stats or {})
        stats["seconds_incidence"] = time.perf_counter() - started
        header = {
            "format": FORMAT, "version": VERSION, "complete": True,
            "n_atoms": n_atoms, "n_clauses": self.n_clauses, "nnz": self.nnz,
            "n_blocks": atoms.n_blocks, "n_fixed": 0 if fixed is None else len(fixed.value),
            "has_truth": atoms.truth is not None, "shapes": shapes,
            "predicate_names": list(atoms.predicate_names),
            "constant_names": [],  # written in chunks by _dump_header
            "origin_text": list(atoms.origin_text),
            "stats": {k: float(v) for k, v in stats.items()},
        }
        with (self.tmp / HEADER).open("w", encoding="utf-8") as fh:
            _dump_header(header, atoms.constant_names, fh)
            fh.flush()
            os.fsync(fh.fileno())
        if self.path.exists():
            old = self.path.with_name(f"{self.path.name}.old-{os.getpid()}")
            os.replace(self.path, old)
            os.replace(self.tmp, self.path)
            shutil.rmtree(old, ignore_errors=True) if old.is_dir() else old.unlink()
        else:
            os.replace(self.tmp, self.path)
        self.closed = True
        return self.path

    def _write_occurrences(self, n_atoms: int, chunk: int = 1 << 24) -> None:
        # A counting sort in compiled passes over the literals on disk (counts per atom,
        # then each literal placed at its atom's next slot, clauses in order; see
        # grounding.incidence). The slots are filled one range of atoms at a time in a
        # buffer of `incidence_bytes` and written sequentially: random writes into a
        # mapped output file fault in every page again after each chunk's pages are
        # dropped, which cost more than re-reading the literals once per range.
        from mlnlite.grounding.incidence import place_atom_range

        counts = np.zeros(n_atoms + 1, dtype=np.int64)  # counted as clauses were added
        counts[:min(len(self._atom_counts), n_atoms + 1)] = self._atom_counts[:n_atoms + 1]
        occ_ptr = np.cumsum(counts)  # occ_ptr[a]: literals of atoms before a (a = |lit| - 1)
        del counts
        _write(self.tmp / "occ_ptr.bin", occ_ptr.astype(np.int64))
        span = max(int(self.incidence_bytes // 5), 1)  # 4 + 1 bytes a slot
        ptr = _map(self.tmp / "clause_ptr.bin", np.int64, (self.n_clauses + 1,))  # searches
        with (self.tmp / "occ_clause.bin").open("wb") as fc, \
                (self.tmp / "occ_positive.bin").open("wb") as fp:
            a0 = 0
            while a0 < n_atoms and self.nnz:
                lo = int(occ_ptr[a0])
                a1 = int(np.searchsorted(occ_ptr, lo + span, side="right")) - 1
                a1 = min(max(a1, a0 + 1), n_atoms)
                hi = int(occ_ptr[a1])
                occ_clause = np.empty(hi - lo, np.int32)
                occ_pos = np.empty(hi - lo, np.bool_)
                fill = occ_ptr[a0:a1] - lo
                c = 0
                while c < self.n_clauses:
                    lit0 = int(ptr[c])
                    e = int(np.searchsorted(ptr, lit0 + chunk, side="right")) - 1
                    e = min(max(e, c + 1), self.n_clauses)
                    p = self._read("clause_ptr", np.int64, c, e + 1)
                    lits = self._read("clause_lits", np.int32, lit0, int(p[-1]))
                    place_atom_range(p, lits, c, lit0, a0, a1, fill, occ_clause, occ_pos)
                    _drop_pages(ptr)
                    c = e
                fc.write(memoryview(occ_clause))
                fp.write(memoryview(occ_pos.view(np.uint8)))
                del occ_clause, occ_pos
                a0 = a1
            for fh in (fc, fp):
                fh.flush()
                os.fsync(fh.fileno())

    def _read(self, name: str, dtype: Any, start: int, stop: int) -> np.ndarray:
        """Elements ``start:stop`` of an array file, read (not mapped: no page faults)."""
        out = np.empty(stop - start, dtype)
        with (self.tmp / f"{name}.bin").open("rb") as fh:
            fh.seek(start * out.itemsize)
            fh.readinto(memoryview(out.view(np.uint8)))
        return out

    def abort(self) -> None:
        """Remove the partial directory (an older network at ``path`` stays)."""
        for f in (*self._files.values(), self._ptr):
            if not f.closed:
                f.close()
        shutil.rmtree(self.tmp, ignore_errors=True)


def network_maps(network: GroundNetwork) -> tuple[np.ndarray, ...]:
    """Return the memory maps of a network on disk (its clause, atom and incidence arrays)."""
    arrays = [getattr(network, f.name) for f in fields(network)
              if isinstance(getattr(network, f.name), np.ndarray)]
    arrays += list(getattr(network, "occurrences", None) or ())
    # GroundNetwork's checks turn its fields into plain (read-only) views of the
    # maps: the map is found through the views' bases, else its pages were never
    # dropped (at 10^8 clauses the clause arrays, 3 GB, stayed resident).
    found: dict[int, np.memmap] = {}
    for a in arrays:
        m = _map_of(a)
        if m is not None:
            found.setdefault(id(m), m)
    return tuple(found.values())


def _map_of(a: object) -> np.memmap | None:
    """Return the memory map that array ``a`` views (itself, or through its bases), if any."""
    while isinstance(a, np.ndarray) and not isinstance(a, np.memmap):
        a = a.base
    return a if isinstance(a, np.memmap) and getattr(a, "_mmap", None) is not None else None


def _drop_pages(*maps: np.ndarray) -> None:
    """Unmap the resident pages of memory maps from this process.

    They stay in the page cache (for a shared file mapping the dirty pages are the
    page cache's, written back by the kernel: no flush is needed, and a flush per
    chunk made the 10^8-clause write I/O-bound): streaming over a file then keeps
    the process's resident memory at one chunk, not the file's size.
    """
    import mmap

    for a in maps:
        m = _map_of(a)
        mm = getattr(m, "_mmap", None)
        if mm is not None and hasattr(mm, "madvise"):
            mm.madvise(mmap.MADV_DONTNEED)


def _write(path: Path, arr: np.ndarray) -> None:
    with path.open("wb") as fh:
        fh.write(np.ascontiguousarray(arr).tobytes())
        fh.flush()
        os.fsync(fh.fileno())


def _map(path: Path, dtype: Any, shape: tuple[int, ...], create: bool = False) -> np.ndarray:
    n = int(np.prod(shape))
    if n == 0:
        if create:
            path.write_bytes(b"")
        return np.zeros(shape, dtype=dtype)
    if create:
        return np.memmap(path, dtype=dtype, mode="w+", shape=shape)
    return np.memmap(path, dtype=dtype, mode="r", shape=shape)


def write_network(network: GroundNetwork, path: str | Path, chunk: int = 1 << 22,
                  incidence_bytes: float = 1 << 29) -> Path:
    """Write an in-memory network to ``path`` (a ``.mlnnet`` directory), in chunks."""
    with NetworkWriter(path, incidence_bytes) as w:
        ptr = network.clause_ptr
        for s in range(0, network.n_clauses, chunk):
            e = min(s + chunk, network.n_clauses)
            w.add(np.diff(ptr[s : e + 1]), network.clause_lits[ptr[s] : ptr[e]],
                  network.weights[s:e], network.hard[s:e], network.clause_origin[s:e],
                  network.multiplicity[s:e])
        return w.close(network)


def _dump_header(header: dict[str, Any], names: Sequence[str], fh: Any,
                 chunk: int = 1 << 16) -> None:
    """Write ``json.dump(header | {"constant_names": list(names)})``'s text, the names in chunks.

    The same bytes, but the names are encoded by ``json.dumps`` (C) a chunk at a
    time: the pure-Python encoder ``json.dump`` uses took ~24 s for 6 M names,
    and no list of every name is made.
    """
    text = json.dumps(header)
    head, tail = text.split('"constant_names": []', 1)
    fh.write(head + '"constant_names": [')
    for s in range(0, len(names), chunk):
        part = json.dumps(list(names[s:s + chunk]))[1:-1]
        fh.write(part if s == 0 else ", " + part)
    fh.write("]" + tail)


# The header's constant names, found without parsing them: the writer puts the
# list before "origin_text" (a quote inside a JSON string is escaped, so the
# closing marker cannot occur inside a name); any other layout is parsed whole.
_NAMES_KEY = b'"constant_names": ['
_NAMES_END = b'], "origin_text": '


class LazyNames(Sequence[str]):
    """The constant names of a header, parsed on first use (a sequence of ``str``).

    At 10^8 clauses the header lists 6 M names: ~250 MB as Python strings, which
    inference never reads (only output naming atoms does).
    """

    def __init__(self, path: Path, start: int, end: int) -> None:
        self._where = (path, start, end)
        self._names: tuple[str, ...] | None = None

    def _get(self) -> tuple[str, ...]:
        if self._names is None:
            path, start, end = self._where
            with path.open("rb") as fh:
                fh.seek(start)
                self._names = tuple(json.loads(fh.read(end - start).decode("utf-8")))
        return self._names

    def __len__(self) -> int:
        return len(self._get())

    def __getitem__(self, i):  # noqa: ANN001, ANN204
        return self._get()[i]

    def __iter__(self) -> Iterator[str]:
        return iter(self._get())

    def __eq__(self, other: object) -> bool:
        return tuple(self) == tuple(other) if isinstance(other, Sequence) else NotImplemented

    def __hash__(self) -> int:
        return hash(self._get())


def _read_header(head: Path) -> tuple[dict[str, Any], Sequence[str]]:
    """Return the header without its constant names, and the names (lazy when long)."""
    raw = head.read_bytes()
    a = raw.find(_NAMES_KEY) if len(raw) > 1 << 20 else -1
    b = raw.find(_NAMES_END, a) if a >= 0 else -1
    if b < 0:
        header = json.loads(raw)
        return header, tuple(header.get("constant_names", ()))
    a += len(_NAMES_KEY) - 1  # the list's "["
    header = json.loads(raw[:a] + b"[]" + raw[b + 1:])
    return header, LazyNames(head, a, b + 1)


def open_network(path: str | Path) -> DiskNetwork:
    """Map a ``.mlnnet`` directory read-only; raise a located error if it is not a complete one."""
    p = Path(path)
    head = p / HEADER
    if not p.is_dir() or not head.is_file():
        partial = sorted(p.parent.glob(f"{p.name}.partial-*")) if p.parent.is_dir() else []
        hint = (f" ({partial[0].name} is an interrupted write)" if partial else "")
        raise MLNFileError(
            f"{p} is not a complete mlnlite network{hint}",
            suggestion="write one with `mlnlite ground ... --out NET.mlnnet`",
        )
    try:
        header, names = _read_header(head)
    except (OSError, ValueError) as err:
        raise MLNFileError(f"{head}: unreadable network header ({err})") from None
    if header.get("format") != FORMAT or not header.get("complete"):
        raise MLNFileError(f"{head}: not a complete mlnlite network header")
    if header.get("version") != VERSION:
        raise MLNFileError(f"{head}: network format version {header.get('version')}, "
                           f"this mlnlite reads version {VERSION}")
    n_a, n_c, nnz, n_b = (int(header[k]) for k in ("n_atoms", "n_clauses", "nnz", "n_blocks"))
    shapes = header["shapes"]

    def m(name: str, dtype: Any, shape: tuple[int, ...]) -> np.ndarray:
        f = p / f"{name}.bin"
        want = int(np.prod(shape)) * np.dtype(dtype).itemsize
        if not f.is_file() or f.stat().st_size != want:
            raise MLNFileError(f"{f}: missing or of the wrong size (expected {want} bytes)")
        return _map(f, dtype, shape)

    fixed = None
    if header.get("n_fixed"):
        k = int(header["n_fixed"])
        fixed = FixedAtoms(np.asarray(m("fixed_predicate", np.int32, (k,))),
                           np.asarray(m("fixed_args", np.int32, tuple(shapes["fixed_args"]))),
                           np.asarray(m("fixed_value", np.bool_, (k,))))
    occ = (m("occ_ptr", np.int64, (n_a + 1,)), m("occ_clause", np.int32, (nnz,)),
           m("occ_positive", np.bool_, (nnz,)))
    return DiskNetwork(
        atom_predicate=m("atom_predicate", np.int32, (n_a,)),
        atom_args=m("atom_args", np.int32, tuple(shapes["atom_args"])),
        is_query=m("is_query", np.bool_, (n_a,)),
        clause_ptr=m("clause_ptr", np.int64, (n_c + 1,)),
        clause_lits=m("clause_lits", np.int32, (nnz,)),
        weights=m("weights", np.float64, (n_c,)),
        hard=m("hard", np.bool_, (n_c,)),
        clause_origin=m("clause_origin", np.int32, (n_c,)),
        block_ptr=m("block_ptr", np.int64, (n_b + 1,)),
        block_atoms=m("block_atoms", np.int32, (int(m("block_ptr", np.int64, (n_b + 1,))[-1]),)),
        predicate_names=tuple(header["predicate_names"]),
        constant_names=names,  # type: ignore[arg-type]
        origin_text=tuple(header["origin_text"]),
        multiplicity=m("multiplicity", np.float64, (n_c,)),
        truth=m("truth", np.int8, (n_a,)) if header.get("has_truth") else None,
        fixed_query=fixed,
        stats=dict(header.get("stats", {})),
        path=str(p),
        occurrences=occ,
    )
