"""``mlnlite ground``: ground a model, print the network's statistics, export it."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from mlnlite.cli.common import (
    add_grounder_argument,
    add_memory_argument,
    add_model_arguments,
    check_not_included,
    check_output_path,
    input_files,
    load_evidence,
    load_model,
    peak_rss_mb,
    refuse_bad_flags,
    shorten,
    split_list,
    warn,
)
from mlnlite.errors import MLNFileError

# The grounder's default, repeated here so the parser is built without importing numpy.
DEFAULT_MAX_CLAUSES = 50_000_000


def register(subparsers: Any) -> None:
    """Add the ``ground`` parser."""
    p = subparsers.add_parser(
        "ground",
        help="ground a model given evidence; print the network's size; export WCNF/CNF",
        description="Ground a model and report the ground network.",
        allow_abbrev=False,
    )
    add_model_arguments(p)
    p.add_argument("--wcnf", metavar="OUT.wcnf", help="write the network as weighted MaxSAT")
    p.add_argument("--cnf", metavar="OUT.cnf", help="write the clauses as DIMACS CNF")
    p.add_argument("--stats", action="store_true", help="also print per-formula counts")
    p.add_argument("--show", type=int, default=0, metavar="N", help="print N ground clauses")
    p.add_argument(
        "--max-clauses",
        type=float,
        default=DEFAULT_MAX_CLAUSES,
        help=f"refuse above this estimate [{DEFAULT_MAX_CLAUSES:,}]",
    )
    add_memory_argument(p)
    p.add_argument(
        "--out", metavar="NET.mlnnet",
        help="write the network to disk, memory-mapped (read by `infer --network`); with "
        "--grounder duckdb it streams there, never whole in memory (hard units and blocks "
        "propagated as in memory)",
    )
    add_grounder_argument(p)
    p.add_argument("--temp-dir", metavar="DIR", help="where DuckDB spills [system temp]")
    p.set_defaults(run=run)


def run(args: Any) -> int:
    """Run ``ground``."""
    # Imported here, not at the top, so `mlnlite --version` and `--help` start fast.
    from mlnlite.grounding import ground
    from mlnlite.grounding.components import component_labels
    from mlnlite.grounding.export import write_cnf, write_wcnf
    from mlnlite.io.atomic import atomic_output

    refuse_bad_flags([
        ("--max-clauses", args.max_clauses, args.max_clauses >= 1,  # false for nan
         "a number in the range [1, inf)"),
        ("--show", args.show, args.show >= 0, "an int in the range [0, inf)"),
    ])  # fmt: skip
    inputs = input_files(args, ("-i", "-e"))
    for flag, path in (("--wcnf", args.wcnf), ("--cnf", args.cnf)):
        if path:
            check_output_path(path, flag, inputs)
    if args.wcnf and args.cnf:
        check_output_path(args.cnf, "--cnf", [("--wcnf", args.wcnf)])
    t0 = time.perf_counter()
    mln = load_model(args)
    check_not_included(mln, [("--wcnf", args.wcnf), ("--cnf", args.cnf)])
    tables = _table_evidence(args, mln)
    db = tables if tables is not None else load_evidence(args, mln)
    warn(mln.warnings + db.warnings)
    t_read = time.perf_counter() - t0
    if args.out:
        return _ground_out(args, mln, db, t_read)
    net = ground(
        mln,
        db,
        split_list(args.q),
        split_list(args.cw),
        split_list(args.ow),
        max_clauses=args.max_clauses,
        max_memory=args.max_memory,
        open_unmentioned=args.open_unmentioned,
        progress=sys.stderr.isatty(),
        on_estimate=lambda bound: print(
            f"grounding: at most {bound:,.0f} ground clauses (estimate)", file=sys.stderr
        ),
        grounder=args.grounder,
    )
    n_comp, _ = component_labels(net)
    n_soft = net.n_clauses - net.n_hard
    print(f"ground atoms:      {net.n_atoms:,} ({int(net.is_query.sum()):,} query)")
    print(f"ground clauses:    {net.n_clauses:,} ({n_soft:,} soft, {net.n_hard:,} hard)")
    print(f"blocks:            {net.n_blocks:,}")
    print(f"components:        {n_comp:,}")
    print(f"estimate (bound):  {net.stats.get('estimate', 0):,.0f}")
    print(f"seconds:           read {t_read:.2f}, ground {net.stats.get('seconds', 0):.2f}")
    print(f"peak memory:       {peak_rss_mb():.0f} MB")
    if args.stats:
        import numpy as np

        counts = np.bincount(net.clause_origin, minlength=len(net.origin_text))
        print("ground clauses per first-order clause (first origin of merged rows):")
        for k, text in enumerate(net.origin_text):
            print(f"  {counts[k]:>10,}  {shorten(text)}")
    for c in range(min(args.show, net.n_clauses)):
        w = "hard" if net.hard[c] else f"{net.weights[c]:.4g}"
        print(f"  {w:>8}  {net.clause_text(c)}")
    for name, flag, writer in (("--wcnf", args.wcnf, write_wcnf), ("--cnf", args.cnf, write_cnf)):
        if flag:
            with atomic_output(flag, name) as fh:
                writer(net, fh)
            print(f"wrote {flag}")
    return 0


def _ground_out(args: Any, mln: Any, db: Any, t_read: float) -> int:
    """``ground --out NET.mlnnet``: stream from DuckDB, or ground in memory and write."""
    out = Path(args.out)
    if out.exists() and not (out / "header.json").is_file():
        raise MLNFileError(f"--out {out} exists and is not a network",
                           suggestion="give a new name ending in .mlnnet")
    check_output_path(str(out.parent / (out.name + ".check")), "--out")
    from mlnlite.grounding.network_file import open_network, write_network
    from mlnlite.grounding.sql import choose_grounder, ground_to_disk
    from mlnlite.logic.tables import TableEvidence

    q, cw, ow = split_list(args.q), split_list(args.cw), split_list(args.ow)
    grounder = args.grounder
    if grounder == "auto":
        grounder = choose_grounder(mln, db, q, cw, ow, open_unmentioned=args.open_unmentioned,
                                   max_memory=args.max_memory)
    t0 = time.perf_counter()
    if grounder != "duckdb" and isinstance(db, TableEvidence):
        db = _as_database(db, mln)  # the in-memory grounder reads a Database
    if grounder == "duckdb":
        ground_to_disk(mln, db, out, q, cw, ow, open_unmentioned=args.open_unmentioned,
                       max_memory=args.max_memory, temp_dir=args.temp_dir)
    else:
        from mlnlite.grounding import ground

        net = ground(mln, db, q, cw, ow, max_clauses=args.max_clauses,
                     max_memory=args.max_memory, open_unmentioned=args.open_unmentioned)
        write_network(net, out)
        del net
    t_ground = time.perf_counter() - t0
    net = open_network(out)
    print(f"ground atoms:      {net.n_atoms:,} ({int(net.is_query.sum()):,} query)")
    print(f"ground clauses:    {net.n_clauses:,} ({net.n_clauses - net.n_hard:,} soft, "
          f"{net.n_hard:,} hard)")
    print(f"blocks:            {net.n_blocks:,}")
    print(f"grounder:          {grounder}")
    print(f"seconds:           read {t_read:.2f}, ground and write {t_ground:.2f}")
    print(f"disk:              {net.disk_bytes / 1e6:,.1f} MB in {out}")
    print(f"peak memory:       {peak_rss_mb():.0f} MB")
    return 0


def _table_evidence(args: Any, mln: Any) -> Any:
    """Return the ``-e`` tables, not read into a ``Database``, where the DuckDB grounder takes them.

    With ``--out`` and one ``-e`` that is a folder or a DuckDB file (and a grounder
    other than ``memory``), the tables go to the grounder as Arrow columns: a
    ``Database`` of every row costs a Python object per row and per constant
    (~2 GB for 5.75 M rows). Else None (the evidence is read as before).
    """
    paths = split_list(args.e or "")
    if not args.out or args.grounder == "memory" or len(paths) != 1:
        return None
    from mlnlite.io.tables import is_table_evidence, open_table_evidence

    if not is_table_evidence(paths[0]):
        return None
    return open_table_evidence(paths[0], mln)


def _as_database(tables: Any, mln: Any) -> Any:
    """Return the ``Database`` of table evidence (``add_table``'s checks), for grounding in RAM."""
    from mlnlite.logic.database import Database
    from mlnlite.logic.tables import add_table

    db = Database(source=tables.source, warnings=list(tables.warnings))
    for pred, table, where in tables.tables:
        add_table(db, mln, pred, table, where)
    return db
