"""The one output layout of every experiment (Transporter, Game, Sorter), and running into it.

Layout of an output directory::

    config.json           the experiment (JSON), its fingerprint and its reference line
                          (``reference``: the exact optimum and its label, or null)
    runs/L<j>_R<i>.npz    run i of learner j: its per-episode arrays (metrics, decisions
                          by source, ...), saved as soon as it finishes
    curves.npz            per learner: ``<label>/n_runs`` and, for every per-episode
                          metric, ``<label>/<metric>/{mean,std,smooth_mean,smooth_std}``
                          over runs (smoothed: the plot's trailing moving average);
                          plus the family's own curves (sources, greedy evaluations ...)
    curves.csv            the same as a table: ``episode`` and ``<label>:<metric>:mean``
                          for every metric, ``<label>:<metric>:std`` for the plotted one
    plot.png              the headline figure (:func:`~mlnlite.instruct.experiments.plotting.plot`);
                          a family's further figures beside it (the Sorter's ``sources.png``)

A directory that already holds runs of the same experiment (same fingerprint) is
resumed: only the missing runs are computed. One task may compute several
learners of a run (the Sorter's learners share their fitted MLNs): its result
is a dict of ``L<j>/<key>`` arrays, split here into one file per learner.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mlnlite.errors import MLNFileError, MLNValueError
from mlnlite.instruct.experiments.backends import BACKENDS, Task, run_local, run_ray


def run_path(out: Path, learner: int, run: int) -> Path:
    """Return the file of run ``run`` of learner ``learner``."""
    return Path(out) / "runs" / f"L{learner}_R{run:03d}.npz"


def save_npz(path: Path, arrays: dict[str, Any]) -> None:
    """Write ``arrays`` to ``path`` atomically (an interrupted run never leaves half a file)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    os.close(fd)
    os.chmod(tmp, 0o644)
    with open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)


def smooth(x: np.ndarray, w: int, axis: int = -1) -> np.ndarray:
    """Return the trailing moving average over ``w`` episodes along ``axis`` (shorter at first)."""
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    if w > 1:
        c = np.cumsum(np.insert(x, 0, 0.0, axis=-1), axis=-1)
        idx = np.arange(1, x.shape[-1] + 1)
        lo = np.maximum(idx - w, 0)
        x = (c[..., idx] - c[..., lo]) / (idx - lo)
    return np.moveaxis(x, -1, axis)


def load_config(out: str | Path) -> dict[str, Any]:
    """Return ``out/config.json``, or raise a located error when ``out`` holds no experiment."""
    path = Path(out) / "config.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise MLNFileError(
            f"{out} holds no finished experiment ({path} is missing); "
            "`mlnlite experiment run NAME --out DIR` writes one."
        ) from None


def load_curves(out: str | Path) -> Any:
    """Return ``out/curves.npz``'s arrays (read without pickle), or a located error."""
    from mlnlite.instruct.experiments.npz import load_npz

    path = Path(out) / "curves.npz"
    try:
        return load_npz(path)
    except FileNotFoundError:
        raise MLNFileError(
            f"{out} holds no finished experiment ({path} is missing); run it again to finish it."
        ) from None


def prepare(out: Path, exp: Any, reference: Callable[[Any], dict[str, Any] | None]) -> None:
    """Create ``out`` and its ``config.json``; refuse a directory of another experiment."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    cfg_path = out / "config.json"
    fp = exp.fingerprint()
    if cfg_path.exists():
        old = json.loads(cfg_path.read_text())
        if old.get("fingerprint") != fp:
            raise MLNValueError(
                f"{out} holds results of a different experiment "
                f"({old.get('experiment', {}).get('name')!r}, "
                f"fingerprint {old.get('fingerprint')}); choose another --out or delete it."
            )
        if old.get("experiment", {}).get("n_runs") == exp.n_runs and "reference" in old:
            return
    cfg = {"experiment": exp.to_dict(), "fingerprint": fp, "reference": reference(exp)}
    cfg_path.write_text(json.dumps(cfg, indent=2))


def check_backend(backend: str) -> None:
    """Refuse an unknown backend name (before anything is written)."""
    if backend not in BACKENDS:
        raise MLNValueError(
            f"The 'backend' parameter must be one of {BACKENDS}. Got {backend!r} instead."
        )


def execute(
    exp: Any,
    out: Path,
    run_fn: Callable[[dict[str, Any], int, int], dict[str, Any]],
    tasks: Sequence[Task],
    *,
    per_run: bool,
    backend: str,
    workers: int | None,
    address: str | None,
    progress: bool,
) -> None:
    """Run the missing tasks of ``exp`` on a backend and save each result as it arrives.

    ``tasks`` are ``(learner, run)`` pairs; with ``per_run`` one task ``(0, i)``
    computes every learner of run ``i`` and returns ``L<j>/<key>`` arrays.
    """
    check_backend(backend)
    n_learners = len(exp.learners)
    bar = None
    if progress:
        from tqdm import tqdm

        total = exp.n_runs if per_run else n_learners * exp.n_runs
        bar = tqdm(
            total=total, initial=total - len(tasks), desc=exp.name, unit="run", file=sys.stderr
        )

    def on_result(task: Task, result: dict[str, Any]) -> None:
        if per_run:
            for j in range(n_learners):
                pre = f"L{j}/"
                mine = {k[len(pre) :]: v for k, v in result.items() if k.startswith(pre)}
                save_npz(run_path(out, j, task[1]), mine)
        else:
            save_npz(run_path(out, *task), result)
        if bar is not None:
            bar.update(1)

    data = exp.to_dict()
    try:
        if tasks:
            if backend == "ray":
                run_ray(run_fn, data, tasks, on_result, address=address)
            else:
                run_local(run_fn, data, tasks, on_result, workers=workers)
    finally:
        if bar is not None:
            bar.close()


def load_runs(out: Path, learner: int, n_runs: int) -> list[dict[str, np.ndarray]]:
    """Return the saved runs of one learner; a located error when some are missing."""
    paths = [run_path(out, learner, i) for i in range(n_runs)]
    missing = [p.name for p in paths if not p.exists()]
    if missing:
        raise MLNValueError(
            f"{out} lacks {len(missing)} runs (e.g. runs/{missing[0]}); "
            "run the same command again to resume."
        )
    runs = []
    for p in paths:
        with np.load(p) as z:
            runs.append({k: z[k] for k in z.files})
    return runs


def episode_stats(
    curves: dict[str, np.ndarray], label: str, metric: str, x: np.ndarray, w: int
) -> None:
    """Add mean, std and their smoothed versions over runs of ``x`` (runs x episodes)."""
    s = smooth(x, w)
    curves[f"{label}/{metric}/mean"] = x.mean(0)
    curves[f"{label}/{metric}/std"] = x.std(0)
    curves[f"{label}/{metric}/smooth_mean"] = s.mean(0)
    curves[f"{label}/{metric}/smooth_std"] = s.std(0)


def write_curves(
    out: Path, curves: dict[str, np.ndarray], n_episodes: int, cols: list[tuple[str, np.ndarray]]
) -> None:
    """Write ``curves.npz`` and ``curves.csv`` (``cols``: column name, per-episode values)."""
    np.savez_compressed(out / "curves.npz", **curves)
    header = ",".join(["episode", *(c for c, _ in cols)])
    table = np.column_stack([np.arange(1, n_episodes + 1), *(v for _, v in cols)])
    np.savetxt(out / "curves.csv", table, delimiter=",", header=header, comments="", fmt="%.6g")
