"""Value iteration in the Game's reduced (option) MDP of thesis 3.6.

The option MDP keeps only the agent, a known delayer and a known retriever:
its state is ``(have, agent, delayer, retriever, held, calm)`` where ``held``
(the delayer holds the agent) and ``calm`` (the retriever is benign while the
agent has the diamond) are the rules' hidden flags. The transition model below
is written from the rules in :mod:`domains.game`, independently of the
simulator's kernel; the tests check the two against each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from domains.game import _CHASE, _DOOR, _DX, _DY, _SLIP, _SX, _SY, GameEnv, _move, _toward
from mlnlite.errors import MLNValueError


@dataclass(frozen=True)
class GameSolution:
    """Optimal values of a Game option MDP.

    Attributes
    ----------
    v : numpy.ndarray
        ``v[have, ax, ay, dx, dy, rx, ry, held, calm]``: optimal discounted values.
    policy : numpy.ndarray
        The greedy move per state (same shape).
    steps : numpy.ndarray
        Expected steps to escape under ``policy`` (same shape).
    start_value : float
        Expected optimal value over the start distribution.
    start_steps : float
        Expected steps of the optimal policy over the start distribution.
    sweeps : int
        Sweeps value iteration took.
    """

    v: np.ndarray
    policy: np.ndarray
    steps: np.ndarray
    start_value: float
    start_steps: float
    sweeps: int


@numba.njit(cache=True)
def _backup(
    v: np.ndarray,
    have: int,
    ax: int,
    ay: int,
    dx: int,
    dy: int,
    rx: int,
    ry: int,
    held: int,
    calm: int,
    a: int,
    n: int,
    door: int,
    gx: int,
    gy: int,
    slip: float,
    c_del: float,
    c_ret: float,
    h_del: float,
    gamma: float,
    cost: float,
) -> float:
    """Return ``E[cost + gamma * v(s')]`` after move ``a`` (escaping ends with ``cost``)."""
    total = 0.0
    # Agent phase: up to 4 outcomes (probability, agent cell, have, held, calm).
    na_p = np.zeros(4)
    na_s = np.zeros((4, 5), dtype=np.int64)
    k = 0
    if held == 1:
        na_p[0], na_p[1] = h_del, 1.0 - h_del
        na_s[0, 0], na_s[0, 1], na_s[0, 2], na_s[0, 3], na_s[0, 4] = ax, ay, have, 0, calm
        na_s[1, 0], na_s[1, 1], na_s[1, 2], na_s[1, 3], na_s[1, 4] = ax, ay, have, 1, calm
        k = 2
    else:
        for d in range(4):
            pd = slip / 4.0 + (1.0 - slip if d == a else 0.0)
            if have == 1 and d == 1 and ax == n - 1 and ay == door:
                total += pd * cost  # escaped
                continue
            nx, ny = _move(ax, ay, d, n)
            hv, hd, cm = have, 0, calm
            if nx != ax or ny != ay:
                at_d = nx == dx and ny == dy
                at_r = nx == rx and ny == ry
                hunting = hv == 1 and cm == 0
                if not (at_r and not hunting):  # a benign retriever blocks the cell
                    if hv == 0 and nx == gx and ny == gy:
                        hv, cm = 1, 0
                    if at_d:
                        hd, cm = 1, 1
                    elif at_r and hunting:
                        hv, cm = 0, 1
                else:
                    nx, ny = ax, ay
            na_p[k] = pd
            na_s[k, 0], na_s[k, 1], na_s[k, 2], na_s[k, 3], na_s[k, 4] = nx, ny, hv, hd, cm
            k += 1
    for i in range(k):
        p0 = na_p[i]
        if p0 == 0.0:
            continue
        bx, by, hv0, hd0, cm0 = na_s[i, 0], na_s[i, 1], na_s[i, 2], na_s[i, 3], na_s[i, 4]
        # Delayer phase: chase with c_del, else one of 5 moves; stays while holding.
        for j in range(6):
            if hd0 == 1:
                if j > 0:
                    break
                p1, d1 = 1.0, 4
            elif j == 0:
                p1, d1 = c_del, _toward(dx, dy, bx, by)
            else:
                p1, d1 = (1.0 - c_del) / 5.0, j - 1
            if p1 == 0.0:
                continue
            ex, ey = _move(dx, dy, d1, n)
            hv1, hd1, cm1 = hv0, hd0, cm0
            if hd0 == 0 and ex == bx and ey == by and (ex != dx or ey != dy):
                hd1, cm1 = 1, 1
            # Retriever phase: chases only while the agent has the diamond and it is awake.
            chasing = hv1 == 1 and cm1 == 0
            for m in range(6):
                if m == 0:
                    if not chasing:
                        continue
                    p2, d2 = c_ret, _toward(rx, ry, bx, by)
                else:
                    p2, d2 = ((1.0 - c_ret) if chasing else 1.0) / 5.0, m - 1
                if p2 == 0.0:
                    continue
                fx, fy = _move(rx, ry, d2, n)
                hv2, cm2 = hv1, cm1
                if fx == bx and fy == by and (fx != rx or fy != ry):
                    if chasing:
                        hv2, cm2 = 0, 1
                    else:
                        fx, fy = rx, ry
                total += p0 * p1 * p2 * (cost + gamma * v[hv2, bx, by, ex, ey, fx, fy, hd1, cm2])
    return total


@numba.njit(cache=True)
def _sweep(
    v: np.ndarray,
    pol: np.ndarray,
    improve: bool,
    n: int,
    door: int,
    gx: int,
    gy: int,
    slip: float,
    c_del: float,
    c_ret: float,
    h_del: float,
    gamma: float,
    cost: float,
) -> float:
    delta = 0.0
    for have in range(2):
        for ax in range(n):
            for ay in range(n):
                for dx in range(n):
                    for dy in range(n):
                        for rx in range(n):
                            for ry in range(n):
                                for held in range(2):
                                    if held == 1 and (ax != dx or ay != dy):
                                        continue  # unreachable
                                    for calm in range(2):
                                        best, arg = -1e300, 0
                                        for a in range(4):
                                            if (
                                                not improve
                                                and a
                                                != pol[have, ax, ay, dx, dy, rx, ry, held, calm]
                                            ):
                                                continue
                                            q = _backup(
                                                v,
                                                have,
                                                ax,
                                                ay,
                                                dx,
                                                dy,
                                                rx,
                                                ry,
                                                held,
                                                calm,
                                                a,
                                                n,
                                                door,
                                                gx,
                                                gy,
                                                slip,
                                                c_del,
                                                c_ret,
                                                h_del,
                                                gamma,
                                                cost,
                                            )
                                            if q > best:
                                                best, arg = q, a
                                        old = v[have, ax, ay, dx, dy, rx, ry, held, calm]
                                        delta = max(delta, abs(best - old))
                                        v[have, ax, ay, dx, dy, rx, ry, held, calm] = best
                                        if improve:
                                            pol[have, ax, ay, dx, dy, rx, ry, held, calm] = arg
    return delta


def game_value_iteration(env: GameEnv, tol: float = 1e-6, max_sweeps: int = 5000) -> GameSolution:
    """Solve the option MDP of a Game whose roles are known.

    Parameters
    ----------
    env : GameEnv
        A Game with two adversaries and fixed roles ``(0, 1)`` (delayer,
        retriever), e.g. ``GameEnv(**option_mdp_kwargs())``, its CHASE and HOLD set.
    tol : float
        Stop when a sweep changes no value by more than this.
    max_sweeps : int
        Upper bound on sweeps (in-place Gauss-Seidel sweeps).

    Returns
    -------
    GameSolution
        Optimal values and policy; expected steps from the start distribution.
    """
    p = env.kernels.params
    if env.n_adversaries != 2 or tuple(p[10:12]) != (0.0, 1.0):
        raise MLNValueError(
            "game_value_iteration needs the option MDP: a Game with n_adversaries=2 and "
            "roles=(0, 1) (see domains.game.option_mdp_kwargs)."
        )
    if env.chase_given is None or env.hold_given is None:
        raise MLNValueError("game_value_iteration needs a Game with explicit 'chase' and 'hold'.")
    n, door = env.size, int(p[_DOOR])
    gx, gy, slip, g = int(p[_DX]), int(p[_DY]), float(p[_SLIP]), env.gamma
    c_del, c_ret, h_del = float(p[_CHASE]), float(p[_CHASE + 1]), float(p[_CHASE + 2])
    shape = (2, n, n, n, n, n, n, 2, 2)
    v = np.zeros(shape)
    pol = np.zeros(shape, dtype=np.int64)
    sweeps = 0
    for sweeps in range(1, max_sweeps + 1):  # noqa: B007
        if _sweep(v, pol, True, n, door, gx, gy, slip, c_del, c_ret, h_del, g, -1.0) <= tol:
            break
    steps = np.zeros(shape)
    for _ in range(max_sweeps):  # expected steps of the greedy policy: cost -1, no discount
        if _sweep(steps, pol, False, n, door, gx, gy, slip, c_del, c_ret, h_del, 1.0, -1.0) <= tol:
            break
    steps = -steps
    sx, sy = int(p[_SX]), int(p[_SY])
    cells = [(x, y) for y in range(n) for x in range(n) if (x, y) not in ((sx, sy), (gx, gy))]
    vals, stp = [], []
    for d in cells:
        for r in cells:
            if d != r:
                vals.append(v[0, sx, sy, d[0], d[1], r[0], r[1], 0, 0])
                stp.append(steps[0, sx, sy, d[0], d[1], r[0], r[1], 0, 0])
    return GameSolution(v, pol, steps, float(np.mean(vals)), float(np.mean(stp)), sweeps)
