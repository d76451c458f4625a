"""The structure grounder's compiled kernels equal the numpy formulas they replace."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.learning.structure.kernels import atom_keys, matched_pairs


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_atom_keys_equal_the_mixed_radix_formula(data):
    n_db = data.draw(st.integers(1, 4))
    arity = data.draw(st.integers(1, 3))
    n = data.draw(st.integers(0, 30))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    base = rng.integers(0, 100, n_db).astype(np.int64)
    strides = rng.integers(1, 9, (n_db, arity)).astype(np.int64)
    db = rng.integers(0, n_db, n).astype(np.int64)
    by_db = np.array([data.draw(st.booleans()) for _ in range(arity)])
    args = tuple(
        rng.integers(-1, 5, n_db if c else n).astype(np.int64) for c in by_db
    )  # -1: a constant missing from a database's type
    # The numpy formula the grounder used before.
    want = base[db].copy()
    bad = np.zeros(n, dtype=bool)
    for p in range(arity):
        col = args[p][db] if by_db[p] else args[p]
        bad |= col < 0
        want += col * strides[db, p]
    want[bad] = -1
    np.testing.assert_array_equal(atom_keys(base, strides, db, args, by_db), want)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.integers(0, 4), min_size=0, max_size=20), st.integers(0, 2**32 - 1))
def test_matched_pairs_equal_repeat_and_offsets(counts, seed):
    rng = np.random.default_rng(seed)
    cnt = np.array(counts, dtype=np.int64)
    m = int(cnt.sum()) + 3
    order = rng.permutation(m).astype(np.int64)
    lo = np.array([rng.integers(0, m - c + 1) for c in cnt], dtype=np.int64)
    hi = lo + cnt
    total = int(cnt.sum())
    li = np.repeat(np.arange(len(cnt)), cnt)
    off = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    ri = order[np.repeat(lo, cnt) + off]
    got_l, got_r = matched_pairs(order, lo, hi, total)
    np.testing.assert_array_equal(got_l, li)
    np.testing.assert_array_equal(got_r, ri)


@settings(max_examples=80, deadline=None)
@given(st.lists(st.integers(1, 4), min_size=1, max_size=12), st.integers(0, 2**32 - 1))
def test_touched_terms_equal_the_numpy_grouping(sizes, seed):
    from mlnlite.learning.structure.kernels import touched_terms

    rng = np.random.default_rng(seed)
    move_term = np.repeat(np.arange(len(sizes)), sizes).astype(np.int64)  # ascending
    term_start = np.searchsorted(move_term, np.arange(len(sizes) + 1))
    alive = rng.random(len(move_term)) < 0.8
    live = np.flatnonzero(alive)
    rows = np.sort(rng.choice(live, size=rng.integers(0, len(live) + 1), replace=False))
    c = rng.normal(size=len(rows))
    # The numpy path Scorer.one_weight_parts took before.
    terms = np.unique(move_term[rows])
    lo, hi = term_start[terms], term_start[terms + 1]
    sz = hi - lo
    offsets = np.cumsum(sz) - sz
    moves = np.repeat(lo, sz) + np.arange(sz.sum()) - np.repeat(offsets, sz)
    group = np.repeat(np.arange(len(terms)), sz)
    moves, group = moves[alive[moves]], group[alive[moves]]
    ptr = np.searchsorted(group, np.arange(len(terms) + 1))
    cc = np.zeros(len(moves))
    cc[np.searchsorted(moves, rows)] = c
    got = touched_terms(rows.astype(np.int64), c, move_term, term_start, alive)
    for g, w in zip(got, (terms, moves, ptr, cc), strict=True):
        np.testing.assert_array_equal(g, w)


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_atom_has_and_move_rows_equal_the_calls_they_fuse(data):
    # Session 10: atom_has = (truth_at(truth, atom_keys(...)) == value) and
    # atom_move_rows = atom_rows(atom_keys(...), ...), each in one call.
    from mlnlite.learning.structure.kernels import atom_has, atom_move_rows, atom_rows, truth_at

    n_db = data.draw(st.integers(1, 4))
    arity = data.draw(st.integers(1, 3))
    n = data.draw(st.integers(0, 30))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    base = rng.integers(0, 20, n_db).astype(np.int64)
    strides = rng.integers(1, 4, (n_db, arity)).astype(np.int64)
    db = rng.integers(0, n_db, n).astype(np.int64)
    by_db = np.array([data.draw(st.booleans()) for _ in range(arity)])
    args = tuple(rng.integers(-1, 3, n_db if c else n).astype(np.int64) for c in by_db)
    keys = atom_keys(base, strides, db, args, by_db)
    truth = rng.random(int(keys.max(initial=0)) + 1) < 0.5
    for value in (True, False):
        np.testing.assert_array_equal(
            atom_has(truth, base, strides, db, args, by_db, value), truth_at(truth, keys) == value
        )
    row_base = rng.integers(0, 50, n_db).astype(np.int64)
    np.testing.assert_array_equal(
        atom_move_rows(base, strides, db, args, by_db, row_base),
        atom_rows(keys, base, row_base, db),
    )


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_column_nonzeros_equal_the_scatters_and_selection_they_fuse(data):
    # Session 10: one call for Grounder.column + Scorer.parts + the non-zero selection.
    from mlnlite.learning.structure.kernels import (
        column_nonzeros,
        move_sums,
        scatter_add,
        scatter_violated,
    )

    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    n = data.draw(st.integers(1, 20))
    n0, k = data.draw(st.integers(0, 15)), data.draw(st.integers(1, 3))
    rows0 = rng.integers(-1, n, (n0, k)).astype(np.int64)
    w0 = rng.random(n0) * 3
    n_parts = data.draw(st.integers(0, 3))
    parts = [rng.integers(-1, n, data.draw(st.integers(1, 10))) for _ in range(n_parts)]
    ws = [rng.random(len(p)) * 3 for p in parts]  # order-sensitive sums
    rows1 = np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, dtype=np.int64)
    w1 = np.concatenate(ws) if ws else np.zeros(0)
    violated = n0 > 0 and data.draw(st.booleans())
    blocks = data.draw(st.booleans())
    n_moves = data.draw(st.integers(1, 20))
    per = rng.integers(1, 3, n_moves)
    ptr = np.concatenate([[0], np.cumsum(per)]).astype(np.int64)
    atoms = rng.integers(0, n, int(ptr[-1])).astype(np.int64)
    # the former sequence
    plus, minus = np.zeros(n), np.zeros(n)
    if violated:
        scatter_violated(rows0, w0, minus)
        minus = -minus
    for p, w in zip(parts, ws, strict=True):
        scatter_add(p.astype(np.int64), w, plus)
    if blocks:
        plus, minus = move_sums(ptr, atoms, plus), move_sums(ptr, atoms, minus)
    v = plus - minus
    want_rows = np.flatnonzero(v).astype(np.int32)
    rows, vals = column_nonzeros(n, rows0, w0, violated, rows1, w1, ptr, atoms, blocks)
    assert rows.dtype == np.int32
    np.testing.assert_array_equal(rows, want_rows)
    assert vals.tobytes() == v[want_rows].tobytes()
