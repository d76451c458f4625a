"""Type checking of one formula: predicates resolved, arities checked, one type per variable.

A variable takes the type of every argument position it fills (two different
types are an error); comparisons give a variable the type of the other side; a
constant in a position of an unenumerated type joins that type's constants; a
predicate used before any declaration is declared by its first use (with a
warning) unless its name is close to a declared one (then it is a typo, and an
error with a suggestion).
"""

from __future__ import annotations

from typing import Any

from mlnlite.errors import MLNDeclarationError, MLNTypeError, SourceLocation
from mlnlite.io.lexer import Token
from mlnlite.logic.syntax import (
    INTERNAL_FUNCTIONS,
    And,
    Atom,
    Const,
    Equiv,
    Formula,
    Func,
    Implies,
    Not,
    Or,
    PredicateDecl,
    Term,
    Var,
    term_variables,
)


class TypeChecker:
    """Resolve predicates, check arities and infer one type per variable."""

    def __init__(
        self, reader: Any, atom_locations: list[tuple[Atom, Token]], statement: Token | None = None
    ) -> None:
        self.reader = reader
        # Where the formula starts: the location of an error no atom's token pins down.
        self.statement = statement
        self.mln = reader.mln
        self.locs = {id(a): t for a, t in atom_locations}
        self.types: dict[str, str] = {}
        self.where: dict[str, Token] = {}
        self.equal: list[tuple[Term, Term, Token | None]] = []

    def loc(self, atom: Atom) -> SourceLocation | None:
        """Return where an atom of the formula was written."""
        return self.at(self.locs.get(id(atom)))

    def at(self, tok: Token | None) -> SourceLocation | None:
        """Return the location of ``tok``, or of the formula's start when it is None."""
        tok = tok or self.statement
        return self.reader.loc(tok) if tok else None

    def check(self, f: Formula) -> dict[str, str]:
        """Check the formula; return the type of every variable."""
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
                        self.at(tok),
                    )
        for a, b, tok in self.equal:
            for t in (a, b):
                for v in term_variables(t):
                    if v.name not in self.types:
                        raise MLNTypeError(
                            f"cannot tell the type of variable '{v.name}': it appears only "
                            "in comparisons",
                            self.at(tok),
                            suggestion="use it in a predicate too",
                        )
        # Constants in comparisons belong to the other side's type.
        for a, b, tok in self.equal:
            for x, y in ((a, b), (b, a)):
                ty = self.term_type(y)
                if isinstance(x, Const) and ty:
                    self.mln.add_constant(ty, x.name, self.at(tok))
        return dict(self.types)

    def walk(self, f: Formula) -> None:
        """Visit every atom of a formula."""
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
        """Check one atom against its declaration (defer an undeclared one)."""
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
        """Declare a predicate by its first use, with a warning."""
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
        """Give a term the type ``ty`` of its position (or check it has it)."""
        loc = self.at(tok)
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
        """Give a variable a type; raise if it already has another."""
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
                self.at(tok),
            )
        return False

    def assign_term(self, t: Term, ty: str, tok: Token | None) -> bool:
        """Give the untyped variables of a term a type."""
        changed = False
        for v in term_variables(t):
            if v.name not in self.types:
                changed |= self.assign(v.name, ty, tok)
        return changed

    def term_type(self, t: Term) -> str | None:
        """Return the type of a term, if it is known."""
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


def _is_int(text: str) -> bool:
    return text.lstrip("-").isdigit()


def _numeric(type_name: str) -> bool:
    return type_name in ("int", "integer", "number")
