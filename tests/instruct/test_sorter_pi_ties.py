"""Algorithm 2 with ``pi_ties="attention"``: the pi-model's ties follow the Phi-model's attention.

Oracles written here in plain Python from the rule's statement (the top set of
the pi-model's row, each tied option scored by the attention at the entity its
gesture points at: Pickup and Drop at the entity the robot stands at, Goto(e)
at e): :func:`pi_choice_values`' top set, the options the decision kernel
draws for pi (with many seeds: inside the oracle's set and every one of it
reached), the endorsement of the Q-learner's greedy option through the
narrowed choice, the struck-off test on the narrowed choice, and the
validation and the thesis's default.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from domains.sorter import relational_key
from mlnlite.errors import MLNValueError
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.controller import Algorithm2
from mlnlite.instruct.sorter.experiments import IFExperiment, get_experiment
from mlnlite.instruct.sorter.learner import SorterIFLearner

_PI = st.lists(st.sampled_from([0.0, 0.1, 0.25, 0.5]), min_size=8, max_size=8)
_ATT = st.lists(st.sampled_from([0.0, 0.2, 0.5, 1.0]), min_size=6, max_size=6)
_STATES = st.tuples(st.integers(0, 5), st.integers(0, 1), st.lists(st.integers(0, 1), min_size=3,
                    max_size=3))  # fmt: skip


def _state(s):
    botat, carry, inb = s
    return np.array([botat, carry, *inb, 0, 1, 2, 1, 2, 0], dtype=np.int64)


def _entity(state, a):
    """The entity the teacher points at for option ``a`` (Pickup 0, Drop 1, Goto(e) 2 + e)."""
    return int(state[0]) if a in (0, 1) else a - 2


def _oracle(state, pi, att, by_attention):
    top = [a for a in range(8) if pi[a] == max(pi)]
    if not by_attention or len(top) < 2:
        return set(top)
    best = max(att[_entity(state, a)] for a in top)
    return {a for a in top if att[_entity(state, a)] == best}


@settings(max_examples=400, deadline=None)
@given(_STATES, _PI, _ATT, st.booleans())
def test_the_choice_values_top_set_is_the_oracles(s, pi, att, by_attention):
    state = _state(s)
    out = np.empty(8)
    kn.pi_choice_values(state, np.array(pi), np.array(att), by_attention, out)
    top = {a for a in range(8) if out[a] == out.max()}
    assert top == _oracle(state, pi, att, by_attention)
    if not by_attention:
        np.testing.assert_array_equal(out, pi)  # the thesis: the pi-model's row itself


def _cfg(ties, use_phi=0.0):
    cfg = np.zeros(kn.CFG_SIZE)
    cfg[kn.C_EPS], cfg[kn.C_TEMP], cfg[kn.C_SCALE] = 0.07, 5.0, 10.0
    cfg[kn.C_USE_PI], cfg[kn.C_USE_PHI], cfg[kn.C_NCOL] = 1.0, use_phi, 8
    cfg[kn.C_CHECK], cfg[kn.C_MARGIN], cfg[kn.C_PI_TIES] = 1.0, 1.0, float(ties)
    return cfg


def _decide(state, cfg, pi, att, seed, veto=None):
    mi = qk.new_index()
    mi[relational_key(state)] = 0
    q = np.zeros((1, 8))  # the Q-learner ties everywhere: confidence 0, pi decides
    qp = np.zeros((6 * 6 * 4 * 8 * 2, 8))
    return kn.decide(state, cfg, 0, q, np.zeros((1, 8), dtype=np.int64), q.copy(), q.copy(), qp,
                     np.zeros(qp.shape, dtype=np.int64), qp.copy(), qp.copy(), mi,
                     np.array(pi)[None, :], np.array(att)[None, :], np.zeros((2, 8, 2)),
                     np.random.default_rng(seed), np.empty(3),
                     veto if veto is not None else qk.new_index(), q.copy())  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(_STATES, _PI, _ATT, st.booleans())
def test_the_pi_model_draws_exactly_among_the_oracles_options(s, pi, att, by_attention):
    state = _state(s)
    if max(pi) == 0.0:
        pi[0] = 0.5  # a model with a positive top (its margin beats the tied Q-learner)
    want = _oracle(state, pi, att, by_attention)
    if len({a for a in range(8) if pi[a] == max(pi)}) == 8:
        return  # margin 0 under "distinct" too: the Q-learner decides
    seen = set()
    for seed in range(80):
        a, src, _x = _decide(state, _cfg(by_attention), pi, att, seed)
        assert src == kn.PI
        seen.add(int(a))
    assert seen == want  # inside the set, and (80 draws, at most 8 options) all of it


@settings(max_examples=200, deadline=None)
@given(_STATES, _PI, _ATT, st.lists(st.sampled_from([-2.0, 0.0, 1.0]), min_size=8, max_size=8),
       st.integers(0, 255))  # fmt: skip
def test_endorsement_reads_the_narrowed_choice(s, pi, att, q, mask):
    state = _state(s)
    top = [a for a in range(8) if q[a] == max(q)]
    g = top[0] if len(top) == 1 else -1
    choice = _oracle(state, pi, att, True)
    want = g >= 0 and not (mask >> g) & 1 and choice == {g}
    qp = np.zeros((6 * 6 * 4 * 8 * 2, 8))
    got = kn.endorsed(_cfg(True), state, -1, 0, np.array(q), qp, np.array(pi)[None, :],
                      np.int64(mask), np.array(att)[None, :])  # fmt: skip
    assert got == want


def test_a_struck_option_outside_the_narrowed_choice_leaves_pi_deciding():
    """Pi ties Goto(O1), Goto(O2); the attention names O2; Goto(O1) struck off there."""
    state = _state((3, 0, [0, 0, 1]))
    pi = [0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0]
    att = [0.2, 1.0, 0.0, 0.0, 0.0, 0.0]
    veto = qk.new_index()
    veto[relational_key(state)] = np.int64(1 << 2)
    a, src, _x = _decide(state, _cfg(True), pi, att, 0, veto)
    assert (a, src) == (3, kn.PI)
    # The thesis's tie draws Goto(O1) too, so the struck option takes pi out.
    _a, src, _x = _decide(state, _cfg(False), pi, att, 0, veto)
    assert src == kn.QLEARNER or src == kn.EXPLORE


def test_pi_ties_is_validated_and_random_is_the_default():
    with pytest.raises(MLNValueError, match="pi_ties"):
        Algorithm2(pi_ties="first")
    assert Algorithm2().pi_ties == "random"
    assert SorterIFLearner().pi_ties == "random"
    with pytest.raises(MLNValueError, match="pi_ties"):
        SorterIFLearner(pi_ties="first")._validate()


def test_sorter_humans_if_rows_use_the_attention_and_round_trip():
    exp = get_experiment("sorter-human")
    rows = {s.label: s for s in exp.learners}
    for tag in ("clean", "silent", "C=0.9", "C=0.8", "late"):
        assert rows[f"IF {tag}"].pi_ties == "attention"
        assert rows[f"IF checked {tag}"].pi_ties == "random"
        assert rows[f"IF (thesis) {tag}"].pi_ties == "random"
    assert IFExperiment.from_dict(exp.to_dict()) == exp
    # The thesis's value is not written, so other experiments keep their fingerprints.
    main = get_experiment("sorter-main").to_dict()
    assert all("pi_ties" not in s for s in main["learners"])
