"""Big networks: generated models as Parquet evidence, ground in DuckDB to disk, inference over it.

    python bench/bench_scale.py --model er --size 200 --dir /work/scratch-outofcore
    python bench/bench_scale.py --model smokers --size 100000 --degree 20 --memory-path
    python bench/bench_scale.py --uwcse-tables [--areas ai,theory]

Models (written to ``DIR/<model>-<size>/``: ``model.mln`` and ``evidence/*.parquet``):

* ``smokers``: N people, ``Friends`` evidence with ``--degree`` random friends
  per person, ``Smokes`` evidence for 10%; query Smokes, Cancer. Ground
  clauses ~ N * degree (``Friends(x,y) ^ Smokes(x) => Smokes(y)``) + 2N.
  ``--transitive`` adds ``Friends(x,y) ^ Friends(y,z) => Friends(x,z)`` with
  Friends a query (N^3 groundings).
* ``clubs``: smokers-friends with friendships as clubs: N people in clubs of
  ``--degree`` consecutive people (``Member`` evidence, N rows), every two
  members friends: ~N (degree - 1) ground clauses ``!Smokes(x) v Smokes(y)``
  from N evidence rows; a flip touches ~2 degree clauses of one club.
* ``er``: entity resolution over N records: ``Similar`` evidence (``--degree``
  similar records each), query ``SameAs`` with symmetry and transitivity:
  ~N^3 ground clauses (N = 465 gives 10^8).

Each phase runs in its own process under ``/usr/bin/time -v`` (peak RSS of that
process, as the kernel counts it: anonymous memory plus the file pages of the
memory-mapped network that are resident): grounding (``mlnlite ground
--grounder duckdb --out``), MaxWalkSAT flips and Gibbs sweeps over the
network on disk, and with ``--memory-path`` the same over the in-memory
network. It prints one line per phase and the machine's load (uptime).

``--uwcse-tables`` checks instead that UW-CSE's evidence read from a Parquet
folder, a CSV folder and a DuckDB file (each written from the ``.db`` facts by
``write_table_folder`` / ``Database.to_duckdb``) gives bit-identical MC-SAT
marginals of ``advisedBy`` for one seed as the ``.db`` file (a fixed number of
samples, ``--samples``: the adaptive run's 60 s deadline would make the
comparison depend on the machine's load, not on the evidence's source). It needs
``../shared/benchdata/uw-cse`` and says so when that is absent.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# Constants come from the evidence (no enumerated type: a 10^6-name type line is slow to parse).

SMOKERS = """Friends(person, person)
Smokes(person)
Cancer(person)
0.5 Smokes(x) => Cancer(x)
0.4 Friends(x, y) ^ Smokes(x) => Smokes(y)
-0.2 Smokes(x)
{transitive}"""
# Smokers-friends whose friendships are clubs: Friends(x, y) for every two members
# of one club (``Member`` evidence, one row per person), so N people in clubs of
# s give ~N (s - 1) ground clauses from N evidence rows (random friends would need
# one evidence row per ground clause, and 10^8 rows do not fit the table reader's
# memory), and a flip of Smokes(x) touches ~2 s clauses, all of x's club.
CLUBS = """Member(person, club)
Smokes(person)
Cancer(person)
0.5 Smokes(x) => Cancer(x)
0.4 Member(x, g) ^ Member(y, g) ^ Smokes(x) => Smokes(y)
-0.2 Smokes(x)
"""
ER = """Similar(rec, rec)
SameAs(rec, rec)
1.5 Similar(x, y) => SameAs(x, y)
-1.0 SameAs(x, y)
2.0 SameAs(x, y) => SameAs(y, x)
1.0 SameAs(x, y) ^ SameAs(y, z) => SameAs(x, z)
"""


def run_folder(model: str, n: int, degree: int, transitive: bool) -> str:
    """Return the folder of one generated model under ``--dir``.

    Model, size, degree (and ``-transitive``): runs of one size with another
    degree do not overwrite each other.
    """
    tail = "-transitive" if transitive and model == "smokers" else ""
    return f"{model}-{n}-d{degree}{tail}"


def generate(model: str, n: int, degree: int, transitive: bool, out: Path, seed: int = 0) -> str:
    """Write ``out/model.mln`` and ``out/evidence/*.parquet``; return the query."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng(seed)
    names = [f"P{i}" for i in range(n)]
    out.mkdir(parents=True, exist_ok=True)
    ev = out / "evidence"
    if ev.exists():
        shutil.rmtree(ev)
    ev.mkdir()
    if model == "clubs":  # clubs of ``degree`` consecutive people, listed in order
        col = np.asarray(names, dtype=object)
        club = np.asarray([f"C{i}" for i in range(-(-n // degree))], dtype=object)
        pq.write_table(pa.table({"x": pa.array(col, pa.string()),
                                 "g": pa.array(club[np.arange(n) // degree], pa.string())}),
                       ev / "Member.parquet")
        smokers = np.sort(rng.choice(n, size=max(n // 10, 1), replace=False))
        pq.write_table(pa.table({"x": pa.array(col[smokers], pa.string())}),
                       ev / "Smokes.parquet")
        (out / "model.mln").write_text(CLUBS)
        return "Smokes,Cancer"
    a = np.repeat(np.arange(n), degree)
    b = rng.integers(0, n, size=len(a))
    keep = a != b
    pairs = np.unique(np.stack([a[keep], b[keep]], axis=1), axis=0)
    col = np.asarray(names, dtype=object)
    table = pa.table({"a": pa.array(col[pairs[:, 0]], pa.string()),
                      "b": pa.array(col[pairs[:, 1]], pa.string())})
    if model == "smokers":
        pq.write_table(table, ev / "Friends.parquet")
        smokers = rng.choice(n, size=max(n // 10, 1), replace=False)
        pq.write_table(pa.table({"x": pa.array(col[smokers], pa.string())}),
                       ev / "Smokes.parquet")
        rule = "0.3 Friends(x, y) ^ Friends(y, z) => Friends(x, z)\n" if transitive else ""
        text = SMOKERS.format(transitive=rule)
        query = "Smokes,Cancer" + (",Friends" if transitive else "")
    else:
        pq.write_table(table, ev / "Similar.parquet")
        text = ER
        query = "SameAs"
    (out / "model.mln").write_text(text)
    return query


def uptime() -> str:
    """Return the load averages."""
    return open("/proc/loadavg").read().split(" ", 3)[:3].__str__()


LAST_CPU = [float("nan")]  # CPU seconds (user + sys) of the last timed() command


def timed(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, str]:
    """Run ``cmd`` under /usr/bin/time -v; return (wall seconds, peak RSS MB, stdout)."""
    t0 = time.perf_counter()
    p = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True,
                       env=env)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"failed ({p.returncode}): {' '.join(cmd)}\n{p.stdout}\n{p.stderr}")
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", p.stderr)
    cpu = [float(x) for x in re.findall(r"(?:User|System) time \(seconds\): ([\d.]+)", p.stderr)]
    LAST_CPU[0] = sum(cpu) if cpu else float("nan")  # user + sys: wall time under load says little
    return wall, (int(m.group(1)) / 1024 if m else float("nan")), p.stdout


INFER = r"""
import json, sys, time
import numpy as np
from mlnlite.grounding.network_file import open_network
where, flips, sweeps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
t = time.perf_counter()
if where.endswith(".mlnnet"):
    from mlnlite.inference.disk_state import set_memory_budget
    net = open_network(where)
    set_memory_budget(float(sys.argv[4]))  # the state on disk, resident set under the budget
else:
    from mlnlite.grounding import ground
    from mlnlite.io import read_mln
    from mlnlite.io.tables import read_table_evidence
    mln = read_mln(where + "/model.mln")
    db = read_table_evidence(where + "/evidence", mln)
    net = ground(mln, db, sys.argv[4], max_memory=float(sys.argv[5]), max_clauses=2e9)
load = time.perf_counter() - t
out = {"atoms": net.n_atoms, "clauses": net.n_clauses, "load_seconds": load}


def reporter(what):
    # A progress line on stderr every ~60 s (units done, seconds, resident set), so a
    # long run that is stopped still says how far it got and at what rate.
    from mlnlite.grounding.memory import process_rss
    state = {"done": 0, "t0": time.perf_counter(), "last": time.perf_counter()}

    def progress(n):
        state["done"] += n
        now = time.perf_counter()
        if now - state["last"] >= 60:
            state["last"] = now
            print(f"progress {what} {state['done']} {now - state['t0']:.1f} s "
                  f"rss {process_rss() / 2**20:.0f} MB", file=sys.stderr, flush=True)
    return progress


windowed = len(sys.argv) > 5 and sys.argv[5] == "windows"
if windowed:  # window by window (mlnlite.inference.disk_windows): no state files, RAM a window's
    from mlnlite.inference.disk_windows import windowed_gibbs, windowed_walksat
    budget = float(sys.argv[4])
    if flips:
        t = time.perf_counter()
        r = windowed_walksat(net, max_flips=flips, rounds=int(sys.argv[6]) if len(sys.argv) > 6
                             else 1, max_memory=budget, progress=reporter("flips"))
        out.update(flip_seconds=time.perf_counter() - t, flips=r.flips, cost=r.cost,
                   windows=r.windows, components=r.components, setup_seconds=r.setup_seconds)
    if sweeps:
        t = time.perf_counter()
        g = windowed_gibbs(net, sweeps=sweeps, max_memory=budget, progress=reporter("sweeps"))
        out.update(sweeps=g.sweeps, sweep_seconds=time.perf_counter() - t, windows=g.windows)
    print(json.dumps(out))
    sys.exit(0)
from mlnlite.inference.map.walksat import solve_walksat
if flips:
    solve_walksat(net, max_flips=1000, descent=False)  # compiled before timing
    t = time.perf_counter()
    r = solve_walksat(net, max_flips=flips, descent=False, chunk=1_000_000,
                      progress=reporter("flips"))
    out["walk_seconds"] = time.perf_counter() - t
    out["flips"] = r.flips
    out["flip_seconds"] = time.perf_counter() - t
    out["cost"] = r.cost
if sweeps:
    from mlnlite.inference import ChainOptions
    from mlnlite.inference.marginal import marginals, warm_up
    warm_up("gibbs")
    t = time.perf_counter()
    m = marginals(net, "gibbs", chains=ChainOptions(chains=1, samples=sweeps, burn_in=0),
                  progress=reporter("sweeps"))
    out["sweeps"] = int(m.stats["samples"])
    out["sweep_seconds"] = time.perf_counter() - t
print(json.dumps(out))
"""


UWCSE = ROOT.parent / "shared" / "benchdata" / "uw-cse" / "data" / "uw_cse"


def uwcse_tables(areas: list[str], tmp: Path, samples: int, seed: int = 1) -> int:
    """Compare per-seed marginals from UW-CSE's .db facts and their table exports."""
    from mlnlite.inference import ChainOptions
    from mlnlite.inference.front import infer_marginals
    from mlnlite.io import read_mln
    from mlnlite.io.db_reader import read_db
    from mlnlite.io.tables import read_table_evidence, write_table_folder

    if not UWCSE.is_dir():
        print(f"skipped: UW-CSE data not found at {UWCSE}")
        return 0
    bad = 0
    for area in areas:
        d = UWCSE / area
        model = tmp / f"uwcse-{area}.mln"
        model.write_text((d / "predicates").read_text() + "\n" + (d / "rules").read_text())
        mln = read_mln(model)
        db = read_db(d / "facts", mln)
        write_table_folder(db, tmp / f"{area}-parquet", mln)
        write_table_folder(db, tmp / f"{area}-csv", mln, fmt="csv")
        db.to_duckdb(tmp / f"{area}.duckdb", mln)

        def run(ev: object, mln: object = mln) -> tuple[dict[str, float], float]:
            t = time.perf_counter()
            ans = infer_marginals(mln, ev, "advisedBy", seed=seed,
                                  chains=ChainOptions(samples=samples))
            net = ans.network
            probs = {net.atom_name(i): float(p)
                     for i, p in enumerate(ans.marginals.probabilities)}
            return probs, time.perf_counter() - t

        want, secs = run(db)
        line = f"UW-CSE {area}: {len(want):,} atoms, .db {secs:.1f} s"
        for src in (f"{area}-parquet", f"{area}-csv", f"{area}.duckdb"):
            got, secs = run(read_table_evidence(tmp / src, mln))
            same = got == want
            diff = max((abs(got[a] - want[a]) for a in want if a in got), default=0.0)
            bad += not same
            line += (f"; {src.split('-')[-1].split('.')[-1]}: "
                     f"{'bit-identical' if same else f'DIFFERENT (max diff {diff:.3g})'}"
                     f" ({secs:.1f} s)")
        print(f"{line}; seed {seed}, {samples} MC-SAT samples; load {uptime()}", flush=True)
    return bad


def report_grounding(out: str, net: Path, wall: float, rss: float) -> None:
    """Print the grounding phase's line from ``mlnlite ground``'s output."""
    clauses = int(re.search(r"ground clauses:\s+([\d,]+)", out).group(1).replace(",", ""))
    read_s, ground_s = (float(x) for x in re.search(
        r"read ([\d.]+), ground and write ([\d.]+)", out).groups())
    disk = sum(f.stat().st_size for f in net.iterdir())
    cpu = LAST_CPU[0]
    print(f"ground (duckdb -> disk): {clauses:,} clauses; read evidence {read_s:.1f} s, "
          f"ground and write {ground_s:.1f} s = {clauses / ground_s / 1e6:.2f} M clauses/s "
          f"(process {wall:.1f} s wall, {cpu:.1f} s CPU user+sys = "
          f"{clauses / cpu / 1e6:.2f} M clauses per CPU second); peak RSS {rss:,.0f} MB; "
          f"disk {disk / 1e9:.2f} GB; load {uptime()}", flush=True)
    stats = json.loads((net / "header.json").read_text())["stats"]
    phases = ", ".join(f"{k[8:]} {v:.1f} s" for k, v in stats.items() if k.startswith("seconds_"))
    print(f"  phases (wall): {phases}; one pass: {bool(stats.get('one_pass'))}", flush=True)


CSE = ROOT.parent / "shared" / "benchdata" / "tuffy-samples" / "samples" / "cse"


def compare_grounders(areas: list[str], tmp: Path, repeats: int = 2) -> None:
    """Grounding time of the DuckDB grounder beside the in-memory one (best of ``repeats``).

    Tuffy ``cse`` (query: the predicates without evidence) and the UW-CSE areas
    (query ``advisedBy``); the networks are checked equal (atoms, clauses).
    """
    from mlnlite.grounding import ground
    from mlnlite.io import read_mln
    from mlnlite.io.db_reader import read_db

    cases = []
    if CSE.is_dir():
        mln = read_mln(CSE / "prog.mln")
        db = read_db(CSE / "evidence.db", mln)
        in_db = {k for k, v in db.atoms.items() if v}
        cases.append(("Tuffy cse", mln, db, [q for q in mln.predicates if q not in in_db]))
    else:
        print(f"skipped cse: not found at {CSE}")
    for area in areas if UWCSE.is_dir() else []:
        d = UWCSE / area
        model = tmp / f"uwcse-{area}.mln"
        model.write_text((d / "predicates").read_text() + "\n" + (d / "rules").read_text())
        mln = read_mln(model)
        cases.append((f"UW-CSE {area}", mln, read_db(d / "facts", mln), ["advisedBy"]))
    from mlnlite.grounding import sql

    default_bound = sql.MIN_SQL_BOUND
    for name, mln, db, query in cases:
        best = {}
        for label, grounder, bound in (("memory", "memory", default_bound),
                                       ("duckdb", "duckdb", default_bound),
                                       ("all-sql", "duckdb", 0)):
            sql.MIN_SQL_BOUND = bound
            times = []
            for _ in range(repeats):
                t = time.perf_counter()
                net = ground(mln, db, query, grounder=grounder)
                times.append(time.perf_counter() - t)
            best[label] = (min(times), net)
        sql.MIN_SQL_BOUND = default_bound
        (tm, a), (td, b), (ta, c) = best["memory"], best["duckdb"], best["all-sql"]
        same = all(x.n_atoms == a.n_atoms and x.n_clauses == a.n_clauses for x in (b, c))
        n_first = len(a.origin_text)
        in_sql = n_first - int(b.stats.get("small_join_clauses", 0)
                               + b.stats.get("sql_fallback_clauses", 0))
        print(f"{name}: {a.n_clauses:,} ground clauses; memory {tm:.2f} s; duckdb {td:.2f} s "
              f"= {td / tm:.2f}x ({in_sql} of {n_first} clauses in SQL, the others' joins "
              f"below {default_bound:,} rows in numpy); every join in SQL {ta:.2f} s = "
              f"{ta / tm:.2f}x (best of {repeats}); "
              f"{'same size' if same else 'DIFFERENT networks'}; load {uptime()}", flush=True)


# Entity resolution for cutting planes: the prior as a positive-weight clause (violated
# only by a true SameAs; a negative-weight unit would be ground eagerly, N^2 rows).
ER_CPI = """Similar(rec, rec)
SameAs(rec, rec)
1.5 Similar(x, y) => SameAs(x, y)
1.0 !SameAs(x, y)
2.0 SameAs(x, y) => SameAs(y, x)
1.0 SameAs(x, y) ^ SameAs(y, z) => SameAs(x, z)
"""
CPI_RUN = r"""
import json, sys, time
from mlnlite.io import read_mln
from mlnlite.io.tables import read_table_evidence
where, mode = sys.argv[1], sys.argv[2]
mln = read_mln(where + "/model.mln")
db = read_table_evidence(where + "/evidence", mln)
t = time.perf_counter()
if mode == "ground":
    from mlnlite.grounding import ground
    net = ground(mln, db, "SameAs", max_memory=float(sys.argv[3]), max_clauses=2e9)
    print(json.dumps({"clauses": net.n_clauses, "seconds": time.perf_counter() - t}))
else:
    from mlnlite.inference.front import infer_map
    ans = infer_map(mln, db, "SameAs", lazy=True, separation=mode, time_limit=float(sys.argv[3]))
    r = ans.result
    print(json.dumps({"cost": r.cost, "optimal": bool(r.optimal), "rounds": r.stats["rounds"],
                      "active": r.stats["active_clauses"], "true": int(r.state.sum()),
                      "atoms": int(len(r.state)), "seconds": time.perf_counter() - t}))
"""


def cpi_scale(sizes: list[int], cluster: int, tmp: Path, time_limit: float,
              full_limit: int = 12_000_000) -> None:
    """Lazy cutting-plane MAP with SQL separation on entity resolution, beside full grounding.

    N records in planted clusters of ``cluster`` (``Similar`` between members of a
    cluster, both ways), query ``SameAs`` with symmetry and transitivity: the full
    network has ~N^3 ground clauses, the clauses any state near the answer violates
    ~N * cluster^2. Per size, one process each under /usr/bin/time -v: CPI with the
    separation in DuckDB, CPI with it in numpy (same answer), and where N^3 is at most
    ``full_limit``, full grounding in memory (grounding only, no solve).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for n in sizes:
        base = tmp / f"er-cpi-{n}"
        (base / "evidence").mkdir(parents=True, exist_ok=True)
        (base / "model.mln").write_text(ER_CPI)
        ids = np.arange(n)
        group = ids // cluster
        a, b = np.meshgrid(ids, ids, indexing="ij")
        same = (group[a] == group[b]) & (a != b) if n <= 4000 else None
        if same is None:
            raise SystemExit("--cpi-scale: at most 4,000 records")
        names = np.asarray([f"R{i}" for i in range(n)], dtype=object)
        pq.write_table(pa.table({"a": pa.array(names[a[same]], pa.string()),
                                 "b": pa.array(names[b[same]], pa.string())}),
                       base / "evidence" / "Similar.parquet")
        head = f"ER-CPI N={n} (cluster {cluster}, {int(same.sum()):,} Similar pairs, " \
               f"full network ~{n ** 3:,} ground clauses)"
        results = {}
        for mode in ("duckdb", "memory"):
            wall, rss, out = timed([sys.executable, "-c", CPI_RUN, str(base), mode,
                                    str(time_limit)], env)
            r = json.loads(out.strip().splitlines()[-1])
            results[mode] = r
            print(f"{head}: CPI, separation {mode}: {r['rounds']} rounds, "
                  f"{r['active']:,} active clauses, cost {r['cost']:,.3f}, "
                  f"{'optimal (proved)' if r['optimal'] else 'not proved'}, "
                  f"{r['true']:,} of {r['atoms']:,} atoms true; {r['seconds']:.1f} s "
                  f"(process {wall:.1f} s); peak RSS {rss:,.0f} MB; load {uptime()}",
                  flush=True)
        if abs(results["duckdb"]["cost"] - results["memory"]["cost"]) > 1e-6:
            print(f"{head}: DIFFERENT costs of the two separations", flush=True)
        if n ** 3 <= full_limit:
            wall, rss, out = timed([sys.executable, "-c", CPI_RUN, str(base), "ground",
                                    str(3e9)], env)
            r = json.loads(out.strip().splitlines()[-1])
            print(f"{head}: full grounding in memory: {r['clauses']:,} clauses in "
                  f"{r['seconds']:.1f} s (no solve); peak RSS {rss:,.0f} MB; "
                  f"load {uptime()}", flush=True)
        shutil.rmtree(base, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--model", choices=("smokers", "clubs", "er"), default="smokers")
    ap.add_argument("--size", type=int, default=10_000, help="people / records")
    ap.add_argument("--degree", type=int, default=10, help="evidence pairs per person")
    ap.add_argument("--transitive", action="store_true", help="smokers: transitive Friends")
    ap.add_argument("--dir", default="/tmp/mlnlite-scale", help="where data and networks go")
    ap.add_argument("--max-memory", default="4G", help="the --max-memory of every phase")
    ap.add_argument("--infer-max-memory", default=None,
                    help="budget of inference over the disk network (default --max-memory)")
    ap.add_argument("--flips", type=int, default=10_000_000)
    ap.add_argument("--sweeps", type=int, default=10)
    ap.add_argument("--windows", action="store_true",
                    help="infer over the disk network window by window (no state files; "
                         "mlnlite.inference.disk_windows)")
    ap.add_argument("--rounds", type=int, default=1, help="--windows: MaxWalkSAT rounds")
    ap.add_argument("--memory-path", action="store_true",
                    help="also ground and infer in memory (where it fits)")
    ap.add_argument("--keep", action="store_true", help="keep the network on disk")
    ap.add_argument("--reuse", action="store_true",
                    help="infer over DIR/<model>-<size>-d<degree>/net.mlnnet kept by an earlier "
                         "--keep run (no generating, no grounding; implies --keep)")
    ap.add_argument("--uwcse-tables", action="store_true",
                    help="check UW-CSE marginals from table evidence against the .db files")
    ap.add_argument("--areas", default="ai,graphics,language,systems,theory")
    ap.add_argument("--samples", type=int, default=2000,
                    help="--uwcse-tables: MC-SAT samples")
    ap.add_argument("--compare-grounders", action="store_true",
                    help="DuckDB vs in-memory grounding time on Tuffy cse and UW-CSE")
    ap.add_argument("--cpi-scale", default=None, metavar="N,N..",
                    help="lazy cutting-plane MAP with SQL separation on ER of N records")
    ap.add_argument("--cluster", type=int, default=4, help="--cpi-scale: records per entity")
    ap.add_argument("--time-limit", type=float, default=600.0, help="--cpi-scale: per solve")
    args = ap.parse_args()
    if args.cpi_scale:
        cpi_scale([int(x) for x in args.cpi_scale.split(",")], args.cluster,
                  Path(args.dir), args.time_limit)
        return
    if args.compare_grounders:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            compare_grounders(args.areas.split(","), Path(tmp))
        return
    if args.uwcse_tables:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            bad = uwcse_tables(args.areas.split(","), Path(tmp), args.samples)
        raise SystemExit(1 if bad else 0)
    base = Path(args.dir) / run_folder(args.model, args.size, args.degree, args.transitive)
    old_name = Path(args.dir) / f"{args.model}-{args.size}"  # before session 10: no degree
    if args.reuse and not (base / "net.mlnnet").exists() and (old_name / "net.mlnnet").exists():
        print(f"# {base} holds no network; reusing {old_name} (named before the degree was "
              "part of the name: its degree is not checked)", flush=True)
        base = old_name
    py = [sys.executable]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    net = base / "net.mlnnet"
    print(f"# {args.model} N={args.size} degree={args.degree} load {uptime()}", flush=True)
    if args.reuse:
        args.keep = True
        query = {"clubs": "Smokes,Cancer", "er": "SameAs"}.get(args.model, "Smokes,Cancer" + (
            ",Friends" if args.transitive else ""))
        disk = sum(f.stat().st_size for f in net.iterdir())
        print(f"reusing {net}: disk {disk / 1e9:.2f} GB", flush=True)
    else:
        query = generate(args.model, args.size, args.degree, args.transitive, base)
    if not args.reuse:
        wall, rss, out = timed([*py, "-m", "mlnlite", "ground", "-i", str(base / "model.mln"),
                                "-e", str(base / "evidence"), "-q", query, "--grounder",
                                "duckdb", "--out", str(net), "--max-memory", args.max_memory,
                                "--temp-dir", str(base / "tmp")], env)
        report_grounding(out, net, wall, rss)
    from mlnlite.cli.common import parse_size

    budget = str(parse_size(args.max_memory))
    if not (args.flips or args.sweeps):
        if not args.keep:
            shutil.rmtree(net, ignore_errors=True)
        return
    disk_budget = str(parse_size(args.infer_max_memory or args.max_memory))
    mode = ["windows", str(args.rounds)] if args.windows else []
    wall, rss, out = timed([*py, "-c", INFER, str(net), str(args.flips), str(args.sweeps),
                            disk_budget, *mode], env)
    r = json.loads(out.strip().splitlines()[-1])
    line = (f"disk network{' by windows' if args.windows else ''} (budget "
            f"{float(disk_budget) / 2**20:,.0f} MB): open {r['load_seconds']:.2f} s")
    if args.windows:
        line += f"; {r['windows']} windows"
    if args.flips:
        line += (f"; MaxWalkSAT {r['flips']:,} flips in {r['flip_seconds']:.1f} s = "
                 f"{r['flips'] / r['flip_seconds'] / 1e6:.2f} M flips/s")
    if args.sweeps:
        line += (f"; Gibbs {r['sweeps']} sweeps in {r['sweep_seconds']:.1f} s = "
                 f"{r['sweeps'] / r['sweep_seconds']:.3f} sweeps/s")
    print(f"{line}; peak RSS {rss:,.0f} MB; load {uptime()}", flush=True)
    if args.memory_path:
        wall, rss, out = timed([*py, "-c", INFER, str(base), str(args.flips), str(args.sweeps),
                                query, budget], env)
        r = json.loads(out.strip().splitlines()[-1])
        line = (f"in memory: read + ground {r['load_seconds']:.1f} s "
                f"({r['clauses'] / r['load_seconds'] / 1e6:.2f} M clauses/s)")
        if args.flips:
            line += (f"; MaxWalkSAT {r['flips']:,} flips in {r['flip_seconds']:.1f} s = "
                     f"{r['flips'] / r['flip_seconds'] / 1e6:.2f} M flips/s")
        if args.sweeps:
            line += (f"; Gibbs {r['sweeps']} sweeps in {r['sweep_seconds']:.1f} s = "
                     f"{r['sweeps'] / r['sweep_seconds']:.3f} sweeps/s")
        print(f"{line}; peak RSS {rss:,.0f} MB; load {uptime()}", flush=True)
    if not args.keep:
        shutil.rmtree(net, ignore_errors=True)


if __name__ == "__main__":
    main()
