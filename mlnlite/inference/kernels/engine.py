"""The one local-search state and block-move kernel of MaxWalkSAT, SampleSAT and Gibbs.

The engine keeps, for a truth assignment, a vector of *signed* clause weights
``w`` and optional *clique factors*, the number of true literals per clause,
the costly clauses and cliques and, per atom, the change in cost that flipping
it would cause. A clause of weight ``w > 0`` costs ``w`` when no literal is
true; a clause of weight ``w < 0`` costs ``|w|`` when some literal is true (the
convention of :meth:`mlnlite.grounding.GroundNetwork.cost`); ``w == 0``
switches a clause off. With that convention the bookkeeping is the same for
both signs: flipping an atom whose literal is the only false-to-true "maker" of
a clause changes the cost by ``-w``; breaking the only true literal changes it
by ``+w``.

A *clique factor* ``s`` over atoms ``S`` with ``t`` of them true stands for
many clauses at once (see :mod:`mlnlite.inference.cliques`); it costs

* ``w_s t (t - 1) / 2`` when ``cap_s < 0`` (soft mode: the pair clauses
  ``!a v !b`` of weight ``w_s`` of an at-most-one clique), or
* ``w_s max(t - cap_s, 0)`` when ``cap_s >= 0`` (cap mode: MC-SAT's selected
  "at most ``cap_s`` true", ``w_s = 1``).

A clique's share of an atom's flip cost is computed on demand from ``t``
(:func:`move_cost`), so a flip costs O(1) for the clique instead of one
update per pair clause. Clique atoms are in no block and in one clique only.

MaxWalkSAT uses the soft weights; SampleSAT uses weights in ``{-1, 0, +1}``
and caps (the constraints MC-SAT selected); Gibbs sampling uses the soft
weights and reads a move's cost as a log-odds.

Every function is compiled with numba. Arrays travel in plain tuples (no
jitclass, so compiled code is cached on disk):

* ``net = (clause_ptr, clause_lits, occ_ptr, occ_clause, occ_positive)``, fixed;
* ``st = (truth, w, rec, delta, costly, costly_pos, counters, cost, occ_w,
  occ_other, cq)``, mutable: ``rec[c] = (true literals, XOR of their atom
  ids)``, so the one true atom of a clause with a single true literal is known
  in O(1); ``costly[:counters[0]]`` lists the costly clauses; ``cost[0]`` is the
  total cost; ``occ_w``/``occ_other`` hold per occurrence (the atom-to-clause
  CSR of ``net``) the clause weight and, for two-literal clauses, the other
  atom (``-1`` otherwise), so a flip reads them sequentially;
* ``cq = (clique_of, cq_ptr, cq_atoms, cq_w, cq_cap, cq_t, cq_costly,
  cq_costly_pos)``: per atom its clique or -1, the cliques as CSR, their
  weights, caps and true counts; ``cq_costly[:counters[1]]`` lists the costly
  cliques. The clique part is optional: MaxWalkSAT's states have 10 arrays
  and compile to clique-free code; SampleSAT and Gibbs need it (possibly
  empty, :func:`no_cliques`);
* ``blk = (block_of, block_ptr, block_atoms, block_true)``: per atom its block or
  -1, the blocks as CSR, and each block's currently true atom.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import overload

from mlnlite._sorted_sets import unique


@njit(cache=True)
def build_occurrences(
    n_atoms: int, clause_ptr: np.ndarray, clause_lits: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the atom-to-clause incidence as CSR: ``(occ_ptr, occ_clause, occ_positive)``."""
    counts = np.zeros(n_atoms + 1, dtype=np.int64)
    for k in range(len(clause_lits)):
        counts[abs(clause_lits[k])] += 1
    occ_ptr = np.cumsum(counts)
    fill = occ_ptr[:-1].copy()
    occ_clause = np.empty(len(clause_lits), dtype=np.int32)
    occ_pos = np.empty(len(clause_lits), dtype=np.bool_)
    n_clauses = len(clause_ptr) - 1
    for c in range(n_clauses):
        for k in range(clause_ptr[c], clause_ptr[c + 1]):
            lit = clause_lits[k]
            a = abs(lit) - 1
            occ_clause[fill[a]] = c
            occ_pos[fill[a]] = lit > 0
            fill[a] += 1
    return occ_ptr, occ_clause, occ_pos


def no_cliques(n_atoms: int) -> tuple:
    """Return the ``cq`` tuple of a state without clique factors."""
    return cliques_tuple(n_atoms, np.zeros(1, np.int64), np.zeros(0, np.int32),
                         np.zeros(0), np.zeros(0, np.int64))


def cliques_tuple(n_atoms: int, ptr: np.ndarray, atoms: np.ndarray, w: np.ndarray,
                  cap: np.ndarray) -> tuple:
    """Return a fresh ``cq`` tuple (counts filled by :func:`reset`)."""
    n = len(ptr) - 1
    clique_of = np.full(n_atoms, -1, dtype=np.int32)
    for s in range(n):
        clique_of[atoms[ptr[s]:ptr[s + 1]]] = s
    return (
        clique_of,
        np.ascontiguousarray(ptr, dtype=np.int64),
        np.array(atoms, dtype=np.int32),  # a copy: restarts shuffle it in place
        np.array(w, dtype=np.float64),
        np.array(cap, dtype=np.int64),
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.int32),
        np.full(n, -1, dtype=np.int32),
    )


def make_state(truth: np.ndarray, w: np.ndarray | tuple, net: tuple, cq: tuple | None = None,
               alloc: object | None = None, between: object | None = None,
               order: np.ndarray | None = None) -> tuple:
    """Return a state for ``truth`` and signed weights ``w`` (both copied), filled by :func:`reset`.

    ``cq`` (default: none) is taken over, not copied; without it the state has
    no clique part (10 arrays) and compiles to clique-free code. ``alloc(shape,
    dtype)``, when given, makes the per-clause and per-occurrence arrays
    (zeroed; e.g. file-backed, :mod:`mlnlite.inference.disk_state`); their
    contents, and so every result, are the same as without it. ``between()``,
    when given, is called between chunks of the set-up passes, which then run
    in pieces of about ``SETUP_CHUNK`` clauses or occurrences (a network on
    disk drops its resident pages there; the same arrays either way).

    A *compact* state (``w = (codes, table)``: clause ``c`` weighs
    ``table[codes[c]]``, integer codes, taken over, not copied) keeps one
    true-literal count per clause (``rec`` 1-D, ``count_dtype(net)``) and no
    per-occurrence arrays: a flip reads a clause's weight, partner and true
    atom from ``net`` (whose clauses a network on disk keeps in atom order,
    :mod:`mlnlite.inference.disk_order`, so they are near each other). Its
    moves are the full state's, draw for draw. ``order`` (original clause ->
    clause of ``net``) makes :func:`reset` visit the clauses in the original
    order, so the costly list and the sums are the full state's over the
    original network.
    """
    clause_ptr, clause_lits, occ_ptr, occ_clause, _ = net
    n_clauses = len(clause_ptr) - 1
    n_atoms = len(truth)
    make = alloc if alloc is not None else np.zeros
    compact = isinstance(w, tuple)
    if compact:
        w_st, table = w
        costly_pos = make(n_clauses, np.int32)
        rec = make(n_clauses, count_dtype(net))
        occ_w, other = np.asarray(table, dtype=np.float64), np.zeros(0, np.int32)
        if between is None:
            costly_pos[:] = -1
        else:
            for s in range(0, n_clauses, SETUP_CHUNK):
                costly_pos[s:s + SETUP_CHUNK] = -1
                between()
    else:
        w_st = make(len(w), np.float64)
        costly_pos = make(n_clauses, np.int32)
        other = make(len(occ_clause), np.int32)
        rec = make((n_clauses, 2), np.int32)
        occ_w = make(len(occ_clause), np.float64)
    if compact:
        pass  # (no copy of the weights, no per-occurrence arrays)
    elif between is None:
        w_st[:] = w
        costly_pos[:] = -1
        _other_atoms(clause_ptr, clause_lits, occ_ptr, occ_clause, other, 0, n_atoms)
    else:
        for s in range(0, len(w), SETUP_CHUNK):
            w_st[s:s + SETUP_CHUNK] = w[s:s + SETUP_CHUNK]
            costly_pos[s:s + SETUP_CHUNK] = -1
            between()
        # Atom ranges of about OTHER_CHUNK occurrences: each occurrence reads its
        # clause's literals, pages anywhere in the file when clauses are not in
        # atom order, so a piece must be small to stay in the headroom.
        for lo, hi in _atom_pieces(occ_ptr, OTHER_CHUNK):
            _other_atoms(clause_ptr, clause_lits, occ_ptr, occ_clause, other, lo, hi)
            between()
    st = (
        np.array(truth, dtype=np.bool_),
        w_st,
        rec,
        np.zeros(n_atoms, dtype=np.float64),
        make(n_clauses, np.int32),
        costly_pos,
        np.zeros(2, dtype=np.int64),
        np.zeros(1, dtype=np.float64),
        occ_w,
        other,
    )
    if cq is not None:
        st = (*st, cq)
    if between is None and order is None:
        reset(net, st)
    else:
        reset_in_pieces(net, st, between if between is not None else (lambda: None), order)
    return st


def count_dtype(net: tuple) -> type:
    """Return the smallest integer type that holds a true-literal count of ``net``'s clauses."""
    ptr = net[0]
    longest = int(_longest_clause(ptr)) if len(ptr) > 1 else 0
    for dt in (np.int8, np.int16):
        if longest <= np.iinfo(dt).max:
            return dt
    return np.int32


@njit(cache=True)
def _longest_clause(ptr: np.ndarray) -> int:
    m = 0
    for c in range(len(ptr) - 1):
        m = max(m, ptr[c + 1] - ptr[c])
    return m


# Clauses (or occurrences) per piece of a set-up pass cut by ``between``: ~100 MB
# of state pages at most; occurrences per piece of the partner pass.
SETUP_CHUNK = 1 << 22
OTHER_CHUNK = 1 << 16


def _atom_pieces(occ_ptr: np.ndarray, per_piece: int) -> list[tuple[int, int]]:
    """Return atom ranges of about ``per_piece`` occurrences each (at least one atom)."""
    n = len(occ_ptr) - 1
    if n == 0:
        return []
    ends = np.searchsorted(occ_ptr, np.arange(per_piece, int(occ_ptr[-1]) + per_piece,
                                             per_piece), side="left")
    cuts = unique(np.clip(np.concatenate([[0], ends, [n]]), 0, n))
    return [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def reset_in_pieces(net: tuple, st: tuple, between: object,
                    order: np.ndarray | None = None) -> None:
    """:func:`reset` in pieces of ``SETUP_CHUNK`` with ``between()`` after each (same result).

    With ``order`` (original clause -> clause of ``net``) the clauses are visited
    in the original order: the same costly list and sums as the original network's.
    """
    _reset_begin(st)
    n_occ = len(net[3])
    if not _is_compact(st):
        for s in range(0, n_occ, SETUP_CHUNK):
            _reset_occurrences(net, st, s, min(s + SETUP_CHUNK, n_occ))
            between()  # type: ignore[operator]
    n_clauses = len(net[0]) - 1
    # In the original order the clauses of ``net`` are visited anywhere: pieces
    # of OTHER_CHUNK (a page a clause at most) stay in the headroom.
    step = SETUP_CHUNK if order is None else OTHER_CHUNK
    for s in range(0, n_clauses, step):
        if order is None:
            _reset_clauses(net, st, s, min(s + step, n_clauses))
        else:
            _reset_clauses_in_order(net, st, s, min(s + step, n_clauses), order)
        between()  # type: ignore[operator]
    _reset_end(st)


def _is_compact(st: tuple) -> bool:
    """Whether ``st`` is a compact state (integer weight codes; see :func:`make_state`)."""
    return np.issubdtype(np.asarray(st[1]).dtype, np.integer)


@njit(cache=True)
def _other_atoms(clause_ptr: np.ndarray, clause_lits: np.ndarray, occ_ptr: np.ndarray,
                 occ_clause: np.ndarray, out: np.ndarray, lo: int, hi: int) -> None:
    # Per occurrence of an atom (of lo..hi-1) in a two-literal clause, the clause's other atom
    # (else -1).
    for a in range(lo, hi):
        for k in range(occ_ptr[a], occ_ptr[a + 1]):
            c = occ_clause[k]
            out[k] = -1
            if clause_ptr[c + 1] - clause_ptr[c] == 2:
                b0 = abs(clause_lits[clause_ptr[c]]) - 1
                out[k] = abs(clause_lits[clause_ptr[c] + 1]) - 1 if b0 == a else b0


@njit(cache=True, inline="always")
def _add(c: int, costly: np.ndarray, costly_pos: np.ndarray, counters: np.ndarray,
         i: int) -> None:
    costly_pos[c] = counters[i]
    costly[counters[i]] = c
    counters[i] += 1


@njit(cache=True, inline="always")
def _remove(c: int, costly: np.ndarray, costly_pos: np.ndarray, counters: np.ndarray,
            i: int) -> None:
    # Swap-with-last keeps removal O(1).
    j = costly_pos[c]
    counters[i] -= 1
    last = costly[counters[i]]
    costly[j] = last
    costly_pos[last] = j
    costly_pos[c] = -1


@njit(cache=True)
def clique_step(s: int, t: int, cq_w: np.ndarray, cq_cap: np.ndarray) -> float:
    """Return the cost of clique ``s``'s ``(t + 1)``-th true atom (given ``t`` true)."""
    cap = cq_cap[s]
    if cap < 0:
        return cq_w[s] * t
    return cq_w[s] if t >= cap else 0.0


@njit(cache=True)
def clique_cost(s: int, t: int, cq_w: np.ndarray, cq_cap: np.ndarray) -> float:
    """Return the cost of clique ``s`` with ``t`` true atoms."""
    cap = cq_cap[s]
    if cap < 0:
        return cq_w[s] * t * (t - 1) / 2.0
    return cq_w[s] * (t - cap) if t > cap else 0.0


def _clique_part_cost(a: int, st: tuple) -> float:
    """Return the clique's share of flipping ``a`` (by type: 0 for a state without cliques)."""
    raise NotImplementedError  # only called from compiled code


def _clique_part_flipped(a: int, st: tuple) -> None:
    """Update ``a``'s clique after its flip (compiled by type: nothing without cliques)."""
    raise NotImplementedError


def _clique_part_reset(st: tuple) -> float:
    """Recount every clique and return their total cost (0 without cliques)."""
    raise NotImplementedError


def _costly_cliques(st: tuple) -> int:
    """Return the number of costly cliques (0 without cliques)."""
    raise NotImplementedError


# A state without its clique part (10 arrays, MaxWalkSAT's) compiles to code with
# no clique work at all: every clique access goes through these helpers, chosen by
# the state's type. (Carrying an unused clique tuple costs MaxWalkSAT a third of
# its flips per second: numba passes and reference-counts every array of a tuple.)
# The overloads stay out-of-line: inline="always" on them made numba 0.68 emit
# out-of-scope variables and the samplers crash.
@overload(_clique_part_cost)
def _ov_part_cost(a, st):  # noqa: ANN001, ANN202
    if len(st) <= 10:
        return lambda a, st: 0.0

    def impl(a, st):  # noqa: ANN001, ANN202
        cq = st[10]
        s = cq[0][a]
        if s < 0:
            return 0.0
        t = cq[5][s]
        if st[0][a]:
            return -clique_step(s, t - 1, cq[3], cq[4])
        return clique_step(s, t, cq[3], cq[4])

    return impl


@overload(_clique_part_flipped)
def _ov_part_flipped(a, st):  # noqa: ANN001, ANN202
    if len(st) <= 10:
        return lambda a, st: None

    def impl(a, st):  # noqa: ANN001, ANN202
        cq = st[10]
        s = cq[0][a]
        if s >= 0:
            counters = st[6]
            cq_w, cq_cap, cq_t, cq_costly, cq_costly_pos = cq[3], cq[4], cq[5], cq[6], cq[7]
            t = cq_t[s] + (1 if st[0][a] else -1)
            cq_t[s] = t
            now = clique_cost(s, t, cq_w, cq_cap) > 0.0
            if now and cq_costly_pos[s] < 0:
                _add(s, cq_costly, cq_costly_pos, counters, 1)
            elif not now and cq_costly_pos[s] >= 0:
                _remove(s, cq_costly, cq_costly_pos, counters, 1)

    return impl


@overload(_clique_part_reset)
def _ov_part_reset(st):  # noqa: ANN001, ANN202
    if len(st) <= 10:
        return lambda st: 0.0

    def impl(st):  # noqa: ANN001, ANN202
        truth, counters = st[0], st[6]
        _, cq_ptr, cq_atoms, cq_w, cq_cap, cq_t, cq_costly, cq_costly_pos = st[10]
        total = 0.0
        for s in range(len(cq_ptr) - 1):
            t = 0
            for k in range(cq_ptr[s], cq_ptr[s + 1]):
                if truth[cq_atoms[k]]:
                    t += 1
            cq_t[s] = t
            cq_costly_pos[s] = -1
            q = clique_cost(s, t, cq_w, cq_cap)
            if q > 0.0:
                _add(s, cq_costly, cq_costly_pos, counters, 1)
                total += q
        return total

    return impl


@overload(_costly_cliques)
def _ov_costly_cliques(st):  # noqa: ANN001, ANN202
    if len(st) <= 10:
        return lambda st: 0
    return lambda st: st[6][1]


@njit(cache=True, inline="always")
def move_cost(a: int, st: tuple) -> float:
    """Return the cost change of flipping atom ``a`` alone (clauses and its clique)."""
    return st[3][a] + _clique_part_cost(a, st)


@njit(cache=True, inline="always")
def n_costly(st: tuple) -> int:
    """Return the number of costly clauses and cliques (0: cost 0)."""
    return st[6][0] + _costly_cliques(st)


@njit(cache=True)
def reset(net: tuple, st: tuple) -> None:
    """Recompute every derived array of ``st`` from ``truth``, ``w`` and the caps (O(literals))."""
    _reset_begin(st)
    _occurrence_weights(net, st)
    _reset_clauses(net, st, 0, len(net[0]) - 1)
    _reset_end(st)


def _occurrence_weights(net: tuple, st: tuple) -> None:
    raise NotImplementedError  # only called from compiled code


@overload(_occurrence_weights)
def _ov_occurrence_weights(net, st):  # noqa: ANN001, ANN202
    if _compact_type(st):  # (a compact state reads the clause's weight)
        return lambda net, st: None
    return lambda net, st: _reset_occurrences(net, st, 0, len(net[3]))


@njit(cache=True)
def _reset_begin(st: tuple) -> None:
    delta, counters, cost = st[3], st[6], st[7]
    delta[:] = 0.0
    counters[0] = 0
    counters[1] = 0
    cost[0] = 0.0


@njit(cache=True)
def _reset_occurrences(net: tuple, st: tuple, lo: int, hi: int) -> None:
    occ_clause = net[3]
    w, occ_w = st[1], st[8]
    for k in range(lo, hi):
        occ_w[k] = w[occ_clause[k]]


@njit(cache=True)
def _reset_clauses(net: tuple, st: tuple, lo: int, hi: int) -> None:
    # Clauses lo..hi-1, in order: the sums into delta and cost are those of one pass.
    for c in range(lo, hi):
        _reset_clause(net, st, c)


@njit(cache=True)
def _reset_clauses_in_order(net: tuple, st: tuple, lo: int, hi: int,
                            order: np.ndarray) -> None:
    # Original clauses lo..hi-1, in order, each at its place order[c] in ``net``.
    for c in range(lo, hi):
        _reset_clause(net, st, order[c])


@njit(cache=True, inline="always")
def _reset_clause(net: tuple, st: tuple, c: int) -> None:
    clause_ptr, clause_lits = net[0], net[1]
    truth, _, _, delta, costly, costly_pos, counters, cost = st[:8]
    n = 0
    x = 0
    for k in range(clause_ptr[c], clause_ptr[c + 1]):
        lit = clause_lits[k]
        a = abs(lit) - 1
        if truth[a] == (lit > 0):
            n += 1
            x ^= a
    _set_rec(st[2], c, n, x)
    costly_pos[c] = -1
    wc = weight_at(st[1], st[8], c)
    if wc == 0.0:
        return
    if n == 0:
        for k in range(clause_ptr[c], clause_ptr[c + 1]):
            delta[abs(clause_lits[k]) - 1] -= wc
    elif n == 1:
        delta[x] += wc
    if (wc > 0.0 and n == 0) or (wc < 0.0 and n > 0):
        _add(c, costly, costly_pos, counters, 0)
        cost[0] += abs(wc)


# A compact state (make_state with weight codes) is told apart by its type: the
# weights are integer codes into ``st[8]`` and ``rec`` holds counts only. Each
# accessor compiles to the full state's array access for a full state.
def _compact_type(st) -> bool:  # noqa: ANN001
    return isinstance(st[1].dtype, types.Integer)


def weight_at(w: np.ndarray, table: np.ndarray, c: int) -> float:
    """Return clause ``c``'s signed weight from a state's ``st[1]``, ``st[8]`` (full or compact)."""
    raise NotImplementedError  # only called from compiled code


def count_at(rec: np.ndarray, c: int) -> int:
    """Return clause ``c``'s number of true literals from a state's ``st[2]``."""
    raise NotImplementedError


def _set_rec(rec: np.ndarray, c: int, n: int, x: int) -> None:
    raise NotImplementedError


# (arrays, not the state tuple, as arguments: numba reference-counts every array of a
# tuple passed to a function that is not inlined)
@overload(weight_at)
def _ov_weight_at(w, table, c):  # noqa: ANN001, ANN202
    if isinstance(w.dtype, types.Integer):
        return lambda w, table, c: table[w[c]]
    return lambda w, table, c: w[c]


@overload(count_at)
def _ov_count_at(rec, c):  # noqa: ANN001, ANN202
    if rec.ndim == 1:
        return lambda rec, c: rec[c]
    return lambda rec, c: rec[c, 0]


@overload(_set_rec)
def _ov_set_rec(rec, c, n, x):  # noqa: ANN001, ANN202
    if rec.ndim == 1:
        def impl(rec, c, n, x):  # noqa: ANN001, ANN202
            rec[c] = n
        return impl

    def impl_full(rec, c, n, x):  # noqa: ANN001, ANN202
        rec[c, 0] = n
        rec[c, 1] = x
    return impl_full


@njit(cache=True)
def _reset_end(st: tuple) -> None:
    st[7][0] += _clique_part_reset(st)


@njit(cache=True)
def flip(a: int, net: tuple, st: tuple) -> None:
    """Flip atom ``a`` and update the bookkeeping (one pass over its clauses).

    (For Python callers; compiled code calls :func:`flip_atom`, one call less.)
    """
    flip_atom(a, net, st)


def flip_atom(a: int, net: tuple, st: tuple) -> None:
    """Flip atom ``a`` (compiled code only): the full or the compact state's update."""
    raise NotImplementedError  # only called from compiled code


@overload(flip_atom)
def _ov_flip_atom(a, net, st):  # noqa: ANN001, ANN202
    if _compact_type(st):
        return lambda a, net, st: _flip_compact(a, net, st)
    return lambda a, net, st: _flip_full(a, net, st)


@njit(cache=True, inline="always")
def _first_true_changed(a: int, c: int, wc: float, b: int, s: float, lo: int, hi: int,
                        clause_lits: np.ndarray, delta: np.ndarray, costly: np.ndarray,
                        costly_pos: np.ndarray, counters: np.ndarray) -> None:
    # Clause c (literals lo..hi-1, weight wc) got its first true literal from a's flip
    # (s = 1.0) or lost its last one (s = -1.0): flipping any of its atoms now changes
    # c's part of the cost by s * wc more (b: the other atom of a two-atom clause,
    # else -1 and all of them), a's by twice that, and c enters or leaves the costly
    # list. s * wc is exactly +-wc, so the sums are the ones written out per case.
    if b >= 0:
        delta[b] += s * wc
    else:
        for j in range(lo, hi):
            delta[abs(clause_lits[j]) - 1] += s * wc
        delta[a] -= s * wc
    delta[a] += s * 2.0 * wc
    if (wc > 0.0) == (s > 0.0):
        _remove(c, costly, costly_pos, counters, 0)
    else:
        _add(c, costly, costly_pos, counters, 0)


@njit(cache=True, inline="always")
def _partner(a: int, lo: int, hi: int, clause_lits: np.ndarray) -> int:
    # The other atom of a two-literal clause (a compact state stores no partner), else -1.
    if hi - lo != 2:
        return -1
    b0 = abs(clause_lits[lo]) - 1
    return abs(clause_lits[lo + 1]) - 1 if b0 == a else b0


@njit(cache=True, inline="always")  # (into flip_atom's overload: no extra call a flip)
def _flip_full(a: int, net: tuple, st: tuple) -> None:
    # A full state: per-occurrence weight and partner, the XOR of true atoms per clause.
    clause_ptr, clause_lits, occ_ptr, occ_clause, occ_pos = net
    truth, _, rec, delta, costly, costly_pos, counters, cost, occ_w, occ_other = st[:10]
    cost[0] += move_cost(a, st)
    va = not truth[a]
    truth[a] = va
    for k in range(occ_ptr[a], occ_ptr[a + 1]):
        c = occ_clause[k]
        n = rec[c, 0]
        if occ_pos[k] == va:  # the literal became true
            rec[c, 0] = n + 1
            x = rec[c, 1]
            rec[c, 1] = x ^ a
            if n < 2:
                wc = occ_w[k]
                if wc == 0.0:
                    continue
                if n == 0:
                    _first_true_changed(a, c, wc, occ_other[k], 1.0, clause_ptr[c],
                                        clause_ptr[c + 1], clause_lits, delta, costly,
                                        costly_pos, counters)
                else:
                    delta[x] -= wc
        else:  # the literal became false
            rec[c, 0] = n - 1
            x = rec[c, 1] ^ a
            rec[c, 1] = x
            if n < 3:
                wc = occ_w[k]
                if wc == 0.0:
                    continue
                if n == 1:
                    _first_true_changed(a, c, wc, occ_other[k], -1.0, clause_ptr[c],
                                        clause_ptr[c + 1], clause_lits, delta, costly,
                                        costly_pos, counters)
                else:
                    delta[x] += wc
    _clique_part_flipped(a, st)


@njit(cache=True)
def _true_xor(clause_ptr: np.ndarray, clause_lits: np.ndarray, truth: np.ndarray,
              c: int) -> int:
    # The XOR of clause c's true atoms (what a full state's rec[c, 1] holds).
    x = 0
    for j in range(clause_ptr[c], clause_ptr[c + 1]):
        lit = clause_lits[j]
        if truth[abs(lit) - 1] == (lit > 0):
            x ^= abs(lit) - 1
    return x


@njit(cache=True, inline="always")
def _flip_compact(a: int, net: tuple, st: tuple) -> None:
    # _flip_full's updates in the same order, with the clause's weight, partner
    # and true atom read from the clause itself (net's clauses are in atom order,
    # so a flip's clauses are on a few pages) instead of per-occurrence arrays.
    clause_ptr, clause_lits, occ_ptr, occ_clause, occ_pos = net
    truth, codes, rec, delta, costly, costly_pos, counters, cost, table = st[:9]
    cost[0] += move_cost(a, st)
    va = not truth[a]
    truth[a] = va
    for k in range(occ_ptr[a], occ_ptr[a + 1]):
        c = occ_clause[k]
        n = rec[c]
        lo = clause_ptr[c]
        hi = clause_ptr[c + 1]
        if occ_pos[k] == va:  # the literal became true
            rec[c] = n + 1
            if n < 2:
                wc = table[codes[c]]
                if wc == 0.0:
                    continue
                if n == 0:
                    _first_true_changed(a, c, wc, _partner(a, lo, hi, clause_lits), 1.0, lo, hi,
                                        clause_lits, delta, costly, costly_pos, counters)
                else:  # the one atom true before (a's literal is true now)
                    delta[_true_xor(clause_ptr, clause_lits, truth, c) ^ a] -= wc
        else:  # the literal became false
            rec[c] = n - 1
            if n < 3:
                wc = table[codes[c]]
                if wc == 0.0:
                    continue
                if n == 1:
                    _first_true_changed(a, c, wc, _partner(a, lo, hi, clause_lits), -1.0, lo, hi,
                                        clause_lits, delta, costly, costly_pos, counters)
                else:  # the one atom still true
                    delta[_true_xor(clause_ptr, clause_lits, truth, c)] += wc
    _clique_part_flipped(a, st)


@njit(cache=True)
def block_partner(a: int, net: tuple, st: tuple, blk: tuple, greedy: bool) -> tuple[float, int]:
    """Return ``(cost change, partner)`` of the block-respecting move that flips ``a``.

    For an atom in no block the partner is -1 and the change is
    :func:`move_cost`. In a block, making ``a`` true turns the block's true atom
    off (the partner); making ``a`` false turns another atom on: the best one
    when ``greedy`` (ties broken uniformly at random), else a uniformly random
    one. A block of one atom cannot move: ``(inf, -1)``.
    """
    truth = st[0]
    block_of, block_ptr, block_atoms, block_true = blk
    b = block_of[a]
    if b < 0:
        return move_cost(a, st), -1
    lo = block_ptr[b]
    hi = block_ptr[b + 1]
    if hi - lo < 2:
        return np.inf, -1
    if not truth[a]:
        t = block_true[b]
        d0 = move_cost(t, st)
        flip_atom(t, net, st)
        d = d0 + move_cost(a, st)
        flip_atom(t, net, st)
        return d, t
    d0 = move_cost(a, st)
    flip_atom(a, net, st)
    if greedy:
        # Ties are broken uniformly at random: taking the first best member would
        # send every greedy move to the block's lowest-numbered atom and bias
        # SampleSAT (and so MC-SAT) towards it.
        best = np.inf
        partner = -1
        ties = 0
        for k in range(lo, hi):
            j = block_atoms[k]
            if j == a:
                continue
            dj = move_cost(j, st)
            if dj < best:
                best = dj
                partner = j
                ties = 1
            elif dj == best:
                ties += 1
                if np.random.randint(0, ties) == 0:
                    partner = j
    else:
        r = np.random.randint(0, hi - lo - 1)
        partner = block_atoms[lo + r]
        if partner == a:
            partner = block_atoms[hi - 1]
        best = move_cost(partner, st)
    flip_atom(a, net, st)
    return d0 + best, partner


@njit(cache=True)
def apply_move(a: int, partner: int, net: tuple, st: tuple, blk: tuple) -> None:
    """Flip ``a`` and its block partner (if any), keeping ``block_true`` current."""
    if partner >= 0:
        flip_atom(partner, net, st)
        flip_atom(a, net, st)
        b = blk[0][a]
        blk[3][b] = a if st[0][a] else partner
    else:
        flip_atom(a, net, st)


@njit(cache=True)
def init_block_true(truth: np.ndarray, blk: tuple) -> None:
    """Set each block's true atom from ``truth`` (which must respect the blocks)."""
    _, block_ptr, block_atoms, block_true = blk
    for b in range(len(block_ptr) - 1):
        block_true[b] = block_atoms[block_ptr[b]]
        for k in range(block_ptr[b], block_ptr[b + 1]):
            if truth[block_atoms[k]]:
                block_true[b] = block_atoms[k]


@njit(cache=True)
def random_state(n_atoms: int, blk: tuple) -> np.ndarray:
    """Return a uniformly random assignment that has exactly one true atom per block."""
    block_of, block_ptr, block_atoms, _ = blk
    truth = np.zeros(n_atoms, dtype=np.bool_)
    for a in range(n_atoms):
        if block_of[a] < 0:
            truth[a] = np.random.random() < 0.5
    for b in range(len(block_ptr) - 1):
        lo = block_ptr[b]
        truth[block_atoms[lo + np.random.randint(0, block_ptr[b + 1] - lo)]] = True
    return truth


@njit(cache=True)
def seed(s: int) -> None:
    """Seed numba's generator (separate from numpy's)."""
    np.random.seed(s)
