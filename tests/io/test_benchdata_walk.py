"""Every .mln and .db file of the shared benchmark data reads (skipped when it is absent)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from mlnlite.errors import MLNTypeError
from mlnlite.io import read_dbs, read_mln

ROOT = Path(__file__).resolve().parents[2].parent / "shared" / "benchdata"
pytestmark = pytest.mark.skipif(
    not ROOT.is_dir(), reason=f"benchmark data not present at {ROOT} (only beside the project)"
)

# A file with a real error, which the reader must report rather than accept:
# State(t1, ART) swaps the arguments of State(state!, time).
KNOWN_BAD = {"pracmln-examples/hmm/mlns/hmm.mln": (MLNTypeError, "'ART' is not of type 'time'")}


def _mlns() -> list[Path]:
    return sorted(ROOT.rglob("*.mln")) if ROOT.is_dir() else []


def _included() -> set[Path]:
    out = set()
    for p in _mlns():
        for m in re.finditer(r'#include\s+"([^"]+)"', p.read_text(errors="replace")):
            out.add((p.parent / m.group(1)).resolve())
    return out


def _models() -> dict[Path, object]:
    included = _included()
    models = {}
    for p in _mlns():
        if p.resolve() in included or str(p.relative_to(ROOT)) in KNOWN_BAD:
            continue
        models[p] = read_mln(p)
    return models


def test_every_mln_file_reads():
    models = _models()
    assert len(models) >= 40
    for rel, (exc, text) in KNOWN_BAD.items():
        with pytest.raises(exc, match=re.escape(text)):
            read_mln(ROOT / rel)


def test_every_db_file_reads_against_its_model():
    models = _models()
    dbs = sorted(ROOT.rglob("*.db"))
    assert len(dbs) >= 50
    for d in dbs:
        near = [
            p for p in models if p.parent in (d.parent, d.parent.parent, d.parent.parent / "mlns")
        ]
        assert near, f"no model beside {d}"
        errors = []
        for p in near:
            try:
                read_dbs(d, models[p])
                break
            except Exception as e:  # noqa: BLE001 - collect, then report all
                errors.append(f"{os.path.relpath(p, ROOT)}: {e}")
        else:
            pytest.fail(f"{d} reads against none of its models: {errors}")
