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


@given(st.lists(st.integers(1, 4), max_size=8), st.integers(0, 2**32 - 1))
def test_remaining_blocks_equal_the_block_by_block_loop(sizes, seed):
    from mlnlite.grounding.propagate import remaining_blocks

    rng = np.random.default_rng(seed)
    n_atoms = sum(sizes) + 2
    atoms = rng.permutation(n_atoms)[: sum(sizes)].astype(np.int32)
    ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    value = rng.choice([-1, -1, 0, 1], size=n_atoms).astype(np.int8)
    new_id = np.cumsum(value < 0) - 1
    # The loop propagation ran before.
    blocks = []
    for b in range(len(sizes)):
        members = atoms[ptr[b] : ptr[b + 1]]
        if (value[members] == 1).any():
            continue
        rest = members[value[members] < 0]
        if len(rest):
            blocks.append(new_id[rest])
    want_ptr = np.concatenate([[0], np.cumsum([len(b) for b in blocks])]).astype(np.int64)
    want = np.concatenate(blocks) if blocks else np.zeros(0, np.int64)
    got_ptr, got = remaining_blocks(ptr, atoms, value, new_id)
    np.testing.assert_array_equal(got_ptr, want_ptr)
    np.testing.assert_array_equal(got, want)
    assert got.dtype == want.dtype == np.int64
