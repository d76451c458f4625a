"""Table evidence indexed for grounding without a :class:`~mlnlite.logic.database.Database`.

A :class:`~mlnlite.logic.tables.TableEvidence` (one Arrow table per predicate,
as :func:`mlnlite.io.tables.open_table_evidence` reads a Parquet/CSV folder or a
DuckDB file) becomes :class:`~mlnlite.grounding.evidence.EvidenceTables`
directly: the columns are checked by Arrow compute kernels, constants are
numbered by one ``dictionary_encode`` over every argument cell, and atom keys
are numpy arithmetic. No Python object is made per row or per constant (the
``Database`` of 5.75 M evidence rows and its interned names took ~2 GB): the
constant names stay one Arrow string array (:class:`ConstantNames`), which the
network header writes.

The result is the one :func:`~mlnlite.grounding.evidence.build_evidence` makes
from the ``Database`` that :func:`mlnlite.io.tables.read_table_evidence` reads
from the same tables: constants numbered in the order of their first appearance
(enumerated types, the model's constants, then the tables in reading order, row
by row, argument by argument), per type in that order, the same keys and values.
Bad tables get the errors :func:`mlnlite.logic.tables.add_table` gives (table,
column, row, the same text), with one difference of order: an atom given twice
with different values is reported after every table's column checks have passed.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numba import njit

from mlnlite.errors import MLNEvidenceError
from mlnlite.grounding.evidence import (
    EvidenceTables,
    QuerySpec,
    evidence_skeleton,
    finish_evidence,
    set_atoms,
)
from mlnlite.logic.model import MLN, Domains
from mlnlite.logic.tables import TRUTH_COLUMN, TableEvidence, _show, _where, table_layout

NAME_CHUNK = 1 << 16  # names turned into Python strings at a time (iteration, the header)


class ConstantNames(Sequence[str]):
    """Constant names held as one Arrow string array (plus any interned later): a str sequence."""

    def __init__(self, array: Any) -> None:
        self.array = array
        self.extra: list[str] = []

    def __len__(self) -> int:
        return len(self.array) + len(self.extra)

    def __getitem__(self, i):  # noqa: ANN001, ANN204
        if isinstance(i, slice):
            start, stop, step = i.indices(len(self))
            n = len(self.array)
            if step == 1 and stop <= n:
                return self.array.slice(start, max(stop - start, 0)).to_pylist()
            return [self[j] for j in range(start, stop, step)]
        n = len(self.array)
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        return self.array[i].as_py() if i < n else self.extra[i - n]

    def __iter__(self) -> Iterator[str]:
        for s in range(0, len(self.array), NAME_CHUNK):
            yield from self.array.slice(s, NAME_CHUNK).to_pylist()
        yield from self.extra

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other, strict=True))

    def __hash__(self) -> int:
        return hash(tuple(self))

    def index_of(self, name: str) -> int | None:
        """Return the id of ``name`` (a scan in C: for the few look-ups of formula constants)."""
        import pyarrow.compute as pc

        i = pc.index(self.array, name).as_py()
        if i is not None and i >= 0:
            return int(i)
        try:
            return len(self.array) + self.extra.index(name)
        except ValueError:
            return None


class _ConstantIds:
    """``name -> id`` over :class:`ConstantNames` without a dict of every name."""

    def __init__(self, names: ConstantNames) -> None:
        self.names = names

    def get(self, name: str, default: int | None = None) -> int | None:
        i = self.names.index_of(name)
        return default if i is None else i

    def __getitem__(self, name: str) -> int:
        i = self.names.index_of(name)
        if i is None:
            raise KeyError(name)
        return i

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self.names.index_of(name) is not None

    def __len__(self) -> int:
        return len(self.names)


class ColumnDomains(Domains):
    """:class:`~mlnlite.logic.model.Domains` over an Arrow array of names; ``of_type`` as arrays."""

    def __init__(self, names: Any, of_type: dict[str, np.ndarray]) -> None:  # noqa: D107
        self.constant_names = ConstantNames(names)  # type: ignore[assignment]
        self.constant_ids = _ConstantIds(self.constant_names)  # type: ignore[assignment]
        self.of_type = of_type  # type: ignore[assignment]
        self._member_sets = {}

    def intern(self, name: str) -> int:
        """Return the id of ``name``, numbering it (after every evidence constant) if new."""
        i = self.constant_names.index_of(name)  # type: ignore[attr-defined]
        if i is None:
            i = len(self.constant_names)
            self.constant_names.extra.append(name)  # type: ignore[attr-defined]
        return i

    def add(self, type_name: str, name: str) -> int:
        """Add ``name`` to ``type_name`` (idempotent); return its id."""
        cid = self.intern(name)
        members = np.asarray(self.of_type.get(type_name, []), dtype=np.int64)
        if not (members == cid).any():
            self.of_type[type_name] = np.append(members, cid)
        return cid

    def integer_constants(self) -> tuple[np.ndarray, np.ndarray]:
        """``(is an integer, its value)`` per constant, as ``evidence._is_int`` decides."""
        import pyarrow as pa
        import pyarrow.compute as pc

        from mlnlite.grounding.evidence import _is_int

        arr = self.constant_names.array  # type: ignore[attr-defined]
        is_int = pc.match_substring_regex(arr, r"^-?[0-9]{1,18}$")
        is_int = np.asarray(is_int.fill_null(False), dtype=bool).copy()
        value = np.zeros(len(arr), dtype=np.int64)
        if is_int.any():
            value[is_int] = np.asarray(pc.cast(arr.filter(pa.array(is_int)), pa.int64()))
        # Python's isdigit() also takes other scripts' digits: those names one by one.
        odd = np.flatnonzero(~np.asarray(pc.string_is_ascii(arr).fill_null(True), dtype=bool))
        for i in odd:
            text = arr[int(i)].as_py()
            if _is_int(text):
                try:
                    is_int[i], value[i] = True, int(text)
                except ValueError:  # `isdigit` digits that int() refuses (superscripts)
                    is_int[i] = False
        extra = self.constant_names.extra  # type: ignore[attr-defined]
        if extra:
            more = np.array([_is_int(c) for c in extra], dtype=bool)
            is_int = np.concatenate([is_int, more])
            value = np.concatenate([value, [int(c) if ok else 0
                                            for c, ok in zip(extra, more, strict=True)]])
        return is_int, value

    def name_ranks(self) -> np.ndarray | None:
        """Return each constant's rank in name order + 2**40 (``joins._name_ranks``), or None."""
        import pyarrow.compute as pc

        if self.constant_names.extra:  # type: ignore[attr-defined]
            return None
        order = np.asarray(pc.sort_indices(self.constant_names.array))  # type: ignore[attr-defined]
        rank = np.empty(len(order), dtype=np.int64)
        rank[order] = np.arange(len(order))
        return rank + (1 << 40)


@njit(cache=True, nogil=True)
def _first_seen(ids: np.ndarray, n: int) -> np.ndarray:  # pragma: no cover - compiled
    """Return the distinct values of ``ids`` (each below ``n``) in the order they first occur."""
    seen = np.zeros(n, dtype=np.bool_)
    out = np.empty(len(ids), dtype=np.int64)
    m = 0
    for i in range(len(ids)):
        c = ids[i]
        if not seen[c]:
            seen[c] = True
            out[m] = c
            m += 1
    return out[:m]


class _Checked:
    """One predicate's table after its column checks: argument columns as text, values."""

    def __init__(self, name: str, source: str, columns: list[Any], arg_names: list[str],
                 truth_name: str, values: np.ndarray) -> None:
        self.name, self.source, self.columns = name, source, columns
        self.arg_names, self.truth_name, self.values = arg_names, truth_name, values
        self.rows = len(values)


def _constant_column(col: Any, source: str, table: str, name: str) -> Any:
    """Return an argument column as Arrow strings, raising ``add_table``'s located errors."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.types as pt

    col = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    typ = col.type
    if pt.is_dictionary(typ):
        col = col.cast(typ.value_type)
        typ = col.type
    if pt.is_string(typ) or pt.is_large_string(typ):
        text = col
    elif pt.is_integer(typ):
        text = pc.cast(col, pa.string())
    elif pt.is_floating(typ):
        whole = pc.equal(pc.floor(col), col)  # null for null, false for NaN and fractions
        nan = pc.is_nan(col)
        frac = np.asarray(pc.and_(pc.invert(whole.fill_null(True)),
                                  pc.invert(nan.fill_null(False))), dtype=bool)
        if frac.any():
            i = int(np.flatnonzero(frac)[0])
            raise MLNEvidenceError(
                f"{_where(source, table, name, i + 1)}: constant {col[i].as_py()!r} is a "
                "fraction; constants are strings or integers",
            )
        ints = pc.cast(pc.if_else(nan, None, col), pa.int64())
        text = pc.cast(ints, pa.string())
    else:
        raise MLNEvidenceError(
            f"{_where(source, table, name, 1)}: constants of type {typ} are not allowed; "
            "constants are strings or integers",
            suggestion="cast the column to strings",
        )
    # Null, empty or only whitespace (no stripped copy of the column is made).
    blank = pc.or_(pc.equal(pc.utf8_length(text), 0), pc.utf8_is_space(text))
    missing = np.asarray(blank.fill_null(True), dtype=bool)
    if missing.any():
        i = int(np.flatnonzero(missing)[0])
        raise MLNEvidenceError(
            f"{_where(source, table, name, i + 1)}: missing constant",
            suggestion="every argument needs a constant; give unknown atoms truth null",
        )
    return text


_NULL_TEXT = ("", "?", "null", "na", "nan")


def _truth_values(col: Any, source: str, table: str) -> np.ndarray:
    """Return the truth column as float64 (-1.0 unknown), with ``add_table``'s located errors."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.types as pt

    col = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    typ = col.type
    if pt.is_string(typ) or pt.is_large_string(typ):
        # Each distinct text parsed once as the Database path parses every row.
        text = pc.utf8_lower(pc.utf8_trim_whitespace(col.fill_null("")))
        enc = pc.dictionary_encode(text)
        parsed = []
        for v in enc.dictionary.to_pylist():
            if v in _NULL_TEXT:
                parsed.append(np.nan)
            elif v in ("true", "false"):
                parsed.append(1.0 if v == "true" else 0.0)
            else:
                try:
                    parsed.append(float(v))
                except ValueError:
                    parsed.append(None)
        idx = np.asarray(enc.indices, dtype=np.int64)
        bad = np.array([p is None for p in parsed], dtype=bool)
        if bad[idx].any():
            i = int(np.flatnonzero(bad[idx])[0])
            raise MLNEvidenceError(
                f"{_where(source, table, TRUTH_COLUMN, i + 1)}: truth value {col[i].as_py()!r} "
                "is not 0, 1, a probability in (0, 1), or empty for unknown",
            )
        vals = np.asarray([np.nan if p is None else p for p in parsed], dtype=np.float64)[idx]
        shown = None
    elif pt.is_boolean(typ) or pt.is_integer(typ) or pt.is_floating(typ) or pt.is_null(typ):
        vals = np.asarray(pc.cast(col, pa.float64()).fill_null(np.nan), dtype=np.float64)
        shown = col
    else:
        raise MLNEvidenceError(
            f"{_where(source, table, TRUTH_COLUMN, 1)}: truth values of type {typ}; "
            "expected 0, 1, a probability in (0, 1), or null for unknown",
        )
    unknown = np.isnan(vals)
    bad = ~unknown & ((vals < 0.0) | (vals > 1.0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        v = shown[i].as_py() if shown is not None else float(vals[i])
        raise MLNEvidenceError(
            f"{_where(source, table, TRUTH_COLUMN, i + 1)}: truth value {v!r} is not "
            "0, 1, a probability in (0, 1), or null for unknown",
        )
    vals = vals.copy() if not vals.flags.writeable else vals
    vals[unknown] = -1.0
    return vals


def check_table(mln: MLN, name: str, table: Any, source: str = "") -> tuple[Any, _Checked]:
    """Check one predicate's table as ``add_table`` does; return its declaration and columns."""
    import pyarrow as pa
    import pyarrow.compute as pc

    decl, t, truth_col, arg_names = table_layout(mln, name, table, source)
    cols = [_constant_column(t.column(c), source, name, c) for c in arg_names]
    values = (_truth_values(t.column(truth_col), source, name) if truth_col
              else np.ones(t.num_rows))
    for ty, c, text in zip(decl.arg_types, arg_names, cols, strict=True):
        enum = mln.types.get(ty)
        if enum is None:
            continue
        ok = np.asarray(pc.is_in(text, value_set=pa.array(list(enum), text.type)), dtype=bool)
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            shown = ", ".join(list(enum)[:6]) + (", ..." if len(enum) > 6 else "")
            raise MLNEvidenceError(
                f"{_where(source, name, c, i + 1)}: constant '{text[i].as_py()}' is not of the "
                f"enumerated type '{ty}'",
                suggestion=f"'{ty}' is enumerated as {{{shown}}}",
            )
    return decl, _Checked(decl.name, source, cols, arg_names, truth_col or TRUTH_COLUMN, values)


def _number_constants(mln: MLN, checked: list[tuple[Any, _Checked]]) -> tuple[
        ColumnDomains, list[np.ndarray]]:
    """Give the constants ids as ``Domains.build`` does; return them and each table's cell ids."""
    import pyarrow as pa
    import pyarrow.compute as pc

    type_index = {t: i for i, t in enumerate(mln.types)}
    prefix, prefix_types = [], []
    for t, enum in mln.types.items():
        for c in enum or ():
            prefix.append(c)
            prefix_types.append(type_index[t])
    for t, consts in mln.type_constants.items():
        for c in consts:
            prefix.append(c)
            prefix_types.append(type_index.setdefault(t, len(type_index)))
    parts, types = [pa.array(prefix, pa.string())], [np.asarray(prefix_types, np.int32)]
    for decl, c in checked:
        for ty in decl.arg_types:
            type_index.setdefault(ty, len(type_index))
        k = len(c.columns)
        if k == 0 or c.rows == 0:  # no constants (a 0-ary table's rows are all P())
            continue
        cols = [x.cast(pa.string()) if x.type != pa.string() else x for x in c.columns]
        if k == 1:
            cells = cols[0]
        else:  # row by row, argument by argument: the order of first appearance
            order = (np.arange(c.rows)[:, None] + np.arange(k)[None, :] * c.rows).ravel()
            cells = pa.concat_arrays(cols).take(pa.array(order))
        parts.append(cells)
        types.append(np.tile(np.asarray([type_index[ty] for ty in decl.arg_types], np.int32),
                             c.rows))
    total = sum(int(p.nbytes) for p in parts)
    if total > (1 << 31) - (1 << 24):  # past 32-bit string offsets
        parts = [p.cast(pa.large_string()) for p in parts]
    enc = pc.dictionary_encode(pa.concat_arrays(parts))
    ids = np.asarray(enc.indices, dtype=np.int64)
    del parts
    cell_type = np.concatenate(types)
    n = len(enc.dictionary)
    of_type: dict[str, np.ndarray] = {}
    for t, i in type_index.items():
        of_type[t] = _first_seen(ids[cell_type == i], n)
    domains = ColumnDomains(enc.dictionary, of_type)
    per_table, at = [], len(prefix)
    for _decl, c in checked:
        k = len(c.columns)
        m = c.rows * k
        per_table.append(ids[at:at + m].reshape(c.rows, k))
        at += m
    return domains, per_table


def _distinct_atoms(keys: np.ndarray, c: _Checked) -> tuple[np.ndarray, np.ndarray]:
    """Keys and values with each atom once (its first row); a conflicting repeat is an error."""
    if len(keys) < 2:
        return keys, c.values
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    same = sk[1:] == sk[:-1]
    if not same.any():
        return keys, c.values
    start = np.concatenate([[True], ~same])  # first row (in row order) of each atom
    first = order[np.maximum.accumulate(np.where(start, np.arange(len(sk)), 0))]
    v = c.values
    differ = np.zeros(len(keys), dtype=bool)
    differ[order] = v[order] != v[first]
    if differ.any():
        i = int(np.flatnonzero(differ)[0])
        j = int(first[np.flatnonzero(order == i)[0]])
        args = ",".join(str(col[i].as_py()) for col in c.columns)

        def show(x: float) -> str:
            return _show(None if x == -1.0 else float(x))

        raise MLNEvidenceError(
            f"{_where(c.source, c.name, c.truth_name, i + 1)}: atom "
            f"{c.name}({args}) is given again with a different value "
            f"({show(v[i])}; row {j + 1} gives {show(v[j])})",
            suggestion="give each atom once",
        )
    keep = np.zeros(len(keys), dtype=bool)
    keep[order[start]] = True
    return keys[keep], v[keep]


def build_table_evidence(
    mln: MLN,
    evidence: TableEvidence,
    query: list[QuerySpec],
    closed_world: Any = (),
    open_world: Any = (),
    *,
    open_unmentioned: bool = False,
) -> EvidenceTables:
    """Index table evidence for grounding (see the module text); the tables are checked first."""
    checked = [check_table(mln, name, table, source)
               for name, table, source in evidence.tables]
    seen: dict[str, str] = {}
    for decl, c in checked:
        if decl.name in seen:
            raise MLNEvidenceError(
                f"{_where(c.source, c.name)}: a second table for predicate {decl.name} "
                f"(besides {seen[decl.name] or 'an earlier one'})",
                suggestion="give each predicate one table",
            )
        seen[decl.name] = c.source
    domains, cells = _number_constants(mln, checked)
    # A 0-ary predicate's table has no argument column; each of its rows is P(), as in add_table.
    mentioned = {decl.name for decl, c in checked if c.rows}
    ev = evidence_skeleton(mln, domains, list(query), closed_world, open_world, mentioned,
                           open_unmentioned=open_unmentioned)
    ev.warnings.extend(evidence.warnings)
    for (decl, c), ids in zip(checked, cells, strict=True):
        t = ev.predicates[decl.name]
        if decl.name not in mentioned:
            continue
        args = [ids[:, j] for j in range(ids.shape[1])]
        # keys_for gives the one key of a 0-ary atom once; here one per row (repeats checked)
        keys = ev.keys_for(t, args) if args else np.zeros(c.rows, dtype=np.int64)
        keys, values = _distinct_atoms(keys, c)
        set_atoms(t, keys, values, False)
        c.columns = []  # the text columns are no longer needed
    finish_evidence(ev, list(query))
    return ev
