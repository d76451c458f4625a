"""Experiments: declarative descriptions, backends (local pool, Ray), curves and plots.

>>> from mlnlite.instruct.experiments import get_experiment, run_experiment, plot
>>> exp = get_experiment("transporter-smdpq").with_overrides(n_runs=4, n_episodes=2000)
>>> out = run_experiment(exp, "out/transporter")        # doctest: +SKIP
>>> plot(out)                                           # doctest: +SKIP
"""

from mlnlite._lazy import lazy_exports

# Imported on first use (PEP 562): `experiment list` reads the definitions only.
_EXPORTS = {
    "EXPERIMENTS": "mlnlite.instruct.experiments.definitions",
    "get_experiment": "mlnlite.instruct.experiments.definitions",
    "plot": "mlnlite.instruct.experiments.plotting",
    "aggregate": "mlnlite.instruct.experiments.runner",
    "convergence_episode": "mlnlite.instruct.experiments.runner",
    "reference_line": "mlnlite.instruct.experiments.runner",
    "run_experiment": "mlnlite.instruct.experiments.runner",
    "run_one": "mlnlite.instruct.experiments.runner",
    "summarize": "mlnlite.instruct.experiments.runner",
    "Experiment": "mlnlite.instruct.experiments.spec",
    "LearnerSpec": "mlnlite.instruct.experiments.spec",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "LearnerSpec",
    "aggregate",
    "convergence_episode",
    "get_experiment",
    "plot",
    "reference_line",
    "run_experiment",
    "run_one",
    "summarize",
]
