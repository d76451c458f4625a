"""docs/ARCHITECTURE.md's import rules, checked by parsing every import of the package.

Every ``import`` and ``from ... import`` counts, wherever it is (module level,
inside a function, under ``if TYPE_CHECKING``): a rule that only holds at
import time would still let the layers grow into each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "mlnlite"

# Which top-level parts of mlnlite each layer may import (besides itself).
ALLOWED = {
    "errors": set(),
    "logic": {"errors"},
    "io": {"errors", "logic"},
    "grounding": {"errors", "logic"},
    "inference": {"errors", "logic", "grounding"},
    "learning": {"errors", "logic", "io", "grounding", "inference"},
    "distributed": {"errors", "logic", "io", "grounding", "inference", "learning"},
}
# Every layer may make its package's exports lazy (mlnlite/_lazy.py imports nothing of ours)
# and take distinct values by sorting (mlnlite/_sorted_sets.py imports only numpy).
BASE = {"_lazy", "_sorted_sets"}
ALLOWED = {layer: allowed | BASE for layer, allowed in ALLOWED.items()} | {b: set() for b in BASE}
# Inside logic, clause generation points one way.
LOGIC_ALLOWED = {
    "syntax": set(),
    "database": {"tables"},
    "tables": set(),
    "model": {"syntax", "database"},
    "cnf": {"syntax", "database", "model"},
}
ENGINE_FORBIDDEN = ("mlnlite.instruct", "domains", "robot")


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, module: str | None = None) -> list[tuple[str, int]]:
    """Return ``(imported module, line)`` for every import in a file, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    here = (module or _module_name(path)).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((alias.name, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((name, node.lineno))
            # `from mlnlite import grounding`, `from . import cnf` import a submodule.
            out.extend((f"{name}.{alias.name}", node.lineno) for alias in node.names)
    return out


def _files() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if ".venv" not in p.parts)


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "mlnlite" else None


def test_the_parser_sees_imports(tmp_path):
    # The checker itself must be able to fail: a planted bad import is found.
    bad = PACKAGE / "logic" / "syntax.py"
    found = {m for m, _ in _imports(bad)}
    assert "mlnlite.errors" in found
    sample = tmp_path / "x.py"
    sample.write_text("def f():\n    from mlnlite.grounding import ground\nfrom . import cnf\n")
    got = _imports(sample, "mlnlite.logic.x")
    assert ("mlnlite.grounding", 2) in got
    assert ("mlnlite.logic.cnf", 3) in got


def test_engine_never_imports_the_instruction_framework():
    bad = []
    for path in _files():
        module = _module_name(path)
        layer = _layer(module)
        if layer in ("instruct", "cli"):
            # The CLI is the front door of both (``mlnlite experiment``).
            continue
        for name, line in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in ENGINE_FORBIDDEN):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_layers_point_one_way(layer):
    bad = []
    for path in _files():
        if _layer(_module_name(path)) != layer:
            continue
        for name, line in _imports(path):
            target = _layer(name)
            if name == "mlnlite" or target is None or target == layer:
                continue
            if target not in ALLOWED[layer]:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert not bad, "\n".join(bad)


def test_clause_generation_points_one_way_inside_logic():
    bad = []
    for path in sorted((PACKAGE / "logic").glob("*.py")):
        here = path.stem
        if here == "__init__":
            continue
        for name, line in _imports(path):
            parts = name.split(".")
            if parts[:2] != ["mlnlite", "logic"] or len(parts) < 3:
                continue
            if parts[2] not in LOGIC_ALLOWED[here]:
                bad.append(f"logic/{path.name}:{line} imports {name}")
    assert not bad, "\n".join(bad)


def test_no_package_cycles():
    import networkx as nx

    graph = nx.DiGraph()
    for path in _files():
        src = _layer(_module_name(path))
        for name, _ in _imports(path):
            dst = _layer(name)
            if src and dst and src != dst:
                graph.add_edge(src, dst)
    cycles = list(nx.simple_cycles(graph))
    assert not cycles, cycles
