"""Reading Alchemy ``.db`` evidence files.

One ground atom per line (several separated by spaces or commas are accepted):
``Friends(Anna, Bob)`` is true, ``!Smokes(Chris)`` false, ``?Cancer(Bob)``
unknown; ``Ann = motherOf(Bob)`` gives a function value. Two extensions, as in
Tuffy and pracmln: a leading probability is soft evidence (``0.7 Smokes(Anna)``)
and a line ``---`` separates databases in one file (:func:`read_dbs`).
The :class:`~mlnlite.logic.database.Database` type itself is part of the data
model (:mod:`mlnlite.logic`); it is re-exported here for old import paths.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from mlnlite.errors import MLNEvidenceError, MLNSyntaxError, SourceLocation
from mlnlite.io.lexer import MAX_DIGITS, Token, tokenize
from mlnlite.io.mln_reader import read_file_text, refuse_wrong_kind
from mlnlite.logic.database import Database
from mlnlite.logic.model import MLN

__all__ = ["Database", "parse_db", "parse_dbs", "read_db", "read_dbs"]


def read_db(path: str | Path, mln: MLN) -> Database:
    """Read one ``.db`` file (all of it, ignoring ``---`` separators) against a model."""
    dbs = read_dbs(path, mln, split=False)
    return dbs[0]


def read_dbs(path: str | Path, mln: MLN, *, split: bool = True) -> list[Database]:
    """Read a ``.db`` file into one database per ``---``-separated section."""
    p = Path(path)
    text = read_file_text(p)
    refuse_wrong_kind(p, text, ".mln", "a model file", "evidence", "-i")
    return parse_dbs(text, mln, str(p), split=split)


def parse_db(text: str, mln: MLN, filename: str = "<string>") -> Database:
    """Parse ``.db`` text as one database."""
    return parse_dbs(text, mln, filename, split=False)[0]


def parse_dbs(
    text: str, mln: MLN, filename: str = "<string>", *, split: bool = True
) -> list[Database]:
    """Parse ``.db`` text into databases, split at ``---`` lines when ``split``."""
    lines = text.split("\n")
    reader = _DBLineReader(mln, filename, lines)
    if "/*" not in text:
        return _parse_by_line(lines, reader, filename, split)
    separators = [i for i, raw in enumerate(lines, start=1) if _is_separator(raw)]
    # Tokenise the whole text once (comments may span lines), then walk line by line.
    tokens = tokenize(_blank_separators(lines), filename)
    dbs = [Database(source=filename)]
    next_sep = 0
    line_tokens: list[Token] = []
    for tok in tokens:
        if tok.kind in ("NEWLINE", "EOF"):
            if line_tokens:
                reader.read_line(line_tokens, dbs[-1])
                line_tokens = []
            continue
        while next_sep < len(separators) and separators[next_sep] < tok.line:
            if split and (dbs[-1].n_atoms or dbs[-1].functions):
                dbs.append(Database(source=filename))
            next_sep += 1
        if tok.kind == "DIRECTIVE":
            raise MLNSyntaxError("directives are not allowed in a .db file", reader.loc(tok))
        line_tokens.append(tok)
    return dbs


# One plain atom per line, the common case: read without the tokenizer.
_FAST_ATOM = re.compile(r"\s*([!?]?)\s*([^\W\d][\w'\-]*)\s*\(([\w'\-. ,]*)\)\s*(?://.*)?$")
_FAST_CONSTANT = re.compile(r"-?[\w'\-.]+$")


def _parse_by_line(
    lines: list[str], reader: _DBLineReader, filename: str, split: bool
) -> list[Database]:
    dbs = [Database(source=filename)]
    values = {"": 1.0, "!": 0.0, "?": None}
    for lineno, raw in enumerate(lines, start=1):
        if _is_separator(raw):
            if split and (dbs[-1].n_atoms or dbs[-1].functions):
                dbs.append(Database(source=filename))
            continue
        m = _FAST_ATOM.match(raw)
        if m:
            args = [a.strip() for a in m.group(3).split(",")] if m.group(3).strip() else []
            if all(_FAST_CONSTANT.match(a) for a in args):
                at = Token("IDENT", m.group(2), lineno, m.start(2) + 1)
                reader.store(dbs[-1], m.group(2), args, values[m.group(1)], at)
                continue
        elif len(raw) > _LONG_LINE:
            atoms = _plain_atoms(raw)
            if atoms is not None:
                for value, name, args, col in atoms:
                    at = Token("IDENT", name, lineno, col)
                    reader.store(dbs[-1], name, args, values[value], at)
                continue
        stripped = raw.strip()
        if not stripped or stripped.startswith("//"):
            continue
        toks = tokenize(raw, filename, first_line=lineno)
        toks.pop()  # EOF (a line has no NEWLINE token)
        if not toks:
            continue
        if toks[0].kind == "DIRECTIVE":
            raise MLNSyntaxError("directives are not allowed in a .db file", reader.loc(toks[0]))
        reader.read_line(toks, dbs[-1])
    return dbs


# A line this long with several atoms is read by _plain_atoms, not the tokenizer.
_LONG_LINE = 1000
_PLAIN_ATOM = re.compile(r"[\s,]*([!?]?)\s*([^\W\d][\w'\-]*)\s*\(([\w'\-. ,]*)\)")
_REST = re.compile(r"[\s,]*(?://.*)?$")


def _plain_atoms(raw: str) -> list[tuple[str, str, list[str], int]] | None:
    """Read a line of plain atoms (``P(A,B) !Q(C), R(D)``) in one pass over the line.

    Returns ``(sign, predicate, args, column)`` per atom, or None when the line
    holds anything else (then the tokenizer reads it and names what is wrong).
    """
    out = []
    pos, n = 0, len(raw)
    match, constant = _PLAIN_ATOM.match, _FAST_CONSTANT.match
    while True:
        m = match(raw, pos)
        if m is None:
            break
        inner = m.group(3)
        args = [a.strip() for a in inner.split(",")] if inner.strip() else []
        if not all(constant(a) for a in args):
            return None
        out.append((m.group(1), m.group(2), args, m.start(2) + 1))
        pos = m.end()
    if pos < n and not _REST.match(raw, pos):
        return None
    return out


def _is_separator(line: str) -> bool:
    stripped = line.strip()
    return len(stripped) >= 3 and set(stripped) == {"-"}


def _blank_separators(lines: list[str]) -> str:
    # '---' lines would otherwise tokenise as three minus signs.
    return "\n".join("" if _is_separator(line) else line for line in lines)


@dataclass
class _DBLineReader:
    mln: MLN
    filename: str
    lines: list[str]
    _enum_sets: dict[str, frozenset[str]] = field(default_factory=dict)

    def loc(self, tok: Token) -> SourceLocation:
        src = self.lines[tok.line - 1] if 0 < tok.line <= len(self.lines) else ""
        return SourceLocation(self.filename, tok.line, tok.column, src)

    def _in_type(self, db: Database, type_name: str, const: str) -> bool:
        # A set per enumerated type: `const in tuple` per atom would be quadratic in
        # the type's size (a {1,...,100000} type and as many evidence atoms).
        enum = self._enum_sets.get(type_name)
        if enum is None:
            consts = self.mln.types.get(type_name)
            if consts is None:
                return True
            enum = self._enum_sets[type_name] = frozenset(consts)
        return const in enum or const in db.type_constants.get(type_name, ())

    def read_line(self, toks: list[Token], db: Database) -> None:
        if (
            len(toks) >= 3
            and toks[0].kind == "IDENT"
            and toks[1].text == "="
            and toks[2].text == "{"
        ):
            self.read_type(toks, db)
            return
        i = 0
        while i < len(toks):
            i = self.read_atom(toks, i, db)
            if i < len(toks) and toks[i].text == ",":
                i += 1

    def read_atom(self, toks: list[Token], i: int, db: Database) -> int:
        start = toks[i]
        prob: float | None = 1.0
        # Soft evidence: a leading probability.
        if start.kind == "NUMBER" and i + 1 < len(toks) and toks[i + 1].kind == "IDENT":
            prob = float(start.text)
            if not 0.0 <= prob <= 1.0:
                raise MLNEvidenceError(
                    f"soft evidence probability {start.text} is outside [0, 1]", self.loc(start)
                )
            i += 1
        # Function value: Const = f(args)
        if (
            i + 2 < len(toks)
            and toks[i + 1].text == "="
            and toks[i].kind in ("IDENT", "NUMBER", "STRING")
        ):
            return self.read_function(toks, i, db)
        value: float | None = prob
        tok = toks[i]
        if tok.text == "!":
            value = 0.0
            i += 1
        elif tok.text == "?" or (tok.kind == "IDENT" and tok.text.startswith("?")):
            value = None
            if tok.text == "?":
                i += 1
        if i >= len(toks):
            raise MLNSyntaxError("expected a ground atom", self.loc(toks[-1]))
        name_tok = toks[i]
        name = name_tok.text.lstrip("?")
        if name_tok.kind != "IDENT":
            raise MLNSyntaxError(
                f"expected a predicate name, found '{name_tok.text}'", self.loc(name_tok)
            )
        i += 1
        args: list[str] = []
        if i + 1 < len(toks) and toks[i].text == "(" and toks[i + 1].text == ")":
            i += 2  # `Rain()`: a zero-argument atom written with its parentheses
        elif i < len(toks) and toks[i].text == "(":
            i += 1
            while True:
                if i >= len(toks):
                    raise MLNSyntaxError(
                        "unbalanced '(': the atom is not closed", self.loc(toks[-1])
                    )
                t = toks[i]
                if t.text == "-" and i + 1 < len(toks) and toks[i + 1].kind == "NUMBER":
                    args.append("-" + toks[i + 1].text)
                    i += 2
                elif t.kind in ("IDENT", "NUMBER", "STRING"):
                    args.append(t.text)
                    i += 1
                else:
                    raise MLNSyntaxError(f"expected a constant, found '{t.text}'", self.loc(t))
                if i >= len(toks):
                    raise MLNSyntaxError(
                        "unbalanced '(': the atom is not closed", self.loc(toks[-1])
                    )
                if toks[i].text == ",":
                    i += 1
                    continue
                if toks[i].text == ")":
                    i += 1
                    break
                raise MLNSyntaxError(
                    f"expected ',' or ')', found '{toks[i].text}'", self.loc(toks[i])
                )
        self.store(db, name, args, value, name_tok)
        return i

    def store(
        self, db: Database, name: str, args: list[str], value: float | None, at: Token
    ) -> None:
        """Check an atom against its declaration and record it."""
        decl = self.mln.predicates.get(name)
        if decl is None:
            raise MLNEvidenceError(
                f"evidence atom of unknown predicate '{name}'",
                self.loc(at),
                suggestion=self.mln.suggest(name) or "declare it in the .mln file",
            )
        if len(args) != decl.arity:
            raise MLNEvidenceError(
                f"predicate '{name}' takes {decl.arity} argument{'s' if decl.arity != 1 else ''},"
                f" the evidence atom has {len(args)}",
                self.loc(at),
                suggestion=f"it is declared as {decl}",
            )
        for ty, c in zip(decl.arg_types, args, strict=True):
            if len(c) > MAX_DIGITS and c.lstrip("-").isdigit():
                raise MLNSyntaxError(
                    f"a number of {len(c):,} digits; mlnlite reads at most {MAX_DIGITS:,} "
                    "(Python's limit for integers read from text)",
                    self.loc(at),
                    suggestion="write a shorter constant, or a name that starts with a letter",
                )
            if not self._in_type(db, ty, c):
                # The world has no such atom: keep the file readable, say what was dropped.
                db.warnings.append(
                    f"{self.loc(at)}: constant '{c}' is not of the enumerated type "
                    f"'{ty}'; evidence atom {name}({','.join(args)}) ignored"
                )
                return
        key = tuple(args)
        before = db.value(name, key)
        if before != "absent" and before != value:
            self._contradiction(name, key, before, value, at)
        db.set(name, key, value)

    def _contradiction(
        self, name: str, args: tuple[str, ...], before: object, value: float | None, at: Token
    ) -> None:
        """Refuse an atom given two different values in one file; name both lines."""

        def shown(v: object) -> str:
            return {1.0: "true", 0.0: "false", None: "unknown"}.get(v, f"probability {v}")  # type: ignore[call-overload]

        atom = f"{name}({', '.join(args)})"
        earlier = self._first_mention(name, args, at.line)
        where = f" (line {earlier})" if earlier else ""
        raise MLNEvidenceError(
            f"{atom} is {shown(value)} here but {shown(before)} earlier in the file{where}",
            self.loc(at),
            suggestion="keep one of the two lines; contradicting evidence belongs in separate "
            "-e files, where a later file overrides an earlier one",
        )

    def _first_mention(self, name: str, args: tuple[str, ...], before: int) -> int | None:
        """Return the first line before ``before`` naming the atom (a scan: errors are rare)."""
        for n, raw in enumerate(self.lines[: before - 1], start=1):
            if name not in raw:
                continue
            for m in _PLAIN_ATOM.finditer(raw):
                inner = m.group(3)
                got = tuple(a.strip() for a in inner.split(",")) if inner.strip() else ()
                if m.group(2).lstrip("?") == name and got == args:
                    return n
        return None

    def read_type(self, toks: list[Token], db: Database) -> None:
        """Pracmln extension: ``type = {A, B}`` in a database adds constants to a type."""
        if toks[-1].text != "}":
            raise MLNSyntaxError("expected '}' at the end of the domain", self.loc(toks[-1]))
        consts = [t.text for t in toks[3:-1] if t.text != ","]
        db.type_constants.setdefault(toks[0].text, []).extend(consts)

    def read_function(self, toks: list[Token], i: int, db: Database) -> int:
        val_tok = toks[i]
        fname_tok = toks[i + 2]
        fd = self.mln.functions.get(fname_tok.text)
        if fd is None:
            raise MLNEvidenceError(
                f"function value for undeclared function '{fname_tok.text}'",
                self.loc(fname_tok),
                suggestion="declare it in the .mln file as `returntype name(argtypes)`",
            )
        i += 3
        args: list[str] = []
        if i < len(toks) and toks[i].text == "(":
            i += 1
            while i < len(toks) and toks[i].text != ")":
                if toks[i].text != ",":
                    args.append(toks[i].text)
                i += 1
            if i >= len(toks):
                raise MLNSyntaxError("unbalanced '(': the term is not closed", self.loc(toks[-1]))
            i += 1
        if len(args) != len(fd.arg_types):
            raise MLNEvidenceError(
                f"function '{fd.name}' takes {len(fd.arg_types)} arguments, got {len(args)}",
                self.loc(fname_tok),
            )
        for ty, c in zip(fd.arg_types, args, strict=True):
            _check_constant(self.mln, ty, c, self.loc(fname_tok))
        _check_constant(self.mln, fd.return_type, val_tok.text, self.loc(val_tok))
        db.functions.setdefault(fd.name, {})[tuple(args)] = val_tok.text
        return i




def _check_constant(mln: MLN, type_name: str, const: str, loc: SourceLocation) -> None:
    enum = mln.types.get(type_name)
    if enum is not None and const not in enum:
        shown = ", ".join(enum[:6]) + (", ..." if len(enum) > 6 else "")
        raise MLNEvidenceError(
            f"constant '{const}' is not of type '{type_name}'",
            loc,
            suggestion=f"'{type_name}' is enumerated as {{{shown}}}",
        )
