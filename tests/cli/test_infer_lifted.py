"""``mlnlite infer --lifted``: the exact lifted path, its one-line notes and the fallback."""

from __future__ import annotations

from pathlib import Path

import pytest

from mlnlite.cli import main

SMOKERS = """person = {Anna, Bob, Chris, Daniel}
Friends(person, person)
Smokes(person)
Cancer(person)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
"""


def _values(path: Path) -> dict[str, float]:
    return {n: float(v) for n, v in (line.rsplit(" ", 1) for line in path.read_text().splitlines())}


def _run(tmp_path: Path, db: str, *flags: str) -> tuple[int, dict[str, float]]:
    (tmp_path / "m.mln").write_text(SMOKERS)
    (tmp_path / "e.db").write_text(db)
    out = tmp_path / "out.result"
    if out.exists():
        out.unlink()
    code = main(["infer", "-i", str(tmp_path / "m.mln"), "-e", str(tmp_path / "e.db"),
                 "-r", str(out), *flags])
    return code, (_values(out) if out.exists() else {})


def test_auto_is_lifted_and_equals_ground_enumeration(tmp_path: Path, capsys) -> None:
    db = "Smokes(Anna)\n!Cancer(Bob)\n"
    code, lifted = _run(tmp_path, db, "-q", "Smokes,Cancer,Friends")
    err = capsys.readouterr().err
    assert code == 0 and "lifted: the model and evidence are liftable" in err
    assert "grounded" not in err
    # A sampler asked for by name (-ms, -maxSteps) is run, not replaced by lifting.
    code, _ = _run(tmp_path, db, "-q", "Smokes,Cancer,Friends", "-ms", "-maxSteps", "50")
    err = capsys.readouterr().err
    assert code == 0 and "lifted:" not in err and "mcsat: 50 samples" in err
    code, ground = _run(tmp_path, db, "-q", "Smokes,Cancer,Friends", "--exact")
    assert code == 0 and set(ground) == set(lifted)
    for atom, p in ground.items():
        assert lifted[atom] == pytest.approx(p, abs=1e-4)  # the file's 4 digits


def test_auto_falls_back_with_one_line_and_on_fails(tmp_path: Path, capsys) -> None:
    db = "Friends(Anna, Bob)\n"
    code, fallback = _run(tmp_path, db, "-q", "Smokes", "-ow", "Cancer")
    err = capsys.readouterr().err
    assert code == 0 and len(fallback) == 4
    lines = [ln for ln in err.splitlines() if "not liftable" in ln]
    assert len(lines) == 1 and "Friends(Anna,Bob)" in lines[0] and "ground path" in lines[0]
    code, _ = _run(tmp_path, db, "-q", "Smokes", "--lifted", "on")
    err = capsys.readouterr().err
    assert code == 1 and "not liftable" in err and "Traceback" not in err


def test_lifted_map_and_bp(tmp_path: Path, capsys) -> None:
    code, world = _run(tmp_path, "Smokes(Anna)\n", "-q", "Smokes,Cancer", "-ow", "Friends",
                       "-a")
    err = capsys.readouterr().err
    assert code == 0 and "proved optimal" in err and world["Smokes(Anna)"] == 1.0
    assert set(world.values()) <= {0.0, 1.0} and len(world) == 8
    code, bp = _run(tmp_path, "Friends(Anna, Bob)\n", "-q", "Smokes,Cancer", "--lifted", "bp")
    err = capsys.readouterr().err
    assert code == 0 and "lifted BP (approximate)" in err and len(bp) == 8
    code, _ = _run(tmp_path, "", "-q", "Smokes", "--lifted", "bp", "-m")
    assert code == 1
