"""Compiled kernels of structure learning: count scatters and the one-weight Newton step.

Edit note: numba ``cache=True`` does not notice changes in callees in other files;
clear ``__pycache__/*.nb*`` after editing kernels used elsewhere.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def scatter_violated(rows: np.ndarray, w: np.ndarray, out: np.ndarray) -> None:
    """Subtract ``w[i]`` from ``out[r]`` for every distinct row ``r >= 0`` of ``rows[i]``.

    ``rows[i, :]`` are the move rows of the non-evidence atoms of one violated
    grounding; flipping any of them satisfies it, so each of its distinct atoms
    loses one from its count change (an atom twice in a grounding counts once).
    """
    n, k = rows.shape
    for i in range(n):
        for a in range(k):
            r = rows[i, a]
            if r < 0:
                continue
            dup = False
            for b in range(a):
                if rows[i, b] == r:
                    dup = True
                    break
            if not dup:
                out[r] -= w[i]


@numba.njit(cache=True)
def scatter_add(rows: np.ndarray, w: np.ndarray, out: np.ndarray) -> None:
    """Add ``w[i]`` to ``out[rows[i]]`` where ``rows[i] >= 0``."""
    for i in range(len(rows)):
        r = rows[i]
        if r >= 0:
            out[r] += w[i]


@numba.njit(cache=True)
def move_sums(ptr: np.ndarray, atoms: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Return ``M @ x`` for the 0/1 matrix ``M`` of CSR structure ``ptr``, ``atoms``.

    Row ``m``'s sum adds ``x[atoms[k]]`` for ``k`` in ``ptr[m]:ptr[m + 1]`` in that
    order, as scipy's CSR product does with unit entries (the same floats).
    """
    n = len(ptr) - 1
    out = np.zeros(n)
    for m in range(n):
        s = 0.0
        for k in range(ptr[m], ptr[m + 1]):
            s += x[atoms[k]]
        out[m] = s
    return out


@numba.njit(cache=True)
def atom_keys(
    base: np.ndarray, strides: np.ndarray, db: np.ndarray, args: tuple, by_db: np.ndarray
) -> np.ndarray:
    """Return the truth-array index of one literal's atom per binding row (``-1``: none).

    Row ``i`` lives in database ``db[i]``; argument ``p``'s type position is
    ``args[p][db[i]]`` for a constant (``by_db[p]``: one position per database)
    and ``args[p][i]`` for a variable. A negative position (the constant is not
    in that database's type) leaves no atom.
    """
    n = len(db)
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        d = db[i]
        k = base[d]
        for p in range(len(args)):
            col = args[p][d] if by_db[p] else args[p][i]
            if col < 0:
                k = -1
                break
            k += col * strides[d, p]
        out[i] = k
    return out


@numba.njit(cache=True)
def truth_at(truth: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Return ``truth[keys]`` per row, false where ``keys`` is negative (no such atom)."""
    out = np.zeros(len(keys), dtype=np.bool_)
    for i in range(len(keys)):
        if keys[i] >= 0:
            out[i] = truth[keys[i]]
    return out


@numba.njit(cache=True)
def atom_rows(
    keys: np.ndarray, base: np.ndarray, row_base: np.ndarray, db: np.ndarray
) -> np.ndarray:
    """Return each atom's move row, ``row_base[db] + keys - base[db]``, or -1 for no atom."""
    out = np.empty(len(keys), dtype=np.int64)
    for i in range(len(keys)):
        k = keys[i]
        out[i] = row_base[db[i]] + k - base[db[i]] if k >= 0 else -1
    return out


@numba.njit(cache=True)
def matched_pairs(order: np.ndarray, lo: np.ndarray, hi: np.ndarray, total: int) -> tuple:
    """Return ``(left, right)``: row ``i`` paired with ``order[lo[i]:hi[i]]``, rows ascending."""
    left = np.empty(total, dtype=np.int64)
    right = np.empty(total, dtype=np.int64)
    k = 0
    for i in range(len(lo)):
        for j in range(lo[i], hi[i]):
            left[k] = i
            right[k] = order[j]
            k += 1
    return left, right


@numba.njit(cache=True)
def touched_terms(
    rows: np.ndarray,
    c: np.ndarray,
    move_term: np.ndarray,
    term_start: np.ndarray,
    alive: np.ndarray,
) -> tuple:
    """Return the terms a column touches, their live moves, the moves' groups, its values.

    ``rows`` (ascending, live) and ``c`` are the column's non-zeros; ``move_term``
    ascends, so the touched terms come out ascending, one per run of ``rows``.
    Returns ``terms``, ``moves`` (every live move of those terms, ascending),
    ``ptr`` (term ``g``'s moves are ``moves[ptr[g]:ptr[g + 1]]``) and ``cc`` (the
    column's value per move, zero where unchanged).
    """
    n = len(rows)
    terms = np.empty(n, dtype=np.int64)
    nt = 0
    for i in range(n):
        t = move_term[rows[i]]
        if nt == 0 or terms[nt - 1] != t:
            terms[nt] = t
            nt += 1
    terms = terms[:nt]
    total = 0
    for g in range(nt):
        total += term_start[terms[g] + 1] - term_start[terms[g]]
    moves = np.empty(total, dtype=np.int64)
    ptr = np.empty(nt + 1, dtype=np.int64)
    k = 0
    for g in range(nt):
        ptr[g] = k
        for m in range(term_start[terms[g]], term_start[terms[g] + 1]):
            if alive[m]:
                moves[k] = m
                k += 1
    ptr[nt] = k
    moves = moves[:k]
    cc = np.zeros(k)
    j = 0
    for i in range(n):  # both ascend, and every row is one of the moves
        while moves[j] != rows[i]:
            j += 1
        cc[j] = c[i]
    return terms, moves, ptr, cc


@numba.njit(cache=True)
def _softplus(x: float) -> float:
    if x > 0:
        return x + np.log1p(np.exp(-x))
    return np.log1p(np.exp(x))


# Most distinct rows or terms a one-weight search looks up one by one; past this many
# each is its own (the lookup is linear in those found so far).
_MAX_PAIRS = 48


@numba.njit(cache=True)
def _binary_at(
    pair: np.ndarray, uz: np.ndarray, uc: np.ndarray, c: np.ndarray, a: np.ndarray,
    sp_z: np.ndarray, precision: float, u: float, sp_u: np.ndarray, p_u: np.ndarray,
) -> tuple[float, float, float]:  # fmt: skip
    """Return the gain at ``u`` and its first and second derivatives, in one pass.

    Row ``r``'s ``(z, c)`` is pair ``pair[r]`` of ``uz, uc`` (the distinct rows,
    :func:`_distinct_terms` of one-move terms: the Sorter's candidates repeat about 6
    pairs over 227 rows on average; ``-0.0`` and ``0.0`` give the same floats);
    ``sp_z`` is ``softplus(uz)`` (the same at every ``u``); ``sp_u``, ``p_u`` are
    work arrays, one entry per pair. Each pair's softplus and flipped-world
    probability are computed once, the probability reusing the softplus'
    ``exp(-x)`` where ``x > 0``; the rows are then summed in order, so the floats are
    those of computing every row apart.
    """
    for k in range(len(uz)):
        x = uz[k] - uc[k] * u
        if x > 0:
            e = np.exp(-x)
            sp_u[k] = x + np.log1p(e)
            p_u[k] = 1.0 / (1.0 + e)
        else:
            sp_u[k] = np.log1p(np.exp(x))
            p_u[k] = 1.0 / (1.0 + np.exp(-x))
    s = 0.0
    g = -precision * u
    h = -precision
    for r in range(len(c)):
        k = pair[r]
        p = p_u[k]
        s += a[r] * (sp_z[k] - sp_u[k])
        g += a[r] * c[r] * p
        h -= a[r] * c[r] * c[r] * p * (1.0 - p)
    return s - 0.5 * precision * u * u, g, h


@numba.njit(cache=True)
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


@numba.njit(cache=True)
def _distinct_terms(z: np.ndarray, c: np.ndarray, ptr: np.ndarray) -> tuple:
    """Return ``(term, reps)``: term ``t``'s index among the distinct terms and one term of each.

    Two terms are the same when their moves' ``(z, c)`` agree in order (then every
    float of their gain is the same): the Sorter's ``!`` block terms repeat a few
    such sequences. With more than ``_MAX_PAIRS`` distinct terms each term is its own.
    """
    nt = len(ptr) - 1
    term = np.empty(nt, dtype=np.int64)
    reps = np.empty(min(nt, _MAX_PAIRS), dtype=np.int64)
    k = 0
    for t in range(nt):
        lo, hi = ptr[t], ptr[t + 1]
        j = 0
        while j < k:
            r = reps[j]
            if ptr[r + 1] - ptr[r] == hi - lo:
                same = True
                for q in range(hi - lo):
                    if z[lo + q] != z[ptr[r] + q] or c[lo + q] != c[ptr[r] + q]:
                        same = False
                        break
                if same:
                    break
            j += 1
        if j == k:
            if k == _MAX_PAIRS:
                return np.arange(nt), np.arange(nt)
            reps[k] = t
            k += 1
        term[t] = j
    return term, reps[:k]


@numba.njit(cache=True)
def _grouped_at(
    z: np.ndarray, c: np.ndarray, ptr: np.ndarray, a: np.ndarray, term: np.ndarray,
    reps: np.ndarray, norm_z: np.ndarray, precision: float, u: float, norm_u: np.ndarray,
    m1_u: np.ndarray, m2_u: np.ndarray,
) -> tuple[float, float, float]:  # fmt: skip
    """:func:`_binary_at` for terms of several moves; ``norm_z`` is each term's normaliser at 0.

    Term ``t`` is distinct term ``term[t]``, whose representative is ``reps[term[t]]``
    (:func:`_distinct_terms`); ``norm_z``, ``norm_u``, ``m1_u``, ``m2_u`` hold one entry
    per distinct term. Each distinct term's normaliser at ``u`` and the first two
    moments of its moves' probabilities are computed once; the terms are then summed
    in order, so the floats are those of computing every term apart.
    """
    y = z - c * u
    for kk in range(len(reps)):
        t = reps[kk]
        lo, hi = ptr[t], ptr[t + 1]
        norm = _log1p_sum_exp(y, lo, hi)
        m1 = 0.0
        m2 = 0.0
        for k in range(lo, hi):
            p = np.exp(y[k] - norm)
            m1 += p * c[k]
            m2 += p * c[k] * c[k]
        norm_u[kk] = norm
        m1_u[kk] = m1
        m2_u[kk] = m2
    s = 0.0
    g = -precision * u
    h = -precision
    for t in range(len(a)):
        k = term[t]
        s += a[t] * (norm_z[k] - norm_u[k])
        g += a[t] * m1_u[k]
        h -= a[t] * (m2_u[k] - m1_u[k] * m1_u[k])
    return s - 0.5 * precision * u * u, g, h


@numba.njit(cache=True)
def _maximise(
    z: np.ndarray,
    c: np.ndarray,
    ptr: np.ndarray,
    a: np.ndarray,
    precision: float,
    max_iter: int,
    grouped: bool,
) -> tuple[float, float]:
    """Damped Newton search for the best weight ``u``: binary terms, or groups of moves.

    Every trial point's gain comes with its derivatives (one pass over the rows),
    which the next Newton step uses when the point is accepted; the values at
    ``u = 0`` are the same for every trial and computed once.
    """
    # Rows (binary) or terms (grouped) that repeat one another are evaluated once:
    # ``pair`` maps each to its distinct one, ``base`` is each distinct one's value at 0.
    if grouped:
        pair, reps = _distinct_terms(z, c, ptr)
        uz, uc = z, c  # unused
        base = np.empty(len(reps))
        for k in range(len(reps)):
            base[k] = _log1p_sum_exp(z, ptr[reps[k]], ptr[reps[k] + 1])
    else:  # the rows as terms of one move each: distinct rows are distinct (z, c) pairs
        pair, reps = _distinct_terms(z, c, np.arange(len(z) + 1))
        uz, uc = z[reps], c[reps]
        base = np.empty(len(uz))
        for k in range(len(uz)):
            base[k] = _softplus(uz[k])
    w1 = np.empty(len(base))  # work arrays, one entry per distinct row or term
    w2 = np.empty(len(base))
    w3 = np.empty(len(base))

    def at(u: float) -> tuple[float, float, float]:
        if grouped:
            return _grouped_at(z, c, ptr, a, pair, reps, base, precision, u, w1, w2, w3)
        return _binary_at(pair, uz, uc, c, a, base, precision, u, w1, w2)

    u = 0.0
    f, g, h = at(0.0)
    for _ in range(max_iter):
        if h > -1e-12:
            h = -1e-12
        step = -g / h
        if abs(step) > 20.0:  # a weight moves at most this far per iteration
            step = 20.0 if step > 0 else -20.0
        accepted = False
        f_new = f
        for _ in range(30):
            f_new, g_new, h_new = at(u + step)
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
        f, g, h = f_new, g_new, h_new
    return u, f


_NO_GROUPS = np.zeros(1, dtype=np.int64)


@numba.njit(cache=True)
def one_weight_gain(
    z: np.ndarray, c: np.ndarray, a: np.ndarray, precision: float, max_iter: int
) -> tuple[float, float]:
    """Maximise the pseudo-likelihood gain of one new clause with the other weights fixed.

    Term ``r`` of the pseudo-log-likelihood is ``-softplus(z[r])`` with ``z = -D w``;
    a new clause with count changes ``c`` (only its nonzero rows are passed) and
    weight ``u`` makes it ``-softplus(z[r] - c[r] u)``. The gain is concave in ``u``;
    Newton's method with step halving maximises it (prior ``-precision u^2 / 2``).

    Returns
    -------
    u, gain : float
        The best weight and the gain of the objective there.
    """
    return _maximise(z, c, _NO_GROUPS, a, precision, max_iter, False)


@numba.njit(cache=True)
def one_weight_gain_grouped(
    z: np.ndarray,
    c: np.ndarray,
    ptr: np.ndarray,
    a: np.ndarray,
    precision: float,
    max_iter: int,
) -> tuple[float, float]:
    """:func:`one_weight_gain` for terms of several moves (``!`` blocks).

    Term ``g`` has the moves ``ptr[g]:ptr[g + 1]`` and is
    ``-log(1 + sum_m exp(z[m] - c[m] u))``; a term of one move is the binary
    case. Its derivative in ``u`` is ``sum_m p_m c_m`` and its second derivative
    ``-(sum_m p_m c_m^2 - (sum_m p_m c_m)^2)`` with ``p_m`` the probability of
    move ``m``'s world, so the gain stays concave and the same damped Newton
    search applies.
    """
    return _maximise(z, c, ptr, a, precision, max_iter, True)


@numba.njit(cache=True)
def _nonzero_live(rows: np.ndarray, values: np.ndarray, alive: np.ndarray) -> tuple:
    """Return the entries of a column with a non-zero value on a live move (int64 rows)."""
    n = 0
    for i in range(len(rows)):
        if values[i] != 0 and alive[rows[i]]:
            n += 1
    r = np.empty(n, dtype=np.int64)
    c = np.empty(n)
    k = 0
    for i in range(len(rows)):
        if values[i] != 0 and alive[rows[i]]:
            r[k] = rows[i]
            c[k] = values[i]
            k += 1
    return r, c


@numba.njit(cache=True)
def one_weight_gain_at(
    z: np.ndarray,
    rows: np.ndarray,
    values: np.ndarray,
    term_weight: np.ndarray,
    alive: np.ndarray,
    precision: float,
    max_iter: int,
) -> tuple[float, float]:
    """:func:`one_weight_gain` of the column ``values`` at ``rows`` (one move per term).

    The column's zero entries are left out and ``z`` and the term weights read at
    its rows here, in one call: the floats :func:`one_weight_gain` gets from the
    same arrays gathered by numpy.
    """
    r, c = _nonzero_live(rows, values, alive)
    if len(r) == 0:
        return 0.0, 0.0
    no_groups = np.zeros(1, dtype=np.int64)
    return _maximise(z[r], c, no_groups, term_weight[r], precision, max_iter, False)


@numba.njit(cache=True)
def one_weight_gain_blocks(
    z: np.ndarray,
    rows: np.ndarray,
    values: np.ndarray,
    move_term: np.ndarray,
    term_start: np.ndarray,
    alive: np.ndarray,
    term_weight: np.ndarray,
    precision: float,
    max_iter: int,
) -> tuple[float, float]:
    """:func:`one_weight_gain_grouped` of the column ``values`` at move ``rows``, in one call.

    Dead moves and zero entries are left out; every live move of each touched
    term joins its group (:func:`touched_terms`).
    """
    r, c = _nonzero_live(rows, values, alive)
    if len(r) == 0:
        return 0.0, 0.0
    terms, moves, ptr, cc = touched_terms(r, c, move_term, term_start, alive)
    return _maximise(z[moves], cc, ptr, term_weight[terms], precision, max_iter, True)


@numba.njit(cache=True)
def atom_has(
    truth: np.ndarray,
    base: np.ndarray,
    strides: np.ndarray,
    db: np.ndarray,
    args: tuple,
    by_db: np.ndarray,
    value: bool,
) -> np.ndarray:
    """Return per row whether the literal's atom has ``value``: ``truth_at(truth, keys) == value``.

    ``keys`` as :func:`atom_keys` computes them; a row without an atom reads false.
    """
    keys = atom_keys(base, strides, db, args, by_db)
    out = np.empty(len(keys), dtype=np.bool_)
    for i in range(len(keys)):
        t = truth[keys[i]] if keys[i] >= 0 else False
        out[i] = t == value
    return out


@numba.njit(cache=True)
def atom_move_rows(
    base: np.ndarray,
    strides: np.ndarray,
    db: np.ndarray,
    args: tuple,
    by_db: np.ndarray,
    row_base: np.ndarray,
) -> np.ndarray:
    """Return :func:`atom_rows` of :func:`atom_keys`' keys in one call."""
    return atom_rows(atom_keys(base, strides, db, args, by_db), base, row_base, db)


@numba.njit(cache=True)
def softplus_all(z: np.ndarray) -> np.ndarray:
    """Return ``softplus(z)`` per entry (the search's gain bounds read it at every candidate)."""
    out = np.empty(len(z))
    for i in range(len(z)):
        out[i] = _softplus(z[i])
    return out


@numba.njit(cache=True)
def one_weight_gain_bound(
    sp_z: np.ndarray, rows: np.ndarray, values: np.ndarray, term_weight: np.ndarray
) -> float:
    """Return an upper bound on :func:`one_weight_gain_at`'s gain (one move per term).

    For ``u >= 0`` a row with ``c > 0`` adds ``a (softplus(z) - softplus(z - c u)) <=
    a softplus(z)``, a row with ``c < 0`` adds at most zero, and the prior subtracts;
    so the gain is at most the sum of ``a softplus(z)`` over the rows with ``c > 0``,
    and for ``u <= 0`` over those with ``c < 0``. One pass, no search; ``sp_z`` is
    :func:`softplus_all` of the model's log-odds ``z`` (the same for every candidate
    of a round).
    """
    pos = 0.0
    neg = 0.0
    for i in range(len(rows)):
        c = values[i]
        if c == 0:
            continue
        r = rows[i]
        s = term_weight[r] * sp_z[r]
        if c > 0:
            pos += s
        else:
            neg += s
    return max(pos, neg)


@numba.njit(cache=True)
def column_nonzeros(
    n: int,
    rows0: np.ndarray,
    w0: np.ndarray,
    violated: bool,
    rows1: np.ndarray,
    w1: np.ndarray,
    ptr: np.ndarray,
    atoms: np.ndarray,
    blocks: bool,
) -> tuple:
    """Return a clause's column of the move matrix as ascending rows (int32) and values.

    In one call what ``Grounder.column``, ``Scorer.parts`` and the non-zero
    selection did in several, in the same order (the same floats): the violated
    groundings' rows ``rows0`` (one column per non-evidence literal; ``violated``
    false: none) subtract their weights ``w0`` from the loss, the one-true
    groundings' rows ``rows1`` (every ``t1`` table, in order) add ``w1`` to the
    gain, with ``blocks`` both are summed per move (:func:`move_sums`), and the
    column is gain minus loss.
    """
    plus = np.zeros(n)
    minus = np.zeros(n)
    if violated:
        scatter_violated(rows0, w0, minus)
        minus = -minus
    scatter_add(rows1, w1, plus)
    if blocks:
        plus = move_sums(ptr, atoms, plus)
        minus = move_sums(ptr, atoms, minus)
    v = plus - minus
    k = 0
    for i in range(len(v)):
        if v[i] != 0:
            k += 1
    rows = np.empty(k, dtype=np.int32)
    vals = np.empty(k)
    k = 0
    for i in range(len(v)):
        if v[i] != 0:
            rows[k] = i
            vals[k] = v[i]
            k += 1
    return rows, vals


@numba.njit(cache=True)
def _log1p_sum_exp_where(
    y: np.ndarray, c: np.ndarray, lo: int, hi: int, sign: float
) -> float:
    """Return ``log(1 + sum(exp(y[k])))`` over ``k`` in ``lo:hi`` with ``sign * c[k] <= 0``."""
    m = 0.0
    for k in range(lo, hi):
        if sign * c[k] <= 0 and y[k] > m:
            m = y[k]
    s = np.exp(-m)
    for k in range(lo, hi):
        if sign * c[k] <= 0:
            s += np.exp(y[k] - m)
    return m + np.log(s)


@numba.njit(cache=True)
def one_weight_gain_blocks_bound(
    z: np.ndarray,
    rows: np.ndarray,
    values: np.ndarray,
    move_term: np.ndarray,
    term_start: np.ndarray,
    alive: np.ndarray,
    term_weight: np.ndarray,
) -> float:
    """Return an upper bound on :func:`one_weight_gain_blocks`' gain.

    For ``u >= 0`` a term's moves with ``c <= 0`` keep at least their weight at
    ``u = 0`` in the normaliser (those with ``c > 0`` at least zero), so the term
    gains at most ``L(all) - L(c <= 0)`` with ``L(S) = log(1 + sum_S exp z)``;
    for ``u <= 0`` at most ``L(all) - L(c >= 0)``; the prior only subtracts.
    """
    r, c = _nonzero_live(rows, values, alive)
    if len(r) == 0:
        return 0.0
    terms, moves, ptr, cc = touched_terms(r, c, move_term, term_start, alive)
    y = z[moves]
    # Each distinct term's two differences once (the same floats for equal terms).
    term, reps = _distinct_terms(y, cc, ptr)
    up = np.empty(len(reps))
    down = np.empty(len(reps))
    for k in range(len(reps)):
        lo, hi = ptr[reps[k]], ptr[reps[k] + 1]
        full = _log1p_sum_exp(y, lo, hi)
        up[k] = full - _log1p_sum_exp_where(y, cc, lo, hi, 1.0)
        down[k] = full - _log1p_sum_exp_where(y, cc, lo, hi, -1.0)
    pos = 0.0
    neg = 0.0
    for t in range(len(terms)):
        pos += term_weight[terms[t]] * up[term[t]]
        neg += term_weight[terms[t]] * down[term[t]]
    return max(pos, neg)


@numba.njit(cache=True)
def csc_times(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, n: int, w: np.ndarray
) -> np.ndarray:
    """Return ``D @ w`` for the ``n``-row CSC matrix ``D``: each row's entries in column order.

    scipy's CSC product adds them the same way (from zero, column by column), and so
    does its CSR product of a canonical matrix: the same floats.
    """
    out = np.zeros(n)
    for j in range(len(indptr) - 1):
        wj = w[j]
        for k in range(indptr[j], indptr[j + 1]):
            out[indices[k]] += data[k] * wj
    return out


@numba.njit(cache=True)
def csc_transpose_times(
    indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """Return ``D.T @ x`` for the CSC matrix ``D``: each column's entries in row order.

    The CSC arrays are the CSR arrays of ``D.T``, whose scipy product sums each row
    in this order from zero: the same floats.
    """
    m = len(indptr) - 1
    out = np.empty(m)
    for j in range(m):
        s = 0.0
        for k in range(indptr[j], indptr[j + 1]):
            s += data[k] * x[indices[k]]
        out[j] = s
    return out
