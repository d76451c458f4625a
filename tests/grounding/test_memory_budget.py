"""Grounding refuses, before allocating, what its memory estimate says cannot fit."""

from __future__ import annotations

import math

import pytest

from mlnlite.cli import main
from mlnlite.errors import MLNGroundingError
from mlnlite.grounding import ground, grounder
from mlnlite.io import parse_db, parse_mln


def _transitive(n: int):
    consts = ", ".join(f"C{i}" for i in range(n))
    return parse_mln(f"t = {{{consts}}}\nR(t, t)\n1 R(x, y) ^ R(y, z) ^ R(z, w) => R(x, w)\n")


def test_refuses_above_the_budget_naming_the_estimate():
    mln = _transitive(300)  # 8.1e9 groundings: refused from the plan alone, instantly
    with pytest.raises(MLNGroundingError) as err:
        ground(mln, None, "R", max_clauses=math.inf, max_memory=4e9)
    text = str(err.value)
    assert "of memory" in text and "--max-memory budget (4 GB)" in text
    assert "8.1e+09 for" in text and "--max-memory" in err.value.suggestion


def test_default_budget_follows_available_memory(monkeypatch):
    mln = _transitive(20)  # 160,000 groundings, about 28 MB by the estimate
    monkeypatch.setattr(grounder, "available_memory", lambda: 1e6)
    with pytest.raises(MLNGroundingError, match="80% of the memory available now"):
        ground(mln, None, "R")
    monkeypatch.setattr(grounder, "available_memory", lambda: 1e12)
    assert ground(mln, None, "R").n_clauses > 0


def test_estimate_is_a_bound_on_the_arrays_built():
    mln = _transitive(12)
    db = parse_db("R(C0, C1)\n", mln)
    net = ground(mln, db, "R", max_memory=1e12)
    prep = grounder._prepare(mln, db, "R", (), (), False)
    built = sum(
        a.nbytes
        for a in (net.clause_ptr, net.clause_lits, net.weights, net.hard, net.multiplicity)
    )
    assert grounder.estimate_bytes(prep.plans) >= built


def test_cli_max_memory(tmp_path, capsys):
    m = tmp_path / "m.mln"
    m.write_text("t = {A, B, C}\nR(t, t)\n1 R(x, y) ^ R(y, z) => R(x, z)\n")
    assert main(["ground", "-i", str(m), "-q", "R", "--max-memory", "1k"]) == 1
    assert "above the --max-memory budget (1 kB)" in capsys.readouterr().err
    # The budget bounds the process, and this one (pytest, after many tests) may hold
    # over a GB already: a budget of what it holds plus 1 GB leaves room to ground.
    from mlnlite.grounding.memory import process_rss

    enough = f"{int(process_rss() / 1e6) + 1000}M"
    assert main(["ground", "-i", str(m), "-q", "R", "--max-memory", enough]) == 0
    with pytest.raises(SystemExit):
        main(["ground", "-i", str(m), "-q", "R", "--max-memory", "lots"])
    assert "bad memory size 'lots'" in capsys.readouterr().err
