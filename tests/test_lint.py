"""``ruff check .`` passes (the rules in pyproject.toml): the README's test command enforces it."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff() -> list[str]:
    exe = Path(sys.executable).with_name("ruff")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("ruff")
    if found:
        return [found]
    pytest.fail("ruff is not installed: it comes with the '.[test]' extra")


def test_ruff_finds_nothing() -> None:
    out = subprocess.run(
        [*_ruff(), "check", "--no-cache", "."], cwd=ROOT, capture_output=True, text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_can_fail(tmp_path: Path) -> None:
    (tmp_path / "bad.py").write_text("import os\n")
    out = subprocess.run(
        [*_ruff(), "check", "--no-cache", "--isolated", "--select", "F401", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert out.returncode == 1 and "F401" in out.stdout
