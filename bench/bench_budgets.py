"""Memory and time budgets of whole commands (issue 25): peak RSS and time-limit overruns.

Each case runs ``python -m mlnlite ...`` in a child process (under an
address-space limit and a timeout, so a regression cannot take the machine)
and reports its wall time, its peak resident memory (``wait4``'s
``ru_maxrss``), the start-up time measured
in the same run (a whole ``infer`` on a one-atom model: imports and kernels
loaded from numba's cache), and for time-limited cases the overrun ``wall -
limit - start-up`` (with ``--time-limit``, ``infer`` loads its solvers' compiled
kernels before the limit's clock starts, which the one-atom start-up does not
include: that overrun is an upper bound). Cases "just past grounding" set the
limit from a ``ground`` run of the model (1.1 x its grounding time + 2 s). The
models are generated: transitive closures over ``n``
constants (``1 R(x,y) ^ R(y,z) => R(x,z)``, ``n^3`` groundings), the issue's
2-atom model, and (when ``../shared/benchdata`` is present) Tuffy's cse and
UW-CSE.

Usage::

    .venv/bin/python bench/bench_budgets.py [--cases NAME,...] [--scale small|full]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "benchdata"
CSE = DATA / "tuffy-samples" / "samples" / "cse"
UWCSE = DATA / "uw-cse" / "data" / "uw_cse"
AS_LIMIT = 4_000_000_000
# A case's time limit to set at run time: 1.1 x the model's grounding time + 2 s.
AFTER_GROUNDING = "after-grounding"


def run(args: list[str], timeout: float) -> tuple[int, float, float, str]:
    """Run ``python -m mlnlite args``; return exit status, wall seconds, peak MB, stderr tail."""
    cmd = ["prlimit", f"--as={AS_LIMIT}", "timeout", str(int(timeout)), sys.executable,
           "-m", "mlnlite", *args]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                         text=True)
    err = p.stderr.read() if p.stderr else ""
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    code = os.waitstatus_to_exitcode(status)
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    return code, wall, usage.ru_maxrss / 1024.0, " | ".join(lines[-2:])[:220]


def transitive(tmp: Path, n: int, frustrated: bool = False) -> str:
    consts = ", ".join(f"C{i}" for i in range(n))
    rule = "1 R(x, y) ^ R(y, z) => !R(x, z)\n0.5 R(x, y)" if frustrated else (
        "1 R(x, y) ^ R(y, z) => R(x, z)")
    path = tmp / f"trans{n}{'f' if frustrated else ''}.mln"
    path.write_text(f"t = {{{consts}}}\nR(t, t)\n{rule}\n")
    return str(path)


def uwcse_inputs(tmp: Path) -> tuple[str, str]:
    model = tmp / "uwcse.mln"
    model.write_text((UWCSE / "ai" / "predicates").read_text() + "\n"
                     + (UWCSE / "ai" / "rules").read_text())
    dbs = []
    for a in ("graphics", "language", "systems", "theory"):
        db = tmp / f"{a}.train.db"
        db.write_text((UWCSE / a / "facts").read_text() + "\n"
                      + (UWCSE / a / "queries").read_text())
        dbs.append(str(db))
    return str(model), ",".join(dbs)


def grounding_seconds(model: str) -> float:
    """Return the grounding seconds `mlnlite ground` reports for ``model``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-m", "mlnlite", "ground", "-i", model, "-q", "R"],
                         capture_output=True, text=True, env=env, timeout=600).stdout
    for line in out.splitlines():
        if line.startswith("seconds:"):
            return float(line.rsplit("ground", 1)[1])
    raise RuntimeError(f"no grounding time in: {out}")


def cases(tmp: Path, scale: str) -> list[tuple[str, list[str], object, float]]:
    """Return (name, argv, time limit or None, timeout) per case."""
    big = 200 if scale == "full" else 80
    out = str(tmp / "o.result")
    t = transitive(tmp, big)
    tf = transitive(tmp, 40, frustrated=True)
    two = tmp / "two.mln"
    two.write_text("t = {A}\nP(t)\nQ(t)\n1 P(x) => Q(x)\n")
    chain = tmp / "chain.mln"
    preds = [f"P{i}(x)" for i in range(30)]
    formula = preds[-1]
    for p in reversed(preds[:-1]):
        formula = f"({p} <=> {formula})"
    chain.write_text("t = {A, B}\n" + "\n".join(f"P{i}(t)" for i in range(30))
                     + f"\n1 {formula}\n")
    out_cases = [
        (f"ground trans{big} --max-memory 1.3G", ["ground", "-i", t, "-q", "R",
                                                  "--max-memory", "1.3G"], None, 300),
        (f"infer -a trans{big} (default MAP)", ["infer", "-i", t, "-q", "R", "-a", "-r", out],
         None, 300),
        (f"infer -a trans{big} --time-limit 20", ["infer", "-i", t, "-q", "R", "-a", "-r", out,
                                                  "--time-limit", "20"], 20.0, 300),
        # The limit just past grounding (set from a `ground` run of the same model, see
        # main): the passes after grounding are what must not over-run (session 6).
        (f"infer -a trans{big} --time-limit just past grounding",
         ["infer", "-i", t, "-q", "R", "-a", "-r", out, "--time-limit", AFTER_GROUNDING],
         AFTER_GROUNDING, 600),
        (f"infer -ms trans{big} --time-limit just past grounding",
         ["infer", "-i", t, "-q", "R", "-ms", "-r", out, "--time-limit", AFTER_GROUNDING],
         AFTER_GROUNDING, 600),
        (f"infer (MC-SAT) trans{big} --time-limit 5",
         ["infer", "-i", t, "-q", "R", "-r", out, "--time-limit", "5"], 5.0, 300),
        ("infer -a trans40 frustrated --max-memory 250000000",
         ["infer", "-i", tf, "-q", "R", "-a", "-r", out, "--max-memory", "250000000",
          "--time-limit", "20"], None, 300),
        ("infer -numChains 100000000 --time-limit 5",
         ["infer", "-i", str(two), "-q", "P,Q", "-r", out, "-numChains", "100000000",
          "--time-limit", "5"], None, 120),
        ("infer -numChains 1000000 --time-limit 5",
         ["infer", "-i", str(two), "-q", "P,Q", "-r", out, "-numChains", "1000000",
          "--time-limit", "5"], 5.0, 120),
        ("infer 30-way <=> chain", ["infer", "-i", str(chain), "-q", "P0", "-r", out], None, 120),
        ("infer 2-atom model (default marginals)", ["infer", "-i", str(two), "-q", "P,Q", "-r",
                                                    out], None, 120),
    ]
    if CSE.exists():
        out_cases.append(("learnwts -g cse", [
            "learnwts", "-g", "-i", str(CSE / "prog.mln"), "-t", str(CSE / "evidence.db"),
            "-ne", "advisedBy", "-o", str(tmp / "cse.mln"), "--quiet"], None, 300))
    if UWCSE.exists():
        model, dbs = uwcse_inputs(tmp)
        out_cases.append(("learnwts -d UW-CSE --time-limit 5", [
            "learnwts", "-d", "-i", model, "-t", dbs, "-ne", "advisedBy", "-o",
            str(tmp / "uw.mln"), "--time-limit", "5", "--quiet"], 5.0, 300))
    return out_cases


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="", help="comma-separated substrings of case names")
    ap.add_argument("--scale", choices=("small", "full"), default="small")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        _, version, _, _ = run(["--version"], 60)
        one = tmp / "one.mln"
        one.write_text("t = {A}\nP(t)\n1 P(x)\n")
        # Start-up: a whole command on a one-atom model (imports, kernels from the cache).
        _, startup, _, _ = run(["infer", "-i", str(one), "-q", "P", "-r", str(tmp / "s.result"),
                                "-maxSteps", "10"], 120)
        print(f"start-up: {startup:.2f} s (infer on a one-atom model; --version "
              f"{version:.2f} s); load average {os.getloadavg()[0]:.1f} on "
              f"{os.cpu_count()} cores")
        wanted = [w for w in a.cases.split(",") if w]
        for name, argv, limit, timeout in cases(tmp, a.scale):
            if wanted and not any(w in name for w in wanted):
                continue
            if limit == AFTER_GROUNDING:
                limit = round(1.1 * grounding_seconds(argv[argv.index("-i") + 1]) + 2.0, 1)
                argv = [str(limit) if a == AFTER_GROUNDING else a for a in argv]
                name = name.replace("just past grounding", f"{limit}")
            code, wall, peak, tail = run(argv, timeout)
            over = "" if limit is None else f", overrun {wall - limit - startup:+.2f} s"
            print(f"{name}: exit {code}, wall {wall:.2f} s{over}, peak {peak:.0f} MB\n    {tail}")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
