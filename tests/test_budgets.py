"""One memory budget and one time limit bound every command (issue 25, items 1-4, 6, 14, 18).

Memory cases run the command in a child process under a small ``--max-memory``
and read the child's peak resident memory (``ru_maxrss`` of a process that
only waits for it), so each case measures its own peak. Each child also runs
under an address-space limit and a timeout, so a regression fails the test
instead of exhausting the machine. Time limits are checked by what the run
reports and by the compiled kernels' work cap (a cap of zero returns at once),
not by wall-clock assertions (those are in ``bench/bench_budgets.py``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
# Runs argv as a grandchild and prints its exit status and peak RSS (bytes) as JSON.
_MEASURE = (
    "import json, resource, subprocess, sys\n"
    "resource.setrlimit(resource.RLIMIT_AS, (3_000_000_000, 3_000_000_000))\n"
    "p = subprocess.run(sys.argv[1:], capture_output=True, text=True, timeout=240)\n"
    "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024\n"
    "print(json.dumps({'rc': p.returncode, 'peak': peak, 'err': p.stderr}))\n"
)


def _run(*args: str) -> dict:
    cmd = [sys.executable, "-c", _MEASURE, sys.executable, "-m", "mlnlite", *args]
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _transitive(tmp_path: Path, n: int, extra: str = "") -> str:
    consts = ", ".join(f"C{i}" for i in range(n))
    path = tmp_path / f"trans{n}.mln"
    path.write_text(f"t = {{{consts}}}\nR(t, t)\n1 R(x, y) ^ R(y, z) => R(x, z)\n{extra}")
    return str(path)


# ---------------------------------------------------------------- memory


def test_learnwts_g_with_a_wide_exist_stays_small(tmp_path):
    # Item 1: an EXIST over 40 constants expands to 40 advisedBy literals; the
    # pseudo-likelihood moves once enumerated all 2^40 subsets of them.
    people = [f"P{i}" for i in range(40)]
    model = tmp_path / "m.mln"
    model.write_text(
        f"person = {{{', '.join(people)}}}\nstudent(person)\nadvisedBy(person, person)\n"
        "1 student(x) => EXIST y advisedBy(x, y)\n"
    )
    db = tmp_path / "t.db"
    db.write_text("student(P0)\nstudent(P1)\nadvisedBy(P0, P2)\n")
    got = _run("learnwts", "-g", "-i", str(model), "-t", str(db), "-ne", "advisedBy",
               "-o", str(tmp_path / "out.mln"), "--max-memory", "600M", "--quiet")
    assert got["rc"] == 0, got["err"]
    assert got["peak"] <= 600e6


@pytest.mark.parametrize("budget", [100e6, 160e6])
def test_ground_peak_stays_within_max_memory(tmp_path, budget):
    # Item 3: the estimate counts what the process holds, so the peak stays within
    # the budget or the grounding is refused before allocating.
    model = _transitive(tmp_path, 70)  # 343,000 groundings
    got = _run("ground", "-i", model, "-q", "R", "--max-memory", str(int(budget)))
    if got["rc"] == 0:
        assert got["peak"] <= budget, got
    else:
        assert got["rc"] == 1 and "--max-memory budget" in got["err"], got["err"]
        assert got["peak"] <= budget


def test_default_map_on_a_transitive_model_stops_at_cost_zero(tmp_path):
    # Items 2 and 14: MaxWalkSAT reaches cost 0 = the lower bound, so no integer
    # program is built; the peak stays within a budget the MIP would break.
    model = _transitive(tmp_path, 50)
    got = _run("infer", "-i", model, "-q", "R", "-a", "-r", str(tmp_path / "o.result"),
               "--max-memory", "400000000")
    assert got["rc"] == 0, got["err"]
    assert "proved optimal" in got["err"] and "time limit" not in got["err"]
    assert got["peak"] <= 400e6


def test_map_skips_the_integer_program_above_the_budget(tmp_path):
    # A frustrated model (no zero-cost state): the MIP's estimate is above what the
    # budget leaves, so MAP says so and keeps MaxWalkSAT's state, not proved optimal.
    model = _transitive(tmp_path, 40, "0.5 R(x, y)\n")
    Path(model).write_text(Path(model).read_text().replace(
        "1 R(x, y) ^ R(y, z) => R(x, z)", "1 R(x, y) ^ R(y, z) => !R(x, z)"))
    got = _run("infer", "-i", model, "-q", "R", "-a", "-r", str(tmp_path / "o.result"),
               "--max-memory", "250000000", "--time-limit", "20")
    assert got["rc"] == 0, got["err"]
    assert "no exact phase: the integer program would need about" in got["err"]
    assert "not proved optimal" in got["err"]
    assert got["peak"] <= 250e6


def test_mcsat_peak_stays_within_max_memory(tmp_path):
    # Item 2: MC-SAT's chains are estimated before they are built; within the budget
    # the run's peak stays below it.
    model = _transitive(tmp_path, 40)  # 64,000 groundings
    got = _run("infer", "-i", model, "-q", "R", "-r", str(tmp_path / "o.result"),
               "-maxSteps", "200", "--max-memory", "400000000")
    assert got["rc"] == 0, got["err"]
    assert got["peak"] <= 400e6


def test_mcsat_chains_above_the_budget_are_refused(tmp_path):
    # Items 2 and 4: the chains' memory is estimated before any is built.
    model = _transitive(tmp_path, 30)
    got = _run("infer", "-i", model, "-q", "R", "-r", str(tmp_path / "o.result"),
               "-numChains", "100000000", "--time-limit", "5")
    assert got["rc"] == 1, got["err"]
    assert "MC-SAT with 100,000,000 chains" in got["err"] and "-numChains" in got["err"]
    assert "Traceback" not in got["err"]
    assert got["peak"] <= 500e6


def test_equivalence_chain_is_refused_before_expanding(tmp_path):
    # Item 4: 30 chained <=> have a CNF of 2^29 clauses; refused from the estimate.
    preds = [f"P{i}(x)" for i in range(30)]
    formula = preds[-1]
    for p in reversed(preds[:-1]):
        formula = f"({p} <=> {formula})"
    model = tmp_path / "m.mln"
    model.write_text("t = {A, B}\n" + "\n".join(f"P{i}(t)" for i in range(30))
                     + f"\n1 {formula}\n")
    got = _run("infer", "-i", str(model), "-q", "P0", "-r", str(tmp_path / "o.result"))
    assert got["rc"] == 1
    assert f"{model}:32:" in got["err"]
    assert "converting formula 'P0(x) <=> (P1(x) <=>" in got["err"]
    assert "clauses, above the limit of 100,000 per formula" in got["err"]


# ---------------------------------------------------------------- time


def test_kernel_with_no_work_left_returns_at_once():
    # Item 14: a deadline already passed gives a work cap of 0: no step is made.
    from mlnlite.grounding.network import GroundNetwork
    from mlnlite.inference.marginal.mcsat import McsatKernel

    net = GroundNetwork.from_clauses(3, [([1, 2], 1.0), ([-2, 3], 0.5)])
    kernel = McsatKernel(net)
    chain = kernel.chain(np.zeros(3, bool))
    st, blk, fallback, g = chain
    from mlnlite.inference.kernels.samplesat import mcsat_chunk

    counts = np.zeros(3)
    gk = kernel.gibbs
    done, spent = mcsat_chunk(
        kernel.net, st, blk, kernel.model, 10_000_000, True, kernel.moves, 0.5, 0.5, 0.5,
        counts, kernel.log, True, kernel.max_walk, fallback, kernel.movable, kernel.tally,
        g[0], g[1], (gk.free, gk.pairs, gk.links, kernel._scratch), 1, 0,
    )
    assert (done, spent) == (0, 0) and not counts.any()
    done, _ = mcsat_chunk(
        kernel.net, st, blk, kernel.model, 10_000_000, True, kernel.moves, 0.5, 0.5, 0.5,
        counts, kernel.log, True, kernel.max_walk, fallback, kernel.movable, kernel.tally,
        g[0], g[1], (gk.free, gk.pairs, gk.links, kernel._scratch), 1, 50_000,
    )
    assert 0 < done < 10_000_000 and counts.max() <= done


def test_max_steps_gives_n_samples_without_a_time_limit(tmp_path, capsys):
    # Item 6: -maxSteps N is N samples; only the user's own --time-limit cuts it.
    from mlnlite.cli import main

    m = tmp_path / "m.mln"
    m.write_text("t = {A}\nP(t)\nQ(t)\n1 P(x) => Q(x)\n")
    out = tmp_path / "o.result"
    assert main(["infer", "-i", str(m), "-r", str(out), "-q", "P,Q", "-maxSteps", "3000"]) == 0
    err = capsys.readouterr().err
    assert "3000 samples over 4 chains (-maxSteps)" in err
    model = _transitive(tmp_path, 12)
    assert main(["infer", "-i", model, "-r", str(out), "-q", "R", "-maxSteps", "100000000",
                 "--time-limit", "1"]) == 0
    err = capsys.readouterr().err
    assert "stopped by the time limit before the 100000000 samples asked" in err
    assert "warning: only" in err


def test_learnwts_stopped_before_any_iteration_writes_nothing(tmp_path, capsys):
    # Item 14: default weights are not learned weights.
    from mlnlite.cli import main

    model = _transitive(tmp_path, 60)
    db = tmp_path / "t.db"
    db.write_text("R(C0, C1)\n")
    out = tmp_path / "out.mln"
    code = main(["learnwts", "-d", "-i", model, "-t", str(db), "-ne", "R", "-o", str(out),
                 "--time-limit", "0.01", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and not out.exists()
    assert "time limit" in err and "no weights" in err


def test_mcsat_summary_names_frozen_chains_not_no_variation():
    # Item 18: with frozen atoms the summary must not say that no atom varied.
    from mlnlite.cli.infer import _sampling_summary

    stats = {"samples": 400, "chains": 4, "r_hat_max": None, "frozen_atoms": 2,
             "stop_reason": "time limit", "r_hat_target": 1.01, "ess_target": 400,
             "mcse_target": 0.005}
    text = _sampling_summary("mcsat", stats)
    assert "no atom varied" not in text and "frozen" in text
    # One sample per chain (a million chains cut by the time limit): no R-hat, but
    # the probabilities vary across chains, and the summary must say so.
    stats.update(frozen_atoms=0, varied_atoms=2)
    text = _sampling_summary("mcsat", stats)
    assert "changed" not in text and "2 probabilities written are strictly between" in text
    stats.update(varied_atoms=0)
    assert "every probability written is 0 or 1" in _sampling_summary("mcsat", stats)


def test_gibbs_reports_the_atoms_whose_probability_varies():
    from mlnlite.grounding.network import GroundNetwork
    from mlnlite.inference import marginals

    net = GroundNetwork.from_clauses(2, [([1], 0.5), ([-1, 2], 1.0)])
    for sampler in ("mcsat", "gibbs"):
        res = marginals(net, sampler, n_samples=400, seed=0)
        want = int(((res.probabilities > 0) & (res.probabilities < 1)).sum())
        assert res.stats["varied_atoms"] == want == 2


def test_map_summary_proved_optimal_takes_precedence():
    # Item 18: never "proved optimal; the time limit ended the search".
    from mlnlite.cli.infer import _map_status
    from mlnlite.inference.results import MapResult

    state = np.zeros(2, bool)
    proved = MapResult(state, 0.0, 0.0, 0.0, True, {"timed_out": True})
    assert _map_status(proved) == "lower bound 0.0000, proved optimal"
    open_gap = MapResult(state, 2.0, 1.0, 1.0, False, {"timed_out": True})
    assert "not proved optimal; the time limit ended the search" in _map_status(open_gap)


def test_learnwts_with_no_iteration_done_refuses_to_write(tmp_path, capsys, monkeypatch):
    # Item 14: grounding finished, but the limit ended learning before its first
    # iteration: the starting weights must not be written as learned ones.
    from mlnlite.cli import main
    from mlnlite.learning import learner as learner_module

    def no_progress(self, *args, **kwargs):
        self.n_iter_, self.converged_, self.interrupted_ = 0, False, False
        self.message_ = "time limit of 5 s reached"

    monkeypatch.setattr(learner_module.DiscriminativeLearner, "_fit", no_progress)
    model = tmp_path / "m.mln"
    model.write_text("t = {A, B}\nP(t)\nQ(t)\n1 P(x) => Q(x)\n")
    db = tmp_path / "t.db"
    db.write_text("P(A)\nQ(A)\n")
    out = tmp_path / "out.mln"
    code = main(["learnwts", "-d", "-i", str(model), "-t", str(db), "-ne", "Q", "-o", str(out),
                 "--time-limit", "5", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and not out.exists()
    assert "stopped before its first iteration (time limit of 5 s reached)" in err
