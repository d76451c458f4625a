"""The noise floor of the Transporter's strict convergence test (issue 24 item 2a).

A learner "converges" (``runner.convergence_episode``) when the trailing
100-episode moving average of the 50-run mean return stays within the band
(a third of the gap between the epsilon-greedy optimum and the best one-option
policy) from some episode to the end. This bench asks whether a learner that
already knows the optimal policy passes that test: it runs the value-iteration
optimal policy with the experiments' epsilon = 0.07 exploration through the
same environment kernels, 50 runs x 15,000 episodes, with the env seeds of
``transporter-confidence`` (the learner seed of its "IF balanced+relabel clean"
row for the exploration), and applies ``convergence_episode`` with the same
target and band. It also prints:

- the standard deviation of the 50-run mean's 100-episode windows, against the
  returns' own ``sd / sqrt(50 * 100)``;
- how far below the optimum a learner's mean may sit and still pass: the same
  curve shifted by -0.1 ... -0.5, and fixed policies worse than the optimum by a
  chosen amount (the optimal policy with the cheapest switches to a second-best
  option, valued exactly by the solver), each run through the environment;
- over ``--repeats`` independent sets of 50 runs (other seeds), how often each
  of them passes "converged from <= 2,000", how often it passes at all, and how
  often it passes "from <= 2,000" when only dips below the band count (the
  test is two-sided: a lucky stretch more than the band above the target
  counts as outside too).

    PYTHONPATH=. python bench/bench_transporter_band.py [--runs 50] [--episodes 15000]
        [--repeats 100]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from domains.solvers import transporter_policy_value, transporter_value_iteration
from mlnlite.instruct.experiments import get_experiment
from mlnlite.instruct.experiments.runner import convergence_episode, reference_line
from mlnlite.instruct.experiments.store import smooth

EXPERIMENT = "transporter-confidence"
ROW = "IF balanced+relabel clean z=0.1"
SHIFTS = (0.0, -0.1, -0.2, -0.3, -0.4, -0.5)
LOSSES = (0.1, 0.2, 0.3)


@numba.njit(cache=True)
def _run_policy(reset, step, p, state, env_rng, rng, policy, eps, n_ep, out):  # type: ignore[no-untyped-def]
    """Run ``policy`` (indexed by the state) epsilon-greedily; ``out[e]`` = return of episode e.

    The first episode starts from ``state`` as the experiments' loop does after
    ``env.reset(seed=...)``; exploration draws as ``_qkernels.explore``.
    """
    start = np.full(2, -1, dtype=np.int64)
    for e in range(n_ep):
        if e > 0:
            reset(state, p, env_rng, start)
        total = 0.0
        done = False
        while not done:
            a = policy[state[0], state[1], state[2], state[3]]
            if rng.random() < eps:
                a = min(int(rng.random() * 3), 2)
            r, _, done = step(state, a, p, env_rng)
            total += r
        out[e] = total


def policy_returns(exp, policy: np.ndarray, eps: float, runs: int, episodes: int,
                   row: int, base_seed: int | None = None) -> np.ndarray:  # fmt: skip
    """Return ``[runs, episodes]`` returns of ``policy`` with the experiment's seeds.

    ``base_seed`` replaces the experiment's seed (an independent set of runs).
    """
    if base_seed is not None:
        from dataclasses import replace

        exp = replace(exp, seed=base_seed)
    x = np.empty((runs, episodes))
    for i in range(runs):
        env_seed, seed = exp.seeds(i, row)
        env = exp.make_env()
        env.reset(seed=env_seed)
        base = env.unwrapped
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        k = base.kernels
        _run_policy(k.reset, k.step, k.params, base._state, base.np_random, rng,
                    policy, eps, episodes, x[i])  # fmt: skip
    return x


def worse_policy(params, sol, eps: float, loss: float) -> tuple[np.ndarray, float]:  # type: ignore[no-untyped-def]
    """Return the optimal policy with the cheapest second-best switches, about ``loss`` worse.

    States are switched to their second-best option in order of the (visit-free)
    gap in optimal values, smallest first, until the exact epsilon-greedy value
    has fallen by ``loss``; the value returned is the solver's.
    """
    _, opt = transporter_policy_value(params, sol.policy, eps)
    q = sol.q
    order2 = np.argsort(-q, axis=-1)
    gap = np.take_along_axis(q, order2[..., :1], -1) - np.take_along_axis(q, order2[..., 1:2], -1)
    gap = gap[..., 0]
    # Only reachable decision states (position < length) and shapes in use.
    idx = [s for s in np.ndindex(gap.shape) if s[2] < params.length and s[0] in params.shapes]
    idx.sort(key=lambda s: gap[s])
    pol = sol.policy.copy()
    lo, hi = 0, len(idx)
    # Bisection on the number of switched states (the loss grows with it, nearly monotone).
    while lo < hi:
        mid = (lo + hi) // 2
        trial = sol.policy.copy()
        for s in idx[:mid]:
            trial[s] = order2[s][1]
        if opt - transporter_policy_value(params, trial, eps)[1] < loss:
            lo = mid + 1
        else:
            hi = mid
    for s in idx[:lo]:
        pol[s] = order2[s][1]
    return pol, transporter_policy_value(params, pol, eps)[1]


def verdict(mean: np.ndarray, target: float, band: float) -> tuple[int | None, int, float]:
    """Return (convergence episode, windows outside after episode 2,000, lowest window there)."""
    conv = convergence_episode(mean, target, band)
    ma = smooth(mean, 100)[2000:]
    return conv, int(np.sum(np.abs(ma - target) > band)), float(ma.min())


def main() -> None:
    """Parse the command line, run and print."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--episodes", type=int, default=15000)
    ap.add_argument("--repeats", type=int, default=100,
                    help="independent sets of runs for the pass rates")  # fmt: skip
    a = ap.parse_args()
    exp = get_experiment(EXPERIMENT)
    row = next(j for j, ls in enumerate(exp.learners) if ls.label == ROW)
    eps = exp.learners[row].epsilon
    params = exp.make_env().params
    ref = reference_line(exp)
    target, band = float(ref["explore_value"]), float(ref["band"])
    sol = transporter_value_iteration(params)
    print(f"{EXPERIMENT}: target (optimal policy, eps {eps:g}) {target:.3f}, band {band:.3f} "
          f"(edge {target - band:.2f}); {a.runs} runs x {a.episodes} episodes; exploration "
          f"seeds of row {row} ({ROW})")  # fmt: skip
    t0 = time.process_time()
    x = policy_returns(exp, sol.policy, eps, a.runs, a.episodes, row)
    print(f"simulated in {time.process_time() - t0:.1f} s CPU")
    mean = x.mean(0)
    ma = smooth(mean, 100)
    tail = ma[2000:]
    sd_ep = float(x.std())
    win = mean[: a.episodes // 100 * 100].reshape(-1, 100).mean(1)
    print(f"optimal policy: mean return {x.mean():.3f} (exact {target:.3f}), one episode's "
          f"sd {sd_ep:.2f}; sd / sqrt(runs * 100) = {sd_ep / np.sqrt(a.runs * 100):.3f}")
    print(f"  sd of the 50-run mean's disjoint 100-episode windows {win.std(ddof=1):.3f}; "
          f"of the moving average after episode 2,000 {tail.std(ddof=1):.3f}; "
          f"its lowest {tail.min():.3f}, highest {tail.max():.3f}")
    print(f"{'curve':44s} {'mean 2k-15k':>11s} {'converged at':>12s} {'windows out':>11s} "
          f"{'lowest':>8s}")  # fmt: skip
    curves: list[tuple[str, float, np.ndarray]] = []
    for d in SHIFTS:
        curves.append((f"optimal policy, shifted by {d:+.1f}", d, mean + d))
    pols = [(f"fixed policy {loss:.1f} worse", loss, worse_policy(params, sol, eps, loss))
            for loss in LOSSES]  # fmt: skip
    for lab, _loss, (pol, val) in pols:
        xm = policy_returns(exp, pol, eps, a.runs, a.episodes, row).mean(0)
        curves.append((f"{lab} (exact {val:.3f})", target - val, xm))
    for lab, _, c in curves:
        conv, n_out, low = verdict(c, target, band)
        print(f"{lab:44s} {c[2000:].mean():11.3f} {conv if conv else 'never':>12} "
              f"{n_out:11d} {low:8.3f}")  # fmt: skip
    if a.repeats <= 0:
        return
    # Pass rates over independent sets of runs (other base seeds of the same experiment).
    t0 = time.process_time()
    pass2k = np.zeros(len(SHIFTS) + len(pols))
    passany = np.zeros_like(pass2k)
    below2k = np.zeros_like(pass2k)  # the test one-sided: only dips below the band count
    for r in range(a.repeats):
        m = policy_returns(exp, sol.policy, eps, a.runs, a.episodes, row, 1000 + r).mean(0)
        cs = [m + d for d in SHIFTS]
        for _lab, _loss, (pol, _val) in pols:
            cs.append(policy_returns(exp, pol, eps, a.runs, a.episodes, row, 1000 + r).mean(0))
        for k, c in enumerate(cs):
            conv = convergence_episode(c, target, band)
            passany[k] += conv is not None
            pass2k[k] += conv is not None and conv <= 2000
            below2k[k] += not np.any(smooth(c, 100)[1999:] < target - band)
    print(f"over {a.repeats} independent sets of {a.runs} runs "
          f"({time.process_time() - t0:.0f} s CPU): share passing")  # fmt: skip
    print(f"{'curve':44s} {'from <= 2,000':>13s} {'at all':>7s} "
          f"{'from <= 2,000, dips below only':>31s}")  # fmt: skip
    labels = [c[0] for c in curves]
    for k, lab in enumerate(labels):
        short = lab.split(" (exact")[0]
        print(f"{short:44s} {pass2k[k] / a.repeats:13.0%} {passany[k] / a.repeats:7.0%} "
              f"{below2k[k] / a.repeats:31.0%}")


if __name__ == "__main__":
    main()
