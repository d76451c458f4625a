"""The Sorter models' weight fits and compiled tables against their plain construction.

``SorterMLN._fit_weights`` builds the states' evidence once, lists only its true
atoms (but isCarrying's and Carrying's whole) and copies it per model; the
oracle here is the construction it replaced: one database per model, built
state by state with every atom, true and false, then the labels. The weights
must be the same floats. ``SorterMLN.compile`` keeps its answers as blocks and
takes the states from a per-process cache; its rows must be the ones one query
of the states gives, bit for bit. Random instructed states (hypothesis).
"""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from domains.sorter import reachable_states, relational_key
from mlnlite.instruct.sorter import mln_models as mm
from mlnlite.instruct.sorter.gestures import gesture_for_option
from mlnlite.io import Database, parse_mln
from mlnlite.learning.learner import ConvergenceWarning, GenerativeLearner

PATTERNS = [(0, 1, 2, 0, 1, 2), (0, 0, 1, 0, 1, 2), (0, 1, 1, 1, 0, 0), (0, 0, 0, 0, 1, 1)]


@st.composite
def instructions(draw):
    n = draw(st.integers(1, 12))
    states, opts, ents = [], [], []
    for _ in range(n):
        pool = reachable_states(draw(st.sampled_from(PATTERNS)))
        s = pool[draw(st.integers(0, len(pool) - 1))]
        a = draw(st.integers(0, 7))
        states.append(s)
        opts.append(a)
        ents.append(gesture_for_option(s, a))
    return states, opts, ents


def _plain_weights(model: mm.SorterMLN, states, opts, ents) -> dict[str, np.ndarray]:
    out = {}
    for kind, m in model._models.items():
        db = Database(source="<instructions>")
        for k, (s, o, e) in enumerate(zip(states, opts, ents, strict=True)):
            name = f"S{k}"
            for p, a, v in mm.state_database_lines(np.asarray(s), name):
                db.set(p, a, 1.0 if v else 0.0)
            carrying = bool(np.asarray(s)[1] > 0)
            for p, a, v in mm._labels(kind, int(o), int(e), carrying, model.structure):
                db.set(p, (name, *a), 1.0 if v else 0.0)
        learner = GenerativeLearner(
            query_predicates=[model._query[kind][0]],
            add_unit_clauses=False,
            equal_predicate_weight=False,
            prior_stddev=model.prior_stddev,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            learner.fit(parse_mln(m.text), [db])
        out[kind] = np.asarray(learner.weights_, dtype=np.float64)
    return out


@settings(max_examples=12, deadline=None)
@given(instructions())
def test_weight_fits_equal_one_full_database_per_model(case):
    states, opts, ents = case
    model = mm.SorterMLN(structure="templates").fit(states, opts, ents)
    want = _plain_weights(model, states, opts, ents)
    for kind, m in model._models.items():
        assert m.weights.tobytes() == want[kind].tobytes(), kind


@settings(max_examples=5, deadline=None)
@given(instructions(), st.lists(st.sampled_from(PATTERNS), min_size=1, max_size=3))
def test_compiled_rows_equal_one_query_of_the_states(case, patterns):
    model = mm.SorterMLN(structure="templates").fit(*case)
    model.compile(patterns[:1])
    model.compile(patterns)  # a second block of rows, patterns seen before skipped
    index, pi, att = model.tables()
    seen: dict[int, np.ndarray] = {}
    for p in patterns:
        for s in reachable_states(p):
            seen.setdefault(int(relational_key(s)), s)
    assert set(index) == set(seen)
    keys = list(seen)
    want_pi, want_att = model.query([seen[k] for k in keys])
    rows = [index[k] for k in keys]
    assert pi[rows].tobytes() == want_pi.tobytes()
    assert att[rows].tobytes() == want_att.tobytes()
    for k in keys[:5]:
        assert model.predict_proba(seen[k]).tobytes() == pi[index[k]].tobytes()
