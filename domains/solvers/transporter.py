"""Exact solution of the Transporter SMDP (value iteration on the known option model)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from domains.transporter import TransporterParams, discounted_cost, option_outcomes


@dataclass(frozen=True)
class TransporterSolution:
    """The optimal value function of a Transporter configuration.

    Attributes
    ----------
    q : numpy.ndarray
        ``q[shape, weight, position, in_arm, option]``: optimal option values.
    v : numpy.ndarray
        ``v[shape, weight, position, in_arm]``: optimal state values (0 at the goal).
    policy : numpy.ndarray
        Greedy option per state (ties to the lowest index).
    start_value : float
        Expected optimal return from the start distribution.
    start_time : float
        Expected total time of the optimal policy from the start distribution.
    """

    q: np.ndarray
    v: np.ndarray
    policy: np.ndarray
    start_value: float
    start_time: float

    def best_option(self, obs: np.ndarray) -> int:
        """Return the optimal option in a state ``(shape, weight, position, in_arm)``.

        Defined on every state (the goal's entry is 0, never used); this is the
        ``policy(obs)`` an optimal instructor answers from.
        """
        s, w, p, a = (int(v) for v in np.asarray(obs).ravel()[:4])
        return int(self.policy[s, w, p, a])


def _sweep(
    params: TransporterParams, policy: np.ndarray | None, epsilon: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Backward induction over position; evaluates ``policy`` if given, else optimises.

    ``policy`` is an option per state, or (one more axis of 3) a distribution over
    the options per state. With ``epsilon`` > 0 the evaluated behaviour is
    epsilon-greedy around the policy.
    """
    pr = params
    shape_n, w_n, L = 3, pr.max_weight + 1, pr.length
    q = np.zeros((shape_n, w_n, L + 1, 2, 3))
    v = np.zeros((shape_n, w_n, L + 1, 2))
    t = np.zeros((shape_n, w_n, L + 1, 2))  # expected remaining time under the chosen option
    qt = np.zeros_like(q)
    g = pr.gamma
    stochastic = policy is not None and np.ndim(policy) == 5
    # Every option moves at least 1 ft, so positions > pos are final when pos is swept.
    for pos in range(L - 1, -1, -1):
        for shape in pr.shapes:
            for w in range(w_n):
                for arm in (0, 1):
                    for a in range(3):
                        val = tim = 0.0
                        for prob, nxt, tau in option_outcomes(pr, (shape, w, pos, arm), a):
                            val += prob * (-discounted_cost(tau, g) + g**tau * v[nxt])
                            tim += prob * (tau + t[nxt])
                        q[shape, w, pos, arm, a] = val
                        qt[shape, w, pos, arm, a] = tim
                    qs, ts = q[shape, w, pos, arm], qt[shape, w, pos, arm]
                    if stochastic:
                        pi = policy[shape, w, pos, arm]
                        qa, ta = float(pi @ qs), float(pi @ ts)
                    else:
                        a_star = (
                            int(policy[shape, w, pos, arm])
                            if policy is not None
                            else int(np.argmax(q[shape, w, pos, arm]))
                        )
                        qa, ta = qs[a_star], ts[a_star]
                    v[shape, w, pos, arm] = (1 - epsilon) * qa + epsilon * qs.mean()
                    t[shape, w, pos, arm] = (1 - epsilon) * ta + epsilon * ts.mean()
    return q, v, t


def _start_mean(params: TransporterParams, arr: np.ndarray) -> float:
    return float(
        np.mean([arr[s, w, 0, 0] for s in params.shapes for w in range(params.max_weight + 1)])
    )


def transporter_value_iteration(params: TransporterParams | None = None) -> TransporterSolution:
    """Solve a Transporter configuration exactly.

    Parameters
    ----------
    params : TransporterParams, optional
        The configuration (the defaults when None).

    Returns
    -------
    TransporterSolution
        Optimal values, the greedy policy and the expected start return and time.
    """
    pr = params or TransporterParams()
    q, v, t = _sweep(pr, None)
    policy = np.argmax(q, axis=-1)
    return TransporterSolution(q, v, policy, _start_mean(pr, v), _start_mean(pr, t))


def transporter_slope_blind_policy(params: TransporterParams | None = None) -> np.ndarray:
    """Return the policy that is optimal if the slope were level floor (it ignores the slope).

    What an instructor oblivious to the slope says (thesis 5.1's "oblivious
    instructor"): the option boundaries stay where they are, only the slope's
    time and drop factors are taken to be 1.
    """
    pr = params or TransporterParams()
    flat = replace(pr, slope_time=(1.0, 1.0, 1.0), slope_drop=1.0)
    return transporter_value_iteration(flat).policy


def single_option_values(params: TransporterParams | None = None) -> np.ndarray:
    """Return the expected start return of each always-the-same-option policy."""
    pr = params or TransporterParams()
    shape = (3, pr.max_weight + 1, pr.length + 1, 2)
    return np.array(
        [transporter_policy_value(pr, np.full(shape, a, dtype=np.int64))[1] for a in range(3)]
    )


def transporter_policy_value(
    params: TransporterParams, policy: np.ndarray, epsilon: float = 0.0
) -> tuple[np.ndarray, float]:
    """Evaluate a deterministic (or epsilon-greedy) policy exactly.

    Parameters
    ----------
    params : TransporterParams
        The configuration.
    policy : numpy.ndarray
        Option per state, shaped ``[3, max_weight + 1, length + 1, 2]``.
    epsilon : float
        Evaluate the epsilon-greedy behaviour around ``policy`` (what an
        epsilon-greedy learner earns once it has learned ``policy``).

    Returns
    -------
    values : numpy.ndarray
        The policy's value of every state.
    start_value : float
        Its expected return from the start distribution.
    """
    _, v, _ = _sweep(params, policy, epsilon)
    return v, _start_mean(params, v)


def transporter_option_values(
    params: TransporterParams, policy: np.ndarray, epsilon: float = 0.0
) -> tuple[np.ndarray, float]:
    """Evaluate a stochastic (or epsilon-greedy around it) policy exactly, per option.

    Parameters
    ----------
    params : TransporterParams
        The configuration.
    policy : numpy.ndarray
        A distribution over the 3 options per state, shaped ``[3, max_weight + 1,
        length + 1, 2, 3]`` (a one-hot row is a deterministic choice; ties split).
    epsilon : float
        Evaluate the epsilon-greedy behaviour around ``policy``.

    Returns
    -------
    option_values : numpy.ndarray
        Per state and option, the value of taking the option once and following
        the behaviour after it (shaped as ``policy``).
    start_value : float
        The behaviour's expected return from the start distribution.
    """
    q, v, _ = _sweep(params, np.asarray(policy, dtype=np.float64), epsilon)
    return q, _start_mean(params, v)
