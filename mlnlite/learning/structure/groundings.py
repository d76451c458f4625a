"""The groundings of a clause that the pseudo-likelihood sees, grown one literal at a time.

Flipping one atom changes whether a grounding is satisfied only when the
grounding has no true literal (flipping any of its atoms satisfies it) or
exactly one (flipping that literal's atom violates it). So a clause's column of
the move matrix ``D`` (:mod:`mlnlite.learning.pll`) needs only two kinds of
groundings, kept as binding tables (one column of type positions per variable,
one weight per row):

* ``t0``: every literal false;
* ``t1[j]``: literal ``j`` true and every other literal false (kept for the
  literals of non-evidence predicates only, whose atoms are moves).

Both are conjunctive queries over the observed world, and adding a literal
``L`` to a clause refines them without looking at the other literals again:
``t0' = t0`` with ``L`` false, ``t1'[j] = t1[j]`` with ``L`` false, and
``t1'[L] = t0`` with ``L`` true. New variables of ``L`` are bound by joining with
the true atoms of its predicate (when ``L`` must be false and is negative, or
true and positive), or by expanding their domains otherwise. An expansion that
would exceed ``budget`` rows is replaced by ``m`` tuples per row, drawn
uniformly with replacement from the domains, each weighted by ``N / m``: each
row's contribution to an atom's count is then an average of ``m`` independent
terms in ``[0, N]``, and by Hoeffding's inequality it is within ``epsilon N`` of the exact
contribution with probability at least ``1 - delta`` when
``m >= ln(2 / delta) / (2 epsilon^2)`` (Alchemy's ``-delta 0.05 -epsilon 0.2``
give ``m = 47``). A row that is already one of the ``m`` samples of an earlier
expansion draws one tuple (weighted ``N``) at a later sampled expansion, so every
row of the table before the first sampled step keeps ``m`` independent samples of
the joint bindings of all sampled variables: the same bound, with ``N`` their
joint number, and ``m`` rather than ``m^2`` rows per row. While a candidate is
scored, a table that would exceed ``row_cap`` rows raises
:class:`TooManyRowsError` before it is built.

Two literals of one predicate can ground to the same atom. A grounding with
literal ``j`` true and another literal ``L`` of the same sign on the same atom
has one true literal once duplicates merge, so ``t1[j]`` also takes the rows of
``t1[j]`` where ``L`` unifies with ``j``; one of the opposite sign makes it a
tautology, so such rows are dropped. Clauses are grounded from the empty clause
(one row, no variable) by the same step; a candidate is its parent's tables plus
one step. A literal of an evidence predicate whose new variables nothing
later uses (typically the literal just added) is not expanded at all: each row
is weighted by how many bindings of those variables make the literal false,
counted exactly by the join with the true atoms (and the domain size for the
false ones).
"""

from __future__ import annotations

import math
import time
from collections.abc import Container
from dataclasses import dataclass, field

import numpy as np

from mlnlite.learning.structure.clauses import Clause, Lit
from mlnlite.learning.structure.kernels import (
    atom_has,
    atom_keys,
    atom_move_rows,
    atom_rows,
    column_nonzeros,
    matched_pairs,
    scatter_add,
    scatter_violated,
    truth_at,
)
from mlnlite.learning.structure.world import World

__all__ = [
    "Grounded", "Grounder", "Table", "TooManyRowsError", "column_from_rows", "hide_flags",
    "hideable", "samples_for",
]


def samples_for(epsilon: float, delta: float) -> int:
    """Return the tuples drawn per row for error ``epsilon`` with probability ``1 - delta``."""
    return max(1, math.ceil(math.log(2.0 / delta) / (2.0 * epsilon * epsilon)))


class TooManyRowsError(Exception):
    """A binding table would exceed the grounder's ``row_cap``."""


@dataclass
class Table:
    """Bindings of a clause's variables (positions in their types) in one database per row.

    ``db[i]`` is row ``i``'s database, ``cols[v][i]`` the position of variable ``v``
    within its type in that database, ``w[i]`` the row's weight (1, or the
    inverse sampling rate of a sampled expansion).
    """

    cols: dict[int, np.ndarray]
    db: np.ndarray
    w: np.ndarray
    s: np.ndarray | None = None  # per row: one of m samples of a sampled expansion (None: none)

    @property
    def n(self) -> int:
        """Number of rows."""
        return len(self.w)

    def take(self, idx: np.ndarray) -> Table:
        """Return the rows ``idx`` (indices or a boolean mask)."""
        if idx.dtype == np.bool_:  # the rows once, not the mask scanned again per column
            idx = np.flatnonzero(idx)
        s = None if self.s is None else self.s[idx]
        return Table({v: c[idx] for v, c in self.cols.items()}, self.db[idx], self.w[idx], s)

    def sample_flags(self) -> np.ndarray:
        """Return the per-row sample flags (all false when nothing was sampled)."""
        return np.zeros(self.n, dtype=bool) if self.s is None else self.s


def _concat(a: Table, b: Table) -> Table:
    if b.n == 0:
        return a
    if a.n == 0:
        return b
    s = None
    if a.s is not None or b.s is not None:
        s = np.concatenate([a.sample_flags(), b.sample_flags()])
    return Table(
        {v: np.concatenate([a.cols[v], b.cols[v]]) for v in a.cols},
        np.concatenate([a.db, b.db]),
        np.concatenate([a.w, b.w]),
        s,
    )


@dataclass
class Grounded:
    """The pseudo-likelihood-relevant groundings of one clause in every database."""

    clause: Clause
    t0: Table
    t1: dict[int, Table] = field(default_factory=dict)
    sampled: bool = False
    hidden_vars: frozenset[int] = frozenset()
    hidden_preds: frozenset[str] = frozenset()

    def extensible_by(self, lits: Clause) -> bool:
        """Whether ``lits`` can be added without a variable or atom this grounding summed out."""
        if not self.hidden_vars:
            return True
        used = {v for lit in lits for v in lit.variables()}
        return not (used & self.hidden_vars) and not (
            {lit.pred for lit in lits} & self.hidden_preds
        )

    @property
    def rows(self) -> int:
        """Total rows held (memory measure)."""
        return self.t0.n + sum(t.n for t in self.t1.values())


class Grounder:
    """Grounds clauses incrementally against the observed world.

    Parameters
    ----------
    world : World
        The observed training databases.
    arg_types : dict of str to tuple of str
        Each predicate's argument types.
    budget : float
        Largest number of rows an exact domain expansion may produce; beyond it
        the expansion is sampled (``inf``: never sample).
    n_samples : int
        Tuples drawn per row in a sampled expansion.
    rng : numpy.random.Generator
        For the samples.
    """

    def __init__(
        self,
        world: World,
        arg_types: dict[str, tuple[str, ...]],
        *,
        budget: float = np.inf,
        n_samples: int = 47,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.world = world
        self.arg_types = arg_types
        self.budget = budget
        self.n_samples = n_samples
        self.rng = rng or np.random.default_rng(0)
        self.query = set(world.query)
        self.row_cap = math.inf  # most rows of one binding table (TooManyRowsError beyond)
        # Largest table checked against row_cap, and sampled expansions drawn, so far: a
        # caller reusing a grounding checks it was built within its cap and without draws.
        self.peak_rows = 0
        self.n_sampled = 0
        self._key_plans: dict[Lit, tuple] = {}  # see _key_plan
        sizes = [int(s.max()) for s in world.type_size.values() if len(s)]
        self._radix = np.int64(max(sizes + [world.n_db, 1]) + 1)
        # Per literal shape and bound variables: the true atoms' side of the join.
        self._matches: dict[tuple[object, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    # ---------------------------------------------------------------- atoms
    def _arg(self, lit: Lit, p: int, t: Table) -> np.ndarray:
        a = lit.args[p]
        if isinstance(a, int):
            return t.cols[a]
        return self.world.position(self.arg_types[lit.pred][p], a)[t.db]

    def _key_plan(self, lit: Lit) -> tuple[np.ndarray, np.ndarray, tuple, np.ndarray]:
        """Return what :meth:`keys` needs of a literal beside the rows, made once per literal.

        Its predicate's bases and strides, per argument the constant's position per
        database (``None`` for a variable; the whole tuple ``None`` when every argument
        is a variable), and which arguments are constants.
        """
        key = lit  # its hash is kept; the plan does not depend on the sign
        plan = self._key_plans.get(key)
        if plan is None:
            types = self.arg_types[lit.pred]
            consts = tuple(
                self.world.position(types[p], a) if isinstance(a, str) else None
                for p, a in enumerate(lit.args)
            )
            by_db = np.array([c is not None for c in consts], dtype=bool)
            if not by_db.any():
                consts = None  # type: ignore[assignment]
            plan = (self.world.base[lit.pred], self.world.strides[lit.pred], consts, by_db)
            self._key_plans[key] = plan
        return plan

    def keys(self, lit: Lit, t: Table) -> np.ndarray:
        """Return the index of ``lit``'s atom in its truth array per row (``-1``: no such atom)."""
        if not lit.args:
            return self.world.base[lit.pred][t.db]
        base, strides, consts, by_db = self._key_plan(lit)
        return atom_keys(base, strides, t.db, self._key_args(lit, t, consts), by_db)

    @staticmethod
    def _key_args(lit: Lit, t: Table, consts: tuple | None) -> tuple:
        # A table's columns are int64 and contiguous (built by indexing); another dtype or
        # layout would only compile another specialisation of the kernel, not change it.
        cols = t.cols
        if consts is None:  # variables only (most literals)
            return tuple([cols[a] for a in lit.args])
        return tuple([cols[a] if c is None else c for a, c in zip(lit.args, consts, strict=True)])

    def _has(self, lit: Lit, t: Table, value: bool) -> np.ndarray:
        """Return per row whether ``lit``'s atom has ``value`` (no atom: false)."""
        if not lit.args:
            return self._values(lit, t) == value
        base, strides, consts, by_db = self._key_plan(lit)
        args = self._key_args(lit, t, consts)
        return atom_has(self.world.truth[lit.pred], base, strides, t.db, args, by_db, value)

    def _values(self, lit: Lit, t: Table) -> np.ndarray:
        return truth_at(self.world.truth[lit.pred], self.keys(lit, t))

    # --------------------------------------------------------------- binding
    def bind(self, t: Table, lit: Lit, value: bool) -> tuple[Table, bool]:
        """Return the rows of ``t`` (new variables bound) where ``lit``'s atom has ``value``.

        The second value tells whether an expansion was sampled.
        """
        new = [v for v in dict.fromkeys(lit.variables()) if v not in t.cols]
        if t.n == 0:
            cols = dict(t.cols)
            for v in new:
                cols[v] = np.zeros(0, dtype=np.int64)
            return Table(cols, t.db, t.w, t.s), False
        if not new:
            return t.take(self._has(lit, t, value)), False
        if value:
            return self._join_true(t, lit, new), False
        t2, sampled = self._expand(t, lit, new)
        return t2.take(self._has(lit, t2, False)), sampled

    def _match(
        self, t: Table, lit: Lit
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[int, int]]:
        """Match every row with the true atoms of ``lit``'s predicate agreeing with it.

        Returns the atoms' positions, the sort order of their join keys, and per row
        the range ``lo:hi`` of matching atoms in that order, and the first argument
        position of each variable.
        """
        first, bound, (atoms, order, rs) = self.match_plan(lit, t.cols)
        # Join on the database and the bound variables: one integer key per side.
        left = t.db
        for v, b in zip(first, bound, strict=True):
            if b:
                left = left * self._radix + t.cols[v]
        lo = np.searchsorted(rs, left, side="left")
        hi = np.searchsorted(rs, left, side="right")
        return atoms, order, lo, hi, first

    def match_plan(
        self, lit: Lit, bound_vars: Container[int]
    ) -> tuple[dict[int, int], tuple[bool, ...], tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Return how ``lit`` joins a table binding ``bound_vars``: see :meth:`_match`.

        ``(first, bound, side)``: the first argument position of each variable, whether
        each is bound, and :meth:`_match_side` (made once per literal shape).
        """
        first: dict[int, int] = {}
        shape: list[object] = []  # per argument: a constant, or the first position of its variable
        for p, a in enumerate(lit.args):
            if isinstance(a, str):
                shape.append(a)
            else:
                shape.append(first.setdefault(a, p))
        bound = tuple(v in bound_vars for v in first)
        key = (lit.pred, tuple(shape), bound)
        hit = self._matches.get(key)
        if hit is None:
            hit = self._matches[key] = self._match_side(lit, first, bound)
        return first, bound, hit

    def _match_side(
        self, lit: Lit, first: dict[int, int], bound: tuple[bool, ...]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``lit``'s true atoms fitting its constants and repeats, their key order, keys.

        It depends on the literal's shape and on which of its variables are bound
        only, not on the rows: every candidate with such a literal shares it.
        """
        atoms = self.world.true_pos[lit.pred]
        adb = self.world.true_db[lit.pred]
        keep = np.ones(len(atoms), dtype=bool)
        for p, a in enumerate(lit.args):
            if isinstance(a, str):
                keep &= atoms[:, p] == self.world.position(self.arg_types[lit.pred][p], a)[adb]
            elif first[a] != p:
                keep &= atoms[:, p] == atoms[:, first[a]]
        atoms, adb = atoms[keep], adb[keep]
        right = adb.copy()
        for v, b in zip(first, bound, strict=True):
            if b:
                right = right * self._radix + atoms[:, first[v]]
        order = np.argsort(right, kind="stable")
        return atoms, order, right[order]

    def _join_true(self, t: Table, lit: Lit, new: list[int]) -> Table:
        atoms, order, lo, hi, first = self._match(t, lit)
        total = int((hi - lo).sum())
        self._check_rows(total, lit)
        li, ri = matched_pairs(order, lo, hi, total)
        cols = {v: c[li] for v, c in t.cols.items()}
        for v in new:
            cols[v] = atoms[ri, first[v]]
        return Table(cols, t.db[li], t.w[li], None if t.s is None else t.s[li])

    def _sum_out(self, t: Table, lit: Lit, new: list[int], value: bool) -> Table:
        """Rows of ``t`` weighted by how many bindings of ``new`` give ``lit``'s atom ``value``.

        Exact and without enumerating the bindings: the true ones are counted by
        the join, the false ones are the rest of the domain product.
        """
        _, _, lo, hi, _ = self._match(t, lit)
        count = (hi - lo).astype(np.float64)
        if not value:
            types = self.arg_types[lit.pred]
            var_type = {a: types[p] for p, a in enumerate(lit.args) if isinstance(a, int)}
            N = np.ones(t.n)
            for v in new:
                N *= self.world.type_size[var_type[v]][t.db]
            count = N - count
        keep = np.flatnonzero(count > 0)  # (see Table.take)
        s = None if t.s is None else t.s[keep]
        return Table({v: c[keep] for v, c in t.cols.items()}, t.db[keep], (t.w * count)[keep], s)

    def _expand(self, t: Table, lit: Lit, new: list[int]) -> tuple[Table, bool]:
        types = self.arg_types[lit.pred]
        var_type = {a: types[p] for p, a in enumerate(lit.args) if isinstance(a, int)}
        sizes = [self.world.type_size[var_type[v]][t.db] for v in new]  # per row
        N = np.ones(t.n, dtype=np.int64)
        for s in sizes:
            N *= s
        total = int(N.sum())
        m = self.n_samples
        exact = total <= self.budget or int(N.max()) <= m
        self._check_rows(total if exact else int(np.where(t.sample_flags(), 1, m).sum()), lit)
        if exact:
            # Exact: row i repeated N[i] times, its tuples in mixed radix.
            li = np.repeat(np.arange(t.n), N)
            idx = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(N) - N, N)
            pos = {}
            for v, s in reversed(list(zip(new, sizes, strict=True))):
                sr = s[li]
                pos[v] = idx % np.maximum(sr, 1)
                idx = idx // np.maximum(sr, 1)
            w, sampled = t.w[li], False
            s_rows = None if t.s is None else t.s[li]
        else:
            # Sampled: m tuples per row, uniform with replacement, weighted N/m. A row
            # that is itself one of the m samples of an earlier expansion draws one
            # tuple, weighted N: each original row then keeps m independent samples of
            # the joint bindings of every sampled variable, so the bound is the same
            # and the rows do not multiply by m at every sampled step.
            draws = np.where(t.sample_flags(), 1, m)
            self.n_sampled += 1
            li = np.repeat(np.arange(t.n), draws)
            pos = {
                v: np.floor(self.rng.random(len(li)) * s[li]).astype(np.int64)
                for v, s in zip(new, sizes, strict=True)
            }
            w, sampled = t.w[li] * (N[li] / draws[li]), True
            s_rows = np.ones(len(li), dtype=bool)
        cols = {v: c[li] for v, c in t.cols.items()}
        cols.update(pos)
        return Table(cols, t.db[li], w, s_rows), sampled

    def _check_rows(self, rows: int, lit: Lit) -> None:
        self.peak_rows = max(self.peak_rows, rows)
        if rows > self.row_cap:
            raise TooManyRowsError(
                f"binding {lit.pred} would make a table of {rows:,} rows "
                f"(more than {self.row_cap:,.0f})"
            )

    def _unify(self, t: Table, lit: Lit, target: Lit) -> Table:
        """Rows of ``t`` extended so that ``lit``'s atom equals ``target``'s (bound) atom."""
        cols = dict(t.cols)
        keep = np.ones(t.n, dtype=bool)
        for p, a in enumerate(lit.args):
            val = self._arg(target, p, t)
            if isinstance(a, int) and a not in cols:
                cols[a] = val
            else:
                keep &= self._arg(lit, p, Table(cols, t.db, t.w)) == val
        return Table(cols, t.db, t.w, t.s).take(keep)

    def _same_atom(self, t: Table, a: Lit, b: Lit) -> np.ndarray:
        ka, kb = self.keys(a, t), self.keys(b, t)
        return (ka == kb) & (ka >= 0)

    # ---------------------------------------------------------------- clauses
    def empty(self) -> Grounded:
        """Return the groundings of the empty clause: one row, no variable, never true."""
        n = self.world.n_db
        return Grounded((), Table({}, np.arange(n, dtype=np.int64), np.ones(n)))

    def extend(self, g: Grounded, lit: Lit, *, hide: bool = False) -> Grounded:
        """Return the groundings of ``g.clause + (lit,)`` from those of ``g.clause``.

        With ``hide`` (see :func:`hideable`) the literal's new variables are summed
        out: rows are weighted by their number of bindings instead of repeated.
        """
        clause = g.clause
        if hide:
            new = [v for v in dict.fromkeys(lit.variables()) if v not in g.t0.cols]
            t1 = {j: self._sum_out(tj, lit, new, not lit.positive) for j, tj in g.t1.items()}
            return Grounded(
                clause + (lit,),
                self._sum_out(g.t0, lit, new, not lit.positive),
                t1,
                g.sampled,
                g.hidden_vars | frozenset(new),
                g.hidden_preds | {lit.pred},
            )
        t0, s0 = self.bind(g.t0, lit, not lit.positive)
        sampled = g.sampled or s0
        t1: dict[int, Table] = {}
        for j, tj in g.t1.items():
            lj = clause[j]
            a, s = self.bind(tj, lit, not lit.positive)
            sampled |= s
            if lj.pred == lit.pred:
                if lj.positive != lit.positive:
                    a = a.take(~self._same_atom(a, lit, lj))  # tautologies
                else:
                    a = _concat(a, self._unify(tj, lit, lj))  # duplicates merge
            t1[j] = a
        if lit.pred in self.query:
            c, s = self.bind(g.t0, lit, lit.positive)
            sampled |= s
            for lj in clause:
                if lj.pred == lit.pred and lj.positive != lit.positive:
                    c = c.take(~self._same_atom(c, lit, lj))
            t1[len(clause)] = c
        return Grounded(clause + (lit,), t0, t1, sampled, g.hidden_vars, g.hidden_preds)

    def ground(
        self, clause: Clause, start: Grounded | None = None, deadline: float = math.inf
    ) -> Grounded:
        """Ground a clause from the empty clause, or extend ``start`` (a prefix) to it.

        Raises
        ------
        TimeoutError
            When ``time.perf_counter()`` passes ``deadline`` between two steps.
        """
        g = start or self.empty()
        for i in range(len(g.clause), len(clause)):
            if time.perf_counter() > deadline:
                raise TimeoutError("time limit reached while grounding a candidate")
            g = self.extend(g, clause[i], hide=hideable(clause, i, self.query))
        return g

    # ---------------------------------------------------------------- counts
    def column(self, g: Grounded) -> tuple[np.ndarray, np.ndarray]:
        """Return the clause's count changes ``(gain, loss)`` per move row of this world.

        ``gain[r]`` counts groundings that flipping atom ``r`` violates (its
        literal is the only true one), ``loss[r]`` violated groundings it would
        satisfy; the column of ``D`` is ``gain - loss``.
        """
        n = self.world.n_rows
        plus = np.zeros(n)
        minus = np.zeros(n)
        qlits = [lit for lit in g.clause if lit.pred in self.query]
        if qlits and g.t0.n:
            rows = np.stack([self._rows(lit, g.t0) for lit in qlits], axis=1)
            scatter_violated(rows, g.t0.w, minus)
            minus = -minus
        for j, tj in g.t1.items():
            lit = g.clause[j]
            if tj.n == 0:
                continue
            scatter_add(self._rows(lit, tj), tj.w, plus)
        return plus, minus

    def column_nonzeros(
        self, g: Grounded, ptr: np.ndarray, atoms: np.ndarray, blocks: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return the non-zeros of :meth:`column`'s ``gain - loss`` (rows int32, values).

        With ``blocks`` the counts are first summed per move (the 0/1 moves matrix of
        CSR structure ``ptr``, ``atoms``), as ``Scorer.parts`` does. One compiled call
        (:func:`~mlnlite.learning.structure.kernels.column_nonzeros`), the same floats.
        """
        qlits = [lit for lit in g.clause if lit.pred in self.query]
        violated = [self._rows(lit, g.t0) for lit in qlits] if qlits and g.t0.n else []
        parts = [(self._rows(g.clause[j], tj), tj.w) for j, tj in g.t1.items() if tj.n]
        return column_from_rows(
            self.world.n_rows, violated, g.t0.w, parts, ptr, atoms, blocks
        )  # fmt: skip

    def _rows(self, lit: Lit, t: Table) -> np.ndarray:
        """Return the move row of ``lit``'s (non-evidence) atom per row of ``t``, ``-1`` if none."""
        row_base = self.world.row_base[lit.pred]
        if not lit.args:
            return atom_rows(self.keys(lit, t), self.world.base[lit.pred], row_base, t.db)
        base, strides, consts, by_db = self._key_plan(lit)
        args = self._key_args(lit, t, consts)
        return atom_move_rows(base, strides, t.db, args, by_db, row_base)


_NO_ROWS0 = np.zeros((0, 1), dtype=np.int64)
_NO_ROWS1 = np.zeros(0, dtype=np.int64)
_NO_W = np.zeros(0)


def column_from_rows(
    n_rows: int,
    violated: list[np.ndarray],
    w0: np.ndarray,
    parts: list[tuple[np.ndarray, np.ndarray]],
    ptr: np.ndarray,
    atoms: np.ndarray,
    blocks: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """Return a column's non-zeros from its groundings' move rows (one compiled call).

    ``violated``: per query literal, its move row in each violated grounding (``t0``,
    weights ``w0``); empty where there is none. ``parts``: per literal with groundings
    in ``t1``, the move rows and the weights of those groundings. Shared by
    :meth:`Grounder.column_nonzeros` and the flat groundings' ``column``.
    """
    if violated:
        # one literal: a view (np.stack's checks cost more than the rows)
        rows0 = violated[0].reshape(-1, 1) if len(violated) == 1 else np.stack(violated, axis=1)
    else:
        rows0, w0 = _NO_ROWS0, _NO_W
    if len(parts) == 1:
        rows1, w1 = parts[0]
    elif parts:
        rows1 = np.concatenate([r for r, _ in parts])
        w1 = np.concatenate([w for _, w in parts])
    else:
        rows1, w1 = _NO_ROWS1, _NO_W
    return column_nonzeros(n_rows, rows0, w0, bool(violated), rows1, w1, ptr, atoms, blocks)


def hide_flags(clause: Clause, query: set[str], start: int = 0) -> tuple[bool, ...]:
    """Return :func:`hideable` for literals ``start, start + 1, ...`` of ``clause``, in one pass.

    A candidate extends a kept prefix by one or two literals: the variables after
    each are looked up in the few literals that follow, not collected for all.
    """
    before: set[int] = set()
    for other in clause[:start]:
        before.update(other.variables())
    out = []
    for i in range(start, len(clause)):
        lit = clause[i]
        vs = lit.variables()
        hide = False
        if lit.pred not in query:
            new = set(vs).difference(before)
            if new:
                hide = all(new.isdisjoint(other.variables()) for other in clause[i + 1 :])
        out.append(hide)
        before.update(vs)
    return tuple(out)


def hideable(clause: Clause, i: int, query: set[str]) -> bool:
    """Whether literal ``i``'s new variables can be summed out when grounding ``clause``.

    They can when nothing after it uses them and the literal is of an evidence
    predicate: its atoms are no moves, so only its truth value under each binding
    matters, which the join with the true atoms counts exactly even when another
    literal of the clause has the same predicate (and, for some binding, the same
    atom: both then read the same observed value).
    """
    lit = clause[i]
    if lit.pred in query:
        return False
    before = {v for other in clause[:i] for v in other.variables()}
    new = set(lit.variables()) - before
    if not new:
        return False
    after = {v for other in clause[i + 1 :] for v in other.variables()}
    return not (new & after)
