"""Why Algorithm 1 cannot correct a wrong instructor on the Transporter: the exploration budget.

For one seeded run per instructor (clean, noisy p = 0.2, slope-blind; zeta 0.1,
15,000 episodes, the learners of ``transporter-confidence``), prints the exact
value of the learned (arbitrated, greedy) policy, the share of decisions made
in states where it differs from the optimal policy, and, in those states, how
many updates the optimal option has had against the scale-free rule's burn-in
(29): the Q-learner can only take a state over from the k-NN once both its
greedy option and the runner-up are past it.

    PYTHONPATH=. python bench/bench_transporter_confidence.py [--episodes N]
        [--rule evidence|scale-free|variance] [--neighbours agreement|fixed]
        [--advice-test balanced|greedy]

``--budget DIR`` instead prints the feedback budget of a finished
``transporter-human`` (or any Transporter) experiment directory: per learner
the instructions per run, the area under the curve and the instructions per
point of return gained over SMDP-Q, and writes ``DIR/budget.png``.
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np

from domains.solvers import transporter_policy_value, transporter_value_iteration
from mlnlite.instruct import SMDPQLearner
from mlnlite.instruct.experiments import get_experiment
from mlnlite.instruct.registry import make_controller, make_instructor


def diagnose(
    episodes: int, rule: str, neighbours: str = "agreement", advice_test: str = "balanced"
) -> None:
    """Print the wrong-state statistics of one run per instructor."""
    exp = get_experiment("transporter-confidence")
    env0 = exp.make_env()
    sol = transporter_value_iteration(env0.params)
    burn = 29
    print(f"rule {rule}, k {neighbours}, {episodes} episodes, one run (run 0) per instructor")
    print("instructor   policy value (greedy / eps)  decisions in wrong states  "
          "median updates of the optimal option there  share past the burn-in")  # fmt: skip
    for j, spec in enumerate(exp.learners):
        kw = spec.controller_kwargs
        if spec.instructor is None or kw.get("confidence", "scale-free") != rule:
            continue
        if kw.get("neighbours", "agreement") != neighbours:
            continue
        if rule == "evidence" and kw.get("advice_test", "balanced") != advice_test:
            continue  # session 8's rows (greedy test) or session 9's (balanced + relabel)
        env_seed, seed = exp.seeds(0, j)
        env = exp.make_env()
        L = SMDPQLearner(alpha=spec.alpha, epsilon=spec.epsilon, q_init=spec.q_init, seed=seed)
        ctl = make_controller(spec.controller, spec.controller_kwargs)
        ins = make_instructor(spec.instructor, env, spec.instructor_kwargs)
        t0 = time.perf_counter()
        L.fit(env, episodes, env_seed=env_seed, controller=ctl, instructor=ins)
        pol = np.zeros_like(sol.policy)
        wrong_visits = visits = 0
        n_opt = []
        n_ev = []  # the evidence rule's targets of the optimal option there (session 8)
        evidence = getattr(ctl, "_evs", (np.zeros((4, 1, 1)),))[0]
        proj = env0.projection()
        ev = []  # per wrong state: visits, the gap in optimal values, the best reachable z
        shrink = spec.alpha / (2.0 - spec.alpha)  # a constant-step estimate's variance / target's
        for s in itertools.product(*(range(k) for k in sol.policy.shape)):
            obs = np.array(s)
            a = L.act(obs)
            pol[s] = a
            _, var, counts = L.value_stats(obs)
            v = int(counts.sum())
            visits += v
            best = int(sol.policy[s])
            if v and a != best:
                wrong_visits += v
                n_opt.append(int(counts[best]))
                if evidence.shape[1] > 1:
                    n_ev.append(int(evidence[0, proj.key(obs), best]))
                gap = float(sol.q[s][best] - sol.q[s][a])
                # the targets' variance, from the running variance of the most-updated option
                top = int(np.argmax(counts))
                sigma2 = float(var[top]) / shrink if counts[top] >= burn else float("nan")
                z_inf = gap / np.sqrt(2.0 * shrink * sigma2) if sigma2 > 0 else float("inf")
                ev.append((v, gap, z_inf))
        g = transporter_policy_value(env0.params, pol)[1]
        e = transporter_policy_value(env0.params, pol, spec.epsilon)[1]
        past = float(np.mean(np.array(n_opt) >= burn)) if n_opt else float("nan")
        tag = spec.label.split()[-2]
        med = np.median(n_opt) if n_opt else 0.0
        secs = time.perf_counter() - t0
        print(f"{tag:12s} {g:8.2f} / {e:8.2f}              {wrong_visits / visits:6.1%}"
              f"                      {med:6.1f}"
              f"                               {past:6.1%}   ({secs:.1f} s)")  # fmt: skip
        _evidence(tag, ev, episodes, spec.epsilon, burn)
        if n_ev:
            print(f"  {tag}: evidence targets of the optimal option in the wrong states: "
                  f"median {np.median(n_ev):.1f}, >= 3 (the t test's minimum) in "
                  f"{np.mean(np.array(n_ev) >= 3):.0%}")  # fmt: skip
    print(f"optimum {sol.start_value:.2f} greedy, "
          f"{transporter_policy_value(env0.params, sol.policy, 0.07)[1]:.2f} with eps 0.07")


def _evidence(tag: str, ev: list[tuple[int, float, float]], episodes: int, eps: float,
              burn: int) -> None:
    """Print what evidence Q could have in the wrong states, weighted by their visits.

    Per wrong state: the tries of the optimal option that uniform exploration gives
    (``visits * eps / 3``) against the burn-in; the exploration share that would be
    needed to reach it in these ``episodes`` (``burn / visits``); and ``z_inf``, the
    gap in optimal values over the standard error a constant-step estimate keeps
    forever (``sqrt(2 alpha / (2 - alpha)) sigma``, sigma from the most-updated
    option's running variance): below 1.645 no number of updates makes the
    scale-free rule 95% sure at that alpha.
    """
    if not ev:
        return
    v = np.array([e[0] for e in ev], dtype=float)
    gap = np.array([e[1] for e in ev])
    z = np.array([e[2] for e in ev])
    w = v / v.sum()
    tries = v * eps / 3.0
    need = np.minimum(burn / v, 1.0)
    ok = np.isfinite(z)
    print(f"  {tag}: {len(ev)} wrong states; visits median {np.median(v):.0f} "
          f"(max {v.max():.0f}); optimal option's exploration tries, visit-weighted median "
          f"{_wmedian(tries, w):.1f}; exploration share needed for {burn} tries, "
          f"visit-weighted median {_wmedian(need, w):.0%}; gap, visit-weighted median "
          f"{_wmedian(gap, w):.2f}; z_inf >= 1.645 in {np.sum(w[ok] * (z[ok] >= 1.645)):.0%} "
          f"of the wrong visits (sigma known in {np.sum(w[ok]):.0%})")


def _wmedian(x: np.ndarray, w: np.ndarray) -> float:
    o = np.argsort(x)
    c = np.cumsum(w[o])
    return float(x[o][np.searchsorted(c, 0.5 * c[-1])])


def budget(out: Path) -> None:
    """Print the feedback budget of an experiment directory and plot it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mlnlite.instruct.experiments import summarize

    rows = summarize(out)
    base = next(r for r in rows if r["instructions"] == 0)
    print(f"{'learner':24s} {'instr/run':>9s} {'AUC':>8s} {'gain':>7s} {'instr per point':>15s}")
    pts = []
    for r in rows:
        gain = r["auc"] - base["auc"]
        per = r["instructions"] / gain if r["instructions"] and gain > 0 else float("nan")
        n_i = r["instructions"]
        print(f"{r['learner']:24s} {n_i:9.0f} {r['auc']:8.2f} {gain:7.2f} {per:15.1f}")
        if r["instructions"]:
            pts.append((r["learner"], r["instructions"], gain))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for family, marker in (("IF", "o"), ("PolicyShaping", "s"), ("TAMER+RL", "^")):
        mine = [p for p in pts if p[0].split()[0] == family]
        ax.scatter([p[1] for p in mine], [p[2] for p in mine], marker=marker, label=family)
        for lab, x, y in mine:
            ax.annotate(lab.split(maxsplit=1)[1] if " " in lab else lab, (x, y), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")  # fmt: skip
    ax.set_xlabel("instructions per run")
    ax.set_ylabel("mean return over all episodes, minus SMDP-Q's")
    ax.set_title("Feedback budget: return gained for the instructions used")
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(out / "budget.png", dpi=120)
    print(f"plot: {out / 'budget.png'}")


def main() -> None:
    """Parse the command line and run."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=15000)
    ap.add_argument("--rule", default="evidence", choices=("evidence", "scale-free", "variance"))
    ap.add_argument("--neighbours", default="agreement", choices=("agreement", "fixed"),
                    help="the k-NN's k: from the instructor's self-agreement, or the thesis's 3")
    ap.add_argument("--budget", type=Path, help="an experiment directory to summarise")
    ap.add_argument("--advice-test", default="balanced", choices=("balanced", "greedy"),
                    help="the evidence rule's test of the advice: session 9's or session 8's")
    a = ap.parse_args()
    if a.budget is not None:
        budget(a.budget)
    else:
        diagnose(a.episodes, a.rule, a.neighbours, a.advice_test)


if __name__ == "__main__":
    main()
