"""Names of controllers and instructors, so that experiments (plain JSON data) can name them.

An experiment's :class:`~mlnlite.instruct.experiments.spec.LearnerSpec` names a
controller and an instructor by the keys below, with keyword arguments. Entries
are ``"module:attribute"`` strings, imported on first use, so that a worker
process (local pool or Ray) builds the same objects from the same data, and
adding an entry is one line that imports nothing.

* A controller entry is called as ``attribute(**controller_kwargs)`` and returns
  a :class:`~mlnlite.instruct.control.Controller`.
* An instructor entry is called as ``attribute(env, **instructor_kwargs)`` (the
  experiment's env, e.g. to solve it exactly) and returns an instructor
  (:mod:`mlnlite.instruct.instructors`).

To add a learner to the framework: write the controller, add one line to
``CONTROLLERS`` (and to ``INSTRUCTORS`` for a new instructor), and use the names
in a ``LearnerSpec`` in :mod:`mlnlite.instruct.experiments.definitions`.
"""

from __future__ import annotations

import difflib
import importlib
from typing import Any

from mlnlite.errors import MLNValueError

CONTROLLERS: dict[str, str] = {
    "follow-instructions": "mlnlite.instruct.control:FollowInstructions",
    "algorithm-1": "mlnlite.instruct.arbitration:Algorithm1",
    "knn-only": "mlnlite.instruct.arbitration:KNNOnly",
    "calibrated": "mlnlite.instruct.arbitration:CalibratedArbitration",
    "model-checked": "mlnlite.instruct.arbitration:ModelCheckedByQ",
    "policy-shaping": "mlnlite.instruct.peers:PolicyShaping",
    "tamer-rl": "mlnlite.instruct.peers:TamerRL",
}

INSTRUCTORS: dict[str, str] = {
    "transporter-optimal": "mlnlite.instruct.experiments.teachers:transporter_optimal",
    "transporter-noisy": "mlnlite.instruct.experiments.teachers:transporter_noisy",
    "transporter-oblivious": "mlnlite.instruct.experiments.teachers:transporter_oblivious",
    "transporter-human": "mlnlite.instruct.experiments.teachers:transporter_human",
}


# Learners that run their own episode loop instead of the SMDP-Q loop with a
# controller: on the Game, Phi-instructions change the projection that keys the
# Q table at every decision, which the shared loop's fixed key cannot express.
# A LearnerSpec names one in its ``controller`` field; called as
# ``attribute(alpha=, epsilon=, q_init=, seed=, **controller_kwargs)``.
LEARNERS: dict[str, str] = {
    "game-dos": "mlnlite.instruct.game_learners:DOSLearner",
    "game-if": "mlnlite.instruct.game_learners:IFGameLearner",
}

INSTRUCTORS["game-roles"] = "mlnlite.instruct.game_instructor:game_roles"


def _resolve(table: dict[str, str], kind: str, name: str) -> Any:
    try:
        target = table[name]
    except KeyError:
        close = difflib.get_close_matches(name, table, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise MLNValueError(
            f"Unknown {kind} {name!r}.{hint} The {kind}s are: {', '.join(sorted(table))}."
        ) from None
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def make_controller(name: str, kwargs: dict[str, Any] | None = None) -> Any:
    """Return a new controller by its registered name."""
    return _resolve(CONTROLLERS, "controller", name)(**(kwargs or {}))


def make_instructor(name: str, env: Any, kwargs: dict[str, Any] | None = None) -> Any:
    """Return a new instructor by its registered name, for ``env``."""
    return _resolve(INSTRUCTORS, "instructor", name)(env, **(kwargs or {}))


def make_learner(name: str, kwargs: dict[str, Any] | None = None) -> Any:
    """Return a new learner with its own loop (:data:`LEARNERS`) by its registered name."""
    return _resolve(LEARNERS, "learner", name)(**(kwargs or {}))


__all__ = [
    "CONTROLLERS",
    "INSTRUCTORS",
    "LEARNERS",
    "make_controller",
    "make_instructor",
    "make_learner",
]
