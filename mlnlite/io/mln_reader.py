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
import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from mlnlite.errors import (
    MLNDeclarationError,
    MLNFileError,
    MLNFormulaError,
    MLNSyntaxError,
    SourceLocation,
)
from mlnlite.io.formula_parser import (
    MAX_NESTING,
    MAX_TREE_DEPTH,
    QUANTIFIERS,
    FormulaParser,
    FormulaTooDeepError,
    formula_depth,
)
from mlnlite.io.lexer import Token, tokenize
from mlnlite.io.type_check import TypeChecker
from mlnlite.logic.model import MLN
from mlnlite.logic.syntax import (
    INTERNAL_PREDICATE_ALIASES,
    FunctionDecl,
    Not,
    PredicateDecl,
    WeightedFormula,
)

_BINARY_CONNECTIVES = {"^", "v", "=>", "<=>", ",", ":-", "&", "|"}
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
        text = read_file_text(p)
        refuse_wrong_kind(p, text, ".db", "an evidence file", "the model (-i)", "-e")
        _MLNReader(mln, str(p), p.parent, include_stack=(p.resolve(),)).read(text)
    return mln


def refuse_wrong_kind(path: Path, text: str, suffix: str, what: str, role: str, flag: str) -> None:
    """Refuse a file named ``*.db`` read as a model (or ``*.mln`` read as evidence).

    Atoms of a ``.db`` file also parse as ``.mln`` declarations and formulas, so
    without this a swapped ``-i`` and ``-e`` runs on a meaningless model.
    """
    if path.suffix.lower() != suffix:
        return
    first = text.split("\n", 1)[0]
    raise MLNFileError(
        f"{path.name} is {what} ({suffix}), given as {role}",
        SourceLocation(str(path), 1, 1, first),
        suggestion=f"give it with {flag}"
        + (", and the .mln model with -i" if flag == "-e" else ""),
    )


def parse_mln(text: str, filename: str = "<string>", base_dir: str | Path = ".") -> MLN:
    """Parse ``.mln`` text (includes are resolved relative to ``base_dir``)."""
    mln = MLN()
    _MLNReader(mln, filename, Path(base_dir), include_stack=()).read(text)
    return mln


# A weight as written: a number, or numbers joined by + and - (pracmln's sums).
_WEIGHT_WORD = re.compile(
    r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?(?:[+-](?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)*"
)
_NOT_A_NUMBER = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "-infinity"}


def _check_weight_word(toks: list[Token], reader: _MLNReader) -> None:
    """Refuse a statement whose first word looks like a weight but is not one.

    The tokenizer would read ``1.5x`` as ``1``, ``.``, ``5x`` and report the
    ``.``; this names the weight as the user wrote it.
    """
    first = toks[0]
    loc = reader.loc(first)
    line = loc.source_line
    start = first.column - 1
    if not line or start >= len(line):
        return
    end = start
    while end < len(line) and not line[end].isspace() and line[end] not in "(*/@":
        end += 1
    word = line[start:end]
    looks_numeric = bool(re.match(r"[+-]*\.?\d", word))
    if word.lower() in _NOT_A_NUMBER or (looks_numeric and not _WEIGHT_WORD.fullmatch(word)):
        raise MLNSyntaxError(
            f"bad weight '{word}'",
            loc,
            suggestion="a weight is a finite decimal number such as 1.5, -2 or 3e-2",
        )


# The most constants an integer range `{1,...,n}` expands to. Each is kept as text
# (a million take ~0.1 GB and a second); a type larger than that cannot be grounded
# with any predicate of two of its arguments anyway.
MAX_RANGE = 1_000_000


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
        _check_weight_word(toks, self)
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
                if len(consts) < 1 or i + 2 >= len(items) or items[i + 1].text != ",":
                    raise MLNSyntaxError("an integer range is written {1,...,20}", self.loc(t))
                hi_tok = items[i + 2]
                lo = consts[-1]
                if not (_is_int(lo) and _is_int(hi_tok.text)):
                    raise MLNSyntaxError(
                        "an integer range needs integer bounds, as in {1,...,20}", self.loc(t)
                    )
                if max(len(lo), len(hi_tok.text)) > 18:
                    raise MLNSyntaxError(
                        "an integer range's bounds must have at most 18 digits",
                        self.loc(t),
                        suggestion="integers are grounded as 64-bit numbers",
                    )
                if int(hi_tok.text) - int(lo) > MAX_RANGE:
                    raise MLNSyntaxError(
                        f"the integer range {lo},...,{hi_tok.text} has more than "
                        f"{MAX_RANGE:,} constants",
                        self.loc(t),
                        suggestion="narrow the range: mlnlite expands at most "
                        f"{MAX_RANGE:,} integers",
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
        # An ordered set: earlier constants first, each once (a dict, not `in list`,
        # which would be quadratic for a large range).
        merged = dict.fromkeys(self.mln.types.get(name) or ())
        merged.update(dict.fromkeys(consts))
        # Constants already collected for a then-unenumerated type must belong to it.
        merged.update(dict.fromkeys(self.mln.type_constants.pop(name, [])))
        self.mln.types[name] = tuple(merged)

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
            and toks[0].text.lower() not in QUANTIFIERS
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
        if rest[0].text.lower() in QUANTIFIERS:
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
        # Up to MAX_NESTING levels take ~7 parser frames each: make room for them.
        with _recursion_room(8 * MAX_NESTING + 200):
            self._formula_statement(toks)

    def _formula_statement(self, toks: list[Token]) -> None:
        p = FormulaParser(toks, self)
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
        depth = formula_depth(formula)
        if depth > MAX_TREE_DEPTH:
            # A long chain `a => b => ...` (left-nested) is deep although flat to read.
            raise FormulaTooDeepError(
                f"formula {depth:,} levels deep; mlnlite reads at most {MAX_TREE_DEPTH} "
                "(each => or <=> of a chain, and each arithmetic operator, nests one level)",
                self.loc(toks[0]),
                suggestion="add brackets to balance the chain, or split the formula",
            )
        var_types = TypeChecker(self, p.atom_locations, toks[0]).check(formula)
        if weight is not None and math.isinf(weight):
            # pracmln's log(0) / float('inf'): a hard formula (negated for -inf).
            formula = formula if weight > 0 else Not(formula)
            weight, hard, fixed = None, True, False
        self.mln.formulas.append(
            WeightedFormula(formula, weight, hard, fixed and not hard, self.loc(toks[0]))
        )
        self.mln.formula_types.append(var_types)


@contextmanager
def _recursion_room(frames: int) -> Iterator[None]:
    """Let the next ``frames`` Python calls nest without RecursionError (restored after)."""
    old = sys.getrecursionlimit()
    # A few thousand frames are far within the C stack (and Python 3.11+ frames of
    # pure Python calls do not use it at all).
    sys.setrecursionlimit(old + frames)
    try:
        yield
    finally:
        sys.setrecursionlimit(old)


def _is_int(text: str) -> bool:
    return text.lstrip("-").isdigit()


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
