import pytest

from mlnlite.cli import main
from mlnlite.logic.cnf import model_clauses

MODEL = """
Smokes(person)
Cancer(person)
Friends(person, person)
Smokes(x) => Cancer(x)
Friends(x, y) ^ Smokes(x) => Smokes(y)
"""
DB = """
Smokes(Anna)
Cancer(Anna)
Friends(Anna, Bob)
Smokes(Bob)
!Cancer(Bob)
Friends(Chris, Dan)
Cancer(Dan)
"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "m.mln").write_text(MODEL)
    (tmp_path / "a.db").write_text(DB)
    (tmp_path / "b.db").write_text("Smokes(Eve)\nCancer(Eve)\n")
    return tmp_path


@pytest.mark.parametrize(
    "flags",
    [
        ["-g"],
        ["-d", "-ne", "Cancer"],
        ["-d", "-dNewton", "-ne", "Cancer"],
        ["-d", "-dVP", "-ne", "Cancer"],
        ["-g", "-multipleDatabases", "-noAddUnitClauses"],
    ],
)
def test_learnwts_writes_a_model_that_infer_reads(files, flags, capsys):
    out = files / "out.mln"
    rc = main(
        [
            "learnwts",
            *flags,
            "-i",
            str(files / "m.mln"),
            "-o",
            str(out),
            "-t",
            f"{files / 'a.db'},{files / 'b.db'}",
            "--quiet",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    text = out.read_text()
    assert "// Smokes(x) => Cancer(x)" in text
    assert ("unit clause" in text) != ("-noAddUnitClauses" in flags)
    assert "learnwts:" in capsys.readouterr().err
    from mlnlite.io import read_mln

    assert model_clauses(read_mln(out))
    # Learn-then-infer: `mlnlite infer` reads the learned model back.
    result = files / "out.result"
    (files / "ev.db").write_text("Smokes(Frank)\nFriends(Frank, Gina)\n")
    rc = main(
        ["infer", "-i", str(out), "-e", str(files / "ev.db"), "-r", str(result), "-q", "Cancer"]
    )
    assert rc == 0, capsys.readouterr().err
    lines = result.read_text().split("\n")
    assert any(line.startswith("Cancer(Frank)") for line in lines)


def test_bad_input_gives_one_clear_message_and_status_1(files, capsys):
    args = ["learnwts", "-d", "-i", str(files / "m.mln"), "-o", str(files / "o.mln")]
    assert main([*args, "-t", str(files / "a.db"), "-ne", "Cancr"]) == 1
    err = capsys.readouterr().err
    assert "Cancr" in err and "Cancer" in err and "Traceback" not in err
    (files / "q.db").write_text(DB + "?Cancer(Chris)\n")
    assert main([*args, "-t", str(files / "q.db"), "-ne", "Cancer"]) == 1
    assert "?Cancer(Chris)" in capsys.readouterr().err
    (files / "e.db").write_text("")
    assert main([*args, "-t", str(files / "e.db"), "-ne", "Cancer"]) == 1
    assert "empty" in capsys.readouterr().err
    assert main([*args, "-t", str(files / "a.db")]) == 1
    assert "-ne" in capsys.readouterr().err


def test_shipped_smokers_example_teaches_smoking_causes_cancer(tmp_path):
    # The example's data must teach what its model says: Smokes => Cancer with a positive
    # weight (the README's Python example prints it).
    from pathlib import Path

    import mlnlite

    examples = Path(mlnlite.__file__).parent / "examples"
    out = tmp_path / "learned.mln"
    argv = ["learnwts", "-g", "-i", str(examples / "smokers.mln"), "-o", str(out),
            "-t", str(examples / "smokers.db"), "--quiet"]
    assert main(argv) == 0
    weights = {}
    for line in out.read_text().splitlines():
        if line and not line.startswith("//") and " " in line:
            w, _, clause = line.partition(" ")
            try:
                weights[clause.strip()] = float(w)
            except ValueError:
                continue
    assert weights["!Smokes(x) v Cancer(x)"] > 1.0, weights
