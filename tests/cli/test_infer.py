from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from mlnlite.errors import UnsatisfiableError

grounding = pytest.importorskip("mlnlite.grounding")
if not hasattr(grounding, "ground"):
    pytest.skip("the grounder has not landed yet", allow_module_level=True)

from mlnlite.cli import infer  # noqa: E402


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    infer.register(parser.add_subparsers())
    args = parser.parse_args(["infer", *argv])
    return int(args.run(args))


def _values(path: Path) -> dict[str, float]:
    out = {}
    for line in path.read_text().splitlines():
        name, value = line.rsplit(" ", 1)
        out[name] = float(value)
    return out


def test_coin_marginals_exact_and_mcsat(tmp_path: Path) -> None:
    mln = tmp_path / "coin.mln"
    mln.write_text("flip = {1,...,20}\nHeads(flip)\n1 Heads(f)\n")
    out = tmp_path / "out.result"
    assert _run(["-i", str(mln), "-r", str(out), "-q", "Heads", "--exact"]) == 0
    vals = _values(out)
    assert len(vals) == 20 and all(v == pytest.approx(0.7311, abs=1e-4) for v in vals.values())
    assert _run(["-i", str(mln), "-r", str(out), "-q", "Heads", "-maxSteps", "2000"]) == 0
    assert np.allclose(list(_values(out).values()), 0.731, atol=0.05)


def test_dice_map_has_one_face_per_throw(tmp_path: Path) -> None:
    mln = tmp_path / "dice.mln"
    mln.write_text("throw = {1,...,20}\nface = {1,...,6}\nOutcome(throw, face!)\n")
    out = tmp_path / "out.result"
    for solver in ("rc2", "walksat", "cpi"):
        argv = ["-i", str(mln), "-r", str(out), "-q", "Outcome", "-a", "--solver", solver]
        assert _run(argv) == 0
        vals = _values(out)
        assert len(vals) == 120
        per_throw: dict[str, float] = {}
        for name, v in vals.items():
            throw = name.split("(")[1].split(",")[0]
            per_throw[throw] = per_throw.get(throw, 0.0) + v
        assert all(v == 1.0 for v in per_throw.values()), solver


def test_unsatisfiable_hard_clauses_raise(tmp_path: Path) -> None:
    mln = tmp_path / "bad.mln"
    mln.write_text("thing = {A, B}\nP(thing)\nQ(thing)\nP(x) => Q(x).\nP(x) => !Q(x).\n")
    db = tmp_path / "ev.db"
    db.write_text("P(A)\n")
    out = tmp_path / "out.result"
    with pytest.raises(UnsatisfiableError):
        _run(["-i", str(mln), "-e", str(db), "-r", str(out), "-q", "Q", "-m"])
