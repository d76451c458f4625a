"""Re-measure every shipped experiment's headline figure and print it beside bench/RESULTS.md's.

    python bench/bench_headlines.py [--runs N] [--episodes-scale F] [--only NAME,...]
        [--workers N] [--out DIR] [--headline-learners]

For each figure below (an experiment, a learner, a statistic over a window of
episodes, and the value RESULTS.md records for it) the script runs the
experiment with ``--runs`` runs (the recorded figures use 50) and its episodes
times ``--episodes-scale`` (1 = the recorded protocol), reads the per-run files
(``runs/L<j>_R<i>.npz``, the one output layout of every experiment), computes the
statistic per run, and prints the mean over runs with its 95% confidence
interval (mean +- 1.96 standard errors; Student's t for fewer than 30 runs)
beside the recorded figure, and whether the recorded figure lies inside that
interval. Windows are fractions of the episodes, so a reduced number of
episodes measures the same window of a shorter run: such rows say
"not comparable" (the curves have not reached the recorded stage), and only a
run at scale 1 can confirm or refute a recorded figure.

Output directories (``--out``, default ``bench/out/headlines``) are resumed, so a
second call with more runs only computes the missing ones, and a finished full
run (``mlnlite experiment run NAME --out DIR``) can be summarised by pointing
``--out`` at its parent with the experiment's name as folder.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mlnlite.instruct.experiments import get_experiment, run_experiment  # noqa: E402
from mlnlite.instruct.experiments.store import run_path  # noqa: E402


@dataclass(frozen=True)
class Headline:
    """One recorded figure: ``stat`` of ``learner`` in ``experiment`` over a window."""

    experiment: str
    learner: str
    stat: str  # a key of STATS
    window: tuple[float, float]  # fraction of the episodes, (start, end]
    recorded: float
    where: str  # the RESULTS.md table it is read from


def _window(x: np.ndarray, w: tuple[float, float]) -> np.ndarray:
    n = x.shape[0]
    a, b = int(round(w[0] * n)), max(int(round(w[1] * n)), int(round(w[0] * n)) + 1)
    return x[a:b]


def _mean_of(key: str):
    def f(run: dict[str, np.ndarray], w: tuple[float, float]) -> float:
        return float(np.nanmean(_window(run[key].astype(np.float64), w)))

    return f


def _instructions(run: dict[str, np.ndarray], w: tuple[float, float]) -> float:
    if "n_instructions" in run:  # the Sorter's learners count them per run
        return float(run["n_instructions"])
    return float(_window(run["instructions"].astype(np.float64), w).sum())


STATS = {
    "return": _mean_of("return"),
    "steps": _mean_of("steps"),
    "greedy steps": _mean_of("greedy_steps"),
    "weight updates": _mean_of("id_updates"),
    "instructions per run": _instructions,
}
LAST10 = (0.9, 1.0)
LAST_BLOCK = (0.8, 1.0)  # the Sorter's episodes 801-1000
LAST100 = (0.9, 1.0)  # the Sorter's last 100 of 1000
ALL = (0.0, 1.0)
TR = "Instruction framework on the Transporter"
S6 = "Session 6: scale-free confidence and human-like instructors"
GAME = "Game: Fig 3.5a with 50 runs / Fig 3.5b"
GAME6 = "Session 6: the Game on the one loop (lifted Q0)"
SORTER = "Sorter: multiple interpretations"
S6L = "Session 6: learned Sorter models by default"
S7L = "Session 7: the Sorter's learned models"
S7T = "Session 7: robust confidence, late instructions"
S8H = "Session 8: the Sorter with human-like instructors"
S8M = "Session 8: the merged main"
S9S = "Session 9: the Sorter's learned models against the oblivious teacher"
S10S = "Session 10: the Sorter with human-like teachers"
S10H = "Session 10: sorter-human at its 10 runs"
S11H = "Session 11: the Sorter with human-like teachers (issue 24 item 4)"
S7H = "Session 7: experiment 2's speed, compile time, headline figures"
S9T = "Session 9: Transporter confidence"
S10T = "Session 10: the evidence rule's degrees of freedom"
S11T = "Session 11: the Transporter's clean run and the band"
HEADLINES = (
    Headline("transporter-smdpq", "SMDP-Q", "return", LAST10, -65.78, f"{TR}, Fig 3.3"),
    Headline("transporter-if", "IF z=0.1", "return", LAST10, -60.17, f"{S11T}, Fig 3.3"),
    Headline("transporter-if", "SMDP-Q", "return", LAST10, -65.78, f"{TR}, Fig 3.3"),
    Headline("transporter-if", "kNN-only z=0.1", "return", LAST10, -60.30, f"{TR}, Fig 3.3"),
    Headline("transporter-peers", "PolicyShaping z=0.1", "return", LAST10, -64.35, f"{TR}, peers"),
    Headline("transporter-peers", "TAMER+RL z=0.1", "return", LAST10, -66.14, f"{TR}, peers"),
    # The default IF is scale-free since session 6: the recorded figure is the same
    # learner's in transporter-confidence (other learner seeds).
    Headline("transporter-noisy", "IF z=0.1", "return", LAST10, -60.05, S11T),
    Headline("transporter-oblivious", "IF z=0.1", "return", LAST10, -60.81, S11T),
    Headline("transporter-calibrated", "calibrated z=0.1", "return", LAST10, -65.31, f"{TR}"),
    Headline("transporter-checked", "checked clean z=0.1", "return", LAST10, -60.24, f"{TR}"),
    Headline("transporter-ask", "IF asks for help", "return", LAST10, -60.31, S7H),
    Headline("transporter-ask", "IF asks for help", "instructions per run", ALL, 156, f"{TR}"),
    Headline("transporter-confidence", "IF QThresh=0.5 clean z=0.1", "return", LAST10, -61.37, S6),
    Headline("transporter-confidence", "IF scale-free clean z=0.1", "return", LAST10, -60.28, S6),
    Headline(
        "transporter-confidence",
        "IF evidence slope-blind z=0.1",
        "return",
        LAST10,
        -61.37,
        S10T,
    ),
    Headline(
        "transporter-confidence",
        "IF balanced+relabel slope-blind z=0.1",
        "return",
        LAST10,
        -60.76,
        S11T,
    ),
    Headline(
        "transporter-confidence", "IF balanced+relabel clean z=0.1", "return", LAST10, -60.06, S11T
    ),
    Headline("transporter-human", "IF silent", "return", ALL, -60.70, S6),
    Headline("transporter-human", "IF late", "return", LAST10, -60.71, S7T),
    Headline("transporter-human", "IF late, as given", "return", LAST10, -66.85, S7T),
    Headline("transporter-human", "PolicyShaping C=0.8", "return", ALL, -71.16, S6),
    Headline("transporter-human", "IF default rule C=0.8", "return", ALL, -60.62, S11T),
    Headline("game-if", "DOS", "steps", LAST10, 61.84, GAME6),
    Headline("game-if", "IF", "steps", LAST10, 58.38, GAME6),
    Headline("game-if", "IF", "greedy steps", LAST10, 53.8, GAME6),
    Headline("game-dos", "DOS", "steps", LAST10, 61.8, f"{GAME} (game-if's DOS)"),
    Headline("game-if-chase", "IF", "weight updates", ALL, 48.7, GAME),
    Headline("game-if-chase", "chase", "weight updates", ALL, 19.2, GAME),
    Headline("game-if-scarce", "chase", "weight updates", ALL, 20.7, GAME),
    Headline("game-if-scarce", "chase+confidence", "weight updates", ALL, 21.1, GAME),
    # Learned structure is the Sorter's default since session 6: its figures are that
    # section's (50 runs for experiment 1, 10 for experiment 2); templates as rows of their own.
    # Session 10: model_check="failures" is the default (session 9's "IF checked" rows).
    Headline("sorter-if-exp1", "IF (Pi+Phi+Q)", "steps", LAST_BLOCK, 11.055, f"{S9S}, exp. 1"),
    Headline("sorter-if-exp1", "IF, no model check", "steps", LAST_BLOCK, 11.05, f"{S7L}, exp. 1"),
    Headline("sorter-if-exp1", "IF, templates", "steps", LAST_BLOCK, 11.05, f"{SORTER}, exp. 1"),
    Headline("sorter-if-exp1", "SMDP-Q", "steps", LAST_BLOCK, 19.22, f"{SORTER}, exp. 1"),
    Headline("sorter-if-exp1", "IF, calibrated", "steps", LAST_BLOCK, 13.12, f"{SORTER}, exp. 1"),
    Headline("sorter-main", "IF (Pi+Phi+Q)", "steps", LAST_BLOCK, 11.05, f"{S7L} (= exp. 1)"),
    Headline("sorter-main", "SMDP-Q", "steps", LAST_BLOCK, 19.22, f"{SORTER} (= exp. 1)"),
    Headline("sorter-if-exp2", "Pi+Q", "steps", LAST_BLOCK, 15.13, f"{S7L}, exp. 2"),
    Headline("sorter-if-exp2", "Phi+Q", "steps", LAST_BLOCK, 11.59, f"{S7L}, exp. 2"),
    Headline("sorter-if-exp2", "Pi+Phi+Q", "steps", LAST_BLOCK, 11.08, f"{S10S}, exp. 2"),
    Headline(
        "sorter-if-exp2", "Pi+Phi+Q, no model check", "steps", LAST_BLOCK, 11.11, f"{S10S}, exp. 2"
    ),
    Headline("sorter-if-exp2", "SMDP-Q", "steps", LAST_BLOCK, 83.41, f"{SORTER}, exp. 2"),
    Headline(
        "sorter-if-learnstruct",
        "IF, learned structure",
        "steps",
        LAST_BLOCK,
        11.055,
        f"{S9S} (sorter-if-exp1's IF: the same spec and seeds)",
    ),  # fmt: skip
    # sorter-human-exp2: recorded from 2 runs; it ships 10.
    # sorter-human: session 10's rows at the shipped 10 runs (the AUC is what issue 24 item 4
    # compares).
    Headline("sorter-human", "IF clean", "steps", ALL, 11.000, S10H),
    # Session 11: the rows "IF <teacher>" break the pi-model's ties by the attention.
    Headline("sorter-human", "IF silent", "steps", ALL, 11.006, S11H),
    Headline("sorter-human", "PolicyShaping silent", "steps", ALL, 11.010, S10H),
    Headline("sorter-human", "IF checked silent", "steps", ALL, 11.185, S10H),
    Headline("sorter-human", "IF (thesis) clean", "steps", LAST_BLOCK, 11.05, S10H),
    Headline("sorter-human", "PolicyShaping clean", "steps", LAST_BLOCK, 11.00, S10H),
    Headline("sorter-human-exp2", "IF clean", "steps", LAST_BLOCK, 11.00, f"{S8H} (2 runs)"),
    Headline(
        "sorter-human-exp2", "PolicyShaping clean", "steps", LAST_BLOCK, 84.25, f"{S8H} (2 runs)"
    ),
    # Learned structure (the default since session 6), 50 runs, session 8; the templates'
    # figures were 13.62, 11.54, 11.06 and 37.9.
    Headline("sorter-if-robust", "IF unchecked, noisy p=0.2", "steps", LAST100, 12.79, S8M),
    Headline("sorter-if-robust", "IF unchecked, oblivious", "steps", LAST100, 85.86, S8M),
    Headline("sorter-if-ask", "IF, 1 episode + asks", "steps", LAST100, 11.48, S8M),
    Headline("sorter-if-ask", "IF, 1 episode + asks", "instructions per run", ALL, 40.9, S8M),
    # model_check="failures" (session 9; the default since session 10), 50 runs.
    Headline("sorter-if-robust", "IF, oblivious", "steps", LAST100, 12.05, S9S),
)
# Shipped experiments with no figure in RESULTS.md (listed so that none is forgotten).
UNRECORDED = ("game-dos-training", "sorter-exp1-smdpq", "sorter-exp2-smdpq")


def interval(values: np.ndarray) -> tuple[float, float]:
    """Return the mean and the half-width of its 95% confidence interval over runs."""
    n = len(values)
    mean = float(np.mean(values))
    if n < 2:
        return mean, float("nan")
    q = stats.t.ppf(0.975, n - 1) if n < 30 else 1.96
    return mean, float(q * np.std(values, ddof=1) / np.sqrt(n))


def measure(h: Headline, out: Path, n_runs: int) -> np.ndarray:
    """Return the statistic of every run of ``h.learner`` saved in ``out``."""
    exp = get_experiment(h.experiment)
    j = [s.label for s in exp.learners].index(h.learner)
    vals = []
    for i in range(n_runs):
        with np.load(run_path(out, j, i)) as z:
            vals.append(STATS[h.stat]({k: z[k] for k in z.files}, h.window))
    return np.array(vals)


def run_learners(exp, out: Path, labels: list[str], workers: int | None) -> None:
    """Run the missing runs of the learners ``labels`` of ``exp`` only (same seeds, same files).

    A run's seeds depend on its learner and run index only, so these files are
    the ones the whole experiment would write; ``curves.npz`` is not written
    (it needs every learner), the headline figures are read from the run files.
    """
    from mlnlite.instruct.experiments.catalog import is_sorter_if
    from mlnlite.instruct.experiments.runner import execute, prepare, reference_line, run_one

    if is_sorter_if(exp):  # the Sorter's runner goes run by run over all learners
        run_experiment(exp, out, workers=workers, progress=False)
        return
    prepare(out, exp, reference_line)
    order = [s.label for s in exp.learners]
    tasks = [
        (j, i)
        for j in sorted({order.index(lab) for lab in labels})
        for i in range(exp.n_runs)
        if not run_path(out, j, i).exists()
    ]
    execute(exp, out, run_one, tasks, per_run=False, backend="local", workers=workers,
            address=None, progress=False)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Run the experiments at the stated scale and print the comparison table."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=50, help="runs per experiment [50, as recorded]")
    p.add_argument("--episodes-scale", type=float, default=1.0, help="fraction of the episodes [1]")
    p.add_argument("--only", default=None, help="comma-separated experiment names [all]")
    p.add_argument("--workers", type=int, default=None, help="local processes [all cores]")
    p.add_argument("--out", default=str(ROOT / "bench" / "out" / "headlines"))
    p.add_argument(
        "--headline-learners",
        action="store_true",
        help="run only the learners that have a headline figure (no curves file written)",
    )
    args = p.parse_args(argv)
    names = list(dict.fromkeys(h.experiment for h in HEADLINES))
    if args.only:
        wanted = args.only.split(",")
        for w in wanted:
            get_experiment(w)  # a located error, with a suggestion, for a wrong name
        names = [n for n in names if n in wanted]
    comparable = args.episodes_scale == 1.0
    rows = []
    for name in names:
        base = get_experiment(name)
        episodes = max(10, int(round(base.n_episodes * args.episodes_scale)))
        exp = base.with_overrides(n_runs=args.runs, n_episodes=episodes)
        out = Path(args.out) / f"{name}-e{episodes}"
        t0 = time.perf_counter()
        if args.headline_learners:
            run_learners(exp, out, [h.learner for h in HEADLINES if h.experiment == name],
                         args.workers)  # fmt: skip
        else:
            run_experiment(exp, out, workers=args.workers, progress=False)
        wall = time.perf_counter() - t0
        print(f"{name}: {args.runs} runs x {episodes} episodes, {wall:.1f} s", file=sys.stderr)
        for h in (h for h in HEADLINES if h.experiment == name):
            mean, half = interval(measure(h, out, args.runs))
            inside = abs(h.recorded - mean) <= half
            verdict = ("yes" if inside else "**no**") if comparable else "not comparable"
            if not np.isfinite(half):
                verdict = "one run: no interval"
            rows.append((h, episodes, mean, half, verdict))
    print(
        f"`python bench/bench_headlines.py --runs {args.runs} --episodes-scale "
        f"{args.episodes_scale:g}" + (f" --only {args.only}" if args.only else "") + "`\n"
    )
    print("| experiment | learner | figure | episodes | recorded | now (95% CI) | recorded in CI |")
    print("|---|---|---|---|---|---|---|")
    for h, episodes, mean, half, verdict in rows:
        lo, hi = h.window
        what = f"{h.stat}, episodes {lo:.0%}-{hi:.0%}" if (lo, hi) != ALL else h.stat
        print(
            f"| {h.experiment} | {h.learner} | {what} | {episodes} | {h.recorded:g} | "
            f"{mean:.3f} +- {half:.3f} | {verdict} |"
        )
    print(f"\nNo figure recorded for: {', '.join(UNRECORDED)}.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
