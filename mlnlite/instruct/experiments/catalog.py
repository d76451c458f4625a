"""The one registry of shipped experiments, over every domain, and what runs any of them.

Two kinds of experiment share one name space, one output layout
(:mod:`mlnlite.instruct.experiments.store`) and one plotting module:

* :class:`~mlnlite.instruct.experiments.spec.Experiment` -- SMDP-Q learners with
  controllers and instructors, or learners with their own loop (Transporter,
  Game, the Sorter's SMDP-Q baselines); :mod:`.definitions`;
* :class:`~mlnlite.instruct.sorter.experiments.IFExperiment` -- the Sorter's
  Algorithm 2 with MLN instruction models (thesis chapter 4).

``sorter-interactive`` (a person instructs at a prompt) is listed here too; it
writes no output directory.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

from mlnlite.errors import MLNValueError
from mlnlite.instruct.experiments.definitions import EXPERIMENTS as _CORE
from mlnlite.instruct.sorter.experiments import EXPERIMENTS as _SORTER
from mlnlite.instruct.sorter.experiments import IFExperiment

INTERACTIVE = "sorter-interactive"
INTERACTIVE_DESCRIPTION = "A person instructs at a prompt: you point, the learner learns."

DOMAIN_ORDER = ("transporter", "game", "sorter")
# Listed by domain, each domain's in its definitions' order.
EXPERIMENTS: dict[str, Any] = dict(
    sorted({**_CORE, **_SORTER}.items(), key=lambda kv: DOMAIN_ORDER.index(kv[1].domain))
)
if len(EXPERIMENTS) != len(_CORE) + len(_SORTER) or INTERACTIVE in EXPERIMENTS:
    # Two registries with one name would make one of them unreachable.
    raise RuntimeError("two shipped experiments share a name")


def names() -> list[str]:
    """Return every experiment name ``mlnlite experiment run`` accepts."""
    return [*EXPERIMENTS, INTERACTIVE]


def get_experiment(name: str) -> Any:
    """Return a shipped experiment by name (an ``Experiment`` or an ``IFExperiment``).

    Raises
    ------
    MLNValueError
        For an unknown name, with the closest name of every domain as a suggestion.
    """
    if name == INTERACTIVE:
        raise MLNValueError(
            f"{INTERACTIVE!r} asks a person at a prompt and writes no output directory: "
            f"run it with `mlnlite experiment run {INTERACTIVE}`."
        )
    try:
        return EXPERIMENTS[name]
    except KeyError:
        every = names()
        close = difflib.get_close_matches(name, every, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise MLNValueError(
            f"Unknown experiment {name!r}.{hint} The experiments are: {', '.join(every)}."
        ) from None


def describe() -> list[str]:
    """Return one listing line per experiment (``mlnlite experiment list``)."""
    lines = [
        f"{n:24s} {e.n_runs:3d} runs x {e.n_episodes:6d} episodes  {e.description}"
        for n, e in EXPERIMENTS.items()
    ]
    lines.append(f"{INTERACTIVE:24s}   1 run  x    300 episodes  {INTERACTIVE_DESCRIPTION}")
    return lines


def is_sorter_if(exp: Any) -> bool:
    """Return whether ``exp`` is a Sorter experiment with MLN instruction models."""
    return isinstance(exp, IFExperiment)


def experiment_of(cfg: dict[str, Any]) -> Any:
    """Rebuild the experiment saved in a ``config.json`` (either kind)."""
    from mlnlite.instruct.experiments.spec import Experiment

    data = cfg["experiment"]
    return IFExperiment.from_dict(data) if "setting" in data else Experiment.from_dict(data)


def run_experiment(exp: Any, out: str | Path, **kwargs: Any) -> Path:
    """Run every missing run of ``exp`` (either kind) into ``out``; return ``out``.

    Keyword arguments: ``backend``, ``workers``, ``address``, ``progress`` (see
    :func:`mlnlite.instruct.experiments.runner.run_experiment`).
    """
    if is_sorter_if(exp):
        from mlnlite.instruct.sorter.experiments import run_experiment as run

        return run(exp, out, **kwargs)
    from mlnlite.instruct.experiments.runner import run_experiment as run

    return run(exp, out, **kwargs)
