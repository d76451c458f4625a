"""The derived state of a network on disk: clauses in atom order, weight codes, compact state.

Each structure against an independent construction on random networks
(hypothesis): the atom-ordered copy is a stable sort of the clauses by
smallest atom (numpy's lexsort), with the same literals; the renumbered
incidence is the original one mapped; weight codes decode to the weights bit
for bit; the compact engine state (weights as codes, one count per clause,
partners read from the clause) makes the full state's bookkeeping flip for
flip: the same deltas, cost, costly list (through the renumbering) and
recomputed partners equal to the full state's stored ones.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference import disk_order
from mlnlite.inference.arrays import kernel_net
from mlnlite.inference.kernels import engine

WEIGHTS = [-1.5, -0.2, 0.0, 0.4, 0.4, 1.1, 2.0, 1e-3, 0.1 + 0.2]


@hs.composite
def networks(draw):
    n = draw(hs.integers(1, 12))
    clauses = []
    for _ in range(draw(hs.integers(0, 25))):
        atoms = draw(hs.lists(hs.integers(1, n), min_size=1, max_size=min(4, n), unique=True))
        signs = draw(hs.lists(hs.booleans(), min_size=len(atoms), max_size=len(atoms)))
        lits = [a if s else -a for a, s in zip(atoms, signs, strict=True)]
        clauses.append((lits, draw(hs.sampled_from(WEIGHTS))))
    return GroundNetwork.from_clauses(n, clauses)


@pytest.fixture(params=[1, 3, 1 << 22])
def small_pieces(request, monkeypatch):
    """Every pass in pieces of 1, 3 or one piece: the same arrays."""
    monkeypatch.setattr(disk_order, "PIECE", request.param)
    monkeypatch.setattr(disk_order, "SCATTER_PIECE", request.param)
    monkeypatch.setattr(engine, "SETUP_CHUNK", request.param)
    monkeypatch.setattr(engine, "OTHER_CHUNK", request.param)
    return request.param


def test_atom_ordered_copy_is_a_stable_sort_by_smallest_atom(small_pieces):
    @settings(max_examples=40, deadline=None)
    @given(networks())
    def check(net):
        ptr, lits = net.clause_ptr, net.clause_lits
        calls = []
        (nptr, nlits, occ_ptr, occ_clause, occ_pos), order = disk_order.atom_ordered_net(
            net, between=lambda: calls.append(1))
        m = net.n_clauses
        keys = np.array([np.abs(lits[ptr[c]:ptr[c + 1]]).min() - 1 if ptr[c + 1] > ptr[c]
                         else net.n_atoms for c in range(m)], dtype=np.int64)
        want = np.lexsort((np.arange(m), keys))  # sorted clause j is original clause want[j]
        assert np.array_equal(np.sort(order), np.arange(m))  # a permutation
        assert np.array_equal(order[want], np.arange(m))
        for c in range(m):
            j = order[c]
            assert np.array_equal(nlits[nptr[j]:nptr[j + 1]], lits[ptr[c]:ptr[c + 1]])
        assert nptr[-1] == len(lits)
        o_ptr, o_clause, o_pos = engine.build_occurrences(net.n_atoms, ptr, lits)
        assert np.array_equal(occ_ptr, o_ptr) and np.array_equal(occ_pos, o_pos)
        assert np.array_equal(occ_clause, order[o_clause])
        # the renumbered incidence is the copy's own: each occurrence's clause holds the atom
        for a in range(net.n_atoms):
            for k in range(occ_ptr[a], occ_ptr[a + 1]):
                c = occ_clause[k]
                assert (a + 1 if occ_pos[k] else -(a + 1)) in nlits[nptr[c]:nptr[c + 1]]

    check()


def test_weight_codes_decode_to_the_weights_exactly(small_pieces):
    @settings(max_examples=40, deadline=None)
    @given(hs.lists(hs.floats(allow_nan=False, allow_infinity=False, width=64), max_size=40),
           hs.randoms(use_true_random=False))
    def check(w, rnd):
        w = np.asarray(w, dtype=np.float64)
        order = np.arange(len(w), dtype=np.int32)
        rnd.shuffle(order)
        codes, table = disk_order.weight_codes(len(w), lambda lo, hi: w[lo:hi], order)
        assert codes.dtype == np.uint8 or len(table) > 256
        got = table[codes[order]]
        assert np.array_equal(got, w)  # (equal as numbers: -0.0 may decode to 0.0)

    check()


def test_weight_codes_widen_past_256_values():
    w = np.arange(300, dtype=np.float64) / 7
    order = np.arange(300, dtype=np.int32)[::-1].copy()
    codes, table = disk_order.weight_codes(300, lambda lo, hi: w[lo:hi], order)
    assert codes.dtype == np.uint16 and np.array_equal(table[codes[order]], w)


def test_compact_state_flips_as_the_full_state(small_pieces):
    @settings(max_examples=40, deadline=None)
    @given(networks(), hs.integers(0, 2**31), hs.lists(hs.integers(0, 11), max_size=60))
    def check(net, seed, moves):
        full_net = kernel_net(net)
        w = net.weights.astype(np.float64)
        dnet, order = disk_order.atom_ordered_net(net)
        codes = disk_order.weight_codes(net.n_clauses, lambda lo, hi: w[lo:hi], order)
        truth = np.random.default_rng(seed).random(net.n_atoms) < 0.5
        full = engine.make_state(truth, w, full_net)
        compact = engine.make_state(truth, codes, dnet, order=order, between=lambda: None)
        assert compact[2].dtype == np.int8 and compact[2].ndim == 1
        # the partners the compact flip reads from the clause are the full state's stored ones
        for a in range(net.n_atoms):
            for k in range(full_net[2][a], full_net[2][a + 1]):
                c = dnet[3][k]
                lo, hi = dnet[0][c], dnet[0][c + 1]
                b = -1
                if hi - lo == 2:
                    b0 = abs(dnet[1][lo]) - 1
                    b = abs(dnet[1][lo + 1]) - 1 if b0 == a else b0
                assert b == full[9][k]
        for a in [m % net.n_atoms for m in moves] + list(range(net.n_atoms)):
            assert np.array_equal(full[0], compact[0])
            assert np.array_equal(full[3], compact[3])  # deltas, bit for bit
            assert full[7][0] == compact[7][0]
            n = full[6][0]
            assert n == compact[6][0]
            assert np.array_equal(order[full[4][:n]], compact[4][:n])  # same list, renumbered
            assert np.array_equal(full[2][:, 0], compact[2][order])
            engine.flip(a, full_net, full)
            engine.flip(a, dnet, compact)

    check()
