"""Formulas and weights of one ``.mln`` statement, by recursive descent.

Nesting is bounded (:data:`MAX_NESTING`): deeper formulas are refused with a
located error instead of exhausting Python's stack.

Alchemy's precedence, tightest first: ``!``, ``^`` (and Tuffy's ``,``), ``v``,
``=>``, ``<=>``, then the quantifiers, which extend as far right as possible;
equal precedence groups left to right. LoMRF's ``head :- body`` is
``body => head``. Terms are variables, constants, functions and the internal
arithmetic. Weights may be pracmln expressions (``log(0.2)``, ``float('inf')``).
"""

from __future__ import annotations

import math
from typing import Any

from mlnlite.errors import MLNSyntaxError
from mlnlite.io.lexer import Token
from mlnlite.logic.syntax import (
    INTERNAL_FUNCTION_ALIASES,
    INTERNAL_FUNCTIONS,
    INTERNAL_PREDICATE_ALIASES,
    INTERNAL_PREDICATES,
    And,
    Atom,
    Const,
    Equiv,
    Exists,
    Forall,
    Formula,
    Func,
    Implies,
    Not,
    Or,
    Term,
    Var,
)

QUANTIFIERS = {"exist": "exist", "exists": "exist", "forall": "forall"}

# The deepest formula mlnlite reads: nesting of brackets, quantifiers, '*', function
# terms and weight expressions while parsing, and the depth of the formula's tree
# once built (a chain `a => b => c ...` nests to the left). Every later stage
# (type checking, CNF, grounding) walks the tree recursively; 100 levels is far
# beyond any model in the wild and far within Python's stack. A run of negations
# is read in a loop and collapses in pairs (!!F is F), so it does not count.
MAX_NESTING = 100
# The tree's depth counts every node down to the variables: twice the nesting.
MAX_TREE_DEPTH = 2 * MAX_NESTING


class FormulaTooDeepError(MLNSyntaxError):
    """A formula nested deeper than :data:`MAX_NESTING` (never retried as a term)."""


def formula_depth(f: Formula | Term) -> int:
    """Return the depth of a formula's (or term's) tree, without recursion."""
    deepest = 0
    stack: list[tuple[object, int]] = [(f, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        if isinstance(node, Not):
            stack.append((node.arg, d + 1))
        elif isinstance(node, (And, Or, Atom, Func)):
            stack.extend((a, d + 1) for a in node.args)
        elif isinstance(node, (Implies, Equiv)):
            stack.extend(((node.left, d + 1), (node.right, d + 1)))
        elif isinstance(node, (Exists, Forall)):
            stack.append((node.body, d + 1))
    return deepest

_COMPARISONS = {"=", "!=", "=/=", "<", ">", "<=", ">=", "=="}


def _log(x: float) -> float:
    # pracmln: log(0) is a weight of -inf, i.e. the formula is hard-false.
    return -math.inf if x == 0 else math.log(x)


_WEIGHT_FUNCTIONS = {"log": _log, "logx": _log, "exp": math.exp}


class FormulaParser:
    """Recursive descent over one statement's tokens, with Alchemy's precedence."""

    def __init__(self, toks: list[Token], reader: Any) -> None:
        eof_line = toks[-1].line
        eof_col = toks[-1].column + len(toks[-1].text)
        # Padding with EOF tokens lets peek() look ahead without bounds checks.
        self.toks = [*toks] + [Token("EOF", "", eof_line, eof_col)] * 4
        self.pos = 0
        self.reader = reader
        self.atom_locations: list[tuple[Atom, Token]] = []
        self.depth = 0

    def enter(self, tok: Token) -> None:
        """Count one more level of nesting at ``tok``; refuse beyond :data:`MAX_NESTING`."""
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise FormulaTooDeepError(
                f"formula nested more than {MAX_NESTING} levels deep here",
                self.reader.loc(tok),
                suggestion="remove redundant brackets, or split the formula into several",
            )

    def leave(self) -> None:
        """Close the level :meth:`enter` opened."""
        self.depth -= 1

    # ------------------------------------------------------------ helpers
    def peek(self, k: int = 0) -> Token:
        """Return the token ``k`` ahead without consuming it."""
        return self.toks[self.pos + k]

    def next(self) -> Token:
        """Consume and return the next token (EOF stays put)."""
        tok = self.toks[self.pos]
        if tok.kind != "EOF":
            self.pos += 1
        return tok

    def expect(self, text: str, what: str) -> Token:
        """Consume a token that must be ``text``, or raise saying what was expected."""
        tok = self.peek()
        if tok.text != text:
            found = "the end of the formula" if tok.kind == "EOF" else f"'{tok.text}'"
            raise MLNSyntaxError(f"expected {what}, found {found}", self.reader.loc(tok))
        return self.next()

    def error(self, what: str) -> MLNSyntaxError:
        """Return a syntax error saying what was expected where the parser stands."""
        tok = self.peek()
        found = "the end of the formula" if tok.kind == "EOF" else f"'{tok.text}'"
        return MLNSyntaxError(f"expected {what}, found {found}", self.reader.loc(tok))

    def is_op(self, *texts: str) -> bool:
        """Whether the next token is one of these operators."""
        tok = self.peek()
        return tok.kind in ("OP", "IDENT") and tok.text in texts

    # ------------------------------------------------------------ weights
    def try_weight(self) -> float | None:
        """Read a leading weight (number or pracmln expression) if there is one."""
        start = self.pos
        tok = self.peek()
        looks_numeric = tok.kind == "NUMBER" or (
            tok.text in ("-", "+")
            and (
                self.peek(1).kind == "NUMBER" or self.peek(1).text in (*_WEIGHT_FUNCTIONS, "float")
            )
        )
        is_weight_fn = (
            tok.kind == "IDENT"
            and tok.text in (*_WEIGHT_FUNCTIONS, "float")
            and tok.text not in self.reader.mln.predicates
            and self.peek(1).text == "("
        )
        if not (looks_numeric or is_weight_fn or tok.text == "("):
            return None
        try:
            value = self.weight_sum()
        except (MLNSyntaxError, ValueError, ZeroDivisionError, OverflowError):
            if looks_numeric or is_weight_fn:
                raise MLNSyntaxError(
                    "cannot read this weight",
                    self.reader.loc(tok),
                    suggestion="a weight is a number, or log(p) for 0 < p",
                ) from None
            self.pos = start
            return None
        # A weight is followed by the formula, never by a connective or the end.
        if self.peek().kind == "EOF" or (tok.text == "(" and self.peek().kind == "OP"):
            self.pos = start
            return None
        spelled_infinite = any(
            t.text in ("log", "logx", "float") for t in self.toks[start : self.pos]
        )
        if math.isnan(value) or (math.isinf(value) and not spelled_infinite):
            # 1e400 is no weight: a float overflows to inf, which would silently make
            # the formula hard. Only pracmln's log(0) and float('inf') mean "hard".
            written = " ".join(t.text for t in self.toks[start : self.pos])
            raise MLNSyntaxError(
                f"weight {written} is not a finite number"
                + ("" if math.isnan(value) else " (beyond the largest float, about 1.8e308)"),
                self.reader.loc(tok),
                suggestion="give a finite weight, or make the formula hard with a final '.'",
            )
        return value

    def _operand_follows(self) -> bool:
        # "2 *Student(x)" is a weight then a starred atom, not a product.
        nxt = self.peek(1)
        return (
            nxt.kind == "NUMBER"
            or nxt.text == "("
            or (nxt.text in _WEIGHT_FUNCTIONS and self.peek(2).text == "(")
        )

    def weight_sum(self) -> float:
        """Parse ``product (("+"|"-") product)*`` of a weight expression."""
        v = self.weight_product()
        while self.peek().text in ("+", "-") and self._operand_follows():
            op = self.next().text
            r = self.weight_product()
            v = v + r if op == "+" else v - r
        return v

    def weight_product(self) -> float:
        """Parse ``atom (("*"|"/") atom)*`` of a weight expression."""
        v = self.weight_atom()
        while self.peek().text in ("*", "/") and self._operand_follows():
            op = self.next().text
            r = self.weight_atom()
            v = v * r if op == "*" else v / r
        return v

    def weight_atom(self) -> float:
        """Parse a number, a signed weight, ``log(...)``, ``float(...)`` or ``( ... )``."""
        sign = 1.0
        while self.peek().text in ("-", "+"):  # a loop: "- - - 1" must not recurse per sign
            sign = -sign if self.next().text == "-" else sign
        tok = self.peek()
        if tok.text == "(" or (tok.kind == "IDENT" and self.peek(1).text == "("):
            self.enter(tok)
            try:
                return sign * self._weight_primary(tok)
            finally:
                self.leave()
        return sign * self._weight_primary(tok)

    def _weight_primary(self, tok: Token) -> float:
        if tok.kind == "NUMBER":
            self.next()
            return float(tok.text)
        if tok.text == "float" and self.peek(1).text == "(" and self.peek(2).kind == "STRING":
            self.next()
            self.next()
            value = float(self.next().text.strip("'\""))
            self.expect(")", "')'")
            return value
        if tok.kind == "IDENT" and tok.text in _WEIGHT_FUNCTIONS and self.peek(1).text == "(":
            self.next()
            self.next()
            v = self.weight_sum()
            self.expect(")", "')'")
            return _WEIGHT_FUNCTIONS[tok.text](v)
        if tok.text == "(":
            self.next()
            v = self.weight_sum()
            self.expect(")", "')'")
            return v
        raise self.error("a number")

    # ----------------------------------------------------------- formulas
    def formula(self) -> Formula:
        """Parse a formula, with LoMRF's ``head :- body``."""
        f = self.equivalence()
        if self.is_op(":-"):
            self.next()
            body = self.equivalence()
            f = Implies(body, f)
        return f

    def equivalence(self) -> Formula:
        """Parse ``implication (<=> implication)*``, grouping left to right."""
        f = self.implication()
        while self.is_op("<=>"):
            self.next()
            f = Equiv(f, self.implication())
        return f

    def implication(self) -> Formula:
        """Parse ``disjunction (=> disjunction)*``, grouping left to right."""
        f = self.disjunction()
        while self.is_op("=>"):
            self.next()
            f = Implies(f, self.disjunction())
        return f

    def disjunction(self) -> Formula:
        """Parse ``conjunction (v conjunction)*``."""
        parts = [self.conjunction()]
        while self.is_op("v", "|"):
            self.next()
            parts.append(self.conjunction())
        return parts[0] if len(parts) == 1 else Or(tuple(parts))

    def conjunction(self) -> Formula:
        """Parse ``unary (^ unary)*`` (Tuffy's ``,`` too)."""
        parts = [self.unary()]
        while self.is_op("^", ",", "&"):
            self.next()
            parts.append(self.unary())
        return parts[0] if len(parts) == 1 else And(tuple(parts))

    def unary(self) -> Formula:
        """Parse ``!unary``, a quantifier, ``*atom``, ``( formula )`` or an atom."""
        tok = self.peek()
        if tok.kind == "OP" and tok.text == "!":
            negations = 0
            while self.peek().kind == "OP" and self.peek().text == "!":
                self.next()
                negations += 1
            inner = self.unary()
            return Not(inner) if negations % 2 else inner
        quantifier = (
            tok.kind == "IDENT" and tok.text.lower() in QUANTIFIERS and self._quantifier_ahead()
        )
        if not (quantifier or (tok.kind == "OP" and tok.text in ("*", "("))):
            return self.atomic()
        self.enter(tok)
        try:
            return self._nested(tok, quantifier)
        finally:
            self.leave()

    def _nested(self, tok: Token, quantifier: bool) -> Formula:
        """Parse a quantifier, ``*atom`` or ``( formula )`` (one level of nesting)."""
        if quantifier:
            return self.quantified()
        if tok.kind == "OP" and tok.text == "*":
            self.next()
            inner = self.unary()
            if not isinstance(inner, Atom) or inner.is_internal:
                raise MLNSyntaxError(
                    "'*' (sign enumeration) must stand before a predicate atom",
                    self.reader.loc(tok),
                )
            starred = Atom(inner.predicate, inner.args, star=True)
            # The starred atom is a new object: give it the inner atom's location.
            for atom, where in reversed(self.atom_locations):
                if atom is inner:
                    self.atom_locations.append((starred, where))
                    break
            return starred
        if tok.kind == "OP" and tok.text == "(":
            start = self.pos
            self.next()
            first_error: MLNSyntaxError | None = None
            try:
                f = self.formula()
                self.expect(")", "')'")
                if not self.is_op(*_COMPARISONS, "+", "-", "*", "/", "%"):
                    return f
            except FormulaTooDeepError:
                raise
            except MLNSyntaxError as e:
                first_error = e
            # Perhaps a parenthesised term, as in "(x + 1) > y".
            self.pos = start
            self.leave()  # the term's own bracket counts this level again
            try:
                return self.atomic()
            except FormulaTooDeepError:
                raise
            except MLNSyntaxError:
                if first_error is not None:
                    raise first_error from None
                raise
            finally:
                self.depth += 1
        return self.atomic()

    def _quantifier_ahead(self) -> bool:
        # "EXIST y P(y)" and "EXIST y (P(y))", but not a predicate named exist(...).
        nxt = self.peek(1)
        return nxt.kind == "IDENT" and nxt.text != "v" and is_variable_name(nxt.text)

    def quantified(self) -> Formula:
        """Parse ``EXIST|FORALL v1, ..., vn body``."""
        kind = QUANTIFIERS[self.next().text.lower()]
        names: list[str] = []
        while True:
            tok = self.peek()
            if tok.kind != "IDENT" or not is_variable_name(tok.text):
                raise self.error("a variable after the quantifier")
            names.append(self.next().text)
            if (
                self.peek().text == ","
                and self.peek(1).kind == "IDENT"
                and self.peek(2).text != "("
            ):
                self.next()
                continue
            break
        body = self.formula_no_head()
        return Exists(tuple(names), body) if kind == "exist" else Forall(tuple(names), body)

    def formula_no_head(self) -> Formula:
        """Parse a quantifier's body (everything to its right)."""
        return self.equivalence()

    def atomic(self) -> Formula:
        """Parse a predicate atom or a comparison of terms."""
        start_tok = self.peek()
        left = self.term()
        if self.is_op(*_COMPARISONS):
            op = self.next().text
            right = self.term()
            if op in ("=", "=="):
                atom = Atom("=", (left, right))
                self.atom_locations.append((atom, start_tok))
                return atom
            if op in ("!=", "=/="):
                atom = Atom("=", (left, right))
                self.atom_locations.append((atom, start_tok))
                return Not(atom)
            atom = Atom(op, (left, right))
            self.atom_locations.append((atom, start_tok))
            return atom
        if isinstance(left, Func) and left.name not in INTERNAL_FUNCTIONS:
            name = INTERNAL_PREDICATE_ALIASES.get(left.name, left.name)
            if name in INTERNAL_PREDICATES and left.name not in self.reader.mln.predicates:
                atom = Atom(name, left.args)
            else:
                atom = Atom(left.name, left.args)
        elif isinstance(left, Var | Const) and start_tok.kind == "IDENT":
            atom = Atom(start_tok.text, ())
        else:
            raise MLNSyntaxError(
                "expected a predicate atom or a comparison",
                self.reader.loc(start_tok),
            )
        self.atom_locations.append((atom, start_tok))
        return atom

    # -------------------------------------------------------------- terms
    def term(self) -> Term:
        """Parse ``product (("+"|"-") product)*`` of terms."""
        t = self.product()
        while self.is_op("+", "-") and self.peek().kind == "OP":
            op = self.next().text
            t = Func(op, (t, self.product()))
        return t

    def product(self) -> Term:
        """Parse ``postfix (("*"|"/"|"%") postfix)*`` of terms."""
        t = self.postfix()
        while self.peek().kind == "OP" and self.peek().text in ("*", "/", "%"):
            op = self.next().text
            t = Func(op, (t, self.postfix()))
        return t

    def postfix(self) -> Term:
        """Parse a term with LoMRF's ``++`` successors."""
        t = self.primary_term()
        while self.peek().kind == "OP" and self.peek().text == "++":
            self.next()
            t = Func("succ", (t,))
        return t

    def primary_term(self) -> Term:
        """Parse ``+var``, a constant, a variable, ``f(args)`` or ``( term )``."""
        tok = self.peek()
        if tok.text == "(" or (tok.kind == "IDENT" and self.peek(1).text == "("):
            self.enter(tok)
            try:
                return self._primary_term(tok)
            finally:
                self.leave()
        return self._primary_term(tok)

    def _primary_term(self, tok: Token) -> Term:
        if tok.kind == "OP" and tok.text == "+" and self.peek(1).kind == "IDENT":
            self.next()
            name_tok = self.next()
            if not is_variable_name(name_tok.text):
                raise MLNSyntaxError(
                    "'+' (one weight per constant) must stand before a variable",
                    self.reader.loc(tok),
                )
            return Var(name_tok.text, per_constant=True)
        if tok.kind == "OP" and tok.text == "-" and self.peek(1).kind == "NUMBER":
            self.next()
            return Const("-" + self.next().text)
        if tok.kind == "NUMBER":
            self.next()
            return Const(tok.text)
        if tok.kind == "STRING":
            self.next()
            return Const(tok.text)
        if tok.kind == "IDENT":
            self.next()
            if self.peek().text == "(":
                self.next()
                args: list[Term] = []
                if self.peek().text != ")":
                    args.append(self.term())
                    while self.peek().text == ",":
                        self.next()
                        args.append(self.term())
                self.expect(")", "',' or ')' in the argument list")
                name = INTERNAL_FUNCTION_ALIASES.get(tok.text, tok.text)
                if tok.text in self.reader.mln.functions:
                    name = tok.text
                return Func(name, tuple(args))
            return Var(tok.text) if is_variable_name(tok.text) else Const(tok.text)
        if tok.kind == "OP" and tok.text == "(":
            self.next()
            t = self.term()
            self.expect(")", "')'")
            return t
        raise self.error("a predicate, a variable or a constant")


def is_variable_name(text: str) -> bool:
    """Whether an identifier is a variable (lower case first, or pracmln's ``?x``)."""
    return text.startswith("?") or text[:1].islower()
