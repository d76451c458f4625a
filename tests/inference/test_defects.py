"""Regression tests of the inference defects of issue 12, one per defect.

* the false optimality claim of lazy cutting planes (hash keys shared by distinct
  rows hid costly clauses): :func:`test_lazy_row_keys_are_exact`, and the CPI
  contract in ``test_lazy_cpi.py``;
* the default MAP that never returned: :func:`test_default_map_answers_within_its_budget`;
* Ctrl-C during RC2 / sampling: :func:`test_ctrl_c_writes_the_best_state_and_exits_130`;
* ``--time-limit`` overrun per unsolved component: :func:`test_time_limit_bounds_all_components`.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mlnlite.grounding import ground
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference import map_state
from mlnlite.inference.map import default_time_budget
from mlnlite.inference.map.cpi import _with_rows
from mlnlite.inference.map.lazy import LazyClauseSource
from mlnlite.inference.map.mip import solve_mip
from mlnlite.io import parse_db, parse_mln


def _pigeonhole(p: int, h: int, copies: int = 1) -> GroundNetwork:
    """Soft pigeonhole: ``p`` pigeons want a hole each, two in a hole cost 1 (hard for RC2)."""
    clauses = []
    for c in range(copies):
        base = c * p * h
        var = lambda i, j: base + i * h + j + 1  # noqa: E731, B023
        clauses += [([var(i, j) for j in range(h)], 1.0) for i in range(p)]
        for j in range(h):
            for i in range(p):
                for k in range(i + 1, p):
                    # Weights differ per pair, so no clique is recognised: RC2 and the
                    # MIP see the plain pairwise structure.
                    clauses.append(([-var(i, j), -var(k, j)], 1.0 + 0.01 * ((i * 7 + k) % 5)))
    return GroundNetwork.from_clauses(copies * p * h, clauses)


def test_lazy_row_keys_are_exact() -> None:
    # One unit row per person: the old 64-bit hash gave neighbouring atoms one key
    # (h >> 1), so the driver skipped a costly clause and claimed an optimum.
    people = [f"C{i}" for i in range(60)]
    mln = parse_mln(
        "t = {" + ", ".join(people) + "}\nP(t)\nR(t, t)\n1 P(x) v !R(x, y)\n", filename="<m>"
    )
    ev = "".join(f"R({a}, {b})\n" for i, a in enumerate(people) for b in people[i % 3 :][:2])
    db = parse_db(ev, mln, filename="<db>")
    src = LazyClauseSource(mln, db, "P")
    rows = src.violated(np.zeros(src.n_atoms, bool))
    assert len(rows.keys) == 60 and len(set(rows.keys.tolist())) == 60
    again = src.violated(np.zeros(src.n_atoms, bool))
    assert rows.keys.tolist() == again.keys.tolist()  # stable across calls
    res = map_state(None, "cpi", source=src)
    full = ground(mln, db, query="P")
    assert res.optimal and res.cost == pytest.approx(0.0)
    assert map_state(full).cost == pytest.approx(0.0)


def test_mip_objective_is_checked_against_the_state() -> None:
    # HiGHS 1.16 with a user solution reported objective -1 and "optimal" here (the
    # optimum is 2): the MIP is never warm-started, and its claim is checked.
    net = GroundNetwork.from_clauses(
        4, [([-1, -2, -3], 2.0), ([-1, -3, -4], -1.0), ([-1, -2], -1.0), ([1, -2], -1.0)]
    )
    out = solve_mip(net)
    assert out.optimal and net.cost(out.state) == pytest.approx(2.0)
    res = map_state(net, init=np.ones(4, bool))
    assert res.optimal and res.cost == pytest.approx(2.0)


def test_default_map_answers_within_its_budget() -> None:
    net = _pigeonhole(11, 10)
    assert np.isfinite(default_time_budget(net))
    t0 = time.perf_counter()
    res = map_state(net, "rc2", time_limit=2.0)
    took = time.perf_counter() - t0
    assert took < 2.0 + 1.5
    assert res.stats["timed_out"] and not res.optimal
    assert res.cost == pytest.approx(net.cost(res.state))
    assert 0.0 <= res.lower_bound <= res.cost


def test_time_limit_bounds_all_components() -> None:
    # Six hard components: each unsolved one used to get one more second of MaxWalkSAT.
    net = _pigeonhole(10, 9, copies=6)
    for solver in ("rc2", "auto"):
        t0 = time.perf_counter()
        res = map_state(net, solver, time_limit=1.5)
        assert time.perf_counter() - t0 < 1.5 + 1.5, solver
        assert res.cost == pytest.approx(net.cost(res.state))


def _pigeon_mln(tmp_path: Path) -> str:
    pigeons = ", ".join(f"P{i}" for i in range(12))
    holes = ", ".join(f"H{i}" for i in range(11))
    text = (
        f"pigeon = {{{pigeons}}}\nhole = {{{holes}}}\nIn(pigeon, hole)\n"
        "1 EXIST h In(p, h)\n"
        "1 !In(p, h) v !In(q, h) v p = q\n"
    )
    path = tmp_path / "pigeons.mln"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("mode", [["-a", "--solver", "rc2"], ["-ms", "-numChains", "2"]])
def test_ctrl_c_writes_the_best_state_and_exits_130(tmp_path: Path, mode: list[str]) -> None:
    out = tmp_path / "out.result"
    argv = [sys.executable, "-m", "mlnlite", "infer", "-i", _pigeon_mln(tmp_path), "-r",
            str(out), "-q", "In", "--time-limit", "300", *mode]
    if mode[0] == "-ms":
        argv += ["-maxSteps", "100000000"]
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    assert proc.stderr is not None
    seen = []
    while True:  # wait until inference runs (readline: iteration would read ahead)
        line = proc.stderr.readline()
        seen.append(line)
        if not line or line.startswith("grounded"):
            break
    time.sleep(3.0)
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()  # (not communicate: it would skip readline's buffer)
    proc.wait(timeout=60)
    err = "".join(seen) + rest
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "interrupted" in err and "partial" in err
    lines = out.read_text().splitlines()
    assert lines[0].startswith("// partial: interrupted")  # said inside the file too
    assert len(lines) == 1 + 12 * 11


def test_printed_map_cost_is_the_cost_of_the_written_state(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mlnlite.cli import main

    text = ("person = {A, B, C, D}\nFriends(person, person)\nSmokes(person)\nCancer(person)\n"
            "1.5 Smokes(x) => Cancer(x)\n1.1 Friends(x, y) => (Smokes(x) <=> Smokes(y))\n"
            "-0.7 Cancer(x)\n")
    ev = "Friends(A, B)\nFriends(B, C)\nSmokes(A)\n!Smokes(D)\n"
    (tmp_path / "m.mln").write_text(text)
    (tmp_path / "e.db").write_text(ev)
    out = tmp_path / "out.result"
    mln = parse_mln(text, filename="<m>")
    net = ground(mln, parse_db(ev, mln, filename="<e>"), query="Smokes,Cancer")
    for flags in (["--solver", "auto"], ["--solver", "walksat"], ["--lazy"]):
        argv = ["infer", "-i", str(tmp_path / "m.mln"), "-e", str(tmp_path / "e.db"), "-r",
                str(out), "-q", "Smokes,Cancer", "-a", *flags]
        assert main(argv) == 0
        err = capsys.readouterr().err
        printed = float(err.split("MAP (")[1].split("cost ")[1].split()[0].replace(",", ""))
        vals = dict(line.rsplit(" ", 1) for line in out.read_text().splitlines())
        state = np.array([vals[net.atom_name(i)] == "1" for i in range(net.n_atoms)])
        if flags == ["--lazy"]:
            # Lazy rows keep each formula's groundings apart (the full network merges
            # opposite units, which shifts every state's cost by one constant).
            src = LazyClauseSource(mln, parse_db(ev, mln, filename="<e>"), "Smokes,Cancer")
            tpl = src.template()
            lazy_state = np.array([vals[tpl.atom_name(i)] == "1" for i in range(tpl.n_atoms)])
            own = _with_rows(tpl, src.violated(lazy_state)).cost(lazy_state)
            assert printed == pytest.approx(own, abs=1e-4)
        else:
            assert printed == pytest.approx(net.cost(state), abs=1e-4), flags


def test_broken_hard_groundings_are_counted_alike_full_and_lazy() -> None:
    # P(A) is hard once (from R) and soft twice; !P(A) is hard twice (from S and T).
    # Merging the soft units into the hard row counted them as hard groundings (3
    # against 2, so !P(A) broke: 2 groundings) and dropped their weight; the fewest
    # broken groundings is 1 (P(A) false), at soft cost 3.
    mln = parse_mln(
        "t = {A, B}\nP(t)\nR(t)\nS(t)\nT(t)\nR(x) => P(x).\nS(x) => !P(x).\n"
        "T(x) => !P(x).\n1 P(x)\n2 P(x)\n",
        filename="<m>",
    )
    db = parse_db("R(A)\nS(A)\nT(A)\n", mln, filename="<db>")
    full = ground(mln, db, query="P", break_hard=True)
    res = map_state(full, break_hard=True)
    src = LazyClauseSource(mln, db, "P", break_hard=True)
    lazy = map_state(None, "cpi", source=src, break_hard=True)
    assert res.optimal and lazy.optimal
    assert res.stats["hard_groundings_broken"] == lazy.stats["hard_groundings_broken"] == 1
    assert res.stats["hard_lower_bound"] == 1
    assert res.cost == pytest.approx(3.0) and lazy.cost == pytest.approx(3.0)


def test_default_budget_applies_without_a_time_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    # No time limit given: the default budget (scaled to the network) bounds the
    # call; shrunk here to one second so that the test is quick.
    import mlnlite.inference.map as map_pkg

    monkeypatch.setattr(map_pkg, "default_time_budget", lambda net: 1.0)
    net = _pigeonhole(11, 10)
    t0 = time.perf_counter()
    res = map_state(net, "rc2")
    assert time.perf_counter() - t0 < 1.0 + 1.5
    assert res.stats["timed_out"] and 0.0 <= res.lower_bound <= res.cost
