"""ground_to_disk's one-pass path (dense atom ids, packed rows spilled to range buckets,
merged by a compiled pass) against the in-memory grounder array for array, and against
the DuckDB GROUP BY path it replaces, on random models whose rows merge across clauses
(units of both signs, evidence removing literals, repeated literals) with awkward weights."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mlnlite.grounding import ground
from mlnlite.grounding.network_file import open_network
from mlnlite.io import parse_mln
from mlnlite.io.db_reader import parse_db

pytest.importorskip("duckdb")
pytest.importorskip("pyarrow")

ARRAYS = ("clause_ptr", "clause_lits", "weights", "hard", "clause_origin", "multiplicity",
          "atom_predicate", "atom_args", "is_query", "block_ptr", "block_atoms")
TYPES = """
t = {A, B, C, D}
P(t)
Q(t, t)
R(t)
"""
# Clauses whose groundings give equal rows: P(x) from several of them (the Q literal
# removed by evidence, or repeated literals merged), !P(x) flipped to P(x) of negated
# weight, Q(x, y) v Q(y, x) from both orders, hard ones merging with soft ones.
FORMULAS = ["{w} P(x)", "{w} !P(x)", "{w} Q(x, y) => P(x)", "{w} P(x) v P(y) v Q(x, y)",
            "{w} Q(x, y) v Q(y, x)", "{w} !Q(x, y) v P(y)", "{w} P(x) v R(x)", "{w} R(x) v P(x)",
            "{w} !R(x) v !R(x) v P(x)", "P(x) v R(x).", "{w} Q(x, x) => R(x)",
            "{w} Q(x, y) ^ Q(y, z) => Q(x, z)"]
WEIGHTS = [0.1, 0.7, -0.3, 1 / 3, 2.2, -1e-3, 0.0, 5e15]
LINES = ["P(A)", "!P(B)", "Q(A,B)", "!Q(B,A)", "Q(C,C)", "R(D)", "!R(A)", "0.3 P(C)",
         "0.6 R(B)", "?Q(D,A)"]


def _net(formulas, lines):
    mln = parse_mln(TYPES + "\n".join(formulas) + "\n")
    return mln, parse_db("\n".join(lines) + "\n", mln)


def _same(a, b):
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.fixture
def small_spill(monkeypatch):
    """Few buckets and one bucket per merge group, so group boundaries are exercised."""
    from mlnlite.grounding import sql

    monkeypatch.setattr(sql, "SPILL_BUCKETS", 3)
    monkeypatch.setattr(sql, "MIN_MERGE_ROWS", 1)
    monkeypatch.setattr(sql, "MIN_SQL_BOUND", 0)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(FORMULAS), st.sampled_from(WEIGHTS)),
                min_size=1, max_size=6),
       st.lists(st.sampled_from(LINES), max_size=6, unique=True),
       st.sampled_from(["P", "P,Q", "P,Q,R", "Q,R"]), st.booleans())
def test_one_pass_equals_memory_and_the_group_by_path(tmp_path_factory, small_spill, formulas,
                                                      lines, query, propagate):
    from mlnlite.errors import MLNError
    from mlnlite.grounding import sql

    mln, db = _net([f.format(w=w) for f, w in formulas], lines)
    try:
        want = ground(mln, db, query, propagate=propagate)
    except MLNError as err:
        with pytest.raises(type(err)):
            sql.ground_to_disk(mln, db, tmp_path_factory.mktemp("e") / "n.mlnnet", query,
                               propagate=propagate)
        return
    path = tmp_path_factory.mktemp("one") / "n.mlnnet"
    stats = sql.ground_to_disk(mln, db, path, query, propagate=propagate, max_memory=1e9)
    assert stats["one_pass"] == 1.0
    fast = open_network(path)
    _same(want, fast)  # weights bit for bit: the same sums in the same order
    assert stats["evidence_violated_soft_weight"] == pytest.approx(
        want.stats.get("evidence_violated_soft_weight", 0.0))
    # The GROUP BY path (what runs where the dense layout does not fit) agrees.
    old = tmp_path_factory.mktemp("old") / "n.mlnnet"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sql, "_dense_layout", lambda prep, budget: None)
        assert sql.ground_to_disk(mln, db, old, query, propagate=propagate)["one_pass"] == 0.0
    slow = open_network(old)
    for name in ("clause_ptr", "clause_lits", "hard", "clause_origin", "multiplicity"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    assert np.allclose(fast.weights, slow.weights, rtol=1e-12, atol=1e-12)


def test_a_layout_too_wide_for_one_int64_takes_the_group_by_path(tmp_path):
    """Dense ids of 10^6 atoms do not pack three literals and a tag into 63 bits."""
    from mlnlite.grounding import sql
    from mlnlite.grounding.grounder import _prepare

    consts = ", ".join(f"c{i}" for i in range(1000))
    mln = parse_mln(f"t = {{{consts}}}\nQ(t, t)\n1.0 Q(x, y) ^ Q(y, z) => Q(x, z)\n")
    db = parse_db("Q(c1,c2)\n", mln)
    prep = _prepare(mln, db, "Q", (), (), False, None, False)
    assert sql._dense_layout(prep, 4e9) is None
    small = parse_mln("t = {a, b, c}\nQ(t, t)\n1.0 Q(x, y) ^ Q(y, z) => Q(x, z)\n")
    prep = _prepare(small, parse_db("Q(a,b)\n", small), "Q", (), (), False, None, False)
    assert sql._dense_layout(prep, 4e9) is not None


def test_a_hard_clause_the_evidence_breaks_is_refused_with_its_count(tmp_path):
    from mlnlite.errors import UnsatisfiableError
    from mlnlite.grounding.sql import ground_to_disk

    mln, db = _net(["P(x) v R(x).", "0.5 P(x)"], ["!P(A)", "!R(A)", "!P(B)", "!R(B)"])
    with pytest.raises(UnsatisfiableError, match="2 groundings false"):
        ground_to_disk(mln, db, tmp_path / "n.mlnnet", "P,R")
    assert not (tmp_path / "n.mlnnet").exists()
    assert not list(tmp_path.glob("n.mlnnet.partial-*"))


@pytest.mark.parametrize("slots", [1, 7, 40, 10**6])
def test_incidence_filled_by_atom_ranges_equals_the_in_memory_one(tmp_path, slots):
    """The writer fills the atom-to-clause incidence one range of atoms at a time
    (``slots`` slots of RAM; 1: an atom per range) and reads clauses in chunks."""
    from mlnlite.grounding.network_file import NetworkWriter, write_network
    from mlnlite.inference.arrays import kernel_net

    mln, db = _net(["0.5 Q(x, y) ^ Q(y, z) => Q(x, z)", "1.1 P(x) v R(x)", "-0.2 !P(x)"],
                   ["Q(A,B)", "!R(A)"])
    net = ground(mln, db, "P,Q,R")
    with pytest.MonkeyPatch.context() as mp:
        orig = NetworkWriter._write_occurrences
        mp.setattr(NetworkWriter, "_write_occurrences",
                   lambda self, n: orig(self, n, chunk=13))  # clause chunks of ~13 literals
        disk = open_network(write_network(net, tmp_path / "n.mlnnet", chunk=5,
                                          incidence_bytes=5 * slots))
    for built, stored in zip(kernel_net(net)[2:], disk.occurrences, strict=True):
        assert np.array_equal(built, stored)
