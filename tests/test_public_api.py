"""The public API at the top of the package: lazy, complete, and the README's example runs."""

from __future__ import annotations

import doctest
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import mlnlite

ROOT = Path(__file__).resolve().parents[1]
# Slow to import, and not needed to read a model or answer a small query.
HEAVY = ("numba", "scipy.optimize", "matplotlib", "ray", "pybullet", "open3d", "gymnasium")


def _modules_after(code: str) -> set[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", f"{code}\nimport sys\nprint(' '.join(sys.modules))"],
        capture_output=True, text=True, env=env, cwd=ROOT, check=True,
    )
    return set(out.stdout.split())


@pytest.mark.parametrize(
    "code",
    [
        "import mlnlite",
        "import mlnlite as ml; ml.read_mln; ml.read_db; ml.MLN; ml.Database",
        "import mlnlite.cli; mlnlite.cli.build_parser()",
        "import mlnlite.inference, mlnlite.instruct, mlnlite.instruct.experiments",
    ],
)
def test_import_loads_no_heavy_library(code: str) -> None:
    loaded = _modules_after(code)
    bad = sorted(m for m in loaded if any(m == h or m.startswith(h + ".") for h in HEAVY))
    assert not bad, f"{code!r} imports {bad[:5]}"


def test_the_heavy_check_can_fail() -> None:
    assert "numba" in _modules_after("import mlnlite as ml; ml.map_state")


def test_every_public_name_resolves() -> None:
    for name in mlnlite.__all__:
        assert getattr(mlnlite, name) is not None, name
    assert set(mlnlite.__all__) <= set(dir(mlnlite))
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        mlnlite.nonsense  # noqa: B018


def test_readme_example_runs_as_a_doctest(monkeypatch: pytest.MonkeyPatch) -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```pycon\n(.*?)```", text, flags=re.S)
    assert blocks, "README.md has a ```pycon example"
    monkeypatch.chdir(ROOT)
    parser, runner = doctest.DocTestParser(), doctest.DocTestRunner(
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    for i, block in enumerate(blocks):
        test = parser.get_doctest(block, {}, f"README.md example {i + 1}", "README.md", 0)
        assert test.examples
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} README example lines failed (see above)"


def test_a_small_infer_that_does_not_lift_loads_no_scipy_or_numba(tmp_path: Path) -> None:
    # The liftability check runs on every `infer` (--lifted auto): the decomposition's
    # SciPy is imported only once a model lifts, and a small network is enumerated in numpy.
    ex = ROOT / "mlnlite" / "examples"
    code = (
        "from mlnlite.cli import main\n"
        f"assert main(['infer', '-i', {str(ex / 'smokers.mln')!r}, '-e', "
        f"{str(ex / 'smokers.db')!r}, '-q', 'Cancer', '-r', {str(tmp_path / 'o.result')!r}]) == 0"
    )
    loaded = _modules_after(code)
    bad = sorted(m for m in loaded if m.split(".")[0] in ("scipy", "numba"))
    assert not bad, f"a small infer imports {bad[:5]}"
