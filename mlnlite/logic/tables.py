"""Evidence as tables: one table per predicate, to a :class:`Database` and back.

A table holds the atoms of one predicate: its first columns are the
predicate's arguments, in order (any names), and an optional column named
``truth`` gives each atom's value: 1 (or true) true, 0 (or false) false, a
probability strictly between 0 and 1 soft evidence, null unknown (``?``).
Without a ``truth`` column every row is a true atom, as a ``.db`` line is.
Constants are strings or integers (a CSV file's argument columns are read as
text, so ``007``, ``1e3``, ``true`` or ``NaN`` stay those constants). Tables
are pandas DataFrames, Arrow tables or anything ``pyarrow.table()`` accepts;
pandas and pyarrow are imported only here, when a table is read, so ``import
mlnlite`` does not need them.

Atoms (and so constants) are numbered in the order the evidence lists them,
as for a ``.db`` file: predicates in the order of their first line, rows in
order. A ``{predicate: table}`` mapping keeps its own order. A DuckDB file or a
folder has no order of its own, so its predicates are read in the order its
``_predicate_order`` table/file records (written by :func:`database_to_duckdb`
and :func:`mlnlite.io.tables.write_table_folder`, so a ``.db`` file exported to
tables gives the same numbering, and the same chains for a seed, as the
``.db``), and without one in the model's declaration order (not in file-name
order: renaming a file must not change a result).

Every bad table is reported with the table, the column and the row (1-based,
counting data rows): a wrong number of columns, a constant that is not a
string or integer (or not of an enumerated type), a truth value that is not
0, 1 or a probability, and one atom given twice with different values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from mlnlite.errors import MLNEvidenceError

TRUTH_COLUMN = "truth"
ORDER_NAME = "_predicate_order"  # a table (DuckDB) or a one-name-a-line file (folder)


@dataclass
class TableEvidence:
    """Evidence left as tables, not read into a ``Database``: one table per predicate.

    ``tables`` lists ``(predicate, table, where it came from)`` in reading order
    (the order atoms and constants are numbered in). The DuckDB grounder indexes
    it without a Python object per row (:mod:`mlnlite.grounding.table_evidence`);
    :func:`database_from_frames` gives the equivalent ``Database``.
    """

    tables: list[tuple[str, Any, str]]
    source: str = "<tables>"
    warnings: list[str] = field(default_factory=list)


def predicate_order(preds: list[str], mln: Any, recorded: list[str] | None) -> list[str]:
    """Return ``preds`` in reading order: ``recorded``'s order, then the model's declaration order.

    Predicates the record does not name follow those it names.
    """
    declared = {p: i for i, p in enumerate(mln.predicates)}
    position = {p: i for i, p in enumerate(recorded or ())}
    return sorted(preds, key=lambda p: (position.get(p, len(position)), declared.get(p, 0)))


def _arrow(table: Any, name: str) -> Any:
    import pyarrow as pa

    if isinstance(table, pa.Table):
        return table
    if hasattr(table, "to_arrow_table"):  # a DuckDB relation
        return table.to_arrow_table()
    try:
        import pandas as pd

        if isinstance(table, pd.DataFrame):
            return pa.Table.from_pandas(table, preserve_index=False)
    except ImportError:  # pragma: no cover - pandas is optional
        pass
    try:
        return pa.table(table)
    except Exception as err:  # noqa: BLE001 - any unconvertible object
        raise MLNEvidenceError(
            f"table '{name}': cannot read a {type(table).__name__} as a table ({err})",
            suggestion="pass a pandas DataFrame, an Arrow table or a dict of columns",
        ) from None


def _where(source: str, table: str, column: str | None = None, row: int | None = None) -> str:
    parts = [f"table '{table}'" + (f" ({source})" if source else "")]
    if column is not None:
        parts.append(f"column '{column}'")
    if row is not None:
        parts.append(f"row {row}")
    return ", ".join(parts)


def _constants(col: Any, source: str, table: str, name: str) -> list[str]:
    import pyarrow as pa
    import pyarrow.types as pt

    typ = col.type
    if pt.is_dictionary(typ):
        col = col.cast(typ.value_type)
        typ = col.type
    if pt.is_string(typ) or pt.is_large_string(typ):
        values = col.to_pylist()
    elif pt.is_integer(typ):
        values = [None if v is None else str(v) for v in col.to_pylist()]
    elif pt.is_floating(typ):
        # Integers read from CSV with a missing value come as floats: accept whole numbers.
        raw = col.to_pylist()
        values = []
        for i, v in enumerate(raw):
            if v is None or (isinstance(v, float) and math.isnan(v)):
                values.append(None)
            elif float(v).is_integer():
                values.append(str(int(v)))
            else:
                raise MLNEvidenceError(
                    f"{_where(source, table, name, i + 1)}: constant {v!r} is a fraction; "
                    "constants are strings or integers",
                )
    else:
        raise MLNEvidenceError(
            f"{_where(source, table, name, 1)}: constants of type {typ} are not allowed; "
            "constants are strings or integers",
            suggestion="cast the column to strings",
        )
    for i, v in enumerate(values):
        if v is None or (isinstance(v, str) and not v.strip()):
            raise MLNEvidenceError(
                f"{_where(source, table, name, i + 1)}: missing constant",
                suggestion="every argument needs a constant; give unknown atoms truth null",
            )
    del pa
    return values  # type: ignore[return-value]


def _truths(col: Any, source: str, table: str) -> list[float | None]:
    import pyarrow.types as pt

    typ = col.type
    if pt.is_string(typ) or pt.is_large_string(typ):
        # A CSV truth column that type inference left as text: parse each row, so the
        # error names the first row that is not a truth value.
        parsed: list[object] = []
        for i, v in enumerate(col.to_pylist()):
            text = (v or "").strip().lower()
            if text in ("", "?", "null", "na", "nan"):
                parsed.append(None)
            elif text in ("true", "false"):
                parsed.append(1.0 if text == "true" else 0.0)
            else:
                try:
                    parsed.append(float(text))
                except ValueError:
                    raise MLNEvidenceError(
                        f"{_where(source, table, TRUTH_COLUMN, i + 1)}: truth value {v!r} is "
                        "not 0, 1, a probability in (0, 1), or empty for unknown",
                    ) from None
        import pyarrow as pa

        col, typ = pa.array(parsed, pa.float64()), pa.float64()
    if not (pt.is_boolean(typ) or pt.is_integer(typ) or pt.is_floating(typ) or pt.is_null(typ)):
        raise MLNEvidenceError(
            f"{_where(source, table, TRUTH_COLUMN, 1)}: truth values of type {typ}; "
            "expected 0, 1, a probability in (0, 1), or null for unknown",
        )
    out: list[float | None] = []
    for i, v in enumerate(col.to_pylist()):
        if v is None or (isinstance(v, float) and math.isnan(v)):
            out.append(None)
            continue
        x = float(v)
        if not 0.0 <= x <= 1.0:
            raise MLNEvidenceError(
                f"{_where(source, table, TRUTH_COLUMN, i + 1)}: truth value {v!r} is not "
                "0, 1, a probability in (0, 1), or null for unknown",
            )
        out.append(x)
    return out


def table_layout(mln: Any, name: str, table: Any, source: str = "") -> tuple:
    """Return ``(declaration, arrow table, truth column or None, argument columns)``.

    The checks every reader of a predicate's table makes first (the predicate is
    declared, its argument columns match the arity), with the located errors.
    """
    from mlnlite.errors import MLNError

    try:
        decl = mln.predicate(name)
    except MLNError as err:
        raise MLNEvidenceError(
            f"{_where(source, name)}: no predicate '{name}' in the model",
            suggestion=err.suggestion or "name each table after a declared predicate",
        ) from None
    t = _arrow(table, name)
    names = list(t.column_names)
    truth_col = next((c for c in names if c.lower() == TRUTH_COLUMN), None)
    arg_names = [c for c in names if c != truth_col]
    if len(arg_names) != decl.arity:
        raise MLNEvidenceError(
            f"{_where(source, name)}: {len(arg_names)} argument column"
            f"{'s' if len(arg_names) != 1 else ''} ({', '.join(arg_names) or 'none'}); "
            f"{decl} takes {decl.arity}",
            suggestion=f"give {decl.arity} argument columns, plus an optional "
            f"'{TRUTH_COLUMN}' column",
        )
    return decl, t, truth_col, arg_names


def add_table(db: Any, mln: Any, name: str, table: Any, source: str = "") -> None:
    """Add the atoms of one predicate's table to ``db``, checked against ``mln``."""
    decl, t, truth_col, arg_names = table_layout(mln, name, table, source)
    cols = [_constants(t.column(c), source, name, c) for c in arg_names]
    truth = _truths(t.column(truth_col), source, name) if truth_col else [1.0] * t.num_rows
    for ty, c, values in zip(decl.arg_types, arg_names, cols, strict=True):
        enum = mln.types.get(ty)
        if enum is None:
            continue
        allowed = set(enum) | set(db.type_constants.get(ty, ()))
        for i, v in enumerate(values):
            if v not in allowed:
                shown = ", ".join(list(enum)[:6]) + (", ..." if len(enum) > 6 else "")
                raise MLNEvidenceError(
                    f"{_where(source, name, c, i + 1)}: constant '{v}' is not of the "
                    f"enumerated type '{ty}'",
                    suggestion=f"'{ty}' is enumerated as {{{shown}}}",
                )
    atoms = db.atoms.setdefault(decl.name, {})
    first_row: dict[tuple[str, ...], int] = {}
    # A 0-ary predicate's table has no argument column: each row is the atom P().
    rows = zip(*cols, strict=True) if cols else [()] * t.num_rows
    for i, (args, value) in enumerate(zip(rows, truth, strict=True)):
        if args in first_row:
            old = atoms[args]
            if old != value:
                raise MLNEvidenceError(
                    f"{_where(source, name, truth_col or TRUTH_COLUMN, i + 1)}: atom "
                    f"{decl.name}({','.join(args)}) is given again with a different value "
                    f"({_show(value)}; row {first_row[args] + 1} gives {_show(old)})",
                    suggestion="give each atom once",
                )
            continue
        first_row[args] = i
        atoms[args] = value


def _show(v: float | None) -> str:
    return "unknown" if v is None else f"{v:g}"


def database_from_frames(
    frames: Mapping[str, Any], mln: Any, db_cls: type, source: str = "<tables>"
) -> Any:
    """Return a database of ``db_cls`` with the atoms of ``{predicate: table}``."""
    db = db_cls(source=source)
    for name, table in frames.items():
        add_table(db, mln, name, table, source if source != "<tables>" else "")
    return db


def database_to_frames(db: Any, mln: Any | None = None) -> dict[str, Any]:
    """Return ``{predicate: DataFrame}``: argument columns ``a1 ..`` and ``truth``.

    Unknown atoms have a null (NaN) truth. Integer-looking constants stay strings.
    """
    import pandas as pd

    out: dict[str, Any] = {}
    for pred, atoms in db.atoms.items():
        arity = len(next(iter(atoms))) if atoms else (
            mln.predicates[pred].arity if mln is not None else 0)
        data: dict[str, Any] = {
            f"a{j + 1}": pd.Series([a[j] for a in atoms], dtype="string") for j in range(arity)
        }
        data[TRUTH_COLUMN] = pd.Series(
            [math.nan if v is None else float(v) for v in atoms.values()], dtype="float64"
        )
        out[pred] = pd.DataFrame(data)
    return out


def database_from_duckdb(
    connection: Any, mln: Any, db_cls: type, source: str | None = None
) -> Any:
    """Return a database from a DuckDB file or connection: tables or views named after predicates.

    Tables that name no predicate are left alone (a database may hold other
    data); each is listed in the database's warnings.
    """
    tables = duckdb_tables(connection, mln, source)
    db = db_cls(source=tables.source)
    db.warnings.extend(tables.warnings)
    for pred, table, where in tables.tables:
        add_table(db, mln, pred, table, where)
    return db


def duckdb_tables(connection: Any, mln: Any, source: str | None = None) -> TableEvidence:
    """Return the predicates' tables of a DuckDB file or connection as Arrow tables, in order.

    See :func:`database_from_duckdb`; tables naming no predicate are listed in
    the warnings.
    """
    import duckdb

    own = not hasattr(connection, "execute")
    con = duckdb.connect(str(connection), read_only=True) if own else connection
    try:
        names = [
            r[0]
            for r in con.execute(
                "SELECT table_name FROM information_schema.tables "
                "WHERE table_schema = 'main' ORDER BY table_name"
            ).fetchall()
        ]
        out = TableEvidence([], source=source or str(connection))
        by_lower = {p.lower(): p for p in mln.predicates}
        recorded = None
        table_of: dict[str, str] = {}
        for n in names:
            if n == ORDER_NAME:
                recorded = [r[0] for r in con.execute(
                    f'SELECT predicate FROM "{ORDER_NAME}" ORDER BY position').fetchall()]
                continue
            pred = mln.predicates.get(n) and n or by_lower.get(n.lower())
            if pred is None:
                out.warnings.append(f"{out.source}: table '{n}' names no predicate; ignored")
                continue
            table_of[pred] = n
        for pred in predicate_order(list(table_of), mln, recorded):
            table = _fetch_arrow(con.sql(f'SELECT * FROM "{table_of[pred]}"'))
            out.tables.append((pred, table, out.source))
        return out
    finally:
        if own:
            con.close()


def database_to_duckdb(db: Any, connection: Any, mln: Any | None = None) -> None:
    """Write ``db`` into a DuckDB file or connection: one table per predicate and the order.

    Tables have argument columns ``a1 ..`` and ``truth`` (see
    :func:`database_to_frames`); the ``_predicate_order`` table records the
    predicates' order so that reading the file back numbers atoms as ``db`` does.
    An existing table of the same name is replaced.
    """
    import duckdb

    own = not hasattr(connection, "execute")
    con = duckdb.connect(str(connection)) if own else connection
    try:
        frames = database_to_frames(db, mln)
        for i, (pred, frame) in enumerate(frames.items()):
            view = f"_mlnlite_frame_{i}"
            con.register(view, frame)
            con.execute(f'CREATE OR REPLACE TABLE "{pred}" AS SELECT * FROM "{view}"')
            con.unregister(view)
        con.execute(f'CREATE OR REPLACE TABLE "{ORDER_NAME}" '
                    "(position INTEGER, predicate VARCHAR)")
        con.executemany(f'INSERT INTO "{ORDER_NAME}" VALUES (?, ?)',
                        [[i, p] for i, p in enumerate(frames)])
    finally:
        if own:
            con.close()


def _fetch_arrow(result: Any) -> Any:
    """Return a DuckDB relation as an Arrow table (the method's name changed across versions)."""
    if hasattr(result, "to_arrow_table"):
        return result.to_arrow_table()
    return result.arrow()


def atom_columns(atoms: list[str]) -> tuple[list[str], list[list[str | None]]]:
    """Return ``(predicates, argument columns)`` of ground atoms' texts such as ``P(A,B)``.

    Column ``j`` holds every atom's ``j``-th argument, ``None`` where an atom has fewer;
    the result tables of ``Marginals.to_frame`` and ``-r out.parquet`` are built from it.
    """
    preds, args = [], []
    for text in atoms:
        name, _, rest = text.partition("(")
        preds.append(name)
        args.append(rest.rstrip(")").split(",") if rest else [])
    width = max((len(a) for a in args), default=0)
    return preds, [[a[j] if j < len(a) else None for a in args] for j in range(width)]
