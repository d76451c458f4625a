"""Incremental grounding counts against the grounder's training networks (the oracle).

Every clause's column of the move matrix, computed by
:mod:`mlnlite.learning.structure.groundings`, must equal what
``mlnlite.learning.counts.move_deltas`` computes on the network the grounder
builds for weight learning, atom by atom, for random clauses (repeated
predicates, constants, shared and fresh variables) on random databases.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.io import parse_db, parse_mln
from mlnlite.learning.counts import check_labels, move_deltas
from mlnlite.learning.pll import build_moves
from mlnlite.learning.structure.clauses import Lit, clause_text
from mlnlite.learning.structure.groundings import Grounder, samples_for
from mlnlite.learning.structure.operators import add_literal
from mlnlite.learning.structure.scoring import Scorer
from mlnlite.learning.structure.world import build_world
from mlnlite.learning.training import prepare

DECL = "Smokes(person)\nCancer(person)\nFriends(person, person)\nLikes(person, food)\n"
PREDS = ["Smokes", "Cancer", "Friends", "Likes"]
PEOPLE = ["A", "B", "C"]
FOODS = ["F1", "F2"]


def ground_atoms() -> list[str]:
    out = [f"Smokes({p})" for p in PEOPLE] + [f"Cancer({p})" for p in PEOPLE]
    out += [f"Friends({p}, {q})" for p in PEOPLE for q in PEOPLE]
    return out + [f"Likes({p}, {f})" for p in PEOPLE for f in FOODS]


@st.composite
def cases(draw):
    mln = parse_mln(DECL)
    n_db = draw(st.integers(1, 2))
    atoms = ground_atoms()
    dbs = []
    for d in range(n_db):
        # The second database lacks person C: domains differ between databases.
        pool = atoms if d == 0 else [a for a in atoms if "C" not in a.split("(")[1]]
        bits = draw(st.lists(st.booleans(), min_size=len(pool), max_size=len(pool)))
        dbs.append("\n".join(a for a, b in zip(pool, bits, strict=True) if b) or "Smokes(A)")
    query = draw(st.lists(st.sampled_from(PREDS), min_size=1, max_size=4, unique=True))
    clause: tuple = ()
    for _ in range(draw(st.integers(1, 4))):
        options = list(add_literal(clause, mln, PREDS, max_vars=4, max_literals=4))
        clause = draw(st.sampled_from(options))
    if draw(st.booleans()):  # a constant in place of a variable
        i = draw(st.integers(0, len(clause) - 1))
        lit = clause[i]
        if lit.args:
            const = "F1" if lit.pred == "Likes" and len(lit.args) == 2 else "A"
            j = 1 if const == "F1" else 0
            args = list(lit.args)
            args[j] = const
            clause = clause[:i] + (Lit(lit.pred, lit.positive, tuple(args)),) + clause[i + 1 :]
    return mln, dbs, query, clause


def oracle_column(mln_decl: str, db_texts: list[str], query: list[str], clause) -> list:
    """Per database, a dict atom name -> count change, from the grounder's network."""
    mln = parse_mln(mln_decl + f"\n1 {clause_text(clause)}\n")
    dbs = [parse_db(t, mln) for t in db_texts]
    ts = prepare(mln, dbs, query, add_units=False, multiple_databases=True)
    out = []
    for net in ts.networks:
        x = check_labels(net)
        ptr, atoms, _ = build_moves(net, x)
        D, _ = move_deltas(net, x, ptr, atoms, ts.n_origins)
        col = D.toarray()[:, 0] if ts.n_origins else np.zeros(net.n_atoms)
        out.append({net.atom_name(i).replace(" ", ""): col[i] for i in range(net.n_atoms)})
    return out


def our_column(mln, db_texts, query, clause, budget=np.inf) -> list:
    # The model names the clause's constants, as the input model of a search does.
    mln = parse_mln(DECL + f"\n1 {clause_text(clause)}\n")
    dbs = [parse_db(t, mln) for t in db_texts]
    world = build_world(mln, dbs, query)
    scorer = Scorer(world, mln, budget=budget)
    col = scorer.column(clause).toarray().ravel()
    out = []
    for d, ev in enumerate(world.evs):
        names = {}
        for p in query:
            t = ev.predicates[p]
            for key in range(t.n_atoms):
                args = [ev.domains.constant_names[c] for c in t.decode(np.array([key]))[0]]
                name = f"{p}({','.join(args)})" if args else p
                names[name] = col[world.row_base[p][d] + key]
        out.append(names)
    return out


@settings(max_examples=60, deadline=None)
@given(cases())
def test_columns_equal_the_grounders_move_deltas(case):
    mln, dbs, query, clause = case
    ours = our_column(mln, dbs, query, clause)
    theirs = oracle_column(DECL, dbs, query, clause)
    assert len(ours) == len(theirs)
    for mine, ref in zip(ours, theirs, strict=True):
        for name, v in mine.items():
            # Atoms the network lacks are in no ground clause: their change is 0.
            assert v == ref.get(name, 0.0), (clause_text(clause), name, v, ref.get(name))


def test_prefix_extension_equals_grounding_from_scratch():
    mln = parse_mln(DECL)
    db = parse_db("Smokes(A)\nFriends(A, B)\nFriends(B, C)\nCancer(C)\nLikes(A, F1)", mln)
    world = build_world(mln, [db], ["Smokes", "Cancer"])
    g = Grounder(world, {n: d.arg_types for n, d in mln.predicates.items()})
    clause = (
        Lit("Smokes", True, (0,)),
        Lit("Friends", False, (0, 1)),
        Lit("Likes", True, (1, 2)),
        Lit("Cancer", False, (1,)),
    )
    scratch = g.column(g.ground(clause))
    step = g.empty()
    for lit in clause:
        step = g.extend(step, lit)  # never sums out: every variable is kept
    stepwise = g.column(step)
    for a, b in zip(scratch, stepwise, strict=True):
        np.testing.assert_array_equal(a, b)


def test_sampled_expansion_is_unbiased():
    """A sampled expansion's column averages to the exact one (Hoeffding-sized samples)."""
    mln = parse_mln(DECL)
    text = "Smokes(A)\nFriends(A, B)\nFriends(B, C)\nFriends(C, A)\nCancer(B)\nSmokes(C)"
    db = parse_db(text, mln)
    clause = (Lit("Cancer", True, (0,)), Lit("Friends", True, (1, 0)), Lit("Smokes", True, (1,)))
    world = build_world(mln, [db], ["Cancer", "Smokes"])
    exact = Scorer(world, mln, budget=np.inf).column(clause).toarray().ravel()
    runs = [
        Scorer(world, mln, budget=1, n_samples=2, seed=s).column(clause).toarray().ravel()
        for s in range(400)
    ]
    mean = np.mean(runs, axis=0)
    assert not np.allclose(runs[0], exact)  # it did sample
    np.testing.assert_allclose(mean, exact, atol=0.35)


def test_samples_for_matches_hoeffding():
    # ceil(ln(2/delta) / (2 eps^2)): Alchemy's defaults give 47.
    assert samples_for(0.2, 0.05) == 47
    m = samples_for(0.1, 0.01)
    assert 2 * np.exp(-2 * m * 0.1**2) <= 0.01 < 2 * np.exp(-2 * (m - 1) * 0.1**2)


def test_nested_sampled_expansions_keep_m_joint_samples_per_row_and_stay_unbiased():
    """A second sampled expansion draws one tuple per sample: rows stay m per row, unbiased."""
    mln = parse_mln(DECL)
    text = "Smokes(A)\nFriends(A, B)\nFriends(B, C)\nFriends(C, A)\nCancer(B)\nSmokes(C)"
    db = parse_db(text, mln)
    # Friends(1, 0) and Friends(2, 1) are both expanded (their variables are used later).
    clause = (
        Lit("Cancer", True, (0,)),
        Lit("Friends", True, (1, 0)),
        Lit("Friends", True, (2, 1)),
        Lit("Smokes", True, (2,)),
    )
    world = build_world(mln, [db], ["Cancer"])
    exact = Scorer(world, mln, budget=np.inf).column(clause).toarray().ravel()
    m = 2
    runs = []
    for s in range(600):
        scorer = Scorer(world, mln, budget=1, n_samples=m, seed=s)
        g = scorer.ground(clause)
        n_false_cancer = 2  # Cancer(A), Cancer(C)
        assert g.sampled and g.t0.n <= m * n_false_cancer  # not m * m per row
        runs.append(scorer.column(clause).toarray().ravel())
    assert not np.allclose(runs[0], exact)
    np.testing.assert_allclose(np.mean(runs, axis=0), exact, atol=0.4)


def test_evidence_literal_is_summed_out_even_when_its_predicate_repeats():
    """The last literal's fresh variables are counted, not enumerated, beside a twin literal."""
    from mlnlite.learning.structure.groundings import hideable

    mln = parse_mln(DECL)
    text = "Smokes(A)\nFriends(A, B)\nFriends(B, C)\nFriends(C, A)\nFriends(C, C)\nCancer(B)"
    clause = (
        Lit("Cancer", True, (0,)),
        Lit("Friends", True, (0, 1)),
        Lit("Friends", False, (1, 2)),
    )
    assert hideable(clause, 2, {"Cancer"}) and not hideable(clause, 1, {"Cancer"})
    ours = our_column(mln, [text], ["Cancer"], clause)
    theirs = oracle_column(DECL, [text], ["Cancer"], clause)
    for name, v in ours[0].items():
        assert v == theirs[0].get(name, 0.0), name


def test_row_cap_refuses_a_candidate_before_building_its_table():
    from mlnlite.learning.structure.groundings import TooManyRowsError

    mln = parse_mln(DECL)
    db = parse_db("Smokes(A)\nFriends(A, B)\nCancer(B)", mln)
    world = build_world(mln, [db], ["Cancer"])
    clause = (Lit("Cancer", True, (0,)), Lit("Friends", True, (0, 1)), Lit("Smokes", True, (1,)))
    scorer = Scorer(world, mln, candidate_row_cap=1)  # Friends(A, y) false: 2 rows
    with pytest.raises(TooManyRowsError):
        scorer.grounded_column(clause, capped=True)
    assert scorer.grounder.row_cap == np.inf  # the cap holds only while scoring a candidate
    exact = Scorer(world, mln).column(clause).toarray()
    np.testing.assert_array_equal(scorer.grounded_column(clause)[1].toarray(), exact)


@st.composite
def unlinked_cases(draw):
    """Clauses with a condition that shares no variable with the rest (unlinked_pairs)."""
    from mlnlite.learning.structure.operators import add_linked_pair

    mln, dbs, query, _ = draw(cases())
    clause: tuple = ()
    for _ in range(draw(st.integers(1, 2))):
        clause = draw(st.sampled_from(list(add_literal(clause, mln, PREDS, 4, 4))))
    evidence = [p for p in PREDS if p not in query] or PREDS[:1]
    pairs = [c for c in add_linked_pair(clause, mln, PREDS, evidence, 5, 4, unlinked=True)
             if not set(c[-2].variables()) & {v for lit in clause for v in lit.variables()}]
    if not pairs:
        return mln, dbs, query, clause
    return mln, dbs, query, draw(st.sampled_from(pairs))


@settings(max_examples=60, deadline=None)
@given(unlinked_cases())
def test_columns_of_unlinked_conditions_equal_the_grounders_move_deltas(case):
    mln, dbs, query, clause = case
    ours = our_column(mln, dbs, query, clause)
    theirs = oracle_column(DECL, dbs, query, clause)
    for mine, ref in zip(ours, theirs, strict=True):
        for name, v in mine.items():
            assert v == ref.get(name, 0.0), (clause_text(clause), name, v, ref.get(name))
