"""A missing optional system library skips the robot tests with a reason, never stops the suite."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Run before anything else (as a sitecustomize would): open3d fails to load as it does on a
# machine without libGL, with the OSError/ImportError that importorskip would not catch.
BREAK_OPEN3D = """
import builtins
real_import = builtins.__import__
def broken(name, *args, **kwargs):
    if name == "open3d" or name.startswith("open3d."):
        raise ImportError("libGL.so.1: cannot open shared object file (simulated)")
    return real_import(name, *args, **kwargs)
builtins.__import__ = broken
"""


def test_robot_tests_skip_with_a_reason_when_open3d_cannot_load(tmp_path: Path) -> None:
    # The suite's layout in miniature (tests/robot under a collected tests/), so the
    # robot conftest is met during collection, as `python -m pytest` meets it.
    robot_tests = tmp_path / "tests" / "robot"
    robot_tests.mkdir(parents=True)
    for name in ("conftest.py", "test_navigation.py"):
        shutil.copy(ROOT / "tests" / "robot" / name, robot_tests / name)
    (tmp_path / "site").mkdir()
    (tmp_path / "site" / "sitecustomize.py").write_text(BREAK_OPEN3D)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "site"), str(ROOT)])}
    # Both ways a user runs them: the whole suite, and the robot folder named directly
    # (there the conftest is loaded before collection, where a module-level skip is an error).
    for target in ("tests", "tests/robot"):
        out = subprocess.run(
            [sys.executable, "-m", "pytest", target, "-rs", "-q", "-p", "no:cacheprovider"],
            capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600,
        )
        report = out.stdout + out.stderr
        assert out.returncode == 5, report  # 5: every module skipped, nothing collected, no error
        assert "1 skipped" in out.stdout and "libGL.so.1" in out.stdout, report
        assert "cannot load open3d" in out.stdout and "error" not in out.stdout.lower(), report
