"""Run an Experiment (Transporter, Game, Sorter SMDP-Q): its (learner, run) tasks, resumable.

The output directory has the layout of :mod:`mlnlite.instruct.experiments.store`
(one for every experiment); each run also saves the decisions by source, the
requests and the instructions per episode.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mlnlite.errors import MLNValueError
from mlnlite.instruct.experiments.backends import Task
from mlnlite.instruct.experiments.spec import METRICS, Experiment
from mlnlite.instruct.experiments.store import (
    check_backend,
    episode_stats,
    execute,
    load_config,
    load_curves,
    load_runs,
    prepare,
    run_path,
    smooth,
    write_curves,
)
from mlnlite.instruct.qlearning import HISTORY_KEYS, SMDPQLearner
from mlnlite.instruct.registry import LEARNERS, make_controller, make_instructor, make_learner

EXTRAS = tuple(k for k in HISTORY_KEYS if k not in METRICS)


def run_one(exp_data: dict[str, Any], learner: int, run: int) -> dict[str, Any]:
    """Run one learner once; a pure function of its arguments (any backend calls it)."""
    exp = Experiment.from_dict(exp_data)
    spec = exp.learners[learner]
    env_seed, seed = exp.seeds(run, learner)
    if spec.controller in LEARNERS:
        return _run_own_loop(exp, spec, env_seed, seed)
    q = SMDPQLearner(
        alpha=spec.alpha,
        epsilon=spec.epsilon,
        projection=spec.projection,
        q_init=spec.q_init,
        seed=seed,
    )
    env = exp.make_env()
    controller = make_controller(spec.controller, spec.controller_kwargs)
    instructor = (
        None
        if spec.instructor is None
        else make_instructor(spec.instructor, env, spec.instructor_kwargs)
    )
    reseed = getattr(instructor, "reseed", None)
    if reseed is not None:
        # An instructor with a generator of its own (mlnlite.instruct.human_instructors)
        # gets one stream per run and learner, independent of the learner's two
        # (children 0 and 1 of the same seed).
        reseed(np.random.SeedSequence(seed, spawn_key=(2,)))
    q.fit(
        env,
        exp.n_episodes,
        starts=exp.start_schedule(),
        env_seed=env_seed,
        controller=controller,
        instructor=instructor,
    )
    out: dict[str, Any] = {m: q.history_[m].astype(np.float32) for m in METRICS}
    for k in EXTRAS:
        out[k] = q.history_[k].astype(np.int32)
    out["n_states"] = np.int64(q.n_states_)
    return out


def _run_own_loop(exp: Experiment, spec: Any, env_seed: int, seed: int) -> dict[str, Any]:
    """Run a learner of :data:`~mlnlite.instruct.registry.LEARNERS` (it owns its episode loop).

    Its ``run_outputs()`` gives the arrays saved for the run: the metrics per
    episode plus learner-specific curves (any length), averaged by :func:`aggregate`.
    """
    env = exp.make_env()
    instructor = (
        None
        if spec.instructor is None
        else make_instructor(spec.instructor, env, spec.instructor_kwargs)
    )
    kwargs = {"alpha": spec.alpha, "epsilon": spec.epsilon, "q_init": spec.q_init, "seed": seed}
    learner = make_learner(spec.controller, {**kwargs, **spec.controller_kwargs})
    learner.fit(env, exp.n_episodes, env_seed=env_seed, instructor=instructor)
    return dict(learner.run_outputs())


def reference_line(exp: Experiment) -> dict[str, Any] | None:
    """Return the exact optimum of the experiment's metric, or None where there is none."""
    env = exp.make_env()
    if exp.domain == "transporter":
        from domains.solvers import transporter_policy_value, transporter_value_iteration

        sol = transporter_value_iteration(env.params)
        value = {"return": sol.start_value, "disc_return": sol.start_value, "time": sol.start_time}
        if exp.metric in value:
            ref = {"value": value[exp.metric], "label": "optimum (value iteration)"}
            eps = {ls.epsilon for ls in exp.learners}
            if exp.metric != "time" and len(eps) == 1 and next(iter(eps)) > 0:
                # What an epsilon-greedy learner earns once it knows the optimal policy.
                e = next(iter(eps))
                ref["explore_value"] = transporter_policy_value(env.params, sol.policy, e)[1]
                ref["explore_label"] = f"optimal policy with epsilon = {e:g} exploration"
                if exp.metric == "return" and env.params.gamma == 1.0:
                    # The convergence band: a third of the gap between the optimum and
                    # the best one-rule policy (always the same option), both under
                    # the same exploration, so no one-rule policy counts as converged.
                    single = max(
                        transporter_policy_value(env.params, np.full_like(sol.policy, a), e)[1]
                        for a in range(3)
                    )
                    ref["single_option_value"] = single
                    ref["band"] = (ref["explore_value"] - single) / 3.0
            return ref
    if exp.domain == "game" and env.n_adversaries == 2 and exp.metric == "steps":
        from domains.solvers import game_value_iteration

        try:
            sol = game_value_iteration(env)
        except MLNValueError:
            return None
        return {"value": sol.start_steps, "label": "optimum (value iteration, option MDP)"}
    if exp.domain == "game" and exp.metric == "steps":
        # The game world has no exact optimum here; the thesis draws the option
        # MDP's (the training world of DOS) as the reference.
        from domains.game import GameEnv
        from domains.solvers import game_value_iteration

        sol = game_value_iteration(GameEnv(**env.option_mdp_kwargs()))
        return {"value": sol.start_steps, "label": "option MDP optimum (value iteration)"}
    if exp.domain == "sorter" and exp.metric == "steps":
        from domains.solvers import sorter_optimum

        obs, _ = env.reset(seed=0)
        return {
            "value": float(sorter_optimum(env, obs).min_steps),
            "label": "optimum (exact search)",
        }
    return None


def run_experiment(
    exp: Experiment,
    out: str | Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> Path:
    """Run every missing run of ``exp`` into ``out`` and write its curves.

    Parameters
    ----------
    exp : Experiment
        What to run.
    out : path
        Output directory (created; resumed when it holds runs of ``exp``).
    backend : {"local", "ray"}
        Local process pool (default) or Ray.
    workers : int, optional
        Processes of the local pool (all cores by default; 1 runs in-process).
    address : str, optional
        Ray cluster address; None starts a local Ray.
    progress : bool
        Show a progress bar on stderr.

    Returns
    -------
    pathlib.Path
        The output directory.
    """
    check_backend(backend)
    out = Path(out)
    prepare(out, exp, reference_line)
    tasks: list[Task] = [
        (j, i)
        for j in range(len(exp.learners))
        for i in range(exp.n_runs)
        if not run_path(out, j, i).exists()
    ]
    execute(
        exp,
        out,
        run_one,
        tasks,
        per_run=False,
        backend=backend,
        workers=workers,
        address=address,
        progress=progress,
    )
    aggregate(out)
    return out


def aggregate(out: str | Path) -> dict[str, np.ndarray]:
    """Combine the saved runs of ``out`` into ``curves.npz`` and ``curves.csv``."""
    out = Path(out)
    exp = Experiment.from_dict(load_config(out)["experiment"])
    curves: dict[str, np.ndarray] = {}
    cols: list[tuple[str, np.ndarray]] = []
    for j, spec in enumerate(exp.learners):
        runs = load_runs(out, j, exp.n_runs)
        curves[f"{spec.label}/n_runs"] = np.array(len(runs))
        curves[f"{spec.label}/n_states"] = np.array([int(r["n_states"]) for r in runs])
        for m in METRICS:
            x = np.stack([r[m].astype(np.float64) for r in runs])
            episode_stats(curves, spec.label, m, x, exp.smooth)
            cols.append((f"{spec.label}:{m}:mean", x.mean(0)))
            if m == exp.metric:
                cols.append((f"{spec.label}:{m}:std", x.std(0)))
        for k in EXTRAS:
            if all(k in r for r in runs):  # runs saved before the extras lack them
                curves[f"{spec.label}/{k}/mean"] = np.stack([r[k] for r in runs]).mean(0)
        # Learner-specific curves (own-loop learners): NaN marks "not measured".
        own = set(runs[0]) - set(METRICS) - set(EXTRAS) - {"n_states"}
        for k in sorted(own):
            x = np.stack([r[k].astype(np.float64) for r in runs])
            seen = np.isfinite(x)
            count = seen.sum(0)
            total = np.where(seen, x, 0.0).sum(0)
            mean = np.divide(total, count, out=np.full(x.shape[1:], np.nan), where=count > 0)
            curves[f"{spec.label}/{k}/mean"] = mean
            curves[f"{spec.label}/{k}/count"] = count
    write_curves(out, curves, exp.n_episodes, cols)
    return curves


def convergence_episode(
    curve: np.ndarray, target: float, band: float, window: int = 100, min_tail: float = 0.1
) -> int | None:
    """Return the first episode (1-based) after which the moving average stays within the band.

    The moving average is trailing over ``window`` episodes (shorter at the
    start). A curve must stay inside for at least the last ``min_tail`` of the
    episodes to count as converged (a curve hovering at the band's edge that
    slips in near the end has shown nothing); otherwise None.
    """
    ma = smooth(np.asarray(curve, dtype=np.float64), window)
    outside = np.flatnonzero(np.abs(ma - target) > band)
    if outside.size == 0:
        return 1
    last = int(outside[-1])
    if ma.shape[0] - 1 - last < max(1, int(min_tail * ma.shape[0])):
        return None
    return last + 2


def summarize(out: str | Path) -> list[dict[str, Any]]:
    """Return per learner the metric's summary and, where known, convergence to the optimum.

    Keys: ``first`` (mean of the first 1% of episodes), ``final`` (last 10%),
    ``auc`` (mean over all episodes: the area under the curve per episode),
    ``instructions`` (per run), and with an exact optimum ``optimum``,
    ``within_5pct_at``; with a convergence band (Transporter) ``target`` (the
    epsilon-greedy optimum), ``band``, ``converged_at`` (see
    :func:`convergence_episode`), ``regret`` (area between target and curve),
    ``late_mean`` (the mean after episode 2,000) and ``window_sd`` (the standard
    deviation of the tested 100-episode average there, from the runs' spread).
    """
    out = Path(out)
    cfg = load_config(out)
    exp = Experiment.from_dict(cfg["experiment"])
    curves = load_curves(out)
    ref = cfg.get("reference")
    rows = []
    tail = max(1, exp.n_episodes // 10)
    for spec in exp.learners:
        mean = curves[f"{spec.label}/{exp.metric}/mean"]
        sm = curves[f"{spec.label}/{exp.metric}/smooth_mean"]
        row: dict[str, Any] = {
            "learner": spec.label,
            "metric": exp.metric,
            "first": float(mean[: max(1, exp.n_episodes // 100)].mean()),
            "final": float(mean[-tail:].mean()),
            "auc": float(mean.mean()),
            "n_runs": int(curves[f"{spec.label}/n_runs"]),
        }
        key = f"{spec.label}/instructions/mean"
        if key in curves:
            row["instructions"] = float(curves[key].sum())
        if ref is not None:
            target = ref["value"]
            close = np.abs(sm - target) <= 0.05 * abs(target)
            hit = np.flatnonzero(close)
            row["optimum"] = float(target)
            row["within_5pct_at"] = int(hit[0]) + 1 if hit.size else None
            if "band" in ref:
                t = float(ref["explore_value"])
                row["target"], row["band"] = t, float(ref["band"])
                row["converged_at"] = convergence_episode(mean, t, float(ref["band"]))
                row["regret"] = float(np.sum(t - mean))
                # The noise of the tested moving average: one episode's spread over the
                # runs, over sqrt(runs x window), after the thesis's 2,000 episodes.
                late = min(2000, exp.n_episodes - 1)
                std = curves[f"{spec.label}/{exp.metric}/std"][late:]
                row["window_sd"] = float(np.sqrt(np.mean(std**2) / (row["n_runs"] * 100)))
                row["late_mean"] = float(mean[late:].mean())
        rows.append(row)
    return rows
