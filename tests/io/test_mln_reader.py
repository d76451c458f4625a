"""The .mln reader: every construct of the dialect, and every error a person can make."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from mlnlite.errors import (
    MLNDeclarationError,
    MLNFileError,
    MLNFormulaError,
    MLNSyntaxError,
    MLNTypeError,
)
from mlnlite.io import parse_mln, read_mln
from mlnlite.logic.syntax import (
    And,
    Atom,
    Const,
    Equiv,
    Exists,
    Forall,
    Func,
    Implies,
    Not,
    Or,
    Var,
)

DECLS = """
person = {Anna, Bob, "Dr Chris"}
Smokes(person)
Cancer(person)
Friends(person, person)
"""


def formula(text: str, decls: str = DECLS):
    return parse_mln(decls + text).formulas[-1]


def A(p, *args):  # noqa: N802
    return Atom(p, tuple(Var(a) if a[0].islower() else Const(a) for a in args))


# ------------------------------------------------------------------ declarations
def test_types_and_integer_ranges():
    m = parse_mln("t = {1,...,5}\nc = { A, B,C }\nP(t, c)\n")
    assert m.types["t"] == ("1", "2", "3", "4", "5")
    assert m.types["c"] == ("A", "B", "C")
    assert m.predicates["P"].arg_types == ("t", "c")


def test_block_declaration_and_tuffy_closed_world():
    m = parse_mln("throw = {1,...,3}\nface = {1,...,6}\nOutcome(throw, face!)\n*Seen(throw)\n")
    assert m.predicates["Outcome"].block_args == (1,)
    assert m.predicates["Seen"].closed_world is True
    assert m.predicates["Outcome"].closed_world is None


def test_function_declaration():
    m = parse_mln("person motherOf(person)\nP(person)\n1 P(motherOf(x)) => P(x)\n")
    assert m.functions["motherOf"].return_type == "person"
    f = m.formulas[0].formula
    assert f == Implies(Atom("P", (Func("motherOf", (Var("x"),)),)), Atom("P", (Var("x"),)))


# ------------------------------------------------------------------ formulas
def test_precedence_not_and_or_implies_equiv():
    f = formula("1 !Smokes(x) ^ Cancer(x) v Smokes(y) => Cancer(y) <=> Friends(x, y)").formula
    lhs = Implies(
        Or((And((Not(A("Smokes", "x")), A("Cancer", "x"))), A("Smokes", "y"))), A("Cancer", "y")
    )
    assert f == Equiv(lhs, A("Friends", "x", "y"))


def test_equal_precedence_groups_left_to_right():
    f = formula("1 Smokes(x) => Cancer(x) => Smokes(y)").formula
    assert f == Implies(Implies(A("Smokes", "x"), A("Cancer", "x")), A("Smokes", "y"))


@pytest.mark.parametrize("word", ["EXIST", "Exist", "exist", "EXISTS"])
def test_exist_any_capitalisation_several_variables(word):
    f = formula(f"1 {word} x,y Friends(x, y) ^ Smokes(y)").formula
    assert f == Exists(("x", "y"), And((A("Friends", "x", "y"), A("Smokes", "y"))))


@pytest.mark.parametrize("word", ["FORALL", "Forall", "forall"])
def test_forall_binds_the_rest(word):
    f = formula(f"1 Smokes(x) v {word} y Friends(x, y)").formula
    assert f == Or((A("Smokes", "x"), Forall(("y",), A("Friends", "x", "y"))))


def test_equality_and_inequality():
    f = formula("1 Friends(x, y) ^ x != y ^ !(x = Anna)").formula
    assert f == And(
        (
            A("Friends", "x", "y"),
            Not(Atom("=", (Var("x"), Var("y")))),
            Not(Atom("=", (Var("x"), Const("Anna")))),
        )
    )


def test_internal_predicates_and_functions():
    m = parse_mln(
        "t = {1,...,5}\nS(t)\n1 S(i) ^ i > 2 => S(i + 1)\n1 greaterThan(i, j) ^ S(i) => S(j)\n"
        "1 S(t) => S(t++)\n1 S(t) => S(succ(t))\n"
    )
    f0, f1, f2, f3 = (w.formula for w in m.formulas)
    assert f0.right == Atom("S", (Func("+", (Var("i"), Const("1"))),))
    assert f0.left.args[1] == Atom(">", (Var("i"), Const("2")))
    assert f1.left.args[0] == Atom(">", (Var("i"), Var("j")))
    assert f2.right == f3.right == Atom("S", (Func("succ", (Var("t"),)),))


def test_substr_and_concat():
    m = parse_mln('w = {"ab", "abc"}\nW(w)\n1 W(x) ^ W(y) ^ substr(x, y) => W(concat(x, y))\n')
    body = m.formulas[0].formula.left
    assert body.args[2] == Atom("substr", (Var("x"), Var("y")))


def test_per_constant_and_sign_enumeration_markers():
    f = formula("Friends(+x, y) => *Smokes(y)").formula
    assert f.left.args[0] == Var("x", per_constant=True)
    assert f.right.star


def test_hard_formula_weight_missing_and_fixed():
    m = parse_mln(DECLS + "Smokes(x) => Cancer(x).\nSmokes(x)\n@2.5 Cancer(x)\n-1.5e-1 Smokes(x)\n")
    hard, learn, fixed, neg = m.formulas
    assert hard.hard and hard.weight is None
    assert learn.weight is None and not learn.hard
    assert fixed.fixed and fixed.weight == 2.5
    assert neg.weight == pytest.approx(-0.15)


def test_formula_spread_over_lines_and_comments():
    m = parse_mln(
        DECLS
        + "/* a block\n comment */ 1.0 Smokes(x) ^ // why\n   Friends(x, y) =>\n Smokes(y)\n"
        + "2 (Smokes(x)\n v Cancer(x))\n"
    )
    assert len(m.formulas) == 2
    assert m.formulas[0].formula == Implies(
        And((A("Smokes", "x"), A("Friends", "x", "y"))), A("Smokes", "y")
    )


def test_quoted_and_integer_constants():
    m = parse_mln(
        't = {1,...,3}\np = {"A Course in Logic", B}\nR(p, t)\n1 R("A Course in Logic", 2)\n'
    )
    assert m.formulas[0].formula == Atom("R", (Const('"A Course in Logic"'), Const("2")))


def test_tuffy_comma_conjunction_and_lomrf_definite_clause():
    f = formula("1 Friends(x, y), Smokes(x) => Smokes(y)").formula
    assert f.left == And((A("Friends", "x", "y"), A("Smokes", "x")))
    g = formula("2 Cancer(x) :- Smokes(x) ^ Friends(x, y)").formula
    assert g == Implies(And((A("Smokes", "x"), A("Friends", "x", "y"))), A("Cancer", "x"))


def test_pracmln_weight_expressions_and_question_variables():
    m = parse_mln(DECLS + "log(0.25/0.75) Smokes(?p)\nlogx(0) Cancer(x)\n")
    assert m.formulas[0].weight == pytest.approx(math.log(1 / 3))
    assert m.formulas[0].formula == Atom("Smokes", (Var("?p"),))
    # log(0): a weight of -inf is a hard constraint that the formula is false.
    assert m.formulas[1].hard and m.formulas[1].formula == Not(A("Cancer", "x"))


def test_include_is_relative_to_the_including_file(tmp_path: Path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "decl.mln").write_text("person = {A}\nP(person)\n")
    (tmp_path / "main.mln").write_text('#include "sub/decl.mln"\n1 P(x)\n')
    m = read_mln(tmp_path / "main.mln")
    assert "P" in m.predicates and len(m.formulas) == 1


def test_variable_types_are_inferred():
    m = parse_mln(DECLS + "1 Friends(x, y) ^ x = z => Smokes(z)\n")
    assert m.formula_types[0] == {"x": "person", "y": "person", "z": "person"}


def test_constants_of_unenumerated_types_are_collected():
    m = parse_mln("Likes(person, food)\n1 Likes(x, Pizza)\n")
    assert m.type_constants["food"] == ["Pizza"]


# ------------------------------------------------------------------ errors
def located(exc, line, col=None):
    assert exc.location is not None, exc
    assert exc.location.file == "model.mln"
    assert exc.location.line == line
    if col is not None:
        assert exc.location.column == col


def parse_error(text: str):
    with pytest.raises(Exception) as info:
        parse_mln(text, filename="model.mln")
    return info.value


def test_unbalanced_parenthesis_is_located():
    e = parse_error(DECLS + "1 (Smokes(x) v Cancer(x)\n")
    assert isinstance(e, MLNSyntaxError) and "unbalanced" in e.message
    located(e, 6, 3)


def test_closing_parenthesis_without_opening():
    e = parse_error(DECLS + "1 Smokes(x)) v Cancer(x)\n")
    assert isinstance(e, MLNSyntaxError) and "unbalanced" in e.message
    located(e, 6, 12)


def test_unexpected_token_says_what_was_expected():
    e = parse_error(DECLS + "1 Smokes(x) v v Cancer(x)\n")
    assert isinstance(e, MLNSyntaxError) and "expected" in e.message
    located(e, 6)


def test_wrong_arity():
    e = parse_error(DECLS + "1 Friends(x) => Smokes(x)\n")
    assert isinstance(e, MLNDeclarationError) and "2 arguments" in e.message
    located(e, 6, 3)


def test_undeclared_predicate_with_did_you_mean():
    e = parse_error(DECLS + "1 Smoke(x) => Cancer(x)\n")
    assert isinstance(e, MLNDeclarationError) and "undeclared predicate 'Smoke'" in e.message
    assert e.suggestion == "did you mean `Smokes/1`?"
    located(e, 6, 3)


def test_weighted_and_hard():
    e = parse_error(DECLS + "1.5 Smokes(x) => Cancer(x).\n")
    assert isinstance(e, MLNFormulaError) and "both weighted and hard" in e.message
    located(e, 6, 1)


def test_variable_at_two_types():
    e = parse_error("t = {1,2}\n" + DECLS + "R(t)\n1 Smokes(x) ^ R(x)\n")
    assert isinstance(e, MLNTypeError) and "two types" in e.message
    located(e, 8)


def test_constant_outside_an_enumerated_type():
    e = parse_error(DECLS + "1 Smokes(Zoe)\n")
    assert isinstance(e, MLNTypeError) and "'Zoe' is not of type 'person'" in e.message
    located(e, 6)


def test_missing_include():
    e = parse_error('#include "nowhere.mln"\n')
    assert isinstance(e, MLNFileError) and "not found" in e.message
    located(e, 1, 1)


def test_unreadable_and_non_utf8_files(tmp_path: Path):
    with pytest.raises(MLNFileError, match="no such file"):
        read_mln(tmp_path / "absent.mln")
    bad = tmp_path / "latin.mln"
    bad.write_bytes(b"P(x)\n1 P(Jos\xe9)\n")
    with pytest.raises(MLNFileError, match="not UTF-8") as info:
        read_mln(bad)
    assert info.value.location.line == 2
    with pytest.raises(MLNFileError, match="directory"):
        read_mln(tmp_path)


def test_cli_prints_one_located_line_with_caret_and_no_traceback(tmp_path: Path):
    model = tmp_path / "model.mln"
    model.write_text(DECLS + "1 Smoke(x) => Cancer(x)\n")
    proc = subprocess.run(
        [sys.executable, "-m", "mlnlite", "check", "-i", str(model)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[0].startswith(f"error: {model}:6:3: undeclared predicate 'Smoke'")
    assert "did you mean `Smokes/1`?" in lines[0]
    assert lines[1].strip() == "1 Smoke(x) => Cancer(x)"
    assert lines[2].index("^") == lines[1].index("Smoke")


def test_first_use_declares_an_unknown_predicate_with_a_warning():
    m = parse_mln(DECLS + "1 Wrote(t, x) ^ Wrote(t, y) ^ Smokes(x) => Friends(x, y)\n")
    assert m.predicates["Wrote"].arg_types == ("Wrote_arg1", "person")
    assert "not declared" in m.warnings[0]
