"""The thesis's three domains as Gymnasium environments, registered under ``instructrl/``.

Importing :mod:`domains` registers

* ``instructrl/Transporter-v0`` -- :class:`domains.transporter.TransporterEnv` (thesis 3.5.1)
* ``instructrl/Game-v0`` -- :class:`domains.game.GameEnv` (thesis 3.6.1)
* ``instructrl/GameOption-v0`` -- the Game's training (option) MDP of DOS (thesis 3.6.4)
* ``instructrl/Sorter-v0`` -- :class:`domains.sorter.SorterEnv` (thesis 4.1)

so that ``gymnasium.make("instructrl/Sorter-v0", render_mode="ansi")`` works; any
keyword argument of the env's parameter table can be passed to ``make``. The
exact optima are in :mod:`domains.solvers`.
"""

from __future__ import annotations

import gymnasium as gym

from domains.game_option import option_mdp_kwargs
from mlnlite._lazy import lazy_exports

# The environments are imported on first use (PEP 562): they compile numba kernels,
# and registering them needs only their entry-point strings.
_EXPORTS = {
    "FeatureSpace": "domains.features",
    "Projection": "domains.features",
    "GameEnv": "domains.game",
    "SorterEnv": "domains.sorter",
    "TransporterEnv": "domains.transporter",
    "TransporterParams": "domains.transporter",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

NAMESPACE = "instructrl"
ENV_IDS = (
    f"{NAMESPACE}/Transporter-v0",
    f"{NAMESPACE}/Game-v0",
    f"{NAMESPACE}/GameOption-v0",
    f"{NAMESPACE}/Sorter-v0",
)


def register_envs() -> None:
    """Register every domain (idempotent: re-importing does not re-register)."""
    entries = {
        ENV_IDS[0]: ("domains.transporter:TransporterEnv", {}),
        ENV_IDS[1]: ("domains.game:GameEnv", {}),
        ENV_IDS[2]: ("domains.game:GameEnv", option_mdp_kwargs()),
        ENV_IDS[3]: ("domains.sorter:SorterEnv", {}),
    }
    for env_id, (entry, kwargs) in entries.items():
        if env_id not in gym.registry:
            # Episodes are truncated by the envs themselves (their max_steps), so
            # no TimeLimit wrapper is added.
            gym.register(id=env_id, entry_point=entry, kwargs=kwargs, disable_env_checker=False)


register_envs()

__all__ = [
    "ENV_IDS",
    "FeatureSpace",
    "GameEnv",
    "NAMESPACE",
    "Projection",
    "SorterEnv",
    "TransporterEnv",
    "TransporterParams",
    "option_mdp_kwargs",
    "register_envs",
]
