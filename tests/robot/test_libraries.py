"""The robot's libraries load without system packages and print nothing into the user's output."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _run(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=300)


def test_importing_the_robot_prints_nothing() -> None:
    out = _run("import robot.sim, robot.perception, robot.env")
    assert out.returncode == 0, out.stderr
    assert out.stdout == "", out.stdout
    assert "build time" not in out.stderr and "Open3D" not in out.stderr, out.stderr


def test_open3d_loads_where_the_system_has_no_libusb() -> None:
    # The system's libusb, when there is one, is hidden: open3d must load from the wheel's.
    code = (
        "import ctypes, robot.libraries as lib\n"
        "real = ctypes.CDLL\n"
        "def no_system_libusb(name, *a, **k):\n"
        "    if name == 'libusb-1.0.so.0': raise OSError('hidden by the test')\n"
        "    return real(name, *a, **k)\n"
        "ctypes.CDLL = no_system_libusb\n"
        "lib.import_open3d()\n"
        "print('loaded')"
    )
    out = _run(code)
    assert out.returncode == 0 and out.stdout.strip() == "loaded", out.stderr
