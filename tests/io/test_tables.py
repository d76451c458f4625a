"""Evidence as tables: round trips tables -> Database -> tables, located errors, -e forms."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNEvidenceError
from mlnlite.io import parse_mln
from mlnlite.io.db_reader import parse_db
from mlnlite.logic.database import Database

pd = pytest.importorskip("pandas")
pa = pytest.importorskip("pyarrow")
duckdb = pytest.importorskip("duckdb")

MODEL = """
person = {Anna, Bob, Chris, Dan, 7}
Friends(person, person)
Smokes(person)
Cancer(person)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
"""
PEOPLE = ["Anna", "Bob", "Chris", "Dan", "7"]


@pytest.fixture(scope="module")
def mln():
    return parse_mln(MODEL)


values = st.sampled_from([1.0, 0.0, None, 0.25, 0.9])


@st.composite
def databases(draw):
    db = Database()
    for pred, arity in (("Friends", 2), ("Smokes", 1), ("Cancer", 1)):
        keys = draw(st.lists(st.tuples(*[st.sampled_from(PEOPLE)] * arity), unique=True,
                             max_size=12))
        for k in keys:
            db.set(pred, k, draw(values))
    return db


@settings(max_examples=60, deadline=None)
@given(databases())
def test_database_to_frames_and_back(db):
    m = parse_mln(MODEL)
    frames = db.to_frames(m)
    back = Database.from_frames(frames, m)
    assert {p: a for p, a in back.atoms.items() if a} == {p: a for p, a in db.atoms.items() if a}
    # ... and through Arrow tables and DuckDB.
    con = duckdb.connect()
    for name, frame in frames.items():
        con.register(f"v_{name}", frame)
        con.execute(f'CREATE TABLE "{name}" AS SELECT * FROM v_{name}')
    again = Database.from_duckdb(con, m)
    assert {p: a for p, a in again.atoms.items() if a} == {
        p: a for p, a in db.atoms.items() if a}
    arrow = Database.from_frames({k: pa.Table.from_pandas(v) for k, v in frames.items()}, m)
    assert arrow.atoms == back.atoms


def test_frames_give_what_db_text_gives(mln):
    text = "Friends(Anna, Bob)\n!Friends(Bob, Anna)\n?Smokes(Chris)\n0.7 Cancer(Dan)\nSmokes(7)\n"
    want = parse_db(text, mln)
    got = Database.from_frames({
        "Friends": pd.DataFrame({"x": ["Anna", "Bob"], "y": ["Bob", "Anna"], "truth": [1, 0]}),
        "Smokes": pd.DataFrame({"x": ["Chris", "7"], "truth": [None, 1.0]}),
        "Cancer": {"p": ["Dan"], "truth": [0.7]},
    }, mln)
    assert got.atoms == want.atoms
    # Integer constants and no truth column (every row true).
    ints = Database.from_frames({"Smokes": pd.DataFrame({"x": [7]})}, mln)
    assert ints.atoms == {"Smokes": {("7",): 1.0}}


@pytest.mark.parametrize(
    ("tables", "pattern"),
    [
        ({"Friends": {"x": ["Anna"]}}, r"table 'Friends'.*1 argument column \(x\); "
         r"Friends\(person, person\) takes 2"),
        ({"Smokes": {"x": [1.5]}}, r"table 'Smokes', column 'x', row 1: constant 1.5 is a "
         "fraction"),
        ({"Smokes": {"x": [True]}}, r"table 'Smokes', column 'x', row 1: constants of type bool"),
        ({"Smokes": {"x": ["Anna", "Eve"]}}, r"column 'x', row 2: constant 'Eve' is not of the "
         "enumerated type 'person'"),
        ({"Smokes": {"x": ["Anna", "Bob"], "truth": [1, 2]}}, r"column 'truth', row 2: truth "
         "value 2 is not 0, 1"),
        ({"Smokes": {"x": ["Anna"], "truth": ["yes"]}}, r"column 'truth', row 1: truth value "
         "'yes' is not 0, 1"),
        ({"Smokes": {"x": ["Anna", "Bob", "Anna"], "truth": [1, 1, 0]}}, r"column 'truth', row 3:"
         r" atom Smokes\(Anna\) is given again with a different value \(0; row 1 gives 1\)"),
        ({"Smokes": {"x": ["Anna", None]}}, r"column 'x', row 2: missing constant"),
        ({"Smoke": {"x": ["Anna"]}}, r"table 'Smoke': no predicate 'Smoke'"),
    ],
)
def test_bad_tables_are_located(mln, tables, pattern):
    with pytest.raises(MLNEvidenceError, match=pattern):
        Database.from_frames(tables, mln)


def test_same_atom_twice_with_the_same_value_is_fine(mln):
    db = Database.from_frames({"Smokes": {"x": ["Anna", "Anna"], "truth": [1, 1]}}, mln)
    assert db.atoms == {"Smokes": {("Anna",): 1.0}}


def test_folder_and_duckdb_files(mln, tmp_path):
    from mlnlite.io.tables import read_table_evidence

    folder = tmp_path / "ev"
    folder.mkdir()
    frame = pd.DataFrame({"a": ["Anna", "Bob"], "b": ["Bob", "Chris"]})
    frame.to_parquet(folder / "Friends.parquet")
    (folder / "Smokes.csv").write_text("x,truth\nAnna,1\nChris,\n")
    db = read_table_evidence(folder, mln)
    assert db.atoms["Friends"] == {("Anna", "Bob"): 1.0, ("Bob", "Chris"): 1.0}
    assert db.atoms["Smokes"] == {("Anna",): 1.0, ("Chris",): None}
    (folder / "Smoker.csv").write_text("x\nAnna\n")
    with pytest.raises(MLNEvidenceError, match=r"Smoker.csv: the file names no predicate"):
        read_table_evidence(folder, mln)
    path = tmp_path / "ev.duckdb"
    con = duckdb.connect(str(path))
    con.execute("CREATE TABLE Friends (a VARCHAR, b VARCHAR)")
    con.execute("INSERT INTO Friends VALUES ('Anna', 'Bob')")
    con.execute("CREATE TABLE notes (t VARCHAR)")
    con.close()
    db = read_table_evidence(path, mln)
    assert db.atoms == {"Friends": {("Anna", "Bob"): 1.0}}
    assert any("notes" in w for w in db.warnings)


def test_results_to_frames(mln):
    from mlnlite.inference import infer_map, infer_marginals

    db = Database.from_frames({"Smokes": {"x": ["Anna"]}, "Friends": {"a": ["Anna"],
                               "b": ["Bob"]}}, mln)
    ans = infer_map(mln, db, "Smokes,Cancer")
    frame = ans.result.to_frame(ans.atoms)
    assert set(frame.columns) == {"atom", "predicate", "a1", "value"}
    assert frame.set_index("atom").loc["Smokes(Anna)", "value"] == 1.0
    assert len(frame) == 2 * len(PEOPLE)
    marg = infer_marginals(mln, db, "Cancer", seed=1, time_limit=2)
    mf = marg.marginals.to_frame(marg.network)
    assert len(mf) == len(PEOPLE) and ((mf.value >= 0) & (mf.value <= 1)).all()
    assert not math.isnan(mf.value.sum())


def test_cli_reads_table_evidence_and_writes_parquet(mln, tmp_path, capsys):
    from mlnlite.cli import main

    model = tmp_path / "m.mln"
    model.write_text(MODEL)
    folder = tmp_path / "ev"
    folder.mkdir()
    pd.DataFrame({"x": ["Anna"]}).to_parquet(folder / "Smokes.parquet")
    pd.DataFrame({"a": ["Anna"], "b": ["Bob"]}).to_parquet(folder / "Friends.parquet")
    out = tmp_path / "out.parquet"
    assert main(["infer", "-i", str(model), "-e", str(folder), "-q", "Cancer", "-a",
                 "-r", str(out)]) == 0
    table = pd.read_parquet(out).set_index("atom")
    assert table.loc["Cancer(Anna)", "value"] == 1.0
    text = tmp_path / "out.result"
    db = tmp_path / "ev.db"
    db.write_text("Smokes(Anna)\nFriends(Anna, Bob)\n")
    assert main(["infer", "-i", str(model), "-e", str(db), "-q", "Cancer", "-a",
                 "-r", str(text)]) == 0
    rows = dict(line.split() for line in text.read_text().splitlines())
    assert {k: float(v) for k, v in rows.items()} == table["value"].to_dict()
    # A bad table is a located message and exit status 1, not a traceback.
    pd.DataFrame({"x": ["Anna"], "truth": [3]}).to_parquet(folder / "Cancer.parquet")
    assert main(["infer", "-i", str(model), "-e", str(folder), "-q", "Cancer", "-a",
                 "-r", str(out)]) == 1
    assert "column 'truth', row 1: truth value 3" in capsys.readouterr().err


def test_import_mlnlite_needs_no_table_library():
    import subprocess
    import sys

    code = ("import sys, mlnlite, mlnlite.grounding, mlnlite.inference, mlnlite.io, mlnlite.cli; "
            "print(sorted(m for m in ('duckdb', 'pyarrow', 'pandas') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


# A model without an enumerated type: the constants are numbered from the evidence, in
# the order it lists them, so the .db file's order of predicates decides the numbering.
ORDER_MODEL = """
Friends(person, person)
Smokes(person)
Cancer(person)
0.8 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
-0.3 Smokes(x)
"""
# Lines in neither declaration nor file-name order, each predicate naming people in
# another order.
ORDER_DB = """Smokes(Eve)
!Cancer(Bob)
Friends(Dan, Anna)
Friends(Anna, Chris)
Smokes(Chris)
Cancer(Fay)
Friends(Bob, Eve)
"""


def _seeded_marginals(mln, db):
    from mlnlite.inference.front import infer_marginals

    ans = infer_marginals(mln, db, "Smokes,Cancer,Friends", seed=7)
    net = ans.network
    assert net.n_atoms > 12  # sampled by MC-SAT, not enumerated exactly
    return {net.atom_name(i): p for i, p in enumerate(ans.marginals.probabilities)}


def test_table_export_of_a_db_gives_the_same_chain_per_seed(tmp_path):
    from mlnlite.io.tables import read_table_evidence, write_table_folder
    from mlnlite.logic.model import Domains

    m = parse_mln(ORDER_MODEL)
    db = parse_db(ORDER_DB, m)
    want = _seeded_marginals(m, db)
    people = Domains.build(m, [db]).constants("person")
    write_table_folder(db, tmp_path / "pq", m)
    write_table_folder(db, tmp_path / "csv", m, fmt="csv")
    db.to_duckdb(tmp_path / "ev.duckdb", m)
    for source in (tmp_path / "pq", tmp_path / "csv", tmp_path / "ev.duckdb"):
        back = read_table_evidence(source, m)
        assert Domains.build(m, [back]).constants("person") == people, source
        assert _seeded_marginals(m, back) == want, source  # bit-identical, not close
    # Without the recorded order, folders and DuckDB files read predicates in the
    # model's declaration order (both the same, whatever the files are called), which
    # numbers this .db's people differently: the record is what makes the chains equal.
    (tmp_path / "pq" / "_predicate_order").unlink()
    for f in (tmp_path / "pq").iterdir():
        f.rename(f.with_name(f.name.lower()))
    con = duckdb.connect(str(tmp_path / "ev.duckdb"))
    con.execute('DROP TABLE "_predicate_order"')
    con.close()
    plain = [read_table_evidence(s, m) for s in (tmp_path / "pq", tmp_path / "ev.duckdb")]
    assert list(plain[0].atoms) == list(plain[1].atoms) == ["Friends", "Smokes", "Cancer"]
    assert Domains.build(m, [plain[0]]).constants("person") != people
    assert _seeded_marginals(m, plain[0]) == _seeded_marginals(m, plain[1])


def test_a_folder_with_two_tables_for_one_predicate_is_an_error(tmp_path):
    from mlnlite.io.tables import read_table_folder

    m = parse_mln(ORDER_MODEL)
    pd.DataFrame({"x": ["Anna"]}).to_parquet(tmp_path / "Smokes.parquet")
    pd.DataFrame({"x": ["Bob"]}).to_csv(tmp_path / "smokes.csv", index=False)
    with pytest.raises(MLNEvidenceError, match="a second table for predicate Smokes"):
        read_table_folder(tmp_path, m)


TEXT_MODEL = """
Code(thing, thing)
Flag(thing)
1.0 Code(x, y) => Flag(x)
"""
TEXT_CONSTANTS = ["007", "1e3", "true", "NaN", "0x1F", "-0", " 5", "null"]


@pytest.mark.parametrize("fmt", ["csv", "parquet", "duckdb"])
def test_constants_keep_their_text_through_tables(tmp_path, fmt):
    """`007` is not 7, `1e3` not 1000, `true` not a boolean, `NaN` not missing."""
    from mlnlite.io.tables import read_table_evidence, write_table_folder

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
    back = read_table_evidence(path, tmln)
    assert back.atoms == db.atoms
    assert set(back.atoms["Flag"]) == {(c,) for c in TEXT_CONSTANTS}
    for i, c in enumerate(TEXT_CONSTANTS):  # alone in its column: nothing to infer a type from
        one = Database()
        one.set("Flag", (c,), 1.0)
        one.set("Code", (c, c), 0.0)
        where = tmp_path / f"one{i}"
        if fmt == "duckdb":
            one.to_duckdb(str(where), tmln)
        else:
            write_table_folder(one, where, tmln, fmt=fmt)
        assert read_table_evidence(where, tmln).atoms == one.atoms, c


def test_csv_written_by_hand_keeps_constants_and_locates_bad_truth(tmp_path):
    from mlnlite.io.tables import read_table_evidence

    tmln = parse_mln(TEXT_MODEL)
    folder = tmp_path / "ev"
    folder.mkdir()
    (folder / "Code.csv").write_text("a,b,truth\n007,1e3,1\ntrue,NaN,0\n7,1000,\n")
    db = read_table_evidence(folder, tmln)
    assert db.atoms["Code"] == {("007", "1e3"): 1.0, ("true", "NaN"): 0.0, ("7", "1000"): None}
    (folder / "Code.csv").write_text("a,b,truth\n007,1e3,1\ntrue,NaN,maybe\n")
    with pytest.raises(MLNEvidenceError,
                       match=r"Code.csv\), column 'truth', row 2: truth value 'maybe' is not"):
        read_table_evidence(folder, tmln)
    (folder / "Code.csv").write_text("a,b\n007,\n")
    with pytest.raises(MLNEvidenceError, match=r"column 'b', row 1: missing constant"):
        read_table_evidence(folder, tmln)


def test_a_table_constant_of_a_really_wrong_type_is_located():
    tmln = parse_mln(TEXT_MODEL)
    with pytest.raises(MLNEvidenceError, match=r"column 'a', row 2: constant 2.5 is a fraction"):
        Database.from_frames({"Flag": pa.table({"a": [1.0, 2.5]})}, tmln)
    with pytest.raises(MLNEvidenceError, match=r"column 'a', row 1: constants of type bool"):
        Database.from_frames({"Flag": pa.table({"a": [True]})}, tmln)
