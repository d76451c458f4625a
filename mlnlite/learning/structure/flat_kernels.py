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
SAMPLED = 2  # an expansion must be sampled: the numpy path does this step


@numba.njit(cache=True)
def _arg_at(code: int, V: np.ndarray, i: int, d: int, cpos: np.ndarray) -> int:
    if code >= 0:
        return V[code, i]
    return cpos[-1 - code, d]


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _has(
    pred: int, args: np.ndarray, arity: int, V: np.ndarray, i: int, d: int, value: bool,
    truth: np.ndarray, truth_off: np.ndarray, base: np.ndarray, strides: np.ndarray,
    cpos: np.ndarray,
) -> bool:  # fmt: skip
    k = _key(pred, args, arity, V, i, d, base, strides, cpos)
    t = truth[truth_off[pred] + k] if k >= 0 else False
    return t == value


@numba.njit(cache=True)
def _rows_like(V: np.ndarray, idx: np.ndarray, width: int) -> np.ndarray:
    """Return the variable rows of ``V`` at columns ``idx``, widened to ``width`` (zeros)."""
    n = len(idx)
    out = np.zeros((width, n), dtype=np.int64)
    for r in range(V.shape[0]):
        for k in range(n):
            out[r, k] = V[r, idx[k]]
    return out


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _bind(
    V, db, w, s, a, b, value, width, pred, args, arity, new_vars, new_pos, new_sizes,
    join_vars, j_atoms, j_order, j_rs, truth, truth_off, base, strides, cpos,
    radix, budget, m, row_cap,
):  # fmt: skip
    """Rows ``a:b`` bound so that the literal's atom has ``value``: ``Grounder.bind``.

    Returns ``(status, peak, V, db, w, s)``; ``peak`` is the table size checked
    against ``row_cap`` (0: none checked).
    """
    n = b - a
    n_new = len(new_vars)
    if n_new == 0:
        keep = np.empty(n, dtype=np.int64)
        k = 0
        for i in range(a, b):
            if _has(pred, args, arity, V, i, db[i], value, truth, truth_off, base, strides, cpos):
                keep[k] = i
                k += 1
        idx = keep[:k]
        return OK, 0, _rows_like(V, idx, width), db[idx], w[idx], s[idx]
    if value:  # join with the true atoms
        lo = np.empty(n, dtype=np.int64)
        hi = np.empty(n, dtype=np.int64)
        total = 0
        for i in range(a, b):
            lo[i - a], hi[i - a] = _join_range(V, i, db[i], join_vars, j_rs, radix)
            total += hi[i - a] - lo[i - a]
        if total > row_cap:
            return TOO_MANY, total, np.zeros((width, 0), dtype=np.int64), db[:0], w[:0], s[:0]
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
        return OK, total, V2, db[li], w[li], s[li]
    # Exact expansion over the new variables' domains, then the rows where the atom is false.
    N = np.ones(n, dtype=np.int64)
    for i in range(a, b):
        for q in range(n_new):
            N[i - a] *= new_sizes[q, db[i]]
    total = 0
    n_max = 0
    for k in range(n):
        total += N[k]
        if N[k] > n_max:
            n_max = N[k]
    if not (total <= budget or n_max <= m):
        return SAMPLED, 0, np.zeros((width, 0), dtype=np.int64), db[:0], w[:0], s[:0]
    if total > row_cap:
        return TOO_MANY, total, np.zeros((width, 0), dtype=np.int64), db[:0], w[:0], s[:0]
    li = np.empty(total, dtype=np.int64)
    k = 0
    for i in range(n):
        for _ in range(N[i]):
            li[k] = a + i
            k += 1
    V2 = _rows_like(V, li, width)
    k = 0
    for i in range(n):  # row i's tuples in mixed radix, the last new variable fastest
        d = db[a + i]
        for t in range(N[i]):
            idx = t
            for q in range(n_new - 1, -1, -1):
                sz = max(new_sizes[q, d], 1)
                V2[new_vars[q], k] = idx % sz
                idx //= sz
            k += 1
    db2 = db[li]
    keep = np.empty(total, dtype=np.int64)
    c = 0
    for k in range(total):
        if _has(pred, args, arity, V2, k, db2[k], False, truth, truth_off, base, strides, cpos):
            keep[c] = k
            c += 1
    keep = keep[:c]
    return OK, total, V2[:, keep], db2[keep], w[li][keep], s[li][keep]


@numba.njit(cache=True)
def _sum_out(
    V, db, w, s, a, b, value, width, new_sizes, n_new, join_vars, j_rs, radix,
):  # fmt: skip
    """Rows ``a:b`` weighted by how many bindings give the atom ``value``: ``Grounder._sum_out``."""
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
    return _rows_like(V, keep, width), db[keep], w2, s[keep]


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _unify(V, db, a, b, width, mask, args, target, arity, cpos):
    """Rows ``a:b`` extended so that the literal's atom is ``target``'s: ``Grounder._unify``.

    Returns the extended variable rows and the source rows kept.
    """
    n = b - a
    out = np.zeros((width, n), dtype=np.int64)
    keep = np.empty(n, dtype=np.int64)
    assigned = np.zeros(width, dtype=np.bool_)
    c = 0
    for i in range(a, b):
        d = db[i]
        for r in range(V.shape[0]):
            out[r, c] = V[r, i]
        assigned[:] = False
        ok = True
        for p in range(arity):
            val = _arg_at(target[p], V, i, d, cpos)
            code = args[p]
            if code >= 0 and not (mask[code] or assigned[code]):
                out[code, c] = val
                assigned[code] = True
            else:
                mine = out[code, c] if code >= 0 else cpos[-1 - code, d]
                if mine != val:
                    ok = False
        if ok:
            keep[c] = i
            c += 1
    return out[:, :c].copy(), keep[:c]


@numba.njit(cache=True)
def extend_flat(
    V, db, w, s, seg_ptr, seg_pred, seg_positive, seg_args, hide, row_cap,
    mask, pred, positive, args, arity, is_query, lit_width,
    new_vars, new_pos, new_sizes, join_vars, j_atoms, j_order, j_rs,
    truth, truth_off, base, strides, cpos, radix, budget, m,
):  # fmt: skip
    """Add one literal to a flat grounding: ``Grounder.extend`` on every segment at once.

    The grounding and the call's ``hide`` and ``row_cap`` first, then what depends on
    the literal and the bound variables only (made once, ``FlatGrounder._plan``), then
    the world. ``mask[v]``: the literal's variable ``v`` is bound (a row of ``V``).
    Returns ``(status, peak, V, db, w, s, seg_ptr, seg_pred, seg_positive, seg_args)``
    (see the module constants); with ``is_query`` a segment is appended (the literal's
    ``t1`` table).
    """
    width = max(V.shape[0], lit_width)
    n_seg = len(seg_ptr) - 1
    parts_V = []
    parts_db = []
    parts_w = []
    parts_s = []
    peak = 0
    value = not positive
    for g in range(n_seg):
        a, b = seg_ptr[g], seg_ptr[g + 1]
        if hide:
            V2, db2, w2, s2 = _sum_out(
                V, db, w, s, a, b, value, width, new_sizes, len(new_vars), join_vars, j_rs, radix
            )
        elif b == a:
            V2, db2, w2, s2 = np.zeros((width, 0), dtype=np.int64), db[:0], w[:0], s[:0]
        else:
            st, pk, V2, db2, w2, s2 = _bind(
                V, db, w, s, a, b, value, width, pred, args, arity, new_vars, new_pos,
                new_sizes, join_vars, j_atoms, j_order, j_rs, truth, truth_off, base, strides,
                cpos, radix, budget, m, row_cap,
            )  # fmt: skip
            peak = max(peak, pk)
            if st != OK:
                empty = np.zeros((width, 0), dtype=np.int64)
                return (st, peak, empty, db[:0], w[:0], s[:0], seg_ptr, seg_pred, seg_positive,
                        seg_args)  # fmt: skip
        if g > 0 and not hide and seg_pred[g] == pred:
            other = seg_args[g]
            if seg_positive[g] != positive:  # tautologies
                keep = _not_same_atom(V2, db2, pred, args, other, arity, base, strides, cpos)
                V2, db2, w2, s2 = V2[:, keep], db2[keep], w2[keep], s2[keep]
            elif b > a:  # duplicates merge
                U, ui = _unify(V, db, a, b, width, mask, args, other, arity, cpos)
                if len(ui):
                    V2 = np.concatenate((V2, U), axis=1)
                    db2 = np.concatenate((db2, db[ui]))
                    w2 = np.concatenate((w2, w[ui]))
                    s2 = np.concatenate((s2, s[ui]))
        parts_V.append(V2)
        parts_db.append(db2)
        parts_w.append(w2)
        parts_s.append(s2)
    if is_query and not hide:
        a, b = seg_ptr[0], seg_ptr[1]
        if b == a:
            V2, db2, w2, s2 = np.zeros((width, 0), dtype=np.int64), db[:0], w[:0], s[:0]
        else:
            st, pk, V2, db2, w2, s2 = _bind(
                V, db, w, s, a, b, positive, width, pred, args, arity, new_vars, new_pos,
                new_sizes, join_vars, j_atoms, j_order, j_rs, truth, truth_off, base, strides,
                cpos, radix, budget, m, row_cap,
            )  # fmt: skip
            peak = max(peak, pk)
            if st != OK:
                empty = np.zeros((width, 0), dtype=np.int64)
                return (st, peak, empty, db[:0], w[:0], s[:0], seg_ptr, seg_pred, seg_positive,
                        seg_args)  # fmt: skip
        for g in range(1, n_seg):
            if seg_pred[g] == pred and seg_positive[g] != positive:
                keep = _not_same_atom(
                    V2, db2, pred, args, seg_args[g], arity, base, strides, cpos
                )  # fmt: skip
                V2, db2, w2, s2 = V2[:, keep], db2[keep], w2[keep], s2[keep]
        parts_V.append(V2)
        parts_db.append(db2)
        parts_w.append(w2)
        parts_s.append(s2)
    n_out = len(parts_V)
    ptr = np.zeros(n_out + 1, dtype=np.int64)
    for g in range(n_out):
        ptr[g + 1] = ptr[g] + len(parts_w[g])
    total = ptr[n_out]
    Vo = np.zeros((width, total), dtype=np.int64)
    dbo = np.empty(total, dtype=np.int64)
    wo = np.empty(total)
    so = np.empty(total, dtype=np.bool_)
    for g in range(n_out):
        o = ptr[g]
        P, pd, pw, ps = parts_V[g], parts_db[g], parts_w[g], parts_s[g]  # (list items once)
        for k in range(len(pw)):
            for r in range(width):
                Vo[r, o + k] = P[r, k]
            dbo[o + k] = pd[k]
            wo[o + k] = pw[k]
            so[o + k] = ps[k]
    if is_query and not hide:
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


@numba.njit(cache=True)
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
