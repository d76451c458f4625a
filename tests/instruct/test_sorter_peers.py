"""The Sorter's Policy Shaping and TAMER+RL against their closed-form rules, and sorter-human."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from domains.sorter import SorterEnv, relational_key
from mlnlite.errors import MLNValueError
from mlnlite.instruct.control import EXPLORATION, INSTRUCTION, MODEL, Q_LEARNER
from mlnlite.instruct.sorter import peers

OBS = np.array([0, 0, 0, 0, 0, 0, 1, 2, 1, 2, 0], dtype=np.int64)  # at O1, hands empty
OTHER = np.array([4, 0, 0, 0, 0, 0, 1, 2, 1, 2, 0], dtype=np.int64)  # at B2
RECOLOURED = np.array([0, 0, 0, 0, 0, 5, 1, 2, 1, 2, 5], dtype=np.int64)  # OBS, colour renamed


def closed_form_shaping(q, d, c, t):
    w = np.exp((q - q.max()) / t) * c**d / (c**d + (1 - c) ** d)
    return w / w.sum()


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(-30, 0), min_size=8, max_size=8),
    st.lists(st.integers(-6, 6), min_size=8, max_size=8),
    st.floats(0.55, 0.99),
    st.floats(0.5, 5.0),
)
def test_shaping_policy_is_griffiths_product(q, d, c, t):
    q, d = np.array(q), np.array(d, dtype=np.float64)
    np.testing.assert_allclose(peers.shaping_policy(q, d, c, t), closed_form_shaping(q, d, c, t),
                               rtol=1e-9, atol=1e-12)  # fmt: skip


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.floats(-30, 0), min_size=8, max_size=8),
    st.lists(st.integers(0, 5), min_size=8, max_size=8),
    st.floats(0, 200),
)
def test_tamer_values_are_q_plus_beta_times_the_instruction_frequencies(q, h, beta):
    q, h = np.array(q), np.array(h, dtype=np.float64)
    want = q + beta * h / h.sum() if h.sum() > 0 else q
    np.testing.assert_allclose(peers.tamer_values(q, h, beta), want, rtol=1e-12, atol=1e-12)


def _started(peer):
    peer.start(None, SorterEnv())
    return peer


def _decide(peer, obs, q, instr, ep=0, eps=0.0, rng=None):
    c = peer.compiled()
    z = np.zeros((1, 8), dtype=np.int64)
    rng = rng if rng is not None else np.random.default_rng(0)
    ds = np.zeros((1, obs.size), dtype=np.int64)
    return c.decide(c.state, obs, 0, 0, q, z, q.copy(), q * 0, instr, ds, np.zeros(1, np.int64),
                    0, ep, 0, eps, rng)  # fmt: skip


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(0, 7), min_size=1, max_size=12))
def test_policy_shaping_counts_are_right_minus_wrong_labels(instructions):
    # d(s, a) = (instructions of a) - (instructions of any other option) = 2 n_a - N.
    ps = _started(peers.SorterPolicyShaping())
    q = np.zeros((1, 8))
    for a in instructions:
        assert _decide(ps, OBS, q, a) == (a, INSTRUCTION)
    n = np.bincount(instructions, minlength=8)
    np.testing.assert_array_equal(ps.feedback(OBS), 2 * n - len(instructions))
    # The reduced state: a colour renamed is the same state; another place is not.
    np.testing.assert_array_equal(ps.feedback(RECOLOURED), ps.feedback(OBS))
    np.testing.assert_array_equal(ps.feedback(OTHER), np.zeros(8))
    assert relational_key(RECOLOURED) == relational_key(OBS)


def test_policy_shaping_draws_follow_the_closed_form():
    ps = _started(peers.SorterPolicyShaping(consistency=0.8, temperature=2.0))
    q = np.array([[-3.0, -1.0, -2.0, -4.0, -1.0, -5.0, -2.0, -3.0]])
    for a in (1, 1, 2, 1, 4):
        _decide(ps, OBS, q, a)
    p = closed_form_shaping(q[0], ps.feedback(OBS), 0.8, 2.0)
    rng = np.random.default_rng(1)
    n = 20000
    picks = np.array([_decide(ps, OBS, q, -1, rng=rng)[0] for _ in range(n)])
    freq = np.bincount(picks, minlength=8) / n
    assert np.all(np.abs(freq - p) <= 5 * np.sqrt(p * (1 - p) / n) + 1e-9), (freq, p)
    # Sources: a greedy option is the Q-learner's, another one with positive net
    # feedback the model's, any other exploration.
    d = ps.feedback(OBS)
    for a, s in (_decide(ps, OBS, q, -1, rng=rng) for _ in range(2000)):
        want = Q_LEARNER if q[0, a] == q.max() else (MODEL if d[a] > 0 else EXPLORATION)
        assert s == want, (a, s, d)
    q2 = np.array([[-1.0, -3.0, -2.0, -4.0, -1.5, -5.0, -2.0, -3.0]])  # 1 not greedy now
    seen = {s for a, s in (_decide(ps, OBS, q2, -1, rng=rng) for _ in range(2000)) if a == 1}
    assert seen == {MODEL}


def test_tamer_acts_greedily_on_q_plus_the_decayed_bias():
    tr = _started(peers.SorterTamerRL(beta0=100.0, decay=0.99))
    q = np.array([[-10.0, -2.0, -30.0, -4.0, -8.0, -9.0, -7.0, -6.0]])
    for a in (3, 3, 0):
        _decide(tr, OBS, q, a)
    np.testing.assert_array_equal(tr.feedback(OBS), [1, 0, 0, 2, 0, 0, 0, 0])
    for ep in (0, 100, 400):
        beta = 100.0 * 0.99**ep
        want = int(np.argmax(q[0] + beta * np.array([1, 0, 0, 2, 0, 0, 0, 0]) / 3))
        a, src = _decide(tr, OBS, q, -1, ep=ep)
        assert a == want and src == (Q_LEARNER if want == 1 else MODEL), (ep, a, want)
    assert _decide(tr, OTHER, q, -1) == (1, Q_LEARNER)  # never instructed: H = 0
    a, src = _decide(tr, OBS, q, -1, eps=1.0)
    assert src == EXPLORATION


def test_bad_parameters_and_domain_are_refused():
    with pytest.raises(MLNValueError, match="consistency"):
        _started(peers.SorterPolicyShaping(consistency=0.0))
    with pytest.raises(MLNValueError, match="decay"):
        _started(peers.SorterTamerRL(decay=0.0))
    with pytest.raises(MLNValueError, match="peer"):
        peers.make_peer("tamer")
    from domains.transporter import TransporterEnv

    with pytest.raises(MLNValueError, match="Sorter"):
        peers.SorterPolicyShaping().start(None, TransporterEnv())


def test_sorter_human_at_reduced_scale(tmp_path):
    from mlnlite.instruct.sorter.experiments import block_table, get_experiment, run_experiment

    exp = get_experiment("sorter-human")
    labels = [s.label for s in exp.learners]
    for tag in ("clean", "silent", "C=0.9", "C=0.8", "late"):
        assert {f"IF {tag}", f"PolicyShaping {tag}", f"TAMER+RL {tag}"} <= set(labels)
    keep = ("SMDP-Q", "IF silent", "PolicyShaping C=0.8", "TAMER+RL late", "PolicyShaping clean")
    # Templates for IF and two instructed episodes keep the suite quick; the peers as shipped.
    small = [replace(s, n_train=2, structure="templates") for s in exp.learners if s.label in keep]
    exp = replace(exp, learners=tuple(small)).with_overrides(n_runs=1, n_episodes=12)
    out = run_experiment(exp, tmp_path / "h", workers=1, progress=False)
    text = block_table(out)
    assert "IF against the peers" in text and "feedback model" in text
    c = np.load(out / "curves.npz")
    n_ins = {lab: int(c[f"{lab}/n_instructions"][0]) for lab in keep}
    steps = {lab: c[f"{lab}/steps/mean"] for lab in keep}
    # Clean: every decision of the two instructed episodes is an instruction.
    assert n_ins["PolicyShaping clean"] == int(steps["PolicyShaping clean"][:2].sum())
    assert 0 < n_ins["IF silent"] < int(steps["IF silent"][:2].sum())  # some withheld
    assert n_ins["SMDP-Q"] > 0  # it too obeys the instructed episodes
    assert steps["PolicyShaping clean"][:2].max() == 11.0  # the optimal instructor's plan
