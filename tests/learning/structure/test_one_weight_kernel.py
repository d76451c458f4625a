"""The one-weight Newton search gives the same floats as the former kernels (kept here).

The search now computes a trial point's gain and derivatives in one pass and the
values at ``u = 0`` once; the former version (gain and slope in separate passes,
the softplus at zero recomputed at every trial) is the oracle, compiled by numba as
it was, so the comparison is bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.learning.structure.kernels import (
    _log1p_sum_exp_where,
    _nonzero_live,
    one_weight_gain,
    one_weight_gain_grouped,
    touched_terms,
)

# ---- the former kernels (mlnlite/learning/structure/kernels.py at c8ff121), the oracle


@numba.njit
def _softplus(x: float) -> float:
    if x > 0:
        return x + np.log1p(np.exp(-x))
    return np.log1p(np.exp(x))


@numba.njit
def _gain(z: np.ndarray, c: np.ndarray, a: np.ndarray, precision: float, u: float) -> float:
    s = 0.0
    for r in range(len(z)):
        s += a[r] * (_softplus(z[r]) - _softplus(z[r] - c[r] * u))
    return s - 0.5 * precision * u * u


@numba.njit
def _binary_slope(
    z: np.ndarray, c: np.ndarray, a: np.ndarray, precision: float, u: float
) -> tuple[float, float]:
    g = -precision * u
    h = -precision
    for r in range(len(z)):
        p = 1.0 / (1.0 + np.exp(-(z[r] - c[r] * u)))  # probability of the flipped world
        g += a[r] * c[r] * p
        h -= a[r] * c[r] * c[r] * p * (1.0 - p)
    return g, h


@numba.njit
def _log1p_sum_exp(y: np.ndarray, lo: int, hi: int) -> float:
    """Return ``log(1 + sum(exp(y[lo:hi])))`` without overflow."""
    m = 0.0
    for k in range(lo, hi):
        if y[k] > m:
            m = y[k]
    s = np.exp(-m)
    for k in range(lo, hi):
        s += np.exp(y[k] - m)
    return m + np.log(s)


@numba.njit
def _grouped_gain(
    z: np.ndarray, c: np.ndarray, ptr: np.ndarray, a: np.ndarray, precision: float, u: float
) -> float:
    y = z - c * u
    s = 0.0
    for g in range(len(a)):
        s += a[g] * (_log1p_sum_exp(z, ptr[g], ptr[g + 1]) - _log1p_sum_exp(y, ptr[g], ptr[g + 1]))
    return s - 0.5 * precision * u * u


@numba.njit
def _grouped_slope(
    z: np.ndarray, c: np.ndarray, ptr: np.ndarray, a: np.ndarray, precision: float, u: float
) -> tuple[float, float]:
    g = -precision * u
    h = -precision
    y = z - c * u
    for t in range(len(a)):
        lo, hi = ptr[t], ptr[t + 1]
        norm = _log1p_sum_exp(y, lo, hi)
        m1 = 0.0
        m2 = 0.0
        for k in range(lo, hi):
            p = np.exp(y[k] - norm)
            m1 += p * c[k]
            m2 += p * c[k] * c[k]
        g += a[t] * m1
        h -= a[t] * (m2 - m1 * m1)
    return g, h


@numba.njit
def _maximise(
    z: np.ndarray,
    c: np.ndarray,
    ptr: np.ndarray,
    a: np.ndarray,
    precision: float,
    max_iter: int,
    grouped: bool,
) -> tuple[float, float]:
    """Damped Newton search for the best weight ``u``: binary terms, or groups of moves."""

    def gain(u: float) -> float:
        if grouped:
            return _grouped_gain(z, c, ptr, a, precision, u)
        return _gain(z, c, a, precision, u)

    u = 0.0
    f = gain(0.0)
    for _ in range(max_iter):
        if grouped:
            g, h = _grouped_slope(z, c, ptr, a, precision, u)
        else:
            g, h = _binary_slope(z, c, a, precision, u)
        if h > -1e-12:
            h = -1e-12
        step = -g / h
        if abs(step) > 20.0:  # a weight moves at most this far per iteration
            step = 20.0 if step > 0 else -20.0
        accepted = False
        f_new = f
        for _ in range(30):
            f_new = gain(u + step)
            if f_new >= f:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            break
        u += step
        if abs(step) < 1e-6 or f_new - f < 1e-12:
            f = f_new
            break
        f = f_new
    return u, f


_NO_GROUPS = np.zeros(1, dtype=np.int64)


def _columns(data, n):
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    scale = data.draw(st.sampled_from([0.1, 1.0, 5.0, 40.0]))
    z = rng.normal(0.0, scale, n)
    # The search's rows repeat a few (z, c) pairs (kernels._distinct_terms): draw z from
    # a few values (0.0 and -0.0 among them), or from more than the pairs it looks up.
    distinct = data.draw(st.sampled_from([None, 1, 3, 60]))
    if distinct is not None:
        z = rng.choice(np.concatenate([[0.0, -0.0], z[:distinct]]), n)
    c = rng.integers(-3, 4, n).astype(np.float64) * data.draw(st.sampled_from([1.0, 0.5, 7.0]))
    a = rng.uniform(0.0, 2.0, n) * data.draw(st.sampled_from([1.0, 1e-3]))
    precision = data.draw(st.sampled_from([0.0, 1e-4, 1.0]))
    return z, c, a, precision


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_binary_search_equals_the_former_kernel_bit_for_bit(data):
    n = data.draw(st.integers(1, 200))
    z, c, a, precision = _columns(data, n)
    max_iter = data.draw(st.sampled_from([1, 3, 30]))
    want = _maximise(z, c, _NO_GROUPS, a, precision, max_iter, False)
    got = one_weight_gain(z, c, a, precision, max_iter)
    assert np.array(got).tobytes() == np.array(want).tobytes(), (got, want)


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_grouped_search_equals_the_former_kernel_bit_for_bit(data):
    sizes = data.draw(st.lists(st.integers(1, 5), min_size=1, max_size=60))
    ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    z, c, _, precision = _columns(data, int(ptr[-1]))
    if data.draw(st.booleans()):
        # Terms that repeat a few terms' moves (kernels._distinct_terms): each term copies
        # the moves of one of the first few terms of its size.
        rng = np.random.default_rng(len(sizes))
        for t in range(len(sizes)):
            same = [r for r in range(min(t, 3)) if sizes[r] == sizes[t]]
            if same:
                r = same[rng.integers(len(same))]
                z[ptr[t] : ptr[t + 1]] = z[ptr[r] : ptr[r + 1]]
                c[ptr[t] : ptr[t + 1]] = c[ptr[r] : ptr[r + 1]]
    a = np.random.default_rng(len(sizes)).uniform(0.0, 2.0, len(sizes))
    max_iter = data.draw(st.sampled_from([1, 3, 30]))
    want = _maximise(z, c, ptr, a, precision, max_iter, True)
    got = one_weight_gain_grouped(z, c, ptr, a, precision, max_iter)
    assert np.array(got).tobytes() == np.array(want).tobytes(), (got, want)


def test_the_gain_is_a_maximum():
    # Not only the same as before: the weight found maximises the gain (grid check).
    rng = np.random.default_rng(3)
    z, c, a = rng.normal(0, 1, 40), rng.integers(-2, 3, 40).astype(float), rng.uniform(0, 1, 40)
    u, f = one_weight_gain(z, c, a, 1e-4, 30)
    grid = np.linspace(u - 2, u + 2, 401)

    def gain(v):
        return np.sum(a * (np.logaddexp(0, z) - np.logaddexp(0, z - c * v))) - 0.5e-4 * v * v

    assert f >= max(gain(v) for v in grid) - 1e-9
    assert abs(f - gain(u)) < 1e-9


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_one_call_scoring_equals_gathering_then_searching(data):
    # one_weight_gain_at / _blocks gather z and the term weights inside the kernel; the
    # former Scorer.one_weight_parts gathered them with numpy, then searched.
    from mlnlite.learning.structure.kernels import (
        one_weight_gain_at,
        one_weight_gain_blocks,
        touched_terms,
    )

    sizes = data.draw(st.lists(st.integers(1, 4), min_size=1, max_size=15))
    move_term = np.repeat(np.arange(len(sizes)), sizes).astype(np.int64)
    n_moves = len(move_term)
    term_start = np.searchsorted(move_term, np.arange(len(sizes) + 1)).astype(np.int64)
    z, _, a_moves, precision = _columns(data, n_moves)
    term_weight = np.abs(z[: len(sizes)]) + 0.1
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    rows = np.flatnonzero(rng.random(n_moves) < 0.5).astype(np.int32)
    values = rng.integers(-2, 3, len(rows)).astype(np.float64)  # zeros included
    alive = rng.random(n_moves) < 0.8
    # binary (every move its own term, all live)
    c, r = values[values != 0], rows[values != 0]
    want = (0.0, 0.0) if len(r) == 0 else one_weight_gain(z[r], c, a_moves[r], precision, 30)
    got = one_weight_gain_at(z, rows, values, a_moves, np.ones(n_moves, bool), precision, 30)
    assert np.array(got).tobytes() == np.array(want).tobytes()
    # blocks
    keep = alive[r]
    r, c = r[keep], c[keep]
    if len(r) == 0:
        want = (0.0, 0.0)
    else:
        terms, moves, ptr, cc = touched_terms(r.astype(np.int64), c, move_term, term_start, alive)
        want = one_weight_gain_grouped(z[moves], cc, ptr, term_weight[terms], precision, 30)
    got = one_weight_gain_blocks(
        z, rows, values, move_term, term_start, alive, term_weight, precision, 30
    )
    assert np.array(got).tobytes() == np.array(want).tobytes()


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_the_gain_bound_bounds_the_searched_gain(data):
    from mlnlite.learning.structure.kernels import (
        one_weight_gain_at,
        one_weight_gain_bound,
        softplus_all,
    )

    n = data.draw(st.integers(1, 60))
    z, c, a, precision = _columns(data, n)
    rows = np.arange(n, dtype=np.int32)
    _, gain = one_weight_gain_at(z, rows, c, a, np.ones(n, bool), precision, 30)
    assert gain <= one_weight_gain_bound(softplus_all(z), rows, c, a) * (1 + 1e-9) + 1e-12


def _block_case(data, max_terms, p_row, max_value, p_alive):
    """Draw a block column's arguments (``one_weight_gain_blocks``' first seven) and a precision."""
    sizes = data.draw(st.lists(st.integers(1, 4), min_size=1, max_size=max_terms))
    move_term = np.repeat(np.arange(len(sizes)), sizes).astype(np.int64)
    n_moves = len(move_term)
    term_start = np.searchsorted(move_term, np.arange(len(sizes) + 1)).astype(np.int64)
    z, _, _, precision = _columns(data, n_moves)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    term_weight = rng.uniform(0, 2, len(sizes))
    rows = np.flatnonzero(rng.random(n_moves) < p_row).astype(np.int32)
    values = rng.integers(-max_value, max_value + 1, len(rows)).astype(np.float64)
    alive = rng.random(n_moves) < p_alive
    return (z, rows, values, move_term, term_start, alive, term_weight), precision


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_the_block_gain_bound_bounds_the_searched_gain(data):
    from mlnlite.learning.structure.kernels import (
        one_weight_gain_blocks,
        one_weight_gain_blocks_bound,
    )

    args, precision = _block_case(data, 15, 0.6, 3, 0.9)
    _, gain = one_weight_gain_blocks(*args, precision, 30)
    bound = one_weight_gain_blocks_bound(*args)
    assert gain <= bound * (1 + 1e-9) + 1e-9


@numba.njit
def _former_blocks_bound(z, rows, values, move_term, term_start, alive, term_weight):
    """The block gain bound as it was before its terms were deduplicated (session 12)."""
    r, c = _nonzero_live(rows, values, alive)
    if len(r) == 0:
        return 0.0
    terms, moves, ptr, cc = touched_terms(r, c, move_term, term_start, alive)
    y = z[moves]
    pos = 0.0
    neg = 0.0
    for t in range(len(terms)):
        lo, hi = ptr[t], ptr[t + 1]
        full = _log1p_sum_exp(y, lo, hi)
        pos += term_weight[terms[t]] * (full - _log1p_sum_exp_where(y, cc, lo, hi, 1.0))
        neg += term_weight[terms[t]] * (full - _log1p_sum_exp_where(y, cc, lo, hi, -1.0))
    return max(pos, neg)


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_the_block_gain_bound_equals_the_former_kernel_bit_for_bit(data):
    from mlnlite.learning.structure.kernels import one_weight_gain_blocks_bound

    # Up to 60 terms, values in -1..1: with z drawn from a few values, whole terms repeat.
    args, _ = _block_case(data, 60, 0.8, 1, 0.95)
    want = _former_blocks_bound(*args)
    assert np.float64(one_weight_gain_blocks_bound(*args)).tobytes() == np.float64(want).tobytes()
