"""``mlnlite learnstruct``: a learned model that infer and learnwts read back; located errors."""

from __future__ import annotations

import pytest

from mlnlite.cli import main

MODEL = """
Smokes(person)
Cancer(person)
Friends(person, person)
Smokes(x) => Cancer(x).
"""
DB = """
Smokes(Anna)
Cancer(Anna)
Friends(Anna, Bob)
Friends(Bob, Anna)
Smokes(Bob)
Cancer(Bob)
Friends(Chris, Dan)
Friends(Dan, Chris)
Cancer(Dan)
"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "m.mln").write_text(MODEL)
    (tmp_path / "a.db").write_text(DB)
    (tmp_path / "b.db").write_text("Smokes(Eve)\nCancer(Eve)\nFriends(Eve, Fay)\n")
    return tmp_path


def test_round_trip_through_infer_and_learnwts(files, capsys):
    out = files / "out.mln"
    rc = main([
        "learnstruct", "-i", str(files / "m.mln"), "-o", str(out),
        "-t", f"{files / 'a.db'},{files / 'b.db'}", "-ne", "Smokes,Friends",
        "-multipleDatabases", "-maxNumPredicates", "3", "-seed", "1", "--time-limit", "60",
    ])  # fmt: skip
    assert rc == 0
    err = capsys.readouterr().err
    assert "learnstruct: round 1" in err and "wrote" in err  # progress and summary on stderr
    text = out.read_text()
    assert "!Smokes(a1) v Cancer(a1)." in text  # the hard clause is kept
    result = files / "out.result"
    rc = main(["infer", "-i", str(out), "-e", str(files / "b.db"), "-q", "Smokes",
               "-r", str(result)])  # fmt: skip
    assert rc == 0 and "Smokes(" in result.read_text()
    rc = main(["learnwts", "-g", "-i", str(out), "-o", str(files / "w.mln"),
               "-t", str(files / "a.db"), "-ne", "Smokes,Friends", "--quiet"])  # fmt: skip
    assert rc == 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        # Numbers are refused by the command line before reading, named as the flag.
        (["-beamSize", "0"], "-beamSize must be"),
        (["-penalty", "-1"], "penalty"),
        (["-ne", "Smokez"], "did you mean"),
        (["-fractAtoms", "2"], "-fractAtoms must be"),
        (["-maxCandidateRows", "0"], "-maxCandidateRows must be"),
    ],
)
def test_bad_input_is_one_located_line(files, capsys, argv, message):
    rc = main(["learnstruct", "-i", str(files / "m.mln"), "-o", str(files / "o.mln"),
               "-t", str(files / "a.db"), "--quiet", *argv])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 1 and message in err and "Traceback" not in err


def test_bad_files(files, capsys):
    (files / "bad.db").write_text("Smokes(Anna\n")
    rc = main(["learnstruct", "-i", str(files / "m.mln"), "-o", str(files / "o.mln"),
               "-t", str(files / "bad.db")])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 1 and "bad.db:1:" in err and "Traceback" not in err
    rc = main(["learnstruct", "-i", str(files / "none.mln"), "-o", "x", "-t", "y"])
    assert rc == 1


def test_training_data_breaking_a_hard_clause_exits_2(files, capsys):
    (files / "v.db").write_text("Smokes(Anna)\n")
    rc = main(["learnstruct", "-i", str(files / "m.mln"), "-o", str(files / "o.mln"),
               "-t", str(files / "v.db"), "--quiet"])  # fmt: skip
    assert rc == 2 and "hard clause" in capsys.readouterr().err


def test_lookahead_and_row_cap_flags_reach_the_search(files, capsys):
    def run(*flags):
        rc = main(["learnstruct", "-i", str(files / "m.mln"), "-o", str(files / "o.mln"),
                   "-t", str(files / "a.db"), "-ne", "Smokes", "--max-rounds", "1",
                   *flags])  # fmt: skip
        assert rc == 0
        return capsys.readouterr().err

    with_pairs = run()
    without = run("-noLookahead")
    tried = [int(e.split("candidates scored")[0].split(";")[-1]) for e in (with_pairs, without)]
    assert tried[0] > tried[1]  # the linked pairs are extra candidates
    assert "too large" in run("-maxCandidateRows", "1")


def test_a_block_predicate_round_trips_and_a_broken_block_is_one_located_line(tmp_path, capsys):
    (tmp_path / "c.mln").write_text("Has(item, feat)\nClass(item, cls!)\n")
    lines = [f"Has(I{i}, F{i % 2})\nClass(I{i}, {'Red' if i % 2 else 'Blue'})" for i in range(8)]
    (tmp_path / "c.db").write_text("\n".join(lines) + "\n")
    out = tmp_path / "c.out.mln"
    rc = main(["learnstruct", "-i", str(tmp_path / "c.mln"), "-o", str(out),
               "-t", str(tmp_path / "c.db"), "-ne", "Class", "-penalty", "0.001"])  # fmt: skip
    assert rc == 0
    text = out.read_text()
    assert "Class(item, cls!)" in text and "// learned, from" in text  # block kept, clause added
    (tmp_path / "e.db").write_text("Has(J1, F0)\nHas(J2, F1)\nClass(J1, Red)\n")
    result = tmp_path / "c.result"
    rc = main(["infer", "-i", str(out), "-e", str(tmp_path / "e.db"), "-q", "Class",
               "-r", str(result)])  # fmt: skip
    assert rc == 0 and "Class(J2" in result.read_text()
    capsys.readouterr()
    (tmp_path / "bad.db").write_text("Has(I0, F0)\nClass(I0, Red)\nClass(I0, Blue)\n")
    rc = main(["learnstruct", "-i", str(tmp_path / "c.mln"), "-o", str(out),
               "-t", str(tmp_path / "bad.db"), "-ne", "Class"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 1 and len(err.strip().splitlines()) == 1 and "bad.db" in err
    assert "Class(I0, *) has 2 true atoms" in err and "Traceback" not in err
