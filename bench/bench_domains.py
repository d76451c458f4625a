"""Environment steps per second per domain, and SMDP Q-learner updates per second.

Run: ``.venv/bin/python bench/bench_domains.py`` (about a minute). Three figures per
domain: steps/s through the Gymnasium API (``env.step`` with random options),
steps/s of the compiled dynamics alone, and Q-learning updates/s of
``SMDPQLearner.fit`` on the compiled path and through ``env.step``.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from domains.game import GameEnv, option_mdp_kwargs
from domains.sorter import SorterEnv
from domains.transporter import TransporterEnv
from mlnlite.instruct import SMDPQLearner

DOMAINS = {
    "Transporter": (TransporterEnv, {}),
    "Game (8 adversaries)": (GameEnv, {}),
    "Game option MDP": (GameEnv, option_mdp_kwargs()),
    "Sorter (random starts)": (SorterEnv, {"random_start": True}),
}


def gym_steps_per_s(env, seconds: float = 1.5) -> float:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    n, t0 = 0, time.perf_counter()
    actions = rng.integers(0, env.action_space.n, 100_000)
    while time.perf_counter() - t0 < seconds:
        for a in actions[:2000]:
            _, _, term, trunc, _ = env.step(int(a))
            n += 1
            if term or trunc:
                env.reset()
    return n / (time.perf_counter() - t0)


@numba.njit(cache=False)
def _raw(reset_k, step_k, p, state, rng, start, actions):
    reset_k(state, p, rng, start)
    k = 0
    for a in actions:
        _, _, term = step_k(state, a, p, rng)
        k += 1
        if term or k >= 200:
            reset_k(state, p, rng, start)
            k = 0
    return actions.shape[0]


def kernel_steps_per_s(env, n: int = 2_000_000) -> float:
    kern = env.kernels
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, env.action_space.n, n)
    start = np.full(7, -1, dtype=np.int64)
    _raw(kern.reset, kern.step, kern.params, env.state, rng, start, actions[:10])  # compile
    t0 = time.perf_counter()
    _raw(kern.reset, kern.step, kern.params, env.state, rng, start, actions)
    return n / (time.perf_counter() - t0)


def q_updates_per_s(make, kwargs, episodes: int, compiled: bool = True) -> float:
    SMDPQLearner(seed=0).fit(make(**kwargs), 5, compiled=compiled)  # compile
    t0 = time.perf_counter()
    q = SMDPQLearner(seed=1).fit(make(**kwargs), episodes, compiled=compiled)
    return q.history_["steps"].sum() / (time.perf_counter() - t0)


def main() -> None:
    print(
        f"{'domain':24s} {'gym env.step/s':>15s} {'kernel steps/s':>15s} "
        f"{'Q upd/s compiled':>17s} {'Q upd/s env.step':>17s}"
    )
    for name, (make, kwargs) in DOMAINS.items():
        g = gym_steps_per_s(make(**kwargs))
        k = kernel_steps_per_s(make(**kwargs))
        qc = q_updates_per_s(make, kwargs, 20000)
        qp = q_updates_per_s(make, kwargs, 300, compiled=False)
        print(f"{name:24s} {g:15,.0f} {k:15,.0f} {qc:17,.0f} {qp:17,.0f}")


if __name__ == "__main__":
    main()
