"""Wall time of the two big SMDP-Q experiments on this machine (local process pool).

Run: ``.venv/bin/python bench/bench_experiments.py`` (a few minutes on 2 cores).

* 50 runs of SMDP-Q on the Transporter, 10,000 episodes each (target: < 2 min);
* 50 runs of the Game's option-MDP training (DOS), 60,000 episodes each, at the
  default room size (target: < 10 min).

Each starts from an empty output directory under ``bench/out/`` (so nothing is
resumed) and includes process start-up, compilation and the exact reference line.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

from mlnlite.instruct.experiments import get_experiment, run_experiment, summarize

CASES = (
    ("transporter-smdpq", 50, 10_000, 120.0),
    ("game-dos-training", 50, 60_000, 600.0),
)


def main() -> None:
    only = sys.argv[1:]
    for name, runs, episodes, target in CASES:
        if only and name not in only:
            continue
        out = Path(__file__).parent / "out" / name
        shutil.rmtree(out, ignore_errors=True)
        exp = get_experiment(name).with_overrides(n_runs=runs, n_episodes=episodes)
        t0 = time.perf_counter()
        run_experiment(exp, out, progress=True)
        wall = time.perf_counter() - t0
        (row,) = summarize(out)
        verdict = "meets" if wall < target else "MISSES"
        print(
            f"{name}: {runs} runs x {episodes} episodes in {wall:.1f} s "
            f"({verdict} the {target:.0f} s target); {row['metric']} first 1% {row['first']:.2f}, "
            f"last 10% {row['final']:.2f}, optimum {row.get('optimum', float('nan')):.2f}"
        )


if __name__ == "__main__":
    main()
