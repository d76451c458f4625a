"""Reading Alchemy ``.mln`` files (and Tuffy's, LoMRF's and pracmln's variants of them).

The reader splits the token stream into statements (a statement ends at a line
end outside brackets, unless the line ends in a binary connective), then
recognises each one as a type, a predicate or function declaration, a
directive, or a formula with an optional weight and an optional final ``.``.

Extensions beyond Alchemy, each accepted because files in the wild use it:

* Tuffy: ``*`` before a declaration (closed world), ``,`` as conjunction, ``@w``
  for a weight fixed during learning.
* LoMRF: ``head :- body`` (definite clauses), ``t++`` (successor), function
  declarations by return type (``event walking(id)``).
* pracmln: weights written as ``log(p)``/``logx(p)`` expressions, ``?x``
  variables, ``#fixweight`` (the next formula's weight is fixed), and
  ``#fuzzy``/``#unique`` directives, which are read and reported as warnings
  because their semantics are not Markov logic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from mlnlite.errors import (
    MLNDeclarationError,
    MLNFileError,
    MLNFormulaError,
    MLNSyntaxError,
    MLNTypeError,
    SourceLocation,
)
from mlnlite.io.lexer import Token, tokenize
from mlnlite.logic.model import MLN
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
    FunctionDecl,
    Implies,
    Not,
    Or,
    PredicateDecl,
    Term,
    Var,
    WeightedFormula,
    term_variables,
)

_BINARY_CONNECTIVES = {"^", "v", "=>", "<=>", ",", ":-", "&", "|"}
_QUANTIFIERS = {"exist": "exist", "exists": "exist", "forall": "forall"}
_COMPARISONS = {"=", "!=", "=/=", "<", ">", "<=", ">=", "=="}


def _log(x: float) -> float:
    # pracmln: log(0) is a weight of -inf, i.e. the formula is hard-false.
    return -math.inf if x == 0 else math.log(x)


_WEIGHT_FUNCTIONS = {"log": _log, "logx": _log, "exp": math.exp}
_FUZZY_AND_UNIQUE = ("#fuzzy", "#unique")


def read_file_text(path: Path) -> str:
    """Return a file's text; :class:`MLNFileError` if missing, unreadable or not UTF-8."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise MLNFileError(f"no such file: {path}") from None
    except IsADirectoryError:
        raise MLNFileError(f"{path} is a directory, not a file") from None
    except OSError as e:
        raise MLNFileError(f"cannot read {path}: {e.strerror}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        raise MLNFileError(
            f"not UTF-8 text (byte 0x{data[e.start]:02x})",
            SourceLocation(str(path), line, col),
            suggestion="convert the file to UTF-8, e.g. with `iconv -f latin1 -t utf-8`",
        ) from None


def read_mln(path: str | Path, *more: str | Path) -> MLN:
    """Read one or more ``.mln`` files into one model (later files extend earlier ones)."""
    mln = MLN()
    for p in (path, *more):
        p = Path(p)
        _MLNReader(mln, str(p), p.parent, include_stack=(p.resolve(),)).read(read_file_text(p))
    return mln


def parse_mln(text: str, filename: str = "<string>", base_dir: str | Path = ".") -> MLN:
    """Parse ``.mln`` text (includes are resolved relative to ``base_dir``)."""
    mln = MLN()
    _MLNReader(mln, filename, Path(base_dir), include_stack=()).read(text)
    return mln


@dataclass
class _Statement:
    tokens: list[Token]


@dataclass
class _MLNReader:
    mln: MLN
    filename: str
    base_dir: Path
    include_stack: tuple[Path, ...]
    lines: list[str] = field(default_factory=list)
    fix_next_weight: bool = False

    # ------------------------------------------------------------ plumbing
    def loc(self, tok: Token) -> SourceLocation:
        src = self.lines[tok.line - 1] if 0 < tok.line <= len(self.lines) else ""
        return SourceLocation(self.filename, tok.line, tok.column, src)

    def read(self, text: str) -> None:
        self.lines = text.split("\n")
        self.mln.sources.append(self.filename)
        for stmt in self.statements(tokenize(text, self.filename)):
            self.statement(stmt.tokens)

    def statements(self, tokens: list[Token]) -> list[_Statement]:
        """Group tokens into statements: a line end at depth 0 ends one unless continued."""
        out: list[_Statement] = []
        cur: list[Token] = []
        depth = 0
        for i, tok in enumerate(tokens):
            if tok.kind == "EOF":
                break
            if tok.kind == "DIRECTIVE":
                if cur:
                    out.append(_Statement(cur))
                    cur = []
                out.append(_Statement([tok]))
                continue
            if tok.kind == "NEWLINE":
                if not cur or depth > 0:
                    continue
                last = cur[-1]
                if last.kind in ("OP", "IDENT") and last.text in _BINARY_CONNECTIVES:
                    continue
                j = i + 1
                while j < len(tokens) and tokens[j].kind == "NEWLINE":
                    j += 1
                nxt = tokens[j] if j < len(tokens) else None
                if nxt is not None and nxt.kind == "OP" and nxt.text in ("=>", "<=>", "^", ":-"):
                    continue
                out.append(_Statement(cur))
                cur = []
                continue
            if tok.kind == "OP" and tok.text in ("(", "{"):
                depth += 1
            elif tok.kind == "OP" and tok.text in (")", "}"):
                depth -= 1
                if depth < 0:
                    raise MLNSyntaxError(
                        f"unbalanced '{tok.text}': no matching opening bracket", self.loc(tok)
                    )
            cur.append(tok)
        if cur:
            out.append(_Statement(cur))
        if depth > 0:
            opener = _last_unclosed(cur) if cur else tokens[-1]
            raise MLNSyntaxError(
                f"unbalanced '{opener.text}': never closed before the end of the file",
                self.loc(opener),
                suggestion="add the missing ')'" if opener.text == "(" else "add the missing '}'",
            )
        return out

    # ----------------------------------------------------------- dispatch
    def statement(self, toks: list[Token]) -> None:
        first = toks[0]
        if first.kind == "DIRECTIVE":
            self.directive(first)
            return
        _check_balanced(toks, self)
        if len(toks) >= 3 and first.kind == "IDENT" and toks[1].text == "=" and toks[2].text == "{":
            self.type_declaration(toks)
            return
        if self.is_probability_constraint(toks):
            self.mln.warnings.append(
                f"{self.loc(first)}: pracmln probability constraint read but ignored "
                "(mlnlite does not fit formula probabilities)"
            )
            return
        if self.is_function_declaration(toks):
            self.function_declaration(toks)
            return
        if self.is_predicate_declaration(toks):
            self.predicate_declaration(toks)
            return
        self.formula_statement(toks)

    def directive(self, tok: Token) -> None:
        text = tok.text
        word = text.split()[0] if text.split() else "#"
        if word == "#include":
            rest = text[len("#include") :].strip()
            if len(rest) >= 2 and rest[0] in '"<' and rest[-1] in '">':
                rest = rest[1:-1]
            if not rest:
                raise MLNSyntaxError("#include needs a file name in quotes", self.loc(tok))
            self.include(rest, tok)
        elif word == "#fixweight":
            self.fix_next_weight = True
        elif any(text.startswith(d) for d in _FUZZY_AND_UNIQUE):
            self.mln.warnings.append(
                f"{self.loc(tok)}: pracmln directive '{word.split('{')[0]}' read but ignored "
                "(it has no Markov logic semantics)"
            )
        else:
            raise MLNSyntaxError(
                f"unknown directive '{word}'",
                self.loc(tok),
                suggestion='expected #include "file.mln"',
            )

    def include(self, name: str, tok: Token) -> None:
        path = (self.base_dir / name).resolve()
        if path in self.include_stack:
            raise MLNFileError(f"#include cycle: {name} includes itself", self.loc(tok))
        if not path.exists():
            raise MLNFileError(
                f"included file not found: {name} (looked in {self.base_dir})", self.loc(tok)
            )
        text = read_file_text(path)
        sub = _MLNReader(self.mln, str(path), path.parent, (*self.include_stack, path))
        sub.read(text)

    # -------------------------------------------------------- declarations
    def type_declaration(self, toks: list[Token]) -> None:
        name = toks[0].text
        if toks[-1].text != "}":
            raise MLNSyntaxError(
                "expected '}' at the end of the type declaration", self.loc(toks[-1])
            )
        items = toks[3:-1]
        consts: list[str] = []
        i = 0
        while i < len(items):
            t = items[i]
            if t.text == "...":
                if len(consts) < 1 or i + 2 > len(items) or items[i + 1].text != ",":
                    raise MLNSyntaxError("an integer range is written {1,...,20}", self.loc(t))
                hi_tok = items[i + 2]
                lo = consts[-1]
                if not (_is_int(lo) and _is_int(hi_tok.text)):
                    raise MLNSyntaxError(
                        "an integer range needs integer bounds, as in {1,...,20}", self.loc(t)
                    )
                consts.extend(str(v) for v in range(int(lo) + 1, int(hi_tok.text) + 1))
                i += 3
            elif t.kind in ("IDENT", "NUMBER", "STRING"):
                consts.append(t.text)
                i += 1
            elif t.text == "-" and i + 1 < len(items) and items[i + 1].kind == "NUMBER":
                consts.append("-" + items[i + 1].text)
                i += 2
            else:
                raise MLNSyntaxError(f"unexpected '{t.text}' in a type's constants", self.loc(t))
            if i < len(items):
                if items[i].text != ",":
                    raise MLNSyntaxError(
                        f"expected ',' between constants, found '{items[i].text}'",
                        self.loc(items[i]),
                    )
                i += 1
        prev = self.mln.types.get(name)
        merged = list(prev or ()) + [c for c in consts if c not in (prev or ())]
        # Constants already collected for a then-unenumerated type must belong to it.
        for c in self.mln.type_constants.pop(name, []):
            if c not in merged:
                merged.append(c)
        self.mln.types[name] = tuple(dict.fromkeys(merged))

    def is_probability_constraint(self, toks: list[Token]) -> bool:
        """Pracmln's ``P(formula) = 0.1``."""
        return (
            len(toks) >= 6
            and toks[0].text == "P"
            and toks[1].text == "("
            and "P" not in self.mln.predicates
            and toks[-2].text == "="
            and toks[-1].kind == "NUMBER"
        )

    def is_function_declaration(self, toks: list[Token]) -> bool:
        return (
            len(toks) >= 4
            and toks[0].kind == "IDENT"
            and toks[1].kind == "IDENT"
            and toks[1].text != "v"
            and toks[0].text.lower() not in _QUANTIFIERS
            and toks[2].text == "("
            and toks[-1].text == ")"
            and _plain_arg_list(toks[3:-1])
        )

    def function_declaration(self, toks: list[Token]) -> None:
        ret, name = toks[0].text, toks[1].text
        args = tuple(t.text for t in toks[3:-1] if t.text != ",")
        if name in self.mln.functions:
            raise MLNDeclarationError(f"function '{name}' declared twice", self.loc(toks[1]))
        for t in (ret, *args):
            self.mln.types.setdefault(t, None)
        self.mln.functions[name] = FunctionDecl(name, ret, args, self.loc(toks[1]))

    def is_predicate_declaration(self, toks: list[Token]) -> bool:
        i = 0
        while i < len(toks) and toks[i].text == "*":
            i += 1
        rest = toks[i:]
        if len(rest) < 3 or rest[0].kind != "IDENT" or rest[1].text != "(" or rest[-1].text != ")":
            return False
        name = rest[0].text
        if name in self.mln.predicates or name in INTERNAL_PREDICATE_ALIASES:
            return False
        if rest[0].text.lower() in _QUANTIFIERS:
            return False
        inner = rest[2:-1]
        return _plain_arg_list(inner, allow_bang=True) or (not inner)

    def predicate_declaration(self, toks: list[Token]) -> None:
        stars = 0
        while toks[stars].text == "*":
            stars += 1
        name_tok = toks[stars]
        arg_types: list[str] = []
        blocks: list[int] = []
        for t in toks[stars + 2 : -1]:
            if t.text == ",":
                continue
            if t.text == "!":
                blocks.append(len(arg_types) - 1)
                continue
            arg_types.append(t.text)
        for t in arg_types:
            self.mln.types.setdefault(t, None)
        self.mln.predicates[name_tok.text] = PredicateDecl(
            name_tok.text,
            tuple(arg_types),
            tuple(blocks),
            True if stars else None,
            self.loc(name_tok),
        )

    # ------------------------------------------------------------ formulas
    def formula_statement(self, toks: list[Token]) -> None:
        p = _FormulaParser(toks, self)
        fixed = self.fix_next_weight
        self.fix_next_weight = False
        weight: float | None = None
        weight_tok: Token | None = None
        if p.peek().text == "@":
            p.next()
            fixed = True
        start = p.pos
        w = p.try_weight()
        if w is not None:
            weight, weight_tok = w, toks[start]
        formula = p.formula()
        hard = False
        if p.peek().text == ".":
            dot = p.next()
            hard = True
            if weight is not None:
                raise MLNFormulaError(
                    "a formula cannot be both weighted and hard",
                    self.loc(weight_tok or dot),
                    suggestion="remove the weight or the final '.'",
                )
        if p.peek().kind != "EOF":
            tok = p.peek()
            raise MLNSyntaxError(
                f"unexpected '{tok.text}' after the end of the formula",
                self.loc(tok),
                suggestion="expected a connective (^, v, =>, <=>) or the end of the line",
            )
        var_types = _TypeChecker(self, p.atom_locations).check(formula)
        if weight is not None and math.isinf(weight):
            # pracmln's log(0) / float('inf'): a hard formula (negated for -inf).
            formula = formula if weight > 0 else Not(formula)
            weight, hard, fixed = None, True, False
        self.mln.formulas.append(
            WeightedFormula(formula, weight, hard, fixed and not hard, self.loc(toks[0]))
        )
        self.mln.formula_types.append(var_types)


class _FormulaParser:
    """Recursive descent over one statement's tokens, with Alchemy's precedence."""

    def __init__(self, toks: list[Token], reader: _MLNReader) -> None:
        eof_line = toks[-1].line
        eof_col = toks[-1].column + len(toks[-1].text)
        # Padding with EOF tokens lets peek() look ahead without bounds checks.
        self.toks = [*toks] + [Token("EOF", "", eof_line, eof_col)] * 4
        self.pos = 0
        self.reader = reader
        self.atom_locations: list[tuple[Atom, Token]] = []

    # ------------------------------------------------------------ helpers
    def peek(self, k: int = 0) -> Token:
        return self.toks[self.pos + k]

    def next(self) -> Token:
        tok = self.toks[self.pos]
        if tok.kind != "EOF":
            self.pos += 1
        return tok

    def expect(self, text: str, what: str) -> Token:
        tok = self.peek()
        if tok.text != text:
            found = "the end of the formula" if tok.kind == "EOF" else f"'{tok.text}'"
            raise MLNSyntaxError(f"expected {what}, found {found}", self.reader.loc(tok))
        return self.next()

    def error(self, what: str) -> MLNSyntaxError:
        tok = self.peek()
        found = "the end of the formula" if tok.kind == "EOF" else f"'{tok.text}'"
        return MLNSyntaxError(f"expected {what}, found {found}", self.reader.loc(tok))

    def is_op(self, *texts: str) -> bool:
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
        v = self.weight_product()
        while self.peek().text in ("+", "-") and self._operand_follows():
            op = self.next().text
            r = self.weight_product()
            v = v + r if op == "+" else v - r
        return v

    def weight_product(self) -> float:
        v = self.weight_atom()
        while self.peek().text in ("*", "/") and self._operand_follows():
            op = self.next().text
            r = self.weight_atom()
            v = v * r if op == "*" else v / r
        return v

    def weight_atom(self) -> float:
        tok = self.peek()
        if tok.text in ("-", "+"):
            self.next()
            v = self.weight_atom()
            return -v if tok.text == "-" else v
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
        f = self.equivalence()
        if self.is_op(":-"):
            self.next()
            body = self.equivalence()
            f = Implies(body, f)
        return f

    def equivalence(self) -> Formula:
        f = self.implication()
        while self.is_op("<=>"):
            self.next()
            f = Equiv(f, self.implication())
        return f

    def implication(self) -> Formula:
        f = self.disjunction()
        while self.is_op("=>"):
            self.next()
            f = Implies(f, self.disjunction())
        return f

    def disjunction(self) -> Formula:
        parts = [self.conjunction()]
        while self.is_op("v", "|"):
            self.next()
            parts.append(self.conjunction())
        return parts[0] if len(parts) == 1 else Or(tuple(parts))

    def conjunction(self) -> Formula:
        parts = [self.unary()]
        while self.is_op("^", ",", "&"):
            self.next()
            parts.append(self.unary())
        return parts[0] if len(parts) == 1 else And(tuple(parts))

    def unary(self) -> Formula:
        tok = self.peek()
        if tok.kind == "OP" and tok.text == "!":
            self.next()
            return Not(self.unary())
        if tok.kind == "IDENT" and tok.text.lower() in _QUANTIFIERS and self._quantifier_ahead():
            return self.quantified()
        if tok.kind == "OP" and tok.text == "*":
            self.next()
            inner = self.unary()
            if not isinstance(inner, Atom) or inner.is_internal:
                raise MLNSyntaxError(
                    "'*' (sign enumeration) must stand before a predicate atom",
                    self.reader.loc(tok),
                )
            return Atom(inner.predicate, inner.args, star=True)
        if tok.kind == "OP" and tok.text == "(":
            start = self.pos
            self.next()
            first_error: MLNSyntaxError | None = None
            try:
                f = self.formula()
                self.expect(")", "')'")
                if not self.is_op(*_COMPARISONS, "+", "-", "*", "/", "%"):
                    return f
            except MLNSyntaxError as e:
                first_error = e
            # Perhaps a parenthesised term, as in "(x + 1) > y".
            self.pos = start
            try:
                return self.atomic()
            except MLNSyntaxError:
                if first_error is not None:
                    raise first_error from None
                raise
        return self.atomic()

    def _quantifier_ahead(self) -> bool:
        # "EXIST y P(y)" and "EXIST y (P(y))", but not a predicate named exist(...).
        nxt = self.peek(1)
        return nxt.kind == "IDENT" and nxt.text != "v" and _is_variable_name(nxt.text)

    def quantified(self) -> Formula:
        kind = _QUANTIFIERS[self.next().text.lower()]
        names: list[str] = []
        while True:
            tok = self.peek()
            if tok.kind != "IDENT" or not _is_variable_name(tok.text):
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
        return self.equivalence()

    def atomic(self) -> Formula:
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
        t = self.product()
        while self.is_op("+", "-") and self.peek().kind == "OP":
            op = self.next().text
            t = Func(op, (t, self.product()))
        return t

    def product(self) -> Term:
        t = self.postfix()
        while self.peek().kind == "OP" and self.peek().text in ("*", "/", "%"):
            op = self.next().text
            t = Func(op, (t, self.postfix()))
        return t

    def postfix(self) -> Term:
        t = self.primary_term()
        while self.peek().kind == "OP" and self.peek().text == "++":
            self.next()
            t = Func("succ", (t,))
        return t

    def primary_term(self) -> Term:
        tok = self.peek()
        if tok.kind == "OP" and tok.text == "+" and self.peek(1).kind == "IDENT":
            self.next()
            name_tok = self.next()
            if not _is_variable_name(name_tok.text):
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
            return Var(tok.text) if _is_variable_name(tok.text) else Const(tok.text)
        if tok.kind == "OP" and tok.text == "(":
            self.next()
            t = self.term()
            self.expect(")", "')'")
            return t
        raise self.error("a predicate, a variable or a constant")


class _TypeChecker:
    """Resolve predicates, check arities and infer one type per variable."""

    def __init__(self, reader: _MLNReader, atom_locations: list[tuple[Atom, Token]]) -> None:
        self.reader = reader
        self.mln = reader.mln
        self.locs = {id(a): t for a, t in atom_locations}
        self.types: dict[str, str] = {}
        self.where: dict[str, Token] = {}
        self.equal: list[tuple[Term, Term, Token | None]] = []

    def loc(self, atom: Atom) -> SourceLocation | None:
        tok = self.locs.get(id(atom))
        return self.reader.loc(tok) if tok else None

    def check(self, f: Formula) -> dict[str, str]:
        self.undeclared: list[Atom] = []
        self.walk(f)
        for a in self.undeclared:
            self.declare_implicitly(a)
            self.atom(a)
        # Comparisons give variables the type of the other side; iterate to a fixpoint.
        changed = True
        while changed:
            changed = False
            for a, b, tok in self.equal:
                ta, tb = self.term_type(a), self.term_type(b)
                if ta and not tb:
                    changed |= self.assign_term(b, ta, tok)
                elif tb and not ta:
                    changed |= self.assign_term(a, tb, tok)
                elif ta and tb and ta != tb and not (_numeric(ta) and _numeric(tb)):
                    raise MLNTypeError(
                        f"comparing '{a}' of type '{ta}' with '{b}' of type '{tb}'",
                        self.reader.loc(tok) if tok else None,
                    )
        for a, b, tok in self.equal:
            for t in (a, b):
                for v in term_variables(t):
                    if v.name not in self.types:
                        raise MLNTypeError(
                            f"cannot tell the type of variable '{v.name}': it appears only "
                            "in comparisons",
                            self.reader.loc(tok) if tok else None,
                            suggestion="use it in a predicate too",
                        )
        # Constants in comparisons belong to the other side's type.
        for a, b, tok in self.equal:
            for x, y in ((a, b), (b, a)):
                ty = self.term_type(y)
                if isinstance(x, Const) and ty:
                    self.mln.add_constant(ty, x.name, self.reader.loc(tok) if tok else None)
        return dict(self.types)

    def walk(self, f: Formula) -> None:
        if isinstance(f, Atom):
            self.atom(f)
        elif isinstance(f, Not):
            self.walk(f.arg)
        elif isinstance(f, And | Or):
            for g in f.args:
                self.walk(g)
        elif isinstance(f, Implies | Equiv):
            self.walk(f.left)
            self.walk(f.right)
        else:
            self.walk(f.body)

    def atom(self, a: Atom) -> None:
        tok = self.locs.get(id(a))
        if a.is_internal:
            if len(a.args) != 2:
                raise MLNDeclarationError(
                    f"'{a.predicate}' takes 2 arguments, got {len(a.args)}", self.loc(a)
                )
            self.equal.append((a.args[0], a.args[1], tok))
            for t in a.args:
                self.term(t, None, tok)
            return
        if a.predicate not in self.mln.predicates and not self.mln.suggest(a.predicate):
            # Alchemy: the first appearance of a predicate declares it. A name close
            # to a declared one is far likelier a typo, and stays an error.
            self.undeclared.append(a)
            return
        decl = self.mln.predicate(a.predicate, self.loc(a))
        if len(a.args) != decl.arity:
            raise MLNDeclarationError(
                f"predicate '{a.predicate}' takes {decl.arity} argument"
                f"{'s' if decl.arity != 1 else ''}, got {len(a.args)}",
                self.loc(a),
                suggestion=f"it is declared as {decl}",
            )
        for t, ty in zip(a.args, decl.arg_types, strict=True):
            self.term(t, ty, tok)

    def declare_implicitly(self, a: Atom) -> None:
        if a.predicate in self.mln.predicates:
            return
        arg_types = []
        for i, t in enumerate(a.args):
            ty = self.term_type(t) if not isinstance(t, Const) else None
            arg_types.append(ty or f"{a.predicate}_arg{i + 1}")
        decl = PredicateDecl(a.predicate, tuple(arg_types), (), None, self.loc(a))
        for ty in arg_types:
            self.mln.types.setdefault(ty, None)
        self.mln.predicates[a.predicate] = decl
        self.mln.warnings.append(
            f"{self.loc(a)}: predicate '{a.predicate}' is not declared; its first use declares "
            f"it as {decl}"
        )

    def term(self, t: Term, ty: str | None, tok: Token | None) -> None:
        loc = self.reader.loc(tok) if tok else None
        if isinstance(t, Var):
            if ty is not None:
                self.assign(t.name, ty, tok)
        elif isinstance(t, Const):
            if ty is not None:
                self.mln.add_constant(ty, t.name, loc)
        elif t.name in self.mln.functions:
            fd = self.mln.functions[t.name]
            if len(t.args) != len(fd.arg_types):
                raise MLNDeclarationError(
                    f"function '{t.name}' takes {len(fd.arg_types)} arguments, got {len(t.args)}",
                    loc,
                )
            if ty is not None and fd.return_type != ty:
                raise MLNTypeError(
                    f"function '{t.name}' returns '{fd.return_type}' where '{ty}' is expected",
                    loc,
                )
            for a, aty in zip(t.args, fd.arg_types, strict=True):
                self.term(a, aty, tok)
        elif t.name in INTERNAL_FUNCTIONS:
            if len(t.args) != INTERNAL_FUNCTIONS[t.name]:
                raise MLNDeclarationError(
                    f"'{t.name}' takes {INTERNAL_FUNCTIONS[t.name]} arguments, got {len(t.args)}",
                    loc,
                )
            # Arithmetic stays within its type: i + 1 is of i's type.
            for a in t.args:
                if isinstance(a, Const) and _is_int(a.name):
                    continue
                self.term(a, ty, tok)
        else:
            raise MLNDeclarationError(
                f"undeclared function '{t.name}'",
                loc,
                suggestion="declare it as `returntype name(argtypes)`",
            )

    def assign(self, var: str, ty: str, tok: Token | None) -> bool:
        old = self.types.get(var)
        if old is None:
            self.types[var] = ty
            if tok:
                self.where[var] = tok
            return True
        if old != ty:
            first = self.where.get(var)
            where = f" (first used as '{old}' at line {first.line})" if first else ""
            raise MLNTypeError(
                f"variable '{var}' is used at two types, '{old}' and '{ty}'{where}",
                self.reader.loc(tok) if tok else None,
            )
        return False

    def assign_term(self, t: Term, ty: str, tok: Token | None) -> bool:
        changed = False
        for v in term_variables(t):
            if v.name not in self.types:
                changed |= self.assign(v.name, ty, tok)
        return changed

    def term_type(self, t: Term) -> str | None:
        if isinstance(t, Var):
            return self.types.get(t.name)
        if isinstance(t, Const):
            # A constant of exactly one enumerated type gives its type to the other side.
            owners = [ty for ty, enum in self.mln.types.items() if enum and t.name in enum]
            return owners[0] if len(owners) == 1 else None
        if isinstance(t, Func):
            if t.name in self.mln.functions:
                return self.mln.functions[t.name].return_type
            for a in t.args:
                ty = self.term_type(a)
                if ty:
                    return ty
        return None


# ------------------------------------------------------------------ helpers
def _is_variable_name(text: str) -> bool:
    return text.startswith("?") or text[:1].islower()


def _is_int(text: str) -> bool:
    return text.lstrip("-").isdigit()


def _numeric(type_name: str) -> bool:
    return type_name in ("int", "integer", "number")


def _plain_arg_list(toks: list[Token], allow_bang: bool = False) -> bool:
    """Whether tokens are ``ident [!] (, ident [!])*`` (a declaration's type list)."""
    expect_name = True
    for t in toks:
        if expect_name:
            if t.kind != "IDENT":
                return False
            expect_name = False
        elif t.text == "!" and allow_bang:
            continue
        elif t.text == ",":
            expect_name = True
        else:
            return False
    return not expect_name


def _check_balanced(toks: list[Token], reader: _MLNReader) -> None:
    stack: list[Token] = []
    for t in toks:
        if t.kind != "OP":
            continue
        if t.text in ("(", "{"):
            stack.append(t)
        elif t.text in (")", "}"):
            if not stack:
                raise MLNSyntaxError(
                    f"unbalanced '{t.text}': no matching opening bracket", reader.loc(t)
                )
            stack.pop()
    if stack:
        t = stack[-1]
        raise MLNSyntaxError(
            f"unbalanced '{t.text}': not closed on this statement",
            reader.loc(t),
            suggestion="add the missing ')'",
        )


def _last_unclosed(toks: list[Token]) -> Token:
    stack: list[Token] = []
    for t in toks:
        if t.kind == "OP" and t.text in ("(", "{"):
            stack.append(t)
        elif t.kind == "OP" and t.text in (")", "}") and stack:
            stack.pop()
    return stack[-1] if stack else toks[-1]
