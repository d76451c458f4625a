"""Compiled grounding step of structure learning: one literal added to a whole grounding.

What :meth:`~mlnlite.learning.structure.groundings.Grounder.extend` does with
numpy calls per table (bind, join, expansion, summing out, the tautology and
duplicate rules of two literals of one predicate), done here in one call over a
*flat* grounding (:mod:`mlnlite.learning.structure.flat`): every binding table of
the clause (``t0`` then the ``t1`` tables in clause order) stacked as segments of
one table, variables as rows of one integer matrix. The rows come out in the order
the numpy path builds them and the weights are the same float operations, so the
tables are equal element for element (the tests compare them). A sampled
expansion is not done here: the kernel reports it and the caller takes the numpy
path for that step (its random draws are numpy's).

Literal arguments are codes: a variable's number (``>= 0``) or ``-1 - c`` for the
constant of row ``c`` of ``cpos`` (its type position per database, ``-1`` absent).

Edit note: numba ``cache=True`` does not notice changes in callees in other files;
clear ``__pycache__/*.nb*`` after editing kernels used elsewhere.
"""

from __future__ import annotations

import numba
import numpy as np

from mlnlite.learning.structure.kernels import column_nonzeros

OK = 0
TOO_MANY = 1  # a table would exceed the row cap
NUMPY = 2  # the numpy path does this step: an expansion, or duplicates to merge


@numba.njit(cache=True, error_model="numpy")
def _arg_at(code: int, V: np.ndarray, i: int, d: int, cpos: np.ndarray) -> int:
    if code >= 0:
        return V[code, i]
    return cpos[-1 - code, d]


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
def _rows_like(V: np.ndarray, idx: np.ndarray, width: int) -> np.ndarray:
    """Return the variable rows of ``V`` at columns ``idx``, widened to ``width`` (zeros)."""
    n = len(idx)
    out = np.zeros((width, n), dtype=np.int64)
    for r in range(V.shape[0]):
        for k in range(n):
            out[r, k] = V[r, idx[k]]
    return out


@numba.njit(cache=True, error_model="numpy")
def _take_cols(V: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Return ``V[:, keep]`` (a loop: numpy's 2-D fancy indexing costs seconds to compile)."""
    out = np.empty((V.shape[0], len(keep)), dtype=np.int64)
    for r in range(V.shape[0]):
        for k in range(len(keep)):
            out[r, k] = V[r, keep[k]]
    return out


@numba.njit(cache=True, error_model="numpy")
def _take(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Return ``a[idx]`` for an int64 index array."""
    out = np.empty(len(idx), dtype=a.dtype)
    for k in range(len(idx)):
        out[k] = a[idx[k]]
    return out


@numba.njit(cache=True, error_model="numpy")
def _join_range(
    V: np.ndarray, i: int, d: int, join_vars: np.ndarray, rs: np.ndarray, radix: int
) -> tuple:
    left = np.int64(d)
    for v in join_vars:
        left = left * radix + V[v, i]
    # np.searchsorted's two sides on the ascending keys, by bisection.
    lo, hi = 0, len(rs)
    while lo < hi:
        mid = (lo + hi) // 2
        if rs[mid] < left:
            lo = mid + 1
        else:
            hi = mid
    end, top = lo, len(rs)
    while end < top:
        mid = (end + top) // 2
        if rs[mid] <= left:
            end = mid + 1
        else:
            top = mid
    return lo, end


@numba.njit(cache=True, error_model="numpy")
def _bind(
    V, db, a, b, value, width, pred, args, arity, new_vars, new_pos, new_sizes,
    join_vars, j_atoms, j_order, j_rs, truth, truth_off, base, strides, cpos,
    radix, row_cap,
):  # fmt: skip
    """Rows ``a:b`` bound so that the literal's atom has ``value``: ``Grounder.bind``.

    Returns ``(status, peak, V, src)``: the new rows' variables and the input row each
    comes from (its database, weight and sample flag); ``peak`` is the table size
    checked against ``row_cap`` (0: none checked).
    """
    n = b - a
    n_new = len(new_vars)
    none = np.zeros((width, 0), dtype=np.int64)
    if n_new == 0:
        keep = np.empty(n, dtype=np.int64)
        k = 0
        for i in range(a, b):
            if _has(pred, args, arity, V, i, db[i], value, truth, truth_off, base, strides, cpos):
                keep[k] = i
                k += 1
        idx = keep[:k]
        return OK, 0, _rows_like(V, idx, width), idx
    if value:  # join with the true atoms
        lo = np.empty(n, dtype=np.int64)
        hi = np.empty(n, dtype=np.int64)
        total = 0
        for i in range(a, b):
            lo[i - a], hi[i - a] = _join_range(V, i, db[i], join_vars, j_rs, radix)
            total += hi[i - a] - lo[i - a]
        if total > row_cap:
            return TOO_MANY, total, none, new_vars[:0]
        li = np.empty(total, dtype=np.int64)
        ri = np.empty(total, dtype=np.int64)
        k = 0
        for i in range(a, b):
            for j in range(lo[i - a], hi[i - a]):
                li[k] = i
                ri[k] = j_order[j]
                k += 1
        V2 = _rows_like(V, li, width)
        for q in range(n_new):
            v, p = new_vars[q], new_pos[q]
            for k in range(total):
                V2[v, k] = j_atoms[ri[k], p]
        return OK, total, V2, li
    return NUMPY, 0, none, new_vars[:0]  # an expansion: the numpy path's step


@numba.njit(cache=True, error_model="numpy")
def _sum_out(V, db, w, a, b, value, width, new_sizes, n_new, join_vars, j_rs, radix):
    """Rows ``a:b`` weighted by how many bindings give the atom ``value``: ``Grounder._sum_out``.

    Returns the rows' variables, their input rows and their new weights.
    """
    n = b - a
    count = np.empty(n)
    for i in range(a, b):
        lo, hi = _join_range(V, i, db[i], join_vars, j_rs, radix)
        count[i - a] = np.float64(hi - lo)
    if not value:
        for i in range(a, b):
            N = 1.0
            for q in range(n_new):
                N *= new_sizes[q, db[i]]
            count[i - a] = N - count[i - a]
    keep = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        if count[i] > 0:
            keep[k] = a + i
            k += 1
    keep = keep[:k]
    w2 = np.empty(k)
    for j in range(k):
        w2[j] = w[keep[j]] * count[keep[j] - a]
    return _rows_like(V, keep, width), keep, w2


@numba.njit(cache=True, error_model="numpy")
def _not_same_atom(
    V, db, pred, args, other, arity, base, strides, cpos,
):  # fmt: skip
    """Return the rows where the two literals' atoms differ (or the literal has none)."""
    n = len(db)
    keep = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        ka = _key(pred, args, arity, V, i, db[i], base, strides, cpos)
        kb = _key(pred, other, arity, V, i, db[i], base, strides, cpos)
        if not (ka == kb and ka >= 0):
            keep[k] = i
            k += 1
    return keep[:k]


@numba.njit(cache=True, error_model="numpy")
def _append(Vo, dbo, wo, so, n, V2, src, db, s, wv, wsrc):
    """Append rows to the output (grown as needed); row ``k`` comes from input row ``src[k]``.

    Its weight is ``wv[wsrc[k]]``. Returns the output arrays and their new length.
    """
    k = len(src)
    if n + k > len(wo):
        cap = max(n + k, 2 * len(wo))
        V3 = np.zeros((Vo.shape[0], cap), dtype=np.int64)
        db3 = np.empty(cap, dtype=np.int64)
        w3 = np.empty(cap)
        s3 = np.empty(cap, dtype=np.bool_)
        for r in range(Vo.shape[0]):
            for j in range(n):
                V3[r, j] = Vo[r, j]
        for j in range(n):
            db3[j] = dbo[j]
            w3[j] = wo[j]
            s3[j] = so[j]
        Vo, dbo, wo, so = V3, db3, w3, s3
    for r in range(Vo.shape[0]):
        for j in range(k):
            Vo[r, n + j] = V2[r, j]
    for j in range(k):
        dbo[n + j] = db[src[j]]
        wo[n + j] = wv[wsrc[j]]
        so[n + j] = s[src[j]]
    return Vo, dbo, wo, so, n + k


@numba.njit(cache=True, error_model="numpy")
def extend_flat(
    V, db, w, s, seg_ptr, seg_pred, seg_positive, seg_args, hide, row_cap,
    pred, positive, args, arity, is_query, lit_width,
    new_vars, new_pos, new_sizes, join_vars, j_atoms, j_order, j_rs,
    truth, truth_off, base, strides, cpos, radix,
):  # fmt: skip
    """Add one literal to a flat grounding: ``Grounder.extend`` on every segment at once.

    The grounding and the call's ``hide`` and ``row_cap`` first, then what depends on
    the literal and the bound variables only (made once, ``FlatGrounder._plan``), then
    the world.
    Returns ``(status, peak, V, db, w, s, seg_ptr, seg_pred, seg_positive, seg_args)``
    (see the module constants); with ``is_query`` a segment is appended (the literal's
    ``t1`` table).
    """
    width = max(V.shape[0], lit_width)
    n_seg = len(seg_ptr) - 1
    if not hide:
        for g in range(1, n_seg):  # a literal of the same predicate and sign: duplicates
            if seg_pred[g] == pred and seg_positive[g] == positive and seg_ptr[g + 1] > seg_ptr[g]:
                return (NUMPY, 0, np.zeros((width, 0), dtype=np.int64), db[:0], w[:0], s[:0],
                        seg_ptr, seg_pred, seg_positive, seg_args)  # fmt: skip
    n_out_seg = n_seg + 1 if is_query and not hide else n_seg
    ptr = np.zeros(n_out_seg + 1, dtype=np.int64)
    cap = max(len(w), 16)
    Vo = np.zeros((width, cap), dtype=np.int64)
    dbo = np.empty(cap, dtype=np.int64)
    wo = np.empty(cap)
    so = np.empty(cap, dtype=np.bool_)
    n = 0
    peak = 0
    value = not positive
    for g in range(n_out_seg):
        query_seg = g == n_seg  # the new literal's t1: t0 bound with the literal true
        a, b = seg_ptr[0 if query_seg else g], seg_ptr[1 if query_seg else g + 1]
        if hide:
            V2, src, w2 = _sum_out(V, db, w, a, b, value, width, new_sizes, len(new_vars),
                                   join_vars, j_rs, radix)  # fmt: skip
            Vo, dbo, wo, so, n = _append(Vo, dbo, wo, so, n, V2, src, db, s, w2,
                                         np.arange(len(src)))  # fmt: skip
            ptr[g + 1] = n
            continue
        if b > a:
            st, pk, V2, src = _bind(
                V, db, a, b, positive if query_seg else value, width, pred, args, arity,
                new_vars, new_pos, new_sizes, join_vars, j_atoms, j_order, j_rs, truth,
                truth_off, base, strides, cpos, radix, row_cap,
            )  # fmt: skip
            peak = max(peak, pk)
            if st != OK:
                empty = np.zeros((width, 0), dtype=np.int64)
                return (st, peak, empty, db[:0], w[:0], s[:0], seg_ptr, seg_pred, seg_positive,
                        seg_args)  # fmt: skip
            # Tautologies: this segment's literal (or, for the new t1, any literal of the
            # clause) of the same predicate and the other sign on the same atom.
            for h in range(1, n_seg):
                if (h == g or query_seg) and seg_pred[h] == pred and seg_positive[h] != positive:
                    keep = _not_same_atom(V2, _take(db, src), pred, args, seg_args[h], arity,
                                          base, strides, cpos)  # fmt: skip
                    V2, src = _take_cols(V2, keep), _take(src, keep)
            Vo, dbo, wo, so, n = _append(Vo, dbo, wo, so, n, V2, src, db, s, w, src)
        ptr[g + 1] = n
    Vo = Vo[:, :n].copy()
    dbo, wo, so = dbo[:n].copy(), wo[:n].copy(), so[:n].copy()
    if n_out_seg > n_seg:
        sp = np.empty(n_seg + 1, dtype=np.int64)
        spos = np.empty(n_seg + 1, dtype=np.bool_)
        sa = np.empty((n_seg + 1, seg_args.shape[1]), dtype=np.int64)
        sp[:n_seg] = seg_pred
        spos[:n_seg] = seg_positive
        sa[:n_seg] = seg_args
        sp[n_seg] = pred
        spos[n_seg] = positive
        sa[n_seg] = args
        return OK, peak, Vo, dbo, wo, so, ptr, sp, spos, sa
    return OK, peak, Vo, dbo, wo, so, ptr, seg_pred, seg_positive, seg_args


@numba.njit(cache=True, error_model="numpy")
def flat_column(
    V, db, w, seg_ptr, seg_pred, seg_args, pred_arity, base, strides, cpos, row_base,
    n, ptr, atoms, blocks,
):  # fmt: skip
    """Return the clause's column non-zeros from a flat grounding (``Grounder.column_nonzeros``).

    Segment ``g >= 1`` is the ``t1`` table of the clause's ``g``-th non-evidence
    literal (clause order); every such literal's row in a ``t0`` row is a column of
    the violated groundings' rows.
    """
    n_seg = len(seg_ptr) - 1
    n_q = n_seg - 1
    n0 = seg_ptr[1]
    violated = n_q > 0 and n0 > 0
    if violated:
        rows0 = np.empty((n0, n_q), dtype=np.int64)
        for g in range(1, n_seg):
            p = seg_pred[g]
            for i in range(n0):
                k = _key(p, seg_args[g], pred_arity[p], V, i, db[i], base, strides, cpos)
                rows0[i, g - 1] = row_base[p, db[i]] + k - base[p, db[i]] if k >= 0 else -1
        w0 = w[:n0]
    else:
        rows0 = np.zeros((0, 1), dtype=np.int64)
        w0 = w[:0]
    n1 = len(w) - n0
    rows1 = np.empty(n1, dtype=np.int64)
    for g in range(1, n_seg):
        p = seg_pred[g]
        for i in range(seg_ptr[g], seg_ptr[g + 1]):
            k = _key(p, seg_args[g], pred_arity[p], V, i, db[i], base, strides, cpos)
            rows1[i - n0] = row_base[p, db[i]] + k - base[p, db[i]] if k >= 0 else -1
    w1 = w[n0:]
    return column_nonzeros(
        n, rows0, np.ascontiguousarray(w0), violated, rows1, np.ascontiguousarray(w1), ptr,
        atoms, blocks,
    )  # fmt: skip
