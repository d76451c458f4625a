"""Compiled row kernels of the one-pass disk grounder (`sql.ground_to_disk`).

A ground clause travels as one int64: its literal codes (``2 * atom + negated``,
atoms 1-based in the dense numbering, sorted increasing) as digits of
``radix_bits`` bits each, shifted left by ``tag_bits`` over a tag (``2 * origin +
flipped``: a soft unit ``!a`` stored as ``a``, its weight to be negated). Powers
of two: packing and unpacking are shifts and masks, not divisions (five integer
divisions a row were a tenth of a 10^8-clause grounding's CPU time). Sorting these numbers sorts
rows lexicographically, then by origin, then unflipped before flipped: the order
in which the in-memory grounder sums a merged row's weight, so a sorted run of
equal rows can be merged in one pass with the same floating-point result.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def encode_rows(keys: np.ndarray, offsets: np.ndarray, negated: np.ndarray, radix_bits: int,
                tag_bits: int, tag: int, flip_units: bool, seen: np.ndarray,
                out_key: np.ndarray, out_len: np.ndarray) -> tuple[int, int]:  # pragma: no cover
    """Canonical packed rows of a chunk of groundings; return ``(rows written, dead rows)``.

    ``keys[r, j]`` is literal ``j``'s atom key (``-1``: evidence removed it),
    ``offsets[j]`` its predicate's dense offset, ``negated[j]`` its sign. Each row
    is sorted, a repeated literal merged, a tautology dropped (as
    :func:`~mlnlite.grounding.grounder.clear_repeats_and_tautologies` does); a row
    with every literal removed is dead (the evidence falsifies it) and counted, not
    written. Every atom a kept row names is flagged in ``seen`` (tautologies too:
    the in-memory grounder numbers their atoms).
    """
    n, k = keys.shape
    buf = np.empty(max(k, 1), np.int64)
    m = 0
    dead = 0
    for r in range(n):
        c = 0
        for j in range(k):
            v = keys[r, j]
            if v >= 0:
                d = v + offsets[j]
                seen[d] = True
                buf[c] = 2 * d + 2 + negated[j]
                c += 1
        if c == 0:
            dead += 1
            continue
        for a in range(1, c):  # insertion sort: rows are short
            x = buf[a]
            b = a - 1
            while b >= 0 and buf[b] > x:
                buf[b + 1] = buf[b]
                b -= 1
            buf[b + 1] = x
        w = 0
        taut = False
        for a in range(c):
            if w > 0 and (buf[w - 1] >> 1) == (buf[a] >> 1):
                if buf[w - 1] != buf[a]:
                    taut = True
                    break
                continue  # the same literal again
            buf[w] = buf[a]
            w += 1
        if taut:
            continue
        t = tag
        if w == 1 and flip_units and (buf[0] & 1) == 1:
            buf[0] -= 1
            t += 1
        key = 0
        for a in range(w):
            key = (key << radix_bits) | buf[a]
        out_key[m] = (key << tag_bits) | t
        out_len[m] = w
        m += 1
    return m, dead


@njit(cache=True, nogil=True)
def bucket_rows(keys: np.ndarray, lengths: np.ndarray, first_shift: np.ndarray,
                radix_bits: int, n_buckets: int, out: np.ndarray,
                counts: np.ndarray) -> None:  # pragma: no cover
    """Counting-sort packed rows by (length, range of the first code) into ``out``.

    Bucket ``(length - 1) * n_buckets + (first * n_buckets >> radix_bits)``, where
    ``first = key >> first_shift[length]`` is the row's smallest code; ``counts``
    (zeroed, ``max_length * n_buckets``) receives the bucket sizes; rows keep
    their order within a bucket.
    """
    n = len(keys)
    bucket = np.empty(n, np.int64)
    for i in range(n):
        length = lengths[i]
        first = keys[i] >> first_shift[length]
        b = (length - 1) * n_buckets + ((first * n_buckets) >> radix_bits)
        bucket[i] = b
        counts[b] += 1
    start = np.empty(len(counts), np.int64)
    s = 0
    for b in range(len(counts)):
        start[b] = s
        s += counts[b]
    for i in range(n):
        b = bucket[i]
        out[start[b]] = keys[i]
        start[b] += 1


@njit(cache=True, nogil=True)
def merge_sorted_rows(keys: np.ndarray, length: int, radix_bits: int, tag_bits: int,
                      compact: np.ndarray, origin_weight: np.ndarray, origin_hard: np.ndarray,
                      lits: np.ndarray, weights: np.ndarray, hard: np.ndarray,
                      origin: np.ndarray, mult: np.ndarray) -> int:  # pragma: no cover
    """Merge sorted packed rows of one ``length``; return the number of distinct rows.

    For each distinct row: its literals as signed 1-based compact atoms
    (``compact[dense atom]``) in ``lits``; its weight the sum, in sorted order
    (origin order, a unit before its flipped negation), of ``w * count * sign``
    over each soft origin's run (what the in-memory grounder's ``bincount``
    adds); hard (weight inf) if any grounding is hard, counting then only the
    hard groundings; its origin the smallest.
    """
    n = len(keys)
    u = -1
    prev_row = -1
    tag_mask = (1 << tag_bits) - 1
    radix_mask = (1 << radix_bits) - 1
    i = 0
    while i < n:
        tag = keys[i] & tag_mask
        row = keys[i] >> tag_bits
        j = i + 1
        while j < n and keys[j] == keys[i]:
            j += 1
        cnt = float(j - i)
        o = tag >> 1
        if row != prev_row:
            u += 1
            prev_row = row
            weights[u] = 0.0
            hard[u] = False
            origin[u] = o
            mult[u] = 0.0
            rest = row
            for a in range(length - 1, -1, -1):
                code = rest & radix_mask
                rest >>= radix_bits
                atom = compact[(code >> 1) - 1] + 1
                lits[u * length + a] = -atom if (code & 1) == 1 else atom
        if origin_hard[o]:
            if not hard[u]:
                hard[u] = True
                mult[u] = 0.0  # a hard row counts its hard groundings only
            mult[u] += cnt
        else:
            c = origin_weight[o] * cnt
            weights[u] += -c if (tag & 1) == 1 else c
            if not hard[u]:
                mult[u] += cnt
        i = j
    for v in range(u + 1):
        if hard[v]:
            weights[v] = np.inf
    return u + 1
