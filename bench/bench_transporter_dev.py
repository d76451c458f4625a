"""Reduced-scale development of Algorithm 1 (Transporter): policy values and the loss by branch.

Two measurements, on the seeds of ``transporter-confidence``'s "scale-free+agreement"
rows (learners 7-9: clean, noisy p = 0.2, slope-blind teacher; zeta 0.1), with the
default rule overlaid by ``--variant`` (a JSON dict of ``Algorithm1`` keywords):

``values`` (default): per run, the exact value under epsilon = 0.07 of the learned
(greedy-by-the-rule) policy at episodes 1k / 2k / 3k / 5k / 10k / 15k, by the solver.
Returns at 10 runs have a noise of about 0.07-0.3 per stretch, too much to see gains
of 0.1; the values do not carry the episodes' sampling noise. With ``--against TAG``
it prints the paired difference from an earlier run saved under ``TAG``.

``decompose``: the loss of the learned policy (clean teacher) split by the branch of
Algorithm 1 that chooses its option in each state, by the performance-difference
identity with exact visit counts: ``V*_eps - V_eps = sum_s d(s) (1 - eps) (Q*_eps(s,
o*) - Q*_eps(s, pi(s)))``, ``Q*_eps`` the option values of the exploring optimum and
``d`` the expected visits per episode of the learned policy under exploration. The
branches: the evidence shows an option best; the k-NN is confident and followed; the
balanced test executes another option; the evidence fallback (every option tried);
Q's greedy option (some option untried). It also values static counterfactuals: the
same learned state with one branch's choice replaced.

Inspecting a learner never draws from its own generator (``act`` would: its exploration
draw), so the inspection leaves the run's random stream alone; the decomposition reads
copies of the controller's caches.

    PYTHONPATH=. python bench/bench_transporter_dev.py [values|decompose]
        [--variant JSON] [--runs 10] [--tag NAME] [--against NAME] [--workers 2]
"""

from __future__ import annotations

import argparse
import copy
import itertools
import json
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from domains.solvers import (
    transporter_option_values,
    transporter_policy_value,
    transporter_value_iteration,
)
from domains.transporter import option_outcomes
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct.arbitration import (
    _model_query,
    evidence_argmax_tried,
    evidence_best,
    evidence_test,
)
from mlnlite.instruct.experiments import get_experiment
from mlnlite.instruct.experiments.definitions import SESSION11_RULE
from mlnlite.instruct.registry import make_controller, make_instructor

EPS = 0.07
CHECKPOINTS = (1000, 2000, 3000, 5000, 10000, 15000)
ROWS = {7: "clean", 8: "noisy", 9: "slope-blind"}
OUT = Path("/tmp/bench_transporter_dev")
EXP = get_experiment("transporter-confidence")
PARAMS = EXP.make_env().params
SOL = transporter_value_iteration(PARAMS)
STATES = [
    s
    for s in itertools.product(range(3), range(PARAMS.max_weight + 1), range(PARAMS.length), (0, 1))
]


def _learner(row: int, run: int, variant: dict) -> tuple:
    spec = EXP.learners[row]
    kw = {**spec.controller_kwargs, **SESSION11_RULE, **variant}  # the default rule, overlaid
    env_seed, seed = EXP.seeds(run, row)
    env = EXP.make_env()
    learner = SMDPQLearner(alpha=spec.alpha, epsilon=spec.epsilon, q_init=spec.q_init, seed=seed)
    ctl = make_controller(spec.controller, kw)
    return (
        env,
        env_seed,
        learner,
        ctl,
        make_instructor(spec.instructor, env, spec.instructor_kwargs),
    )


def _checkpointed(row: int, run: int, variant: dict, checkpoints, inspect):
    """Run one learner, calling ``inspect(learner, controller)`` at each checkpoint."""
    env, env_seed, L, ctl, ins = _learner(row, run, variant)
    out, done = [], 0
    for c in checkpoints:
        if done == 0:
            L.fit(env, c, env_seed=env_seed, controller=ctl, instructor=ins)
        else:
            L.partial_fit(env, c - done)
        done = c
        saved, L._rng = L._rng, np.random.default_rng(12345)  # never the run's own stream
        try:
            out.append(inspect(L, ctl))
        finally:
            L._rng = saved
    return out, np.asarray(L.history_["return"])


def _policy_value(L, ctl) -> float:
    pol = np.zeros_like(SOL.policy)
    for s in STATES:
        pol[s] = L.act(np.array(s))
    return transporter_policy_value(PARAMS, pol, EPS)[1]


def _values_job(args):
    row, run, variant = args
    vals, ret = _checkpointed(row, run, variant, CHECKPOINTS, _policy_value)
    return row, run, np.array(vals), ret


# ------------------------------------------------------------------ decomposition
_OUTCOMES = {s: [option_outcomes(PARAMS, s, a) for a in range(3)] for s in STATES}
_STARTS = [(sh, w, 0, 0) for sh in PARAMS.shapes for w in range(PARAMS.max_weight + 1)]


def _evaluate(pi: dict) -> tuple[np.ndarray, float]:
    """Return the option values and start value of eps-greedy around ``pi[s]`` (distributions)."""
    probs = np.zeros((*SOL.policy.shape, 3))
    for s in STATES:
        probs[s] = pi[s]
    return transporter_option_values(PARAMS, probs, EPS)


def _visits(pi: dict) -> dict:
    d = dict.fromkeys(STATES, 0.0)
    for s in _STARTS:
        d[s] += 1.0 / len(_STARTS)
    for pos in range(PARAMS.length):
        for s in STATES:
            if s[2] != pos or d[s] == 0.0:
                continue
            w = (1 - EPS) * pi[s] + EPS / 3
            for a in range(3):
                for p, n, _ in _OUTCOMES[s][a]:
                    if n[2] < PARAMS.length:
                        d[n] += d[s] * w[a] * p
    return d


_OPT = {s: np.eye(3)[int(SOL.policy[s])] for s in STATES}
_QOPT, V_OPT = _evaluate(_OPT)
BRANCHES = ("shown best", "model", "test", "fallback evidence", "fallback Q")


def _decompose(L, ctl) -> dict:
    ev, tq = ctl._evs[0], ctl._evs[4]
    kn, rl = copy.deepcopy(ctl.model_.kernel_state()), copy.deepcopy(ctl._rl)  # caches only
    D = L.instructions_
    n = len(D)
    ds_s, ds_o = D.states[:n], D.options[:n]
    own = set(map(tuple, ds_s.tolist()))
    proj = EXP.make_env().projection()
    cthresh = ctl._par[0]
    pi, branch, knn = {}, {}, {}
    for s in STATES:
        obs = np.array(s, dtype=np.int64)
        key = proj.key(obs)
        g = evidence_best(ev, key, tq)
        pred, conf, _ = _model_query(kn, rl, ctl._par, obs, key, ds_s, ds_o, n)
        knn[s] = int(pred)
        if g >= 0:
            pi[s], branch[s] = np.eye(3)[g], "shown best"
        elif pred >= 0 and conf > cthresh:
            t = evidence_test(ev, key, pred, tq)
            if t >= 0 and t != pred:
                pi[s], branch[s] = np.eye(3)[t], "test"
            else:
                pi[s], branch[s] = np.eye(3)[pred], "model"
        elif evidence_argmax_tried(ev, key) >= 0:
            pi[s], branch[s] = np.eye(3)[evidence_argmax_tried(ev, key)], "fallback evidence"
        else:
            r = L._lookup(obs)
            qrow = np.full(3, L.q_init) if r < 0 else L.q_[r]
            m = qrow == qrow.max()
            pi[s], branch[s] = m / m.sum(), "fallback Q"
    _, value = _evaluate(pi)
    d = _visits(pi)
    loss = dict.fromkeys(BRANCHES, 0.0)
    at_own = dict.fromkeys(BRANCHES, 0.0)
    for s in STATES:
        x = d[s] * (1 - EPS) * float(_QOPT[s] @ (_OPT[s] - pi[s]))
        loss[branch[s]] += x
        if s in own:
            at_own[branch[s]] += x

    def cf(replace):
        p2 = {s: replace(s) if replace(s) is not None else pi[s] for s in STATES}
        return _evaluate(p2)[1] - value

    return {
        "value": value,
        "loss": loss,
        "loss at instructed states": at_own,
        "counterfactual: k-NN's option where Q's greedy one is taken": cf(
            lambda s: np.eye(3)[knn[s]] if branch[s] == "fallback Q" and knn[s] >= 0 else None
        ),
        "counterfactual: the advice where the test overrules it": cf(
            lambda s: np.eye(3)[knn[s]] if branch[s] == "test" else None
        ),
        "counterfactual: the advice where the test overrules it, instructed states": cf(
            lambda s: np.eye(3)[knn[s]] if branch[s] == "test" and s in own else None
        ),
    }


def _decompose_job(args):
    run, variant = args
    return _checkpointed(7, run, variant, CHECKPOINTS[:4], _decompose)[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mode", nargs="?", default="values", choices=("values", "decompose"))
    ap.add_argument("--variant", default="{}", help="JSON dict of Algorithm1 keywords")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tag", default=None, help="save the values under this name")
    ap.add_argument("--against", default=None, help="paired difference from a saved tag")
    a = ap.parse_args()
    variant = json.loads(a.variant)
    t0 = time.perf_counter()
    print(f"variant {variant or 'the default'}; {a.runs} runs x 15,000 episodes; "
          f"exploring optimum {V_OPT:.3f}")  # fmt: skip
    if a.mode == "decompose":
        with Pool(a.workers) as pool:
            outs = pool.map(_decompose_job, [(r, variant) for r in range(a.runs)])
        for i, c in enumerate(CHECKPOINTS[:4]):
            rs = [o[i] for o in outs]
            v = np.array([x["value"] for x in rs])
            se = v.std(ddof=1) / np.sqrt(len(v))
            print(
                f"episode {c}: policy value {v.mean():.3f} +- {se:.3f}"
                f" (loss {V_OPT - v.mean():.3f})"
            )
            for k in ("loss", "loss at instructed states"):
                print(
                    f"  {k}: "
                    + ", ".join(f"{b} {np.mean([x[k][b] for x in rs]):.3f}" for b in BRANCHES)
                )
            for k in rs[0]:
                if k.startswith("counterfactual"):
                    dv = np.array([x[k] for x in rs])
                    print(f"  {k}: {dv.mean():+.3f} +- {dv.std(ddof=1) / np.sqrt(len(dv)):.3f}")
    else:
        jobs = [(j, r, variant) for j in ROWS for r in range(a.runs)]
        with Pool(a.workers) as pool:
            outs = pool.map(_values_job, jobs)
        res = {}
        for j, lab in ROWS.items():
            V = np.array([o[2] for o in outs if o[0] == j])
            R = np.array([o[3] for o in outs if o[0] == j])
            res[f"{j}/val"], res[f"{j}/ret"] = V, R
            print(f"{lab:12s} value at " + " / ".join(f"{c // 1000}k" for c in CHECKPOINTS) + ": "
                  + " ".join(f"{x:.3f}" for x in V.mean(0))
                  + f"; returns 2k-5k {R[:, 2000:5000].mean():.2f}"
                  + f", last 10% {R[:, -1500:].mean():.2f}")  # fmt: skip
        OUT.mkdir(parents=True, exist_ok=True)
        if a.tag:
            np.savez(OUT / f"{a.tag}.npz", **res)
        if a.against:
            base = np.load(OUT / f"{a.against}.npz")
            for j, lab in ROWS.items():
                dv = res[f"{j}/val"] - base[f"{j}/val"]
                m, se = dv.mean(0), dv.std(0, ddof=1) / np.sqrt(dv.shape[0])
                print(f"{lab:12s} paired value difference from {a.against}: "
                      + " ".join(f"{c // 1000}k {x:+.3f} ({y:.3f})"
                                 for c, x, y in zip(CHECKPOINTS, m, se, strict=True)))  # fmt: skip
    print(f"{time.perf_counter() - t0:.0f} s wall")


if __name__ == "__main__":
    main()
