"""--address / --workers without --backend ray are refused, not silently ignored."""

from __future__ import annotations

from pathlib import Path

import pytest

import mlnlite
from mlnlite.cli import main

EXAMPLES = Path(mlnlite.__file__).parent / "examples"


@pytest.mark.parametrize("flags, named", [
    (["--workers", "2"], "--workers is"),
    (["--address", "auto"], "--address is"),
    (["--address", "auto", "--workers", "4"], "--address and --workers are"),
])
def test_ray_flags_without_the_ray_backend_are_an_error(tmp_path, capsys, flags, named) -> None:
    mln, db = str(EXAMPLES / "smokers.mln"), str(EXAMPLES / "smokers.db")
    out = tmp_path / "out"
    for cmd in (["infer", "-i", mln, "-e", db, "-q", "Smokes", "-r", str(out), "-a"],
                ["learnwts", "-i", mln, "-t", db, "-o", str(out), "-g"]):
        assert main([*cmd, *flags]) == 1
        err = capsys.readouterr().err
        assert named in err and "add --backend ray" in err and "Traceback" not in err
        assert not out.exists()
