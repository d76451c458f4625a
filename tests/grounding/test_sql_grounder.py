"""The DuckDB grounder gives exactly the in-memory grounder's network.

On every shipped benchmark (the .mln/.db pairs of ../shared/benchdata, found by
the walk of tests/io/test_benchdata_walk.py; skipped with a message without
it) and on random small models (hypothesis). Networks are compared after
canonical sorting: atom names in order, and the multiset of (literals,
weight, hard) rows. To keep this test's time modest, benchmarks whose join bound
exceeds BOUND_LIMIT ground clauses, with more than CLAUSE_LIMIT first-order
clauses (DuckDB plans one query per clause, ~50 ms each on a loaded machine), or
whose model file is above MODEL_BYTES_LIMIT are left out: Tuffy's ``class``
(evidence 3.4 MB), ``rc1000`` and ``ie``, LoMRF's TestUniversityEvidence_BIG,
pracmln's ``object-recognition`` (two models) and ``meals`` (a 2.4 MB model of
19,591 formulas). ``cse`` is in. With MLNLITE_SQL_ALL_BENCHMARKS=1 every one
but ``class`` and ``meals`` is compared (all equal on 2026-12-23; about 5 minutes
on the loaded 2-core machine).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNError
from mlnlite.grounding import ground
from mlnlite.grounding.grounder import estimate
from mlnlite.io import parse_mln, read_dbs, read_mln
from mlnlite.io.db_reader import parse_db

pytest.importorskip("duckdb")
pa = pytest.importorskip("pyarrow")

ROOT = Path(__file__).resolve().parents[2].parent / "shared" / "benchdata"
ALL = os.environ.get("MLNLITE_SQL_ALL_BENCHMARKS") == "1"
BOUND_LIMIT = 3e6 if ALL else 6e5
CLAUSE_LIMIT = 10**9 if ALL else 400
MODEL_BYTES_LIMIT = 500_000


@pytest.fixture(autouse=True)
def every_join_in_sql(monkeypatch):
    """Run every clause in SQL: by default small joins go to numpy (MIN_SQL_BOUND)."""
    from mlnlite.grounding import sql

    monkeypatch.setattr(sql, "MIN_SQL_BOUND", 0)


def canonical(net):
    atoms = [net.atom_name(i) for i in range(net.n_atoms)]
    rows = sorted(
        (tuple(net.clause(c).tolist()), float(net.weights[c]), bool(net.hard[c]))
        for c in range(net.n_clauses)
    )
    blocks = sorted(tuple(sorted(net.block(b).tolist())) for b in range(net.n_blocks))
    return atoms, rows, blocks, net.is_query.tolist()


def _outcome(mln, db, query, grounder, **kw):
    try:
        return canonical(ground(mln, db, query, grounder=grounder, **kw))
    except MLNError as err:
        return (type(err).__name__, err.message)


def _disk_outcome(mln, db, query, path, **kw):
    """Ground to a .mlnnet (propagating as in memory) and open it; an error's type."""
    from mlnlite.grounding.network_file import open_network
    from mlnlite.grounding.sql import ground_to_disk

    try:
        ground_to_disk(mln, db, path, query, **kw)
    except MLNError as err:
        return (type(err).__name__,)
    return canonical(open_network(path))


def _tables_of(db, mln):
    """The same evidence as table evidence (Arrow tables, the database's order); None if not."""
    from mlnlite.logic.tables import TableEvidence

    if db.functions or db.type_constants:
        return None  # no table form
    frames = db.to_frames(mln)
    return TableEvidence([(p, pa.Table.from_pandas(f, preserve_index=False), "")
                          for p, f in frames.items()])


def _same_outcome(want, got):
    """Networks equal; for an error, the same kind (the disk path may name another clause)."""
    return got == (want[:1] if isinstance(want[0], str) else want)


def _pairs():
    if not ROOT.is_dir():
        return []
    import re

    mlns = sorted(ROOT.rglob("*.mln"))
    included = set()
    for p in mlns:
        for m in re.finditer(r'#include\s+"([^"]+)"', p.read_text(errors="replace")):
            included.add((p.parent / m.group(1)).resolve())
    pairs = []
    for d in sorted(ROOT.rglob("*.db")):
        near = [p for p in mlns if p.resolve() not in included
                and p.parent in (d.parent, d.parent.parent, d.parent.parent / "mlns")]
        if near:
            pairs.append((near, d))
    return pairs


@pytest.mark.skipif(not ROOT.is_dir(), reason=f"benchmark data not present at {ROOT}")
def test_duckdb_grounder_equals_memory_on_every_benchmark(tmp_path):
    compared, skipped, from_tables = 0, [], 0
    for near, d in _pairs():
        for p in near:
            if p.stat().st_size > MODEL_BYTES_LIMIT:
                skipped.append(os.path.relpath(p, ROOT))
                break
            try:
                mln = read_mln(p)
                db = read_dbs(d, mln, split=False)[0]
            except MLNError:
                continue
            in_db = {k for k, v in db.atoms.items() if v}
            query = [q for q in mln.predicates if q not in in_db] or [next(iter(mln.predicates))]
            try:
                bounds = [e.bound for e in estimate(mln, db, query)]
            except MLNError:
                bounds = []
            if sum(bounds) > BOUND_LIMIT or len(bounds) > CLAUSE_LIMIT:
                skipped.append(os.path.relpath(d, ROOT))
                break
            want = _outcome(mln, db, query, "memory")
            got = _outcome(mln, db, query, "duckdb")
            assert got == want, f"{p.name} with {d}"
            disk = _disk_outcome(mln, db, query, tmp_path / f"{compared}.mlnnet")
            assert _same_outcome(want, disk), f"{p.name} with {d} (ground_to_disk)"
            tables = _tables_of(db, mln)
            if tables is not None:  # the evidence as tables, never a Database
                disk = _disk_outcome(mln, tables, query, tmp_path / f"t{compared}.mlnnet")
                assert _same_outcome(want, disk), f"{p.name} with {d} (tables, ground_to_disk)"
                from_tables += 1
            compared += 1
            break
    assert compared >= 40, (compared, skipped)
    assert from_tables >= 30, from_tables
    assert len(skipped) <= (4 if ALL else 9), skipped


MODEL = """
t = {A, B, C, 1, 2}
P(t)
Q(t, t)
R(t)
S(t, t!)
"""
FORMULAS = [
    "1.2 P(x) => R(x)",
    "0.7 Q(x, y) ^ P(x) => P(y)",
    "-0.4 Q(x, y) ^ Q(y, z) => Q(x, z)",
    "Q(x, y) => Q(y, x).",
    "0.5 Q(x, y) ^ x != y => R(y)",
    "0.3 P(x) ^ x < y => Q(x, y)",
    "0.9 !P(A) v R(x)",
    "1.1 S(x, y) => P(y)",
    "0.6 Q(x, x) => R(x)",
    "2 R(x) ^ P(y) ^ x >= y => Q(y, x)",
    "-1 P(x) v R(x)",
]
LINES = ["P(A)", "!P(B)", "?P(C)", "Q(A,B)", "Q(B,C)", "!Q(C,A)", "R(1)", "0.6 R(2)", "Q(1,2)",
         "S(A,B)", "?Q(2,2)", "Q(C,C)"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.sampled_from(FORMULAS), min_size=1, max_size=5, unique=True),
    st.lists(st.sampled_from(LINES), max_size=8, unique=True),
    st.sampled_from([["R"], ["P", "R"], ["Q"], ["P", "Q", "R", "S"], ["R", "S"]]),
    st.booleans(),
)
def test_duckdb_grounder_equals_memory_on_random_models(formulas, lines, query, open_p):
    import tempfile

    mln = parse_mln(MODEL + "\n".join(formulas) + "\n")
    db = parse_db("\n".join(lines) + "\n", mln)
    ow = ["P"] if open_p and "P" not in query else []
    want = _outcome(mln, db, query, "memory", open_world=ow)
    got = _outcome(mln, db, query, "duckdb", open_world=ow)
    assert got == want
    with tempfile.TemporaryDirectory() as tmp:
        disk = _disk_outcome(mln, db, query, Path(tmp) / "n.mlnnet", open_world=ow)
        tables = _disk_outcome(mln, _tables_of(db, mln), query, Path(tmp) / "t.mlnnet",
                               open_world=ow)
    assert _same_outcome(want, disk)
    assert tables == disk  # table evidence: the Database path's network, or its error
    if not isinstance(want[0], str):
        assert np.isfinite(len(want[1]))


@pytest.mark.skipif(not ROOT.is_dir(), reason=f"benchmark data not present at {ROOT}")
def test_default_routing_of_small_joins_gives_the_same_network(monkeypatch):
    """With the default MIN_SQL_BOUND, big joins in SQL and small ones in numpy: same network."""
    from mlnlite.grounding import sql

    monkeypatch.setattr(sql, "MIN_SQL_BOUND", 200_000)
    cse = ROOT / "tuffy-samples" / "samples" / "cse"
    mln = read_mln(cse / "prog.mln")
    db = read_dbs(cse / "evidence.db", mln, split=False)[0]
    in_db = {k for k, v in db.atoms.items() if v}
    query = [q for q in mln.predicates if q not in in_db]
    net = ground(mln, db, query, grounder="duckdb")
    n_sql = len(net.origin_text) - net.stats["small_join_clauses"] - \
        net.stats["sql_fallback_clauses"]
    assert 0 < n_sql < len(net.origin_text)  # both paths ran
    assert canonical(net) == canonical(ground(mln, db, query))


@pytest.mark.parametrize("bound", [0, 10**9])
def test_held_rows_are_limited_whether_joined_in_sql_or_numpy(monkeypatch, bound):
    """max_clauses bounds the rows held, for joins in SQL (bound 0) and in numpy (10^9)."""
    from mlnlite.errors import GroundingTooLargeError
    from mlnlite.grounding import sql

    monkeypatch.setattr(sql, "MIN_SQL_BOUND", bound)
    mln = parse_mln("t = {A, B, C, D, E}\nP(t)\nR(t, t)\n1.0 R(x, y) => P(x)\n")
    db = parse_db("", mln)
    assert ground(mln, db, "P,R", grounder="duckdb", max_clauses=25).n_clauses == 25
    with pytest.raises(GroundingTooLargeError, match="passed 25 ground clauses"):
        ground(mln, db, "P,R", grounder="duckdb", max_clauses=24)
