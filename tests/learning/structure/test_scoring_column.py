"""The candidate column built from its parts equals scipy's dense-to-sparse conversion."""

import numpy as np
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mlnlite.learning.structure.scoring import _column

values = st.sampled_from([0.0, 0.0, 1.0, -1.0, 2.5, -0.125, 3.0, 1e-300])


@given(arrays(np.float64, st.integers(0, 60), elements=values))
def test_column_is_csc_matrix_of_the_dense_vector(v):
    got, want = _column(v), sp.csc_matrix(v.reshape(-1, 1))
    assert got.shape == want.shape == (len(v), 1)
    assert got.format == "csc" and got.dtype == want.dtype
    assert got.indices.dtype == want.indices.dtype and got.indptr.dtype == want.indptr.dtype
    np.testing.assert_array_equal(got.indptr, want.indptr)
    np.testing.assert_array_equal(got.indices, want.indices)
    np.testing.assert_array_equal(got.data, want.data)
    np.testing.assert_array_equal(got.toarray(), v.reshape(-1, 1))
