"""Tokens of Alchemy ``.mln`` and ``.db`` text, with their positions.

Comments (``//`` to the end of the line and ``/* ... */``) are dropped; line
ends are kept as ``NEWLINE`` tokens because a statement ends at a line end
(unless the line ends in a binary connective or inside brackets, which the
parser decides). Lines starting with ``#`` are ``DIRECTIVE`` tokens
(``#include``, pracmln's ``#fixweight`` ...).
"""

from __future__ import annotations

import re
from typing import NamedTuple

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


class Token(NamedTuple):
    """One token: its kind, its text, and where it starts (1-based line and column).

    A named tuple, not a dataclass: a 4 MB evidence line has a million tokens,
    and a tuple is built several times faster.
    """

    kind: str  # NUMBER IDENT STRING OP NEWLINE DIRECTIVE EOF
    text: str
    line: int
    column: int

    def __repr__(self) -> str:
        return f"{self.kind}({self.text!r}@{self.line}:{self.column})"


# The longest number token read: Python refuses int() of longer digit strings.
MAX_DIGITS = 4300

_SPACE = r"[ \t\r\f\v\ufeff]*"
# Whitespace before a token is part of its match, so a line costs one step a token.
_MASTER = re.compile(
    _SPACE
    + "(?:"
    + "|".join(
        [
            r"(?P<nl>\n)",
            r"(?P<lc>//[^\n]*)",
            r"(?P<bc>/\*.*?\*/)",
            r"(?P<dir>#[^\n]*)",
            r"(?P<str>" + _STRING.pattern + ")",
            r"(?P<sq>" + _SQ_STRING.pattern + ")",
            # A number not glued to a word; otherwise a constant that starts with digits.
            r"(?P<num>" + _NUMBER.pattern + r"(?![\w']))",
            r"(?P<dw>" + _DIGIT_WORD.pattern + ")",
            r"(?P<id>" + _IDENT.pattern + ")",
            r"(?P<op>" + "|".join(re.escape(o) for o in _OPERATORS) + ")",
            r"(?P<end>\Z)",
        ]
    )
    + ")",
    re.DOTALL,
)
_SPACES = re.compile(_SPACE)
_KIND = {"str": "STRING", "sq": "STRING", "dw": "IDENT", "num": "NUMBER", "id": "IDENT", "op": "OP"}


def tokenize(text: str, filename: str, first_line: int = 1) -> list[Token]:
    """Split ``text`` into tokens; raise :class:`MLNSyntaxError` where no token fits.

    ``first_line`` is the line number of the text's first line (a ``.db`` reader
    tokenises one line of a file at a time).
    """
    tokens: list[Token] = []
    line, line_start, pos, n = first_line, 0, 0, len(text)
    at_line_start = True
    append = tokens.append

    def loc(at: int) -> SourceLocation:
        ln = text.count("\n", 0, at)
        start = text.rfind("\n", 0, at) + 1
        end = text.find("\n", at)
        source = text[start : n if end < 0 else end]
        return SourceLocation(filename, first_line + ln, at - start + 1, source)

    match = _MASTER.match
    kinds = _KIND
    while pos < n:
        m = match(text, pos)
        if m is None:
            pos = _SPACES.match(text, pos).end()  # type: ignore[union-attr]
            c = text[pos]
            if text.startswith("/*", pos):
                raise MLNSyntaxError("unterminated comment: '/*' is never closed by '*/'", loc(pos))
            if c == '"':
                raise MLNSyntaxError(
                    "unterminated string: a quoted constant must close on the same line", loc(pos)
                )
            raise MLNSyntaxError(f"unexpected character {c!r}", loc(pos))
        kind = m.lastgroup
        end = m.end()
        if kind == "end":
            pos = end
            break
        start = m.start(kind)  # type: ignore[arg-type]
        if kind == "nl":
            append(Token("NEWLINE", "\n", line, start - line_start + 1))
            line += 1
            line_start = end
            at_line_start = True
        elif kind == "lc":
            pass
        elif kind == "bc":
            newlines = text.count("\n", start, end)
            if newlines:
                line += newlines
                line_start = text.rfind("\n", start, end) + 1
        elif kind == "dir":
            if not at_line_start:
                raise MLNSyntaxError("unexpected character '#'", loc(start))
            append(Token("DIRECTIVE", text[start:end].rstrip(), line, start - line_start + 1))
        else:
            at_line_start = False
            if kind == "num" and end - start > MAX_DIGITS:
                raise MLNSyntaxError(
                    f"a number of {end - start:,} characters; mlnlite reads at most "
                    f"{MAX_DIGITS:,} (Python's limit for integers read from text)",
                    loc(start),
                    suggestion="write a shorter constant, or a name that starts with a letter",
                )
            append(Token(kinds[kind], text[start:end], line, start - line_start + 1))  # type: ignore[index]
        pos = end
    append(Token("EOF", "", line, pos - line_start + 1))
    return tokens
