"""The figures of every experiment directory: the one plotting module of the experiments.

Every figure follows the same rules, so it reads at a glance: linear axes, one
colour and line style per learner in every figure (:mod:`.palette`), reference
lines (optima) drawn thin and behind the curves, every line named in the legend,
and legends outside the axes so they never cover a curve. Curves are means over
runs smoothed by the experiment's trailing moving average; bands are the 95%
confidence interval of that mean over runs.

* :func:`plot` picks the figures of the directory's experiment: the learning
  curves (Transporter, Sorter SMDP-Q), thesis Fig 3.5 (a) steps and (b) weight
  updates (Game learners with their own loop), or the Sorter's steps per episode
  (Figs 4.3/4.4) plus ``sources.png`` (Fig 4.5: who chose the options).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mlnlite.errors import MLNFileError
from mlnlite.instruct.experiments.store import load_config, load_curves

YLABEL = {
    "return": "return per episode (reward -1 per time unit)",
    "disc_return": "discounted return per episode",
    "steps": "steps (options) to finish the episode",
    "time": "time per episode",
}
SORTER_SOURCES = ("instruction", "pi-MLN", "Phi-MLN", "Q-learner", "exploration")
REFERENCE = {"color": "0.25", "lw": 0.9, "zorder": 1}  # optimum lines: thin, behind


def plot(out: str | Path, path: str | Path | None = None) -> list[Path]:
    """Draw the figures of the experiment directory ``out``; return the files written.

    Parameters
    ----------
    out : path
        A directory written by ``mlnlite experiment run`` (any experiment).
    path : path, optional
        Where the headline figure goes (``out/plot.png`` by default). A family's
        further figures go beside it: ``<stem>-sources.png`` for a given ``path``,
        ``out/sources.png`` by default.

    Returns
    -------
    list of pathlib.Path
        The headline figure first.
    """
    import matplotlib

    matplotlib.use("Agg")  # files only: no display, no GUI toolkit
    from mlnlite.instruct.experiments.catalog import experiment_of, is_sorter_if
    from mlnlite.instruct.registry import LEARNERS

    out = Path(out)
    cfg = load_config(out)
    curves = load_curves(out)
    exp = experiment_of(cfg)
    dest = Path(path) if path is not None else out / "plot.png"
    dest.parent.mkdir(parents=True, exist_ok=True)
    try:
        if is_sorter_if(exp):
            extra = (
                dest.with_name(f"{dest.stem}-sources{dest.suffix or '.png'}")
                if path is not None
                else out / "sources.png"
            )
            return [
                _sorter_steps(exp, cfg, curves, dest),
                _sorter_sources(exp, cfg, curves, extra),
            ]
        if any(ls.controller in LEARNERS for ls in exp.learners):
            return [_game(exp, cfg, curves, dest)]
        return [_curves(exp, cfg, curves, dest)]
    except KeyError as err:
        raise MLNFileError(
            f"{out / 'curves.npz'} lacks {err}: an earlier version wrote it. "
            f"`mlnlite experiment run {exp.name} --out {out}` (same --runs/--episodes) "
            "rewrites it from the saved runs."
        ) from None


def _save(fig: Any, dest: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.savefig(dest, bbox_inches="tight")  # "tight": the outside legends are kept
    plt.close(fig)
    return dest


def _outside_legend(ax: Any, handles: Any = None, labels: Any = None) -> None:
    """Put the legend right of the axes, where it covers no curve."""
    kw: dict[str, Any] = {
        "fontsize": 8,
        "loc": "upper left",
        "bbox_to_anchor": (1.02, 1.0),
        "borderaxespad": 0.0,
        "frameon": False,
    }
    if handles is not None:
        ax.legend(handles, labels, **kw)
    else:
        ax.legend(**kw)


def _band(ax: Any, x: np.ndarray, mean: np.ndarray, std: np.ndarray, n: int, color: str) -> None:
    half = 1.96 * std / np.sqrt(max(n, 1))
    ax.fill_between(x, mean - half, mean + half, color=color, alpha=0.2, lw=0, zorder=2)


def _reference_lines(ax: Any, ref: dict[str, Any] | None) -> None:
    if ref is None:
        return
    ax.axhline(ref["value"], ls="--", label=f"{ref['label']}: {ref['value']:.4g}", **REFERENCE)
    if "explore_value" in ref:
        v = ref["explore_value"]
        ax.axhline(v, ls=":", label=f"{ref['explore_label']}: {v:.4g}", **REFERENCE)
        if "band" in ref:
            b = ref["band"]
            ax.axhspan(
                v - b, v + b, color="k", alpha=0.07, lw=0, zorder=0,
                label=f"convergence band +-{b:.3g}",
            )  # fmt: skip


# ----------------------------------------------------------- learning curves
def _curves(exp: Any, cfg: dict[str, Any], curves: Any, dest: Path) -> Path:
    import matplotlib.pyplot as plt

    from mlnlite.instruct.experiments.palette import style

    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    episodes = np.arange(1, exp.n_episodes + 1)
    for spec in exp.learners:
        n = int(curves[f"{spec.label}/n_runs"])
        mean = curves[f"{spec.label}/{exp.metric}/smooth_mean"]
        st = style(spec.label)
        ax.plot(episodes, mean, lw=1.4, label=f"{spec.label} (mean of {n} runs)", **st)
        _band(ax, episodes, mean, curves[f"{spec.label}/{exp.metric}/smooth_std"], n, st["color"])
    _reference_lines(ax, cfg.get("reference"))
    cutoffs = {
        ls.instructor_kwargs.get("cutoff")
        for ls in exp.learners
        if ls.instructor is not None and ls.instructor_kwargs.get("cutoff")
    }
    for c in sorted(cutoffs):
        ax.axvline(
            c + 0.5, color="grey", lw=0.8, ls="-.", zorder=1, label=f"instructions stop ({c})"
        )
    if exp.starts == "sorter_color_blocks":
        _block_lines(ax, exp.block, exp.n_episodes)
    ax.set_xlabel("episode")
    ax.set_ylabel(YLABEL[exp.metric])
    sm = f", moving average of {exp.smooth}" if exp.smooth > 1 else ""
    ax.set_title((exp.title or exp.name) + "\n" + f"band: 95% CI over runs{sm}", fontsize=9)
    ax.grid(alpha=0.3)
    _outside_legend(ax)
    return _save(fig, dest)


def _block_lines(ax: Any, block: int, n_episodes: int) -> None:
    for k, b in enumerate(range(block, n_episodes, block)):
        label = "a colour is replaced" if k == 0 else None
        ax.axvline(b + 0.5, color="grey", lw=0.6, ls=":", zorder=1, label=label)


# ----------------------------------------------------------------- the Game
def nan_smooth(x: np.ndarray, w: int) -> np.ndarray:
    """Trailing moving average over ``w`` points, ignoring NaN (NaN where a window is empty)."""
    x = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(x)
    c = np.cumsum(np.insert(np.where(ok, x, 0.0), 0, 0.0))
    k = np.cumsum(np.insert(ok.astype(np.float64), 0, 0.0))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(idx - max(1, w), 0)
    n = k[idx] - k[lo]
    return np.divide(c[idx] - c[lo], n, out=np.full(len(x), np.nan), where=n > 0)


def _game(exp: Any, cfg: dict[str, Any], curves: Any, dest: Path) -> Path:
    """Thesis Fig 3.5: (a) steps per episode, (b) delayer weight updates.

    (a) DOS's training in the option MDP is drawn at episodes ``-T+1 .. 0`` and its
    game world from episode 1, beside IF (from episode 1: it has no training
    phase) and IF-greedy (one evaluation episode every ``eval_every``), with the
    option MDP's optimum. (b) The delayer weight updates before the delayer is
    identified for good, per episode without instruction. The thesis
    Bezier-smooths its curves; we draw trailing moving averages (NaN, episodes
    where nothing was measured, left out of each window).
    """
    import matplotlib.pyplot as plt

    from mlnlite.instruct.experiments.palette import style

    w = exp.smooth
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12.0, 4.4), dpi=120)
    episodes = np.arange(1, exp.n_episodes + 1)
    for spec in exp.learners:
        lab = spec.label
        n = int(curves[f"{lab}/n_runs"])
        st = style(lab)
        if f"{lab}/train_steps/mean" in curves:
            tr = curves[f"{lab}/train_steps/mean"]
            ax.plot(
                np.arange(-len(tr) + 1, 1), nan_smooth(tr, w), lw=1.0, alpha=0.8,
                label=f"{lab}, training in the option MDP", **st,
            )  # fmt: skip
            ax.axvspan(-len(tr) + 1, 0, color="grey", alpha=0.08, lw=0, zorder=0)
            game_label = f"{lab}, game world"
        else:
            game_label = lab
        ax.plot(episodes, curves[f"{lab}/steps/smooth_mean"], lw=1.4, label=game_label, **st)
        if f"{lab}/greedy_steps/mean" in curves:
            g = curves[f"{lab}/greedy_steps/mean"]
            every = int(spec.controller_kwargs.get("eval_every", 100))
            ax.plot(
                np.arange(1, len(g) + 1) * every, nan_smooth(g, max(1, w // every)), lw=1.2,
                color=st["color"], ls="--" if st["ls"] != "--" else "-", zorder=st["zorder"],
                label=f"{lab}-greedy (evaluation every {every})",
            )  # fmt: skip
        upd = curves.get(f"{lab}/id_updates/mean")
        if upd is not None and np.isfinite(upd).any():
            bx.plot(episodes, nan_smooth(upd, w), lw=1.3, label=f"{lab} (mean of {n} runs)", **st)
    ref = cfg.get("reference")
    if ref is not None:
        ax.axhline(ref["value"], ls=":", label=f"{ref['label']}: {ref['value']:.3g}", **REFERENCE)
    trained = any(f"{ls.label}/train_steps/mean" in curves for ls in exp.learners)
    ax.set_xlabel("episode (DOS training at <= 0, shaded)" if trained else "episode")
    ax.set_ylabel("steps to collect the diamond and exit")
    ax.set_title(f"(a) steps per episode, moving average of {w}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    bx.set_xlabel("episode")
    bx.set_ylabel("delayer weight updates\nto identify the true delayer")
    bx.set_title(
        f"(b) weight updates (episodes without instruction), moving average of {w}", fontsize=9
    )
    bx.grid(alpha=0.3)
    if bx.lines:
        bx.legend(
            fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False
        )
    fig.suptitle(exp.title or exp.name, fontsize=10)
    fig.tight_layout()
    return _save(fig, dest)


# ---------------------------------------------------------------- the Sorter
def _sorter_steps(exp: Any, cfg: dict[str, Any], curves: Any, dest: Path) -> Path:
    """Draw steps per episode of every learner (Figs 4.3, 4.4), linear axes, optimum behind.

    The lower panel repeats the curves on a narrow range above the optimum: a
    learner near it (IF ends about 0.05 steps above) would otherwise hide the
    optimum's line, and its gap could not be read.
    """
    import matplotlib.pyplot as plt

    from mlnlite.instruct.experiments.palette import style

    opt = cfg["reference"]["value"]
    ep = np.arange(1, exp.n_episodes + 1)
    fig, (ax, zx) = plt.subplots(
        2, 1, figsize=(9.0, 5.6), dpi=120, sharex=True, gridspec_kw={"height_ratios": (3, 1.4)}
    )
    top = opt
    for spec in exp.learners:
        n = int(curves[f"{spec.label}/n_runs"])
        m = curves[f"{spec.label}/steps/smooth_mean"]
        sd = curves[f"{spec.label}/steps/smooth_std"]
        st = style(spec.label)
        ax.plot(ep, m, lw=1.6, label=f"{spec.label} (mean of {n} runs)", **st)
        _band(ax, ep, m, sd, n, str(st["color"]))
        zx.plot(ep, m, lw=1.6, label=f"_{spec.label}", **st)
        _band(zx, ep, m, sd, n, str(st["color"]))
        top = max(top, float(np.nanmax(m)))
    for a in (ax, zx):
        a.axhline(opt, ls="--", label=f"optimum (exact search): {opt:.3g}", **REFERENCE)
        if exp.setting == "exp1":
            _block_lines(a, exp.block, exp.n_episodes)
        a.grid(alpha=0.3)
    for line in zx.get_lines():  # the zoom repeats the upper panel: its lines are named there
        if not line.get_label().startswith("_"):
            line.set_label("_" + line.get_label())
    ax.set_ylim(0, top * 1.05)
    ax.set_xlim(1, exp.n_episodes)
    zx.set_ylim(opt - 0.5, opt + 4.0)
    ax.set_ylabel("steps (options) to sort\nthe three objects")
    zx.set_ylabel("near the optimum\n(zoom)")
    zx.set_xlabel("episode")
    ax.set_title(
        f"{exp.title}\nmoving average of {exp.smooth} episodes, band: 95% CI over runs",
        fontsize=9,
    )
    _outside_legend(ax)
    fig.tight_layout()
    return _save(fig, dest)


def _sorter_sources(exp: Any, cfg: dict[str, Any], curves: Any, dest: Path) -> Path:
    """Fig 4.5: per learner with MLN models, the share of decisions each source made."""
    import matplotlib.pyplot as plt

    from mlnlite.instruct.experiments.palette import SOURCE_COLORS
    from mlnlite.instruct.experiments.store import smooth

    opt = cfg["reference"]["value"]
    ep = np.arange(1, exp.n_episodes + 1)
    with_models = [s for s in exp.learners if s.models] or list(exp.learners[:1])
    fig, axes = plt.subplots(
        len(with_models), 1, figsize=(8.5, 2.7 * len(with_models)), dpi=120, squeeze=False
    )
    for ax, spec in zip(axes[:, 0], with_models, strict=True):
        frac = smooth(curves[f"{spec.label}/sources/mean"], exp.smooth, axis=0)
        for k, name in enumerate(SORTER_SOURCES):
            if frac[:, k].any():
                ax.plot(ep, 100 * frac[:, k], lw=1.2, color=SOURCE_COLORS[name], label=name)
        ax.set_ylabel("% of decisions")
        ax.set_ylim(0, 100)
        ax.set_xlim(1, exp.n_episodes)
        ax2 = ax.twinx()
        steps = curves[f"{spec.label}/steps/smooth_mean"]
        ax2.plot(ep, steps, color="k", lw=1.1, label="steps per episode (right axis)")
        ax2.axhline(opt, ls="--", label=f"optimum steps (right axis): {opt:.3g}", **REFERENCE)
        ax2.set_ylabel("steps per episode")
        # The steps in the lower third, clear of the sources' shares near 90%.
        ax2.set_ylim(0, 3.0 * max(opt, float(np.nanmax(steps))))
        ax.set_title(
            f"{spec.label}: who chose the option (Fig 4.5), moving average of {exp.smooth}",
            fontsize=9,
        )
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(
            h1 + h2, l1 + l2, fontsize=7, loc="upper left", bbox_to_anchor=(1.12, 1.0),
            borderaxespad=0.0, frameon=False,
        )  # fmt: skip
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("episode")
    fig.tight_layout()
    return _save(fig, dest)
