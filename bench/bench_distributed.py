"""Partitioned inference and learning on Ray (issue 21) against the single process.

Three parts, each printing what it measured:

* ``correctness``: on Tuffy's ``cse`` and ``class``, the UW-CSE areas (the 66
  hand-built rules, query ``advisedBy``) and a generated smokers-friends model,
  partitioned MAP on a local 2-worker Ray re-scored on the whole network
  against single-process MaxWalkSAT with the same flips per atom (relative
  cost difference; target within 1%), and partitioned MC-SAT marginals against a
  long single-process MC-SAT chain (mean absolute difference over the atoms;
  target 0.01), with a second single-process chain's difference beside it (the
  comparison's noise floor). Cases whose data is absent are skipped with a message.
* ``efficiency``: partitioned Gibbs rounds on a generated grid network big
  enough that a round's compute dwarfs its messages, with 1 and with 2 workers
  on the same parts; parallel efficiency ``T1 / (2 T2)`` of the seconds per
  round, split into the workers' compute (how much sharing the cores slowed the
  kernels) and the rest (waiting, the colours' imbalance, messages); the bytes
  per round (the chains stay on the workers: boundary values only), and a
  projection to 8 and 32 workers from the measured compute and per-task overhead
  (a model, stated in the output).
* ``round-cost``: the CPU of one partitioned MC-SAT round in this process,
  with each part's kernel rebuilt per call (session 7), kept, and kept with the
  cliques inside a part as clique factors.
* ``learning``: UW-CSE generative learning on four areas (graphics, language,
  systems, theory), single process against 2 Ray workers: largest weight
  difference and wall times.
* ``learning-d``: UW-CSE discriminative learning (SCG, MC-SAT counts, a fixed
  number of iterations ``--d-iter``) on the same four areas, single process
  against 2 Ray workers (one database's moments per task): largest weight
  difference and wall times.

Usage::

    .venv/bin/python bench/bench_distributed.py [--parts correctness,efficiency,learning,round-cost]
        [--grid 300] [--time 30]
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "benchdata"
TUFFY = SHARED / "tuffy-samples" / "samples"
UWCSE = SHARED / "uw-cse" / "data" / "uw_cse"
AREAS = ("ai", "graphics", "language", "systems", "theory")


def loaded_cases(cases: list[str], tmp: Path) -> Iterator[tuple[str, object, float]]:
    """Yield each case's name, network and the load average when it was read.

    A case whose benchmark data is absent gets a table row saying so instead.
    """
    for name in cases:
        if name != "smokers" and not SHARED.exists():
            print(f"| {name} | skipped: benchmark data absent ({SHARED}) |")
            continue
        net = load_case(name, tmp)
        yield name, net, os.getloadavg()[0]


def load_case(name: str, tmp: Path) -> object:
    """Return the ground network of a named case."""
    from mlnlite.grounding import ground
    from mlnlite.io import read_db, read_mln

    if name in ("cse", "class"):
        d = TUFFY / name
        mln = read_mln(d / "prog.mln")
        db = read_db(d / "evidence.db", mln)
        return ground(mln, db, query="advisedBy" if name == "cse" else "category")
    if name.startswith("uwcse-"):
        area = name.split("-", 1)[1]
        model = tmp / "uwcse.mln"
        model.write_text((UWCSE / "ai" / "predicates").read_text() + "\n"
                         + (UWCSE / "ai" / "rules").read_text())
        ev = tmp / f"{area}.db"
        ev.write_text((UWCSE / area / "facts").read_text())
        mln = read_mln(model)
        return ground(mln, read_db(ev, mln), query="advisedBy")
    if name == "smokers":
        return smokers_network(tmp, 60, seed=0)
    raise SystemExit(f"unknown case {name}")


def smokers_network(tmp: Path, n: int, seed: int) -> object:
    """Ground the smokers-friends model over ``n`` people with random friendships."""
    from mlnlite.grounding import ground
    from mlnlite.io import read_db, read_mln

    rng = np.random.default_rng(seed)
    people = [f"P{i}" for i in range(n)]
    (tmp / "smk.mln").write_text(
        "person = {" + ", ".join(people) + "}\n"
        "Friends(person, person)\nSmokes(person)\nCancer(person)\n"
        "1.5 Smokes(x) => Cancer(x)\n1.1 Friends(x, y) => (Smokes(x) <=> Smokes(y))\n"
        "-1.0 Smokes(x)\n")
    lines = []
    for i in range(n):
        for j in rng.choice(n, 3, replace=False):
            if j != i:
                lines.append(f"Friends({people[i]}, {people[int(j)]})")
        if rng.random() < 0.2:
            lines.append(f"Smokes({people[i]})")
    (tmp / "smk.db").write_text("\n".join(lines) + "\n")
    mln = read_mln(tmp / "smk.mln")
    return ground(mln, read_db(tmp / "smk.db", mln), query=["Smokes", "Cancer"],
                  closed_world=["Friends"])


def correctness(cases: list[str], seconds: float, tmp: Path,
                part_seconds: float | None = None, map_only: bool = False) -> None:
    from mlnlite.distributed.gibbs import partitioned_gibbs
    from mlnlite.distributed.map import partitioned_map
    from mlnlite.distributed.workers import warm_workers
    from mlnlite.inference.budget import Budget
    from mlnlite.inference.map.walksat import solve_walksat
    from mlnlite.inference.marginal import marginals

    part_seconds = part_seconds or seconds
    print("== correctness: partitioned (local Ray, 2 workers) vs single process")
    if map_only:
        print("| case | atoms / clauses | parts (cut clauses: first / second partition) | "
              "MAP single (MaxWalkSAT) | one partition, stop at no gain (old rule) | "
              "alternating partitions (re-scored) | rel. diff | load |")
        print("|---|---|---|---|---|---|---|---|")
    else:
        print(f"   MAP: {seconds:g} s limit each; marginals: two single-process MC-SAT runs "
              f"(4 chains, up to 20,000 samples, {seconds:g} s each: the reference and its "
              f"noise floor) against partitioned MC-SAT (4 chains, {part_seconds:g} s)")
        print("| case | atoms / clauses | parts (cut clauses) | MAP single (MaxWalkSAT) | "
              "MAP partitioned (re-scored) | rel. diff | MAD part. MC-SAT vs single MC-SAT | "
              "MAD single vs single (noise floor) | load |")
        print("|---|---|---|---|---|---|---|---|---|")
    for name, net, load0 in loaded_cases(cases, tmp):
        flips = max(100_000, 50 * net.n_atoms)
        t0 = time.perf_counter()
        single = solve_walksat(net, max_flips=flips, seed=1, time_limit=seconds)
        t_single = time.perf_counter() - t0
        warm_workers("map", 2)  # starting the workers is not solving
        t0 = time.perf_counter()
        part = partitioned_map(net, backend="ray", workers=2, seed=1, budget=Budget(seconds),
                               max_flips=max(10_000, 50 * net.n_atoms // 4))
        t_part = time.perf_counter() - t0
        rel = (part.cost - single.cost) / max(abs(single.cost), 1e-9)
        hv = f", {part.stats['hard_violations']} hard broken" if part.stats[
            "hard_violations"] else ""
        # The rule before Session 7's fix: one partition, stop after a round without gain.
        one = partitioned_map(net, backend="ray", workers=2, seed=1, budget=Budget(seconds),
                              max_flips=max(10_000, 50 * net.n_atoms // 4), alternate=False)
        rel1 = (one.cost - single.cost) / max(abs(single.cost), 1e-9)
        map_line = (f"| {name} | {net.n_atoms:,} / {net.n_clauses:,} | {part.stats['parts']} "
                    f"({' / '.join(f'{c:,}' for c in part.stats['cut_clauses_per_partition'])})"
                    f" | {single.cost:,.2f} ({t_single:.1f} s) | {one.cost:,.2f} "
                    f"({100 * rel1:+.2f}%"
                    f", {one.stats['rounds']} rounds) | {part.cost:,.2f} ({t_part:.1f} s, "
                    f"{part.stats['rounds']} rounds, {part.stats['phases']} phases{hv}) | "
                    f"{100 * rel:+.2f}% | {load0:.1f}-{os.getloadavg()[0]:.1f} |")
        if map_only:
            print(map_line, flush=True)
            continue
        # Marginals: a long single-process MC-SAT chain (and a second one: the noise floor
        # of the comparison) against partitioned MC-SAT.
        ref = marginals(net, "mcsat", chains=4, n_samples=20_000, burn_in=500,
                        time_limit=seconds, seed=3)
        ref2 = marginals(net, "mcsat", chains=4, n_samples=20_000, burn_in=500,
                         time_limit=seconds, seed=5)
        warm_workers("marginal", 2)
        pm = partitioned_gibbs(net, backend="ray", workers=2, chains=4, sampler="mcsat",
                               budget=Budget(part_seconds), max_rounds=2000,
                               min_rounds=2000, r_hat_target=0.0, seed=4)
        mad = float(np.abs(pm.probabilities - ref.probabilities).mean())
        floor = float(np.abs(ref2.probabilities - ref.probabilities).mean())
        n_ref = ref.stats.get("samples_per_chain", ref.stats.get("samples"))
        print(f"| {name} | {net.n_atoms:,} / {net.n_clauses:,} | {part.stats['parts']} "
              f"({part.stats['cut_clauses']:,}) | {single.cost:,.2f} ({t_single:.1f} s) | "
              f"{part.cost:,.2f} ({t_part:.1f} s, {part.stats['rounds']} rounds{hv}) | "
              f"{100 * rel:+.2f}% | {mad:.4f} ({pm.stats['samples']} samples/chain; "
              f"reference {n_ref} per chain) | {floor:.4f} | {load0:.1f}-"
              f"{os.getloadavg()[0]:.1f} |", flush=True)


def marginals_correctness(cases: list[str], tmp: Path, ref_samples: int, ref_seconds: float,
                          part_samples: int, part_seconds: float,
                          cliques: bool = True, show_worst: int = 0) -> None:
    """Partitioned MC-SAT (local Ray, 2 workers) against two long single-process MC-SAT runs.

    The first single-process run is the reference, the second (another seed) its
    noise floor: the mean absolute difference two independent runs of that length
    show. Times are wall and CPU: the single process's own; the partitioned run's
    driver plus its workers' (summed), since on a shared machine the wall time
    says how busy the machine was.
    """
    from mlnlite.distributed.gibbs import partitioned_gibbs
    from mlnlite.distributed.workers import warm_workers
    from mlnlite.inference.budget import Budget
    from mlnlite.inference.marginal import marginals

    rounds = max(1, -(-part_samples // 10))
    print(f"== marginals: partitioned MC-SAT (local Ray, 2 workers, 4 chains, 10 steps a round, "
          f"10 burn-in rounds, {rounds} rounds = {10 * rounds} samples per chain or "
          f"{part_seconds:g} s; cliques inside parts as factors: {cliques}) against two "
          f"single-process MC-SAT runs (4 chains, {ref_samples} samples per chain after 500 "
          f"burn-in, or {ref_seconds:g} s; seeds 3 and 5)")
    print("| case | atoms / clauses | parts (cut clauses, boundary atoms) | MAD partitioned vs "
          "single | noise floor (single vs single) | max abs diff (part. / floor) | samples per "
          "chain (part. / single / single 2) | partitioned: wall, CPU driver + workers | "
          "single: wall, CPU (each) | load |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, net, load0 in loaded_cases(cases, tmp):
        refs = []
        for seed in (3, 5):
            t0, c0 = time.perf_counter(), time.process_time()
            m = marginals(net, "mcsat", chains=4, n_samples=4 * ref_samples, burn_in=500,
                          time_limit=ref_seconds, seed=seed)
            refs.append((m, time.perf_counter() - t0, time.process_time() - c0))
        (ref, t_ref, c_ref), (ref2, t_ref2, c_ref2) = refs
        warm_workers("marginal", 2)
        t0, c0 = time.perf_counter(), time.process_time()
        pm = partitioned_gibbs(net, backend="ray", workers=2, chains=4, sampler="mcsat",
                               cliques=cliques, budget=Budget(part_seconds), max_rounds=rounds,
                               min_rounds=rounds, r_hat_target=0.0, seed=4)
        t_part, c_driver = time.perf_counter() - t0, time.process_time() - c0
        st = pm.stats
        diff = np.abs(pm.probabilities - ref.probabilities)
        diff2 = np.abs(ref2.probabilities - ref.probabilities)

        def per_chain(m: object) -> int:
            return int(m.stats.get("samples_per_chain", m.stats["samples"] // 4))

        print(f"| {name} | {net.n_atoms:,} / {net.n_clauses:,} | {st['parts']} "
              f"({st['cut_clauses']:,}, {st['boundary_atoms']:,}) | **{diff.mean():.4f}** | "
              f"{diff2.mean():.4f} | {diff.max():.3f} / {diff2.max():.3f} | "
              f"{st['samples']:,}{' (partial)' if st['partial'] else ''} / "
              f"{per_chain(ref):,} / {per_chain(ref2):,} | {t_part:.1f} s, "
              f"{c_driver:.1f} + {st['worker_cpu_seconds']:.1f} s | {t_ref:.1f} s, "
              f"{c_ref:.1f} s / {t_ref2:.1f} s, {c_ref2:.1f} s | "
              f"{load0:.1f}-{os.getloadavg()[0]:.1f} |", flush=True)
        for a in np.argsort(-diff)[:show_worst]:
            print(f"    {net.atom_name(int(a))}: partitioned {pm.probabilities[a]:.4f} "
                  f"(R-hat {pm.r_hat[a]:.3f}), single {ref.probabilities[a]:.4f} (R-hat "
                  f"{ref.r_hat[a]:.4f}), single 2 {ref2.probabilities[a]:.4f}", flush=True)


def _rebuilt_mcsat(part: object, boundary_values: np.ndarray, states: np.ndarray, steps: int,
                   seed: int, hard_weight: float, count: bool,
                   cliques: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Session 7's part step: per chain and call, condition the clauses and build a kernel."""
    from mlnlite.distributed.parts import condition
    from mlnlite.inference.kernels.engine import seed as seed_kernels
    from mlnlite.inference.marginal.mcsat import McsatKernel
    from mlnlite.inference.options import McsatOptions

    seed_kernels(seed)
    out = np.array(states, dtype=bool)
    values = np.zeros(out.shape)
    for c in range(out.shape[0]):
        kernel = McsatKernel(condition(part, boundary_values[c])[0], McsatOptions(cliques=False))
        chain = kernel.chain(out[c])
        kernel.advance(chain, steps, values[c] if count else None)
        out[c] = chain[0][0]
    return out, values, values


def round_cost(cases: list[str], tmp: Path, rounds: int) -> None:
    """CPU of a partitioned MC-SAT round, in this process: rebuilt per call, kept, kept + cliques.

    The local executor (one process, the parts one after the other), 4 chains, 10
    steps a round, 4 parts; CPU (thread) time of the part calls, so the machine's
    load does not enter. "rebuilt" is session 7's step (the clauses conditioned and
    a kernel built per chain and call); "kept" builds each part's kernel once
    (the samples of "rebuilt", bit for bit); "kept + cliques" also samples the soft
    at-most-one cliques inside a part as clique factors (the default).
    """
    import mlnlite.distributed.gibbs as gibbs

    print(f"== round cost: partitioned MC-SAT, local executor, 4 parts, 4 chains, 10 steps a "
          f"round, {rounds} rounds after 1 (CPU time of the part calls)")
    print("| case | atoms / clauses | variant | build of the 4 kernels, CPU s | CPU s per round |"
          " samples per chain per CPU s | load |")
    print("|---|---|---|---|---|---|---|")
    for name in cases:
        net = load_case(name, tmp)
        for label, cliques, rebuilt in (("rebuilt per call (session 7)", False, True),
                                        ("kept", False, False), ("kept + cliques", True, False)):
            kept = gibbs.sample_part_mcsat
            if rebuilt:
                gibbs.sample_part_mcsat = _rebuilt_mcsat
            load = os.getloadavg()[0]
            try:
                m = gibbs.partitioned_gibbs(net, backend="local", workers=2, chains=4,
                                            sampler="mcsat", cliques=cliques, burn_in_rounds=1,
                                            min_rounds=rounds, max_rounds=rounds,
                                            r_hat_target=0.0, seed=4)
            finally:
                gibbs.sample_part_mcsat = kept
            per_round = m.stats["cpu_seconds_per_round"]
            build = "none (per call)"
            if not rebuilt:  # the parts' kernels, built once: timed alone here
                from mlnlite.distributed.part_mcsat import PartMcsat
                from mlnlite.distributed.partition import partition_network
                from mlnlite.distributed.parts import build_parts

                parts = build_parts(net, partition_network(net, -(-net.n_atoms // 4),
                                                           min_parts=4, seed=4))
                c0 = time.thread_time()
                for p in parts:
                    PartMcsat(p, cliques)
                build = f"{time.thread_time() - c0:.3f}"
            print(f"| {name} | {net.n_atoms:,} / {net.n_clauses:,} | {label} | {build} | "
                  f"{per_round:.3f} | {10 / per_round:,.0f} | {load:.1f} |", flush=True)
        # One process on the whole network (cliques as factors, its default), for scale:
        # CPU per 10 samples of each of 4 chains, after a warm-up run.
        from mlnlite.inference.marginal import marginals

        marginals(net, "mcsat", chains=4, n_samples=40, burn_in=0, seed=3)
        load = os.getloadavg()[0]
        c0 = time.process_time()
        marginals(net, "mcsat", chains=4, n_samples=4 * 200, burn_in=0, seed=3)
        per10 = (time.process_time() - c0) / 20
        print(f"| {name} | | single process, whole network (cliques), 4 chains x 200 samples |"
              f" | {per10:.3f} (per 10 samples a chain) | {10 / per10:,.0f} | {load:.1f} |",
              flush=True)


def grid_network(n: int, seed: int = 0) -> object:
    """Return an n x n grid: attractive pair clauses both ways and a random field per atom."""
    from mlnlite.grounding.network import GroundNetwork

    rng = np.random.default_rng(seed)
    idx = np.arange(n * n).reshape(n, n) + 1
    pairs = [(idx[:, :-1].ravel(), idx[:, 1:].ravel()), (idx[:-1, :].ravel(), idx[1:, :].ravel())]
    a = np.concatenate([p[0] for p in pairs])
    b = np.concatenate([p[1] for p in pairs])
    w = rng.uniform(0.2, 0.8, len(a))
    field = rng.uniform(-0.5, 0.5, n * n)
    m = 2 * len(a) + n * n
    lits = np.empty(2 * 2 * len(a) + n * n, np.int64)
    ptr = np.zeros(m + 1, np.int64)
    # Clauses (a v !b), (!a v b) per pair, then one unit clause per atom.
    two = np.stack([np.stack([a, -b], 1), np.stack([-a, b], 1)], 1).reshape(-1, 2)
    two = np.sort(two, axis=1)
    order = np.argsort(np.abs(two), axis=1)
    two = np.take_along_axis(two, order, 1)
    lits[: two.size] = two.ravel()
    lits[two.size:] = np.arange(1, n * n + 1)
    ptr[1: 2 * len(a) + 1] = np.arange(1, 2 * len(a) + 1) * 2
    ptr[2 * len(a) + 1:] = two.size + np.arange(1, n * n + 1)
    weights = np.concatenate([np.repeat(w, 2), field])
    return GroundNetwork(
        atom_predicate=np.zeros(n * n, np.int32), atom_args=np.zeros((n * n, 0), np.int32),
        is_query=np.ones(n * n, bool), clause_ptr=ptr, clause_lits=lits, weights=weights,
        hard=np.zeros(m, bool), clause_origin=np.zeros(m, np.int32),
        block_ptr=np.zeros(1, np.int64), block_atoms=np.zeros(0, np.int32),
    )


def _noop(part: object) -> int:
    return 0


def task_latency(parts: list, workers: int, repeats: int = 20) -> tuple[float, float]:
    """Return the seconds one empty task costs the driver per task: wall, and the driver's CPU.

    The wall figure includes waiting for a core on a loaded machine; the CPU figure
    (the driver process's, all its threads) is the serial work a task costs the
    driver, which on a cluster bounds how many tasks a round can have.
    """
    from mlnlite.distributed.workers import RayExecutor

    ex = RayExecutor(parts, workers)
    calls = [(p.part, ()) for p in parts]
    ex.map(_noop, calls)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(repeats):
        ex.map(_noop, calls)
    k = repeats * len(calls)
    out = ((time.perf_counter() - t0) / k, (time.process_time() - c0) / k)
    ex.close()
    return out


def efficiency(n: int, rounds: int, n_parts: int = 8) -> None:
    from mlnlite.distributed.gibbs import partitioned_gibbs
    from mlnlite.distributed.partition import partition_network
    from mlnlite.distributed.parts import build_parts
    from mlnlite.distributed.workers import CHECKPOINT_ROUNDS

    net = grid_network(n)
    part = partition_network(net, -(-net.n_atoms // n_parts), min_parts=n_parts, seed=0)
    per_colour = np.bincount(part.colour)
    # Parts of one colour run together; with 2 workers a colour of m equal parts takes
    # ceil(m / 2) part-times, so the colouring alone caps the efficiency at this.
    cap2 = per_colour.sum() / (2 * np.ceil(per_colour / 2).sum())
    print(f"== efficiency: {n}x{n} grid, {net.n_atoms:,} atoms, {net.n_clauses:,} clauses; "
          f"{part.summary()}; parts per colour {per_colour.tolist()}: the colouring caps 2 "
          f"workers at {100 * cap2:.0f}% (equal parts)")
    kw = dict(partition=part, chains=2, sweeps_per_round=10, burn_in_rounds=1,
              min_rounds=rounds, max_rounds=rounds, r_hat_target=0.0, seed=0)
    best: dict[int, dict] = {}
    runs: list[tuple[int, dict]] = []
    # Alternate 1 and 2 workers twice and keep each one's fastest round: the machine is
    # shared, and the fastest round is the one least disturbed by the other jobs.
    for workers in (1, 2, 1, 2):
        partitioned_gibbs(net, backend="ray", workers=workers, **{**kw, "min_rounds": 1,
                                                                  "max_rounds": 1})
        load = os.getloadavg()[0]
        m = partitioned_gibbs(net, backend="ray", workers=workers, **kw)
        st = m.stats
        st["load"] = (load, os.getloadavg()[0])
        print(f"  {workers} worker(s): fastest round {st['min_wall_seconds_per_round']:.3f} s, "
              f"mean {st['wall_seconds_per_round']:.3f} s (wall); per round: worker compute "
              f"{st['compute_seconds_per_round']:.3f} s wall / {st['cpu_seconds_per_round']:.3f}"
              f" s CPU summed over workers, busiest worker per colour "
              f"{st['critical_seconds_per_round']:.3f} s wall / "
              f"{st['critical_cpu_seconds_per_round']:.3f} s CPU; "
              f"{st['bytes_per_round']:,.0f} bytes; load {load:.1f} -> "
              f"{os.getloadavg()[0]:.1f}", flush=True)
        runs.append((workers, st))
        if workers not in best or (st["min_wall_seconds_per_round"]
                                   < best[workers]["min_wall_seconds_per_round"]):
            best[workers] = st
    t1 = best[1]["min_wall_seconds_per_round"]
    t2 = best[2]["min_wall_seconds_per_round"]
    eff = t1 / (2 * t2)
    print(f"  parallel efficiency T1 / (2 T2) = {t1:.3f} / (2 x {t2:.3f}) = {100 * eff:.0f}% "
          f"(fastest rounds, wall)")
    # CPU time does not grow when other jobs share the cores: the work, not the machine.
    cpu1 = min(st["cpu_seconds_per_round"] for w, st in runs if w == 1)
    crit2 = min(st["critical_cpu_seconds_per_round"] for w, st in runs if w == 2)
    cpu2 = min(st["cpu_seconds_per_round"] for w, st in runs if w == 2)
    print(f"  CPU efficiency (compute only, load-independent): C1 / (2 x busiest worker) = "
          f"{cpu1:.3f} / (2 x {crit2:.3f}) = {100 * cpu1 / (2 * crit2):.0f}% (CPU per round "
          f"summed over 2 workers {cpu2:.3f} s: {100 * cpu1 / cpu2:.0f}% of one worker's, "
          f"the rest is work partitioning adds)")
    for w in (1, 2):
        over = [st["wall_seconds_per_round"] - st["critical_seconds_per_round"]
                for ww, st in runs if ww == w]
        print(f"  {w} worker(s): driver and messages per round (wall round minus the busiest "
              f"worker's wall compute per colour) {1e3 * min(over):.1f} ms (best run)")
    b = best[2]
    boundary_bytes = 2 * int(part.boundary_atoms.sum())  # one byte per boundary atom and chain
    print(f"  per round: {b['bytes_per_round']:,.0f} bytes in all ({boundary_bytes:,} bytes of "
          f"boundary values out, the exported values and one R-hat per part back, and "
          f"the calls' arguments); the parts, {b['bytes_of_parts'] / 1e6:.1f} MB, and the "
          f"start states once; a checkpoint (every {CHECKPOINT_ROUNDS} rounds) fetches "
          f"{2 * net.n_atoms * 17 / 1e6:.2f} MB of states and sums")
    o_wall, o_task = task_latency(build_parts(net, part), 2)
    comp = cpu1  # one worker's CPU per round
    colours = part.n_colours
    print(f"  measured: C = {comp:.3f} s of CPU per round (1 worker), o = "
          f"{1e3 * o_task:.2f} ms of the driver's CPU per task (an empty task, 2 workers; "
          f"{1e3 * o_wall:.2f} ms wall at this load), {colours} colours")
    print("  model (not a measurement): with k parts per worker, a colour holds about "
          "k P / c parts, run ceil(k / c) at a time on each worker, so "
          "T(P) = c ceil(k / c) C / (k P) + o k P + bytes(P) / B, "
          "bytes(P) = bytes(2) sqrt(P / 2) (a grid's boundary grows as the square root of the "
          "parts), B = 1 GB/s (assumed); for the network needed to keep P workers at 70%, "
          "C scales with the atoms")
    for k in (2, 8):
        for p in (8, 32):
            t = colours * -(-k // colours) * comp / (k * p) + o_task * k * p \
                + b["bytes_per_round"] * np.sqrt(p / 2) / 1e9
            cap = k / (colours * -(-k // colours))
            if cap < 0.7:
                print(f"    k = {k}, P = {p}: projected efficiency {100 * comp / p / t:.0f}% "
                      f"(T = {t:.3f} s per round); never 70%: the colours cap it at "
                      f"{100 * cap:.0f}%")
                continue
            # The network size (in grid atoms) at which the model gives 70%.
            scale = 1.0
            while scale < 1e6:
                c = comp * scale
                tt = colours * -(-k // colours) * c / (k * p) + o_task * k * p \
                    + b["bytes_per_round"] * np.sqrt(scale) * np.sqrt(p / 2) / 1e9
                if c / p / tt >= 0.7:
                    break
                scale *= 1.25
            print(f"    k = {k}, P = {p}: projected efficiency {100 * comp / p / t:.0f}% "
                  f"(T = {t:.3f} s per round); 70% from about {scale * net.n_atoms:,.0f} "
                  f"atoms")


def _uwcse_four_areas(tmp: Path) -> tuple[object, list]:
    """UW-CSE's model and the training databases of its four areas after ``ai``."""
    from mlnlite.io import read_db, read_mln

    model = tmp / "uwcse.mln"
    model.write_text((UWCSE / "ai" / "predicates").read_text() + "\n"
                     + (UWCSE / "ai" / "rules").read_text())
    mln = read_mln(model)
    dbs = []
    for a in AREAS[1:]:
        p = tmp / f"{a}.train.db"
        p.write_text((UWCSE / a / "facts").read_text() + "\n" + (UWCSE / a / "queries").read_text())
        dbs.append(read_db(p, mln))
    return mln, dbs


def learning(tmp: Path) -> None:
    if not SHARED.exists():
        print(f"== learning: skipped, benchmark data absent ({SHARED})")
        return
    from mlnlite.distributed.learning import DistributedGenerativeLearner
    from mlnlite.learning.learner import GenerativeLearner

    mln, dbs = _uwcse_four_areas(tmp)
    common = dict(query_predicates=["advisedBy"], multiple_databases=True)
    t0 = time.perf_counter()
    one = GenerativeLearner(**common).fit(mln, dbs)
    t_one = time.perf_counter() - t0
    from mlnlite.distributed.workers import warm_workers

    warm_workers("learning", 2)
    t0 = time.perf_counter()
    two = DistributedGenerativeLearner(backend="ray", workers=2, **common).fit(mln, dbs)
    t_two = time.perf_counter() - t0
    diff = float(np.abs(one.weights_ - two.weights_).max())
    print("== learning: UW-CSE generative (pseudo-likelihood), areas graphics, language, "
          "systems, theory, query advisedBy")
    print(f"  single process: {t_one:.2f} s ({one.n_iter_} iterations; grounding "
          f"{one.ground_seconds_:.2f} s)")
    print(f"  2 Ray workers:  {t_two:.2f} s ({two.n_iter_} iterations, {two.n_shards_} shards, "
          f"{two.traffic_.tasks} tasks; grounding {two.ground_seconds_:.2f} s on the driver)")
    print(f"  largest weight difference {diff:.2e} over {len(one.weights_)} weights "
          f"(target 1e-6)")


def learning_discriminative(tmp: Path, n_iter: int) -> None:
    if not SHARED.exists():
        print(f"== learning-d: skipped, benchmark data absent ({SHARED})")
        return
    from mlnlite.distributed.discriminative import DistributedDiscriminativeLearner
    from mlnlite.learning.learner import DiscriminativeLearner

    mln, dbs = _uwcse_four_areas(tmp)
    common = dict(query_predicates=["advisedBy"], multiple_databases=True, counts="mcsat",
                  max_iter=n_iter, seed=1)
    load0 = os.getloadavg()[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the iteration limit is the protocol here
        t0 = time.perf_counter()
        one = DiscriminativeLearner(**common).fit(mln, dbs)
        t_one = time.perf_counter() - t0
        from mlnlite.distributed.workers import warm_workers

        warm_workers("learning", 2)
        t0 = time.perf_counter()
        two = DistributedDiscriminativeLearner(backend="ray", workers=2, **common).fit(mln, dbs)
        t_two = time.perf_counter() - t0
    diff = float(np.abs(one.weights_ - two.weights_).max())
    print("== learning-d: UW-CSE discriminative (SCG, MC-SAT counts, 100 samples per database "
          f"and call, {n_iter} iterations), areas graphics, language, systems, theory, "
          f"query advisedBy (load average {load0:.1f} -> {os.getloadavg()[0]:.1f})")
    print(f"  single process: {t_one:.2f} s ({one.n_iter_} iterations; grounding "
          f"{one.ground_seconds_:.2f} s)")
    print(f"  2 Ray workers:  {t_two:.2f} s ({two.n_iter_} iterations, {two.n_parts_} databases, "
          f"{two.traffic_.tasks} tasks; grounding {two.ground_seconds_:.2f} s on the driver; "
          f"worker compute {two.traffic_.compute_seconds:.2f} s in all)")
    sizes = ", ".join(f"{n.n_atoms}" for n in one.training_.networks)
    print(f"  atoms per database: {sizes}; largest weight difference {diff:.2e} over "
          f"{len(one.weights_)} weights")
    from mlnlite.distributed.discriminative import DatabasePart
    from mlnlite.distributed.workers import deal

    parts = [DatabasePart(i, n) for i, n in enumerate(one.training_.networks)]
    owner = deal(parts, 2)
    cost = np.array([p.cost for p in parts], float)
    atoms = np.array([p.n_inner for p in parts], float)
    big = owner == np.argmax(np.bincount(owner, cost))
    print(f"  deal by cost (literals + atoms {cost.astype(int).tolist()}): workers "
          f"{owner.tolist()}, the larger worker holds {cost[big].sum() / cost.sum():.0%} "
          f"of the estimated cost and {atoms[big].sum() / atoms.sum():.0%} of the atoms")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="correctness,efficiency,learning")
    ap.add_argument("--cases", default="smokers,uwcse-ai,uwcse-graphics,uwcse-language,"
                    "uwcse-systems,uwcse-theory,cse,class")
    ap.add_argument("--grid", type=int, default=300, help="grid side of the efficiency network")
    ap.add_argument("--rounds", type=int, default=10, help="timed rounds in the efficiency part")
    ap.add_argument("--n-parts", type=int, default=8, help="parts of the efficiency network")
    ap.add_argument("--d-iter", type=int, default=10,
                    help="SCG iterations of the learning-d part")
    ap.add_argument("--time", type=float, default=30.0, help="seconds per solver run")
    ap.add_argument("--map-only", action="store_true",
                    help="correctness: MAP only (single, one partition, alternating)")
    ap.add_argument("--marginals-only", action="store_true",
                    help="correctness: marginals only (partitioned MC-SAT vs two single runs)")
    ap.add_argument("--ref-samples", type=int, default=5000,
                    help="--marginals-only: samples per chain of each single-process run")
    ap.add_argument("--part-samples", type=int, default=1000,
                    help="--marginals-only: samples per chain of the partitioned run")
    ap.add_argument("--show-worst", type=int, default=0,
                    help="--marginals-only: print the atoms of the N largest differences")
    ap.add_argument("--no-cliques", action="store_true",
                    help="--marginals-only: parts sample soft at-most-one cliques as pair "
                    "clauses (the sessions before 8)")
    ap.add_argument("--part-time", type=float, default=None,
                    help="seconds of the partitioned MC-SAT run [--time]")
    args = ap.parse_args()
    import tempfile

    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=300 * 1024 * 1024)
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores)")
    parts = args.parts.split(",")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if "learning" in parts:
            learning(tmp)
        if "learning-d" in parts:
            learning_discriminative(tmp, args.d_iter)
        if "round-cost" in parts:
            round_cost(args.cases.split(","), tmp, args.rounds)
        if "efficiency" in parts:
            efficiency(args.grid, args.rounds, args.n_parts)
        if "correctness" in parts and args.marginals_only:
            marginals_correctness(args.cases.split(","), tmp, args.ref_samples, args.time,
                                  args.part_samples, args.part_time or args.time,
                                  cliques=not args.no_cliques, show_worst=args.show_worst)
        elif "correctness" in parts:
            correctness(args.cases.split(","), args.time, tmp, args.part_time, args.map_only)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
