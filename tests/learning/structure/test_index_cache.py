"""The shared index of training databases (session 11, issue 23) against building each afresh.

:class:`IndexCache` lets several structure searches (the Sorter's five models, each
declaring the same evidence predicates and its own query predicate) index the same
states once. The oracle is :func:`build_world` without it (``build_evidence`` per
database): every array of the world must be equal, for models that differ in their
query predicate, over databases that share evidence and differ in labels, asked in
any order and again; the learned model must be the same; a database that the shared
path cannot take (an unknown atom, an undeclared predicate) gives the same error.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNEvidenceError
from mlnlite.io import parse_db, parse_mln
from mlnlite.learning.structure import StructureLearner
from mlnlite.learning.structure.world import IndexCache, build_world
from mlnlite.logic.model import Domains

EVIDENCE = "Smokes(person)\nFriends(person, person)\nLikes(person, food)\n"
QUERIES = {  # each model: the evidence declarations plus its own query predicate
    "Cancer": "Cancer(person)\n",
    "Asthma": "Asthma(person)\n",
    "Pick": "Pick(food!)\n",
    "Alarm": "Alarm\n",
}
PEOPLE = ["A", "B", "C"]
FOODS = ["F1", "F2"]

_WORLD_FIELDS = (
    "n_db", "type_size", "strides", "base", "truth", "true_pos", "true_db", "row_base",
    "row_predicate", "row_db", "n_rows", "query", "move_term", "term_predicate",
)  # fmt: skip


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    return a == b


def _assert_worlds_equal(a, b) -> None:
    for f in _WORLD_FIELDS:
        assert _same(getattr(a, f), getattr(b, f)), f
    assert (a.moves is None) == (b.moves is None)
    if a.moves is not None:
        assert a.moves.shape == b.moves.shape and (a.moves != b.moves).nnz == 0
    for ea, eb in zip(a.evs, b.evs, strict=True):
        assert ea.domains.constant_names == eb.domains.constant_names
        assert ea.domains.of_type == eb.domains.of_type
        assert _same(ea.type_position, eb.type_position)
        for name, ta in ea.predicates.items():
            tb = eb.predicates[name]
            assert ta.decl == tb.decl and ta.index == tb.index and ta.n_atoms == tb.n_atoms
            for f in ("strides", "true_keys", "false_keys", "unknown_keys", "soft_keys"):
                assert _same(getattr(ta, f), getattr(tb, f)), (name, f)
            assert all(_same(x, y) for x, y in zip(ta.domains, tb.domains, strict=True))
    for c in PEOPLE + FOODS + ["F3", "Z"]:  # positions read through the shared tables
        for ty in ("person", "food"):
            np.testing.assert_array_equal(a.position(ty, c), b.position(ty, c))


def _assert_true_atoms_as_per_database(world) -> None:
    """The true atoms' truth, positions and databases as build_world made them before
    session 11: database by database, each key decoded by its own database's strides."""
    for name in world.truth:
        tabs = [ev.predicates[name] for ev in world.evs]
        tv = np.zeros(len(world.truth[name]), dtype=bool)
        pos_parts, db_parts = [], []
        for d, t in enumerate(tabs):
            keys = t.true_keys.astype(np.int64)
            tv[world.base[name][d] + keys] = True
            sizes = [len(dom) for dom in t.domains]
            cols = [(keys // s) % max(n, 1) for s, n in zip(t.strides, sizes, strict=True)]
            pos_parts.append(
                np.stack(cols, axis=1) if cols else np.zeros((len(keys), 0), dtype=np.int64)
            )
            db_parts.append(np.full(len(keys), d, dtype=np.int64))
        assert _same(world.truth[name], tv)
        assert _same(world.true_pos[name], np.concatenate(pos_parts).astype(np.int64))
        assert _same(world.true_db[name], np.concatenate(db_parts))


def _label_lines(query: str, bits: list[bool]) -> list[str]:
    if query == "Alarm":
        return ["Alarm"] if bits[0] else []
    if query == "Pick":  # a block: exactly one food
        return [f"Pick({FOODS[int(bits[0])]})"]
    return [f"{query}({p})" for p, b in zip(PEOPLE, bits, strict=False) if b]


@st.composite
def states_and_models(draw):
    """States (evidence shared by every model, some repeated) and per model its labels."""
    atoms = [f"Smokes({p})" for p in PEOPLE]
    atoms += [f"Friends({p}, {q})" for p in PEOPLE for q in PEOPLE]
    atoms += [f"Likes({p}, {f})" for p in PEOPLE for f in FOODS]
    states = []
    for _ in range(draw(st.integers(1, 4))):
        if states and draw(st.booleans()):  # the same state again (instructed twice)
            states.append(draw(st.sampled_from(states)))
            continue
        bits = draw(st.lists(st.booleans(), min_size=len(atoms), max_size=len(atoms)))
        lines = [a for a, b in zip(atoms, bits, strict=True) if b]
        if draw(st.booleans()):  # a constant of a type no evidence atom names
            lines.append("Likes(A, F3)")
        states.append(lines or ["Smokes(A)"])
    models = draw(st.lists(st.sampled_from(sorted(QUERIES)), min_size=1, max_size=6))
    labels = [
        [draw(st.lists(st.booleans(), min_size=3, max_size=3)) for _ in states] for _ in models
    ]
    return states, models, labels


@settings(max_examples=60, deadline=None)
@given(states_and_models())
def test_shared_index_builds_the_worlds_indexing_each_database_builds(case):
    states, models, labels = case
    cache = IndexCache()
    for q, lab in zip(models, labels, strict=True):
        mln = parse_mln(EVIDENCE + QUERIES[q])
        texts = ["\n".join(s + _label_lines(q, b)) for s, b in zip(states, lab, strict=True)]
        fresh = build_world(mln, [parse_db(t, mln) for t in texts], [q])
        shared = build_world(mln, [parse_db(t, mln) for t in texts], [q], cache)
        _assert_worlds_equal(fresh, shared)
        _assert_true_atoms_as_per_database(fresh)
        dbs = [parse_db(t, mln) for t in texts]  # the learner's domains of all databases
        a, b = Domains.build(mln, dbs), cache.domains(mln, dbs)
        assert (a.constant_names, a.of_type) == (b.constant_names, b.of_type)
    assert cache.built >= 1


def test_the_cache_is_used_across_models_and_bounded():
    mln_a = parse_mln(EVIDENCE + QUERIES["Cancer"])
    mln_b = parse_mln(EVIDENCE + QUERIES["Asthma"])
    state = "Smokes(A)\nFriends(A, B)\nLikes(B, F1)"
    cache = IndexCache()
    build_world(mln_a, [parse_db(state + "\nCancer(A)", mln_a)] * 3, ["Cancer"], cache)
    built = cache.built
    assert built == 4  # Smokes, Friends, Likes and Cancer, once for the three databases
    build_world(mln_b, [parse_db(state + "\nAsthma(B)", mln_b)], ["Asthma"], cache)
    assert cache.built == built + 1  # only the other model's labels are new
    small = IndexCache(max_entries=3)
    for k in range(5):
        build_world(mln_a, [parse_db(f"Smokes(P{k})\nCancer(P{k})", mln_a)], ["Cancer"], small)
        assert len(small._tables) + len(small._skeletons) + len(small._domains) <= 3 + 3


def test_the_same_model_is_learned_with_a_shared_index():
    texts = [
        "Smokes(A)\nFriends(A, B)\nCancer(A)\nSmokes(B)\nCancer(B)",
        "Smokes(C)\nFriends(C, A)\nCancer(C)\nLikes(A, F1)",
        "Friends(A, B)\nLikes(B, F2)\nSmokes(B)\nCancer(B)",
    ]
    cache = IndexCache()
    for q in ("Cancer", "Cancer", "Asthma"):
        mln = parse_mln(EVIDENCE + QUERIES[q])
        dbs = [parse_db(t.replace("Cancer", q), mln) for t in texts]
        kw = dict(query_predicates=[q], multiple_databases=True, max_rounds=2)
        a = StructureLearner(**kw).fit(mln, dbs)
        b = StructureLearner(**kw, index_cache=cache).fit(mln, dbs)
        assert a.clauses_ == b.clauses_
        assert np.asarray(a.weights_).tobytes() == np.asarray(b.weights_).tobytes()
        assert a.n_candidates_ == b.n_candidates_
    assert cache.hits > 0


def test_errors_are_the_same_with_a_shared_index():
    mln = parse_mln(EVIDENCE + QUERIES["Cancer"])
    db = parse_db("Smokes(A)\n?Friends(A, B)\nCancer(A)", mln)
    for cache in (None, IndexCache()):
        with pytest.raises(MLNEvidenceError, match="leaves Friends"):
            build_world(mln, [db], ["Cancer"], cache)
    with pytest.raises(Exception, match="index_cache"):
        StructureLearner(index_cache={}).fit(mln, [parse_db("Smokes(A)", mln)])
