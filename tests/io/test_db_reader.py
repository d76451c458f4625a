"""The .db reader: true, false, unknown, function values, soft evidence, separators, errors."""

from __future__ import annotations

import pytest

from mlnlite.errors import MLNEvidenceError, MLNSyntaxError
from mlnlite.io import parse_db, parse_dbs, parse_mln

MODEL = parse_mln(
    """
person = {Anna, Bob, Chris}
throw = {1,...,3}
Smokes(person)
Friends(person, person)
person motherOf(person)
Count(throw)
"""
)


def test_true_false_unknown_and_functions():
    db = parse_db(
        "Smokes(Anna)\n!Smokes(Bob)\n?Smokes(Chris)\nFriends(Anna, Bob) Friends(Bob, Anna)\n"
        "Anna = motherOf(Bob)\nCount(2)\n// comment\n",
        MODEL,
    )
    assert db.atoms["Smokes"] == {("Anna",): 1.0, ("Bob",): 0.0, ("Chris",): None}
    assert set(db.atoms["Friends"]) == {("Anna", "Bob"), ("Bob", "Anna")}
    assert db.functions["motherOf"] == {("Bob",): "Anna"}
    assert db.atoms["Count"] == {("2",): 1.0}


def test_soft_evidence_extension():
    db = parse_db("0.7 Smokes(Anna)\n", MODEL)
    assert db.atoms["Smokes"][("Anna",)] == pytest.approx(0.7)


def test_separators_split_databases():
    dbs = parse_dbs("Smokes(Anna)\n---\nSmokes(Bob)\n----\n!Smokes(Chris)\n", MODEL)
    assert [set(d.atoms["Smokes"]) for d in dbs] == [{("Anna",)}, {("Bob",)}, {("Chris",)}]
    whole = parse_db("Smokes(Anna)\n---\nSmokes(Bob)\n", MODEL)
    assert len(whole.atoms["Smokes"]) == 2


def errors(text: str):
    with pytest.raises(Exception) as info:
        parse_db(text, MODEL, filename="ev.db")
    e = info.value
    assert e.location is not None and e.location.file == "ev.db"
    return e


def test_unknown_predicate_with_suggestion():
    e = errors("Smokes(Anna)\nSmoke(Bob)\n")
    assert isinstance(e, MLNEvidenceError) and "unknown predicate 'Smoke'" in e.message
    assert e.location.line == 2 and e.suggestion == "did you mean `Smokes/1`?"


def test_wrong_arity():
    e = errors("Friends(Anna)\n")
    assert isinstance(e, MLNEvidenceError) and "takes 2 arguments" in e.message


def test_probability_outside_unit_interval():
    e = errors("1.5 Smokes(Anna)\n")
    assert isinstance(e, MLNEvidenceError) and "outside [0, 1]" in e.message


def test_unbalanced_atom():
    e = errors("Friends(Anna, Bob\n")
    assert isinstance(e, MLNSyntaxError)


def test_constant_outside_enumerated_type_is_dropped_with_a_warning():
    db = parse_db("Smokes(Zoe)\nSmokes(Anna)\n", MODEL)
    assert db.atoms["Smokes"] == {("Anna",): 1.0}
    assert "Zoe" in db.warnings[0] and "ignored" in db.warnings[0]
