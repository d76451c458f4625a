"""Issue 25 items 12 and 17: what the readers refuse, located, and how fast they read.

Speed is measured in ``bench/bench_readers.py``; here only the behaviour.
"""

from __future__ import annotations

import pytest

from mlnlite.errors import MLNError
from mlnlite.io import parse_mln
from mlnlite.io.db_reader import parse_db
from mlnlite.io.lexer import MAX_DIGITS
from mlnlite.io.mln_reader import MAX_RANGE

HEAD = "t = {A, B}\nP(t)\nR(t, t)\n"


def _located(err: MLNError, line: int) -> None:
    assert err.location is not None and err.location.line == line, err


@pytest.mark.parametrize("weight", ["1e400", "-1e400", "1e200*1e200", "float('nan')"])
def test_a_weight_that_is_not_finite_is_refused(weight):
    with pytest.raises(MLNError, match="not a finite number") as info:
        parse_mln(HEAD + f"{weight} P(x)\n", filename="w.mln")
    _located(info.value, 4)


@pytest.mark.parametrize("weight", ["log(0)", "float('inf')", "-float('inf')"])
def test_pracmln_spellings_of_infinity_still_make_a_hard_formula(weight):
    mln = parse_mln(HEAD + f"{weight} P(x)\n", filename="w.mln")
    assert mln.formulas[0].hard


def test_the_same_atom_true_and_false_is_refused_naming_both_lines():
    mln = parse_mln(HEAD, filename="m.mln")
    with pytest.raises(MLNError, match=r"R\(A, B\) is false here but true earlier.*line 1") as i:
        parse_db("R(A, B)\nP(A)\n!R( A , B )\n", mln, "e.db")
    _located(i.value, 3)
    with pytest.raises(MLNError, match="unknown here but true"):
        parse_db("P(A) P(B) ?P(A)\n", mln, "e.db")
    # Repeating an atom with the same value is fine.
    assert parse_db("P(A)\nP(A)\n!P(B)\n!P(B)\n", mln, "e.db").n_atoms == 2


@pytest.mark.parametrize(
    "text, line",
    [
        (f"t = {{1,...,{'9' * (MAX_DIGITS + 1)}}}\nP(t)\n", 1),
        (f"t = {{1, 2}}\nP(t)\n1 P({'9' * (MAX_DIGITS + 1)})\n", 3),
        (f"t = {{1, 2}}\nP(t)\n{'9' * (MAX_DIGITS + 1)} P(x)\n", 3),
        ("t = {1,...,12345678901234567890}\nP(t)\n", 1),
    ],
)
def test_huge_integers_are_located_errors(text, line):
    with pytest.raises(MLNError) as info:
        parse_mln(text, filename="big.mln")
    _located(info.value, line)


def test_a_huge_integer_in_the_evidence_is_a_located_error():
    mln = parse_mln("P(t)\n", filename="m.mln")
    with pytest.raises(MLNError, match="digits") as info:
        parse_db(f"P(1)\nP({'9' * (MAX_DIGITS + 1)})\n", mln, "e.db")
    _located(info.value, 2)


def test_long_digit_constants_ground_as_names():
    """A 25-digit constant does not fit int64: it is a name, not a number (was OverflowError)."""
    from mlnlite.grounding import ground

    mln = parse_mln("P(t)\nQ(t)\n1 P(x) => Q(x)\n", filename="m.mln")
    db = parse_db("P(1234567890123456789012345)\nP(7)\n", mln, "e.db")
    net = ground(mln, db, ["Q"])
    assert net.n_atoms == 2


def test_an_integer_range_is_bounded():
    mln = parse_mln(f"t = {{1,...,{MAX_RANGE}}}\nP(t)\n", filename="r.mln")
    assert len(mln.types["t"]) == MAX_RANGE
    with pytest.raises(MLNError, match=f"more than {MAX_RANGE:,} constants") as info:
        parse_mln("u = {A}\nt = {1,...,9999999}\nP(t)\n", filename="r.mln")
    _located(info.value, 2)


def test_a_starred_atom_of_the_wrong_arity_is_located():
    # Was "predicate 'P' takes 1 argument, got 2" without a location.
    with pytest.raises(MLNError, match="takes 1 argument") as info:
        parse_mln("P(t)\n*P(t,t)\n", filename="s.mln")
    assert str(info.value.location) == "s.mln:2:2"


def test_evidence_against_a_hard_clause_names_the_formula():
    from mlnlite.errors import UnsatisfiableError
    from mlnlite.grounding import ground

    mln = parse_mln(HEAD + "R(x, y) => R(y, x).\n", filename="h.mln")
    db = parse_db("R(A, B)\n!R(B, A)\n", mln, "e.db")
    with pytest.raises(UnsatisfiableError) as info:
        ground(mln, db, ["P"])
    assert str(info.value.location) == "h.mln:4:1"
