"""The sort-based distinct values equal numpy's, and the engine does not call numpy's hash path."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from mlnlite._sorted_sets import union, unique

DTYPES = st.sampled_from([np.int8, np.int32, np.int64, np.uint16, np.float64, np.bool_])


@st.composite
def arrays(draw, dtype=None):
    dtype = dtype or draw(DTYPES)
    shape = draw(st.sampled_from([(0,), (1,), (7,), (40,), (3, 5)]))
    elements = hnp.from_dtype(np.dtype(dtype), allow_infinity=True)
    return draw(hnp.arrays(dtype, shape, elements=elements))


@given(arrays())
def test_unique_equals_numpy(a):
    want, got = np.unique(a), unique(a)
    assert got.dtype == want.dtype
    np.testing.assert_array_equal(got, want)  # NaNs merged as numpy merges them


@given(st.data())
def test_union_equals_numpy(data):
    dtype = data.draw(DTYPES)
    a, b = data.draw(arrays(dtype)), data.draw(arrays(data.draw(DTYPES)))
    want, got = np.union1d(a, b), union(a, b)
    assert got.dtype == want.dtype
    np.testing.assert_array_equal(got, want)


def test_the_engine_never_calls_numpys_hash_unique():
    """A plain ``np.unique(x)`` / ``np.union1d`` / ``np.intersect1d`` in mlnlite is a slow path."""
    root = Path(__file__).resolve().parents[1] / "mlnlite"
    plain = re.compile(r"np\.(unique|union1d|intersect1d|setdiff1d)\(")
    found = []
    for path in root.rglob("*.py"):
        if path.name == "_sorted_sets.py":
            continue
        text = path.read_text()
        for m in plain.finditer(text):
            depth, end = 0, m.end() - 1
            for end in range(m.end() - 1, len(text)):  # the call's text, to its closing paren
                depth += {"(": 1, ")": -1}.get(text[end], 0)
                if depth == 0:
                    break
            call = text[m.start(): end + 1]
            if m.group(1) == "unique" and re.search(r"return_\w+\s*=|axis\s*=", call):
                continue  # the sort path (numpy sorts when asked for an inverse or counts)
            line = text.count("\n", 0, m.start()) + 1
            found.append(f"{path.relative_to(root.parent)}:{line}: {call[:60]}")
    assert not found, "use mlnlite._sorted_sets.unique / union:\n" + "\n".join(found)
