"""Plot an experiment's curves the way the thesis does: mean over runs, with a band."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mlnlite.errors import MLNFileError
from mlnlite.instruct.experiments.npz import load_npz
from mlnlite.instruct.experiments.spec import Experiment

YLABEL = {
    "return": "return per episode (reward -1 per time unit)",
    "disc_return": "discounted return per episode",
    "steps": "steps (options) to finish the episode",
    "time": "time per episode",
}


def plot(out: str | Path, path: str | Path | None = None) -> Path:
    """Draw ``out/curves.npz`` into a PNG (``out/plot.png`` by default) and return its path.

    Each learner's curve is the mean over runs of its per-episode metric,
    smoothed by a trailing moving average of the experiment's ``smooth``
    episodes; the band is the 95% confidence interval of that mean over runs.
    The exact optimum, when known, is a dashed line.
    """
    import matplotlib

    matplotlib.use("Agg")  # files only: no display, no GUI toolkit
    import matplotlib.pyplot as plt

    out = Path(out)
    try:
        cfg = json.loads((out / "config.json").read_text())
        curves = load_npz(out / "curves.npz")
    except FileNotFoundError as err:
        raise MLNFileError(
            f"{out} holds no finished experiment ({err.filename} is missing)."
        ) from None
    exp = Experiment.from_dict(cfg["experiment"])
    from mlnlite.instruct.registry import LEARNERS

    if any(ls.controller in LEARNERS for ls in exp.learners):
        from mlnlite.instruct.experiments.game_plots import plot_game

        return plot_game(out, cfg, curves, path)
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    episodes = np.arange(1, exp.n_episodes + 1)
    for spec in exp.learners:
        n = int(curves[f"{spec.label}/n_runs"])
        mean = curves[f"{spec.label}/{exp.metric}/smooth_mean"]
        half = 1.96 * curves[f"{spec.label}/{exp.metric}/smooth_std"] / np.sqrt(n)
        (line,) = ax.plot(episodes, mean, lw=1.4, label=f"{spec.label} (mean of {n} runs)")
        ax.fill_between(
            episodes, mean - half, mean + half, color=line.get_color(), alpha=0.25, lw=0
        )
    ref = cfg.get("reference")
    if ref is not None:
        ax.axhline(
            ref["value"], color="k", ls="--", lw=1, label=f"{ref['label']}: {ref['value']:.4g}"
        )
        if "explore_value" in ref:
            v = ref["explore_value"]
            ax.axhline(v, color="k", ls=":", lw=1, label=f"{ref['explore_label']}: {v:.4g}")
            if "band" in ref:
                b = ref["band"]
                ax.axhspan(
                    v - b, v + b, color="k", alpha=0.07, lw=0, label=f"convergence band +-{b:.3g}"
                )
    cutoffs = {
        ls.instructor_kwargs.get("cutoff")
        for ls in exp.learners
        if ls.instructor is not None and ls.instructor_kwargs.get("cutoff")
    }
    for c in sorted(cutoffs):
        ax.axvline(c + 0.5, color="grey", lw=0.8, ls="-.", label=f"instructions stop ({c})")
    if exp.starts == "sorter_color_blocks":
        for b in range(exp.block, exp.n_episodes, exp.block):
            ax.axvline(b + 0.5, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("episode")
    ax.set_ylabel(YLABEL[exp.metric])
    smooth = f", moving average of {exp.smooth}" if exp.smooth > 1 else ""
    ax.set_title((exp.title or exp.name) + "\n" + f"band: 95% CI over runs{smooth}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    dest = Path(path) if path is not None else out / "plot.png"
    fig.savefig(dest)
    plt.close(fig)
    return dest
