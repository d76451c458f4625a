"""The Sorter models' query with the states' evidence kept per process answers as without it."""

import numpy as np
import pytest

from domains.sorter import SorterEnv, reachable_states
from mlnlite.instruct.sorter import SorterIFLearner
from mlnlite.instruct.sorter import mln_models as mm
from mlnlite.instruct.sorter.gestures import gesture_for_option


def _fitted() -> mm.SorterMLN:
    run = SorterIFLearner(seed=3, models=(), structure="templates").fit(
        SorterEnv(random_start=True), 2
    )
    ds = run.learner_.instructions_
    states = [ds.states[i].copy() for i in range(len(ds))]
    opts = [int(ds.options[i]) for i in range(len(ds))]
    ents = [gesture_for_option(s, a) for s, a in zip(states, opts, strict=True)]
    return mm.SorterMLN(structure="templates").fit(states, opts, ents)


def test_cached_evidence_gives_the_same_answers_bit_for_bit():
    mln = _fitted()
    states = reachable_states((0, 1, 2, 0, 1, 2))[:40] + reachable_states((0, 0, 1, 0, 1, 2))[:40]
    mm._EVIDENCE.clear()
    cold = mln.query(states)
    assert len(mm._EVIDENCE) == 1
    warm = mln.query(states)  # the database and domains from the cache
    for a, b in zip(cold, warm, strict=True):
        np.testing.assert_array_equal(a, b)
    # Independent of the cache: each state queried alone (its own database and domains).
    for k in (0, 17, 39, 40, 79):
        pi, att = mln.query([states[k]])
        np.testing.assert_allclose(pi[0], cold[0][k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(att[0], cold[1][k], rtol=0, atol=1e-12)


def test_a_second_model_on_the_cached_evidence_answers_as_on_fresh_evidence():
    states = reachable_states((0, 1, 1, 0, 1, 2))[:30]
    first = _fitted()
    first.query(states)  # fills the cache
    other = mm.SorterMLN(structure="templates", prior_stddev=3.0)
    other.fit(states[:4], [0, 2, 5, 1], [0, 0, 3, 0])
    warm = other.query(states)
    mm._EVIDENCE.clear()
    cold = other.query(states)
    for a, b in zip(warm, cold, strict=True):
        np.testing.assert_array_equal(a, b)


def test_remembered_state_atoms_equal_sorter_atoms():
    # Session 12: a state's atoms are kept per process (every fit reads its states seven
    # times); they must be sorter_atoms' list, for any dtype the states come in.
    from domains.sorter import sorter_atoms

    mm._STATE_ATOMS.clear()
    states = reachable_states((0, 1, 2, 0, 1, 2))[:25] + reachable_states((0, 0, 1, 1, 0, 2))[:25]
    for s in states + [s.astype(np.float64) for s in states[:5]]:
        want = sorter_atoms(s)
        assert list(mm.state_atoms(s)) == want
        assert list(mm.state_atoms(s.copy())) == want  # remembered: the same list again
    a, b = states[0], states[1]
    assert mm.state_atoms(a) != mm.state_atoms(b)  # the key is the state, not the shape


def test_structure_search_databases_equal_their_atoms_set_one_by_one(monkeypatch):
    # Session 13: learn_templates copies each state's evidence tables (kept per process)
    # and sets the labels; the oracle sets structure_databases' atoms one by one. The
    # tables must be equal in content and order (the search's index keys them by order).
    from mlnlite.io import Database
    from mlnlite.learning.structure import StructureLearner

    rng = np.random.default_rng(5)
    pool = reachable_states((0, 1, 2, 0, 1, 2)) + reachable_states((0, 0, 1, 1, 0, 2))
    states = [pool[i] for i in rng.choice(len(pool), 12, replace=False)]
    states += states[:2]  # a state instructed twice
    options = [int(o) for o in rng.integers(0, 8, len(states))]
    entities = [gesture_for_option(s, o) for s, o in zip(states, options, strict=True)]
    seen: list = []

    class CapturedError(Exception):
        """The databases are all this test reads: the search does not run."""

    def record(self, mln, dbs):
        seen.append(dbs)
        raise CapturedError

    monkeypatch.setattr(StructureLearner, "fit", record)
    for kind in mm._QUERY:
        if kind == "Drop":  # the tables made afresh for one model, remembered for others
            mm._STATE_TABLES.clear()
        with pytest.raises(CapturedError):
            mm.learn_templates(kind, states, options, entities)
        want = []
        for atoms in mm.structure_databases(kind, states, options, entities):
            db = Database()
            for p, a, v in atoms:
                db.set(p, a, 1.0 if v else 0.0)
            want.append(db.atoms)
        got = [db.atoms for db in seen[-1]]
        assert [list(t) for t in got] == [list(t) for t in want]  # predicates in order
        for g, w in zip(got, want, strict=True):
            for p in w:
                assert list(g[p].items()) == list(w[p].items())  # atoms and values in order
