"""The syntax tree of Markov logic formulas.

Terms are variables, constants and function applications (user functions and
the internal arithmetic functions ``+ - * / %``, ``succ``, ``concat``).
Formulas are atoms (user predicates and the internal predicates ``=``, ``<``,
``>``, ``<=``, ``>=``, ``substr``), negation, conjunction, disjunction,
implication, equivalence and the two quantifiers. Every node is an immutable,
hashable dataclass, so formulas can be compared and deduplicated structurally.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mlnlite.errors import SourceLocation

# Internal predicates, by the canonical name mlnlite uses. Alchemy's long names
# map onto them so that ``greaterThan(x, y)`` and ``x > y`` are the same atom.
INTERNAL_PREDICATES = {"=": 2, "<": 2, ">": 2, "<=": 2, ">=": 2, "substr": 2}
INTERNAL_PREDICATE_ALIASES = {
    "greaterThan": ">",
    "lessThan": "<",
    "greaterThanEq": ">=",
    "lessThanEq": "<=",
    "substr": "substr",
}
# Internal functions (arity); ``+``/``-`` and friends also parse as infix operators.
INTERNAL_FUNCTIONS = {
    "+": 2,
    "-": 2,
    "*": 2,
    "/": 2,
    "%": 2,
    "succ": 1,
    "concat": 2,
}
INTERNAL_FUNCTION_ALIASES = {
    "plus": "+",
    "minus": "-",
    "times": "*",
    "dividedBy": "/",
    "mod": "%",
    "succ": "succ",
    "concat": "concat",
}


# ---------------------------------------------------------------- terms
@dataclass(frozen=True)
class Var:
    """A variable; ``per_constant`` marks Alchemy's ``+x`` (one formula per constant)."""

    name: str
    per_constant: bool = False

    def __str__(self) -> str:
        return ("+" if self.per_constant else "") + self.name


@dataclass(frozen=True)
class Const:
    """A constant: a name, a quoted string (quotes kept) or an integer, as written."""

    name: str

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class Func:
    """A function application ``f(t1, ..., tn)``; internal functions use their symbol."""

    name: str
    args: tuple[Term, ...]

    def __str__(self) -> str:
        if self.name in ("+", "-", "*", "/", "%") and len(self.args) == 2:
            return f"({self.args[0]} {self.name} {self.args[1]})"
        return f"{self.name}({', '.join(map(str, self.args))})"


Term = Var | Const | Func


# ---------------------------------------------------------------- formulas
@dataclass(frozen=True)
class Atom:
    """A predicate applied to terms; ``star`` is Alchemy's ``*`` (enumerate both signs)."""

    predicate: str
    args: tuple[Term, ...]
    star: bool = False

    @property
    def is_internal(self) -> bool:
        """Whether the predicate is evaluated at grounding rather than a ground atom."""
        return self.predicate in INTERNAL_PREDICATES

    def __str__(self) -> str:
        star = "*" if self.star else ""
        if self.predicate in ("=", "<", ">", "<=", ">="):
            return f"{star}{self.args[0]} {self.predicate} {self.args[1]}"
        if not self.args:
            return f"{star}{self.predicate}"
        return f"{star}{self.predicate}({', '.join(map(str, self.args))})"


@dataclass(frozen=True)
class Not:
    """Negation."""

    arg: Formula

    def __str__(self) -> str:
        inner = self.arg
        if isinstance(inner, Atom) and inner.predicate == "=":
            return f"{inner.args[0]} != {inner.args[1]}"
        if isinstance(inner, Atom) and inner.predicate not in INTERNAL_PREDICATES:
            return f"!{inner}"
        return f"!({inner})"


@dataclass(frozen=True)
class And:
    """Conjunction of two or more formulas."""

    args: tuple[Formula, ...]

    def __str__(self) -> str:
        return " ^ ".join(_wrap(a, And) for a in self.args)


@dataclass(frozen=True)
class Or:
    """Disjunction of two or more formulas."""

    args: tuple[Formula, ...]

    def __str__(self) -> str:
        return " v ".join(_wrap(a, Or) for a in self.args)


@dataclass(frozen=True)
class Implies:
    """``left => right``."""

    left: Formula
    right: Formula

    def __str__(self) -> str:
        return f"{_wrap(self.left, None)} => {_wrap(self.right, None)}"


@dataclass(frozen=True)
class Equiv:
    """``left <=> right``."""

    left: Formula
    right: Formula

    def __str__(self) -> str:
        return f"{_wrap(self.left, None)} <=> {_wrap(self.right, None)}"


@dataclass(frozen=True)
class Exists:
    """``EXIST v1, ..., vn body``."""

    variables: tuple[str, ...]
    body: Formula

    def __str__(self) -> str:
        return f"EXIST {','.join(self.variables)} ({self.body})"


@dataclass(frozen=True)
class Forall:
    """``FORALL v1, ..., vn body``."""

    variables: tuple[str, ...]
    body: Formula

    def __str__(self) -> str:
        return f"FORALL {','.join(self.variables)} ({self.body})"


Formula = Atom | Not | And | Or | Implies | Equiv | Exists | Forall


def _wrap(f: Formula, same: type | None) -> str:
    """Parenthesise ``f`` unless it binds tighter than its context (or is the same n-ary op)."""
    if isinstance(f, Atom) or (isinstance(f, Not) and isinstance(f.arg, Atom)):
        return str(f)
    if same is not None and isinstance(f, same):
        return str(f)
    return f"({f})"


# ---------------------------------------------------------------- declarations
@dataclass(frozen=True)
class PredicateDecl:
    """A predicate: its argument types and which arguments are ``!`` (blocks).

    ``closed_world`` is ``True`` for Tuffy's ``*`` prefix, ``None`` when the
    file says nothing (the default then depends on the query, as in Alchemy).
    """

    name: str
    arg_types: tuple[str, ...]
    block_args: tuple[int, ...] = ()
    closed_world: bool | None = None
    location: SourceLocation | None = field(default=None, compare=False)

    @property
    def arity(self) -> int:
        """Number of arguments."""
        return len(self.arg_types)

    @property
    def signature(self) -> str:
        """``Name/arity``, the LoMRF-style name."""
        return f"{self.name}/{self.arity}"

    def __str__(self) -> str:
        args = [t + ("!" if i in self.block_args else "") for i, t in enumerate(self.arg_types)]
        star = "*" if self.closed_world else ""
        return f"{star}{self.name}({', '.join(args)})"


@dataclass(frozen=True)
class FunctionDecl:
    """A user function ``ret name(arg types)``; its values come from evidence."""

    name: str
    return_type: str
    arg_types: tuple[str, ...]
    location: SourceLocation | None = field(default=None, compare=False)

    def __str__(self) -> str:
        return f"{self.return_type} {self.name}({', '.join(self.arg_types)})"


@dataclass(frozen=True)
class WeightedFormula:
    """A formula of the model with its weight.

    ``weight`` is ``None`` when the file gave none (to be learned; read as 0),
    ``hard`` for a formula ending in ``.``, ``fixed`` for Tuffy's ``@w`` or
    pracmln's ``#fixweight`` (not changed by learning).
    """

    formula: Formula
    weight: float | None
    hard: bool = False
    fixed: bool = False
    location: SourceLocation | None = field(default=None, compare=False)

    def __str__(self) -> str:
        if self.hard:
            return f"{self.formula}."
        w = 0.0 if self.weight is None else self.weight
        return f"{'@' if self.fixed else ''}{w:g} {self.formula}"


# ---------------------------------------------------------------- helpers
def term_variables(t: Term) -> list[Var]:
    """Return the variables of a term, in order of appearance."""
    if isinstance(t, Var):
        return [t]
    if isinstance(t, Func):
        return [v for a in t.args for v in term_variables(a)]
    return []


def atoms_of(f: Formula) -> list[Atom]:
    """Return the atoms of a formula, in order of appearance."""
    if isinstance(f, Atom):
        return [f]
    if isinstance(f, Not):
        return atoms_of(f.arg)
    if isinstance(f, And | Or):
        return [a for g in f.args for a in atoms_of(g)]
    if isinstance(f, Implies | Equiv):
        return atoms_of(f.left) + atoms_of(f.right)
    return atoms_of(f.body)


def free_variables(f: Formula) -> list[str]:
    """Return the free variable names of a formula, in order of first appearance."""
    seen: dict[str, None] = {}

    def walk(g: Formula, bound: frozenset[str]) -> None:
        if isinstance(g, Atom):
            for a in g.args:
                for v in term_variables(a):
                    if v.name not in bound:
                        seen.setdefault(v.name)
        elif isinstance(g, Not):
            walk(g.arg, bound)
        elif isinstance(g, And | Or):
            for h in g.args:
                walk(h, bound)
        elif isinstance(g, Implies | Equiv):
            walk(g.left, bound)
            walk(g.right, bound)
        else:
            walk(g.body, bound | set(g.variables))

    walk(f, frozenset())
    return list(seen)
