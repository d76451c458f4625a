"""Inference benchmark: ``.venv/bin/python bench/bench_inference.py [--quick]``.

On Tuffy's samples (``../shared/benchdata/tuffy-samples/samples/{cse,class,rc1000}``)
it grounds, then prints per MAP solver the cost (plain sum of violated soft
weights, see GroundNetwork.cost), lower bound, gap, seconds and peak RSS, and
MC-SAT seconds per 1,000 samples, next to the reference figures of
``docs/BENCHMARKS.md``. Without the grounder or ``../shared`` it says so, and
measures the kernels on a random network of cse's size instead.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import psutil

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference import map_state, marginals

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT.parent / "shared" / "benchdata" / "tuffy-samples" / "samples"
REFERENCE = {
    "cse": "Alchemy MWS 17,730.2 plain (3080.9 printed) in 17 s; Tuffy 17,508.5 plain "
    "(2859.2 printed) in 3 m 29 s; all-false 18,141.1; Alchemy MC-SAT 1,000 samples 38 s",
    "class": "Tuffy 5,141.2 plain in 12.9 s; all-false 9,173.0",
    "rc1000": "unsatisfiable (Alchemy breaks 81,624 hard clauses, Tuffy 10,800)",
}
QUERY = {"cse": ["advisedBy"], "class": None, "rc1000": None}


def rss_mb() -> float:
    return psutil.Process().memory_info().rss / 2**20


def random_network(n: int, m: int, seed: int = 0) -> GroundNetwork:
    rng = np.random.default_rng(seed)
    k = rng.integers(1, 4, size=m)
    clauses = []
    for size in k:
        atoms = rng.choice(n, size, replace=False) + 1
        signs = rng.choice([-1, 1], size)
        clauses.append(((atoms * signs).tolist(), float(rng.normal(0.5, 1.0))))
    return GroundNetwork.from_clauses(n, clauses)


def run_map(net: GroundNetwork, solver: str, **kw: object) -> None:
    t0 = time.perf_counter()
    res = map_state(net, solver=solver, **kw)  # type: ignore[arg-type]
    dt = time.perf_counter() - t0
    extra = ""
    if "flips_per_second" in res.stats:
        extra = f", {res.stats['flips_per_second'] / 1e6:.2f} M flips/s"
    print(
        f"  MAP {solver:8s} cost {res.cost:12.2f}  lower bound {res.lower_bound:12.2f}  "
        f"gap {res.gap:10.2f}  optimal {res.optimal!s:5s}  hard broken "
        f"{res.stats.get('hard_violations')}  {dt:6.2f} s{extra}  RSS {rss_mb():.0f} MB"
    )


def run_mcsat(net: GroundNetwork, n: int) -> None:
    t0 = time.perf_counter()
    marg = marginals(net, sampler="mcsat", n_samples=n, burn_in=0)
    dt = time.perf_counter() - t0
    print(
        f"  MC-SAT {marg.stats['samples']} samples in {dt:.2f} s "
        f"({dt * 1000 / max(n, 1):.2f} s per 1,000)  RSS {rss_mb():.0f} MB"
    )


def bench_samples(names: list[str], quick: bool) -> bool:
    try:
        from mlnlite.grounding import ground  # type: ignore[attr-defined]
        from mlnlite.io import read_db, read_mln
    except ImportError as err:
        print(f"skipping Tuffy samples: the grounder is not available ({err})")
        return False
    if not SAMPLES.is_dir():
        print(f"skipping Tuffy samples: {SAMPLES} is absent")
        return False
    for name in names:
        d = SAMPLES / name
        print(f"== {name} ({REFERENCE[name]})")
        t0 = time.perf_counter()
        mln = read_mln(d / "prog.mln")
        db = read_db(d / "evidence.db", mln)
        net = ground(mln, db, query=QUERY[name] or [])
        all_false = net.cost(np.zeros(net.n_atoms, bool))
        print(
            f"  ground {time.perf_counter() - t0:.2f} s: {net.n_atoms} atoms, {net.n_clauses} "
            f"clauses ({net.n_hard} hard); all-false cost {all_false:.1f}"
        )
        for solver in ("walksat", "rc2", "cpi"):
            try:
                run_map(net, solver, time_limit=60.0, max_flips=1_000_000)
            except Exception as err:  # report and go on: a benchmark, not a test
                print(f"  MAP {solver}: {type(err).__name__}: {err}")
        if name == "cse":
            run_mcsat(net, 200 if quick else 1000)
    return True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer samples")
    ap.add_argument("--samples", default="cse,class,rc1000")
    args = ap.parse_args()
    done = bench_samples(args.samples.split(","), args.quick)
    if not done:
        n, m = 4624, 161_932
        print(f"== random network of cse's size ({n} atoms, {m} clauses of 1-3 literals)")
        net = random_network(n, m)
        run_map(net, "walksat", max_flips=1_000_000, lower_bound=False)
        run_map(net, "walksat", max_flips=1_000_000)
        run_mcsat(net, 200 if args.quick else 1000)
    return 0


if __name__ == "__main__":
    sys.exit(main())
