"""Grounding one first-order clause by joins over evidence, never by a cross product.

A clause grounding matters only if no literal is true by evidence (otherwise the
clause is satisfied and dropped). A negative literal ``!P(x, y)`` of a
closed-world predicate is then only possible where ``P(x, y)`` is true or
unknown: a short list of atoms. Such literals are *generators*: the bindings of
the clause's variables are built by joining their atom lists (smallest first),
and only the variables no generator covers are expanded over their domains.
Every other literal, comparison and function is a *filter*, applied as soon as
its variables are bound. Bindings are column arrays of constant ids; when an
expansion would exceed a chunk size, the rows are split and the remaining steps
run chunk by chunk, so memory stays bounded.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from mlnlite._sorted_sets import union
from mlnlite.errors import MLNGroundingError
from mlnlite.grounding.evidence import TRUE, UNKNOWN, EvidenceTables, PredicateTable, is_member
from mlnlite.logic.cnf import FOClause, Literal
from mlnlite.logic.syntax import Atom, Const, Func, Term, Var

CHUNK_ROWS = 1 << 21
MAX_EXAMPLES = 3  # violated groundings kept to name in an error

_INT_OPS = {
    "+": np.add,
    "-": np.subtract,
    "*": np.multiply,
    "/": np.floor_divide,
    "%": np.mod,
}


@dataclass
class _FuncStep:
    """Bind ``out`` to ``name(args)``; args are variable names or constant ids."""

    out: str
    name: str
    args: list[str | int]
    out_type: str


@dataclass
class _PredLit:
    """A predicate literal whose arguments are variable names or constant ids."""

    index: int  # position in the clause
    positive: bool
    table: PredicateTable
    args: list[str | int]

    @property
    def variables(self) -> set[str]:
        return {a for a in self.args if isinstance(a, str)}


@dataclass
class _Compare:
    """An internal predicate literal over variables/constant ids."""

    positive: bool
    op: str
    args: list[str | int]

    @property
    def variables(self) -> set[str]:
        return {a for a in self.args if isinstance(a, str)}


@dataclass
class GroundedClause:
    """The groundings of one first-order clause that evidence does not decide.

    ``keys[:, j]`` is the key of literal ``j``'s atom (``-1`` where evidence
    falsified the literal); ``violated`` counts groundings whose every literal
    evidence falsified.
    """

    literals: list[_PredLit]
    keys: np.ndarray  # int64 [rows, n_literals]
    violated: int = 0
    estimate: float = 0.0
    # The atom keys of the first few violated groundings (to name them in errors).
    violated_examples: np.ndarray | None = None


class ClausePlan:
    """The join order for one clause, built once, executed over the evidence."""

    def __init__(self, clause: FOClause, ev: EvidenceTables, mode: str = "ground") -> None:
        # mode "ground": keep groundings no literal makes true (unknown atoms open);
        # mode "violated": state-as-evidence, keep groundings whose literals are all false.
        self.clause = clause
        self.ev = ev
        self.mode = mode
        self.types = clause.types
        self.pred_lits: list[_PredLit] = []
        self.compares: list[_Compare] = []
        self.funcs: list[_FuncStep] = []
        self._fresh = 0
        self._atoms_cache: dict[int, tuple[np.ndarray, dict[str, int]]] = {}
        for i, lit in enumerate(clause.literals):
            self._add_literal(i, lit)
        self.variables = list(dict.fromkeys(self.types))
        used = set()
        for p in self.pred_lits:
            used |= p.variables
        for c in self.compares:
            used |= c.variables
        for f in self.funcs:
            used |= {a for a in f.args if isinstance(a, str)} | {f.out}
        self.variables = [v for v in self.variables if v in used] + [
            v for v in used if v not in self.types
        ]
        self.steps = self._plan()

    # -------------------------------------------------------------- setup
    def _term(self, t: Term, ty: str) -> str | int:
        if isinstance(t, Var):
            return t.name
        if isinstance(t, Const):
            cid = self.ev.domains.constant_ids.get(t.name)
            if cid is None:
                cid = self.ev.domains.intern(t.name)
            return cid
        assert isinstance(t, Func)
        self._fresh += 1
        out = f"__f{self._fresh}"
        if t.name in self.ev.mln.functions:
            fd = self.ev.mln.functions[t.name]
            args = [self._term(a, at) for a, at in zip(t.args, fd.arg_types, strict=True)]
            out_type = fd.return_type
        else:
            args = [self._term(a, ty) for a in t.args]
            out_type = ty
        self.types[out] = out_type
        self.funcs.append(_FuncStep(out, t.name, args, out_type))
        return out

    def _add_literal(self, i: int, lit: Literal) -> None:
        a: Atom = lit.atom
        if a.is_internal:
            ty = self._compare_type(a)
            self.compares.append(
                _Compare(lit.positive, a.predicate, [self._term(t, ty) for t in a.args])
            )
            return
        table = self.ev.predicates[a.predicate]
        args = [self._term(t, ty) for t, ty in zip(a.args, table.decl.arg_types, strict=True)]
        self.pred_lits.append(_PredLit(i, lit.positive, table, args))

    def _compare_type(self, a: Atom) -> str:
        for t in a.args:
            if isinstance(t, Var) and t.name in self.types:
                return self.types[t.name]
            if isinstance(t, Func) and t.name in self.ev.mln.functions:
                return self.ev.mln.functions[t.name].return_type
        for t in a.args:
            if isinstance(t, Func):
                for v in t.args:
                    if isinstance(v, Var) and v.name in self.types:
                        return self.types[v.name]
        return ""

    def _is_generator(self, p: _PredLit) -> bool:
        if self.mode == "violated":
            return not p.positive  # a false negative literal needs a true atom
        return not p.positive and p.table.closed_world

    def _candidates(self, p: _PredLit) -> np.ndarray:
        t = p.table
        if self.mode == "violated":
            return t.true_keys
        return _shared(self.ev, ("keys", t.index), t,
                       lambda: union(t.true_keys, t.unknown_keys))  # fmt: skip

    # --------------------------------------------------------------- plan
    def _plan(self) -> list[tuple[str, object]]:
        steps: list[tuple[str, object]] = []
        bound: set[str] = set()
        gens = [p for p in self.pred_lits if self._is_generator(p)]
        filters: list[object] = [p for p in self.pred_lits] + list(self.compares)
        funcs = list(self.funcs)
        self.estimate = 1.0

        def place_ready() -> None:
            progress = True
            while progress:
                progress = False
                for f in list(funcs):
                    if all(not isinstance(a, str) or a in bound for a in f.args):
                        steps.append(("func", f))
                        bound.add(f.out)
                        funcs.remove(f)
                        progress = True
                # One pass that keeps the rest (list.remove per filter was quadratic).
                waiting = []
                for flt in filters:
                    if flt.variables <= bound:  # type: ignore[attr-defined]
                        steps.append(("filter", flt))
                    else:
                        waiting.append(flt)
                filters[:] = waiting

        place_ready()
        while gens or len(bound) < len(self.variables):
            gens.sort(
                key=lambda p: (
                    not (p.variables & bound) and bool(bound),
                    len(self._candidates(p)),
                )
            )
            if gens:
                g = gens.pop(0)
                new = g.variables - bound
                n_new = math.prod(len(self._domain(v)) for v in new) if new else 1
                self.estimate *= min(self._fan_out(g, bound), n_new)
                steps.append(("join", g))
                bound |= g.variables
            else:
                # Expand the unbound variable that feeds the most filters first.
                free = [v for v in self.variables if v not in bound and not v.startswith("__f")]
                if not free:
                    # Only function outputs are left unbound: their inputs are missing.
                    raise MLNGroundingError(
                        f"cannot ground clause {self.clause.text}: a function argument is unbound"
                    )
                v = max(free, key=lambda x: sum(x in f.variables for f in filters))  # type: ignore[attr-defined]
                steps.append(("expand", v))
                self.estimate *= len(self._domain(v))
                bound.add(v)
            place_ready()
        return steps

    def _candidate_atoms(self, p: _PredLit) -> tuple[np.ndarray, dict[str, int]]:
        """Return the candidate atoms (constant ids) fitting the literal's constants and repeats."""
        cached = self._atoms_cache.get(p.index)
        if cached is not None:
            return cached
        key = self._atoms_key(p)
        # Every clause with a literal of this shape on this table has the same atoms.
        atoms = _shared(self.ev, ("atoms", *key), p.table, lambda: self._select_atoms(p, key[2]))
        first_pos: dict[str, int] = {}
        for j, a in enumerate(p.args):
            if isinstance(a, str):
                first_pos.setdefault(a, j)
        out = (atoms, first_pos)
        self._atoms_cache[p.index] = out
        return out

    def _select_atoms(self, p: _PredLit, shape: tuple[int | tuple[int], ...]) -> np.ndarray:
        atoms = p.table.decode(self._candidates(p))
        keep = np.ones(len(atoms), dtype=bool)
        for j, a in enumerate(shape):
            if isinstance(a, int):
                keep &= atoms[:, j] == a
            elif a[0] != j:
                keep &= atoms[:, j] == atoms[:, a[0]]
        return atoms[keep]

    def _fan_out(self, p: _PredLit, bound: set[str]) -> int:
        """Most candidate atoms any one binding of the already-bound variables can join with."""
        atoms, first_pos = self._candidate_atoms(p)
        shared = [first_pos[v] for v in first_pos if v in bound]
        if not shared or len(atoms) == 0:
            return len(atoms)
        key = ("fan", *self._atoms_key(p), tuple(shared))
        n = self.ev.n_constants
        return _shared(self.ev, key, p.table, lambda: _most_repeated_row(atoms[:, shared], n))

    def _atoms_key(self, p: _PredLit) -> tuple[int, str, tuple[int | tuple[int], ...]]:
        """Return what a literal's candidate atoms depend on: table, mode, and its shape.

        The shape is, per argument, a constant id or ``(first position of its variable,)``.
        """
        first: dict[str, int] = {}
        shape = tuple(
            a if isinstance(a, int) else (first.setdefault(a, j),) for j, a in enumerate(p.args)
        )
        return (p.table.index, self.mode, shape)

    def _domain(self, var: str) -> list[int]:
        return self.ev.domains.of_type.get(self.types.get(var, ""), [])

    # ------------------------------------------------------------ execute
    def run(self, key_dtype: type = np.int64,
            check: Callable[[], None] | None = None) -> GroundedClause:
        """Execute the plan; return the surviving groundings' literal keys.

        ``key_dtype`` int32 halves the memory of the result where every key fits;
        ``check`` is called before each chunk (a deadline that raises), so one
        clause of millions of groundings cannot overrun a time limit.
        """
        outs: list[np.ndarray] = []
        violated = 0
        examples: list[np.ndarray] = []
        for cols in self._execute(0, {}, 1):
            if check is not None:
                check()
            keys, n_viol = self._finish(cols, examples, key_dtype)
            # Groundings every literal of which evidence falsified are counted, not kept.
            if self.mode != "violated" and n_viol and keys.shape[1]:
                keys = keys[~(keys < 0).all(axis=1)]
            outs.append(keys)
            violated += n_viol
        k = len(self.pred_lits)
        if len(outs) == 1:
            keys = outs.pop()
        else:
            keys = np.concatenate(outs) if outs else np.zeros((0, k), dtype=key_dtype)
            outs.clear()
        ex = np.concatenate(examples)[:MAX_EXAMPLES] if examples else None
        return GroundedClause(self.pred_lits, keys, violated, self.estimate, ex)

    def run_chunks(self) -> Iterator[np.ndarray]:
        """Execute the plan chunk by chunk; yield each chunk's literal keys (bounded memory)."""
        for cols in self._execute(0, {}, 1):
            keys, _ = self._finish(cols)
            yield keys

    def _execute(
        self, i: int, cols: dict[str, np.ndarray], n: int
    ) -> Iterator[dict[str, np.ndarray]]:
        while i < len(self.steps):
            if n == 0:
                return
            kind, obj = self.steps[i]
            if kind == "expand":
                dom = np.asarray(self._domain(obj), dtype=np.int32)  # type: ignore[arg-type]
                if n * len(dom) > CHUNK_ROWS and n > 1:
                    step = max(1, CHUNK_ROWS // max(len(dom), 1))
                    for s in range(0, n, step):
                        sub = {k: v[s : s + step] for k, v in cols.items()}
                        yield from self._execute(i, sub, len(next(iter(sub.values()))))
                    return
                cols = {k: np.repeat(v, len(dom)) for k, v in cols.items()}
                cols[obj] = np.tile(dom, n)  # type: ignore[index]
                n = n * len(dom)
            elif kind == "join":
                cols, n = self._join(obj, cols, n)  # type: ignore[arg-type]
            elif kind == "func":
                cols, n = self._func(obj, cols, n)  # type: ignore[arg-type]
            else:
                keep = self._filter(obj, cols, n)
                if not keep.all():
                    cols = {k: v[keep] for k, v in cols.items()}
                    n = int(keep.sum())
            i += 1
        if n:
            yield cols

    def _arg_column(self, a: str | int, cols: dict[str, np.ndarray], n: int) -> np.ndarray:
        if isinstance(a, str):
            return cols[a]
        return np.full(n, a, dtype=np.int32)

    def _join(
        self, p: _PredLit, cols: dict[str, np.ndarray], n: int
    ) -> tuple[dict[str, np.ndarray], int]:
        atoms, first_pos = self._candidate_atoms(p)
        shared = [v for v in first_pos if v in cols]
        new = [v for v in first_pos if v not in cols]
        if not shared:
            # Independent variables: the product with the (short) atom list.
            m = len(atoms)
            out = {k: np.repeat(v, m) for k, v in cols.items()}
            for v in new:
                out[v] = np.tile(atoms[:, first_pos[v]], n)
            return out, n * m
        base = np.int64(self.ev.n_constants + 1)
        left = np.zeros(n, dtype=np.int64)
        right = np.zeros(len(atoms), dtype=np.int64)
        for v in shared:
            left = left * base + cols[v]
            right = right * base + atoms[:, first_pos[v]]
        order = np.argsort(right, kind="stable")
        right_sorted = right[order]
        lo = np.searchsorted(right_sorted, left, side="left")
        hi = np.searchsorted(right_sorted, left, side="right")
        counts = hi - lo
        total = int(counts.sum())
        left_idx = np.repeat(np.arange(n), counts)
        offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
        right_idx = order[np.repeat(lo, counts) + offsets]
        out = {k: v[left_idx] for k, v in cols.items()}
        for v in new:
            out[v] = atoms[right_idx, first_pos[v]]
        return out, total

    def _func(
        self, f: _FuncStep, cols: dict[str, np.ndarray], n: int
    ) -> tuple[dict[str, np.ndarray], int]:
        ev = self.ev
        args = [self._arg_column(a, cols, n) for a in f.args]
        if f.name in ev.functions or f.name in ev.mln.functions:
            fd = ev.mln.functions[f.name]
            keys_sorted, values = ev.functions.get(
                f.name, (np.zeros(0, np.int64), np.zeros(0, np.int32))
            )
            key = np.zeros(n, dtype=np.int64)
            ok = np.ones(n, dtype=bool)
            for col, ty in zip(args, fd.arg_types, strict=True):
                pos = ev.type_position[ty][col]
                ok &= pos >= 0
                key = key * max(len(ev.domains.of_type.get(ty, [])), 1) + pos
            found = is_member(key, keys_sorted) & ok
            idx = np.searchsorted(keys_sorted, key[found])
            result = np.full(n, -1, dtype=np.int64)
            result[found] = values[idx]
        elif f.name in _INT_OPS or f.name == "succ":
            ints = [ev.const_int[a] for a in args]
            ok = np.logical_and.reduce([ev.const_is_int[a] for a in args])
            with np.errstate(divide="ignore", invalid="ignore"):
                if f.name == "succ":
                    value = ints[0] + 1
                else:
                    if f.name in ("/", "%"):
                        ok &= ints[1] != 0
                        ints[1] = np.where(ints[1] == 0, 1, ints[1])
                    value = _INT_OPS[f.name](ints[0], ints[1])
            result = self._ids_of_ints(value, ok)
        elif f.name == "concat":
            names = ev.domains.constant_names
            texts = [names[a] + names[b] for a, b in zip(args[0], args[1], strict=True)]
            result = np.array([ev.domains.constant_ids.get(t, -1) for t in texts], dtype=np.int64)
        else:
            raise MLNGroundingError(f"unknown function '{f.name}'")
        # The value must be a constant of the output type, or the grounding does not exist.
        pos_arr = ev.type_position.get(f.out_type)
        if pos_arr is not None:
            ok = result >= 0
            ok[ok] = pos_arr[result[ok]] >= 0
        else:
            ok = result >= 0
        if f.out in cols:
            ok &= cols[f.out] == result
        out = {k: v[ok] for k, v in cols.items()}
        out[f.out] = result[ok].astype(np.int32)
        return out, int(ok.sum())

    def _ids_of_ints(self, value: np.ndarray, ok: np.ndarray) -> np.ndarray:
        ev = self.ev
        int_ids = np.flatnonzero(ev.const_is_int)
        ints = ev.const_int[int_ids]
        order = np.argsort(ints)
        ints, int_ids = ints[order], int_ids[order]
        result = np.full(len(value), -1, dtype=np.int64)
        if len(ints):
            pos = np.minimum(np.searchsorted(ints, value), len(ints) - 1)
            hit = ok & (ints[pos] == value)
            result[hit] = int_ids[pos[hit]]
        return result

    def _filter(self, flt: object, cols: dict[str, np.ndarray], n: int) -> np.ndarray:
        if isinstance(flt, _Compare):
            value = self._compare(flt, cols, n)
            true_lit = value == flt.positive
            # In either mode a literal made true by the comparison satisfies the clause.
            return ~true_lit
        assert isinstance(flt, _PredLit)
        keys = self.ev.keys_for(flt.table, [self._arg_column(a, cols, n) for a in flt.args])
        vals = flt.table.values(keys)
        vals[keys < 0] = 0  # an atom outside its type's domain does not exist
        lit_true = vals == TRUE if flt.positive else vals == 0
        if self.mode == "violated":
            return ~lit_true & (vals != UNKNOWN)
        return ~lit_true

    def _compare(self, c: _Compare, cols: dict[str, np.ndarray], n: int) -> np.ndarray:
        a, b = (self._arg_column(x, cols, n) for x in c.args)
        if c.op == "=":
            return a == b
        ev = self.ev
        if c.op == "substr":
            names = ev.domains.constant_names
            return np.array([names[x] in names[y] for x, y in zip(a, b, strict=True)], dtype=bool)
        both_int = ev.const_is_int[a] & ev.const_is_int[b]
        va, vb = ev.const_int[a], ev.const_int[b]
        if not both_int.all():
            rank = _name_ranks(ev)
            va = np.where(both_int, va, rank[a])
            vb = np.where(both_int, vb, rank[b])
        return {"<": va < vb, ">": va > vb, "<=": va <= vb, ">=": va >= vb}[c.op]

    # ------------------------------------------------------------- finish
    def _finish(
        self,
        cols: dict[str, np.ndarray],
        examples: list[np.ndarray] | None = None,
        key_dtype: type = np.int64,
    ) -> tuple[np.ndarray, int]:
        n = len(next(iter(cols.values()))) if cols else 1
        k = len(self.pred_lits)
        keys = np.full((n, k), -1, dtype=key_dtype)
        for j, p in enumerate(self.pred_lits):
            kk = self.ev.keys_for(p.table, [self._arg_column(a, cols, n) for a in p.args])
            vals = p.table.values(kk)
            vals[kk < 0] = 0
            # Lazy (violated) mode reports every atom: the state decided them all.
            keys[:, j] = kk if self.mode == "violated" else np.where(vals == UNKNOWN, kk, -1)
        if self.mode == "violated":
            return keys, n
        dead = (keys < 0).all(axis=1) if k else np.ones(n, dtype=bool)
        violated = int(dead.sum())
        if examples is not None and violated and sum(len(e) for e in examples) < MAX_EXAMPLES:
            # The atoms of a few violated groundings, to name them in an error.
            rows = np.flatnonzero(dead)[:MAX_EXAMPLES]
            sub = {name: col[rows] for name, col in cols.items()}
            full = np.full((len(rows), k), -1, dtype=np.int64)
            for j, p in enumerate(self.pred_lits):
                args = [self._arg_column(a, sub, len(rows)) for a in p.args]
                full[:, j] = self.ev.keys_for(p.table, args)
            examples.append(full)
        return keys, violated


def _shared(ev: EvidenceTables, key: tuple[object, ...], table: PredicateTable,
            make: Callable[[], object]) -> object:  # fmt: skip
    """Return ``make()``, computed once per grounding for ``key`` (see ``plan_cache``).

    An entry is reused only while its table holds the same key arrays, so a
    table whose evidence was replaced is never answered from a stale entry.
    A table an :class:`~mlnlite.grounding.evidence.EvidenceCache` loaded keeps
    its entries in the cache's store (``table.shared``), shared by later
    groundings of the same evidence: the key without the table's place in the
    model (``key[1]``), whose values depend on the evidence and domains alone.
    """
    store = table.shared
    if store is None:
        store, owner = ev.plan_cache, table
    else:
        key, owner = (key[0], *key[2:]), None
    hit = store.get(key)
    if (
        hit is not None
        and (owner is None or hit[0] is owner)
        and hit[1] is table.true_keys
        and hit[2] is table.unknown_keys
    ):
        return hit[3]
    value = make()
    store[key] = (owner, table.true_keys, table.unknown_keys, value)
    return value


def _most_repeated_row(rows: np.ndarray, n_constants: int) -> int:
    """Return how often the most frequent row of ``rows`` (constant ids, n >= 1) occurs.

    Rows are numbered in base ``n_constants + 1`` (as the joins key them) and counted
    with ``bincount`` where the numbers are dense, else by sorting the numbers;
    ``np.unique(rows, axis=0)`` (a sort of row views) was most of planning's time.
    """
    base = n_constants + 1
    if base ** rows.shape[1] >= 2**62:
        _, counts = np.unique(rows, axis=0, return_counts=True)
        return int(counts.max())
    key = np.zeros(len(rows), dtype=np.int64)
    for j in range(rows.shape[1]):
        key = key * base + rows[:, j]
    top = int(key.max())
    if top < 4 * len(key) + 4096:
        return int(np.bincount(key, minlength=0).max())
    key.sort()
    edges = np.flatnonzero(np.diff(key)) + 1
    return int(np.diff(np.concatenate(([0], edges, [len(key)]))).max())


def _name_ranks(ev: EvidenceTables) -> np.ndarray:
    names = ev.domains.constant_names
    order = np.argsort(np.array(names, dtype=object))
    rank = np.empty(len(names), dtype=np.int64)
    rank[order] = np.arange(len(names))
    # Non-integer constants sort after all integers.
    return rank + (1 << 40)
