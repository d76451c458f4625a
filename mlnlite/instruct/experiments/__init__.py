"""Experiments of every domain: one registry, one output layout, backends, reports and plots.

>>> from mlnlite.instruct.experiments import get_experiment, run_experiment, plot
>>> exp = get_experiment("transporter-smdpq").with_overrides(n_runs=4, n_episodes=2000)
>>> out = run_experiment(exp, "out/transporter")        # doctest: +SKIP
>>> plot(out)                                           # doctest: +SKIP

``get_experiment`` and ``run_experiment`` take every shipped name (Transporter,
Game and Sorter, :mod:`.catalog`); the output layout is :mod:`.store`'s.
"""

from mlnlite.instruct.experiments.catalog import EXPERIMENTS, get_experiment, run_experiment
from mlnlite.instruct.experiments.plotting import plot
from mlnlite.instruct.experiments.reports import report
from mlnlite.instruct.experiments.runner import (
    aggregate,
    convergence_episode,
    reference_line,
    run_one,
    summarize,
)
from mlnlite.instruct.experiments.spec import Experiment, LearnerSpec

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "LearnerSpec",
    "aggregate",
    "convergence_episode",
    "get_experiment",
    "plot",
    "reference_line",
    "report",
    "run_experiment",
    "run_one",
    "summarize",
]
