"""``--grounder auto`` indexes the evidence once: the DuckDB grounder it picks takes the
evidence ``choose_grounder`` indexed to estimate (session 10 fix), and grounds the
network ``--grounder duckdb`` grounds."""

from __future__ import annotations

import numpy as np
import pytest

from mlnlite.cli import main
from mlnlite.grounding.network_file import open_network

pytest.importorskip("duckdb")
pytest.importorskip("pyarrow")

MODEL = """
person = {Anna, Bob, Chris, Dan}
Friends(person, person)
Smokes(person)
Cancer(person)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
"""
EVIDENCE = "Friends(Anna, Bob)\nFriends(Bob, Chris)\nSmokes(Anna)\n!Smokes(Dan)\n"
ARRAYS = ("clause_ptr", "clause_lits", "weights", "hard", "atom_predicate", "atom_args")


@pytest.fixture
def counted(monkeypatch):
    """Count the evidence indexings (table and Database paths); DuckDB always 'needed'."""
    import mlnlite.grounding.grounder as grounder
    import mlnlite.grounding.table_evidence as table_evidence

    calls = {"tables": 0, "database": 0}
    real_tables, real_prepare = table_evidence.build_table_evidence, grounder._prepare

    def tables(*a, **k):
        calls["tables"] += 1
        return real_tables(*a, **k)

    def prepare(*a, **k):
        calls["database"] += 1
        return real_prepare(*a, **k)

    monkeypatch.setattr(table_evidence, "build_table_evidence", tables)
    monkeypatch.setattr(grounder, "_prepare", prepare)
    monkeypatch.setattr(grounder, "estimate_bytes", lambda plans: float("inf"))
    return calls


@pytest.mark.parametrize("evidence", ["db", "folder"])
def test_auto_indexes_the_evidence_once_and_grounds_the_duckdb_network(
    evidence, counted, tmp_path, capsys
):
    from mlnlite.io import parse_mln
    from mlnlite.io.db_reader import parse_db
    from mlnlite.io.tables import write_table_folder

    model = tmp_path / "m.mln"
    model.write_text(MODEL)
    ev = tmp_path / "e.db"
    ev.write_text(EVIDENCE)
    if evidence == "folder":
        mln = parse_mln(MODEL)
        write_table_folder(parse_db(EVIDENCE, mln), tmp_path / "ev", mln)
        ev = tmp_path / "ev"
    nets = {}
    for grounder in ("duckdb", "auto"):
        for k in counted:
            counted[k] = 0
        out = tmp_path / f"{grounder}.mlnnet"
        assert (
            main(
                [
                    "ground",
                    "-i",
                    str(model),
                    "-e",
                    str(ev),
                    "-q",
                    "Smokes,Cancer",
                    "--grounder",
                    grounder,
                    "--out",
                    str(out),
                ]
            )
            == 0
        )
        assert "grounder:          duckdb" in capsys.readouterr().out
        assert counted["tables"] + counted["database"] == 1, (grounder, counted)
        nets[grounder] = open_network(out)
    for name in ARRAYS:
        assert np.array_equal(getattr(nets["auto"], name), getattr(nets["duckdb"], name))


def test_ground_auto_in_python_indexes_the_evidence_once(counted):
    from mlnlite.grounding import ground
    from mlnlite.io import parse_mln
    from mlnlite.io.db_reader import parse_db

    mln = parse_mln(MODEL)
    db = parse_db(EVIDENCE, mln)
    net = ground(mln, db, "Smokes,Cancer", grounder="auto")
    assert counted["database"] == 1
    want = ground(mln, db, "Smokes,Cancer", grounder="duckdb")
    for name in ARRAYS:
        assert np.array_equal(getattr(net, name), getattr(want, name))


@pytest.fixture
def counted_fits(counted, monkeypatch):
    """As ``counted``, with the join plans' bound always inside the budget (auto -> memory)."""
    import mlnlite.grounding.grounder as grounder

    monkeypatch.setattr(grounder, "estimate_bytes", lambda plans: 0.0)
    return counted


def test_auto_picking_memory_indexes_a_database_once(counted_fits, tmp_path, capsys):
    model = tmp_path / "m.mln"
    model.write_text(MODEL)
    ev = tmp_path / "e.db"
    ev.write_text(EVIDENCE)
    nets, calls = {}, {}
    for grounder in ("memory", "auto"):
        counted_fits["database"] = 0
        out = tmp_path / f"{grounder}.mlnnet"
        args = ["ground", "-i", str(model), "-e", str(ev), "-q", "Smokes,Cancer",
                "--grounder", grounder, "--out", str(out)]
        assert main(args) == 0
        assert "grounder:          memory" in capsys.readouterr().out
        calls[grounder] = counted_fits["database"]
        nets[grounder] = open_network(out)
    assert calls == {"memory": 1, "auto": 1}
    for name in ARRAYS:
        assert np.array_equal(getattr(nets["auto"], name), getattr(nets["memory"], name))


def test_ground_auto_picking_memory_in_python_indexes_once(counted_fits):
    from mlnlite.grounding import ground
    from mlnlite.io import parse_mln
    from mlnlite.io.db_reader import parse_db

    mln = parse_mln(MODEL)
    db = parse_db(EVIDENCE, mln)
    net = ground(mln, db, "Smokes,Cancer", grounder="auto")
    assert counted_fits["database"] == 1
    want = ground(mln, db, "Smokes,Cancer")
    assert counted_fits["database"] == 2  # a new call on its own indexes afresh
    for name in ARRAYS:
        assert np.array_equal(getattr(net, name), getattr(want, name))
