"""Reader speed and memory on inputs that used to be slow (issue 25 item 17).

    PYTHONPATH=. python bench/bench_readers.py [--sizes-mb 1,2,4]

Cases, each in a fresh process (wall seconds, peak RSS):

* one ``.db`` line of many atoms (``Friends(Anna, Bob) !Smokes(Chris), ...``)
  of 1, 2 and 4 MB, against the shipped smokers model;
* the same atoms one per line (the common layout), for comparison;
* an integer type ``{1,...,n}`` for n = 10^5 and 10^6 (the largest mlnlite
  expands, ``MAX_RANGE``).

There is no peer figure: Alchemy's reader is not installable here. Run it once
with the old code on ``PYTHONPATH`` to compare.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

SMOKERS = Path(__file__).resolve().parents[1] / "mlnlite" / "examples" / "smokers.mln"

CHILD = """
import json, resource, sys, time
from mlnlite.io import read_mln
from mlnlite.io.db_reader import read_db
t = time.perf_counter()
mln = read_mln(sys.argv[1])
if len(sys.argv) > 2:
    db = read_db(sys.argv[2], mln)
    n = db.n_atoms
else:
    n = sum(len(c or ()) for c in mln.types.values())
print(json.dumps({"seconds": time.perf_counter() - t, "n": n,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

PEOPLE = ["Anna", "Bob", "Chris", "Daniel", "Edward", "Frank", "Gary", "Helen"]


def _atoms(n_bytes: int) -> list[str]:
    out, size, i = [], 0, 0
    while size < n_bytes:
        a, b = PEOPLE[i % 8], PEOPLE[(i * 7 + 3) % 8]
        atom = f"Friends({a}, {b})" if i % 3 else f"Smokes({a})"
        out.append(atom)
        size += len(atom) + 1
        i += 1
    return out


def _run(*files: Path) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, *map(str, files)], capture_output=True, text=True
    )
    if proc.returncode:
        return {"error": proc.stderr.strip().splitlines()[-1]}
    return json.loads(proc.stdout)


def main() -> None:
    """Print one row per case."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes-mb", default="1,2,4")
    args = ap.parse_args()
    import os

    print(f"# load average {os.getloadavg()[0]:.1f} (2 cores, shared machine)")
    print(f"{'case':<40}{'atoms/constants':>16}{'seconds':>9}{'peak MB':>9}")
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        for mb in [float(x) for x in args.sizes_mb.split(",")]:
            atoms = _atoms(int(mb * 1e6))
            for layout, sep in (("one line", " "), ("one atom a line", "\n")):
                db = tmp / "e.db"
                db.write_text(sep.join(atoms) + "\n")
                r = _run(SMOKERS, db)
                label = f".db {mb:g} MB, {layout}"
                if "error" in r:
                    print(f"{label:<40}{r['error']}")
                    continue
                print(f"{label:<40}{len(atoms):>16,}{r['seconds']:>9.2f}{r['rss_mb']:>9.0f}")
        for n in (100_000, 1_000_000):
            m = tmp / "r.mln"
            m.write_text(f"t = {{1,...,{n}}}\nP(t)\n1 P(x)\n")
            r = _run(m)
            label = f"type {{1,...,{n:,}}}"
            if "error" in r:
                print(f"{label:<40}{r['error'][:60]}")
                continue
            print(f"{label:<40}{r['n']:>16,}{r['seconds']:>9.2f}{r['rss_mb']:>9.0f}")


if __name__ == "__main__":
    main()
