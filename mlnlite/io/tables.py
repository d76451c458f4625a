"""Evidence files as tables (a DuckDB file, a folder of Parquet/CSV files) and result tables.

* ``evidence.duckdb`` (or ``.ddb``): tables or views named after predicates.
* a folder: one file per predicate, ``Pred.parquet`` or ``Pred.csv`` (with a
  header row); a file naming no predicate is an error (a misspelt name would
  otherwise drop its evidence silently). An optional ``_predicate_order`` file
  (one predicate a line) gives the order atoms are numbered in;
  :func:`write_table_folder` writes it.
* anything else: an Alchemy ``.db`` file.

The table form (argument columns, optional ``truth``) is
:mod:`mlnlite.logic.tables`'s. Result tables (``-r out.parquet``/``.csv``)
have one row per query atom: ``atom``, ``predicate``, ``a1 ..`` and ``value``.
"""

from __future__ import annotations

from pathlib import Path

from mlnlite.errors import MLNEvidenceError, MLNFileError
from mlnlite.io.atomic import atomic_output
from mlnlite.logic.database import Database
from mlnlite.logic.model import MLN
from mlnlite.logic.tables import (
    ORDER_NAME,
    TRUTH_COLUMN,
    TableEvidence,
    add_table,
    atom_columns,
    database_to_frames,
    duckdb_tables,
    predicate_order,
)

DUCKDB_SUFFIXES = (".duckdb", ".ddb")
TABLE_SUFFIXES = (".parquet", ".csv")


def is_table_evidence(path: str | Path) -> bool:
    """Return whether ``path`` is table evidence (a DuckDB file or a folder), not ``.db`` text."""
    p = Path(path)
    return p.is_dir() or p.suffix.lower() in DUCKDB_SUFFIXES


def read_table_folder(path: str | Path, mln: MLN) -> Database:
    """Read a folder of ``Pred.parquet`` / ``Pred.csv`` files into one database."""
    folder = Path(path)
    db = Database(source=str(folder))
    for pred, f in _folder_files(folder, mln):
        add_table(db, mln, pred, _read_file(f), str(f))
    return db


def _folder_files(folder: Path, mln: MLN) -> list[tuple[str, Path]]:
    """Return the folder's ``(predicate, file)`` pairs in reading order (stray files refused)."""
    files = sorted(f for f in folder.iterdir() if f.suffix.lower() in TABLE_SUFFIXES)
    if not files:
        raise MLNFileError(
            f"evidence folder {folder} holds no .parquet or .csv file",
            suggestion="put one file per predicate in it, named after the predicate",
        )
    by_lower = {p.lower(): p for p in mln.predicates}
    file_of: dict[str, Path] = {}
    for f in files:
        pred = f.stem if f.stem in mln.predicates else by_lower.get(f.stem.lower())
        if pred is None:
            raise MLNEvidenceError(
                f"{f}: the file names no predicate of the model",
                suggestion=mln.suggest(f.stem) or "name each file after a declared predicate",
            )
        if pred in file_of:
            raise MLNEvidenceError(
                f"{f}: a second table for predicate {pred} (besides {file_of[pred].name})",
                suggestion="give each predicate one file",
            )
        file_of[pred] = f
    order_file = folder / ORDER_NAME
    recorded = None
    if order_file.is_file():
        recorded = [line.strip() for line in order_file.read_text().splitlines() if line.strip()]
    return [(pred, file_of[pred]) for pred in predicate_order(list(file_of), mln, recorded)]


def open_table_evidence(path: str | Path, mln: MLN) -> TableEvidence:
    """Read a DuckDB file or a folder of tables as Arrow tables, not as a ``Database``.

    For the DuckDB grounder (:func:`mlnlite.grounding.sql.ground_to_disk`), which
    indexes them without a Python object per row; the file and order checks are
    :func:`read_table_evidence`'s, the table checks happen when they are indexed.
    """
    p = Path(path)
    if not p.exists():
        raise MLNFileError(f"evidence {p} does not exist")
    if p.is_dir():
        return TableEvidence([(pred, _read_file(f), str(f)) for pred, f in _folder_files(p, mln)],
                             source=str(p))
    try:
        return duckdb_tables(str(p), mln)
    except MLNEvidenceError:
        raise
    except Exception as err:  # noqa: BLE001 - duckdb's IOException and friends
        raise MLNFileError(f"cannot read DuckDB file {p}: {err}") from None


def write_table_folder(db: Database, path: str | Path, mln: MLN | None = None,
                       fmt: str = "parquet") -> list[Path]:
    """Write ``db`` as a folder of ``Pred.parquet`` (or ``.csv``) files; return the files.

    The folder also gets a ``_predicate_order`` file, so that reading it back
    (``-e folder``) numbers atoms as ``db`` does: the same seed then gives the
    same chains as the ``.db`` file ``db`` came from.
    """
    if fmt not in ("parquet", "csv"):
        raise ValueError(f"table format {fmt!r}: expected 'parquet' or 'csv'")
    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True)
    frames = database_to_frames(db, mln)
    written = []
    for pred, frame in frames.items():
        out = folder / f"{pred}.{fmt}"
        with atomic_output(out, "evidence table", binary=True) as fh:
            if fmt == "parquet":
                frame.to_parquet(fh, index=False)
            else:
                frame.to_csv(fh, index=False)
        written.append(out)
    with atomic_output(folder / ORDER_NAME, "evidence table order") as fh:
        fh.write("".join(f"{p}\n" for p in frames))
    return written


def _read_file(f: Path) -> object:
    try:
        if f.suffix.lower() == ".parquet":
            import pyarrow.parquet as pq

            return pq.read_table(f)
        import pyarrow as pa
        import pyarrow.csv as pcsv

        # Argument columns are read as text: a constant is a name, so `007`, `1e3`,
        # `true` or `NaN` must stay what the file says (type inference would read
        # 7, 1000.0, True, null). Only the truth column is inferred (0/1/probability).
        header = _csv_header(f)
        strings = {c: pa.string() for c in header if c.lower() != TRUTH_COLUMN}
        return pcsv.read_csv(f, convert_options=pcsv.ConvertOptions(
            column_types=strings, strings_can_be_null=False))
    except OSError as err:
        raise MLNFileError(f"cannot read {f}: {err}") from None
    except Exception as err:  # noqa: BLE001 - pyarrow's parse errors name the line
        raise MLNEvidenceError(f"{f}: not a readable table ({err})") from None


def _csv_header(f: Path) -> list[str]:
    import csv

    with open(f, newline="", encoding="utf-8", errors="replace") as fh:
        return next(csv.reader(fh), [])


def read_table_evidence(path: str | Path, mln: MLN) -> Database:
    """Read a DuckDB file or a folder of tables (see the module text)."""
    p = Path(path)
    if not p.exists():
        raise MLNFileError(f"evidence {p} does not exist")
    if p.is_dir():
        return read_table_folder(p, mln)
    try:
        return Database.from_duckdb(str(p), mln)
    except MLNEvidenceError:
        raise
    except Exception as err:  # noqa: BLE001 - duckdb's IOException and friends
        raise MLNFileError(f"cannot read DuckDB file {p}: {err}") from None


def write_result_table(path: str | Path, rows: list[tuple[str, float]], mode: str) -> int:
    """Write ``(atom text, value)`` rows as a Parquet or CSV table; return the rows written.

    ``mode`` is the ``.result`` mode: ``"true"`` keeps the true atoms only. The
    file is written to a temporary name beside it and renamed, so a reader never
    sees half a table.
    """
    import pyarrow as pa

    if mode == "true":
        rows = [r for r in rows if r[1] >= 0.5]
    preds, columns = atom_columns([r[0] for r in rows])
    data = {
        "atom": pa.array([r[0] for r in rows], pa.string()),
        "predicate": pa.array(preds, pa.string()),
    }
    for j, column in enumerate(columns):
        data[f"a{j + 1}"] = pa.array(column, pa.string())
    data["value"] = pa.array([float(r[1]) for r in rows], pa.float64())
    table = pa.table(data)
    with atomic_output(path, "-r", binary=True) as fh:
        if Path(path).suffix.lower() == ".csv":
            import pyarrow.csv as pcsv

            pcsv.write_csv(table, fh)
        else:
            import pyarrow.parquet as pq

            pq.write_table(table, fh)
    return len(rows)
