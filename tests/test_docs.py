"""The API reference builds from the docstrings and notebooks, with warnings as errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_api_reference_builds_without_warnings(tmp_path: Path) -> None:
    out = tmp_path / "html"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(tmp_path / "doctrees"), "-c", "docs/api", ".", str(out)],
        cwd=ROOT, capture_output=True, text=True, env=env, timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    api = (out / "docs" / "api" / "api.html").read_text(encoding="utf-8")
    for name in ("read_mln", "infer_marginals", "GenerativeLearner", "StructureLearner"):
        assert name in api, f"{name} is not in the reference"
    assert "Parameters" in api  # napoleon turned the numpy sections into fields
    notebooks = sorted(p.stem for p in (out / "notebooks").glob("*.html"))
    assert notebooks == sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
