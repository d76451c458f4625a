"""Wall time of the instruction framework on the Transporter (local process pool).

Run: ``.venv/bin/python bench/bench_instruct.py`` (about a minute on 2 cores).

* 50 runs x 10,000 episodes of IF (Algorithm 1, zeta = 0.1, the thesis's
  parameters) -- target: under 2 minutes on this machine's 2 cores;
* the same runs of plain SMDP-Q, through the same per-decision loop, for the
  ratio (the price of the controller, the instructor and the k-NN model);
* the per-decision cost of the compiled loop against the Python loop (the same
  controller through ``env.step``), in one process, and of the compiled loop
  with the model checked by Q (``ModelCheckedByQ``).

``python bench/bench_instruct.py loop [--compile-only | --sorter-only]`` measures only the one
loop (issue 23): the numba compile time of a worker (a fresh process with an
empty numba cache, then a second one with the cache the first left: the first
small fit of Algorithm 1 on the Transporter, of Algorithm 2 on
the Sorter and of IF on the Game), the per-decision time on the Transporter, and Algorithm 2's
decisions per second on the Sorter in experiment 2 (one run of 1000 episodes,
MLN learning and compilation included, as ``bench_sorter_if.py``) and in its
compiled loop alone (the decisions after the models are compiled).
``--sorter-only`` prints only the Sorter's decisions per second; with ``--models templates``
(or ``learned``) only experiment 2's with that structure, its CPU time, model fingerprint
and load.

Each experiment starts from an empty directory under ``bench/out/`` and includes
process start-up, compilation (the controlled loop compiles once per worker
process and controller) and the exact reference line.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import replace
from pathlib import Path

from mlnlite.instruct.experiments import get_experiment, run_experiment, summarize

TARGET = 120.0


def _experiment(labels: tuple[str, ...], runs: int, episodes: int):  # type: ignore[no-untyped-def]
    exp = get_experiment("transporter-if")
    learners = tuple(ls for ls in exp.learners if ls.label in labels)
    return replace(exp, name="bench-" + "-".join(labels).replace(" ", ""), learners=learners)\
        .with_overrides(n_runs=runs, n_episodes=episodes)  # fmt: skip


def _wall(labels: tuple[str, ...], runs: int = 50, episodes: int = 10_000) -> tuple[float, dict]:
    exp = _experiment(labels, runs, episodes)
    out = Path(__file__).parent / "out" / exp.name
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    run_experiment(exp, out, progress=False)
    wall = time.perf_counter() - t0
    (row,) = summarize(out)
    return wall, row


def _per_decision(checked: bool = False) -> tuple[float, float]:
    from domains.solvers import transporter_value_iteration
    from domains.transporter import TransporterEnv
    from mlnlite.instruct import OptimalInstructor, SMDPQLearner
    from mlnlite.instruct.arbitration import Algorithm1, ModelCheckedByQ
    from mlnlite.instruct.experiments.definitions import CHECKED

    sol = transporter_value_iteration()

    def fit(n_ep: int, compiled: bool) -> SMDPQLearner:
        ins = OptimalInstructor(sol.best_option, zeta=0.1, cutoff=1000, n_options=3)
        cat = ("shape", "in_arm")
        if checked:
            ctl = ModelCheckedByQ(categorical=cat, **CHECKED)
        else:
            ctl = Algorithm1(categorical=cat)
        return SMDPQLearner(seed=0).fit(
            TransporterEnv(), n_ep, controller=ctl, instructor=ins, compiled=compiled
        )

    out = []
    for compiled, n in ((True, 20_000), (False, 1_000)):
        fit(5, compiled)  # compile
        t0, c0 = time.perf_counter(), time.process_time()
        learner = fit(n, compiled)
        steps = learner.history_["steps"].sum()
        out.append((time.perf_counter() - t0) / steps)
        if compiled:  # CPU time: what a loaded machine's wall time hides
            print(f"per decision, Transporter, compiled loop, CPU: "
                  f"{(time.process_time() - c0) / steps * 1e6:.2f} us")  # fmt: skip
    return out[0], out[1]


def _game_per_step() -> float:
    """Return the CPU seconds per step of the Game's IF (4,000 episodes, IF-greedy included)."""
    from domains.game import GameEnv
    from mlnlite.instruct.game_learners import IFGameLearner

    def fit(n: int) -> IFGameLearner:
        lrn = IFGameLearner(eval_every=100, seed=0, initial_values="fixed")
        return lrn.fit(GameEnv(world_seed=0), n, env_seed=1)

    fit(5)  # compile
    c0 = time.process_time()
    lrn = fit(4000)
    steps = lrn.history_["steps"].sum() + lrn.greedy_history_["steps"].sum()
    return (time.process_time() - c0) / steps


_COMPILE = """
import time, numpy as np
t0 = time.perf_counter()
from domains.solvers import transporter_value_iteration
from domains.transporter import TransporterEnv
from mlnlite.instruct import OptimalInstructor, SMDPQLearner
from mlnlite.instruct.arbitration import Algorithm1
sol = transporter_value_iteration()
t1 = time.perf_counter()
ins = OptimalInstructor(sol.best_option, zeta=0.1, cutoff=1000, n_options=3)
SMDPQLearner(seed=0).fit(TransporterEnv(), 5, controller=Algorithm1(
    categorical=("shape", "in_arm")), instructor=ins)
t2 = time.perf_counter()
from domains.sorter import SorterEnv
from mlnlite.instruct.sorter import SorterIFLearner
t3 = time.perf_counter()
SorterIFLearner(seed=0, n_train=1).fit(SorterEnv(), 2)
t4 = time.perf_counter()
from domains.game import GameEnv
from mlnlite.instruct.game_learners import IFGameLearner
t5 = time.perf_counter()
try:  # the fixed Q0: no lifted policy to train (absent before session 6)
    game = IFGameLearner(eval_every=1, seed=0, initial_values="fixed")
except TypeError:
    game = IFGameLearner(eval_every=1, seed=0)
game.fit(GameEnv(world_seed=0), 2)
t6 = time.perf_counter()
print(t1 - t0, t2 - t1, t4 - t3, t6 - t5)
"""


def _compile_times() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Return (imports, Transporter fit, Sorter fit, Game fit) seconds of a fresh worker, twice.

    First with an empty numba cache, then with the cache the first one left (a
    pool's later workers).
    """
    import os
    import subprocess
    import sys
    import tempfile

    out = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for _ in range(2):
            res = subprocess.run([sys.executable, "-c", _COMPILE], env=env, check=True,
                                 capture_output=True, text=True)  # fmt: skip
            out.append(tuple(float(v) for v in res.stdout.split()[-4:]))
    return out[0], out[1]


def _sorter_rates(only: str | None = None) -> dict[str, tuple[float, str]]:
    """Return per configuration its decisions/s and what was measured alongside.

    ``only`` ("templates" or "learned"): experiment 2 with that structure only.
    """
    import os

    from domains.sorter import SorterEnv, color_change_schedule
    from mlnlite.instruct.sorter import SorterIFLearner

    out = {}
    # Learned structure is the default (session 6); "templates" the hand-written clauses.
    configs = [
        ("experiment 2, IF", {"random_start": True}, None, ("pi", "phi"), "learned"),
        ("experiment 2, IF, templates", {"random_start": True}, None, ("pi", "phi"), "templates"),
        ("experiment 1, IF", {}, color_change_schedule(1000, 200), ("pi", "phi"), "learned"),
        ("experiment 1, SMDP-Q", {}, color_change_schedule(1000, 200), (), "learned"),
    ]
    if only is not None:
        configs = [c for c in configs[:2] if c[4] == only]
    for name, kw, starts, models, structure in configs:
        SorterIFLearner(seed=99, models=models, structure=structure).fit(
            SorterEnv(**kw), 20, starts=starts
        )
        load0 = os.getloadavg()[0]
        t0, c0 = time.perf_counter(), time.process_time()
        run = SorterIFLearner(seed=1, models=models, structure=structure).fit(
            SorterEnv(**kw), 1000, starts=starts
        )
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        steps = int(run.history_["steps"].sum())
        fp = getattr(run.mln_, "fingerprint_", "-") if models else "-"
        out[name] = (
            steps / wall,
            f"{steps} decisions in {wall:.2f} s wall, {cpu:.2f} s CPU; model fingerprint "
            f"{fp}; load average {load0:.1f}-{os.getloadavg()[0]:.1f}",
        )
    return out


def loop_main() -> None:
    """Print the one loop's figures (compile time, per decision, Sorter decisions/s)."""
    import os
    import sys

    if "--sorter-only" in sys.argv:  # experiment 2's and 1's decisions/s only
        _print_sorter_rates()
        return
    cold, warm = _compile_times()
    print(f"load average {os.getloadavg()[0]:.2f}")
    for label, (imp, tr, so, ga) in (("empty numba cache", cold), ("warm numba cache", warm)):
        print(
            f"fresh worker, {label}: imports + value iteration {imp:.2f} s; first Transporter "
            f"Algorithm 1 fit {tr:.2f} s; first Sorter Algorithm 2 fit {so:.2f} s; first Game "
            f"IF fit {ga:.2f} s"
        )
    if "--compile-only" in sys.argv:
        return
    fast, _ = _per_decision()
    print(f"per decision, Transporter, Algorithm 1, compiled loop: {fast * 1e6:.2f} us")
    print(f"per step, Game IF, CPU: {_game_per_step() * 1e6:.2f} us")
    _print_sorter_rates()


def _print_sorter_rates() -> None:
    import sys

    only = None
    if "--models" in sys.argv:  # --models templates | learned: experiment 2 with it only
        only = sys.argv[sys.argv.index("--models") + 1]
        if only not in ("templates", "learned"):
            sys.exit(f"--models takes 'templates' or 'learned', not {only!r}")
    for name, (rate, detail) in _sorter_rates(only).items():
        print(
            f"Sorter {name}, one run of 1000 episodes: {rate:,.0f} decisions/s amortised "
            f"(instructor table, MLN learning and compilation included; {detail})"
        )


def main() -> None:
    w_if, r_if = _wall(("IF z=0.1",))
    w_q, r_q = _wall(("SMDP-Q",))
    verdict = "meets" if w_if < TARGET else "MISSES"
    print(
        f"IF (Algorithm 1, zeta 0.1): 50 runs x 10000 episodes in {w_if:.1f} s "
        f"({verdict} the {TARGET:.0f} s target); last 10% {r_if['final']:.2f}, "
        f"converged at {r_if['converged_at']}"
    )
    print(
        f"SMDP-Q, same loop:           50 runs x 10000 episodes in {w_q:.1f} s; "
        f"IF / SMDP-Q = {w_if / w_q:.2f}"
    )
    fast, slow = _per_decision()
    print(
        f"per decision, one process: compiled loop {fast * 1e6:.2f} us, Python loop "
        f"{slow * 1e6:.1f} us ({slow / fast:.0f}x)"
    )
    fast_c, _ = _per_decision(checked=True)
    print(
        f"per decision, model checked by Q (transporter-checked): compiled loop "
        f"{fast_c * 1e6:.2f} us ({fast_c / fast:.2f}x Algorithm 1's)"
    )


if __name__ == "__main__":
    import sys

    loop_main() if sys.argv[1:2] == ["loop"] else main()
