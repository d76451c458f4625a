"""Tokens of Alchemy ``.mln`` and ``.db`` text, with their positions.

Comments (``//`` to the end of the line and ``/* ... */``) are dropped; line
ends are kept as ``NEWLINE`` tokens because a statement ends at a line end
(unless the line ends in a binary connective or inside brackets, which the
parser decides). Lines starting with ``#`` are ``DIRECTIVE`` tokens
(``#include``, pracmln's ``#fixweight`` ...).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from mlnlite.errors import MLNSyntaxError, SourceLocation

# Longest operators first so that ``<=>`` is not read as ``<=`` then ``>``.
_OPERATORS = (
    "<=>", "=/=", "...", "=>", ":-", "!=", ">=", "<=", "++", "==",
    "!", "^", "(", ")", "{", "}", ",", ".", "=", ">", "<", "+", "-", "*", "/", "%", "@", "&", "|",
)  # fmt: skip
_NUMBER = re.compile(r"\d+(?:\.\d+)?(?:[eE][+-]?\d+)?")
# Identifiers may contain letters, digits, _, - and ' (not first); pracmln's
# variables start with '?'.
# pracmln's constants may hold inner dots ("FLAKES_00.000_"); a final dot is a hard formula's.
# ("ja!_" occurs too: a '!' inside a name is kept when an underscore follows it).
_IDENT = re.compile(r"\??[^\W\d](?:[\w'\-]|!(?=_))*(?:\.[\w'\-]+)*")
_STRING = re.compile(r'"(?:[^"\\\n]|\\.)*"')
_DIGIT_WORD = re.compile(r"\d+(?:\.\d+)?[A-Za-z_][\w'\-]*(?:\.[\w'\-]+)*")
# pracmln writes Python expressions such as float('inf') as weights.
_SQ_STRING = re.compile(r"'[^'\n]*'")


@dataclass(frozen=True)
class Token:
    """One token: its kind, its text, and where it starts (1-based line and column)."""

    kind: str  # NUMBER IDENT STRING OP NEWLINE DIRECTIVE EOF
    text: str
    line: int
    column: int

    def __repr__(self) -> str:
        return f"{self.kind}({self.text!r}@{self.line}:{self.column})"


def tokenize(text: str, filename: str) -> list[Token]:
    """Split ``text`` into tokens; raise :class:`MLNSyntaxError` on a character that fits no token."""
    lines = text.split("\n")
    tokens: list[Token] = []
    i, line, line_start = 0, 1, 0
    n = len(text)

    def loc(pos: int) -> SourceLocation:
        ln = text.count("\n", 0, pos) + 1
        start = text.rfind("\n", 0, pos) + 1
        return SourceLocation(filename, ln, pos - start + 1, lines[ln - 1])

    at_line_start = True
    while i < n:
        c = text[i]
        if c == "\n":
            tokens.append(Token("NEWLINE", "\n", line, i - line_start + 1))
            i += 1
            line += 1
            line_start = i
            at_line_start = True
            continue
        if c in " \t\r\f\v\ufeff":
            i += 1
            continue
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if text.startswith("/*", i):
            j = text.find("*/", i + 2)
            if j < 0:
                raise MLNSyntaxError(
                    "unterminated comment: '/*' is never closed by '*/'", loc(i)
                )
            line += text.count("\n", i, j)
            last_nl = text.rfind("\n", i, j)
            if last_nl >= 0:
                line_start = last_nl + 1
            i = j + 2
            continue
        col = i - line_start + 1
        if c == "#" and at_line_start:
            j = text.find("\n", i)
            j = n if j < 0 else j
            tokens.append(Token("DIRECTIVE", text[i:j].rstrip(), line, col))
            i = j
            continue
        at_line_start = False
        if c == '"':
            m = _STRING.match(text, i)
            if not m:
                raise MLNSyntaxError(
                    "unterminated string: a quoted constant must close on the same line", loc(i)
                )
            tokens.append(Token("STRING", m.group(), line, col))
            i = m.end()
            continue
        if c == "'":
            m = _SQ_STRING.match(text, i)
            if m:
                tokens.append(Token("STRING", m.group(), line, col))
                i = m.end()
                continue
        if c.isdigit():
            m = _NUMBER.match(text, i)
            assert m is not None
            # "1...20" and "x = 1." must not swallow the dot; but a constant may
            # start with digits ("000_abc_" in pracmln's data).
            word = _DIGIT_WORD.match(text, i)
            if word and word.end() > m.end():
                tokens.append(Token("IDENT", word.group(), line, col))
                i = word.end()
                continue
            tokens.append(Token("NUMBER", m.group(), line, col))
            i = m.end()
            continue
        m = _IDENT.match(text, i)
        if m:
            tokens.append(Token("IDENT", m.group(), line, col))
            i = m.end()
            continue
        for op in _OPERATORS:
            if text.startswith(op, i):
                tokens.append(Token("OP", op, line, col))
                i += len(op)
                break
        else:
            raise MLNSyntaxError(f"unexpected character {c!r}", loc(i))
    tokens.append(Token("EOF", "", line, i - line_start + 1))
    return tokens
