"""Issue 25 items 12 and 13: inputs refused up front with one located line and exit 1."""

from __future__ import annotations

import pytest

from mlnlite.cli import build_parser, main

MODEL = "person = {Anna, Bob}\nSmokes(person)\nCancer(person)\n1.5 Smokes(x) => Cancer(x)\n"
DB = "Smokes(Anna)\nCancer(Anna)\n"


@pytest.fixture
def files(tmp_path):
    m, e = tmp_path / "m.mln", tmp_path / "e.db"
    m.write_text(MODEL)
    e.write_text(DB)
    return m, e


def _one_error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(lines) == 1, err
    return lines[0]


def test_a_db_file_given_as_the_model_is_refused(files, tmp_path, capsys):
    m, e = files
    out = tmp_path / "r.result"
    assert main(["infer", "-i", str(e), "-e", str(e), "-q", "Cancer", "-r", str(out)]) == 1
    line = _one_error(capsys)
    assert "e.db:1:1: e.db is an evidence file (.db), given as the model (-i)" in line
    assert "give it with -e" in line
    assert main(["check", "-i", str(e)]) == 1


def test_a_model_file_given_as_evidence_is_refused(files, tmp_path, capsys):
    m, e = files
    assert main(["infer", "-i", str(m), "-e", str(m), "-q", "Cancer", "-r",
                 str(tmp_path / "r")]) == 1  # fmt: skip
    assert "m.mln:1:1: m.mln is a model file (.mln), given as evidence" in _one_error(capsys)


@pytest.mark.parametrize("q", [",", " , ,", "   "])
def test_a_query_naming_nothing_is_refused(files, tmp_path, capsys, q):
    m, e = files
    out = tmp_path / "r.result"
    assert main(["infer", "-i", str(m), "-e", str(e), "-q", q, "-r", str(out)]) == 1
    assert "no query" in _one_error(capsys) or "names no query" in capsys.readouterr().err
    assert not out.exists()


def test_an_empty_query_file_is_refused(files, tmp_path, capsys):
    m, e = files
    f = tmp_path / "q.txt"
    f.write_text("// nothing\n\n")
    assert main(["infer", "-i", str(m), "-e", str(e), "-f", str(f), "-r",
                 str(tmp_path / "r")]) == 1  # fmt: skip
    assert "holds no query atom" in _one_error(capsys)


@pytest.mark.parametrize("command", ["infer", "ground"])
@pytest.mark.parametrize("value", ["nan", "0", "-5"])
def test_max_clauses_nan_or_below_one_is_refused(files, tmp_path, capsys, command, value):
    m, e = files
    argv = [command, "-i", str(m), "-e", str(e), "-q", "Cancer", "--max-clauses", value]
    if command == "infer":
        argv += ["-r", str(tmp_path / "r")]
    assert main(argv) == 1
    assert "--max-clauses must be" in _one_error(capsys)


@pytest.mark.parametrize(
    "flag, value",
    [
        ("-priorMean", "nan"),
        ("-priorMean", "inf"),
        ("-priorStdDev", "0"),
        ("-priorStdDev", "nan"),
        ("-gConvThresh", "-1"),
        ("-gConvThresh", "nan"),
        ("-gMaxIter", "0"),
        ("-dNumIter", "0"),
        ("--time-limit", "nan"),
        ("--time-limit", "0"),
    ],
)
def test_learnwts_refuses_bad_numbers_up_front(files, tmp_path, capsys, flag, value):
    m, e = files
    out = tmp_path / "o.mln"
    assert main(["learnwts", "-g", "-i", str(m), "-t", str(e), "-o", str(out), flag, value]) == 1
    assert f"error: {flag} must be" in _one_error(capsys)
    assert not out.exists()


@pytest.mark.parametrize(
    "flag, value",
    [("-penalty", "nan"), ("-minWt", "-1"), ("-fractAtoms", "0"), ("-beamSize", "0"),
     ("--time-limit", "nan"), ("-priorStdDev", "0")],
)  # fmt: skip
def test_learnstruct_refuses_bad_numbers_up_front(files, tmp_path, capsys, flag, value):
    m, e = files
    out = tmp_path / "o.mln"
    assert main(["learnstruct", "-i", str(m), "-t", str(e), "-o", str(out), flag, value]) == 1
    assert f"error: {flag} must be" in _one_error(capsys)


@pytest.mark.parametrize("message", ["ABNORMAL: ", "ABNORMAL_TERMINATION_IN_LNSRCH",
                                     "ERROR: FACTR < 0"])  # fmt: skip
def test_an_optimiser_failure_is_not_exit_0(files, tmp_path, capsys, monkeypatch, message):
    import numpy as np
    from scipy.optimize import OptimizeResult

    import mlnlite.learning.learner as learner

    def failing(fun, x0, **kwargs):
        return OptimizeResult(x=np.asarray(x0), nit=3, fun=fun(np.asarray(x0))[0],
                              success=False, message=message)  # fmt: skip

    monkeypatch.setattr(learner, "minimize", failing)
    m, e = files
    out = tmp_path / "o.mln"
    assert main(["learnwts", "-g", "-i", str(m), "-t", str(e), "-o", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "error: the optimiser failed" in err and "Traceback" not in err
    assert "stopped before converging" in out.read_text().splitlines()[0]


# ------------------------------------------------------------------ item 13
def _memory_parsers():
    parser = build_parser()
    for action in parser._actions:
        if hasattr(action, "choices") and isinstance(action.choices, dict):
            for name, sub in action.choices.items():
                for a in sub._actions:
                    if "--max-memory" in a.option_strings:
                        yield name, sub, a


def test_every_max_memory_flag_takes_a_size_and_says_so():
    found = list(_memory_parsers())
    assert {"infer", "ground"} <= {name for name, _, _ in found}  # the README's spellings
    for name, sub, action in found:
        assert action.metavar == "SIZE", name
        for text, want in (("1G", 1e9), ("500M", 5e8), ("123456", 123456.0), ("2GB", 2e9)):
            ns = sub.parse_args(_required(name) + ["--max-memory", text])
            assert ns.max_memory == want, (name, text)


def _required(name: str) -> list[str]:
    return {"infer": ["-i", "m", "-r", "r"], "ground": ["-i", "m"]}.get(
        name, ["-i", "m", "-o", "o", "-t", "t"]
    )


def test_infer_runs_with_max_memory_1g(files, tmp_path, capsys):
    m, e = files
    out = tmp_path / "r.result"
    assert main(["infer", "-i", str(m), "-e", str(e), "-q", "Cancer", "-r", str(out),
                 "--max-memory", "1G", "--exact"]) == 0  # fmt: skip
    assert "Cancer(Bob)" in out.read_text()
