"""What every subcommand shares: Alchemy's model/evidence flags and loading them."""

from __future__ import annotations

import argparse
import resource
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from mlnlite.io.db_reader import read_db
from mlnlite.io.mln_reader import read_mln
from mlnlite.logic.database import Database
from mlnlite.logic.model import MLN


def add_model_arguments(p: argparse.ArgumentParser, evidence_required: bool = False) -> None:
    """Add ``-i -e -q -cw -ow`` as Alchemy spells them."""
    p.add_argument("-i", required=True, metavar="MODEL.mln[,MORE.mln]", help="input model(s)")
    p.add_argument(
        "-e", required=evidence_required, default="", metavar="A.db[,B.db]", help="evidence"
    )
    p.add_argument(
        "-q", default="", metavar="P,Q(x,A)", help="query predicates (Name or Name/arity) or atoms"
    )
    p.add_argument("-cw", default="", metavar="P,Q", help="closed-world predicates")
    p.add_argument("-ow", default="", metavar="P,Q", help="open-world predicates")
    add_world_argument(p)


def add_world_argument(p: argparse.ArgumentParser) -> None:
    """Add ``--open-unmentioned``: mlnlite's earlier world rule instead of Alchemy's."""
    p.add_argument(
        "--open-unmentioned",
        action="store_true",
        help="predicates without atoms in the evidence are open-world unless -cw names "
        "them (default: every non-query predicate is closed-world unless -ow names it, "
        "as in Alchemy)",
    )


def split_list(text: str) -> list[str]:
    """Split ``a,b(x,y),c`` at commas outside parentheses."""
    out, depth, cur = [], 0, ""
    for ch in text:
        depth += ch == "("
        depth -= ch == ")"
        if ch == "," and depth == 0:
            if cur.strip():
                out.append(cur.strip())
            cur = ""
        else:
            cur += ch
    if cur.strip():
        out.append(cur.strip())
    return out


def load_model(args: Any) -> MLN:
    """Read the ``-i`` files."""
    files = split_list(args.i)
    return read_mln(*files)


def load_evidence(args: Any, mln: MLN) -> Database:
    """Read the ``-e`` files into one database (later files override earlier atoms).

    Each is a ``.db`` file, a DuckDB file (``.duckdb``) or a folder of
    Parquet/CSV tables (:mod:`mlnlite.io.tables`).
    """
    db = Database(source=args.e or "<no evidence>")
    for path in split_list(args.e or ""):
        if _is_table_evidence(path):
            from mlnlite.io.tables import read_table_evidence

            part = read_table_evidence(path, mln)
        else:
            part = read_db(Path(path), mln)
        for pred, table in part.atoms.items():
            for a, v in table.items():
                db.set(pred, a, v)
        for f, table in part.functions.items():
            db.functions.setdefault(f, {}).update(table)
        for t, consts in part.type_constants.items():
            db.type_constants.setdefault(t, []).extend(consts)
        db.warnings.extend(part.warnings)
    return db


def input_files(args: Any, flags: Sequence[str]) -> list[tuple[str, str]]:
    """Return ``(flag, path)`` for every file the given flags (``-i``, ``-e``, ...) name."""
    out = []
    for flag in flags:
        value = getattr(args, flag.lstrip("-"), None)
        for path in split_list(value or ""):
            out.append((flag, path))
    return out


def _is_table_evidence(path: str) -> bool:
    p = Path(path)
    return p.is_dir() or p.suffix.lower() in (".duckdb", ".ddb")


def check_output_path(path: str, flag: str, inputs: Sequence[tuple[str, str]] = ()) -> Path:
    """Refuse an output path that cannot be written, before any work is done.

    The directory must exist and the path must not be a directory; an existing
    file must be writable; it must not be one of ``inputs`` (``(flag, path)``
    pairs: writing results over the model or the evidence would destroy it), by
    resolved path or by ``os.path.samefile`` (hard links). Raises
    :class:`~mlnlite.errors.MLNFileError`.
    """
    import os

    from mlnlite.errors import MLNFileError

    p = Path(path)
    for in_flag, in_path in inputs:
        if not in_path:
            continue
        same = os.path.realpath(in_path) == os.path.realpath(path)
        if not same and p.exists() and Path(in_path).exists():
            try:
                same = os.path.samefile(in_path, path)
            except OSError:
                same = False
        if same:
            raise MLNFileError(
                f"{flag} {path} is the input file given to {in_flag}: writing it would "
                "overwrite the input",
                suggestion=f"give {flag} another file name",
            )
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise MLNFileError(
            f"{flag} {path} is a directory", suggestion="give a file name inside it"
        )
    if not parent.is_dir():
        raise MLNFileError(
            f"{flag} {path}: the directory {parent} does not exist",
            suggestion="create it first or write elsewhere",
        )
    if (p.exists() and not os.access(p, os.W_OK)) or not os.access(parent, os.W_OK):
        raise MLNFileError(f"{flag} {path} is not writable")
    return p


def refuse_bad_flags(checks: Sequence[tuple[str, object, bool, str]]) -> None:
    """Raise one message for the first ``(flag, value, ok, allowed)`` whose ``ok`` is false.

    Called before any file is read, so a bad number costs no work.
    """
    from mlnlite.errors import MLNValueError

    for flag, value, ok, allowed in checks:
        if not ok:
            raise MLNValueError(f"{flag} must be {allowed}. Got {value} instead.")


def finite(x: float | None) -> bool:
    """Say whether ``x`` is a finite number (argparse's float() accepts nan and inf)."""
    import math

    return x is not None and math.isfinite(x)


def check_not_included(mln: MLN, outputs: Sequence[tuple[str, str | None]]) -> None:
    """Refuse an output path naming a file the model includes (known once it is read)."""
    import os

    from mlnlite.errors import MLNFileError

    read = {os.path.realpath(s) for s in mln.sources}
    for flag, path in outputs:
        if path and os.path.realpath(path) in read:
            raise MLNFileError(
                f"{flag} {path} is a file the model includes: writing it would overwrite "
                "the input",
                suggestion=f"give {flag} another file name",
            )


def positive_int(text: str) -> int:
    """Parse an int >= 1; argparse type."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive int, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive int, got {v}")
    return v


_SIZE_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "m": 1e6, "mb": 1e6, "g": 1e9, "gb": 1e9,
               "t": 1e12, "tb": 1e12}  # fmt: skip


def parse_size(text: str) -> float:
    """Parse a memory size: ``4G``, ``500MB``, ``1.5e9`` (bytes); argparse type."""
    import re

    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]*)\s*", text)
    unit = m.group(2).lower() if m else ""
    if not m or unit not in _SIZE_UNITS or float(m.group(1)) <= 0:
        raise argparse.ArgumentTypeError(
            f"bad memory size {text!r}: give bytes or a number with K, M, G or T (e.g. 4G)"
        )
    return float(m.group(1)) * _SIZE_UNITS[unit]


def add_grounder_argument(parser: Any) -> None:
    """Add ``--grounder``: where the joins of grounding run (in numpy or in DuckDB)."""
    parser.add_argument(
        "--grounder", choices=("memory", "duckdb", "auto"), default="memory",
        help="where the joins run [memory; auto: DuckDB when the estimate exceeds the "
        "memory budget]",
    )


def add_backend_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--backend``, ``--address`` and ``--workers``: where inference or learning runs."""
    p.add_argument(
        "--backend", choices=("single", "ray"), default="single",
        help="single: this process; ray: partitioned over Ray workers (docs/DISTRIBUTED.md) "
        "[single]",
    )
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="with --backend ray: the Ray cluster (host:6379, ray://host:10001 or "
                   "auto) [a local Ray]")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="with --backend ray: workers [the CPUs of the Ray cluster]")


def check_backend_arguments(args: Any) -> None:
    """Refuse ``--address`` / ``--workers`` without ``--backend ray`` (they would do nothing)."""
    if getattr(args, "backend", "single") == "ray":
        return
    given = [f for f, v in (("--address", getattr(args, "address", None)),
                            ("--workers", getattr(args, "workers", None))) if v is not None]
    if given:
        from mlnlite.errors import MLNValueError

        raise MLNValueError(
            f"{' and '.join(given)} {'is' if len(given) == 1 else 'are'} for the Ray "
            "backend, and this run is in one process",
            suggestion="add --backend ray to run on Ray workers, or leave "
            f"{' and '.join(given)} out",
        )


def backend_from_args(args: Any) -> object | None:
    """Return the front door's ``backend=`` for ``--backend`` (None: this process)."""
    if getattr(args, "backend", "single") != "ray":
        return None
    from mlnlite.distributed.front import RayBackend

    return RayBackend(address=args.address, workers=args.workers)


def add_memory_argument(p: argparse.ArgumentParser) -> None:
    """Add ``--max-memory``: the grounding memory budget."""
    p.add_argument(
        "--max-memory",
        type=parse_size,
        default=None,
        metavar="SIZE",
        help="refuse to ground when the estimated peak memory exceeds SIZE (e.g. 4G) "
        "[80%% of the memory available]",
    )


def shorten(text: str, width: int = 120) -> str:
    """Cut a long clause (an expanded EXIST has thousands of characters) for a terminal line."""
    if len(text) <= width:
        return text
    n_lits = text.count(" v ") + 1
    return f"{text[: width - 30].rstrip()} ... ({n_lits:,} literals, {len(text):,} characters)"


def warn(lines: list[str]) -> None:
    """Print warnings to stderr."""
    for w in lines:
        print(f"warning: {w}", file=sys.stderr)


def peak_rss_mb() -> float:
    """Peak resident memory of this process in MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
