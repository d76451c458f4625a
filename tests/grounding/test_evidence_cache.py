"""Grounding with an evidence cache builds the network grounding without one builds.

The oracle is the grounder without a cache (itself checked against a naive
reference in ``test_grounder_oracle``): random small models and databases
(hypothesis), grounded for inference and for training, every array of the
network equal, the second grounding taking every table from the cache; and
other models (predicates declared in another order) grounded on the same
evidence with the same cache, whose join plans share what they derive from it.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings

from mlnlite.errors import UnsatisfiableError
from mlnlite.grounding import EvidenceCache, ground
from mlnlite.io import parse_db, parse_mln
from mlnlite.logic.model import Domains

# The random models and databases of the grounder's oracle test (a sibling module).
_spec = importlib.util.spec_from_file_location(
    "_grounder_oracle", Path(__file__).with_name("test_grounder_oracle.py")
)
_oracle = importlib.util.module_from_spec(_spec)  # type: ignore[arg-type]
_spec.loader.exec_module(_oracle)  # type: ignore[union-attr]
DECLS, models = _oracle.DECLS, _oracle.models


def _same_network(a, b) -> None:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "stats":
            continue
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), f.name
        elif f.name == "fixed_query" and x is not None:
            for g in dataclasses.fields(x):
                assert np.array_equal(getattr(x, g.name), getattr(y, g.name)), g.name
        else:
            assert x == y, f.name


@settings(max_examples=80, deadline=None)
@given(models())
def test_cached_grounding_equals_uncached(case):
    rules, evidence, query, cw, ow, open_unmentioned = case
    mln = parse_mln(DECLS + rules + "\n")
    db = parse_db(evidence, mln)
    cache = EvidenceCache()
    for training in (False, True):
        kw = {"open_unmentioned": open_unmentioned, "training": training}
        try:
            want = ground(mln, db, query, cw, ow, **kw)
        except UnsatisfiableError:
            with pytest.raises(UnsatisfiableError):
                ground(mln, db, query, cw, ow, evidence_cache=cache, **kw)
            return
        built = cache.built
        first = ground(mln, db, query, cw, ow, evidence_cache=cache, **kw)
        hits = cache.hits
        again = ground(mln, db, query, cw, ow, evidence_cache=cache, **kw)
        _same_network(first, want)
        _same_network(again, want)
        loaded = sum(1 for atoms in db.atoms.values() if atoms)
        assert cache.hits - hits == loaded  # the second grounding loaded nothing
        assert cache.built - built <= loaded


@settings(max_examples=60, deadline=None)
@given(models(), models())
def test_one_cache_serves_other_models_of_the_same_evidence(case, other):
    # The second model declares the predicates in another order (their tables other
    # places in the model) and has other clauses: the plans' shared entries, keyed
    # without the place, must still give the uncached network.
    rules, evidence, query, cw, ow, open_unmentioned = case
    rules2 = other[0]
    mln = parse_mln(DECLS + rules + "\n")
    decls2 = "t = {A, B, C}\nS(t, t)\nR(t, t)\nQ(t)\nP(t)\n"
    mln2 = parse_mln(decls2 + rules2 + "\n")
    db = parse_db(evidence, mln)
    cache = EvidenceCache()
    kw = {"open_unmentioned": open_unmentioned}
    for model in (mln, mln2, mln):
        try:
            want = ground(model, db, query, cw, ow, **kw)
        except UnsatisfiableError:
            continue
        _same_network(ground(model, db, query, cw, ow, evidence_cache=cache, **kw), want)


def test_cache_keys_on_the_database_and_the_constants_order():
    mln = parse_mln("t = {A, B, C}\nP(t)\nQ(t)\n1.0 P(x) => Q(x)\n")
    db = parse_db("P(A)\nP(C)\n", mln)
    cache = EvidenceCache()
    ground(mln, db, ["Q"], evidence_cache=cache)
    assert (cache.built, cache.hits) == (1, 0)
    ground(mln, db, ["Q"], evidence_cache=cache)
    assert (cache.built, cache.hits) == (1, 1)
    # Another database with the same atoms is loaded, not taken by identity.
    other = parse_db("P(A)\nP(C)\n", mln)
    ground(mln, other, ["Q"], evidence_cache=cache)
    assert cache.built == 2
    # The same database against constants numbered in another order: other keys.
    d = Domains()
    for c in ("C", "B", "A"):
        d.add("t", c)
    want = ground(mln, db, ["Q"], domains=d)
    got = ground(mln, db, ["Q"], domains=d, evidence_cache=cache)
    assert cache.built == 3
    _same_network(got, want)
