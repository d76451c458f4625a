"""Wall time of the full thesis Fig 3.5 experiment on this machine (local process pool).

Run: ``.venv/bin/python bench/bench_game.py [--runs N] [--cases game-if,game-if-chase]``

* ``game-if`` (Fig 3.5a): per run, DOS trains 60,000 episodes in the option MDP
  and plays 120,000 game-world episodes; IF learns 120,000 game-world episodes
  (instructions in 60,000) plus 1,200 IF-greedy evaluations.
* ``game-if-chase`` (Fig 3.5b): IF and IF + CHASE classifier, 120,000 episodes
  each, in the variant where delayers have CHASE <= 0.7.

The Bayesian update over the 64 candidate projections runs inside the compiled
episode loop. Target: both, 50 runs, under 30 minutes on 2 cores. Each case
writes to ``bench/out/<case>`` and resumes what is there (delete it for a clean
timing); the time printed covers the runs done in this call.

``--cpu`` instead runs one run of each learner in this process and prints its
CPU time (``time.process_time``), which a shared machine's load barely changes;
50 runs on 2 free cores take about 25 times the sum.

``--summarize DIR [DIR ...]`` prints the Fig 3.5 tables from finished output
directories (``mlnlite experiment run game-if --out DIR`` or this script's),
read from the saved runs: mean steps per block of episodes, IF-greedy against
DOS, and the weight updates to identify the delayer (uninstructed episodes).
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from mlnlite.instruct.experiments import get_experiment, plot, run_experiment, run_one, summarize


def cpu_per_run(cases: list[str], episodes: int | None) -> None:
    """Print the CPU time of one run of every learner of ``cases`` (after a warm-up)."""
    total = 0.0
    for name in cases:
        exp = get_experiment(name).with_overrides(n_runs=1, n_episodes=episodes)
        for j, spec in enumerate(exp.learners):
            warm = get_experiment(name).with_overrides(n_runs=1, n_episodes=50)
            run_one(warm.to_dict(), j, 0)  # compile (or load) the kernels first
            t0 = time.process_time()
            out = run_one(exp.to_dict(), j, 0)
            cpu = time.process_time() - t0
            total += cpu
            steps = float(out["steps"].sum())
            if "train_steps" in out:
                steps += float(out["train_steps"].sum())
            if "greedy_steps" in out:
                steps += float(out["greedy_steps"].sum())
            print(
                f"{name} / {spec.label}: {cpu:.1f} s CPU for one run "
                f"({steps / 1e6:.1f} M steps, {cpu / steps * 1e6:.2f} us/step)",
                flush=True,
            )
    print(f"one run of everything: {total:.1f} s CPU; 50 runs on 2 cores: ~{25 * total:.0f} s")


def _files(out: Path, learner: int) -> list[Path]:
    return sorted((out / "runs").glob(f"L{learner}_R*.npz"))


def _runs(out: Path, learner: int) -> list[dict[str, np.ndarray]]:
    return [dict(np.load(f)) for f in _files(out, learner)]


def _blocks(x: np.ndarray, edges: list[int]) -> str:
    return " / ".join(
        f"{np.nanmean(x[a:b]):.1f}" for a, b in zip(edges[:-1], edges[1:], strict=True)
    )


def _blocks_ci(per_run: np.ndarray, edges: list[int]) -> str:
    """Block means over runs with the 95% confidence half-width across runs (Student t)."""
    from scipy import stats

    n = per_run.shape[0]
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        m = np.nanmean(per_run[:, a:b], axis=1)
        half = stats.t.ppf(0.975, n - 1) * m.std(ddof=1) / np.sqrt(n) if n > 1 else np.nan
        out.append(f"{m.mean():.1f} +- {half:.1f}")
    return " / ".join(out)


def summarize_dir(out: Path) -> None:
    """Print the Fig 3.5 numbers of one finished output directory (see the module doc)."""
    import json

    warnings.simplefilter("ignore", RuntimeWarning)  # NaN blocks: no uninstructed episode
    cfg = json.loads((out / "config.json").read_text())
    exp = cfg["experiment"]
    n = int(exp["n_episodes"])
    edges = [0, n // 100, n * 5 // 12, n // 2, n * 3 // 4, n - n // 10, n]
    early = [0, 200, 1000, 3000]
    print(f"{out}: {exp['name']}, episodes {n}")
    dos_world = None
    dos_runs: dict[str, float] = {}
    for j, spec in enumerate(exp["learners"]):
        runs = _runs(out, j)
        if not runs:
            continue
        lab = spec["label"]
        steps = np.mean([r["steps"] for r in runs], axis=0)
        upd = np.array([r["id_updates"] for r in runs])  # NaN in instructed episodes
        ident = np.array([r["identified"] for r in runs])
        print(f"  {lab} ({len(runs)} runs)")
        if "train_steps" in runs[0]:
            t = np.mean([r["train_steps"] for r in runs], axis=0)
            print(f"    training, last 10%: {t[-len(t) // 10 :].mean():.1f} steps")
        blocks = ", ".join(f"{a + 1}-{b}" for a, b in zip(edges[:-1], edges[1:], strict=True))
        print(f"    steps in episodes {blocks}: {_blocks(steps, edges)}")
        per_run = np.array([r["steps"] for r in runs], dtype=np.float64)
        print(f"    the same, 95% CI over runs: {_blocks_ci(per_run, edges)}")
        if spec["controller"] == "game-dos":
            dos_world = steps.mean()
            dos_runs = {f.name[3:]: np.load(f)["steps"].mean() for f in _files(out, j)}
        elif dos_world is not None:
            # Paired by run (the same seeds: the same worlds), minus DOS's mean there.
            mine = {f.name[3:]: f for f in _files(out, j)}
            both = sorted(set(mine) & set(dos_runs))
            diff = np.array([np.load(mine[k])["steps"] - dos_runs[k] for k in both])
            print(f"    minus DOS, paired ({len(both)} runs), 95% CI: {_blocks_ci(diff, edges)}")
            for w in (n // 100, n // 20):  # moving means over 1% and 5% of the episodes
                sm = np.convolve(diff.mean(0), np.ones(w) / w, mode="valid")
                up = np.flatnonzero(sm >= 0)
                first = up[-1] + w + 1 if up.size else w
                print(
                    f"    minus DOS, paired, moving mean of {w:,} episodes: "
                    + (f"below 0 from episode {first:,}" if first < n else "never below 0")
                )
        if "greedy_steps" in runs[0]:
            g = np.mean([r["greedy_steps"] for r in runs], axis=0)
            ge = [e * len(g) // n for e in edges]
            print(f"    IF-greedy, same episodes: {_blocks(g, ge)}")
            g_runs = np.array([r["greedy_steps"] for r in runs], dtype=np.float64)
            print(f"    the same, 95% CI over runs: {_blocks_ci(g_runs, ge)}")
            if dos_world is not None:
                mine = {f.name[3:]: f for f in _files(out, j)}
                both = sorted(set(mine) & set(dos_runs))
                gd = np.array([np.load(mine[k])["greedy_steps"] - dos_runs[k] for k in both])
                print(f"    IF-greedy minus DOS, paired, 95% CI: {_blocks_ci(gd, ge)}")
                for share in (0.01, 0.05):  # moving means over 1% and 5% of the evaluations
                    w = max(1, int(len(g) * share))
                    sm = np.convolve(gd.mean(0), np.ones(w) / w, mode="valid")
                    up = np.flatnonzero(sm >= 0)
                    first = (up[-1] + w + 1) * n // len(g) if up.size else w * n // len(g)
                    print(
                        f"    IF-greedy minus DOS, paired, moving mean of {w} evaluations: "
                        + (f"below 0 from episode {first:,}" if first < n else "never below 0")
                    )
            if dos_world is not None:
                w = max(1, len(g) // 100)  # a moving mean over 1% of the evaluations
                sm = np.convolve(g, np.ones(w) / w, mode="valid")
                below = np.flatnonzero(sm >= dos_world)
                first = (below[-1] + w + 1) * n // len(g) if below.size else 0
                print(
                    f"    IF-greedy (mean of {w} evaluations) stays below DOS's {dos_world:.1f} "
                    f"from episode {first:,}"
                    if first < n
                    else "    IF-greedy never below DOS"
                )
        mu = np.nanmean(upd, axis=0)
        print(f"    delayer updates to identify: all {np.nanmean(upd):.1f}; ", end="")
        print(f"blocks {_blocks(mu, edges)}")
        print(
            f"    episodes 1-200, 201-1000, 1001-3000: {_blocks(mu, early)}; delayer on top at "
            f"the end {100 * np.nanmean(ident):.2f}% (episodes 1-200: "
            f"{100 * np.nanmean(ident[:, :200]):.2f}%)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--episodes", type=int, default=None)
    ap.add_argument("--cases", default="game-if,game-if-chase")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--cpu", action="store_true", help="CPU time of one run per learner")
    ap.add_argument("--summarize", nargs="+", type=Path, help="print finished outputs' tables")
    args = ap.parse_args()
    if args.summarize:
        for out in args.summarize:
            summarize_dir(out)
        return
    if args.cpu:
        cpu_per_run(args.cases.split(","), args.episodes)
        return
    total = 0.0
    for name in args.cases.split(","):
        out = Path(__file__).parent / "out" / name
        exp = get_experiment(name).with_overrides(n_runs=args.runs, n_episodes=args.episodes)
        t0 = time.perf_counter()
        run_experiment(exp, out, progress=True, workers=args.workers)
        wall = time.perf_counter() - t0
        total += wall
        plot(out)
        curves = np.load(out / "curves.npz")
        print(f"{name}: {exp.n_runs} runs x {exp.n_episodes} episodes in {wall:.1f} s", flush=True)
        for row in summarize(out):
            lab = row["learner"]
            upd = curves[f"{lab}/id_updates/mean"]
            tail = slice(-max(1, exp.n_episodes // 10), None)
            line = (
                f"  {lab:18s} steps first 1% {row['first']:.2f}, last 10% {row['final']:.2f}; "
                f"delayer updates to identify (last 10%) {np.nanmean(upd[tail]):.2f}"
            )
            if f"{lab}/greedy_steps/mean" in curves:
                g = curves[f"{lab}/greedy_steps/mean"]
                line += f"; greedy last 10% {np.nanmean(g[-max(1, len(g) // 10) :]):.2f}"
            if f"{lab}/train_steps/mean" in curves:
                t = curves[f"{lab}/train_steps/mean"]
                line += f"; training last 10% {np.nanmean(t[-max(1, len(t) // 10) :]):.2f}"
            print(line, flush=True)
    if args.runs == 50 and args.episodes is None:
        verdict = "meets" if total < 1800.0 else "MISSES"
        print(f"total {total:.1f} s ({verdict} the 1800 s target)", flush=True)
    else:
        print(f"total {total:.1f} s for {args.runs} runs (the target is for 50 full runs)")


if __name__ == "__main__":
    main()
