"""IF on the Sorter with human-like teachers: agreement examples, a known lag, tied options.

Each mechanism against an independent oracle: the agreement rule against a
brute-force count and the explicit likelihood of the noise model, the lag
against the exact solver's optimal option, the distinct margin against eq. 4.1
on the vector with the tied options merged.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from domains.sorter import COL, SorterEnv, reachable_states
from mlnlite.errors import MLNValueError
from mlnlite.instruct.human_instructors import InconsistentInstructor, LateInstructor
from mlnlite.instruct.sorter import peers
from mlnlite.instruct.sorter.confidence import margin, margin_distinct
from mlnlite.instruct.sorter.instructors import OptimalInstructor
from mlnlite.instruct.sorter.learner import SorterIFLearner
from mlnlite.instruct.sorter.mln_models import agreement_examples, error_rate_from_agreement

K = 8
# A few states of one colouring, and the same states with their colours renamed.
_BASE = reachable_states((0, 1, 2, 0, 1, 2))[:6]
_RENAMED = [np.concatenate([s[:COL], (s[COL:] + 3) % 5]) for s in _BASE]
POOL = [*_BASE, *_RENAMED]


def same_up_to_colours(a: np.ndarray, b: np.ndarray) -> bool:
    """Oracle for the relational key: equal besides colours, and the same colour equalities."""
    if not np.array_equal(a[:COL], b[:COL]):
        return False
    ca, cb = a[COL:], b[COL:]
    return all((ca[i] == ca[j]) == (cb[i] == cb[j]) for i in range(6) for j in range(6))


def brute_force_keep(states, options):
    n = len(states)
    groups = [[j for j in range(n) if same_up_to_colours(states[i], states[j])] for i in range(n)]
    pairs = [(i, j) for i, j in itertools.combinations(range(n), 2) if j in groups[i]]
    differ = sum(options[i] != options[j] for i, j in pairs)
    a = K / (K - 1)
    p = 0.0 if not pairs else (1 - np.sqrt(max(0.0, 1 - a * differ / len(pairs)))) / a
    keep = []
    for i in range(n):
        labels = [options[j] for j in groups[i]]
        counts = [labels.count(b) for b in range(K)]
        top = max(counts)
        if counts.count(top) == 1 and counts[options[i]] == top:
            keep.append(i)
    if not keep:
        keep = list(range(n))
    return keep, p


@settings(max_examples=120, deadline=None)
@given(st.lists(st.tuples(st.integers(0, len(POOL) - 1), st.integers(0, K - 1)), min_size=1,
                max_size=30))  # fmt: skip
def test_agreement_examples_are_the_clear_pluralities_of_a_brute_force_count(rows):
    states = [POOL[i] for i, _ in rows]
    options = [a for _, a in rows]
    keep, p = agreement_examples(states, options)
    want, want_p = brute_force_keep(states, options)
    assert p == pytest.approx(want_p, abs=1e-12)
    assert keep == want
    # Oracle 2: a kept label is the mode of the noise model's likelihood at its key,
    # for any error rate below (K - 1) / K (where the key has a clear plurality).
    for q in (0.05, 0.3, 0.6):
        for i in keep:
            labels = [options[j] for j in range(len(states))
                      if same_up_to_colours(states[i], states[j])]  # fmt: skip
            like = [np.prod([(1 - q) if x == b else q / (K - 1) for x in labels])
                    for b in range(K)]  # fmt: skip
            counts = np.bincount(labels, minlength=K)
            if (counts == counts.max()).sum() == 1:  # (not the all-tied fallback)
                assert int(np.argmax(like)) == options[i]


def test_a_consistent_teacher_keeps_every_instruction_and_a_lone_wrong_one_is_dropped():
    states = [POOL[0]] * 5 + [POOL[6]] + [POOL[1]]  # POOL[6] is POOL[0] renamed
    keep, p = agreement_examples(states, [3, 3, 3, 3, 3, 3, 0])
    assert keep == list(range(7)) and p == 0.0
    keep, p = agreement_examples(states, [3, 3, 3, 5, 3, 3, 0])
    assert keep == [0, 1, 2, 4, 5, 6] and 0 < p < 0.2  # the lone label at POOL[1] stays
    keep, _ = agreement_examples(states[:3], [3, 5, 3])  # POOL[0]: 3 wins, 5 dropped
    assert keep == [0, 2]
    keep, _ = agreement_examples(states[:2] + [POOL[1]], [3, 5, 0])  # a tie teaches nothing
    assert keep == [2]


@pytest.mark.parametrize("p", [0.0, 0.05, 0.1, 0.2, 0.5, 0.8])
def test_the_error_rate_inverts_the_chance_that_two_labels_differ(p):
    d = 2 * p - K / (K - 1) * p**2
    assert error_rate_from_agreement(10**6, int(round(d * 10**6)), K) == pytest.approx(p, abs=1e-5)
    assert error_rate_from_agreement(0, 0, K) == 0.0


@settings(max_examples=150, deadline=None)
@given(st.lists(st.integers(0, 6), min_size=8, max_size=8), st.integers(1, 4))
def test_distinct_margin_is_eq_4_1_with_the_tied_top_options_merged(levels, n_top):
    v = np.array(levels, dtype=np.float64)
    v[:n_top] = v.max() + 1  # n_top options tied at the top
    p = v / v.sum()
    merged = np.concatenate([[p.max()], p[n_top:]])
    assert margin_distinct(p) == pytest.approx(margin(merged), abs=1e-12)
    if n_top == 1:
        assert margin_distinct(p) == pytest.approx(margin(p), abs=1e-12)
    assert margin_distinct(np.full(8, 1 / 8)) == 0.0


def _late_learner(who, lag):
    env = SorterEnv()
    wrap = lambda s: LateInstructor(s, seed=1)  # noqa: E731
    if who == "IF":
        L = SorterIFLearner(models=(), n_train=4, instruction_lag=lag, seed=3)
        L.fit(env, 5, wrap_instructor=wrap)
        return env, L.learner_, None
    peer = (peers.SorterPolicyShaping if who == "PS" else peers.SorterTamerRL)(instruction_lag=lag)
    core = peers.fit_peer(env, 5, peer, instructor=OptimalInstructor(env), n_train=4,
                          wrap_instructor=wrap, seed=3)  # fmt: skip
    return env, core, peer


@pytest.mark.parametrize("who", ["IF", "PS", "TAMER"])
def test_a_learner_that_knows_its_teacher_is_late_files_each_instruction_where_it_was_meant(who):
    # Oracle: the exact solver's option is a function of the state it was meant for.
    for lag in (0, 1):
        env, core, peer = _late_learner(who, lag)
        opt = OptimalInstructor(env)
        ds = core.instructions_
        n = len(ds)
        assert n > 40 and (ds.decisions[:n] >= 1).all()  # a late word never comes at k = 0
        right = [ds.options[i] == opt.option(ds.states[i]) for i in range(n)]
        if lag:
            assert all(right)
        else:
            assert np.mean(right) < 0.9  # where the learner then was: often wrong
        if peer is not None and lag:
            # The feedback sits at the meant states: its best option is the solver's.
            for i in range(n):
                fb = peer.feedback(ds.states[i])
                assert int(np.argmax(fb)) == opt.option(ds.states[i]), (i, fb)


def test_the_mlns_are_learned_from_the_agreeing_instructions_only():
    env = SorterEnv()
    wrap = lambda s: InconsistentInstructor(s, consistency=0.7, n_options=8, seed=5)  # noqa: E731
    L = SorterIFLearner(n_train=6, structure="templates", examples="agreement", seed=2)
    L.fit(env, 7, wrap_instructor=wrap)
    ds = L.learner_.instructions_
    n = len(ds)
    states = [ds.states[i] for i in range(n)]
    options = [int(ds.options[i]) for i in range(n)]
    keep, p = agreement_examples(states, options)
    assert L.mln_.n_instructions_ == len(keep) < n
    assert L.controller_.error_rate_ == p > 0
    want, _ = brute_force_keep(states, options)
    opt = OptimalInstructor(env)
    # The kept labels are right more often than the given ones.
    right_kept = np.mean([options[i] == opt.option(states[i]) for i in want])
    right_all = np.mean([options[i] == opt.option(states[i]) for i in range(n)])
    assert right_kept > right_all


def test_bad_options_are_refused():
    with pytest.raises(MLNValueError, match="'examples' parameter"):
        SorterIFLearner(examples="most")._validate()
    with pytest.raises(MLNValueError, match="'model_margin' parameter"):
        SorterIFLearner(model_margin="sets")._validate()
    with pytest.raises(MLNValueError, match="'instruction_lag' parameter"):
        SorterIFLearner(instruction_lag=-1)._validate()


def test_sorter_human_rows_give_every_learner_of_the_late_teacher_the_lag():
    from mlnlite.instruct.sorter.experiments import IFExperiment, get_experiment

    for name, setting in (("sorter-human", "exp1"), ("sorter-human-exp2", "exp2")):
        exp = get_experiment(name)
        assert exp.setting == setting
        rows = {s.label: s for s in exp.learners}
        for tag in ("clean", "silent", "C=0.9", "C=0.8", "late"):
            new, old = rows[f"IF {tag}"], rows[f"IF (thesis) {tag}"]
            assert (new.examples, new.model_margin) == ("agreement", "distinct")
            assert (old.examples, old.model_margin, old.instruction_lag) == ("all", "eq4.1", 0)
            assert old.model_check == "none"  # the thesis's Algorithm 2
            lag = int(tag == "late")
            assert new.instruction_lag == lag
            if name == "sorter-human":  # session 10's rows beside session 9's "IF checked"
                assert (new.model_check, new.exploration, new.silent_training) == (
                    "failures", "unendorsed", "models")
                checked = rows[f"IF checked {tag}"]
                assert (checked.model_check, checked.exploration) == ("failures", "always")
                assert checked.instruction_lag == lag and checked.examples == "agreement"
            else:  # sorter-human-exp2 keeps session 8's rows (as measured)
                assert new.model_check == "none" and f"IF checked {tag}" not in rows
            for peer in ("PolicyShaping", "TAMER+RL"):
                assert dict(rows[f"{peer} {tag}"].peer_kwargs).get("instruction_lag", 0) == lag
        assert IFExperiment.from_dict(exp.to_dict()) == exp


def test_the_printed_verdict_covers_every_if_row_of_every_teacher():
    from mlnlite.instruct.sorter.experiments import _human_verdicts, get_experiment

    exp = get_experiment("sorter-human")
    rng = np.random.default_rng(0)
    auc = {s.label: float(rng.uniform(11.0, 12.0)) for s in exp.learners}
    curves = {f"{k}/steps/mean": np.full(10, v) for k, v in auc.items()}
    lines = _human_verdicts(exp, curves)
    for tag in ("clean", "silent", "C=0.9", "C=0.8", "late"):
        ps, tamer = auc[f"PolicyShaping {tag}"], auc[f"TAMER+RL {tag}"]
        for name in ("IF", "IF checked", "IF (thesis)"):
            v = auc[f"{name} {tag}"]
            mine = [ln for ln in lines if ln.split()[:1] == [tag] and f" {name} " in ln
                    and f"{v:.3f};" in ln]  # fmt: skip
            assert len(mine) == 1, (tag, name, lines)
            assert mine[0].endswith(": met") == (v <= ps and v <= tamer)
