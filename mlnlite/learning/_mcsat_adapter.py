"""Worlds for discriminative learning, drawn by :func:`mlnlite.inference.sample_worlds`.

Discriminative learning needs the clause counts of every sample, so it asks the
inference package for the worlds themselves. Chains are warm-started from the
caller's state (the training world first, which satisfies every hard clause and
block), as Alchemy does between learning iterations.
"""

from __future__ import annotations

import numpy as np

from mlnlite.grounding.network import GroundNetwork

__all__ = ["gibbs_states", "mcsat_states"]


def mcsat_states(
    net: GroundNetwork,
    n: int,
    start: np.ndarray,
    seed: int,
    *,
    burn_in: int = 10,
    moves: int | None = None,
    deadline: float | None = None,
) -> np.ndarray:
    """Return ``n`` MC-SAT worlds of ``net`` after ``burn_in`` steps, shape ``(n, n_atoms)``.

    ``moves`` bounds SampleSAT's moves per sample (the learner's per-iteration
    sampler budget); ``None`` keeps :class:`~mlnlite.inference.McsatOptions`' default.
    With ``deadline``, fewer worlds (see :func:`~mlnlite.inference.sample_worlds`).
    """
    from mlnlite.inference import sample_worlds
    from mlnlite.inference.options import McsatOptions

    options = McsatOptions(moves=moves) if moves is not None else None
    return sample_worlds(
        net, n, start, sampler="mcsat", seed=seed, burn_in=burn_in, options=options,
        deadline=deadline,
    )


def gibbs_states(
    net: GroundNetwork, n: int, start: np.ndarray, seed: int, *, burn_in: int = 10,
    deadline: float | None = None,
) -> np.ndarray:
    """Return ``n`` Gibbs worlds of ``net`` (one sweep apart) after ``burn_in`` sweeps.

    With ``deadline``, fewer worlds (see :func:`~mlnlite.inference.sample_worlds`).
    """
    from mlnlite.inference import sample_worlds

    return sample_worlds(net, n, start, sampler="gibbs", seed=seed, burn_in=burn_in,
                         deadline=deadline)
