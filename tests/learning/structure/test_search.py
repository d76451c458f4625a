"""The search: planted structure recovered, monotone scores, hard clauses kept, stopping."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from planted import PERSONS, PLANTED, planted_data, sample_worlds

from mlnlite.errors import MLNError, MLNValueError
from mlnlite.io import parse_db, parse_mln
from mlnlite.learning.learner import GenerativeLearner
from mlnlite.learning.structure import StructureLearner
from mlnlite.learning.structure.clauses import canonical, from_foclause
from mlnlite.logic import model_clauses

PLANTED_TEXTS = {"!Smokes(x) v Cancer(x)", "!Friends(x, y) v !Smokes(x) v Smokes(y)"}


def keys(texts, mln):
    m = parse_mln("Smokes(person)\nCancer(person)\nFriends(person, person)\n"
                  + "".join(f"1 {t}\n" for t in texts))  # fmt: skip
    return {canonical(from_foclause(fc, m)) for fc in model_clauses(m)}


def non_unit(learner):
    return [(t, w) for t, w, h in zip(learner.clauses_, learner.weights_, learner.hard_,
                                      strict=True) if not h and " v " in t]  # fmt: skip


def world_features(mln_clauses):
    """Per world of the planted domain, the counts of each clause (brute force)."""
    atoms = [("Smokes", (p,)) for p in PERSONS] + [("Cancer", (p,)) for p in PERSONS]
    atoms += [("Friends", (a, b)) for a in PERSONS for b in PERSONS]
    worlds = list(itertools.product((False, True), repeat=len(atoms)))
    index = {a: i for i, a in enumerate(atoms)}
    W = np.array(worlds, dtype=bool)
    feats = []
    for clause in mln_clauses:
        nv = 1 + max((v for lit in clause for v in lit.variables()), default=-1)
        count = np.zeros(len(W))
        for binding in itertools.product(PERSONS, repeat=nv):
            sat = np.zeros(len(W), dtype=bool)
            for lit in clause:
                col = W[:, index[lit.pred, tuple(binding[a] for a in lit.args)]]
                sat |= col if lit.positive else ~col
            count += sat
        feats.append(count)
    return W, np.stack(feats, axis=1)


def interaction(text, w, mln):
    """A clause's atoms (up to renaming) and the coefficient of their product.

    A clause of literals ``l_i`` is ``1 - prod(1 - l_i)``, so the product of its
    atoms has coefficient ``-(-1)^(positive literals) w``; clauses over the same
    atoms with the same coefficient are equivalent up to lower-order terms (for
    two literals, up to unit clauses: ``-2 Smokes v Cancer`` is ``2 !Smokes v Cancer``
    with the unit weights shifted).
    """
    m = parse_mln("Smokes(person)\nCancer(person)\nFriends(person, person)\n" + f"1 {text}\n")
    c = from_foclause(model_clauses(m)[0], m)
    pos = sum(lit.positive for lit in c)
    atoms = canonical(tuple(type(lit)(lit.pred, True, lit.args) for lit in c))
    return atoms, -((-1) ** pos) * w


def test_planted_clauses_recovered():
    mln, dbs = planted_data(200, seed=1)
    learner = StructureLearner(multiple_databases=True).fit(mln, dbs)
    learned = dict(interaction(t, w, mln) for t, w in non_unit(learner))
    planted = dict(interaction(t, w, mln) for w, t, _, _ in PLANTED if t in PLANTED_TEXTS)
    assert set(learned) == set(planted)  # both found, no spurious clause at all
    for atoms, coef in planted.items():
        assert abs(learned[atoms] - coef) < 0.4 * abs(coef) + 0.2, (atoms, learned[atoms], coef)


def test_planted_distribution_recovered():
    """Up to equivalence: the learned model's distribution is close to the planted one."""
    mln, dbs = planted_data(400, seed=3)
    learner = StructureLearner(multiple_databases=True).fit(mln, dbs)
    clauses = [mc.clause for mc in learner.model_clauses_]
    W, F = world_features(clauses)
    logp = F @ learner.weights_[: len(clauses)]
    logp -= np.logaddexp.reduce(logp)
    # Planted distribution, from the planted model's own brute-force weights.
    from planted import log_weight

    keys_ = [("S", p) for p in PERSONS] + [("C", p) for p in PERSONS]
    keys_ += [("F", a, b) for a in PERSONS for b in PERSONS]
    lw = np.array([log_weight(dict(zip(keys_, row, strict=True))) for row in W])
    lq = lw - np.logaddexp.reduce(lw)
    kl = float(np.sum(np.exp(lq) * (lq - logp)))
    # Against the best independent (units-only) model: KL of the planted to it.
    units = StructureLearner(multiple_databases=True, max_rounds=0).fit(mln, dbs)
    Wu, Fu = world_features([mc.clause for mc in units.model_clauses_])
    lu = Fu @ units.weights_[: Fu.shape[1]]
    lu -= np.logaddexp.reduce(lu)
    kl_units = float(np.sum(np.exp(lq) * (lq - lu)))
    assert kl < 0.25 * kl_units, (kl, kl_units)
    # Every clause with a large weight involves the planted atoms' predicates only
    # through patterns the planted model has (no spurious predicate combination).
    for text, w in non_unit(learner):
        if abs(w) > 0.5:
            assert "Friends" in text or ("Smokes" in text and "Cancer" in text), text


@settings(max_examples=4, deadline=None)
@given(st.integers(0, 1000))
def test_score_never_decreases_over_accepted_steps(seed):
    mln, dbs = planted_data(40, seed=seed)
    learner = StructureLearner(multiple_databases=True, max_rounds=3, max_literals=3).fit(mln, dbs)
    curve = learner.score_curve_
    assert np.all(np.diff(curve) >= -1e-12), curve
    assert len(curve) == len(learner.accepted_) + 1
    assert all(a["gain"] > 0 for a in learner.accepted_)


def test_refinement_keeps_hard_clauses():
    text = ("Smokes(person)\nCancer(person)\nFriends(person, person)\n"
            "Smokes(x) => Cancer(x).\n1 Friends(x, y) => Friends(y, x)\n")  # fmt: skip
    mln = parse_mln(text)
    worlds = [
        w for w in sample_worlds(400, 5) if all((not w["S", p]) or w["C", p] for p in PERSONS)
    ]
    from planted import world_text

    dbs = [parse_db(world_text(w), mln) for w in worlds[:60]]
    learner = StructureLearner(multiple_databases=True, max_rounds=2).fit(mln, dbs)
    hard = [t for t, h in zip(learner.clauses_, learner.hard_, strict=True) if h]
    assert hard == ["!Smokes(a1) v Cancer(a1)"]
    assert "!Smokes(a1) v Cancer(a1)." in learner.to_mln()
    relearned = parse_mln(learner.to_mln())
    assert any(wf.hard for wf in relearned.formulas)


def test_training_data_violating_a_hard_clause_is_an_error():
    mln = parse_mln("Smokes(person)\nCancer(person)\nSmokes(x) => Cancer(x).\n")
    db = parse_db("Smokes(A)\n", mln)
    with pytest.raises(MLNError, match="violate the hard clause"):
        StructureLearner().fit(mln, [db])


def test_weights_equal_generative_learners_on_the_learned_clauses():
    """The tight refit is the pseudo-likelihood optimum learnwts -g finds (one database)."""
    mln, dbs = planted_data(30, seed=4)
    learner = StructureLearner(max_rounds=2, multiple_databases=False, tight_conv_thresh=1e-12).fit(
        mln, dbs
    )
    gen = GenerativeLearner(add_unit_clauses=False, conv_thresh=1e-12).fit(learner.mln_, dbs)
    ours = dict(zip(learner.clauses_, learner.weights_, strict=True))
    for text, w in zip(gen.clauses_, gen.weights_, strict=True):
        assert abs(ours[text] - w) < 1e-3 * max(1.0, abs(w)), (text, ours[text], w)


def test_time_limit_and_interrupt_keep_the_best_model():
    mln, dbs = planted_data(60, seed=1)
    quick = StructureLearner(multiple_databases=True, time_limit=0.05).fit(mln, dbs)
    assert quick.stopped_.startswith("time limit reached")
    assert len(quick.clauses_) >= 3  # the unit clauses at least

    class Interrupting(StructureLearner):
        def _progress(self, info):
            if "accepted" in info:
                raise KeyboardInterrupt

    lr = Interrupting(multiple_databases=True, verbose=True).fit(mln, dbs)
    assert lr.stopped_.startswith("interrupted")
    assert len(lr.added_) == 1 and lr.added_[0] in lr.clauses_


def test_estimator_contract():
    lr = StructureLearner(beam_size=3, penalty=0.1)
    params = lr.get_params()
    assert params["beam_size"] == 3 and params["penalty"] == 0.1
    again = type(lr)(**params)
    assert again.get_params() == params
    assert lr.set_params(max_vars=3) is lr and lr.max_vars == 3
    with pytest.raises(MLNValueError, match="no parameter"):
        lr.set_params(bogus=1)
    with pytest.raises(MLNValueError, match="beam_size"):
        StructureLearner(beam_size=0).fit(*planted_data(2, 0))
    with pytest.raises(MLNValueError, match="not fitted"):
        StructureLearner().to_mln()


def test_sklearn_clone():
    base = pytest.importorskip("sklearn.base", reason="scikit-learn is not installed")
    lr = StructureLearner(beam_size=3, query_predicates=["Smokes"])
    cloned = base.clone(lr)
    assert cloned.get_params() == lr.get_params() and cloned is not lr


def test_unknown_atoms_are_refused_and_a_block_is_kept_in_the_output():
    mln = parse_mln("Smokes(person)\nCancer(person)\n")
    with pytest.raises(MLNError, match="unknown"):
        StructureLearner().fit(mln, [parse_db("Smokes(A)\n?Cancer(A)\n", mln)])
    mb = parse_mln("Color(thing, col!)\n")
    learned = StructureLearner().fit(mb, [parse_db("Color(A, Red)\nColor(B, Blue)\n", mb)])
    assert "Color(thing, col!)" in learned.to_mln()  # tests/learning/structure/test_blocks.py


def test_same_seed_same_model_even_when_sampling():
    mln, dbs = planted_data(20, seed=6)
    kw = dict(multiple_databases=True, max_rounds=1, max_literals=3, max_expansion_rows=1,
              epsilon=0.9, delta=0.5)  # fmt: skip
    a = StructureLearner(seed=3, **kw).fit(mln, dbs)
    b = StructureLearner(seed=3, **kw).fit(mln, dbs)
    assert a.sampled_clauses_  # the tiny budget made it sample
    assert a.clauses_ == b.clauses_
    np.testing.assert_array_equal(a.weights_, b.weights_)


# A rule whose condition needs two literals about a new variable (the Sorter's
# colour match): go to the entities of the carried object's colour. Alone,
# Goto(a1) v !colorequal(a1, a2) says nothing (every entity matches some entity).
PLATEAU_DECL = "Goto(ent)\nCarrying(ent)\ncolorequal(ent, ent)\nRound(ent)\n"


def plateau_data(n: int, seed: int, n_ent: int = 4, noise: float = 0.1):
    """States: three colours, one carried entity in 60% of them, Round a distractor."""
    rng = np.random.default_rng(seed)
    mln = parse_mln(PLATEAU_DECL)
    dbs = []
    for i in range(n):
        ents = [f"E{k}" for k in range(n_ent)]
        col = rng.integers(0, 3, n_ent)
        c = int(rng.integers(n_ent)) if rng.random() < 0.6 else -1
        lines = [f"Carrying({ents[c]})"] if c >= 0 else []
        for a in range(n_ent):
            if rng.random() < 0.5:
                lines.append(f"Round({ents[a]})")
            for b in range(n_ent):
                sign = "" if col[a] == col[b] else "!"
                lines.append(f"{sign}colorequal({ents[a]}, {ents[b]})")
            goto = (c >= 0 and col[a] == col[c]) != (rng.random() < noise)
            lines.append(("" if goto else "!") + f"Goto({ents[a]})")
        dbs.append(parse_db("\n".join(lines), mln, filename=f"<state {i}>"))
    return mln, dbs


def colour_match_found(learner) -> bool:
    m = parse_mln(PLATEAU_DECL + "1 Goto(x) v !colorequal(x, y) v !Carrying(y)\n"
                  "1 !Goto(x) v !colorequal(x, y) v !Carrying(y)\n")  # fmt: skip
    plus, minus = (canonical(from_foclause(fc, m)) for fc in model_clauses(m))
    mln = parse_mln(PLATEAU_DECL + "".join(f"1 {t}\n" for t in learner.clauses_))
    for fc, w in zip(model_clauses(mln), learner.weights_, strict=True):
        key = canonical(from_foclause(fc, mln))
        if (key == plus and w > 1) or (key == minus and w < -1):
            return True
    return False


@pytest.mark.parametrize("seed", [0, 2])
def test_default_search_crosses_the_plateau_of_a_two_literal_condition(seed):
    mln, dbs = plateau_data(30, seed)
    sl = StructureLearner(query_predicates=["Goto"], multiple_databases=True).fit(mln, dbs)
    assert colour_match_found(sl), sl.clauses_
    assert any(a["operator"] == "add2" for a in sl.accepted_)


def test_without_lookahead_the_default_beam_misses_it():
    # The same data and defaults, only the linked-pair candidates off: the beam
    # follows other clauses and ends on a four-literal variant (the test can fail).
    mln, dbs = plateau_data(30, 0)
    sl = StructureLearner(query_predicates=["Goto"], multiple_databases=True,
                          lookahead=False).fit(mln, dbs)  # fmt: skip
    assert not colour_match_found(sl), sl.clauses_


def test_candidates_above_the_row_cap_are_counted_not_scored():
    mln, dbs = planted_data(20, 0)
    common = dict(query_predicates=["Cancer"], max_rounds=1, multiple_databases=True)
    free = StructureLearner(**common).fit(mln, dbs)
    capped = StructureLearner(max_candidate_rows=2, **common).fit(mln, dbs)
    assert free.n_too_large_ == 0 and capped.n_too_large_ > 0
    # Summed-out literals never grow a table, so some candidates fit even this cap.
    assert 0 < capped.n_candidates_ < free.n_candidates_


def test_time_limit_inside_a_round_keeps_its_best_candidate(monkeypatch):
    """Anytime: the interrupted beam search's best re-scored candidate joins the model."""
    import time
    import types

    from mlnlite.learning.structure import search

    mln, dbs = planted_data(60, seed=1)
    late = {"now": False}
    clock = types.SimpleNamespace(perf_counter=lambda: time.perf_counter() + 1e9 * late["now"])
    monkeypatch.setattr(search, "time", clock)

    class OutOfTimeAfterStep1(StructureLearner):
        def _record(self, info):
            super()._record(info)
            late["now"] = True  # the time limit passes right after the first beam step

    lr = OutOfTimeAfterStep1(multiple_databases=True, time_limit=1e6).fit(mln, dbs)
    first = lr.search_log_[0]
    assert len(lr.search_log_) == 1 and first["best_gain"] > 0
    assert lr.stopped_.startswith("time limit reached (the interrupted round")
    assert lr.added_ == [first["best"]] and first["best"] in lr.clauses_
    assert lr.accepted_[0]["at_time_limit"]
    assert np.all(np.diff(lr.score_curve_) > 0)


@pytest.mark.parametrize(
    "case",
    [
        ("planted", 0, {}),
        ("planted", 5, {"max_literals": 3, "beam_size": 2, "num_reeval": 2}),
        ("planted", 6, {"max_literals": 3, "max_expansion_rows": 1, "epsilon": 0.9,
                        "delta": 0.5}),  # sampled expansions: the draws stay the same
        ("plateau", 1, {"query_predicates": ["Goto"]}),
        ("blocks", 3, {"query_predicates": ["Class"]}),  # '!' terms: the block bound
    ],
)  # fmt: skip
def test_pruning_by_the_gain_bound_changes_nothing(case, monkeypatch):
    # Session 10: a candidate whose gain bound cannot beat the least kept candidate is
    # not searched for its weight. The model must be the one the unpruned search finds,
    # to the bit, with the same number of candidates tried.
    from mlnlite.learning.structure.scoring import Scorer

    kind, seed, kw = case
    if kind == "blocks":
        from test_blocks import block_data

        mln, dbs = block_data(seed, n_db=3)
    else:
        mln, dbs = planted_data(20, seed) if kind == "planted" else plateau_data(40, seed)
    kw = {"multiple_databases": True, "max_rounds": 2, "seed": 1, **kw}
    bound = Scorer.one_weight_bound
    n_pruned = [0]

    def counting(self, z, rows, values):
        b = bound(self, z, rows, values)
        n_pruned[0] += 1  # asked: the heap was full
        return b

    monkeypatch.setattr(Scorer, "one_weight_bound", counting)
    pruned = StructureLearner(**kw).fit(mln, dbs)
    monkeypatch.setattr(Scorer, "one_weight_bound", lambda self, z, r, v: np.inf)
    full = StructureLearner(**kw).fit(mln, dbs)
    assert n_pruned[0] > 0 and pruned.n_bounded_ > 0 and full.n_bounded_ == 0
    assert pruned.clauses_ == full.clauses_
    np.testing.assert_array_equal(pruned.weights_, full.weights_)
    assert pruned.n_candidates_ == full.n_candidates_
