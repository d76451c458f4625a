"""Instructors of the shipped experiments, built from an experiment's env (registry entries).

Each solves the env exactly (value iteration) and answers from the resulting
policy, which is defined on every state.
"""

from __future__ import annotations

from typing import Any

from mlnlite.instruct.instructors import NoisyInstructor, OptimalInstructor, PolicyInstructor


def _solution(env: Any) -> Any:
    from domains.solvers import transporter_value_iteration

    return transporter_value_iteration(env.unwrapped.params)


def transporter_optimal(
    env: Any, *, zeta: float, cutoff: int | None = None, answers_requests: bool = True
) -> OptimalInstructor:
    """Return the thesis's instructor on the Transporter: the value-iteration policy."""
    return OptimalInstructor(
        _solution(env).best_option,
        zeta=zeta,
        cutoff=cutoff,
        answers_requests=answers_requests,
        n_options=3,
    )


def transporter_noisy(
    env: Any, *, p: float, zeta: float, cutoff: int | None = None
) -> NoisyInstructor:
    """Return the VI policy's instructor, naming a wrong option with probability ``p``."""
    return NoisyInstructor(_solution(env).best_option, p=p, zeta=zeta, cutoff=cutoff, n_options=3)


def transporter_oblivious(env: Any, *, zeta: float, cutoff: int | None = None) -> PolicyInstructor:
    """Return an instructor who ignores the slope (optimal as if it were level floor)."""
    import numpy as np

    from domains.solvers import transporter_slope_blind_policy

    pol = transporter_slope_blind_policy(env.unwrapped.params)

    def policy(obs: np.ndarray) -> int:
        s, w, p, a = (int(v) for v in obs[:4])
        return int(pol[s, w, p, a])

    return PolicyInstructor(policy, zeta=zeta, cutoff=cutoff, n_options=3, name="oblivious(slope)")


def transporter_human(
    env: Any,
    *,
    kind: str,
    zeta: float,
    cutoff: int | None = None,
    **kwargs: Any,
) -> Any:
    """Return the VI policy's instructor behaving like a person: silent, inconsistent or late.

    ``kind`` and ``kwargs`` (``p_answer``, ``consistency``) as
    :func:`mlnlite.instruct.human_instructors.human_like`; the wrapper's own
    generator is seeded per run by the runner (``reseed``).
    """
    from mlnlite.instruct.human_instructors import human_like

    return human_like(transporter_optimal(env, zeta=zeta, cutoff=cutoff), kind, **kwargs)
