"""Lifted inference on smokers-friends: exact lifted marginals vs grounding, lifted BP vs ground BP.

Run: ``.venv/bin/python bench/bench_lifted.py`` (``--quick`` for 10^2..10^4 only).

The model is the issue's smokers-friends: ``1.1 Friends(x, y) ^ Smokes(x) =>
Smokes(y)``, ``1.5 Smokes(x) => Cancer(x)``, Friends open-world (summed out),
query Smokes and Cancer, evidence: every tenth person smokes. Printed:

1. exact lifted marginals (the front door, ``lifted="on"``: evidence indexing,
   liftability check, cell decomposition) at 10^2..10^6 people, against the
   ground network's size (n^2 + n clauses) and the grounder's time where the
   grounding fits (up to 1,000 people);
2. (``--agreement 20``) exact lifted marginals against MC-SAT on random FO^2 models
   at 100 people, within MC-SAT's sampling error;
3. lifted BP (colour passing + counting BP) against the same BP without
   compression and against MC-SAT (2 chains x 200 samples), as the domain grows,
   each with its largest error against the exact lifted marginals. Two models:
   the issue's, and the same with a ``-1 Friends(x, y)`` prior (sparse friendships,
   where loopy BP is accurate).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from mlnlite.grounding import ground
from mlnlite.inference import ChainOptions, infer_marginals, marginals
from mlnlite.inference.lifted import NotLiftableError, lift, lifted_bp, lifted_marginals
from mlnlite.io import parse_mln
from mlnlite.logic.database import Database

MODEL = """person = {P0}
Friends(person, person)
Smokes(person)
Cancer(person)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
"""


def smokers(n: int, prior: float | None = None) -> tuple[object, Database]:
    """Return the model over ``n`` people and evidence that every tenth person smokes.

    The type is built directly: the .db reader is quadratic in the size of an
    enumerated type (10^5 people take minutes to read).
    """
    mln = parse_mln(MODEL + (f"{prior} Friends(x, y)\n" if prior is not None else ""))
    mln.types["person"] = tuple(f"P{i}" for i in range(n))
    db = Database()
    for i in range(0, n, 10):
        db.set("Smokes", (f"P{i}",), 1.0)
    return mln, db


def lifted_table(sizes: list[int], ground_upto: int) -> None:
    print("\n## exact lifted marginals vs grounding (smokers-friends, query Smokes, Cancer)")
    print("| people | lifted marginals (s) | terms | P(Smokes) unknown | ground clauses "
          "| grounding (s) |")
    print("|---|---|---|---|---|---|")
    for n in sizes:
        mln, db = smokers(n)
        t0 = time.perf_counter()
        ans = infer_marginals(mln, db, ["Smokes", "Cancer"], open_world=["Friends"],
                              lifted="on")
        t_lift = time.perf_counter() - t0
        lm = ans.lifted
        p_unknown = float(lm.per_constant("Smokes")[1])
        ground_s = "-"
        if n <= ground_upto:
            t1 = time.perf_counter()
            net = ground(mln, db, query=["Smokes", "Cancer"], open_world=["Friends"])
            ground_s = f"{time.perf_counter() - t1:.2f} ({net.n_clauses:,} clauses)"
        print(f"| {n:,} | **{t_lift:.3f}** | {lm.stats['terms']:,} | {p_unknown:.6f} "
              f"| {n * n + n:,} | {ground_s} |", flush=True)


def bp_table(sizes: list[int], prior: float | None) -> None:
    name = "issue's model" if prior is None else f"with a {prior} Friends prior"
    print(f"\n## lifted BP vs ground BP vs MC-SAT ({name}; query Smokes, Cancer, Friends)")
    print("| people | atoms | grounding (s) | lifted BP (s) | colours | ground BP (s) "
          "| MC-SAT 2x200 samples (s) | max error: lifted BP / ground BP / MC-SAT |")
    print("|---|---|---|---|---|---|---|---|")
    q = ["Smokes", "Cancer", "Friends"]
    for n in sizes:
        mln, db = smokers(n, prior)
        exact = dict(lifted_marginals(lift(mln, db, q)).rows())
        t0 = time.perf_counter()
        net = ground(mln, db, query=q)
        t_ground = time.perf_counter() - t0
        ref = np.array([exact[net.atom_name(i)] for i in range(net.n_atoms)])
        t0 = time.perf_counter()
        lb = lifted_bp(net)
        t_lbp = time.perf_counter() - t0
        t0 = time.perf_counter()
        gb = lifted_bp(net, compress=False)
        t_gbp = time.perf_counter() - t0
        t0 = time.perf_counter()
        ms = marginals(net, "mcsat", chains=ChainOptions(chains=2, samples=200, burn_in=50),
                       seed=0)
        t_ms = time.perf_counter() - t0
        errs = [float(np.max(np.abs(m.probabilities - ref))) for m in (lb, gb, ms)]
        print(f"| {n} | {net.n_atoms:,} | {t_ground:.2f} | **{t_lbp:.3f}** "
              f"| {lb.stats['atom_colours']} | {t_gbp:.3f} | {t_ms:.2f} "
              f"| {errs[0]:.4f} / {errs[1]:.4f} / {errs[2]:.4f} |", flush=True)


# FO^2 formulas for the agreement run; the coupling ones get small weights, since at 100
# people each person is in 99 pairs (with large ones MC-SAT cannot mix, see RESULTS).
UNARY_FORMULAS = ["Smokes(x) => Cancer(x)", "Smokes(x)", "Cancer(x)", "Smokes(x) v Cancer(x)",
                  "Friends(x, x)"]
PAIR_FORMULAS = ["Friends(x, y) ^ Smokes(x) => Smokes(y)", "Friends(x, y) => Friends(y, x)",
                 "Friends(x, y) ^ Cancer(x) => Cancer(y)", "Friends(x, y) v Smokes(y)",
                 "Friends(x, y)", "Smokes(x) ^ Cancer(y) => Friends(x, y)"]


def random_model(rng: np.random.Generator, n: int) -> tuple[object, Database]:
    """Return a random FO^2 model over Smokes, Cancer, Friends and random unary evidence."""
    lines = [f"{rng.uniform(-1.5, 1.5):.2f} {f}"
             for f in rng.choice(UNARY_FORMULAS, size=rng.integers(1, 4), replace=False)]
    lines += [f"{rng.uniform(-0.05, 0.05) if f != 'Friends(x, y)' else rng.uniform(-1, 0):.3f} {f}"
              for f in rng.choice(PAIR_FORMULAS, size=rng.integers(1, 4), replace=False)]
    mln = parse_mln(MODEL.split("1.5")[0] + "\n".join(lines) + "\n")
    mln.types["person"] = tuple(f"P{i}" for i in range(n))
    db = Database()
    for i in rng.choice(n, size=n // 10, replace=False):
        db.set(str(rng.choice(["Smokes", "Cancer"])), (f"P{i}",), float(rng.integers(0, 2)))
    return mln, db


def agreement_table(n_models: int, n: int) -> None:
    print(f"\n## exact lifted vs MC-SAT on {n_models} random FO^2 models at {n} people "
          "(query Smokes, Cancer; Friends open-world, hidden)")
    print("| model | formulas | MC-SAT (s) | max atom error | max error of a group mean "
          "| 5 SE bound (effective size 100) |")
    print("|---|---|---|---|---|---|")
    rng = np.random.default_rng(2026)
    worst = 0.0
    k, refused = 0, 0
    while k < n_models:
        mln, db = random_model(rng, n)
        q = ["Smokes", "Cancer"]
        try:
            exact = lifted_marginals(lift(mln, db, q, open_world=["Friends"]))
        except NotLiftableError as err:
            refused += 1
            print(f"| - | {len(mln.formulas)} | refused: {err.message} | | | |", flush=True)
            continue
        t0 = time.perf_counter()
        ans = infer_marginals(mln, db, q, open_world=["Friends"], lifted="off", seed=k,
                              chains=ChainOptions(chains=2, samples=300, burn_in=50))
        t_ms = time.perf_counter() - t0
        from mlnlite.grounding.network import query_values

        errs, groups = [], {}
        bound_ok = True
        for atom, p in query_values(ans.network, ans.marginals.probabilities):
            name, _, arg = atom.partition("(")
            ref = exact.probability(name, (arg.rstrip(")"),))
            errs.append(abs(p - ref))
            bound_ok &= abs(p - ref) < 5 * np.sqrt(max(ref * (1 - ref), 0.01) / 100)
            groups.setdefault((name, round(ref, 9)), []).append(p - ref)
        group_err = max(abs(float(np.mean(v))) for v in groups.values())
        worst = max(worst, max(errs))
        print(f"| {k} | {len(mln.formulas)} | {t_ms:.1f} | {max(errs):.4f} | {group_err:.4f} "
              f"| {'within' if bound_ok else '**outside**'} |", flush=True)
        k += 1
    print(f"largest atom error over the {n_models} models: {worst:.4f} ({refused} models "
          "refused as too many cell-count vectors, not counted)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10^2..10^4 people only")
    parser.add_argument("--agreement", type=int, default=0, metavar="MODELS",
                        help="only: exact lifted vs MC-SAT on this many random models at 100")
    args = parser.parse_args()
    if args.agreement:
        agreement_table(args.agreement, 100)
        return
    print(f"load average {os.getloadavg()[0]:.1f} at start")
    sizes = [100, 1000, 10_000] if args.quick else [100, 1000, 10_000, 100_000, 1_000_000]
    # The first call compiles nothing but imports scipy and numba: keep it out of the table.
    infer_marginals(*smokers(10), ["Smokes"], open_world=["Friends"], lifted="on")
    lifted_table(sizes, ground_upto=1000)
    bp_sizes = [10, 30, 100] if args.quick else [10, 30, 100, 300]
    for prior in (None, -1.0):
        bp_table(bp_sizes, prior)
    print(f"\nload average {os.getloadavg()[0]:.1f} at end")


if __name__ == "__main__":
    main()
