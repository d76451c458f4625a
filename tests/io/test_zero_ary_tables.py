"""A 0-ary predicate in a table is evidence as in a ``.db`` file (session 10 fix).

Before, ``add_table`` dropped (or failed on) the rows of a table with no argument
column, and the DuckDB grounder's table indexing copied that. Oracle: the ``.db``
text ``Rain()`` / ``!Rain()`` / ``?Rain()`` / ``0.3 Rain()``: the same atoms in the
``Database``, the same evidence keys in ``build_table_evidence``, and the same exact
marginals from the command line with either grounder.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.cli import main
from mlnlite.errors import MLNEvidenceError
from mlnlite.grounding.evidence import build_evidence, parse_query
from mlnlite.grounding.table_evidence import build_table_evidence
from mlnlite.io import parse_mln
from mlnlite.io.db_reader import parse_db
from mlnlite.logic.database import Database
from mlnlite.logic.tables import TableEvidence

pd = pytest.importorskip("pandas")
pa = pytest.importorskip("pyarrow")
pytest.importorskip("duckdb")

MODEL = """
person = {A, B}
Rain()
Wet(person)
1.0 Rain() => Wet(x)
0.5 Wet(x)
"""
TEXT = {1.0: "Rain()", 0.0: "!Rain()", None: "?Rain()", 0.3: "0.3 Rain()"}


@pytest.mark.parametrize("value", list(TEXT))
def test_a_zero_ary_atom_reads_the_same_with_or_without_parentheses(value):
    # Until session 11 the reader refused `0.3 Rain()` (it expected a constant after
    # the soft evidence's '('); `0.3 Rain` was read.
    mln = parse_mln(MODEL)
    bare = TEXT[value].replace("()", "")
    assert parse_db(TEXT[value] + "\n", mln).atoms == parse_db(bare + "\n", mln).atoms
    assert parse_db(TEXT[value] + "\n", mln).atoms["Rain"] == {(): value}


def _tables(value, repeats: int, with_truth: bool):
    # A true atom needs no truth column, but a table with no column at all has no
    # rows in pandas or Arrow: the 0-ary table always carries `truth`.
    truth = [value] * repeats
    dtype = "float64" if with_truth or value is None else None
    return {"Rain": pd.DataFrame({"truth": truth}, dtype=dtype)}


@settings(max_examples=30, deadline=None)
@given(
    st.sampled_from(list(TEXT)),
    st.integers(1, 3),
    st.booleans(),
    st.sampled_from(["", "Wet", "Wet,Rain"]),
)
def test_a_zero_ary_table_is_the_db_files_evidence(value, repeats, with_truth, query):
    mln = parse_mln(MODEL)
    want_db = parse_db(TEXT[value] + "\n", mln)
    frames = _tables(value, repeats, with_truth)
    got_db = Database.from_frames(frames, mln)
    assert got_db.atoms["Rain"] == want_db.atoms["Rain"] == {(): value}
    specs = parse_query(query, mln) if query else []
    want = build_evidence(mln, want_db, specs)
    te = TableEvidence([("Rain", pa.Table.from_pandas(frames["Rain"], preserve_index=False), "")])
    got = build_table_evidence(mln, te, specs)
    for name, tw in want.predicates.items():
        tg = got.predicates[name]
        assert (tg.closed_world, tg.is_query, tg.n_atoms) == (
            tw.closed_world,
            tw.is_query,
            tw.n_atoms,
        )
        for f in ("true_keys", "false_keys", "unknown_keys", "soft_keys", "soft_probs"):
            assert np.array_equal(getattr(tg, f), getattr(tw, f)), (name, f)


def test_a_zero_ary_table_given_twice_differently_is_a_located_error():
    mln = parse_mln(MODEL)
    frame = pd.DataFrame({"truth": [1.0, 0.0]})
    for build in (
        lambda: Database.from_frames({"Rain": frame}, mln),
        lambda: build_table_evidence(
            mln,
            TableEvidence([("Rain", pa.Table.from_pandas(frame, preserve_index=False), "")]),
            [],
        ),
    ):
        with pytest.raises(MLNEvidenceError, match=r"row 2: atom Rain\(\) is given again"):
            build()


@pytest.mark.parametrize("value", [1.0, 0.0])
def test_the_cli_gives_the_db_files_marginals_from_zero_ary_tables(value, tmp_path, capsys):
    from mlnlite.io.tables import write_table_folder

    mln = parse_mln(MODEL)
    model = tmp_path / "m.mln"
    model.write_text(MODEL)
    db_file = tmp_path / "e.db"
    db_file.write_text(TEXT[value] + "\n")
    db = parse_db(TEXT[value] + "\n", mln)
    write_table_folder(db, tmp_path / "folder", mln, fmt="csv")
    db.to_duckdb(str(tmp_path / "e.duckdb"), mln)
    results = []
    for ev, grounder in (
        (db_file, "memory"),
        (tmp_path / "folder", "memory"),
        (tmp_path / "folder", "duckdb"),
        (tmp_path / "e.duckdb", "duckdb"),
    ):
        out = tmp_path / f"{ev.name}-{grounder}.result"
        assert (
            main(
                [
                    "infer",
                    "-i",
                    str(model),
                    "-e",
                    str(ev),
                    "-q",
                    "Wet",
                    "-r",
                    str(out),
                    "--exact",
                    "--grounder",
                    grounder,
                ]
            )
            == 0
        )
        results.append(out.read_text())
    capsys.readouterr()
    assert len(set(results)) == 1, results
    # and the network streamed to disk by the DuckDB grounder from the tables
    net = tmp_path / "n.mlnnet"
    assert (
        main(
            [
                "ground",
                "-i",
                str(model),
                "-e",
                str(tmp_path / "folder"),
                "-q",
                "Wet",
                "--grounder",
                "duckdb",
                "--out",
                str(net),
            ]
        )
        == 0
    )
    out = tmp_path / "net.result"
    assert main(["infer", "--network", str(net), "-r", str(out), "--exact"]) == 0
    assert out.read_text() == results[0]
