"""MC-SAT and MaxWalkSAT speed on Tuffy's ``cse``: ``.venv/bin/python bench/bench_sampling.py``.

Measures, on ``../shared/benchdata/tuffy-samples/samples/cse`` (query
``advisedBy``; 4,624 atoms, 161,932 clauses, one component):

* 1,000 MC-SAT samples over 4 chains (+100 burn-in steps each, so 1,400 steps),
  CPU and wall seconds and the max split R-hat, for the shipped default (soft
  at-most-one cliques as single factors, SampleSAT moves only on the atoms the
  selection leaves free) and, with ``--compare``, the same step on the pair
  clauses with ``n_atoms`` moves per sample (the previous default step);
* the default "sample until every R-hat < 1.01, ESS >= 400 and MCSE <= 0.005" run
  (120 s limit): samples, CPU and wall, the precision reached;
* MaxWalkSAT, 1 M flips from the all-false state, CPU and wall flips/s (best of
  ``--repeat``).

The machine is shared: wall seconds include waiting for a core; CPU seconds
are what the process used. Alchemy's published figure for 1,000 MC-SAT samples
on cse is 38-41.5 s, Tuffy's 130 s (BENCHMARKS.md). Skips when ``../shared``
is absent.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CSE = ROOT.parent / "shared" / "benchdata" / "tuffy-samples" / "samples" / "cse"


def _timed(fn: object) -> tuple[object, float, float]:
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()  # type: ignore[operator]
    return out, time.process_time() - c0, time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--compare", action="store_true",
                    help="also time the previous step (pair clauses, n_atoms moves)")
    ap.add_argument("--repeat", type=int, default=3, help="MaxWalkSAT repetitions")
    ap.add_argument("--skip-walksat", action="store_true")
    args = ap.parse_args()
    if not CSE.exists():
        print(f"skipped: {CSE} not found (the benchmark data lives beside the project)")
        return 0
    from mlnlite.grounding import ground
    from mlnlite.inference import ChainOptions, McsatOptions, WalksatOptions, map_state, marginals
    from mlnlite.io import read_db, read_mln

    mln = read_mln(CSE / "prog.mln")
    net = ground(mln, read_db(CSE / "evidence.db", mln), query="advisedBy")
    print(f"cse: {net.n_atoms} atoms, {net.n_clauses} clauses")
    plan = ChainOptions(chains=4, samples=1000, burn_in=100)
    runs = [("shipped", McsatOptions())]
    if args.compare:
        runs.append(("pair clauses, n_atoms moves (previous step)",
                     McsatOptions(cliques=False, moves=net.n_atoms)))
    for label, opts in runs:
        marginals(net, "mcsat", n_samples=8, burn_in=0, options=opts)  # compile, setup caches
        m, cpu, wall = _timed(lambda o=opts: marginals(net, "mcsat", chains=plan, options=o,
                                                       seed=1))
        s = m.stats  # type: ignore[attr-defined]
        print(f"MC-SAT 1,000 samples (4 chains, +100 burn-in each), {label}: {cpu:.2f} s CPU, "
              f"{wall:.2f} s wall; {1000 * cpu / 1400:.2f} ms CPU per step; max R-hat "
              f"{s['r_hat_max']:.3f}; cliques {s.get('cliques')}, moves per sample "
              f"{s['moves_per_sample']}")
    m, cpu, wall = _timed(lambda: marginals(net, "mcsat", seed=1, time_limit=120))
    s = m.stats  # type: ignore[attr-defined]
    rh = s["r_hat_max"]
    ess, mcse = s.get("ess_min"), s.get("mcse_max")
    print(f"MC-SAT default (R-hat < 1.01, ESS >= 400, MCSE <= 0.005; 4 chains): "
          f"{s['stop_reason']} after {s['samples']} samples, {cpu:.2f} s CPU, {wall:.2f} s "
          f"wall; max R-hat {'none' if rh is None else round(rh, 4)}, min ESS "
          f"{'none' if ess is None else round(ess)}, max MCSE "
          f"{'none' if mcse is None else round(mcse, 4)}, frozen atoms {s['frozen_atoms']}")
    if not args.skip_walksat:
        flips = 1_000_000
        map_state(net, "walksat", options=WalksatOptions(max_flips=1000), lower_bound=False)
        best_cpu = best_wall = float("inf")
        for r in range(args.repeat):
            res, cpu, wall = _timed(lambda r=r: map_state(
                net, "walksat", options=WalksatOptions(max_flips=flips, descent=False),
                seed=r + 1, lower_bound=False))
            best_cpu, best_wall = min(best_cpu, cpu), min(best_wall, wall)
        print(f"MaxWalkSAT {flips:,} flips (best of {args.repeat}): {flips / best_cpu / 1e6:.3f} M "
              f"flips per CPU second, {flips / best_wall / 1e6:.3f} M per wall second; cost "
              f"{res.cost:.1f}")  # type: ignore[attr-defined]
    return 0


if __name__ == "__main__":
    sys.exit(main())
