"""Compiled grounding steps of structure learning over flat groundings, returning rows.

Most of the search's steps add a literal whose variables the clause has already
bound (85% of the Sorter's). For those, what
:meth:`~mlnlite.learning.structure.groundings.Grounder.extend` does with numpy
calls per table (keep the rows where the literal is false; for the literal's own
``t1``, ``t0``'s rows where it is true; drop tautologies of two literals of one
predicate) is done here in one call over a *flat* grounding
(:mod:`mlnlite.learning.structure.flat`): every binding table of the clause
(``t0`` then the ``t1`` tables in clause order) stacked as segments of one table,
variables as rows of one integer matrix (``extend_flat``). An evidence literal's
new variables summed out (``sum_out_flat``) or joined with its true atoms
(``join_flat``) take one call each too, and so does the clause's column
(``flat_column``). The kernels return the indices of the
rows to keep (or to pair), in the order the numpy path builds them, and the caller
gathers them, so the tables are equal element for element (the tests compare
them). Returning indices rather than built arrays keeps each one's compile time
about a second. Domain expansions (sampled ones among them), a non-evidence
literal's new variables and duplicate merges take the numpy path, so random draws
are numpy's.

Literal arguments are codes: a variable's number (``>= 0``) or ``-1 - c`` for the
constant of row ``c`` of ``cpos`` (its type position per database, ``-1`` absent).

Edit note: numba ``cache=True`` does not notice changes in callees in other files;
clear ``__pycache__/*.nb*`` after editing kernels used elsewhere.
"""
from __future__ import annotations

import numba
import numpy as np

from mlnlite.learning.structure.kernels import column_nonzeros


@numba.njit(cache=True, error_model="numpy")
def _key(
    pred: int, args: np.ndarray, arity: int, V: np.ndarray, i: int, d: int,
    base: np.ndarray, strides: np.ndarray, cpos: np.ndarray,
) -> int:  # fmt: skip
    """Return the truth-array index of the literal's atom at row ``i`` (``-1``: none)."""
    k = base[pred, d]
    for p in range(arity):
        code = args[p]
        col = V[code, i] if code >= 0 else cpos[-1 - code, d]
        if col < 0:
            return -1
        k += col * strides[pred, d, p]
    return k


@numba.njit(cache=True, error_model="numpy")
def _has(
    pred: int, args: np.ndarray, arity: int, V: np.ndarray, i: int, d: int, value: bool,
    truth: np.ndarray, truth_off: np.ndarray, base: np.ndarray, strides: np.ndarray,
    cpos: np.ndarray,
) -> bool:  # fmt: skip
    k = _key(pred, args, arity, V, i, d, base, strides, cpos)
    t = truth[truth_off[pred] + k] if k >= 0 else False
    return t == value


@numba.njit(cache=True, error_model="numpy")
def extend_flat(
    V, db, seg_ptr, seg_pred, seg_positive, seg_args,
    pred, positive, args, arity, is_query, truth, truth_off, base, strides, cpos,
):  # fmt: skip
    """Return the rows of a literal's step without new variables: ``Grounder.extend``'s.

    Every segment keeps the rows where the literal is false (``bind`` without new
    variables) and, for the literal's own ``t1`` table (``is_query``), ``t0``'s rows
    where it is true; a row where the literal and another of the same predicate and
    the other sign are one atom is a tautology and dropped (for a ``t1`` table, its
    own literal; for the new one, every such literal). Returns ``(src, ptr)``: the
    input row of every output row and the output segments' bounds; ``ptr`` empty when
    a literal of the same predicate and sign has rows (duplicates merge: the numpy
    path's step).
    """
    n_seg = len(seg_ptr) - 1
    for g in range(1, n_seg):
        if seg_pred[g] == pred and seg_positive[g] == positive and seg_ptr[g + 1] > seg_ptr[g]:
            return seg_ptr[:0], seg_ptr[:0]
    n_out_seg = n_seg + 1 if is_query else n_seg
    ptr = np.zeros(n_out_seg + 1, dtype=np.int64)
    src = np.empty(seg_ptr[n_seg] + seg_ptr[1], dtype=np.int64)
    n = 0
    for g in range(n_out_seg):
        query_seg = g == n_seg  # the new literal's t1: t0's rows with the literal true
        a = seg_ptr[0] if query_seg else seg_ptr[g]
        b = seg_ptr[1] if query_seg else seg_ptr[g + 1]
        value = positive if query_seg else not positive
        for i in range(a, b):
            d = db[i]
            if not _has(pred, args, arity, V, i, d, value, truth, truth_off, base, strides,
                        cpos):  # fmt: skip
                continue
            keep = True
            for h in range(1, n_seg):
                if (h == g or query_seg) and seg_pred[h] == pred and seg_positive[h] != positive:
                    ka = _key(pred, args, arity, V, i, d, base, strides, cpos)
                    kb = _key(pred, seg_args[h], arity, V, i, d, base, strides, cpos)
                    if ka == kb and ka >= 0:
                        keep = False
            if keep:
                src[n] = i
                n += 1
        ptr[g + 1] = n
    return src[:n], ptr


@numba.njit(cache=True, error_model="numpy")
def flat_column(
    V, src, db, w, seg_ptr, seg_pred, seg_args, pred_arity, base, strides, cpos, row_base,
    n, ptr, atoms, blocks,
):  # fmt: skip
    """Return a flat grounding's column non-zeros: ``Grounder.column_nonzeros``' arrays.

    The grounding's row ``i`` is row ``src[i]`` of ``V``, ``db``, ``w`` (a step's rows
    before they are gathered: :class:`~mlnlite.learning.structure.flat.PendingFlat`),
    its segments ``seg_ptr``. Segment ``g >= 1`` is the ``t1`` table of the clause's
    ``g``-th non-evidence literal; in every ``t0`` row each such literal's move row
    is a column of the violated groundings' rows. The rows are found here and summed
    by :func:`~mlnlite.learning.structure.kernels.column_nonzeros`, in the numpy
    path's order (the same floats).
    """
    n_seg = len(seg_ptr) - 1
    n_q = n_seg - 1
    n0 = seg_ptr[1]
    violated = n_q > 0 and n0 > 0
    rows0 = np.empty((n0 if violated else 0, max(n_q, 1)), dtype=np.int64)
    w0 = np.empty(n0 if violated else 0)
    if violated:
        for i in range(n0):
            w0[i] = w[src[i]]
        for g in range(1, n_seg):
            p = seg_pred[g]
            for i in range(n0):
                j = src[i]
                d = db[j]
                k = _key(p, seg_args[g], pred_arity[p], V, j, d, base, strides, cpos)
                rows0[i, g - 1] = row_base[p, d] + k - base[p, d] if k >= 0 else -1
    n1 = len(src) - n0
    rows1 = np.empty(n1, dtype=np.int64)
    w1 = np.empty(n1)
    for g in range(1, n_seg):
        p = seg_pred[g]
        for i in range(seg_ptr[g], seg_ptr[g + 1]):
            j = src[i]
            d = db[j]
            k = _key(p, seg_args[g], pred_arity[p], V, j, d, base, strides, cpos)
            rows1[i - n0] = row_base[p, d] + k - base[p, d] if k >= 0 else -1
            w1[i - n0] = w[j]
    return column_nonzeros(n, rows0, w0, violated, rows1, w1, ptr, atoms, blocks)


@numba.njit(cache=True, error_model="numpy")
def sum_out_flat(V, db, w, seg_ptr, bound_vars, radix, keys, n_bindings, false_atoms):
    """Return the rows and weights of a summed-out step: ``Grounder._sum_out`` on every segment.

    Row ``i``'s bindings of the literal's new variables giving its atom the summed
    value are counted: the true atoms agreeing with the row (``keys``: the sorted
    join keys of the literal's true atoms, the row's key its database then its
    ``bound_vars`` in mixed radix ``radix``), or with ``false_atoms`` the rest of the
    ``n_bindings[db]`` bindings. A row with a positive count is kept, its weight times
    the count. Returns ``(src, ptr, w)``: the kept rows, the segments' bounds, the
    new weights (the numpy path's products, in its order).
    """
    n = len(w)
    src = np.empty(n, dtype=np.int64)
    w_out = np.empty(n)
    ptr = np.zeros(len(seg_ptr), dtype=np.int64)
    k = 0
    for g in range(len(seg_ptr) - 1):
        for i in range(seg_ptr[g], seg_ptr[g + 1]):
            key = db[i]
            for v in bound_vars:
                key = key * radix + V[v, i]
            count = float(
                np.searchsorted(keys, key, side="right") - np.searchsorted(keys, key)
            )  # fmt: skip
            if false_atoms:
                count = n_bindings[db[i]] - count
            if count > 0:
                src[k] = i
                w_out[k] = w[i] * count
                k += 1
        ptr[g + 1] = k
    return src[:k], ptr, w_out[:k]


@numba.njit(cache=True, error_model="numpy")
def join_flat(V, db, seg_ptr, bound_vars, radix, keys, order, row_cap):
    """Return a join step's row pairs: ``Grounder._join_true`` on every segment.

    Row ``i`` is paired with every true atom of the literal agreeing with it
    (``keys``: the atoms' sorted join keys, ``order`` the atoms in that order; the
    row's key is its database then its ``bound_vars`` in mixed radix ``radix``),
    rows in order, each row's atoms in key order. Returns ``(left, right, ptr,
    totals)``: the input row and the atom of every output row, the output segments'
    bounds, and each segment's row count; ``left`` empty when a segment would have
    more than ``row_cap`` rows (counted before any pair is made).
    """
    n = len(db)
    n_seg = len(seg_ptr) - 1
    lo = np.empty(n, dtype=np.int64)
    hi = np.empty(n, dtype=np.int64)
    totals = np.zeros(n_seg, dtype=np.int64)
    for g in range(n_seg):
        for i in range(seg_ptr[g], seg_ptr[g + 1]):
            key = db[i]
            for v in bound_vars:
                key = key * radix + V[v, i]
            lo[i] = np.searchsorted(keys, key)
            hi[i] = np.searchsorted(keys, key, side="right")
            totals[g] += hi[i] - lo[i]
    ptr = np.zeros(n_seg + 1, dtype=np.int64)
    for g in range(n_seg):
        if totals[g] > row_cap:
            return lo[:0], lo[:0], ptr, totals
        ptr[g + 1] = ptr[g] + totals[g]
    left = np.empty(ptr[n_seg], dtype=np.int64)
    right = np.empty(ptr[n_seg], dtype=np.int64)
    k = 0
    for i in range(n):
        for j in range(lo[i], hi[i]):
            left[k] = i
            right[k] = order[j]
            k += 1
    return left, right, ptr, totals
