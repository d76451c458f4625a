"""Groundings as one flat table; most steps and the column by compiled calls returning rows.

:class:`~mlnlite.learning.structure.groundings.Grounded` keeps a clause's binding
tables (``t0`` and one ``t1`` per non-evidence literal) as dictionaries of numpy
columns, and :meth:`Grounder.extend` adds a literal with a dozen numpy calls per
table: with the Sorter's small worlds those calls, not the rows, were the search's
cost (session 11: ~100 us per candidate). :class:`FlatGrounded` holds the same
tables stacked as segments of one table (``V``: one row of type positions per
variable, ``db``, ``w``, the sample flags ``s``). :class:`FlatGrounder` takes these
steps with one call of a kernel of :mod:`~mlnlite.learning.structure.flat_kernels`
each, which returns the rows to keep (or to pair), in the numpy path's order (the
tests compare the tables):

* a literal whose variables are all bound (85% of the Sorter's steps): each segment
  keeps the rows where the literal is false, the literal's own ``t1`` table takes
  ``t0``'s rows where it is true, and tautologies are dropped (``extend_flat``);
* an evidence literal whose new variables are summed out (``sum_out_flat``) or,
  negated in the clause, joined with its true atoms (``join_flat``; each segment's
  size checked against the row cap before it is built).

The other steps (domain expansions, sampled ones among them, whose draws are then
numpy's; a non-evidence literal with new variables; duplicate merges) take the
numpy path on the tables. A kernel for every step was tried in session 12: it
compiled in 14-20 s, too long for a fresh worker; kernels that return indices
compile in about a second each. The column is ``flat_column`` (the numpy path's
count kernels, reading the flat table, or a step's rows before they are gathered).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from mlnlite.learning.structure.clauses import Clause, Lit
from mlnlite.learning.structure.flat_kernels import (
    extend_flat,
    flat_column,
    join_flat,
    sum_out_flat,
)
from mlnlite.learning.structure.groundings import Grounded, Grounder, Table

__all__ = ["FlatGrounded", "FlatGrounder", "PendingFlat"]


class FlatGrounded:
    """A clause's groundings (:class:`Grounded`'s tables) as segments of one table.

    Segment 0 is ``t0``; segment ``g >= 1`` is ``t1[seg_j[g - 1]]``, the table of
    the clause's ``g``-th non-evidence literal. ``seg_pred``, ``seg_positive`` and
    ``seg_args`` describe each segment's literal (segment 0: none) for the kernels.
    Bit ``v`` of ``mask`` is set when variable ``v`` is bound (row ``v`` of ``V``; the
    other rows mean nothing).
    """

    __slots__ = (
        "clause", "V", "db", "w", "s", "seg_ptr", "seg_j", "seg_pred", "seg_positive",
        "seg_args", "mask", "sampled", "hidden_vars", "hidden_preds", "var_bits",
    )  # fmt: skip

    def __init__(self, clause, V, db, w, s, seg_ptr, seg_j, seg_pred, seg_positive, seg_args,
                 mask, sampled, hidden_vars, hidden_preds) -> None:  # fmt: skip
        self.clause: Clause = clause
        self.V, self.db, self.w, self.s = V, db, w, s
        self.seg_ptr = seg_ptr
        self.seg_j: tuple[int, ...] = seg_j
        self.seg_pred, self.seg_positive, self.seg_args = seg_pred, seg_positive, seg_args
        self.mask = mask
        self.sampled: bool = sampled
        self.hidden_vars: frozenset[int] = hidden_vars
        self.hidden_preds: frozenset[str] = hidden_preds
        # Every variable of the clause, bound or summed out (bit v: variable v).
        self.var_bits: int = mask | _bits(hidden_vars) if hidden_vars else mask

    extensible_by = Grounded.extensible_by

    @property
    def rows(self) -> int:
        """Total rows held (memory measure), as :attr:`Grounded.rows`."""
        return len(self.w)

    def _table(self, g: int) -> Table:
        a, b = int(self.seg_ptr[g]), int(self.seg_ptr[g + 1])
        cols = {v: self.V[v, a:b] for v in range(self.V.shape[0]) if self.mask >> v & 1}
        s = self.s[a:b]
        return Table(cols, self.db[a:b], self.w[a:b], s if s.any() else None)

    @property
    def t0(self) -> Table:
        """The groundings with every literal false."""
        return self._table(0)

    @property
    def t1(self) -> dict[int, Table]:
        """Per non-evidence literal ``j``, the groundings with only literal ``j`` true."""
        return {j: self._table(g + 1) for g, j in enumerate(self.seg_j)}


class PendingFlat:
    """A flat step's groundings, gathered when first read.

    :meth:`FlatGrounder.extend_column` scores a candidate by its column; only the
    few candidates the search keeps have their groundings read (their refinements
    extend them), so the rows are gathered (:meth:`FlatGrounder._gather`) on the
    first read of anything but ``clause``, ``sampled`` and ``rows``.
    """

    __slots__ = ("_step", "_flat", "_segments", "clause", "sampled", "rows")

    def __init__(self, grounder, parent, lit, plan, src, ptr) -> None:  # fmt: skip
        self._step: tuple | None = (grounder, parent, lit, plan, src, ptr)
        self._flat: FlatGrounded | None = None
        self._segments = grounder._step_segments(parent, lit, plan)
        self.clause: Clause = parent.clause + (lit,)
        self.sampled: bool = parent.sampled
        self.rows: int = len(src)

    def segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the segments' literal arrays (predicate, sign, argument codes)."""
        return self._segments[1]

    def flat(self) -> FlatGrounded:
        """Return the groundings (gathered once)."""
        if self._flat is None:
            grounder, parent, lit, plan, src, ptr = self._step  # type: ignore[misc]
            self._flat = grounder._gather(parent, lit, plan, src, ptr, self._segments)
            self._step = None  # the parent is no longer held
        return self._flat

    def __getattr__(self, name: str) -> object:
        return getattr(self.flat(), name)


class FlatGrounder:
    """Extends :class:`FlatGrounded` groundings for a :class:`Grounder` (its world and rules)."""

    def __init__(self, grounder: Grounder) -> None:
        self.gr = gr = grounder
        world = gr.world
        preds = list(gr.arg_types)
        self.pred_id = {p: i for i, p in enumerate(preds)}
        self.max_arity = max([len(t) for t in gr.arg_types.values()] + [1])
        n_db, A = world.n_db, self.max_arity
        self.truth_off = np.zeros(len(preds), dtype=np.int64)
        parts, off = [], 0
        self.base = np.zeros((len(preds), n_db), dtype=np.int64)
        self.strides = np.zeros((len(preds), n_db, A), dtype=np.int64)
        self.pred_arity = np.array([len(gr.arg_types[p]) for p in preds], dtype=np.int64)
        self.row_base = np.zeros((len(preds), n_db), dtype=np.int64)  # moves: query atoms only
        for i, p in enumerate(preds):
            self.truth_off[i] = off
            parts.append(world.truth[p])
            off += len(world.truth[p])
            self.base[i] = world.base[p]
            k = len(gr.arg_types[p])
            self.strides[i, :, :k] = world.strides[p]
            if p in world.row_base:
                self.row_base[i] = world.row_base[p]
        self.truth = np.concatenate(parts) if parts else np.zeros(0, dtype=bool)
        self._const: dict[tuple[str, str], int] = {}
        self.cpos = np.zeros((0, n_db), dtype=np.int64)
        self._codes: dict[Lit, np.ndarray] = {}
        self._plans: dict[tuple, tuple | None] = {}
        self._segment_arrays: dict[tuple[Lit, ...], tuple] = {}  # see _segments
        self._bindings: dict[tuple, np.ndarray] = {}  # see _n_bindings
        self._join_plans: dict[tuple, tuple] = {}  # see _join_plan
        self._n_const = 0

    # ------------------------------------------------------------- literals
    def codes(self, lit: Lit) -> np.ndarray:
        """Return the literal's argument codes (see :mod:`flat_kernels`), padded to max arity."""
        out = self._codes.get(lit)
        if out is None:
            out = np.zeros(self.max_arity, dtype=np.int64)
            types = self.gr.arg_types[lit.pred]
            for p, a in enumerate(lit.args):
                if isinstance(a, str):
                    key = (types[p], a)
                    c = self._const.get(key)
                    if c is None:
                        c = self._const[key] = len(self._const)
                        self.cpos = np.vstack([self.cpos, self.gr.world.position(*key)[None]])
                    out[p] = -1 - c
                else:
                    out[p] = a
            self._codes[lit] = out
        return out

    def _plan(self, lit: Lit, mask: int) -> tuple | None:
        """Return the kernel's arguments for ``lit`` (None: it has unbound variables).

        ``mask``: bit ``v`` set when variable ``v`` is bound.
        """
        if any(not (mask >> v & 1) for v in lit.variables()):
            plan = None  # new variables: a join, an expansion or a sum (the numpy path)
        else:
            plan = (
                self.pred_id[lit.pred], lit.positive, self.codes(lit), len(lit.args),
                lit.pred in self.gr.query, self.truth, self.truth_off, self.base,
                self.strides, self.cpos,
            )  # fmt: skip
        self._plans[(lit, mask)] = plan
        return plan

    # ------------------------------------------------------------- groundings
    def empty(self) -> FlatGrounded:
        """Return the groundings of the empty clause: one row per database, no variable."""
        n = self.gr.world.n_db
        A = self.max_arity
        return FlatGrounded(
            (), np.zeros((0, n), dtype=np.int64), np.arange(n, dtype=np.int64), np.ones(n),
            np.zeros(n, dtype=bool), np.array([0, n], dtype=np.int64), (),
            np.full(1, -1, dtype=np.int64), np.zeros(1, dtype=bool),
            np.zeros((1, A), dtype=np.int64), 0, False,
            frozenset(), frozenset(),
        )  # fmt: skip

    def of(self, g: Grounded | FlatGrounded) -> FlatGrounded:
        """Return ``g`` as a :class:`FlatGrounded` (the same tables)."""
        if isinstance(g, FlatGrounded):
            return g
        if isinstance(g, PendingFlat):
            return g.flat()
        bits = 0
        for lit in g.clause:
            bits |= _lit_bits(lit)
        t0 = g.t0
        tabs = [t0, *g.t1.values()]
        mask = _bits(t0.cols)
        bounds = [0]
        for t in tabs:
            bounds.append(bounds[-1] + t.n)
        ptr = np.array(bounds, dtype=np.int64)
        V = np.zeros((bits.bit_length(), int(ptr[-1])), dtype=np.int64)
        if all(t.cols.keys() == t0.cols.keys() for t in tabs):  # every table binds the same
            for v in t0.cols:
                V[v] = np.concatenate([t.cols[v] for t in tabs]) if len(tabs) > 1 else t0.cols[v]
        else:
            for k, t in enumerate(tabs):
                for v, col in t.cols.items():
                    V[v, ptr[k] : ptr[k + 1]] = col
        seg_j = tuple(g.t1)
        return FlatGrounded(
            g.clause, V,
            np.concatenate([t.db for t in tabs]).astype(np.int64, copy=False),
            np.concatenate([t.w for t in tabs]).astype(np.float64, copy=False),
            np.concatenate([t.sample_flags() for t in tabs]),
            ptr, seg_j, *self._segments(g.clause, seg_j), mask,
            g.sampled, g.hidden_vars, g.hidden_preds,
        )  # fmt: skip

    def _segments(self, clause: Clause, seg_j: tuple[int, ...]) -> tuple:
        """Return the segments' literal arrays (predicate, sign, argument codes), shared."""
        key = tuple([clause[j] for j in seg_j])
        out = self._segment_arrays.get(key)
        if out is None:
            if len(self._segment_arrays) >= 20_000:
                self._segment_arrays.clear()
            A = self.max_arity
            preds = np.full(len(seg_j) + 1, -1, dtype=np.int64)
            pos = np.zeros(len(seg_j) + 1, dtype=bool)
            args = np.zeros((len(seg_j) + 1, A), dtype=np.int64)
            for g, lit in enumerate(key):
                preds[g + 1] = self.pred_id[lit.pred]
                pos[g + 1] = lit.positive
                args[g + 1] = self.codes(lit)
            out = self._segment_arrays[key] = (preds, pos, args)
        return out

    def extend(self, g: FlatGrounded, lit: Lit, hide: bool) -> tuple[FlatGrounded, int]:
        """Return the groundings of ``g.clause + (lit,)`` and the largest table checked.

        A literal without new variables (most steps of a search: 85% of the Sorter's)
        is one compiled call; the others take the numpy path (:meth:`Grounder.extend`
        on the tables), as do duplicate merges.

        Raises
        ------
        TooManyRowsError
            When a table would exceed the grounder's ``row_cap`` (checked before it is built).
        """
        plan = self._flat_plan(lit, g.mask, hide)
        if plan is not None:
            src, ptr = extend_flat(
                g.V, g.db, g.seg_ptr, g.seg_pred, g.seg_positive, g.seg_args, *plan
            )
            if len(ptr):
                return self._gather(g, lit, plan, src, ptr), 0
        return self._numpy_step(g, lit, hide)

    def extend_column(
        self, g: FlatGrounded, lit: Lit, hide: bool, ptr: np.ndarray, atoms: np.ndarray,
        blocks: bool,
    ) -> tuple[FlatGrounded | PendingFlat, int, np.ndarray, np.ndarray]:  # fmt: skip
        """Return :meth:`extend`'s groundings and peak and the new clause's :meth:`column`.

        A flat step's column is counted on its parent's rows (``flat_column`` through
        the step's row indices); its groundings are gathered when first read
        (:class:`PendingFlat`): most candidates' never are.
        """
        plan = self._flat_plan(lit, g.mask, hide)
        if plan is not None:
            src, seg_ptr = extend_flat(
                g.V, g.db, g.seg_ptr, g.seg_pred, g.seg_positive, g.seg_args, *plan
            )
            if len(seg_ptr):
                step = PendingFlat(self, g, lit, plan, src, seg_ptr)
                seg_pred, _, seg_args = step.segments()
                rows, vals = flat_column(
                    g.V, src, g.db, g.w, seg_ptr, seg_pred, seg_args, self.pred_arity,
                    self.base, self.strides, self.cpos, self.row_base, self.gr.world.n_rows,
                    ptr, atoms, blocks,
                )  # fmt: skip
                return step, 0, rows, vals
        out, peak = self._numpy_step(g, lit, hide)
        return (out, peak, *self.column(out, ptr, atoms, blocks))

    def _flat_plan(self, lit: Lit, mask: int, hide: bool) -> tuple | None:
        """Return the flat kernel's arguments for the step (None: the numpy path's step)."""
        if hide:
            return None
        if len(self._const) != self._n_const:
            # The plans carry the constants' positions: made again.
            self._plans.clear()
            self._n_const = len(self._const)
        key = (lit, mask)
        return self._plans[key] if key in self._plans else self._plan(lit, mask)

    def _step_segments(self, g: FlatGrounded, lit: Lit, plan: tuple) -> tuple:
        """Return a flat step's ``seg_j`` and segment arrays (predicate, sign, arguments)."""
        if plan[4]:  # a non-evidence literal: its t1 table is a new segment
            seg_j = g.seg_j + (len(g.clause),)
            return seg_j, self._segments(g.clause + (lit,), seg_j)
        return g.seg_j, (g.seg_pred, g.seg_positive, g.seg_args)

    def _gather(
        self, g: FlatGrounded, lit: Lit, plan: tuple, src: np.ndarray, ptr: np.ndarray,
        segments: tuple | None = None,
    ) -> FlatGrounded:  # fmt: skip
        """Return the flat step's groundings: rows ``src`` of ``g``, segments ``ptr``."""
        seg_j, seg = segments or self._step_segments(g, lit, plan)
        V = g.V.take(src, axis=1)  # C order (V[:, src] need not be)
        return FlatGrounded(
            g.clause + (lit,), V, g.db[src], g.w[src], g.s[src], ptr, seg_j, *seg,
            g.mask, g.sampled, g.hidden_vars, g.hidden_preds,
        )  # fmt: skip

    def _sum_out(self, g: FlatGrounded, lit: Lit) -> FlatGrounded:
        """Return the step summing out ``lit``'s new variables (``hide``): one compiled call.

        ``Grounder.extend``'s ``hide`` branch, every segment alike: each row weighted by
        its number of bindings giving the atom the value that keeps the clause false.
        """
        bound_vars, keys, _, _, new, n_bindings = self._join_plan(lit, g.mask)
        false_atoms = lit.positive  # the clause stays false where the atom is false
        src, ptr, w = sum_out_flat(
            g.V, g.db, g.w, g.seg_ptr, bound_vars, self.gr._radix, keys, n_bindings,
            false_atoms,
        )  # fmt: skip
        return FlatGrounded(
            g.clause + (lit,), g.V.take(src, axis=1), g.db[src], w, g.s[src], ptr, g.seg_j,
            g.seg_pred, g.seg_positive, g.seg_args, g.mask, g.sampled,
            g.hidden_vars | new, g.hidden_preds | {lit.pred},
        )  # fmt: skip

    def _join_plan(self, lit: Lit, mask: int) -> tuple:
        """Return what a join or sum of ``lit`` over a table binding ``mask`` reads, made once.

        ``(bound_vars, keys, order, columns, new, n_bindings)``: the bound variables of
        the join key (``Grounder._match``'s order), the true atoms' sorted keys and their
        order, per new variable the true atoms' column for it, the new variables, and
        per database their number of bindings (``Grounder._sum_out``'s N).
        """
        plan = self._join_plans.get((lit, mask))
        if plan is None:
            first, bound, (atoms, order, keys) = self.gr.match_plan(lit, _BoundVars(mask))
            bound_vars = [v for v, b in zip(first, bound, strict=True) if b]
            new = [v for v in first if not mask >> v & 1]  # dict.fromkeys(variables) order
            columns = {v: np.ascontiguousarray(atoms[:, first[v]]) for v in new}
            plan = self._join_plans[(lit, mask)] = (
                np.array(bound_vars, dtype=np.int64), keys, order, columns, frozenset(new),
                self._n_bindings(lit, tuple(new)),
            )  # fmt: skip
        return plan

    def _n_bindings(self, lit: Lit, new: tuple[int, ...]) -> np.ndarray:
        """Return per database the number of bindings of ``new`` (``Grounder._sum_out``'s N)."""
        key = (lit, new)
        out = self._bindings.get(key)
        if out is None:
            types = self.gr.arg_types[lit.pred]
            var_type = {a: types[p] for p, a in enumerate(lit.args) if isinstance(a, int)}
            out = np.ones(self.gr.world.n_db)
            for v in new:  # the products in the numpy path's order
                out *= self.gr.world.type_size[var_type[v]]
            self._bindings[key] = out
        return out

    def _join(self, g: FlatGrounded, lit: Lit) -> tuple[FlatGrounded, int]:
        """Return the step binding ``lit``'s new variables to its true atoms: one compiled call.

        ``Grounder.extend`` for an evidence literal negated in the clause (the clause
        stays false where its atom is true): every segment joined with the true atoms
        (``Grounder._join_true``), each segment's size checked against the row cap
        before it is built.
        """
        gr = self.gr
        bound_vars, keys, order, columns, new, _ = self._join_plan(lit, g.mask)
        left, right, ptr, totals = join_flat(
            g.V, g.db, g.seg_ptr, bound_vars, gr._radix, keys, order, float(gr.row_cap)
        )  # fmt: skip
        for total in totals.tolist():  # Grounder._check_rows, table by table
            gr._check_rows(total, lit)
        width = max(g.V.shape[0], max(new) + 1)
        V = np.zeros((width, len(left)), dtype=np.int64)
        V[: g.V.shape[0]] = g.V.take(left, axis=1)
        for v, col in columns.items():
            V[v] = col[right]
        return FlatGrounded(
            g.clause + (lit,), V, g.db[left], g.w[left], g.s[left], ptr, g.seg_j,
            g.seg_pred, g.seg_positive, g.seg_args, g.mask | _bits(new), g.sampled,
            g.hidden_vars, g.hidden_preds,
        ), int(totals.max(initial=0))  # fmt: skip

    def _numpy_step(self, g: FlatGrounded, lit: Lit, hide: bool) -> tuple[FlatGrounded, int]:
        """Return a step with new variables, or a merge: the numpy path's, on the tables.

        An evidence literal's new variables summed out or joined with its true atoms
        take their compiled calls instead (:meth:`_sum_out`, :meth:`_join`).
        """
        if lit.pred not in self.gr.query and any(not g.mask >> v & 1 for v in lit.variables()):
            # an evidence literal with new variables
            if hide:  # (hideable)
                return self._sum_out(g, lit), 0
            if not lit.positive:
                return self._join(g, lit)
        gr = self.gr
        gr.peak_rows = 0
        out = self.of(gr.extend(_as_grounded(g), lit, hide=hide))
        return out, gr.peak_rows

    def column(
        self, g: FlatGrounded, ptr: np.ndarray, atoms: np.ndarray, blocks: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return :meth:`Grounder.column_nonzeros` of the flat grounding (the same arrays).

        One compiled call (:func:`~mlnlite.learning.structure.flat_kernels.flat_column`).
        """
        return flat_column(
            g.V, np.arange(len(g.w)), g.db, g.w, g.seg_ptr, g.seg_pred, g.seg_args,
            self.pred_arity, self.base, self.strides, self.cpos, self.row_base,
            self.gr.world.n_rows, ptr, atoms, blocks,
        )  # fmt: skip


_NO_COUNTS = np.zeros(0)


class _BoundVars:
    """The variables whose bit is set in ``mask``, as a container (``v in bound``)."""

    __slots__ = ("mask",)

    def __init__(self, mask: int) -> None:
        self.mask = mask

    def __contains__(self, v: object) -> bool:
        return bool(self.mask >> v & 1)  # type: ignore[operator]


def _bits(variables: Iterable[int]) -> int:
    out = 0
    for v in variables:
        out |= 1 << v
    return out


_LIT_BITS: dict[Lit, int] = {}


def _lit_bits(lit: Lit) -> int:
    out = _LIT_BITS.get(lit)
    if out is None:
        if len(_LIT_BITS) >= 50_000:
            _LIT_BITS.clear()
        out = _LIT_BITS[lit] = _bits(lit.variables())
    return out


def hide_flags_from(
    clause: Clause, query: set[str] | frozenset[str], start: int, before: int
) -> tuple[bool, ...]:
    """Return :func:`~mlnlite.learning.structure.groundings.hide_flags` given the prefix' variables.

    ``before``: the variables of ``clause[:start]`` as bits (a grounding's ``var_bits``),
    so the prefix is not read again; the same flags.
    """
    n = len(clause)
    out = []
    for i in range(start, n):
        lit = clause[i]
        bits = _lit_bits(lit)
        hide = False
        if lit.pred not in query:
            new = bits & ~before
            if new:
                after = 0
                for j in range(i + 1, n):
                    after |= _lit_bits(clause[j])
                hide = not (new & after)
        out.append(hide)
        before |= bits
    return tuple(out)


def _as_grounded(g: FlatGrounded) -> Grounded:
    return Grounded(g.clause, g.t0, g.t1, g.sampled, g.hidden_vars, g.hidden_preds)
