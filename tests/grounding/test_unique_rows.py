"""The grounder's row canonicalisation and de-duplication against plain Python.

``unique_rows`` (packed keys; flags over the key range where it is dense, a
sort otherwise) must give ``np.unique(axis=0, return_inverse=True)``;
``_canonical_codes`` (rows of ``2 * atom + negated`` codes, 0 removed) the rows
a set per row gives: duplicates merged, tautologies dropped, zeros first,
distinct rows in order with their counts. Random matrices (hypothesis), narrow
and wide value ranges, so both paths run.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.grounding.grounder import _canonical_codes, unique_rows


@st.composite
def matrices(draw, low=-3):
    n = draw(st.integers(0, 40))
    w = draw(st.integers(1, 4))
    hi = draw(st.sampled_from([3, 50, 10**6, 2**30]))
    dtype = draw(st.sampled_from([np.int32, np.int64]))
    vals = draw(st.lists(st.integers(low, hi), min_size=n * w, max_size=n * w))
    return np.array(vals, dtype=dtype).reshape(n, w)


@settings(max_examples=200, deadline=None)
@given(matrices())
def test_unique_rows_equals_numpy_unique(mat):
    got, inv = unique_rows(mat)
    if len(mat) == 0:
        assert len(got) == 0 and len(inv) == 0
        return
    want, want_inv = np.unique(mat, axis=0, return_inverse=True)
    assert got.dtype == mat.dtype
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(inv, want_inv.ravel())


def _reference(enc: np.ndarray) -> tuple[list[tuple[int, ...]], list[int]]:
    rows: Counter = Counter()
    w = enc.shape[1]
    for r in enc.tolist():
        codes = {c for c in r if c != 0}
        if not codes or any(c ^ 1 in codes for c in codes):
            continue  # empty, or an atom with both signs: a tautology
        rows[tuple([0] * (w - len(codes)) + sorted(codes))] += 1
    keys = sorted(rows)
    return keys, [rows[k] for k in keys]


@settings(max_examples=200, deadline=None)
@given(matrices(low=0))
def test_canonical_codes_equal_a_set_per_row(enc):
    want_rows, want_counts = _reference(enc)
    got, counts = _canonical_codes(enc.copy())
    assert [tuple(r) for r in got.tolist()] == want_rows
    assert counts.tolist() == want_counts
