"""Time limits bound the passes after grounding; MaxWalkSAT's memory is estimated first.

Issue 25, items 14 and 2 (session 6). A deadline that falls just after
grounding used to be overrun by every linear pass over a large network that no
clock could cut (MaxWalkSAT's components and kernel set-up, a dozen numpy
checks of the result's cost, the integer program's building, a whole MC-SAT
step in the first kernel call). A child process grounds a transitive model once
and runs each solver with a deadline at (or just after) the call's start, so
what each does after the deadline is all that is timed, away from grounding's
and start-up's noise; the bound is generous for a loaded machine and below what
the code before these fixes overran by on the same networks (2.2-8 s; see
bench/RESULTS.md, "Session 6"). The memory cases run the command line in a
child process under ``--max-memory`` and read its peak (``ru_maxrss``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Runs argv as a grandchild and prints its exit status, peak RSS (bytes) and stderr as JSON.
_MEASURE = (
    "import json, resource, subprocess, sys\n"
    "resource.setrlimit(resource.RLIMIT_AS, (3_000_000_000, 3_000_000_000))\n"
    "p = subprocess.run(sys.argv[1:], capture_output=True, text=True, timeout=240)\n"
    "peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024\n"
    "print(json.dumps({'rc': p.returncode, 'peak': peak, 'err': p.stderr, 'out': p.stdout}))\n"
)
# Seconds a solver may return after its deadline (the issue asks 1 s for the whole
# command; generous for a loaded machine, below the 1.7-7 s the code overran by before).
DEADLINE_BOUND = 1.0


def _run(*args: str) -> dict:
    cmd = [sys.executable, "-c", _MEASURE, sys.executable, "-m", "mlnlite", *args]
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _model(tmp_path: Path, n: int, frustrated: bool = False) -> str:
    consts = ", ".join(f"C{i}" for i in range(n))
    rule = ("1 R(x, y) ^ R(y, z) => !R(x, z)\n0.5 R(x, y)\n" if frustrated
            else "1 R(x, y) ^ R(y, z) => R(x, z)\n")
    path = tmp_path / f"trans{n}{'f' if frustrated else ''}.mln"
    path.write_text(f"t = {{{consts}}}\nR(t, t)\n{rule}")
    return str(path)


# Grounds once, then runs each solver with a budget whose deadline is (nearly) past, so
# everything it does is what it does after the deadline; prints {mode: seconds over}.
_AFTER_DEADLINE = """
import json, sys, time
from mlnlite.io import parse_mln
from mlnlite.grounding import ground
from mlnlite.inference.budget import Budget
from mlnlite.inference.map import map_state
from mlnlite.inference.marginal import marginals, warm_up
n, frustrated, modes = int(sys.argv[1]), sys.argv[2] == "f", sys.argv[3].split(",")
limits = [float(x) for x in sys.argv[4].split(",")]
consts = ", ".join(f"C{i}" for i in range(n))
rule = ("1 R(x, y) ^ R(y, z) => !R(x, z)\\n0.5 R(x, y)" if frustrated
        else "1 R(x, y) ^ R(y, z) => R(x, z)")
net = ground(parse_mln(f"t = {{{consts}}}\\nR(t, t)\\n{rule}\\n"), None, query=["R"])
warm_up("mcsat")
map_state(net, "walksat", budget=Budget(1e-9))  # load the kernels from numba's cache
out = {}
for mode in modes:
    for limit in limits:
        budget = Budget(limit)
        t = time.perf_counter()
        if mode == "mcsat":
            res = marginals(net, "mcsat", budget=budget)
        else:
            res = map_state(net, mode, budget=budget)
            assert abs(res.cost - net.cost(res.state)) <= 1e-6 * (1 + res.cost)
        out[f"{mode} {limit}"] = time.perf_counter() - t - limit
print(json.dumps(out))
"""


@pytest.mark.parametrize(("n", "frustrated", "modes", "limits"), [
    (130, False, "auto,walksat,mcsat", "0.0001,0.3"),
    (80, True, "mip", "1.5,3"),  # the deadline during the walk, or while building the MIP
])
def test_solvers_stop_at_a_deadline_that_falls_after_grounding(n, frustrated, modes, limits):
    # Item 14: MAP (default, MaxWalkSAT, MIP) and MC-SAT on 2.2 M / 0.5 M clauses, the
    # deadline at or just after the call's start: each returns within the bound, its
    # claims checked (the cost is the network's cost of the state returned).
    cmd = [sys.executable, "-c", _AFTER_DEADLINE, str(n), "f" if frustrated else "n", modes,
           limits]
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    over = json.loads(out.stdout.strip().splitlines()[-1])
    assert max(over.values()) <= DEADLINE_BOUND, over


def test_maxwalksat_peak_stays_within_max_memory(tmp_path):
    # Item 2: MaxWalkSAT's arrays are estimated before it allocates them, and its
    # components no longer build a scipy graph four int64 arrays per literal wide;
    # within the budget the run's peak stays below it, or it is refused, located.
    model = _model(tmp_path, 100)  # 980,100 ground clauses, 2.9 M literals
    budget = 360e6
    got = _run("infer", "-i", model, "-q", "R", "-a", "-r", str(tmp_path / "o.result"),
               "--max-memory", str(int(budget)))
    if got["rc"] != 0:
        assert got["rc"] == 1 and "--max-memory budget" in got["err"], got["err"]
    assert got["peak"] <= budget, got


def test_maxwalksat_refuses_above_the_budget_before_allocating():
    # The refusal names the stage, the first-order clause most groundings come from,
    # and what to do instead; it is raised before any kernel array exists.
    from mlnlite.errors import MemoryBudgetError
    from mlnlite.grounding import ground
    from mlnlite.grounding.memory import process_rss
    from mlnlite.inference.budget import Budget
    from mlnlite.inference.map.walksat import solve_walksat, walksat_memory_estimate
    from mlnlite.io import parse_mln

    consts = ", ".join(f"C{i}" for i in range(30))
    net = ground(parse_mln(f"t = {{{consts}}}\nR(t, t)\n1 R(x, y) ^ R(y, z) => R(x, z)\n"),
                 None, query=["R"])
    need = walksat_memory_estimate(net)
    budget = Budget(None)
    budget.max_memory = process_rss() + 0.5 * need
    with pytest.raises(MemoryBudgetError) as err:
        solve_walksat(net, budget=budget)
    text = str(err.value)
    assert f"MaxWalkSAT over {net.n_clauses:,} ground clauses" in text
    assert "R(x, z)" in text and "--lazy" in text
    budget.max_memory = process_rss() + 4 * need + 50e6
    assert solve_walksat(net, budget=budget).cost == 0.0


def test_the_estimate_prices_the_arrays_the_kernels_allocate():
    # One function reads the kernels' arrays (dtypes, lengths) from a probe: the
    # estimate equals the bytes kernel_net and make_state allocate on another network.
    import numpy as np

    from mlnlite.grounding.network import GroundNetwork
    from mlnlite.inference.arrays import (
        default_state,
        kernel_memory_estimate,
        kernel_net,
        search_weights,
    )
    from mlnlite.inference.kernels.engine import make_state

    rng = np.random.default_rng(3)
    clauses = [([int(rng.integers(1, 41)) * int(rng.choice([-1, 1])) for _ in range(k)], 1.0)
               for k in rng.integers(1, 5, size=300)]
    net = GroundNetwork.from_clauses(40, clauses)
    kn = kernel_net(net)
    w = search_weights(net)
    st = make_state(default_state(net), w, kn)
    own = (net.clause_ptr, net.clause_lits)
    real = sum(a.nbytes for a in (*kn, *st, w) if isinstance(a, np.ndarray)
               and not any(np.shares_memory(a, b) for b in own))
    est = kernel_memory_estimate(net, states=1)
    assert abs(est - real) <= 64, (est, real)


def test_discriminative_learning_past_its_deadline_draws_no_sample(monkeypatch):
    # The limit ran out before the optimiser started (grounding took it): no MC-SAT
    # sample is drawn for a gradient no iteration could use, and nothing is learned.
    import warnings

    import numpy as np

    from mlnlite.grounding.network import GroundNetwork
    from mlnlite.learning import DiscriminativeLearner, oracles

    def no_sampling(*args: object, **kwargs: object) -> None:
        raise AssertionError("sampled past the deadline")

    monkeypatch.setitem(oracles._SAMPLERS, "mcsat", no_sampling)
    base = GroundNetwork.from_clauses(2, [([1, 2], 1.0), ([-1], 1.0)])
    net = GroundNetwork(**{**{f: getattr(base, f) for f in (
        "atom_predicate", "atom_args", "is_query", "clause_ptr", "clause_lits", "weights",
        "hard", "clause_origin", "block_ptr", "block_atoms")},
        "truth": np.array([1, 0], dtype=np.int8)})
    learner = DiscriminativeLearner(time_limit=1e-9, counts="mcsat")  # not enumeration
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        learner.fit_networks([net], 1)
    assert learner.n_iter_ == 0 and not learner.converged_
    assert learner.message_.startswith("time limit")


def _random_3sat_network(n_atoms: int, n_clauses: int, seed: int):
    import numpy as np

    from mlnlite.grounding.network import GroundNetwork

    rng = np.random.default_rng(seed)
    atoms = rng.integers(1, n_atoms + 1, size=(n_clauses, 3))
    signs = rng.choice([-1, 1], size=(n_clauses, 3))
    clauses = [(list(map(int, a * s)), 1.5) for a, s in zip(atoms, signs, strict=True)]
    return GroundNetwork.from_clauses(n_atoms, clauses)


def test_sampling_stops_at_a_deadline_inside_the_burn_in():
    # One MC-SAT burn-in over this network runs for seconds; a deadline 0.2 s away
    # stops it, and the worlds returned are only those drawn by then (none here).
    import time

    import numpy as np

    from mlnlite.inference import sample_worlds

    net = _random_3sat_network(20_000, 80_000, 0)
    start = np.zeros(net.n_atoms, dtype=bool)
    sample_worlds(_random_3sat_network(50, 100, 1), 2, np.zeros(50, bool))  # compile first
    t = time.perf_counter()
    full = sample_worlds(net, 2, start, burn_in=10)
    whole = time.perf_counter() - t
    assert full.shape == (2, net.n_atoms)
    t = time.perf_counter()
    cut = sample_worlds(net, 2, start, burn_in=10, deadline=t + whole / 10)
    took = time.perf_counter() - t
    assert len(cut) < 2
    assert took <= whole / 10 + max(0.5, whole / 4), (took, whole)


def test_discriminative_learning_keeps_nothing_when_the_time_ends_in_the_first_samples(
        monkeypatch):
    # The deadline falls while the first gradient's worlds are drawn: fewer than two
    # worlds give no moments, so the learner stops with no iterate (nothing learned;
    # the command line writes nothing and exits 1) instead of sampling on.
    import warnings

    import numpy as np

    from mlnlite.grounding.network import GroundNetwork
    from mlnlite.learning import DiscriminativeLearner, oracles

    calls = []

    def one_world_then_late(net, n, start, seed, deadline=None, **kwargs):
        calls.append(deadline)
        return np.asarray(start, dtype=bool)[None, :][:0]  # the deadline came first

    monkeypatch.setitem(oracles._SAMPLERS, "mcsat", one_world_then_late)
    base = GroundNetwork.from_clauses(2, [([1, 2], 1.0), ([-1], 1.0)])
    net = GroundNetwork(**{**{f: getattr(base, f) for f in (
        "atom_predicate", "atom_args", "is_query", "clause_ptr", "clause_lits", "weights",
        "hard", "clause_origin", "block_ptr", "block_atoms")},
        "truth": np.array([1, 0], dtype=np.int8)})
    learner = DiscriminativeLearner(time_limit=0.5, counts="mcsat")  # not enumeration
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        learner.fit_networks([net], 1)
    assert calls and all(d is not None and np.isfinite(d) for d in calls)
    assert learner.n_iter_ == 0 and not learner.converged_
    assert learner.message_.startswith("time limit")
