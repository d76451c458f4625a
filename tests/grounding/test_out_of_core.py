"""A generated network bigger than --max-memory, ground to disk and solved in subprocesses.

The in-memory grounder refuses the model within the budget; ``--grounder auto``
then grounds in DuckDB (memory limit half the budget, spilling to disk) and
streams the network to a ``.mlnnet``; MaxWalkSAT runs over the memory-mapped
network. Peak RSS is each child's ``ru_maxrss`` (the resource usage ``os.wait4``
returns), set against that of a process that only imports the same modules.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("duckdb")
pytest.importorskip("pyarrow")

ROOT = Path(__file__).resolve().parents[2]
N = 100  # records: the transitive rule alone has N^3 = 10^6 groundings
BUDGET_MB = 100
IMPORTS = ("import resource, mlnlite.cli.ground, mlnlite.grounding.sql, duckdb, pyarrow, "
           "mlnlite.inference.map.walksat, mlnlite.grounding.network_file; "
           "mlnlite.grounding.sql.connect().execute('select 1'); "
           "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")


def _run(args: list[str], tmp: Path) -> tuple[subprocess.CompletedProcess, float]:
    """Run a child; return it and its own peak RSS in MB (``os.wait4``'s resource usage)."""
    out, err = tmp / "child.out", tmp / "child.err"
    with out.open("w") as fo, err.open("w") as fe:
        child = subprocess.Popen([sys.executable, *args], stdout=fo, stderr=fe, text=True,
                                 env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd=ROOT)
        _, status, usage = os.wait4(child.pid, 0)
        child.returncode = os.waitstatus_to_exitcode(status)
    p = subprocess.CompletedProcess(args, child.returncode, out.read_text(), err.read_text())
    return p, usage.ru_maxrss / 1024


def test_network_bigger_than_the_budget_is_ground_to_disk_and_solved(tmp_path):
    model = tmp_path / "er.mln"
    model.write_text(
        "Similar(rec, rec)\nSameAs(rec, rec)\n1.5 Similar(x, y) => SameAs(x, y)\n"
        "-1 SameAs(x, y)\n1 SameAs(x, y) ^ SameAs(y, z) => SameAs(x, z)\n"
    )
    ev = tmp_path / "ev.db"
    ev.write_text("".join(f"Similar(R{i}, R{(i * 7 + 1) % N})\n" for i in range(N)))
    base = ["-m", "mlnlite"]
    common = ["-i", str(model), "-e", str(ev), "-q", "SameAs", "--max-memory", f"{BUDGET_MB}M"]
    # The in-memory grounder refuses within this budget ...
    p, _ = _run([*base, "ground", *common], tmp_path)
    assert p.returncode == 1 and "above the --max-memory budget" in p.stderr, p.stderr
    # ... the fixed cost of grounding to disk: a process that only imports what grounding
    # needs, and one that grounds a 10-record model the same way (the imports, DuckDB's
    # start, numba's runtime and the compiled kernels it loads: not the data's memory) ...
    p, baseline = _run(["-c", IMPORTS], tmp_path)
    assert p.returncode == 0, p.stderr
    baseline = max(baseline, int(p.stdout.split()[-1]) / 1024)
    small = tmp_path / "small.db"
    small.write_text("".join(f"Similar(R{i}, R{(i * 7 + 1) % 10})\n" for i in range(10)))
    p, fixed = _run([*base, "ground", "-i", str(model), "-e", str(small), "-q", "SameAs",
                     "--grounder", "duckdb", "--out", str(tmp_path / "small.mlnnet"),
                     "--max-memory", f"{BUDGET_MB}M"], tmp_path)
    assert p.returncode == 0, p.stderr
    baseline = max(baseline, fixed)
    # ... and auto grounds it in DuckDB, streaming to disk.
    net = tmp_path / "er.mlnnet"
    p, peak_ground = _run([*base, "ground", *common, "--grounder", "auto", "--out", str(net),
                           "--temp-dir", str(tmp_path / "spill")], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "grounder:          duckdb" in p.stdout
    clauses = int(p.stdout.split("ground clauses:")[1].split()[0].replace(",", ""))
    assert clauses > 900_000
    in_memory_mb = clauses * 133 / 1e6  # the in-memory network's measured bytes per clause
    assert in_memory_mb > BUDGET_MB
    assert peak_ground < baseline + BUDGET_MB, (peak_ground, baseline, fixed)
    # MaxWalkSAT over the memory-mapped network (the MIP is refused: too big for the budget).
    out = tmp_path / "map.result"
    p, peak_infer = _run([*base, "infer", "--network", str(net), "-a", "-r", str(out),
                          "--max-memory", str(BUDGET_MB * 1e6), "-mwsMaxSteps", "200000",
                          "--time-limit", "60"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "MaxWalkSAT over the network on disk instead" in p.stderr
    assert len(out.read_text().splitlines()) == N * N
    # The kernels' per-clause bookkeeping (about 80 bytes a clause) and numba's compiler
    # are in RAM; the network's arrays are paged from the file.
    assert peak_infer < baseline + 3 * BUDGET_MB, (peak_infer, baseline)
    print(f"baseline {baseline:.0f} MB, ground {peak_ground:.0f} MB, infer {peak_infer:.0f} MB, "
          f"in-memory network {in_memory_mb:.0f} MB")
