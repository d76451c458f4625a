"""``mlnlite experiment list`` lists without importing the domains' dependencies.

The listing reads the experiment definitions only; gymnasium (imported by
``domains/__init__`` to register the environments) and numba stay unloaded,
checked in a fresh interpreter's ``sys.modules``. After a listing in the same
process, ``import domains`` still registers the environments.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

LIST_AND_REPORT = """
import io, json, sys, contextlib
from mlnlite.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    status = main(["experiment", "list"])
loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("gymnasium", "numba", "domains"))
import domains, gymnasium
print(json.dumps({"status": status, "lines": out.getvalue().splitlines(), "loaded": loaded,
                  "registered": all(e in gymnasium.registry for e in domains.ENV_IDS)}))
"""


def test_experiment_list_imports_no_gymnasium_and_registration_still_works():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run(
        [sys.executable, "-c", LIST_AND_REPORT],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        cwd=ROOT,
    )
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got["status"] == 0
    assert got["loaded"] == []
    names = [line.split()[0] for line in got["lines"]]
    from mlnlite.instruct.experiments.catalog import names as every

    assert names == every()
    assert got["registered"]
