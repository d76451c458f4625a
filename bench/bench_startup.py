"""Start-up time of the command line: each command in a fresh process, as a user types it.

Run: ``.venv/bin/python bench/bench_startup.py [--repeat 5]``. Times ``mlnlite --help``,
``mlnlite experiment list``, and ``mlnlite infer`` on the shipped smokers example
(marginals of Cancer given the rest, and MAP of Smokes and Cancer; both small enough to
be enumerated exactly in numpy). Prints, per command, the median wall seconds and the
median CPU seconds (user + system) of the process over the repeats, and the machine's
load average: on a shared machine the CPU time is the figure to compare, the wall
time is what a user on an idle machine would see (about the CPU time). Alchemy
answers the same infer in about 0.01 s (issue 26); it is not installable here.
To time another checkout, run with ``PYTHONPATH=/path/to/checkout``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "mlnlite" / "examples"


def commands(result: str) -> dict[str, list[str]]:
    model, evidence = str(EXAMPLES / "smokers.mln"), str(EXAMPLES / "smokers.db")
    return {
        "mlnlite --help": ["--help"],
        "mlnlite experiment list": ["experiment", "list"],
        "mlnlite infer (marginals, -q Cancer)": [
            "infer", "-i", model, "-e", evidence, "-r", result, "-q", "Cancer"],
        "mlnlite infer -a (MAP, -q Smokes,Cancer)": [
            "infer", "-i", model, "-e", evidence, "-r", result, "-q", "Smokes,Cancer", "-a"],
    }


def time_once(argv: list[str]) -> tuple[float, float]:
    """Return (wall seconds, CPU seconds) of one fresh ``python -m mlnlite argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "mlnlite", *argv], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="fresh processes per command [5]")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cmds = commands(str(Path(tmp) / "out.result"))
        for argv in cmds.values():  # once each first: numba caches, disk caches
            time_once(argv)
        print(f"python {sys.version.split()[0]}, PYTHONPATH={os.environ.get('PYTHONPATH', '')!r}")
        print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores)")
        print(f"{'command':44s} {'wall s':>8s} {'cpu s':>8s}   (median of {args.repeat})")
        for name, argv in cmds.items():
            runs = [time_once(argv) for _ in range(args.repeat)]
            wall = statistics.median(r[0] for r in runs)
            cpu = statistics.median(r[1] for r in runs)
            print(f"{name:44s} {wall:8.3f} {cpu:8.3f}")
        print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
