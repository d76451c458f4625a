"""The search operators of Kok and Domingos (2005): add a literal, remove one, flip a sign.

Besides, a lookahead of the add operator: add a literal with new variables and one
that links them back, in one step (:func:`add_linked_pair`).

Every operator returns clauses in *ordered* form: an added literal goes last, so
the candidate's groundings are its parent's plus one step
(:mod:`mlnlite.learning.structure.groundings`). Results are well typed by
construction (a variable is only reused at its own type), never contain a
literal twice or a literal and its negation, and respect the limits on
variables and literals. An added literal shares at least one variable with the
clause when the clause has any (a zero-arity literal, which has none, may always
be added, and a clause of zero-arity literals only, such as ``Pickup``, takes any
literal); removing a literal must leave a clause whose literals stay linked by
shared variables (:func:`~mlnlite.learning.structure.clauses.is_connected`).
One exception, off by default: with ``unlinked=True`` a linked pair may start
with a negative evidence literal that shares no variable with the clause (its
second literal links back to the pair's own new variables), a condition on the
world rather than on the clause's bindings (see :func:`add_linked_pair`).

``blocks`` names the non-evidence predicates with a ``!`` block and their block
argument positions. A literal of such a predicate is not added when another
literal of it has different terms at those positions
(:func:`block_conflict`): such a clause only restates the block or compares two
of its atoms, and a block move (which flips two atoms) could change one of its
groundings twice, which the scorer's per-atom counts do not price.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Mapping, Sequence

from mlnlite.learning.structure.clauses import Clause, Lit, is_connected, variable_types
from mlnlite.logic.model import MLN

__all__ = [
    "add_literal",
    "add_linked_pair",
    "block_conflict",
    "remove_literal",
    "flip_sign",
    "refinements",
]

Blocks = Mapping[str, tuple[int, ...]]


def block_conflict(clause: Clause, blocks: Blocks) -> bool:
    """Whether two literals of a block predicate can bind two atoms of one block.

    They can unless their terms at the block positions are the same (then two
    atoms of one block, which agree off the block positions, are one atom).
    """
    seen: dict[str, tuple] = {}
    for lit in clause:
        pos = blocks.get(lit.pred)
        if pos is None:
            continue
        key = tuple(lit.args[i] for i in pos)
        if seen.setdefault(lit.pred, key) != key:
            return True
    return False


def _next_var(clause: Clause) -> int:
    vs = [v for lit in clause for v in lit.variables()]
    return max(vs) + 1 if vs else 0


def add_literal(
    clause: Clause,
    mln: MLN,
    predicates: Sequence[str],
    max_vars: int,
    max_literals: int,
    blocks: Blocks | None = None,
) -> Iterator[Clause]:
    """Yield ``clause`` plus one literal of each predicate, sign and argument choice."""
    if len(clause) >= max_literals:
        return
    types = variable_types(clause, mln) or {}
    # A literal on an atom the clause has, of either sign, is not added (a repeat or a
    # tautology): looked up by predicate and arguments, before any literal is made.
    used = {(lit.pred, lit.args) for lit in clause}
    n_now = len(types)
    fresh0 = _next_var(clause)
    for pred in predicates:
        arg_types = mln.predicates[pred].arg_types
        choices = [[v for v, t in types.items() if t == ty] + [None] for ty in arg_types]
        for combo in itertools.product(*choices):
            n_new = sum(c is None for c in combo)
            if n_now + n_new > max_vars:
                continue
            if types and arg_types and n_new == len(arg_types):
                continue  # must share a variable with the clause (when it has any)
            fresh = iter(range(fresh0, fresh0 + n_new))
            args = tuple(next(fresh) if c is None else c for c in combo)
            yield from _both_signs(clause, pred, args, used, blocks)


def _both_signs(
    clause: Clause, pred: str, args: tuple, used: set[tuple], blocks: Blocks | None
) -> tuple[Clause, ...]:
    """Return ``clause`` plus the literal on ``pred(args)``, positive then negative.

    Empty where the atom breaks a block's functional argument or the clause has it
    already (``used``: its literals' predicates and arguments).
    """
    if blocks and pred in blocks and block_conflict(clause + (Lit(pred, True, args),), blocks):
        return ()
    if (pred, args) in used:
        return ()
    return clause + (Lit(pred, True, args),), clause + (Lit(pred, False, args),)


def add_linked_pair(
    clause: Clause,
    mln: MLN,
    predicates: Sequence[str],
    first_predicates: Sequence[str],
    max_vars: int,
    max_literals: int,
    blocks: Blocks | None = None,
    unlinked: bool = False,
) -> Iterator[Clause]:
    """Yield ``clause`` plus two literals: one with new variables, one that links them back.

    The first literal is a negative literal of one of ``first_predicates`` (the
    evidence predicates) that introduces at least one new variable; the second
    uses one of those and introduces none. Alone, the first literal only counts,
    per binding of the clause, how many values of its new variables make its atom
    true, which rarely tells anything; its gain shows only once a second literal
    says something about those values: ``Goto(a1) v !colorequal(a1, a2)`` is
    nearly useless, ``Goto(a1) v !colorequal(a1, a2) v !Carrying(a2)`` is the
    Sorter's colour-match rule. This is the plateau that relational pathfinding
    (Richards and Mooney 1992) crosses by following paths of true atoms; here the
    path has one step, a negative literal (a condition ``R(x, y)`` of the rule,
    its new variables bound by the true atoms of ``R`` only, so the pair is
    cheap to count), and adding both literals at once is a one-step lookahead of
    the add operator.

    With ``unlinked=True`` the first literal may also share no variable with the
    clause (all its arguments new): the pair is then a condition on the world,
    linked to it through the evidence atoms of the first literal rather than to
    the clause's variables. ``!Goto(a1) v !Botat(a2) v !isObject(a2)`` ("at an
    object: go nowhere") is such a clause; the connected-clause rule of Kok and
    Domingos never builds it. Its groundings are the clause's bindings crossed
    with the true atoms of the first literal (cheap when they are few, as a
    robot's position is).
    """
    if len(clause) + 2 > max_literals:
        return
    first = set(first_predicates)
    before = {v for lit in clause for v in lit.variables()}
    firsts = add_literal(clause, mln, [p for p in predicates if p in first], max_vars,
                         max_literals, blocks)  # fmt: skip
    if unlinked and before:
        firsts = itertools.chain(
            firsts, _add_unlinked(clause, mln, [p for p in predicates if p in first], max_vars)
        )
    for c1 in firsts:
        new = set(c1[-1].variables()) - before
        if not new or c1[-1].positive:
            continue
        yield from _linking(c1, mln, predicates, new, max_literals, blocks)


def _linking(
    c1: Clause,
    mln: MLN,
    predicates: Sequence[str],
    new: set[int],
    max_literals: int,
    blocks: Blocks | None,
) -> Iterator[Clause]:
    """Yield what ``add_literal(c1, ...)`` yields whose literal uses ``new`` and adds no variable.

    In ``add_literal``'s order: its argument choices without the fresh variable,
    in the same product order, keeping those with a variable of ``new`` (a linked
    pair's second literal). Made directly: ``add_literal`` then filtering made
    every literal with fresh variables first, most of a linked pair's cost.
    """
    if len(c1) >= max_literals:
        return
    types = variable_types(c1, mln) or {}
    used = {(lit.pred, lit.args) for lit in c1}
    of_type: dict[str, list[int]] = {}  # the variables of each type, in the clause's order
    for v, t in types.items():
        of_type.setdefault(t, []).append(v)
    for pred in predicates:
        arg_types = mln.predicates[pred].arg_types
        choices = [of_type.get(ty, []) for ty in arg_types]
        for args in itertools.product(*choices):
            if not new.isdisjoint(args):
                yield from _both_signs(c1, pred, args, used, blocks)


def _add_unlinked(
    clause: Clause, mln: MLN, predicates: Sequence[str], max_vars: int
) -> Iterator[Clause]:
    """Yield ``clause`` plus one negative literal with new variables only (one per argument)."""
    n_now = len(variable_types(clause, mln) or {})
    fresh0 = _next_var(clause)
    used = set(clause)
    for pred in predicates:
        arity = len(mln.predicates[pred].arg_types)
        if arity == 0 or n_now + arity > max_vars:
            continue
        lit = Lit(pred, False, tuple(range(fresh0, fresh0 + arity)))
        if lit not in used and lit.negated() not in used:
            yield clause + (lit,)


def remove_literal(clause: Clause) -> Iterator[Clause]:
    """Yield ``clause`` without each of its literals (when something linked is left)."""
    if len(clause) < 2:
        return
    for i in range(len(clause)):
        rest = clause[:i] + clause[i + 1 :]
        if is_connected(rest):
            yield rest


def flip_sign(clause: Clause) -> Iterator[Clause]:
    """Yield ``clause`` with each literal's sign flipped (the flipped literal last)."""
    for i, lit in enumerate(clause):
        yield clause[:i] + clause[i + 1 :] + (lit.negated(),)


def refinements(
    clause: Clause,
    mln: MLN,
    predicates: Sequence[str],
    *,
    max_vars: int,
    max_literals: int,
    flips: bool = True,
    removals: bool = True,
    pair_predicates: Sequence[str] = (),
    blocks: Blocks | None = None,
    unlinked_pairs: bool = False,
) -> Iterator[tuple[str, Clause]]:
    """Yield ``(operator, candidate)`` for every operator applied to ``clause``.

    With ``pair_predicates`` (the evidence predicates) the linked pairs of
    :func:`add_linked_pair` are yielded too, as operator ``"add2"``; with
    ``unlinked_pairs`` also those whose first literal shares no variable with
    the clause. ``blocks``: see the module docstring.
    """
    for c in add_literal(clause, mln, predicates, max_vars, max_literals, blocks):
        yield "add", c
    if pair_predicates:
        for c in add_linked_pair(clause, mln, predicates, pair_predicates, max_vars,
                                 max_literals, blocks, unlinked_pairs):  # fmt: skip
            yield "add2", c
    if removals:
        for c in remove_literal(clause):
            yield "remove", c
    if flips:
        for c in flip_sign(clause):
            yield "flip", c
