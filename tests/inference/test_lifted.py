"""Exact lifted inference against exact enumeration of the ground network.

Oracles: mlnlite's exact enumeration of the ground network (marginals, MAP
cost), an independent brute-force log Z over every unknown atom, and renaming
constants (log Z invariant). Domain sizes are 1-6 per type, capped so that a
model has at most 14 unknown atoms (what enumeration can check quickly).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from mlnlite.errors import UnsatisfiableError
from mlnlite.grounding import ground
from mlnlite.grounding.network import query_values
from mlnlite.inference import infer_map, infer_marginals
from mlnlite.inference.lifted import (
    NotLiftableError,
    lift,
    lifted_bp,
    lifted_map,
    lifted_marginals,
)
from mlnlite.inference.marginal.exact import exact_map, exact_marginals
from mlnlite.io import parse_db, parse_mln
from tests.inference.lifted_models import RandomModel, brute_force_log_z, random_models

SETTINGS = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)


def _closed(model: RandomModel, mln: object) -> set[str]:
    return set(mln.predicates) - set(model.query)


def _ground_marginals(mln: object, db: object, query: list[str]) -> dict[str, float] | None:
    try:
        net = ground(mln, db, query=query)
        return dict(query_values(net, exact_marginals(net).probabilities))
    except UnsatisfiableError:
        return None


@SETTINGS
@given(random_models())
def test_lifted_marginals_equal_enumeration(model: RandomModel) -> None:
    mln, db = model.parse()
    expected = _ground_marginals(mln, db, model.query)
    theory = lift(mln, db, model.query)
    if expected is None:
        with pytest.raises(UnsatisfiableError):
            lifted_marginals(theory)
        return
    got = dict(lifted_marginals(theory).rows())
    assert set(got) == set(expected)
    for atom, p in expected.items():
        assert got[atom] == pytest.approx(p, abs=1e-9), atom


@SETTINGS
@given(random_models(max_atoms=12))
def test_lifted_log_z_equals_brute_force(model: RandomModel) -> None:
    mln, db = model.parse()
    expected = brute_force_log_z(mln, db, _closed(model, mln))
    theory = lift(mln, db, model.query)
    if not np.isfinite(expected):
        with pytest.raises(UnsatisfiableError):
            lifted_marginals(theory)
        return
    assert lifted_marginals(theory).log_z == pytest.approx(expected, rel=1e-10, abs=1e-9)


@settings(max_examples=25, deadline=None)
@given(random_models(max_atoms=30))
def test_log_z_invariant_under_renaming_constants(model: RandomModel) -> None:
    mln, db = model.parse()
    try:
        base = lifted_marginals(lift(mln, db, model.query))
    except UnsatisfiableError:
        return
    other, mapping = model.renamed(7)
    mln2, db2 = other.parse()
    moved = lifted_marginals(lift(mln2, db2, other.query))
    assert moved.log_z == pytest.approx(base.log_z, rel=1e-12, abs=1e-9)
    rows2 = dict(moved.rows())
    for atom, p in base.rows():
        name, _, args = atom.partition("(")
        new = f"{name}({','.join(mapping[a] for a in args.rstrip(')').split(','))})"
        assert rows2[new] == pytest.approx(p, abs=1e-12)


@SETTINGS
@given(random_models())
def test_lifted_map_is_optimal_on_the_ground_network(model: RandomModel) -> None:
    mln, db = model.parse()
    theory = lift(mln, db, model.query)
    if theory.negative_predicates:  # EXIST: Skolem weights of -1 have no max-product form
        with pytest.raises(NotLiftableError, match="MAP with EXIST"):
            lifted_map(theory)
        return
    try:
        net = ground(mln, db, query=model.query)
        best = exact_map(net)
    except UnsatisfiableError:
        with pytest.raises(UnsatisfiableError):
            lifted_map(theory)
        return
    world = lifted_map(theory)
    values = dict(world.rows())
    state = np.array([values[net.atom_name(i)] for i in range(net.n_atoms)], dtype=bool)
    assert not net.hard_violations(state).any()
    assert net.cost(state) == pytest.approx(net.cost(best), abs=1e-9)


SMOKERS = """person = {{{people}}}
Friends(person, person)
Smokes(person)
Cancer(person)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
"""


def _smokers(n: int, evidence: str = "") -> tuple[object, object]:
    mln = parse_mln(SMOKERS.format(people=", ".join(f"P{i}" for i in range(n))))
    return mln, parse_db(evidence, mln)


@pytest.mark.parametrize("n", [3, 50, 1000])
def test_existential_against_its_closed_form(n: int) -> None:
    """``EXIST y Friends(x, y).``: each person's row of Friends is any non-empty set, so
    P(Friends(a, b)) = 2^(n-1) / (2^n - 1) and Z = (2^n - 1)^n * (1 + e^0.3)^n."""
    mln = parse_mln("person = {P0}\nFriends(person, person)\nSmokes(person)\n"
                    "EXIST y Friends(x, y).\n0.3 Smokes(x)\n")
    mln.types["person"] = tuple(f"P{i}" for i in range(n))
    lm = lifted_marginals(lift(mln, parse_db("", mln), ["Friends", "Smokes"]))
    expected = 2.0 ** (n - 1) / (2.0**n - 1)
    assert lm.binary["Friends"][0, 0] == pytest.approx(expected, abs=1e-12)
    assert lm.reflexive["Friends"][0] == pytest.approx(expected, abs=1e-12)
    log_z = n * (n * np.log(2) + np.log1p(-(2.0**-n))) + n * np.log1p(np.exp(0.3))
    assert lm.log_z == pytest.approx(log_z, rel=1e-12)
    with pytest.raises(NotLiftableError, match="MAP with EXIST"):
        lifted_map(lift(mln, parse_db("", mln), ["Friends"]))
    ans = infer_map(mln if n == 3 else parse_mln(
        "person = {A, B, C}\nFriends(person, person)\nSmokes(person)\n"
        "EXIST y Friends(x, y).\n0.3 Smokes(x)\n"), parse_db("", mln), ["Friends"],
        lifted="auto", time_limit=5)
    assert ans.lifted is None and "MAP with EXIST" in ans.notes[0]


def test_smokers_merges_to_two_effective_cells() -> None:
    mln, db = _smokers(50)
    lm = lifted_marginals(lift(mln, db, ["Smokes", "Cancer"], open_world=["Friends"]))
    assert lm.stats["effective_cells"] == 2
    assert lm.stats["terms"] == 51


@pytest.mark.parametrize(
    ("mln_text", "db_text", "fragment"),
    [
        ("t = {A, B}\nP(t)\nR(t, t)\n1 R(x, y) ^ R(y, z) => R(x, z)\n", "",
         "3 logical variables"),
        ("t = {A, B}\nP(t)\nR(t, t)\n1 R(x, y) => P(x)\n", "R(A, B)\n",
         "evidence on the binary predicate R"),
        ("t = {A, B}\nP(t)\nR(t, t, t)\n1 R(x, x, x) => P(x)\n", "", "arity 3"),
        ("t = {A, B}\nP(t)\n1 P(A)\n", "", "names the constant A"),
        ("t = {A, B}\nP(t)\nR(t, t)\n1 P(x) ^ EXIST y R(x, y)\n", "", "with EXIST has"),
        ("t = {A, B}\nP(t)\nEXIST x P(x).\n", "", "0 free variables"),
        ("t = {A, B}\nP(t)\nR(t, t!)\n1 R(x, y) => P(x)\n", "", "`!` block"),
        ("t = {A, B}\nP(t)\nQ(t)\n1 P(x) => Q(x)\n", "0.3 Q(A)\n", "soft evidence"),
        ("t = {1, 2}\nP(t)\nQ(t)\n1 P(x) ^ x < y => Q(y)\n", "", "compares constants"),
        ("t = {A, B}\nP(t)\nt f(t)\n1 P(f(x))\n", "", "function"),
    ],
)
def test_non_liftable_constructs_are_named(mln_text: str, db_text: str, fragment: str) -> None:
    mln = parse_mln(mln_text)
    db = parse_db(db_text, mln)
    with pytest.raises(NotLiftableError, match=fragment.replace("(", r"\(")):
        lift(mln, db, ["P"])
    with pytest.raises(NotLiftableError):
        infer_marginals(mln, db, ["P"], sampler="exact", lifted="on")
    # auto: the ground path, with the same answer as lifted="off" and one line saying why.
    try:
        off = infer_marginals(mln, db, ["P"], sampler="exact", lifted="off")
    except Exception as err:  # noqa: BLE001 - the ground path's own refusal is kept
        with pytest.raises(type(err)):
            infer_marginals(mln, db, ["P"], sampler="exact", lifted="auto")
        return
    auto = infer_marginals(mln, db, ["P"], sampler="exact", lifted="auto")
    assert auto.lifted is None
    assert any(fragment.split()[0] in n for n in auto.notes)
    assert np.array_equal(auto.marginals.probabilities, off.marginals.probabilities)


def test_front_door_auto_answers_liftable_models_exactly() -> None:
    mln, db = _smokers(4, "Smokes(P0)\n!Cancer(P1)\n")
    q = ["Smokes", "Cancer", "Friends"]
    lifted = infer_marginals(mln, db, q, lifted="auto")
    ground_ans = infer_marginals(mln, db, q, sampler="exact", lifted="off")
    expected = dict(query_values(ground_ans.network, ground_ans.marginals.probabilities))
    got = dict(lifted.lifted.rows())
    assert lifted.network is None and lifted.notes[0].startswith("lifted:")
    for atom, p in expected.items():
        assert got[atom] == pytest.approx(p, abs=1e-12)
    m = infer_map(mln, db, q, lifted="on")
    assert m.result.optimal and m.lifted is not None


def test_lifted_bp_matches_ground_bp_and_is_close_to_exact() -> None:
    """Lifted BP is ground loopy BP, compressed; on sparse friendships (a -1 prior on
    Friends) loopy BP is within 0.02 of exact at 40 people (measured: 0.013 at 10,
    0.023 at 20, 3e-5 at 40). Without the prior, dense friendships make loopy BP
    itself -- compressed or not -- 0.27 off at 20 people."""
    mln = parse_mln(SMOKERS.format(people=", ".join(f"P{i}" for i in range(40)))
                    + "-1 Friends(x, y)\n")
    db = parse_db("Smokes(P0)\nSmokes(P1)\n!Smokes(P2)\nCancer(P3)\n", mln)
    q = ["Smokes", "Cancer", "Friends"]
    net = ground(mln, db, query=q)
    compressed = lifted_bp(net)
    plain = lifted_bp(net, compress=False)
    assert compressed.stats["approximate"] and compressed.stats["converged"]
    assert compressed.stats["atom_colours"] < net.n_atoms / 20
    np.testing.assert_allclose(compressed.probabilities, plain.probabilities, atol=1e-9)
    exact = dict(lifted_marginals(lift(mln, db, q)).rows())
    names = [net.atom_name(i) for i in range(net.n_atoms)]
    assert np.max(np.abs(compressed.probabilities - [exact[a] for a in names])) < 0.02


def test_lifted_agrees_with_mcsat_at_100_people() -> None:
    """At 100 people (10,000 Friends atoms) against MC-SAT, within its sampling error.

    Weak coupling on purpose: with the tutorial's weights the model is bimodal at
    this size (all or nobody smokes, one mode e^-8 lighter) and MC-SAT does not
    cross between the modes in a test's time, so it is not an oracle there.
    """
    from collections import defaultdict

    from mlnlite.inference import ChainOptions

    people = ", ".join(f"P{i}" for i in range(100))
    mln = parse_mln(f"""person = {{{people}}}
Friends(person, person)
Smokes(person)
Cancer(person)
0.8 Smokes(x) => Cancer(x)
0.03 Friends(x, y) ^ Smokes(x) => Smokes(y)
-1 Friends(x, y)
0.2 Smokes(x)
""")
    db = parse_db("".join(f"Smokes(P{i})\n" for i in range(0, 100, 20))
                  + "!Smokes(P1)\nCancer(P2)\n", mln)
    q = ["Smokes", "Cancer"]
    exact = lifted_marginals(lift(mln, db, q, open_world=["Friends"]))
    ans = infer_marginals(mln, db, q, open_world=["Friends"], lifted="off",
                          chains=ChainOptions(chains=2, samples=300, burn_in=50), seed=3)
    rows = dict(query_values(ans.network, ans.marginals.probabilities))
    by_value: dict[tuple[str, float], list[float]] = defaultdict(list)
    for atom, p in rows.items():
        name, _, arg = atom.partition("(")
        ref = exact.probability(name, (arg.rstrip(")"),))
        # 600 correlated samples: 5 standard errors at an effective size of 100.
        assert abs(p - ref) < 5 * np.sqrt(max(ref * (1 - ref), 0.01) / 100), atom
        by_value[(name, ref)].append(p)
    for (name, ref), ps in by_value.items():
        # The mean over interchangeable constants is much tighter.
        assert abs(np.mean(ps) - ref) < 0.03 + 0.25 / np.sqrt(len(ps)), (name, ref)


def test_marginals_stay_probabilities_at_100000_people() -> None:
    """Log terms reach 1e10 here: the terms' weights are normalised by their own sum, so a
    group whose evidence fixes Smokes has probability 1 to rounding, not 1 + 1e-6."""
    mln = parse_mln("person = {P0}\nFriends(person, person)\nSmokes(person)\nCancer(person)\n"
                    "1.5 Smokes(x) => Cancer(x)\n0.000001 Friends(x, y) ^ Smokes(x) => Smokes(y)\n")
    mln.types["person"] = tuple(f"P{i}" for i in range(100_000))
    db = parse_db("", mln)
    for i in range(0, 100_000, 10):
        db.set("Smokes", (f"P{i}",), 1.0)
    lm = lifted_marginals(lift(mln, db, ["Smokes", "Cancer"], open_world=["Friends"]))
    smokes = lm.unary["Smokes"]
    assert smokes.max() == pytest.approx(1.0, abs=1e-9)
    assert 0.0 < smokes.min() < 1.0
    assert np.all((lm.unary["Cancer"] >= 0) & (lm.unary["Cancer"] <= 1 + 1e-12))


@pytest.mark.parametrize("n", [1, 2, 3])
def test_skolem_cells_of_opposite_signs_are_not_pooled(n: int) -> None:
    # Found by hypothesis: a hard two-variable clause beside a hard EXIST. Skolem cells of
    # weight +1 and -1 with the same pairwise row were pooled; a pool whose signed weights
    # cancel was dropped, and the marginals lost its members' terms (U0 came out 0, not 0.5).
    consts = ", ".join(f"C{i}" for i in range(n))
    text = (f"T0 = {{{consts}}}\nU0(T0)\nB0(T0, T0)\n!U0(x) v !B0(y,x).\n0.0 !U0(x)\n"
            "EXIST y !B0(y,x).\n")
    mln = parse_mln(text, filename="m.mln")
    db = parse_db("", mln)
    expected = _ground_marginals(mln, db, ["U0", "B0"])
    got = dict(lifted_marginals(lift(mln, db, ["U0", "B0"])).rows())
    assert expected is not None and set(got) == set(expected)
    for atom, p in expected.items():
        assert got[atom] == pytest.approx(p, abs=1e-9), atom
