"""``mlnlite check`` and ``mlnlite ground`` end to end, through the CLI's main()."""

from __future__ import annotations

from pathlib import Path

import pytest
from pysat.examples.rc2 import RC2
from pysat.formula import WCNF

from mlnlite.cli import main
from mlnlite.grounding import ground
from mlnlite.inference import map_state
from mlnlite.io import read_db, read_mln

MODEL = """
person = {Anna, Bob, Chris}
Friends(person, person)
Smokes(person)
Cancer(person)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) => (Smokes(x) <=> Smokes(y))
Smokes(x) ^ Cancer(x) => !Friends(x, x).
"""
EVIDENCE = "Friends(Anna, Bob)\nFriends(Bob, Anna)\nSmokes(Anna)\n!Smokes(Chris)\n"


@pytest.fixture
def files(tmp_path: Path) -> tuple[Path, Path]:
    (tmp_path / "m.mln").write_text(MODEL)
    (tmp_path / "e.db").write_text(EVIDENCE)
    return tmp_path / "m.mln", tmp_path / "e.db"


def test_check_reports_world_assumptions_and_estimate(files, capsys):
    mln, db = files
    assert main(["check", "-i", str(mln), "-e", str(db), "-q", "Cancer/1"]) == 0
    out = capsys.readouterr().out
    assert "Friends/2" in out and "closed-world" in out
    assert "Cancer/1" in out and "query" in out
    # Smokes is evidence (closed) unless -ow says otherwise.
    smokes = next(line for line in out.splitlines() if "Smokes/1" in line)
    assert "closed-world" in smokes and "3 of 3 atoms fixed by evidence (1 true)" in smokes
    assert "grounding estimate: at most" in out


def test_ow_override_opens_a_predicate(files, capsys):
    mln, db = files
    assert main(["check", "-i", str(mln), "-e", str(db), "-q", "Cancer", "-ow", "Smokes"]) == 0
    smokes = next(line for line in capsys.readouterr().out.splitlines() if "Smokes/1" in line)
    assert "open-world" in smokes and "2 of 3 atoms" in smokes


def test_ground_prints_statistics_and_exports_wcnf(files, tmp_path, capsys):
    mln, db = files
    wcnf = tmp_path / "out.wcnf"
    cnf = tmp_path / "out.cnf"
    code = main(
        [
            "ground",
            "-i",
            str(mln),
            "-e",
            str(db),
            "-q",
            "Cancer,Smokes",
            "--wcnf",
            str(wcnf),
            "--cnf",
            str(cnf),
            "--stats",
        ]
    )
    assert code == 0
    out = capsys.readouterr().out
    for word in ("ground atoms:", "ground clauses:", "components:", "seconds:", "peak memory:"):
        assert word in out
    # The exported WCNF has the same optimum as the network (weights scaled by 1000).
    net = ground(read_mln(mln), read_db(db, read_mln(mln)), "Cancer,Smokes")
    with RC2(WCNF(from_file=str(wcnf))) as solver:
        solver.compute()
        exported_cost = solver.cost / 1000.0
    assert exported_cost == pytest.approx(map_state(net, solver="rc2").cost, abs=1e-3)
    assert cnf.read_text().startswith(f"p cnf {net.n_atoms} ")


def test_ground_refuses_above_the_clause_limit(files, capsys):
    mln, db = files
    assert (
        main(["ground", "-i", str(mln), "-e", str(db), "-q", "Cancer", "--max-clauses", "2"]) == 1
    )
    err = capsys.readouterr().err
    assert "above the limit" in err and "Traceback" not in err


def test_contradicting_evidence_exits_2_naming_the_clause(files, tmp_path, capsys):
    mln, _ = files
    db = tmp_path / "bad.db"
    db.write_text("Friends(Anna, Anna)\nSmokes(Anna)\nCancer(Anna)\n")
    assert main(["ground", "-i", str(mln), "-e", str(db)]) == 2
    err = capsys.readouterr().err
    assert "hard clause" in err and "!Friends(x, x)" in err


def test_bad_evidence_exits_1_with_location(files, tmp_path, capsys):
    mln, _ = files
    db = tmp_path / "bad.db"
    db.write_text("Smokes(Anna)\nFriend(Anna, Bob)\n")
    assert main(["check", "-i", str(mln), "-e", str(db)]) == 1
    err = capsys.readouterr().err
    assert f"{db}:2:1: evidence atom of unknown predicate 'Friend'" in err
    assert "did you mean `Friends/2`?" in err


def test_missing_model_file(tmp_path, capsys):
    assert main(["check", "-i", str(tmp_path / "none.mln")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_closed_pipe_ends_quietly(files):
    import subprocess
    import sys

    mln, db = files
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mlnlite",
            "ground",
            "-i",
            str(mln),
            "-e",
            str(db),
            "-q",
            "Cancer,Smokes",
            "--show",
            "100000",
            "--stats",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait()
    assert "Traceback" not in err
