"""Join plans that share candidate atoms and fan-outs plan and ground as plans built alone.

The plans of one grounding keep what they ask of the evidence (a literal's
candidate atoms, their most repeated binding) in ``EvidenceTables.plan_cache``;
``_most_repeated_row`` counts rows without ``np.unique(axis=0)``. Both must give
exactly what the plain computation gives.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.grounding.evidence import build_evidence
from mlnlite.grounding.grounder import query_specs
from mlnlite.grounding.joins import ClausePlan, _most_repeated_row
from mlnlite.io import parse_db, parse_mln
from mlnlite.logic.cnf import model_clauses
from mlnlite.logic.model import Domains
from tests.grounding.test_grounder_oracle import models


@given(
    st.integers(1, 4).flatmap(
        lambda k: st.lists(
            st.lists(st.integers(0, 30), min_size=k, max_size=k), min_size=1, max_size=60
        )  # fmt: skip
    ),
    st.sampled_from([30, 31, 5000, 2**40]),
)
def test_most_repeated_row_counts_as_unique_does(rows, n_constants):
    a = np.array(rows, dtype=np.int32)
    _, counts = np.unique(a, axis=0, return_counts=True)
    assert _most_repeated_row(a, n_constants) == int(counts.max())


def _evidence(mln, db, query, cw, ow, ou):
    domains = Domains.build(mln, [db])
    ev = build_evidence(mln, db, query_specs(mln, query), cw, ow, domains=domains,
                        open_unmentioned=ou)  # fmt: skip
    return ev, model_clauses(mln, domains)


@settings(max_examples=60, deadline=None)
@given(models())
def test_shared_plans_equal_plans_built_alone(case):
    mln_text, db_text, query, cw, ow, ou = case
    mln = parse_mln("t = {A, B, C}\nP(t)\nQ(t)\nR(t, t)\nS(t, t)\n" + mln_text)
    db = parse_db(db_text, mln)
    ev, clauses = _evidence(mln, db, query, cw, ow, ou)
    shared = [ClausePlan(c, ev) for c in clauses + clauses]  # the second round hits the cache
    for i in range(len(clauses)):
        alone_ev, alone_clauses = _evidence(mln, db, query, cw, ow, ou)
        alone = ClausePlan(alone_clauses[i], alone_ev)
        for p in (shared[i], shared[i + len(clauses)]):
            assert [k for k, _ in p.steps] == [k for k, _ in alone.steps]
            assert p.estimate == alone.estimate
            a, b = p.run(), alone.run()
            np.testing.assert_array_equal(a.keys, b.keys)
            assert a.violated == b.violated
        assert len(alone_ev.plan_cache) <= len(ev.plan_cache)
