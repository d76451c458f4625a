"""``.ci/run`` runs the README's test command, character for character."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```bash\n(.*?)```", readme, flags=re.S)
    assert block, "README.md starts with a bash block of two commands"
    commands = block.group(1).strip().splitlines()
    assert len(commands) == 2
    ci = [
        line for line in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
        if line.strip() and not line.startswith("#")
    ]
    assert commands[1] in ci
    # Everything else in .ci/run only sets things up for the shell: no hidden install.
    others = [line for line in ci if line != commands[1]]
    assert all(re.match(r"(set |cd |export [A-Z_]+=)", line) for line in others), others
