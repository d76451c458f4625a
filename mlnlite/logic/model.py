"""The first-order model: types, predicate and function declarations, weighted formulas.

An :class:`MLN` is what the reader produces and the grounder consumes. It is a
plain container; the set of constants of each type (which depends on the
evidence, a :class:`~mlnlite.logic.database.Database`) is a :class:`Domains`.
CNF conversion, :func:`mlnlite.logic.cnf.model_clauses`, uses both and is used
by neither (clause generation points one way: cnf -> model -> database).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from operator import itemgetter

from mlnlite.errors import MLNDeclarationError, MLNTypeError, SourceLocation
from mlnlite.logic.database import Database
from mlnlite.logic.syntax import FunctionDecl, PredicateDecl, WeightedFormula


@dataclass
class MLN:
    """A Markov logic network as read from ``.mln`` files.

    ``types`` maps each type to its enumerated constants, or to ``None`` when the
    type is not enumerated (its constants are then those that appear in its
    argument positions, collected in ``type_constants``). ``formula_types[i]``
    maps each variable of formula ``i`` to its type.
    """

    types: dict[str, tuple[str, ...] | None] = field(default_factory=dict)
    type_constants: dict[str, list[str]] = field(default_factory=dict)
    predicates: dict[str, PredicateDecl] = field(default_factory=dict)
    functions: dict[str, FunctionDecl] = field(default_factory=dict)
    formulas: list[WeightedFormula] = field(default_factory=list)
    formula_types: list[dict[str, str]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)
    _constant_sets: dict[str, set[str]] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    # ----------------------------------------------------------- look-ups
    def predicate(self, name: str, location: SourceLocation | None = None) -> PredicateDecl:
        """Return the declaration of ``name`` (or ``Name/arity``); raise with a suggestion."""
        base, _, arity = name.partition("/")
        decl = self.predicates.get(base)
        if decl is None:
            raise MLNDeclarationError(
                f"undeclared predicate '{base}'", location, suggestion=self.suggest(base)
            )
        if arity and arity.isdigit() and int(arity) != decl.arity:
            raise MLNDeclarationError(
                f"predicate '{base}' has arity {decl.arity}, not {arity}",
                location,
                suggestion=f"did you mean `{decl.signature}`?",
            )
        return decl

    def formula_location(self, index: int) -> SourceLocation | None:
        """Where formula ``index`` was written (None for added clauses)."""
        if 0 <= index < len(self.formulas):
            return self.formulas[index].location
        return None

    def suggest(self, name: str) -> str | None:
        """Return "did you mean ..." text for a misspelt predicate name, if one is close."""
        names = list(self.predicates)
        lowered = {n.lower(): n for n in names}
        if name.lower() in lowered:
            close = [lowered[name.lower()]]
        else:
            close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
        if not close:
            return None
        return f"did you mean `{self.predicates[close[0]].signature}`?"

    def add_constant(self, type_name: str, constant: str, location: SourceLocation | None) -> None:
        """Record that ``constant`` is of ``type_name``; reject it where the type is enumerated."""
        if type_name not in self.types:
            self.types[type_name] = None
        enumerated = self.types[type_name]
        if enumerated is not None:
            if constant not in enumerated:
                shown = ", ".join(enumerated[:6]) + (", ..." if len(enumerated) > 6 else "")
                raise MLNTypeError(
                    f"constant '{constant}' is not of type '{type_name}'",
                    location,
                    suggestion=f"'{type_name}' is enumerated as {{{shown}}}",
                )
            return
        consts = self.type_constants.setdefault(type_name, [])
        # A set beside the list keeps a model naming n constants linear, not quadratic.
        seen = self._constant_sets.get(type_name)
        if seen is None or len(seen) != len(consts):
            seen = self._constant_sets[type_name] = set(consts)
        if constant not in seen:
            consts.append(constant)
            seen.add(constant)


@dataclass
class Domains:
    """The constants of every type, given a model and its evidence.

    Constants are numbered globally (``constant_names[i]``); ``of_type[t]`` holds
    the ids of type ``t``'s constants in a fixed order (enumeration order, then
    order of appearance), which the grounder uses for its atom numbering.
    """

    constant_names: list[str] = field(default_factory=list)
    constant_ids: dict[str, int] = field(default_factory=dict)
    of_type: dict[str, list[int]] = field(default_factory=dict)

    def intern(self, name: str) -> int:
        """Return the id of constant ``name``, numbering it if new."""
        cid = self.constant_ids.get(name)
        if cid is None:
            cid = len(self.constant_names)
            self.constant_ids[name] = cid
            self.constant_names.append(name)
        return cid

    def add(self, type_name: str, name: str) -> int:
        """Add constant ``name`` to ``type_name`` (idempotent); return its id."""
        cid = self.intern(name)
        members = self.of_type.setdefault(type_name, [])
        if cid not in self._member_sets.setdefault(type_name, set()):
            members.append(cid)
            self._member_sets[type_name].add(cid)
        return cid

    def constants(self, type_name: str) -> list[str]:
        """Return the constant names of a type."""
        return [self.constant_names[c] for c in self.of_type.get(type_name, [])]

    def __post_init__(self) -> None:
        self._member_sets: dict[str, set[int]] = {t: set(ids) for t, ids in self.of_type.items()}

    @classmethod
    def build(cls, mln: MLN, databases: Iterable[Database] = ()) -> Domains:
        """Collect the constants of every type from the model and from databases."""
        d = cls()
        for t, enum in mln.types.items():
            d.of_type.setdefault(t, [])
            for c in enum or ():
                d.add(t, c)
        for t, consts in mln.type_constants.items():
            for c in consts:
                d.add(t, c)
        for db in databases:
            d._add_atoms_constants(mln, db)
            for ty, consts in db.type_constants.items():
                for c in consts:
                    d.add(ty, c)
            for t, c in _function_constants(mln, db):
                d.add(t, c)
        return d

    def _add_atoms_constants(self, mln: MLN, db: Database) -> None:
        """``add`` every argument of every atom of ``db``, in order (``typed_constants``'s).

        The same numbering as one ``add`` per argument, with the common case (a
        constant its type already holds: nearly every argument of a database)
        one set look-up; ``add`` cost a microsecond per argument, and a
        database of 20,000 atoms has 50,000 arguments.
        """
        names_of: dict[str, set[str]] = {}
        for t, ids in self.of_type.items():
            names_of[t] = {self.constant_names[c] for c in ids}
        add = self.add
        for pred, table in db.atoms.items():
            decl = mln.predicates.get(pred)
            if decl is None:
                continue
            types = decl.arg_types
            known = [names_of.setdefault(t, set()) for t in types]
            n = min(map(len, table), default=0)  # zip's reach into short rows
            if n == len(types) and all(
                known[i].issuperset(map(itemgetter(i), table)) for i in range(n)
            ):
                continue  # nothing new in this table (one pass per column, in C)
            for args in table:
                for c, seen, t in zip(args, known, types, strict=False):
                    if c not in seen:
                        add(t, c)
                        seen.add(c)


def typed_constants(mln: MLN, db: Database) -> Iterator[tuple[str, str]]:
    """Yield ``(type, constant)`` for every constant of ``db``, by the argument types it fills."""
    for pred, table in db.atoms.items():
        decl = mln.predicates.get(pred)
        if decl is None:
            continue
        for args in table:
            yield from zip(decl.arg_types, args, strict=False)
    for ty, consts in db.type_constants.items():
        for c in consts:
            yield ty, c
    yield from _function_constants(mln, db)


def _function_constants(mln: MLN, db: Database) -> Iterator[tuple[str, str]]:
    for fname, table in db.functions.items():
        fd = mln.functions.get(fname)
        if fd is None:
            continue
        for args, val in table.items():
            yield from zip(fd.arg_types, args, strict=False)
            yield fd.return_type, val
