"""The printed summary of a finished experiment directory (either kind of experiment)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mlnlite.instruct.experiments.store import load_config


def report(out: str | Path) -> str:
    """Return the summary table ``mlnlite experiment run`` prints for the directory ``out``.

    Sorter experiments with MLN models: steps per block of episodes, who chose
    the options and the learned clauses beside thesis table 4.2. The others: per
    learner the metric's first 1% and last 10%, and the convergence to the
    optimum where one is known.
    """
    from mlnlite.instruct.experiments.catalog import experiment_of, is_sorter_if

    if is_sorter_if(experiment_of(load_config(out))):
        from mlnlite.instruct.sorter.experiments import block_table, clause_table

        return block_table(out) + "\n\n" + clause_table(out)
    from mlnlite.instruct.experiments.runner import summarize

    rows = summarize(out)
    if rows and "band" in rows[0]:
        return _convergence(rows)
    return _summary(rows)


def _summary(rows: list[dict[str, Any]]) -> str:
    width = max(12, *(len(r["learner"]) for r in rows))
    lines = [
        f"{'learner':{width}s} {'metric':8s} {'first 1%':>10s} {'last 10%':>10s} "
        f"{'optimum':>10s}  near optimum (5%)"
    ]
    for r in rows:
        opt = f"{r['optimum']:10.3f}" if "optimum" in r else f"{'-':>10s}"
        at = r.get("within_5pct_at")
        near = f"from episode {at}" if at else ("never" if "optimum" in r else "-")
        lines.append(
            f"{r['learner']:{width}s} {r['metric']:8s} {r['first']:10.3f} {r['final']:10.3f} "
            f"{opt}  {near}"
        )
    lines.append(
        "(first 1% / last 10%: the metric's mean over runs and over the first 1% / last 10% "
        "of the episodes; near optimum: the first episode whose moving average, the plot's, "
        "is within 5% of it)"
    )
    return "\n".join(lines)


def _convergence(rows: list[dict[str, Any]]) -> str:
    r0 = rows[0]
    width = max(12, *(len(r["learner"]) for r in rows))
    lines = [
        f"optimum {r0['optimum']:.3f} (greedy), {r0['target']:.3f} with exploration; converged ="
        f" the 100-episode moving average stays within {r0['band']:.3f} of {r0['target']:.3f}",
        f"{'learner':{width}s} {'first 1%':>9s} {'last 10%':>9s} {'mean (AUC)':>10s} "
        f"{'regret':>9s} {'converged at':>12s} {'5% of opt at':>12s} {'instructions':>12s}",
    ]
    for r in rows:
        at, near = r["converged_at"], r["within_5pct_at"]
        conv = f"{at:d}" if at else "never"
        first = f"{near:d}" if near else "never"
        ins = f"{r['instructions']:.0f}" if "instructions" in r else "-"
        lines.append(
            f"{r['learner']:{width}s} {r['first']:9.2f} {r['final']:9.2f} {r['auc']:10.2f} "
            f"{r['regret']:9.0f} {conv:>12s} {first:>12s} {ins:>12s}"
        )
    lines.append(
        "5% of opt at: first episode whose moving average (the plot's) is within 5% of the "
        "greedy optimum"
    )
    lines.extend(_against_thesis(rows))
    return "\n".join(lines)


THESIS_IF_CONVERGED = 2000  # thesis 3.5.3: IF "converges at around 2000 episodes" (Fig 3.3)


def _against_thesis(rows: list[dict[str, Any]]) -> list[str]:
    """Return one sentence per IF learner of a Transporter table: as the thesis, or why not."""
    out = []
    for r in rows:
        if not r["learner"].startswith("IF"):
            continue
        at, gap = r["converged_at"], r["target"] - r["final"]
        if at is not None and at <= THESIS_IF_CONVERGED:
            out.append(f"{r['learner']}: converged at {at}, as the thesis's IF (~2,000 episodes).")
            continue
        when = "never converged" if at is None else f"converged only at {at}"
        if gap <= r["band"]:
            why = (
                "its last 10% is inside the band, but the moving average leaves it now and "
                "then and this definition counts only a stay to the end"
            )
            edge = r["target"] - r["band"]
            z = (r["late_mean"] - edge) / r["window_sd"] if r.get("window_sd") else None
            if z is not None and z <= 0:
                why = (
                    "its last 10% is inside the band, but it enters the band late: its mean "
                    f"after episode 2,000 is {r['late_mean']:.2f}, outside the band's edge "
                    f"({edge:.2f})"
                )
            elif z is not None:
                why += (
                    f": after episode 2,000 its mean is {r['late_mean']:.2f}, "
                    f"{z:.1f} standard deviations ({r['window_sd']:.2f}, the 100-episode "
                    f"average of {r['n_runs']} runs) inside the band's edge, and even the "
                    "exact optimal policy, 3.9 of them inside at 50 runs, passes this test "
                    "in only 66% of independent sets of 50 runs "
                    "(bench/bench_transporter_band.py)"
                )
        else:
            why = (
                "the learned policy is wrong in some states (the k-NN's generalisation or the "
                "instructor's errors) and the Q-learner can overrule it only where exploration "
                "has tried the other options often enough to show it, which the rarely visited "
                "states do not get"
            )
        out.append(
            f"{r['learner']}: differs from the thesis (IF converged at ~2,000 episodes): "
            f"{when}, {gap:.2f} below the exploring optimum at the end, because {why}."
        )
    return out
