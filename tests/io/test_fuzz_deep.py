"""Hypothesis fuzzing of the readers: deep nesting, long lines, located errors (issue 25, 8/17).

* Formulas nested up to ``MAX_NESTING`` levels read (and ground); deeper ones
  are refused with a located error, never a RecursionError.
* Long lines (a disjunction of thousands of atoms, a ``.db`` line of thousands
  of atoms) read to exactly what they say.
* Every :class:`~mlnlite.errors.MLNError` the readers raise on a mutated file
  carries a location (file, line, column).
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNError
from mlnlite.io import parse_mln
from mlnlite.io.db_reader import parse_db
from mlnlite.io.formula_parser import MAX_NESTING, MAX_TREE_DEPTH, formula_depth

HEAD = "t = {A, B}\nP(t)\nQ(t)\nR(t, t)\n"
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Each wrapper turns formula F into a bigger formula; "levels" is the parser's nesting.
WRAPPERS = {
    "paren": (lambda f: f"({f})", 1),
    "neg": (lambda f: f"!{f}", 0),  # a run of '!' is read in a loop
    "negparen": (lambda f: f"!({f})", 1),
    "and": (lambda f: f"P(x) ^ ({f})", 1),
    "or": (lambda f: f"({f}) v Q(x)", 1),
    "implies": (lambda f: f"Q(x) => ({f})", 1),
    "forall": (lambda f: f"FORALL y ({f} v R(x, y))", 2),
}


def _build(ops: list[str]) -> tuple[str, int]:
    f, levels = "P(x)", 0
    for op in ops:
        wrap, cost = WRAPPERS[op]
        f, levels = wrap(f), levels + cost
    return f, levels


def _assert_located(err: MLNError, filename: str) -> None:
    assert err.location is not None, f"no location: {err!r}"
    assert err.location.file == filename and err.location.line >= 1
    assert err.location.column >= 1


@FUZZ
@given(ops=st.lists(st.sampled_from(sorted(WRAPPERS)), max_size=400))
def test_deep_nesting_reads_or_is_a_located_refusal(ops):
    formula, levels = _build(ops)
    text = HEAD + f"1 {formula}\n"
    try:
        mln = parse_mln(text, filename="deep.mln")
    except RecursionError as err:  # pragma: no cover - the defect being tested for
        raise AssertionError(f"RecursionError at {levels} levels") from err
    except MLNError as err:
        _assert_located(err, "deep.mln")
        assert "levels deep" in err.message, err
        assert levels > MAX_NESTING // 3  # shallow formulas are never refused
        return
    assert formula_depth(mln.formulas[0].formula) <= MAX_TREE_DEPTH


@pytest.mark.parametrize("depth", [MAX_NESTING - 5, 500, 5000])
def test_nested_brackets_read_up_to_the_limit_and_refuse_beyond(depth):
    text = HEAD + "1 " + "(" * depth + "P(x)" + ")" * depth + "\n"
    if depth <= MAX_NESTING:
        assert len(parse_mln(text, filename="b.mln").formulas) == 1
        return
    with pytest.raises(MLNError, match="nested more than") as info:
        parse_mln(text, filename="b.mln")
    _assert_located(info.value, "b.mln")
    assert info.value.location.line == 5


@pytest.mark.parametrize("n", [1, 2, 2000, 2001])
def test_a_run_of_negations_of_any_length_reads(n):
    from mlnlite.logic.syntax import Atom, Not

    mln = parse_mln(HEAD + "1 " + "!" * n + "P(x)\n", filename="n.mln")
    f = mln.formulas[0].formula
    assert isinstance(f, Not) if n % 2 else isinstance(f, Atom)


@pytest.mark.parametrize("chain", [" => ", " <=> ", " + "])
def test_a_long_left_nested_chain_is_a_located_refusal(chain):
    if chain == " + ":
        body = "P(x) ^ R(x, y) ^ y = " + " + ".join(["x"] + ["1"] * 3000)
        text = "t = {1, 2}\nP(t)\nR(t, t)\n1 " + body + "\n"
    else:
        text = HEAD + "1 " + chain.join(["P(x)"] * 3000) + "\n"
    with pytest.raises(MLNError, match="levels deep") as info:
        parse_mln(text, filename="c.mln")
    _assert_located(info.value, "c.mln")


def test_a_deep_formula_within_the_limit_grounds_and_infers():
    from mlnlite.grounding import ground
    from mlnlite.logic.database import Database

    depth = MAX_NESTING - 2
    text = HEAD + "1 " + "(!" * (depth // 2) + "P(x)" + ")" * (depth // 2) + " v Q(x)\n"
    mln = parse_mln(text, filename="d.mln")
    net = ground(mln, Database(), ["P", "Q"])
    assert net.n_clauses == 2  # one ground clause per constant


@FUZZ
@given(
    atoms=st.lists(
        st.tuples(st.sampled_from(["", "!"]), st.sampled_from(["A", "B"]),
                  st.sampled_from(["A", "B"])),  # fmt: skip
        min_size=1,
        max_size=3000,
    ),
    sep=st.sampled_from([" ", ", ", "  ", "\t", ","]),
)
def test_a_long_db_line_reads_to_exactly_its_atoms(atoms, sep):
    mln = parse_mln(HEAD, filename="h.mln")
    line = sep.join(f"{s}R({a}, {b})" for s, a, b in atoms)
    want: dict[tuple[str, str], float] = {}
    for s, a, b in atoms:
        if want.get((a, b), 1.0 if not s else 0.0) != (1.0 if not s else 0.0):
            with pytest.raises(MLNError, match="here but") as info:
                parse_db(line, mln, "long.db")
            _assert_located(info.value, "long.db")
            return
        want[(a, b)] = 1.0 if not s else 0.0
    db = parse_db(line, mln, "long.db")
    assert db.atoms["R"] == want


@settings(max_examples=8, deadline=None)
@given(n=st.integers(1, 20000))
def test_a_long_disjunction_reads(n):
    mln = parse_mln(HEAD + "1 " + " v ".join(["P(x)", "Q(x)"] * (n // 2 + 1)) + "\n",
                    filename="l.mln")  # fmt: skip
    assert len(mln.formulas) == 1


# ------------------------------------------------- every reader error has a location
GOOD_MLN = """\
time = {0,...,3}
person = {Ann, Bob}
Holds(person, time!)
Likes(person, person)
*Smokes(person)
person bestFriend(person)
2.5 Holds(p, t) ^ Holds(p, u) => t = u
Likes(x, y) => EXIST z Likes(y, z).
-1 Likes(x, x)
0.5 Likes(x, bestFriend(x))
log(0.5) Smokes(x) v !Likes(x, y)
"""
GOOD_DB = "Likes(Ann, Bob)\n!Smokes(Ann)\n0.7 Smokes(Bob)\nBob = bestFriend(Ann)\nHolds(Ann, 1)\n"
PIECES = ["(", ")", ",", "{", "}", "!", "*", "^", " v ", "=>", "<=>", "=", ".", "...", "+",
          "-", "@", "EXIST", "1e400", "9" * 4400, "P", "Ann", "x", "\n", "//", "/*", "?",
          "'", '"', "#include", ":-", "0.5", "Likes(Ann, Ann)", "*Smokes(x, x)",
          "Holds(Bob, 9)"]  # fmt: skip


@st.composite
def _mutated(draw, base):
    text = base
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        op = draw(st.sampled_from(["insert", "delete", "repeat"]))
        if op == "insert":
            text = text[:i] + draw(st.sampled_from(PIECES)) + text[i:]
        elif op == "delete":
            text = text[:i] + text[i + draw(st.integers(1, 8)) :]
        else:
            piece = text[i : i + draw(st.integers(1, 10))]
            text = text[:i] + piece * draw(st.integers(2, 60)) + text[i:]
    return text


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=_mutated(GOOD_MLN))
def test_every_mln_reader_error_is_located(text):
    try:
        parse_mln(text, filename="m.mln")
    except MLNError as err:
        _assert_located(err, "m.mln")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=_mutated(GOOD_DB))
def test_every_db_reader_error_is_located(text):
    mln = parse_mln(GOOD_MLN, filename="m.mln")
    try:
        parse_db(text, mln, "e.db")
    except MLNError as err:
        _assert_located(err, "e.db")


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=_mutated(GOOD_MLN), evidence=_mutated(GOOD_DB), which=st.booleans())
def test_every_ground_error_on_the_command_line_is_located(tmp_path_factory, text, evidence,
                                                           which):  # fmt: skip
    """Through ``ground`` too (grounding's own errors, e.g. evidence against a hard clause)."""
    import contextlib
    import io
    import re

    from mlnlite.cli import main

    d = tmp_path_factory.mktemp("g")
    (d / "m.mln").write_text(text if which else GOOD_MLN)
    (d / "e.db").write_text(GOOD_DB if which else evidence)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main(["ground", "-i", str(d / "m.mln"), "-e", str(d / "e.db")])
    assert status in (0, 1, 2)
    for line in err.getvalue().splitlines():
        if line.startswith("error:"):
            assert re.match(r"error: \S+:\d+:\d+: ", line), line
