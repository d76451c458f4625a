"""Exact optimum of the deterministic Sorter task by dynamic programming over its state graph."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from domains.sorter import SorterEnv, step_kernel


@dataclass(frozen=True)
class SorterSolution:
    """The optimal behaviour from one Sorter start.

    Attributes
    ----------
    value : float
        Optimal discounted return from the start.
    plan : tuple of int
        The actions of an optimal episode (greedy in the optimal values).
    n_states : int
        Number of states reachable from the start.
    min_steps : int
        Fewest actions that put every object into a basket of its colour.
    """

    value: float
    plan: tuple[int, ...]
    n_states: int
    min_steps: int


def _successors(
    env: SorterEnv, s: tuple[int, ...]
) -> list[tuple[float, int, bool, tuple[int, ...]]]:
    out = []
    rng = np.random.default_rng(0)  # the task is deterministic: the kernel never draws
    for a in range(8):
        st = np.array(s, dtype=np.int64)
        r, tau, done = step_kernel(st, a, env.kernels.params, rng)
        out.append((float(r), int(tau), bool(done), tuple(int(v) for v in st)))
    return out


def sorter_optimum(
    env: SorterEnv, start: np.ndarray | tuple[int, ...] | None = None, tol: float = 1e-12
) -> SorterSolution:
    """Solve the Sorter exactly from a start state.

    Parameters
    ----------
    env : SorterEnv
        The configured domain (its rewards and discount are used).
    start : array-like, optional
        The start observation; the env's default start when None.
    tol : float
        Value iteration stops when no value changes by more than this.

    Returns
    -------
    SorterSolution
        The optimal value, an optimal plan and the fewest actions to sort correctly.
    """
    if start is None:
        start, _ = env.reset(seed=0)
    s0 = tuple(int(v) for v in start)
    index: dict[tuple[int, ...], int] = {s0: 0}
    states = [s0]
    succ: list[list[tuple[float, int, bool, int]]] = []
    queue = deque([s0])
    while queue:
        s = queue.popleft()
        row = []
        for r, tau, done, nxt in _successors(env, s):
            if nxt not in index:
                index[nxt] = len(states)
                states.append(nxt)
                if not done:
                    queue.append(nxt)
            row.append((r, tau, done, index[nxt]))
        succ.append(row)
    n = len(states)
    g = env.gamma
    v = np.zeros(n)
    while True:  # value iteration: rewards are bounded and gamma < 1 or the task is proper
        delta = 0.0
        for i, row in enumerate(succ):
            best = max(r + (0.0 if d else g**tau * v[j]) for r, tau, d, j in row)
            delta = max(delta, abs(best - v[i]))
            v[i] = best
        if delta <= tol:
            break
    plan, i = [], 0
    for _ in range(10 * n):
        row = succ[i]
        q = [r + (0.0 if d else g**tau * v[j]) for r, tau, d, j in row]
        a = int(np.argmax(q))
        plan.append(a)
        if row[a][2]:
            break
        i = row[a][3]
    return SorterSolution(float(v[0]), tuple(plan), n, _min_correct_steps(env, succ, states))


def _min_correct_steps(
    env: SorterEnv, succ: list[list[tuple[float, int, bool, int]]], states: list[tuple[int, ...]]
) -> int:
    """Breadth-first search for the fewest actions when only correct drops are allowed."""
    match = float(env.kernels.params[4])
    dist = {0: 0}
    queue = deque([0])
    while queue:
        i = queue.popleft()
        for a, (r, _tau, done, j) in enumerate(succ[i]):
            if a == 1 and r != match and states[j] != states[i]:
                continue  # a wrong drop
            if done:
                return dist[i] + 1
            if j not in dist:
                dist[j] = dist[i] + 1
                queue.append(j)
    return -1
