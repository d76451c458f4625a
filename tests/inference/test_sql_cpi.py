"""Cutting-plane MAP with the separation in DuckDB, against numpy separation and full MAP.

Random small models (hypothesis): for random states the SQL oracle returns the
same costly rows as :class:`LazyClauseSource` (an independent implementation:
joins in numpy); CPI over it reaches the proved optimum of the fully ground
network (RC2 on every grounding); the front door and the CLI reach it with
``separation="duckdb"`` and refuse a bad option with a clear error.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNValueError, UnsatisfiableError
from mlnlite.grounding import ground
from mlnlite.inference import map_state
from mlnlite.inference.map.lazy import LazyClauseSource
from mlnlite.io import parse_db, parse_mln

pytest.importorskip("duckdb")
pytest.importorskip("pyarrow")

from mlnlite.inference.map.sql_cpi import SqlClauseSource  # noqa: E402

FORMULAS = [
    "P(x) => Q(x)",
    "R(x, y) ^ P(x) => P(y)",
    "R(x, y) => R(y, x)",
    "Q(x) v Q(y) v !R(x, y)",
    "P(x) ^ Q(x)",
    "!P(x) v !R(x, y) v Q(y)",
    "S(x, c) => Q(x)",
    "R(x, y) ^ x != y => Q(x)",
    "S(x, Red) => P(x)",
    "Q(A) v P(x)",
    "R(x, y) ^ R(y, z) => R(x, z)",
]
PEOPLE = ["A", "B", "C", "D"]


@st.composite
def models(draw):  # type: ignore[no-untyped-def]
    n = draw(st.integers(1, 4))
    chosen = draw(st.lists(st.sampled_from(FORMULAS), min_size=n, max_size=n, unique=True))
    lines = ["person = {A, B, C, D}", "colour = {Red, Green}", "P(person)", "Q(person)",
             "R(person, person)", "S(person, colour!)"]
    for f in chosen:
        if draw(st.booleans()) and draw(st.booleans()) and "^" not in f:
            lines.append(f"{f}.")
        else:
            w = draw(st.sampled_from([-1.3, -0.4, 0.5, 0.9, 1.7, 2.4]))
            lines.append(f"{w} {f}")
    ev = []
    for a in PEOPLE:
        for b in PEOPLE:
            if draw(st.integers(0, 9)) < 3:
                ev.append(f"{'!' if draw(st.booleans()) else ''}R({a}, {b})")
        if draw(st.integers(0, 9)) < 3:
            ev.append(f"{'' if draw(st.booleans()) else '!'}P({a})")
    query = draw(st.sampled_from(["Q,S", "P,Q", "P,Q,R", "Q,R,S"]))
    return "\n".join(lines) + "\n", "\n".join(ev) + "\n", query


def _canon(rows):  # type: ignore[no-untyped-def]
    return sorted(
        (int(rows.origin[i]), tuple(rows.lits[rows.ptr[i]:rows.ptr[i + 1]].tolist()),
         round(float(rows.weights[i]), 9), bool(rows.hard[i]), float(rows.multiplicity[i]))
        for i in range(len(rows.keys)))


def _parse(case):  # type: ignore[no-untyped-def]
    text, evidence, query = case
    mln = parse_mln(text, filename="<random>")
    return mln, parse_db(evidence, mln, filename="<random.db>"), query


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(models(), st.integers(0, 2**31 - 1))
def test_sql_separation_equals_numpy_separation(case, seed):
    mln, db, query = _parse(case)
    try:
        want = LazyClauseSource(mln, db, query)
    except UnsatisfiableError:
        with pytest.raises(UnsatisfiableError):
            SqlClauseSource(mln, db, query).violated(np.zeros(0, bool))
        return
    got = SqlClauseSource(mln, db, query)
    assert got.n_atoms == want.n_atoms
    rng = np.random.default_rng(seed)
    for _ in range(3):
        state = rng.random(want.n_atoms) < rng.random()
        try:
            a = want.violated(state)
        except UnsatisfiableError:
            with pytest.raises(UnsatisfiableError):
                got.violated(state)
            return
        b = got.violated(state)
        assert _canon(a) == _canon(b)
        assert got.constant_cost == pytest.approx(want.constant_cost)
    got.close()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(models())
def test_sql_cutting_planes_reach_the_full_networks_optimum(case):
    mln, db, query = _parse(case)
    try:
        full = ground(mln, db, query=query)
        best = map_state(full, solver="rc2")
    except UnsatisfiableError:
        with pytest.raises(UnsatisfiableError):
            map_state(None, solver="cpi", source=SqlClauseSource(mln, db, query))
        return
    assert best.optimal
    source = SqlClauseSource(mln, db, query)
    res = map_state(None, solver="cpi", source=source)
    assert res.optimal and res.stats["hard_violations"] == 0
    names = source.template()
    by_name = {names.atom_name(i): bool(res.state[i]) for i in range(names.n_atoms)}
    state = np.array([by_name[full.atom_name(i)] for i in range(full.n_atoms)])
    assert full.cost(state) == pytest.approx(best.cost, abs=1e-6), case
    assert len(full.hard_violations(state)) == 0
    source.close()


SMOKERS = """person = {Anna, Bob, Chris, Dan, Eve}
Friends(person, person)
Smokes(person)
Cancer(person)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
-0.5 Cancer(x)
"""
SMOKERS_DB = "Friends(Anna, Bob)\nFriends(Bob, Chris)\nFriends(Chris, Dan)\nSmokes(Anna)\n"


def test_front_door_separation_in_duckdb_matches_numpy():
    from mlnlite.inference.front import infer_map

    mln = parse_mln(SMOKERS, filename="<smokers>")
    db = parse_db(SMOKERS_DB, mln, filename="<smokers.db>")
    sql = infer_map(mln, db, "Smokes,Cancer", lazy=True, separation="duckdb")
    mem = infer_map(mln, db, "Smokes,Cancer", lazy=True, separation="memory")
    assert any("SQL in DuckDB" in n for n in sql.notes)
    assert not any("SQL in DuckDB" in n for n in mem.notes)
    assert sql.result.optimal and mem.result.optimal
    assert sql.result.cost == pytest.approx(mem.result.cost)
    assert sql.result.state.tolist() == mem.result.state.tolist()
    # auto: evidence from tables chooses DuckDB
    from mlnlite.logic.database import Database

    frames = Database.from_frames({"Friends": {"a": ["Anna", "Bob", "Chris"],
                                               "b": ["Bob", "Chris", "Dan"]},
                                   "Smokes": {"x": ["Anna"]}}, mln)
    auto = infer_map(mln, frames, "Smokes,Cancer", lazy=True)
    assert any("SQL in DuckDB" in n for n in auto.notes)
    assert auto.result.cost == pytest.approx(mem.result.cost)
    with pytest.raises(MLNValueError, match="separation 'sql': expected 'auto', 'memory'"):
        infer_map(mln, db, "Smokes", lazy=True, separation="sql")


def test_cli_separation_option(tmp_path, capsys):
    from mlnlite.cli import main

    (tmp_path / "m.mln").write_text(SMOKERS)
    (tmp_path / "e.db").write_text(SMOKERS_DB)
    out = tmp_path / "out.txt"
    args = ["infer", "-i", str(tmp_path / "m.mln"), "-e", str(tmp_path / "e.db"),
            "-q", "Smokes,Cancer", "-r", str(out)]
    assert main([*args, "-m", "--lazy", "--separation", "duckdb"]) == 0
    err = capsys.readouterr().err
    assert "SQL in DuckDB" in err and "optimal" in err
    sql_out = out.read_text()
    assert main([*args, "-m", "--lazy", "--separation", "memory"]) == 0
    assert out.read_text() == sql_out
    capsys.readouterr()
    assert main([*args, "--separation", "duckdb"]) == 1
    assert "--separation duckdb is for lazy MAP inference" in capsys.readouterr().err
