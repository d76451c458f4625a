"""The Game's training (option) MDP of DOS, as keyword arguments of :class:`domains.game.GameEnv`.

Its own module, free of numba and of the environment, so that the experiment
definitions (``mlnlite experiment list``) and the environment registry read it
without compiling anything.
"""

from __future__ import annotations

from typing import Any


def option_mdp_kwargs(size: int = 5) -> dict[str, Any]:
    """Return the Game keyword arguments of the training (option) MDP of DOS.

    Only a delayer (adversary 0) and a retriever (adversary 1), whose roles are
    known; their CHASE and HOLD are ours (the thesis does not give them).
    """
    return {
        "size": size,
        "n_adversaries": 2,
        "roles": (0, 1),
        "chase": (0.6, 0.8),
        "hold": (0.4, 0.4),
    }
