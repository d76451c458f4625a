"""Experiments of every domain: one registry, one output layout, backends, reports and plots.

>>> from mlnlite.instruct.experiments import get_experiment, run_experiment, plot
>>> exp = get_experiment("transporter-smdpq").with_overrides(n_runs=4, n_episodes=2000)
>>> out = run_experiment(exp, "out/transporter")        # doctest: +SKIP
>>> plot(out)                                           # doctest: +SKIP

``get_experiment`` and ``run_experiment`` take every shipped name (Transporter,
Game and Sorter, :mod:`.catalog`); the output layout is :mod:`.store`'s.
"""

from __future__ import annotations

import importlib
from typing import Any

# Names resolved on first use (PEP 562): importing a submodule (``.store`` from the
# Sorter's experiments, say) then does not import the registry, which imports them.
_WHERE = {
    "EXPERIMENTS": "catalog",
    "get_experiment": "catalog",
    "run_experiment": "catalog",
    "plot": "plotting",
    "report": "reports",
    "aggregate": "runner",
    "convergence_episode": "runner",
    "reference_line": "runner",
    "run_one": "runner",
    "summarize": "runner",
    "Experiment": "spec",
    "LearnerSpec": "spec",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
