"""The Sorter's instruction MLNs with their clauses found by structure learning (thesis 4.2.2)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from domains.solvers.sorter import sorter_optimum
from domains.sorter import SorterEnv
from mlnlite.errors import MLNValueError
from mlnlite.instruct.sorter.experiments import (
    IFExperiment,
    clause_table,
    get_experiment,
    run_experiment,
)
from mlnlite.instruct.sorter.mln_models import (
    PI_MODELS,
    SorterMLN,
    learn_templates,
    structure_model_text,
)


def optimal_instructions(episodes: int, random_start: bool = False):
    """States, options and pointed entities of the exact solver's plans (thesis 4.3's training)."""
    env = SorterEnv(random_start=random_start)
    states, options, entities = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=ep)
        for a in sorter_optimum(env, obs).plan:
            states.append(obs.copy())
            options.append(int(a))
            entities.append(int(a) - 2 if a >= 2 else int(obs[0]))
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
    return states, options, entities


@pytest.fixture(scope="module")
def learned():
    return SorterMLN(structure="learned").fit(*optimal_instructions(6))


def _literals(clause: str) -> set[str]:
    return {lit.strip() for lit in clause.split(" v ")}


def test_structure_model_text_has_no_state_argument_and_keeps_the_block():
    text = structure_model_text("Attend")
    assert "st" not in re.findall(r"\w+", text)
    assert "Attend(ent!)" in text
    assert "isCarrying => !Pickup." in structure_model_text("Pickup")
    with pytest.raises(MLNValueError, match="Unknown Sorter MLN"):
        structure_model_text("Goto")


def test_learned_models_reproduce_the_optimal_instructions(learned):
    # Oracle: the exact solver. At every instructed state the instructed option has
    # the pi-policy's largest probability (ties allowed: O2 and O3 are equally far
    # for a model that sees no distances).
    states, options, _ = optimal_instructions(6)
    pi, attend = learned.query(states)
    for s, o, p in zip(states, options, pi, strict=True):
        assert p[o] >= p.max() - 1e-9, (s, o, np.round(p, 3))
    assert np.allclose(pi.sum(axis=1), 1.0) and np.allclose(attend.sum(axis=1), 1.0)


def test_learned_goto_basket_model_holds_the_colour_match_condition(learned):
    # Thesis table 4.2: go to the basket whose colour matches the carried object.
    soft = [c for c in learned.learned_clauses() if c.model == "Goto(basket)" and not c.hard]
    assert any(
        {"Goto(a1)", "!colorequal(a1, a2)", "!Carrying(a2)"} <= _literals(c.clause) and c.weight > 0
        for c in soft
    ), [(c.clause, c.weight) for c in soft]


def test_learned_goto_object_model_says_at_an_object_go_nowhere(learned):
    # The state condition "the robot is at an object" shares no variable with Goto(a1);
    # the search finds it through unlinked pairs (session 7). Oracle: the exact solver's
    # instructions: at every pick-up state the pi-policy is sure of Pickup (without the
    # clause it was 0.6-0.75 there, and the Q-learner chose instead).
    soft = [c for c in learned.learned_clauses() if c.model == "Goto(object)" and not c.hard]
    assert any(
        _literals(c.clause) == {"Goto(a1)", "!Botat(a2)", "!isObject(a2)"} and c.weight < 0
        for c in soft
    ), [(c.clause, c.weight) for c in soft]
    states, options, _ = optimal_instructions(6)
    pi, _ = learned.query(states)
    picks = pi[np.asarray(options) == 0, 0]
    assert len(picks) and picks.min() > 0.95, np.round(picks, 3)


def test_a_zero_arity_model_learns_a_rule_about_an_entity():
    # Pickup has no variables; the search must still reach "at an object: pick it up".
    found = learn_templates("Pickup", *optimal_instructions(6))
    assert any(re.search(r"\(a\d\)", c) for c in found), found


def test_learned_drop_model_holds_the_colour_check(learned):
    # Drop(x) is read from the gesture: the basket pointed at while carrying is where
    # the object goes. The model must tie a drop to the carried object's colour,
    # a rule the zero-arity Drop could not learn from optimal instructions.
    soft = [c for c in learned.learned_clauses() if c.model == "Drop" and not c.hard]
    assert any("colorequal" in c.clause and "Carrying" in c.clause for c in soft), soft
    # Oracle: the domain. Carrying O1 at a basket of O1's colour, a drop is more
    # probable than at a basket of another colour.
    env = SorterEnv(random_start=False)
    cols = env.start_colors  # (0, 1, 2, 1, 2, 0): O1 matches B3, not B1 or B2
    right = np.array([5, 1, 0, 0, 0, *cols])
    wrong = np.array([3, 1, 0, 0, 0, *cols])
    pi, _ = learned.query([right, wrong])
    assert pi[0, 1] > 0.5 > pi[1, 1], np.round(pi[:, 1], 3)


def test_learned_is_the_default_and_bad_structure_is_refused():
    data = optimal_instructions(1)
    a = SorterMLN().fit(*data)
    b = SorterMLN(structure="learned").fit(*data)
    assert a.fingerprint_ == b.fingerprint_
    assert a.learned_clauses() == b.learned_clauses()
    with pytest.raises(MLNValueError, match="structure"):
        SorterMLN(structure="alchemy")
    from mlnlite.instruct.sorter.learner import SorterIFLearner

    with pytest.raises(MLNValueError, match="structure"):
        SorterIFLearner(structure="alchemy").fit(SorterEnv(), 2)


def test_learnstruct_experiment_short_and_its_clause_report(tmp_path):
    exp = get_experiment("sorter-if-learnstruct").with_overrides(n_runs=2, n_episodes=40)
    # Template learners are saved without a structure field (their fingerprints from before
    # the option); learned ones, the default, with it.
    assert all(s["structure"] == "learned"
               for s in get_experiment("sorter-main").to_dict()["learners"])  # fmt: skip
    tmpl = get_experiment("sorter-main").with_models("templates")
    assert all("structure" not in s for s in tmpl.to_dict()["learners"])
    assert IFExperiment.from_dict(tmpl.to_dict()) == tmpl
    again = IFExperiment.from_dict(json.loads(json.dumps(exp.to_dict())))
    assert again == exp and again.fingerprint() == exp.fingerprint()
    out = run_experiment(exp, tmp_path / "ls", workers=1, progress=False)
    c = np.load(out / "curves.npz")
    last = c["IF, learned structure/steps/mean"][-10:].mean()
    assert last < 13.0, last  # optimum 11; SMDP-Q needs hundreds of episodes here
    rows = (out / "clauses-L1.tsv").read_text().splitlines()
    assert rows[0].split("\t") == ["model", "clause", "runs_found", "mean_weight", "std_weight",
                                   "hard"]  # fmt: skip
    assert {r.split("\t")[0] for r in rows[1:]} >= set(PI_MODELS)
    text = clause_table(out)
    assert "'IF, learned structure'" in text and "2/2" in text


def test_known_limitation_one_episode_without_a_shared_colour_leaves_the_drop_rule_undecided():
    """Pinned known limitation (bench/RESULTS.md, session 6), not a goal.

    Random-start episode 0 has no two objects of one colour: "drop where the
    basket matches the carried object" and "no drop where it matches an object
    not carried" fit its instructions equally, and the search takes the second,
    which forbids the right drop once two objects share a colour. Episode 2 has
    a shared colour and decides it. (The robot therefore takes the templates
    from instructions without a shared colour: robot.loop.learned_drop_warning.)
    """
    shared = (0, 0, 1, 0, 1, 2)  # O1, O2 red; B1 red
    right = np.array([3, 1, 0, 0, 0, *shared])  # carrying O1 at B1
    wrong = np.array([4, 1, 0, 0, 0, *shared])  # carrying O1 at B2
    p_drop = {}
    for ep in (0, 2):
        # Only episode ep: drop the instructions of the episodes before it.
        n0 = len(optimal_instructions(ep, random_start=True)[0]) if ep else 0
        data = [x[n0:] for x in optimal_instructions(ep + 1, random_start=True)]
        objects = {tuple(s[5:8]) for s in data[0]}
        assert all((len(set(o)) < 3) == (ep == 2) for o in objects), objects
        pi, _ = SorterMLN(structure="learned").fit(*data).query([right, wrong])
        p_drop[ep] = pi[:, 1]
    assert p_drop[2][0] > 0.5 > p_drop[2][1]
    assert p_drop[0][0] < 0.5 and p_drop[0][1] < 0.5  # no basket is a drop: the limitation
