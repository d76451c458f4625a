"""Issue 25 item 9: exact inference on a component too big to enumerate is refused.

Not OverflowError: ``2.0 ** n`` overflows beyond 1,023 free atoms; worlds are counted in log2.
"""

from __future__ import annotations

import pytest

from mlnlite.cli import main

N = 1100  # free atoms in one connected component: 2^1100 worlds


@pytest.fixture
def chain(tmp_path):
    m, e = tmp_path / "chain.mln", tmp_path / "chain.db"
    m.write_text(f"t = {{1,...,{N}}}\nP(t)\nNext(t, t)\n1 Next(x, y) ^ P(x) => P(y)\n")
    e.write_text("".join(f"Next({i}, {i + 1})\n" for i in range(1, N)))
    return m, e


@pytest.mark.parametrize("mode", [[], ["-a"]])
def test_exact_refuses_a_component_beyond_float_range(chain, tmp_path, capsys, mode):
    m, e = chain
    out = tmp_path / "r.result"
    assert main(["infer", "-i", str(m), "-e", str(e), "-q", "P", "-r", str(out), "--exact",
                 *mode]) == 1  # fmt: skip
    err = capsys.readouterr().err
    assert "Traceback" not in err and "OverflowError" not in err
    assert f"refuses a connected component of {N:,} atoms and 2^{N:,} worlds" in err
    assert "drop --exact" in err
    assert not out.exists()


def test_exact_still_enumerates_small_components(tmp_path, capsys):
    m = tmp_path / "m.mln"
    m.write_text("t = {A, B}\nP(t)\nQ(t)\n1 P(x) => Q(x)\n")
    out = tmp_path / "r.result"
    assert main(["infer", "-i", str(m), "-q", "P,Q", "-r", str(out), "--exact"]) == 0
    assert len(out.read_text().splitlines()) == 4
