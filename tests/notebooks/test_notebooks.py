"""The notebooks in ``notebooks/``: stored without outputs, and each runs to its final assertions.

Every notebook has one code cell tagged ``parameters`` that sets ``SMALL = False``; the test
inserts ``SMALL = True`` after it (as papermill injects parameters) and executes the notebook
with nbclient in a kernel of this interpreter. Each notebook's last cell asserts the claim of
the figure it exists to show, so a notebook whose result drifts fails here.
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOK_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
KERNEL = "mlnlite-tests"
CELL_TIMEOUT = 600  # seconds; a notebook at its small setting takes well under a minute


def stored_state_problems(nb: nbformat.NotebookNode) -> list[str]:
    """Return what makes a stored notebook not clean: outputs, execution counts, parameters."""
    problems = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        if cell.get("outputs"):
            problems.append(f"cell {i} has stored outputs")
        if cell.get("execution_count") is not None:
            problems.append(f"cell {i} has execution count {cell.execution_count}")
    params = [c for c in nb.cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    if len(params) != 1:
        problems.append(f"{len(params)} cells tagged 'parameters' (need exactly one)")
    elif "SMALL = False" not in params[0].source.splitlines():
        problems.append("the parameters cell does not set SMALL = False")
    code = [c for c in nb.cells if c.cell_type == "code"]
    if not code or "assert " not in code[-1].source:
        problems.append("the last code cell asserts nothing")
    return problems


def with_small_setting(nb: nbformat.NotebookNode, extra: str = "") -> nbformat.NotebookNode:
    """Return a copy of ``nb`` with ``SMALL = True`` (and ``extra``) after its parameters cell."""
    nb = nbformat.from_dict(json.loads(json.dumps(nb)))
    i = next(k for k, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", []))
    cell = nbformat.v4.new_code_cell(f"SMALL = True  # injected by tests/notebooks\n{extra}")
    cell.metadata["tags"] = ["injected-parameters"]
    nb.cells.insert(i + 1, cell)
    return nb


@pytest.fixture(scope="module")
def kernel_dir(tmp_path_factory: pytest.TempPathFactory, monkeypatch_module) -> str:
    """A kernelspec running this interpreter, so notebooks see the project's environment."""
    base = tmp_path_factory.mktemp("jupyter")
    spec = base / "kernels" / KERNEL
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": KERNEL, "language": "python"})
    )
    monkeypatch_module.setenv("JUPYTER_PATH", str(base))
    monkeypatch_module.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    return str(base)


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as mp:
        yield mp


def test_there_are_notebooks():
    assert NOTEBOOKS, f"no notebooks in {NOTEBOOK_DIR}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_stored_without_outputs(path: Path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert stored_state_problems(nb) == [], (
        f"{path.name}: {stored_state_problems(nb)}; clear outputs before committing "
        "(Jupyter: Edit > Clear Outputs of All Cells)"
    )


def test_the_stored_state_check_can_fail():
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell("SMALL = False")
    params.metadata["tags"] = ["parameters"]
    ran = nbformat.v4.new_code_cell("assert 1 + 1 == 2")
    ran.execution_count = 3
    ran.outputs = [nbformat.v4.new_output("stream", name="stdout", text="stale\n")]
    nb.cells = [params, ran]
    assert stored_state_problems(nb) == [
        "cell 1 has stored outputs",
        "cell 1 has execution count 3",
    ]
    nb.cells = [nbformat.v4.new_code_cell("x = 1")]
    assert len(stored_state_problems(nb)) == 2  # no parameters cell, no final assertion
    assert (
        "SMALL = True"
        in with_small_setting(nbformat.v4.new_notebook(cells=[params])).cells[1].source
    )


# Modules a notebook needs beyond the test extra's core: it is skipped, saying so, without them.
REQUIRES = {
    "06_robot": ("robot", "pybullet", "open3d"),  # the robot/ package and the .[robot] extra
}

# Further runs of a notebook with more parameters injected: the paths a fresh clone takes.
VARIANTS = {
    "02_uwcse": {"without-shared-data": 'UWCSE_DIR = "/nonexistent/uw-cse"'},
}
RUNS = [(p, "") for p in NOTEBOOKS] + [
    (p, code) for p in NOTEBOOKS for code in VARIANTS.get(p.stem, {}).values()
]
RUN_IDS = [p.stem for p in NOTEBOOKS] + [
    f"{p.stem}-{name}" for p in NOTEBOOKS for name in VARIANTS.get(p.stem, {})
]


@pytest.mark.parametrize(("path", "extra"), RUNS, ids=RUN_IDS)
def test_runs_at_the_small_setting(path: Path, extra: str, kernel_dir: str):
    missing = [m for m in REQUIRES.get(path.stem, ()) if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(f"{path.name} needs {', '.join(missing)}: robot/ and its extra, '.[robot]'")
    if "open3d" in REQUIRES.get(path.stem, ()):
        from robot.libraries import import_open3d

        try:  # installed is not enough: a system library open3d links may be missing
            import_open3d()
        except (ImportError, OSError) as err:
            pytest.skip(f"{path.name} cannot load open3d: {err}")
    nb = with_small_setting(nbformat.read(path, as_version=4), extra)
    client = NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name=KERNEL,
        resources={"metadata": {"path": str(NOTEBOOK_DIR)}},
    )
    client.execute()  # raises CellExecutionError naming the cell and its traceback
    last = [c for c in nb.cells if c.cell_type == "code"][-1]
    assert not any(o.get("output_type") == "error" for o in last.outputs)
