"""End-to-end tests of ``mlnlite infer`` on small models the tests write themselves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mlnlite.cli import main

SMOKERS = """person = {Anna, Bob, Chris, Daniel}
Friends(person, person)
Smokes(person)
Cancer(person)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) => (Smokes(x) <=> Smokes(y))
"""
SMOKERS_DB = "Friends(Anna, Bob)\nFriends(Bob, Chris)\nSmokes(Anna)\n!Smokes(Daniel)\n"


def _values(path: Path) -> dict[str, float]:
    out = {}
    for line in path.read_text().splitlines():
        name, value = line.rsplit(" ", 1)
        out[name] = float(value)
    return out


def _write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_coin_marginals_exact_and_mcsat(tmp_path: Path) -> None:
    mln = _write(tmp_path, "coin.mln", "flip = {1,...,20}\nHeads(flip)\n1 Heads(f)\n")
    out = tmp_path / "out.result"
    assert main(["infer", "-i", mln, "-r", str(out), "-q", "Heads", "--exact"]) == 0
    vals = _values(out)
    assert len(vals) == 20 and all(v == pytest.approx(0.7311, abs=1e-4) for v in vals.values())
    assert main(["infer", "-i", mln, "-r", str(out), "-q", "Heads", "-maxSteps", "2000"]) == 0
    assert np.allclose(list(_values(out).values()), 0.731, atol=0.05)


def test_uniform_coin_is_one_half(tmp_path: Path) -> None:
    mln = _write(tmp_path, "coin.mln", "flip = {1,...,20}\nHeads(flip)\n")
    out = tmp_path / "out.result"
    for flag in ("-ms", "-p"):
        assert main(["infer", "-i", mln, "-r", str(out), "-q", "Heads", flag]) == 0
        vals = list(_values(out).values())
        assert len(vals) == 20 and abs(float(np.mean(vals)) - 0.5) < 0.05, flag


def test_dice_marginals_one_sixth(tmp_path: Path) -> None:
    text = "throw = {1,...,5}\nface = {1,...,6}\nOutcome(throw, face!)\n"
    mln = _write(tmp_path, "dice.mln", text)
    out = tmp_path / "out.result"
    for flag in ("--exact", "-ms", "-p"):
        argv = ["infer", "-i", mln, "-r", str(out), "-q", "Outcome", flag, "-maxSteps", "3000"]
        assert main(argv) == 0
        vals = _values(out)
        assert len(vals) == 30
        tol = 1e-4 if flag == "--exact" else 0.06
        assert all(abs(v - 1 / 6) < tol for v in vals.values()), flag


def test_dice_map_has_one_face_per_throw(tmp_path: Path) -> None:
    mln = _write(
        tmp_path, "dice.mln", "throw = {1,...,20}\nface = {1,...,6}\nOutcome(throw, face!)\n"
        "0.5 Outcome(t, 3)\n"
    )
    out = tmp_path / "out.result"
    for solver in ("rc2", "walksat", "cpi"):
        argv = ["infer", "-i", mln, "-r", str(out), "-q", "Outcome", "-a", "--solver", solver]
        assert main(argv) == 0
        vals = _values(out)
        assert len(vals) == 120
        per_throw: dict[str, float] = {}
        for name, v in vals.items():
            throw = name.split("(")[1].split(",")[0]
            per_throw[throw] = per_throw.get(throw, 0.0) + v
        assert all(v == 1.0 for v in per_throw.values()), solver
        assert all(vals[f"Outcome({t},3)"] == 1.0 for t in range(1, 21)), solver


def test_smokers_map_solvers_agree_and_write_true_atoms(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mln = _write(tmp_path, "smokers.mln", SMOKERS)
    db = _write(tmp_path, "smokers.db", SMOKERS_DB)
    out = tmp_path / "out.result"
    results = {}
    for solver in ("rc2", "walksat", "cpi", "lazy"):
        argv = ["infer", "-i", mln, "-e", db, "-r", str(out), "-q", "Smokes,Cancer", "-m"]
        flags = ["--lazy"] if solver == "lazy" else ["--solver", solver]
        assert main([*argv, *flags]) == 0
        results[solver] = set(out.read_text().split())
        err = capsys.readouterr().err
        assert "cost" in err and "lower bound" in err
    # The lazy template reports evidence-fixed query atoms too, like the grounder.
    assert results["rc2"] == results["walksat"] == results["cpi"] == results["lazy"]
    # Evidence atoms of a query predicate are reported with their value.
    assert "Smokes(Anna)" in results["rc2"] and "Smokes(Daniel)" not in results["rc2"]
    assert {"Smokes(Bob)", "Cancer(Anna)", "Cancer(Bob)"} <= results["rc2"]


def test_partly_ground_query_and_query_file(tmp_path: Path) -> None:
    mln = _write(tmp_path, "smokers.mln", SMOKERS)
    db = _write(tmp_path, "smokers.db", SMOKERS_DB)
    qfile = _write(tmp_path, "q.db", "// queries\nCancer(Bob)\nSmokes(Chris)\n")
    out = tmp_path / "out.result"
    assert main(["infer", "-i", mln, "-e", db, "-r", str(out), "-q", "Friends(x,Bob)",
                 "--exact"]) == 0
    assert set(_values(out)) == {f"Friends({p},Bob)" for p in ("Anna", "Bob", "Chris", "Daniel")}
    assert _values(out)["Friends(Anna,Bob)"] == 1.0
    assert main(["infer", "-i", mln, "-e", db, "-r", str(out), "-f", qfile, "--exact"]) == 0
    assert set(_values(out)) == {"Cancer(Bob)", "Smokes(Chris)"}


def test_contradicting_hard_clauses_exit_2_naming_a_clause(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Evidence decides the contradiction (caught by the grounder).
    mln = _write(tmp_path, "bad.mln", "thing = {A, B}\nP(thing)\nQ(thing)\nP(x) => Q(x).\n"
                 "P(x) => !Q(x).\n")
    db = _write(tmp_path, "ev.db", "P(A)\n")
    out = str(tmp_path / "out.result")
    assert main(["infer", "-i", mln, "-e", db, "-r", out, "-q", "Q", "-m"]) == 2
    err = capsys.readouterr().err
    assert "Q(x)" in err and "Traceback" not in err
    # The search decides it (no evidence): every solver and sampler reports it.
    mln2 = _write(tmp_path, "bad2.mln", "thing = {A, B}\nP(thing)\nQ(thing)\nP(x) v Q(x).\n"
                  "P(x) v !Q(x).\n!P(x) v Q(x).\n!P(x) v !Q(x).\n1 P(x)\n")
    for extra in (["-m", "--solver", "rc2"], ["-m", "--solver", "walksat"],
                  ["-m", "--solver", "cpi"], ["-ms"], ["--exact"]):
        assert main(["infer", "-i", mln2, "-r", out, "-q", "P,Q", *extra]) == 2, extra
        err = capsys.readouterr().err
        assert "unsatisfiable" in err.lower() or "hard" in err.lower(), extra
        assert "P(" in err and "Traceback" not in err, extra


def test_break_hard_returns_a_state(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mln = _write(tmp_path, "bad2.mln", "thing = {A, B}\nP(thing)\nQ(thing)\nP(x) v Q(x).\n"
                 "P(x) v !Q(x).\n!P(x) v Q(x).\n!P(x) v !Q(x).\n")
    out = tmp_path / "out.result"
    assert main(["infer", "-i", mln, "-r", str(out), "-q", "P,Q", "-a", "--break-hard"]) == 0
    assert len(_values(out)) == 4
    err = capsys.readouterr().err
    # Per grounding, and proved: each thing breaks exactly one of its four clauses.
    assert "hard groundings broken: 2 (proved minimum 2)" in err
    assert "proved optimal" in err


@pytest.mark.parametrize(
    ("model", "argv", "expect"),
    [
        ("person = {A}\nSmokes(person)\n1 Smokes(x) => \n", ["-q", "Smokes"], "bad.mln:3"),
        ("person = {A}\nSmokes(person)\n1 Smokes(x)\n", ["-q", "Smoke"], "Smokes"),
        ("person = {A}\nSmokes(person)\n1 Smokes(x)\n", ["-q", "Smokes", "-e", "/nonexistent.db"],
         "nonexistent.db"),
        ("person = {A}\nSmokes(person)\n1 Smokes(x)\n", ["-q", "Smokes", "-maxSteps", "0"],
         "maxSteps"),
    ],
)
def test_bad_input_exits_1_with_a_located_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], model: str, argv: list[str], expect: str
) -> None:
    mln = _write(tmp_path, "bad.mln", model)
    out = str(tmp_path / "out.result")
    assert main(["infer", "-i", mln, "-r", out, *argv]) == 1
    err = capsys.readouterr().err
    assert expect in err and "Traceback" not in err


def test_missing_model_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "out.result")
    assert main(["infer", "-i", str(tmp_path / "none.mln"), "-r", out, "-q", "P"]) == 1
    assert "none.mln" in capsys.readouterr().err


@pytest.mark.parametrize(
    "flags",
    [["-ms"], ["-p"], ["--exact"], ["-a"], ["-a", "--solver", "walksat"],
     ["-a", "--solver", "cpi"], ["-a", "--exact"], ["-a", "--lazy"], ["-m"]],
)
def test_every_query_atom_fixed_by_evidence(tmp_path: Path, flags: list[str]) -> None:
    # Evidence decides every query atom and leaves no unknown atom: the ground
    # network is empty, and the result file still lists the fixed query atoms.
    mln = _write(
        tmp_path, "m.mln",
        "person = {Anna, Bob}\nSmokes(person)\nCancer(person)\n1.5 Smokes(x) => Cancer(x)\n",
    )
    db = _write(tmp_path, "e.db", "Smokes(Anna)\n!Smokes(Bob)\nCancer(Anna)\n")
    out = tmp_path / "out.result"
    assert main(["infer", "-i", mln, "-e", db, "-r", str(out), "-q", "Smokes", *flags]) == 0
    if flags == ["-m"]:
        assert out.read_text().split() == ["Smokes(Anna)"]
    else:
        assert _values(out) == {"Smokes(Anna)": 1.0, "Smokes(Bob)": 0.0}


@pytest.mark.parametrize("target", ["missing_dir/out.result", "."])
def test_bad_result_path_fails_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], target: str
) -> None:
    # The model does not exist either: the result path is checked first.
    out = tmp_path / target
    code = main(["infer", "-i", str(tmp_path / "nope.mln"), "-r", str(out), "-q", "P"])
    assert code == 1
    err = capsys.readouterr().err
    assert "-r " in err and "nope.mln" not in err
    assert ("does not exist" in err) if target != "." else ("directory" in err)


def test_max_clauses_grounds_map_lazily_and_refuses_marginals(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mln = _write(tmp_path, "smokers.mln", SMOKERS)
    db = _write(tmp_path, "smokers.db", SMOKERS_DB)
    out = tmp_path / "out.result"
    argv = ["infer", "-i", mln, "-e", db, "-r", str(out), "-q", "Smokes,Cancer",
            "--max-clauses", "3"]
    assert main([*argv, "-a"]) == 0
    err = capsys.readouterr().err
    assert "grounding lazily" in err and "proved optimal" in err
    assert len(_values(out)) == 8
    assert main(argv) == 1  # marginals need the full network: the grounder's limit holds
    err = capsys.readouterr().err
    assert "above the limit of 3" in err and "Traceback" not in err


def test_marginal_default_says_whether_it_converged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mln = _write(tmp_path, "smokers.mln", SMOKERS)
    db = _write(tmp_path, "smokers.db", SMOKERS_DB)
    out = tmp_path / "out.result"
    assert main(["infer", "-i", mln, "-e", db, "-r", str(out), "-q", "Smokes,Cancer", "-ms"]) == 0
    err = capsys.readouterr().err
    assert "converged: every atom has R-hat below 1.01, ESS at least 400" in err
    assert "nan" not in err
    before = out.read_text()
    assert main(["infer", "-i", mln, "-e", db, "-r", str(out), "-q", "Smokes,Cancer", "-ms",
                 "--time-limit", "0.05", "-burnIn", "100000"]) == 1
    err = capsys.readouterr().err
    assert "stopped sampling before its first sample" in err and "nothing was written" in err
    assert out.read_text() == before  # no probabilities that no chain drew
    from mlnlite.cli.infer import _sampling_summary

    said = _sampling_summary("mcsat", {
        "samples": 300, "chains": 4, "r_hat_max": 1.04, "ess_min": 120.0, "mcse_max": 0.02,
        "r_hat_target": 1.01, "ess_target": 400, "mcse_target": 0.005,
        "stop_reason": "time limit"})  # fmt: skip
    assert "stopped by the time limit before every atom had R-hat below 1.01" in said
    assert "max R-hat 1.0400, min ESS 120, max MCSE 0.0200" in said


def test_small_network_is_answered_exactly_unless_sampling_is_asked_for(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mlnlite.inference import marginals
    from mlnlite.io import read_db, read_mln

    mln = _write(tmp_path, "smokers.mln", SMOKERS)
    db = _write(tmp_path, "smokers.db", SMOKERS_DB)
    out = tmp_path / "out.result"
    assert main(["infer", "-i", mln, "-e", db, "-r", str(out), "-q", "Smokes,Cancer"]) == 0
    err = capsys.readouterr().err
    assert "exact: enumerated all" in err and "R-hat" not in err
    from mlnlite.grounding import ground
    from mlnlite.grounding.network import query_values

    model = read_mln(mln)
    net = ground(model, read_db(db, model), query="Smokes,Cancer")
    exact = dict(query_values(net, marginals(net, sampler="exact").probabilities))
    assert _values(out) == pytest.approx({k: round(v, 4) for k, v in exact.items()}, abs=1e-4)
    assert main(["infer", "-i", mln, "-e", db, "-r", str(out), "-q", "Smokes,Cancer",
                 "-maxSteps", "50"]) == 0
    assert "mcsat: 50 samples" in capsys.readouterr().err
