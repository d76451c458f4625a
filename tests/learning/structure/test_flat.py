"""The flat groundings and their compiled step against the numpy path they replace (session 12).

* :meth:`FlatGrounder.extend` (compiled calls for a literal without new variables and for
  an evidence literal summed out or joined, the numpy path for the others) must build,
  step by step, the tables
  :meth:`Grounder.extend` builds (element for element, in the same order, the same
  weights and sample flags) for random clauses with repeated predicates of both signs,
  constants (some absent from a database), zero-arity literals, summed-out literals
  and sampled expansions (with the same random draws), and refuse with
  :class:`TooManyRowsError` exactly the steps the numpy path refuses under a row cap;
* :meth:`FlatGrounder.column` equals :meth:`Grounder.column_nonzeros` to the bit, without
  and with moves of several atoms (summed per move);
* :meth:`FlatGrounder.extend_column` (the step, and the column counted on its rows before
  they are gathered) equals :meth:`FlatGrounder.extend` followed by
  :meth:`FlatGrounder.column`;
* :func:`hide_flags_from` equals :func:`hide_flags`.
"""

from __future__ import annotations

import numpy as np
import pytest
from clause_strategies import DECL, PREDS, clauses
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.io import parse_db, parse_mln
from mlnlite.learning.structure.flat import FlatGrounder, hide_flags_from
from mlnlite.learning.structure.groundings import (
    Grounder,
    TooManyRowsError,
    hide_flags,
    hideable,
)
from mlnlite.learning.structure.world import build_world

PEOPLE = ["A", "B", "C"]
FOODS = ["F1", "F2"]


def _atoms() -> list[str]:
    out = [f"Smokes({p})" for p in PEOPLE] + [f"Cancer({p})" for p in PEOPLE]
    out += [f"Friends({p}, {q})" for p in PEOPLE for q in PEOPLE]
    return out + [f"Likes({p}, {f})" for p in PEOPLE for f in FOODS] + ["Sunny"]




@st.composite
def cases(draw):
    mln = parse_mln(DECL)
    atoms = _atoms()
    dbs = []
    for d in range(draw(st.integers(1, 3))):
        pool = atoms if d == 0 else [a for a in atoms if "C" not in a.split("(")[-1]]
        bits = draw(st.lists(st.booleans(), min_size=len(pool), max_size=len(pool)))
        dbs.append(parse_db("\n".join(a for a, b in zip(pool, bits, strict=True) if b)
                            or "Smokes(A)", mln))  # fmt: skip
    clause = draw(clauses())
    # Mostly the clause's own predicates: their literals have t1 tables.
    query = draw(st.lists(st.sampled_from(PREDS + [lit.pred for lit in clause] * 3),
                          min_size=1, max_size=3, unique=True))  # fmt: skip
    budget = draw(st.sampled_from([np.inf, np.inf, 2.0, 6.0]))
    cap = draw(st.sampled_from([np.inf, np.inf, 3.0, 15.0]))
    return mln, dbs, query, clause, budget, cap, draw(st.integers(0, 2**31))


def _tables_equal(flat, want) -> None:
    got_tabs = [flat.t0] + [flat.t1[j] for j in flat.t1]
    want_tabs = [want.t0] + [want.t1[j] for j in want.t1]
    assert list(flat.t1) == list(want.t1)
    for a, b in zip(got_tabs, want_tabs, strict=True):
        assert set(a.cols) == set(b.cols)
        for v in a.cols:
            np.testing.assert_array_equal(a.cols[v], b.cols[v])
        np.testing.assert_array_equal(a.db, b.db)
        np.testing.assert_array_equal(a.w, b.w)  # the same floats, not close ones
        np.testing.assert_array_equal(a.sample_flags(), b.sample_flags())
    assert (flat.sampled, flat.hidden_vars, flat.hidden_preds) == (
        want.sampled, want.hidden_vars, want.hidden_preds,
    )  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(cases())
def test_flat_steps_build_the_numpy_paths_tables(case):
    mln, dbs, query, clause, budget, cap, seed = case
    world = build_world(mln, dbs, query)
    arg_types = {n: d.arg_types for n, d in mln.predicates.items()}
    numpy_path = Grounder(world, arg_types, budget=budget, n_samples=3,
                          rng=np.random.default_rng(seed))  # fmt: skip
    flat_gr = Grounder(world, arg_types, budget=budget, n_samples=3,
                       rng=np.random.default_rng(seed))  # fmt: skip
    fused_gr = Grounder(world, arg_types, budget=budget, n_samples=3,
                        rng=np.random.default_rng(seed))  # fmt: skip
    flat, fused = FlatGrounder(flat_gr), FlatGrounder(fused_gr)
    numpy_path.row_cap = flat_gr.row_cap = fused_gr.row_cap = cap
    want, got, got2 = numpy_path.empty(), flat.empty(), fused.empty()
    no_moves = np.zeros(1, dtype=np.int64)
    # Moves of one or two atoms (a random partition of the rows), as '!' blocks make them.
    rng = np.random.default_rng(seed)
    order = rng.permutation(world.n_rows)
    cuts = np.flatnonzero(rng.random(world.n_rows) < 0.6)
    ptr = np.unique(np.concatenate([[0], cuts, [world.n_rows]])).astype(np.int64)
    blocks = (ptr, order.astype(np.int64))  # every row in one move
    for i, lit in enumerate(clause):
        hide = hideable(clause, i, set(query))
        try:
            want = numpy_path.extend(want, lit, hide=hide)
        except TooManyRowsError:
            with pytest.raises(TooManyRowsError):
                flat.extend(got, lit, hide)
            with pytest.raises(TooManyRowsError):
                fused.extend_column(got2, lit, hide, no_moves, no_moves, False)
            return
        got, peak = flat.extend(got, lit, hide)
        assert peak <= cap
        _tables_equal(got, want)
        assert got.rows == want.rows
        rows, vals = flat.column(got, no_moves, no_moves, False)
        want_rows, want_vals = numpy_path.column_nonzeros(want, no_moves, no_moves, False)
        np.testing.assert_array_equal(rows, want_rows)
        np.testing.assert_array_equal(vals, want_vals)
        b_rows, b_vals = flat.column(got, *blocks, True)
        want_b = numpy_path.column_nonzeros(want, *blocks, True)
        np.testing.assert_array_equal(b_rows, want_b[0])
        np.testing.assert_array_equal(b_vals, want_b[1])
        moves = (*blocks, True) if i % 2 else (no_moves, no_moves, False)  # both, in turn
        got2, peak2, rows2, vals2 = fused.extend_column(got2, lit, hide, *moves)
        assert peak2 == peak
        _tables_equal(got2, want)
        np.testing.assert_array_equal(rows2, want_b[0] if i % 2 else want_rows)
        np.testing.assert_array_equal(vals2, want_b[1] if i % 2 else want_vals)
        _tables_equal(flat.of(want), want)  # the conversion keeps every table
    assert numpy_path.n_sampled == flat_gr.n_sampled == fused_gr.n_sampled  # the same draws


@settings(max_examples=200, deadline=None)
@given(clauses(max_literals=5), st.lists(st.sampled_from(PREDS), max_size=3), st.data())
def test_hide_flags_from_the_prefix_bits_equal_hide_flags(clause, query, data):
    start = data.draw(st.integers(0, len(clause)))
    before = 0
    for lit in clause[:start]:
        for v in lit.variables():
            before |= 1 << v
    got = hide_flags_from(clause, set(query), start, before)
    assert got == hide_flags(clause, set(query), start)
