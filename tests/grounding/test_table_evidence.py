"""Table evidence indexed without a Database equals the Database path, errors included.

The oracle is the existing path: ``build_evidence`` over the ``Database`` that
``Database.from_frames`` / ``read_table_evidence`` make of the same tables
(itself tested against ``.db`` text in tests/io/test_tables.py). Compared: the
constants' numbering (names, per type), every predicate's key arrays and world
assumption; for bad tables, the error's exact text.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNError, MLNEvidenceError
from mlnlite.grounding.evidence import build_evidence, parse_query
from mlnlite.grounding.table_evidence import build_table_evidence
from mlnlite.io import parse_mln
from mlnlite.logic.database import Database
from mlnlite.logic.tables import TableEvidence

pd = pytest.importorskip("pandas")
pa = pytest.importorskip("pyarrow")
duckdb = pytest.importorskip("duckdb")

MODEL = """
person = {Anna, Bob, Chris, 7}
Friends(person, thing)
Smokes(person)
Likes(thing, thing)
Cancer(thing)
1.5 Smokes(x) => Cancer(Zed)
1.1 Friends(x, y) ^ Likes(y, z) => Cancer(z)
"""
PEOPLE = ["Anna", "Bob", "Chris", "7"]
THINGS = ["Zed", "a", "b", "7", "-12", "007", "Anna", "ü", "٣"]


def _same_evidence(a, b):
    assert tuple(a.domains.constant_names) == tuple(b.domains.constant_names)
    assert set(a.domains.of_type) == set(b.domains.of_type)
    for t in a.domains.of_type:
        assert np.array_equal(np.asarray(a.domains.of_type[t], np.int64),
                              np.asarray(b.domains.of_type[t], np.int64)), t
    assert np.array_equal(a.const_is_int, b.const_is_int)
    assert np.array_equal(a.const_int, b.const_int)
    for name, ta in a.predicates.items():
        tb = b.predicates[name]
        assert (ta.closed_world, ta.is_query, ta.n_atoms) == (tb.closed_world, tb.is_query,
                                                              tb.n_atoms), name
        for f in ("true_keys", "false_keys", "unknown_keys", "soft_keys", "soft_probs"):
            assert np.array_equal(getattr(ta, f), getattr(tb, f)), (name, f)
        assert (ta.query_keys is None) == (tb.query_keys is None)
        if ta.query_keys is not None:
            assert np.array_equal(ta.query_keys, tb.query_keys)


values = st.sampled_from([1.0, 0.0, None, 0.25, 0.9])


@st.composite
def tables(draw):
    """Tables of random atoms in a random predicate order, some rows repeated with their value."""
    out = {}
    preds = draw(st.permutations([("Friends", (PEOPLE, THINGS)), ("Smokes", (PEOPLE,)),
                                  ("Likes", (THINGS, THINGS)), ("Cancer", (THINGS,))]))
    for pred, doms in preds[:draw(st.integers(0, 4))]:
        keys = draw(st.lists(st.tuples(*[st.sampled_from(d) for d in doms]), unique=True,
                             max_size=10))
        rows = [(k, draw(values)) for k in keys]
        rows += [rows[i] for i in draw(st.lists(st.integers(0, len(rows) - 1), max_size=3))
                 ] if rows else []
        data = {f"a{j}": [r[0][j] for r in rows] for j in range(len(doms))}
        if draw(st.booleans()) or any(v != 1.0 for _, v in rows):
            data["truth"] = [r[1] for r in rows]
        out[pred] = pd.DataFrame(data)
    return out


@settings(max_examples=60, deadline=None)
@given(tables(), st.sampled_from(["", "Cancer", "Smokes,Likes", "Cancer(Zed)"]),
       st.booleans())
def test_table_evidence_equals_the_database_path(frames, query, open_unmentioned):
    mln = parse_mln(MODEL)
    specs = parse_query(query, mln) if query else []
    want = build_evidence(mln, Database.from_frames(frames, mln), specs,
                          open_unmentioned=open_unmentioned)
    te = TableEvidence([(p, pa.Table.from_pandas(f, preserve_index=False), "")
                        for p, f in frames.items()])
    got = build_table_evidence(mln, te, specs, open_unmentioned=open_unmentioned)
    _same_evidence(got, want)


BAD = [
    {"Friends": {"x": ["Anna"]}},
    {"Smokes": {"x": [1.5]}},
    {"Smokes": {"x": [3.0, 2.5]}},
    {"Smokes": {"x": [True]}},
    {"Smokes": {"x": ["Anna", "Eve"]}},
    {"Smokes": {"x": ["Anna", "Bob"], "truth": [1, 2]}},
    {"Smokes": {"x": ["Anna", "Bob"], "truth": [0.5, -0.25]}},
    {"Smokes": {"x": ["Anna"], "truth": ["yes"]}},
    {"Smokes": {"x": ["Anna", "Bob"], "truth": ["1", "maybe"]}},
    {"Smokes": {"x": ["Anna"], "truth": [[1]]}},
    {"Smokes": {"x": ["Anna", "Bob", "Anna"], "truth": [1, 1, 0]}},
    {"Smokes": {"x": ["Anna", "Bob", "Anna", "Bob"], "truth": [None, 1, None, 0.5]}},
    {"Friends": {"x": ["Anna", "Bob", "Anna"], "y": ["a", "b", "a"], "truth": [0, 1, None]}},
    {"Smokes": {"x": ["Anna", None]}},
    {"Cancer": {"x": ["a", "  "]}},
    {"Cancer": {"x": [1, None]}},
    {"Smoke": {"x": ["Anna"]}},
]


@pytest.mark.parametrize("frames", BAD)
def test_bad_tables_give_the_database_paths_located_error(frames):
    mln = parse_mln(MODEL)
    with pytest.raises(MLNEvidenceError) as want:
        Database.from_frames(frames, mln)
    te = TableEvidence([(p, t, "") for p, t in frames.items()])
    with pytest.raises(MLNEvidenceError) as got:
        build_table_evidence(mln, te, [])
    assert got.value.message == want.value.message
    assert got.value.suggestion == want.value.suggestion


TEXT_MODEL = """
Code(thing, thing)
Flag(thing)
1.0 Code(x, y) => Flag(x)
"""
TEXT_CONSTANTS = ["007", "1e3", "true", "NaN", "0x1F", "-0", " 5", "null"]


@pytest.mark.parametrize("fmt", ["csv", "parquet", "duckdb"])
def test_files_read_as_tables_equal_the_database_path(tmp_path, fmt):
    from mlnlite.io.tables import open_table_evidence, read_table_evidence, write_table_folder

    tmln = parse_mln(TEXT_MODEL)
    db = Database()
    for i, c in enumerate(TEXT_CONSTANTS):
        db.set("Code", (c, TEXT_CONSTANTS[-1 - i]), [1.0, 0.0, None, 0.5][i % 4])
        db.set("Flag", (c,), 1.0)
    if fmt == "duckdb":
        path = tmp_path / "ev.duckdb"
        db.to_duckdb(str(path), tmln)
    else:
        path = tmp_path / "ev"
        write_table_folder(db, path, tmln, fmt=fmt)
    specs = parse_query("Flag", tmln)
    want = build_evidence(tmln, read_table_evidence(path, tmln), specs)
    _same_evidence(build_table_evidence(tmln, open_table_evidence(path, tmln), specs), want)


def test_a_hand_written_csv_locates_its_bad_rows_as_tables_too(tmp_path):
    from mlnlite.io.tables import open_table_evidence, read_table_evidence

    tmln = parse_mln(TEXT_MODEL)
    folder = tmp_path / "ev"
    folder.mkdir()
    for text in ("a,b,truth\n007,1e3,1\ntrue,NaN,maybe\n", "a,b\n007,\n",
                 "a,b,truth\n1,2,1\n1,2,?\n", "a,b,truth\n1,2,TRUE\n3,4, 0.5\n5,6,1.5\n"):
        (folder / "Code.csv").write_text(text)
        with pytest.raises(MLNError) as want:
            read_table_evidence(folder, tmln)
        with pytest.raises(MLNError) as got:
            build_table_evidence(tmln, open_table_evidence(folder, tmln), [])
        assert got.value.message == want.value.message, text


def test_the_cli_grounds_a_table_folder_without_a_database(tmp_path, monkeypatch, capsys):
    """``ground -e folder --grounder duckdb --out`` never builds a Database; same network."""
    from mlnlite.cli import ground as ground_cli
    from mlnlite.cli import main
    from mlnlite.grounding.network_file import open_network
    from mlnlite.io import tables as io_tables
    from mlnlite.io.tables import write_table_folder

    mln = parse_mln(MODEL)
    db = Database.from_frames({"Friends": {"a": ["Anna", "Bob"], "b": ["a", "7"]},
                               "Likes": {"a": ["a", "7"], "b": ["Zed", "b"],
                                         "truth": [1, None]}}, mln)
    write_table_folder(db, tmp_path / "ev", mln)
    (tmp_path / "m.mln").write_text(MODEL)
    (tmp_path / "m.db").write_text("Friends(Anna, a)\nFriends(Bob, 7)\nLikes(a, Zed)\n"
                                   "?Likes(7, b)\n")
    argv = ["ground", "-i", str(tmp_path / "m.mln"), "-q", "Cancer", "--grounder", "duckdb"]
    assert main([*argv, "-e", str(tmp_path / "m.db"), "--out", str(tmp_path / "a.mlnnet")]) == 0

    def no_database(*args, **kwargs):
        raise AssertionError("table evidence was read into a Database")

    monkeypatch.setattr(ground_cli, "load_evidence", no_database)
    monkeypatch.setattr(io_tables, "add_table", no_database)
    assert main([*argv, "-e", str(tmp_path / "ev"), "--out", str(tmp_path / "b.mlnnet")]) == 0
    a, b = open_network(tmp_path / "a.mlnnet"), open_network(tmp_path / "b.mlnnet")
    assert [a.atom_name(i) for i in range(a.n_atoms)] == [b.atom_name(i) for i in range(b.n_atoms)]
    for f in ("clause_ptr", "clause_lits", "weights", "hard", "clause_origin", "multiplicity"):
        assert np.array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f))), f
    # A bad table: a located error, exit status 1, no traceback.
    (tmp_path / "ev" / "Likes.parquet").unlink()
    (tmp_path / "ev" / "Likes.csv").write_text("a,b,truth\na,Zed,1\n7,b,2\n")
    capsys.readouterr()
    assert main([*argv, "-e", str(tmp_path / "ev"), "--out", str(tmp_path / "c.mlnnet")]) == 1
    err = capsys.readouterr().err
    assert "Likes.csv), column 'truth', row 2: truth value 2 is not" in err
    assert "Traceback" not in err
    assert not (tmp_path / "c.mlnnet").exists()


@settings(max_examples=40, deadline=None)
@given(st.lists(st.text(max_size=6), max_size=40), st.integers(1, 7))
def test_the_header_written_in_chunks_is_json_dumps_text(names, chunk):
    """network_file._dump_header streams the names (ConstantNames too): the same bytes."""
    import io
    import json

    from mlnlite.grounding.network_file import _dump_header
    from mlnlite.grounding.table_evidence import ConstantNames

    header = {"format": "x", "predicate_names": ['"constant_names": []', "P"],
              "constant_names": [], "origin_text": ["a"], "stats": {"s": 1.0}}
    want = json.dumps(dict(header, constant_names=names))
    for seq in (tuple(names), ConstantNames(pa.array(names, pa.string()))):
        fh = io.StringIO()
        _dump_header(header, seq, fh, chunk=chunk)
        assert fh.getvalue() == want
