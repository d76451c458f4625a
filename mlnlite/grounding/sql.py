"""Grounding in DuckDB: each clause's join plan compiled to one SQL query.

The evidence tables of :mod:`mlnlite.grounding.evidence` go into DuckDB as one
table per predicate (``key``, ``val`` and the argument positions ``a0 ..``:
for a closed-world predicate its true and unknown atoms, for an open-world one
its true and false atoms, so that an absent key has the predicate's default)
and one table per type (position, constant id, integer value and name rank,
for comparisons). A clause's query is the same pruning as
:class:`~mlnlite.grounding.joins.ClausePlan`: its generators (closed-world
negative literals) are scans of their candidate atoms joined on shared
variables, the variables no generator binds range over their type's table,
and every other literal is a left join on its atom key that drops the
groundings evidence makes true. The rows are the same multiset of groundings
the in-memory plan yields (one per binding), as literal keys with ``-1`` where
evidence falsified the literal, so numbering, merging and propagation are the
in-memory grounder's own and the networks are identical.

DuckDB runs the joins in its own memory (``memory_limit``, spilling to a
temporary directory), so a join whose bound is far above the real number of
groundings never needs that bound in RAM. Clauses with functions (``succ``,
``+``, declared functions) or ``substr`` have no SQL form here, and clauses of
more than :data:`MAX_SQL_LITERALS` predicate literals (expanded existentials:
few rows, slow to plan) are faster in numpy; both are ground in memory (the
result is the same; ``stats["sql_fallback_clauses"]`` counts them).
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from mlnlite._sorted_sets import union, unique
from mlnlite.errors import GroundingTooLargeError
from mlnlite.grounding.evidence import EvidenceTables, QuerySpec
from mlnlite.grounding.joins import ClausePlan, GroundedClause, _Compare, _PredLit
from mlnlite.grounding.network import GroundNetwork
from mlnlite.logic.database import Database
from mlnlite.logic.model import MLN, Domains
from mlnlite.logic.tables import TableEvidence

# DuckDB's planner slows down with the number of joins (an expanded existential of 300
# literals took seconds to plan for 43 rows): wider clauses are ground in memory.
MAX_SQL_LITERALS = 16
# A DuckDB query costs ~10-20 ms to bind and plan whatever it returns; a join whose
# plan bound (rows the in-memory joins can hold at once) is below this many rows is
# cheaper in numpy and its memory is negligible (a few MB), so ground_in_duckdb runs
# it there (same rows). Tests set it to 0 to run every clause in SQL.
MIN_SQL_BOUND = 200_000
FETCH_ROWS = 1 << 18  # groundings fetched from DuckDB at a time (a few MB per chunk)


def connect(max_memory: float | None = None, temp_dir: str | None = None,
            database: str = ":memory:") -> object:
    """Return a DuckDB connection whose memory limit is ``max_memory`` bytes (spilling to disk).

    ``temp_dir`` is where DuckDB spills (default: a directory under the system's
    temporary directory).
    """
    import duckdb

    config: dict[str, object] = {}
    if max_memory is not None:
        config["memory_limit"] = f"{max(int(max_memory) // 1_000_000, 16)}MB"
    if temp_dir is None:
        temp_dir = os.path.join(tempfile.gettempdir(), "mlnlite-duckdb")
    config["temp_directory"] = temp_dir
    config["preserve_insertion_order"] = False
    config["threads"] = 1 if max_memory is not None and max_memory < 1e9 else os.cpu_count() or 1
    return duckdb.connect(database, config=config)


@dataclass
class _Term:
    """A literal argument in SQL: a column expression over positions, or a constant position."""

    sql: str | None  # None: a constant
    pos: int  # the constant's position in the argument type (-1: not of the type)


class SqlEvidence:
    """The evidence tables of one grounding, loaded into a DuckDB connection."""

    def __init__(self, ev: EvidenceTables, con: object) -> None:
        import pyarrow as pa

        self.ev = ev
        self.con = con
        self._pending: dict[str, object] = {}
        self.type_index = {t: i for i, t in enumerate(ev.mln.types)}
        for ty, i in self.type_index.items():
            ids = np.asarray(ev.domains.of_type.get(ty, []), dtype=np.int64)
            rank = _ranks(ev)
            table = pa.table({
                "pos": np.arange(len(ids), dtype=np.int32),
                "cid": ids.astype(np.int32),
                "is_int": ev.const_is_int[ids] if len(ids) else np.zeros(0, bool),
                "ival": ev.const_int[ids] if len(ids) else np.zeros(0, np.int64),
                "rnk": rank[ids] if len(ids) else np.zeros(0, np.int64),
            })
            self._load(f"d{i}", table)
        for t in ev.predicates.values():
            if t.closed_world:
                keys = np.concatenate([t.true_keys, t.unknown_keys])
                vals = np.concatenate([np.ones(len(t.true_keys), np.int8),
                                       np.full(len(t.unknown_keys), -1, np.int8)])
            else:
                keys = np.concatenate([t.true_keys, t.false_keys])
                vals = np.concatenate([np.ones(len(t.true_keys), np.int8),
                                       np.zeros(len(t.false_keys), np.int8)])
            # One value per key (an unknown atom that a block's true atom made false
            # is false); the in-memory lookup lets true win, then false/unknown.
            keys, first = np.unique(keys, return_index=True)
            vals = vals[first]
            cols = {"key": keys.astype(np.int64), "val": vals}
            for j, (dom, stride) in enumerate(zip(t.domains, t.strides, strict=True)):
                cols[f"a{j}"] = ((keys // stride) % max(len(dom), 1)).astype(np.int32)
            self._load(f"e{t.index}", pa.table(cols))

    def _load(self, name: str, table: object) -> None:
        self._pending[name] = table  # loaded when a query first names it (see _need)

    def _need(self, name: str) -> str:
        """Return ``name`` after loading its table into DuckDB if no query has named it yet."""
        table = self._pending.pop(name, None)
        if table is not None:
            self._copy(name, table)
        return name

    def load_all(self) -> None:
        """Load every table now (for a caller that keeps results open between queries)."""
        for name in list(self._pending):
            self._need(name)

    def _copy(self, name: str, table: object) -> None:
        # Copied into a DuckDB temporary table, not a view over the Arrow table:
        # binding a query over registered Arrow views costs twice as long (each
        # reference re-reads the Arrow schema), and the per-query planning cost is
        # what DuckDB grounding pays most for on small networks.
        self.con.register("_mlnlite_load", table)  # type: ignore[attr-defined]
        self.con.execute(  # type: ignore[attr-defined]
            f"CREATE OR REPLACE TEMP TABLE {name} AS SELECT * FROM _mlnlite_load")
        self.con.unregister("_mlnlite_load")  # type: ignore[attr-defined]

    # ------------------------------------------------------------ compile
    def compile(self, plan: ClausePlan, violated: bool = False) -> str | None:
        """Return the clause's SQL (columns ``k0 ..``), or None where it has no SQL form.

        With ``violated`` (``plan`` made in ``mode="violated"``) the query is the
        cutting-plane separation: over tables ``t<predicate>`` of the atoms a
        state makes true (key and ``a0 ..``; see
        :mod:`mlnlite.inference.map.sql_cpi`) it returns the groundings whose every
        literal the state makes false, each literal's atom key in ``k<j>`` (``-1``
        where the atom does not exist).
        """
        if plan.funcs or not plan.pred_lits or len(plan.pred_lits) > MAX_SQL_LITERALS:
            return None
        if any(c.op == "substr" for c in plan.compares):
            return None
        var_sql: dict[str, str] = {}
        var_type = plan.types
        froms: list[str] = []
        where: list[str] = []
        gen_alias: dict[int, str] = {}
        for kind, obj in plan.steps:
            if kind == "join":
                p: _PredLit = obj  # type: ignore[assignment]
                alias = f"g{p.index}"
                gen_alias[p.index] = alias
                froms.append((f"t{p.table.index}" if violated else
                              self._need(f"e{p.table.index}")) + f" AS {alias}")
                for j, a in enumerate(p.args):
                    col = f"{alias}.a{j}"
                    ty = p.table.decl.arg_types[j]
                    if isinstance(a, int):
                        pos = self._const_pos(a, ty)
                        where.append(f"{col} = {pos}" if pos >= 0 else "FALSE")
                    elif var_type.get(a) != ty:
                        return None  # a variable across two types: keep the in-memory ids
                    elif a in var_sql:
                        where.append(f"{col} = {var_sql[a]}")
                    else:
                        var_sql[a] = col
            elif kind == "expand":
                v: str = obj  # type: ignore[assignment]
                ty = var_type.get(v, "")
                if ty not in self.type_index:
                    return None
                froms.append(f"{self._need(f'd{self.type_index[ty]}')} AS x_{_ident(v)}")
                var_sql[v] = f"x_{_ident(v)}.pos"
        # Type tables for the variables an ordering comparison needs.
        joins: list[str] = []
        ordered = {
            a for c in plan.compares if c.op != "=" for a in c.args if isinstance(a, str)
        }
        for v in sorted(ordered):
            ty = var_type.get(v, "")
            if ty not in self.type_index:
                return None
            joins.append(f"JOIN {self._need(f'd{self.type_index[ty]}')} AS c_{_ident(v)} ON "
                         f"c_{_ident(v)}.pos = {var_sql[v]}")
        for c in plan.compares:
            cond = self._compare(c, var_sql, var_type)
            if cond is None:
                return None
            # The comparison literal must not be true (a true one satisfies the clause).
            where.append(f"NOT ({cond})" if c.positive else f"({cond})")
        outs: list[str] = []
        for p in plan.pred_lits:
            t = p.table
            if p.index in gen_alias:
                alias = gen_alias[p.index]
                outs.append(f"{alias}.key" if violated else
                            f"CASE WHEN {alias}.val = -1 THEN {alias}.key ELSE -1 END")
                continue
            terms = []
            for j, a in enumerate(p.args):
                ty = t.decl.arg_types[j]
                if isinstance(a, int):
                    terms.append(_Term(None, self._const_pos(a, ty)))
                elif var_type.get(a) != ty:
                    return None
                else:
                    terms.append(_Term(var_sql[a], 0))
            if any(x.sql is None and x.pos < 0 for x in terms):
                # The atom does not exist: the literal is false (a negative one is true).
                if not p.positive:
                    where.append("FALSE")
                outs.append("-1")
                continue
            const = sum(int(x.pos) * int(s) for x, s in zip(terms, t.strides, strict=True)
                        if x.sql is None)
            parts = [f"CAST({x.sql} AS BIGINT) * {int(s)}" if int(s) != 1
                     else f"CAST({x.sql} AS BIGINT)"
                     for x, s in zip(terms, t.strides, strict=True) if x.sql is not None]
            key = " + ".join(parts + ([str(const)] if const or not parts else []))
            alias = f"l{p.index}"
            if violated:
                # The state decides every atom: true when in t<i>; the literal must be false.
                joins.append(f"LEFT JOIN t{t.index} AS {alias} ON {alias}.key = {key}")
                where.append(f"{alias}.key IS {'' if p.positive else 'NOT '}NULL")
                outs.append(key)
                continue
            joins.append(f"LEFT JOIN {self._need(f'e{t.index}')} AS {alias} ON {alias}.key = {key}")
            default = 0 if t.closed_world else -1
            val = f"COALESCE({alias}.val, {default})"
            true_when = 1 if p.positive else 0
            where.append(f"{val} <> {true_when}")
            outs.append(f"CASE WHEN {val} = -1 THEN {key} ELSE -1 END")
        select = ", ".join(f"{o} AS k{j}" for j, o in enumerate(outs))
        sql = f"SELECT {select} FROM " + (" CROSS JOIN ".join(froms) if froms else
                                          "(SELECT 1) AS one")
        if joins:
            sql += " " + " ".join(joins)
        if where:
            sql += " WHERE " + " AND ".join(where)
        return sql

    def _const_pos(self, cid: int, ty: str) -> int:
        pos = self.ev.type_position.get(ty)
        if pos is None or cid >= len(pos):
            return -1
        return int(pos[cid])

    def _compare(self, c: _Compare, var_sql: dict[str, str], var_type: dict[str, str]
                 ) -> str | None:
        a, b = c.args
        if c.op == "=":
            if isinstance(a, int) and isinstance(b, int):
                return "TRUE" if a == b else "FALSE"
            if isinstance(a, int):
                a, b = b, a
            if isinstance(b, int):
                pos = self._const_pos(b, var_type.get(a, ""))  # type: ignore[arg-type]
                return f"{var_sql[a]} = {pos}" if pos >= 0 else "FALSE"  # type: ignore[index]
            if var_type.get(a) != var_type.get(b):  # type: ignore[arg-type]
                return None
            return f"{var_sql[a]} = {var_sql[b]}"  # type: ignore[index]
        sides = []
        rank = _ranks(self.ev)
        for x in (a, b):
            if isinstance(x, int):
                is_int = bool(self.ev.const_is_int[x]) if x < len(self.ev.const_is_int) else False
                ival = int(self.ev.const_int[x]) if is_int else 0
                rnk = int(rank[x]) if x < len(rank) else None
                if rnk is None:
                    return None
                sides.append(("TRUE" if is_int else "FALSE", str(ival), str(rnk)))
            else:
                alias = f"c_{_ident(x)}"
                sides.append((f"{alias}.is_int", f"{alias}.ival", f"{alias}.rnk"))
        op = c.op
        (ai, av, ar), (bi, bv, br) = sides
        return f"CASE WHEN {ai} AND {bi} THEN {av} {op} {bv} ELSE {ar} {op} {br} END"

    # ------------------------------------------------------------ execute
    def chunks(self, sql: str, n_lits: int, key_dtype: type = np.int64,
               con: object | None = None, columns: list[int] | None = None
               ) -> Iterator[np.ndarray]:
        """Yield the query's rows as key matrices of at most :data:`FETCH_ROWS` rows.

        With ``columns``, only those ``k<j>`` are fetched; the others are -1 (the
        caller knows them to be).
        """
        if columns is not None and len(columns) < n_lits:
            sql = (f"SELECT {', '.join(f'k{j}' for j in columns) or '-1 AS k0'} "
                   f"FROM ({sql}) AS q")
        else:
            columns = list(range(n_lits))
        reader = (con or self.con).sql(sql).to_arrow_reader(FETCH_ROWS)  # type: ignore[attr-defined]
        for batch in reader:
            if batch.num_rows == 0:
                continue
            keys = np.empty((batch.num_rows, n_lits), dtype=key_dtype)
            if len(columns) < n_lits:
                keys[:] = -1
            for i, j in enumerate(columns):
                keys[:, j] = batch.column(i).to_numpy()
            yield keys


def _ident(v: str) -> str:
    # A variable name as an SQL identifier part: letters and digits kept, the rest hex-coded.
    return "".join(ch if ch.isalnum() else f"_{ord(ch):x}_" for ch in v)


_RANK_CACHE: dict[int, np.ndarray] = {}


def _ranks(ev: EvidenceTables) -> np.ndarray:
    from mlnlite.grounding.joins import _name_ranks

    cached = _RANK_CACHE.get(id(ev))
    if cached is None or len(cached) != ev.n_constants:
        fast = getattr(ev.domains, "name_ranks", None)  # table evidence: sorted in Arrow
        cached = fast() if fast is not None else None
        cached = _name_ranks(ev) if cached is None else cached
        _RANK_CACHE.clear()
        _RANK_CACHE[id(ev)] = cached
    return cached


class _SqlPlan:
    """A :class:`ClausePlan` whose ``run`` executes its SQL form (same result)."""

    def __init__(self, plan: ClausePlan, sql: str, evidence: SqlEvidence,
                 on_rows: Callable[[int], None] | None = None) -> None:
        self.plan = plan
        self.clause = plan.clause
        self.pred_lits = plan.pred_lits
        self.estimate = plan.estimate
        self.sql = sql
        self.evidence = evidence
        self.on_rows = on_rows

    def run(self, key_dtype: type = np.int64,
            check: Callable[[], None] | None = None) -> GroundedClause:
        k = len(self.plan.pred_lits)
        outs, violated = [], 0
        for keys in self.evidence.chunks(self.sql, k, key_dtype):
            if check is not None:
                check()  # the caller's deadline, between chunks as in the in-memory joins
            dead = (keys < 0).all(axis=1)
            n_dead = int(dead.sum())
            if n_dead:
                violated += n_dead
                keys = keys[~dead]
            outs.append(keys)
            if self.on_rows is not None:
                self.on_rows(len(keys))
        if violated and self.clause.hard:
            # The in-memory plan names the violated groundings in its error.
            return self.plan.run(key_dtype, check)
        keys = (outs[0] if len(outs) == 1 else
                np.concatenate(outs) if outs else np.zeros((0, k), dtype=key_dtype))
        return GroundedClause(self.plan.pred_lits, keys, violated, self.plan.estimate, None)


class _CountedPlan:
    """A :class:`ClausePlan` run in numpy whose kept rows count towards the held limit."""

    def __init__(self, plan: ClausePlan, on_rows: Callable[[int], None]) -> None:
        self.plan, self.clause, self.on_rows = plan, plan.clause, on_rows
        self.pred_lits, self.estimate = plan.pred_lits, plan.estimate

    def run(self, key_dtype: type = np.int64,
            check: Callable[[], None] | None = None) -> GroundedClause:
        g = self.plan.run(key_dtype, check)
        self.on_rows(int((~(g.keys < 0).all(axis=1)).sum()) if g.keys.size else 0)
        return g


def ground_in_duckdb(
    mln: MLN,
    db: Database | None = None,
    query: Iterable[str | QuerySpec] | str = (),
    closed_world: Iterable[str] = (),
    open_world: Iterable[str] = (),
    *,
    training: bool = False,
    max_clauses: float | None = None,
    propagate: bool | None = None,
    progress: bool | Callable[[int, int, str], None] = False,
    domains: Domains | None = None,
    on_estimate: Callable[[float], None] | None = None,
    break_hard: bool = False,
    open_unmentioned: bool = False,
    max_memory: float | None = None,
    connection: object | None = None,
    temp_dir: str | None = None,
) -> GroundNetwork:
    """Ground like :func:`mlnlite.grounding.ground`, with every clause's joins run in DuckDB.

    The result is the in-memory grounder's network (same atoms, clauses, weights).
    The join-plan bound is not a limit here (DuckDB spills); what is limited is
    what the network holds: ``max_clauses`` groundings kept, and ``max_memory``
    (DuckDB gets half of it, the groundings held the other half). Clauses whose
    join bound is below :data:`MIN_SQL_BOUND` rows are joined in numpy
    (``stats["small_join_clauses"]``): DuckDB's fixed planning cost per query
    is larger than their whole join, and they hold a few MB at most.
    """
    from mlnlite.grounding.grounder import (
        PEAK_BYTES_PER_CLAUSE,
        PEAK_BYTES_PER_LITERAL,
        _NetworkBuilder,
        _prepare,
        _progress,
        default_memory_budget,
        format_bytes,
    )

    t0 = time.perf_counter()
    prep = _take_chosen(_prepare_key(mln, db, query, closed_world, open_world, training,
                                     domains, open_unmentioned)) or _prepare(
        mln, db, query, closed_world, open_world, training, domains, open_unmentioned)
    total_bound = float(sum(p.estimate for p in prep.plans))
    if on_estimate is not None:
        on_estimate(total_bound)
    budget = default_memory_budget() if max_memory is None else float(max_memory)
    con = connection if connection is not None else connect(
        budget / 2 if np.isfinite(budget) else None, temp_dir)
    try:
        evidence = SqlEvidence(prep.ev, con)
        builder = _NetworkBuilder(prep, training, break_hard)
        bar = _progress(progress, len(prep.plans))
        held = {"rows": 0.0, "bytes": 0.0}
        fallback = 0

        def count(plan: ClausePlan) -> Callable[[int], None]:
            per_row = PEAK_BYTES_PER_CLAUSE + PEAK_BYTES_PER_LITERAL * len(plan.pred_lits)

            def on_rows(n: int) -> None:
                held["rows"] += n
                held["bytes"] += n * per_row
                limit = max_clauses if max_clauses is not None else np.inf
                if held["rows"] > limit or held["bytes"] > budget / 2:
                    raise GroundingTooLargeError(
                        f"grounding in DuckDB: the network passed {held['rows']:,.0f} ground "
                        f"clauses ({format_bytes(held['bytes'])} held), above "
                        + (f"the limit of {limit:,.0f} clauses" if held["rows"] > limit else
                           f"half the memory budget ({format_bytes(budget / 2)})"),
                        estimate=held["bytes"], limit=budget / 2,
                        suggestion="write the network to disk instead (ground --out "
                        "net.mlnnet, then infer --network net.mlnnet)",
                    )

            return on_rows

        small = 0
        for origin, plan in enumerate(prep.plans):
            sql = None if plan.estimate < MIN_SQL_BOUND else evidence.compile(plan)
            if sql is None:
                if plan.estimate < MIN_SQL_BOUND:
                    small += 1
                else:
                    fallback += 1
                builder.add(origin, _CountedPlan(plan, count(plan)))  # type: ignore[arg-type]
            else:
                builder.add(origin, _SqlPlan(plan, sql, evidence, count(plan)))  # type: ignore[arg-type]
            bar(origin + 1, len(prep.plans), plan.clause.text)
        builder.add_soft_evidence()
    finally:
        if connection is None:
            con.close()  # type: ignore[attr-defined]
    if propagate is None:
        propagate = not (training or break_hard)
    net = builder.build(propagate=propagate)
    if break_hard:
        net.stats["evidence_violated_hard_groundings"] = float(builder.hard_violated)
    net.stats.update({
        "seconds": time.perf_counter() - t0,
        "estimate": total_bound,
        "first_order_clauses": float(len(prep.clauses)),
        "sql_fallback_clauses": float(fallback),
        "small_join_clauses": float(small),
    })
    return net


def _prepare_any(mln: MLN, db: Database | TableEvidence | None,
                 query: Iterable[str | QuerySpec] | str, closed_world: Iterable[str],
                 open_world: Iterable[str], domains: Domains | None = None,
                 open_unmentioned: bool = False) -> object:
    """``grounder._prepare`` for a ``Database``; for table evidence, its columns indexed directly.

    Table evidence (:class:`~mlnlite.logic.tables.TableEvidence`) never becomes a
    ``Database``: see :mod:`mlnlite.grounding.table_evidence`.
    """
    from mlnlite.grounding.grounder import _prepare, _Prepared, query_specs
    from mlnlite.grounding.joins import ClausePlan
    from mlnlite.logic.cnf import model_clauses

    if not isinstance(db, TableEvidence):
        return _prepare(mln, db, query, closed_world, open_world, False, domains,
                        open_unmentioned)
    from mlnlite.grounding.table_evidence import build_table_evidence

    specs = query_specs(mln, query)
    ev = build_table_evidence(mln, db, specs, closed_world, open_world,
                              open_unmentioned=open_unmentioned)
    for t in ev.predicates.values():
        # A generator's candidate atoms, as the join plans' shared cache holds them
        # (joins._candidates), by a sort: its np.union1d is numpy's hash unique,
        # 22 s for the 5.75 M Member rows at 10^8 clubs clauses.
        both = unique(np.concatenate([t.true_keys, t.unknown_keys]))
        ev.plan_cache[("keys", t.index)] = (t, t.true_keys, t.unknown_keys, both)
    clauses = model_clauses(mln, ev.domains)
    return _Prepared(mln, ev, clauses, [ClausePlan(c, ev) for c in clauses])


def _atom_table(builder: object) -> GroundNetwork:
    """``builder.build(propagate=False)`` (no rows left: the atom table and blocks).

    Table evidence's constant names stay its Arrow column: the builder's
    ``tuple()`` of them would make a Python string per constant (6 M at 10^8
    clubs clauses), so it gets none and the column is put back after.
    """
    from dataclasses import replace

    # The builder numbers a predicate's atoms by np.unique over the keys it has seen
    # (numpy's hash unique: 22 s a predicate at 10^8 clubs clauses) unless it holds a
    # flag per atom; the flags take a byte an atom, and only predicates whose
    # literals stay have keys (the dense layout bounds their atoms).
    for t in builder.ev.predicates.values():  # type: ignore[attr-defined]
        if _keeps_literals(t) and t.n_atoms <= 1 << 28:
            builder._seen_flags[t.index] = np.zeros(t.n_atoms, dtype=bool)  # type: ignore[attr-defined]
    domains = builder.ev.domains  # type: ignore[attr-defined]
    names = domains.constant_names
    if isinstance(names, (list, tuple)):
        return builder.build(propagate=False)  # type: ignore[attr-defined]
    domains.constant_names = ()
    try:
        atoms = builder.build(propagate=False)  # type: ignore[attr-defined]
    finally:
        domains.constant_names = names
    return replace(atoms, constant_names=names)


def choose_grounder(
    mln: MLN, db: Database | None, query: Iterable[str | QuerySpec] | str,
    closed_world: Iterable[str], open_world: Iterable[str], *, training: bool = False,
    domains: Domains | None = None, open_unmentioned: bool = False,
    max_memory: float | None = None,
) -> str:
    """Return ``"duckdb"`` where the join plans' peak-memory bound exceeds the budget.

    Else ``"memory"``: the in-memory grounder is faster where it fits.
    """
    from mlnlite.grounding.grounder import _prepare, default_memory_budget, estimate_bytes

    _CHOSEN.clear()
    prep = (_prepare_any(mln, db, query, closed_world, open_world, domains, open_unmentioned)
            if isinstance(db, TableEvidence) else
            _prepare(mln, db, query, closed_world, open_world, training, domains,
                     open_unmentioned))
    budget = default_memory_budget() if max_memory is None else float(max_memory)
    choice = "memory" if estimate_bytes(prep.plans) <= budget else "duckdb"
    if choice == "duckdb" or not isinstance(db, TableEvidence):
        # The grounder that follows takes this indexed evidence instead of indexing it
        # again (seconds and a second copy of the evidence's keys at 10^8 clauses).
        # Table evidence picked for memory is read into a Database first (cli/ground.py),
        # so its index here is not that grounder's.
        _CHOSEN.append((_prepare_key(mln, db, query, closed_world, open_world, training,
                                     domains, open_unmentioned), prep))
    return choice


# choose_grounder's prepared evidence, for the next grounder call
# on the same arguments: one entry, taken once.
_CHOSEN: list[tuple[tuple, object]] = []


def _prepare_key(mln: object, db: object, query: object, closed_world: Iterable[str],
                 open_world: Iterable[str], training: bool, domains: object,
                 open_unmentioned: bool) -> tuple:
    # The model, evidence and domains by identity (the same objects, unchanged
    # between the two calls of one command), the rest by value.
    q = (query,) if isinstance(query, str) else tuple(query)  # type: ignore[arg-type]
    return (id(mln), id(db), id(domains), q, tuple(closed_world), tuple(open_world),
            bool(training), bool(open_unmentioned))


def _take_chosen(key: tuple) -> object | None:
    """Return (and forget) choose_grounder's prepared evidence for these arguments, if any."""
    if _CHOSEN and _CHOSEN[0][0] == key:
        return _CHOSEN.pop()[1]
    _CHOSEN.clear()
    return None


def ground_to_disk(
    mln: MLN,
    db: Database | TableEvidence | None,
    path: str | os.PathLike[str],
    query: Iterable[str | QuerySpec] | str = (),
    closed_world: Iterable[str] = (),
    open_world: Iterable[str] = (),
    *,
    break_hard: bool = False,
    open_unmentioned: bool = False,
    max_memory: float | None = None,
    temp_dir: str | None = None,
    progress: Callable[[str, float], None] | None = None,
    propagate: bool = True,
) -> dict[str, float]:
    """Ground in DuckDB and stream the network to ``path`` (a ``.mlnnet``), never whole in RAM.

    Where the dense atom layout fits (see :func:`_dense_layout`; ``stats["one_pass"]``),
    each clause's join streams out of DuckDB (memory limit ``max_memory`` / 4,
    spilling to ``temp_dir``) into compiled kernels that number, canonicalise and
    pack its rows and spill them to range buckets on disk; the buckets are then
    sorted and merged in order (weights summed as in memory, bit for bit, hard
    rows kept hard) and stream into a
    :class:`~mlnlite.grounding.network_file.NetworkWriter` (see the comment above
    :data:`SPILL_BUCKETS`). Otherwise the groundings of every clause are a DuckDB
    table; atoms are numbered as the in-memory grounder numbers them; each
    clause's rows are encoded and canonicalised chunk by chunk in numpy,
    identical rows are merged by one ``GROUP BY`` per clause length, and the
    merged rows stream into the writer. Either way the file is the in-memory
    grounder's network, array for array.
    With ``propagate`` (the default, as in memory; never with ``break_hard``)
    hard units and blocks are propagated as :func:`mlnlite.grounding.ground`
    propagates them: the forced values come from the hard clauses and blocks
    alone, so only those are read into RAM (if they would take more than a
    quarter of ``max_memory`` propagation is skipped and ``stats`` says so: the
    network is then the in-memory grounder's with ``propagate=False``, as
    correct, less simplified); the soft clauses are simplified as they stream
    to the file, in order, so the file is the in-memory network. Returns statistics
    (clauses, seconds per phase). ``progress(phase, fraction)`` is called as
    phases advance.
    """
    import pyarrow as pa

    from mlnlite.errors import UnsatisfiableError
    from mlnlite.grounding.grounder import (
        _decode,
        _NetworkBuilder,
        default_memory_budget,
    )
    from mlnlite.grounding.memory import process_rss
    from mlnlite.grounding.network_file import NetworkWriter

    say = progress or (lambda phase, frac: None)
    t0 = time.perf_counter()
    prep = _take_chosen(_prepare_key(mln, db, query, closed_world, open_world, False, None,
                                     open_unmentioned)) or _prepare_any(
        mln, db, query, closed_world, open_world, None, open_unmentioned)
    stats_prepare = time.perf_counter() - t0
    budget = default_memory_budget() if max_memory is None else float(max_memory)
    if np.isfinite(budget):
        # The budget bounds the process: what it already holds (the evidence read,
        # the model, the imports) is not the grounder's to spend. At least a quarter
        # is kept, so that a tight budget still grounds (in more, smaller pieces).
        budget = max(budget - process_rss(), budget / 4)
    if temp_dir is not None:
        os.makedirs(temp_dir, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="mlnlite-ground-", dir=temp_dir)
    con = connect(budget / 4 if np.isfinite(budget) else None, tmp,
                  database=os.path.join(tmp, "ground.duckdb"))
    stats: dict[str, float] = {"estimate": float(sum(p.estimate for p in prep.plans)),
                               "seconds_prepare": stats_prepare}
    try:
        evidence = SqlEvidence(prep.ev, con)
        evidence.load_all()  # its counts leave results open, which a later load refuses
        builder = _NetworkBuilder(prep, False, break_hard)
        layout = None if break_hard else _dense_layout(prep, budget)
        if layout is not None:  # one pass: see _stream_to_disk
            stats["one_pass"] = 1.0
            _stream_to_disk(prep, builder, evidence, path, layout, budget, tmp,
                            propagate, say, t0, stats)
            return stats
        stats["one_pass"] = 0.0
        # 1. Every clause's groundings, as a table; violated ones counted and dropped.
        tables: list[tuple[int, str, list[_PredLit]]] = []
        soft_violated, hard_violated, raw = 0.0, 0, 0
        for origin, plan in enumerate(prep.plans):
            k = len(plan.pred_lits)
            if k == 0:
                builder.add(origin, plan)  # only comparisons: nothing to keep, maybe violated
                continue
            name = f"g{origin}"
            sql = evidence.compile(plan)
            if sql is None:
                con.execute(f"CREATE TABLE {name} ({', '.join(f'k{j} BIGINT' for j in range(k))})")  # type: ignore[attr-defined]
                for keys in plan.run_chunks():
                    cols = {f"k{j}": keys[:, j].astype(np.int64) for j in range(k)}
                    con.register("_mlnlite_in", pa.table(cols))  # type: ignore[attr-defined]
                    con.execute(f"INSERT INTO {name} SELECT * FROM _mlnlite_in")  # type: ignore[attr-defined]
                    con.unregister("_mlnlite_in")  # type: ignore[attr-defined]
            else:
                con.execute(f"CREATE TABLE {name} AS {sql}")  # type: ignore[attr-defined]
            dead = " AND ".join(f"k{j} = -1" for j in range(k))
            n_dead = con.execute(f"SELECT count(*) FROM {name} WHERE {dead}").fetchone()[0]  # type: ignore[attr-defined]
            if n_dead:
                if plan.clause.hard and not break_hard:
                    raise UnsatisfiableError(
                        f"the evidence violates hard clause '{plan.clause.text}' "
                        f"({n_dead} grounding{'s' if n_dead > 1 else ''} false)",
                        clause=plan.clause.text,
                        suggestion="check the evidence against this clause",
                    )
                if plan.clause.hard:
                    hard_violated += n_dead
                elif plan.clause.weight > 0:
                    soft_violated += plan.clause.weight * n_dead
                con.execute(f"DELETE FROM {name} WHERE {dead}")  # type: ignore[attr-defined]
            raw += con.execute(f"SELECT count(*) FROM {name}").fetchone()[0]  # type: ignore[attr-defined]
            tables.append((origin, name, plan.pred_lits))
            say("joins", (origin + 1) / len(prep.plans))
        stats["groundings"] = float(raw)
        stats["seconds_joins"] = time.perf_counter() - t0
        # 2. Atoms: per predicate, the keys any kept grounding mentions, sorted.
        builder.add_soft_evidence()
        soft_parts, builder.parts = builder.parts, []
        pred_keys: dict[int, np.ndarray] = {}
        required = builder._required_atoms()  # query atoms and open blocks, in no clause too
        for t in prep.ev.predicates.values():
            selects = [f"SELECT k{j} AS key FROM {name} WHERE k{j} >= 0"
                       for _, name, lits in tables for j, p in enumerate(lits)
                       if p.table.index == t.index]
            keys = np.zeros(0, np.int64)
            if selects:
                keys = con.execute(  # type: ignore[attr-defined]
                    f"SELECT DISTINCT key FROM ({' UNION ALL '.join(selects)}) ORDER BY key"
                ).fetchnumpy()["key"].astype(np.int64)
            soft = [k[0] for _, pr, _, k in soft_parts if int(pr[0]) == t.index]
            if soft:
                keys = union(keys, np.asarray(soft, np.int64).ravel())
            for extra in required.get(t.index, []):
                keys = union(keys, np.asarray(extra, np.int64))
            pred_keys[t.index] = keys
            builder.seen[t.index] = [keys] if len(keys) else []
        offsets, total = {}, 0
        for t in prep.ev.predicates.values():
            offsets[t.index] = total
            total += len(pred_keys[t.index])
        lit_dtype = np.int32 if 2 * total + 2 < 2**31 else np.int64
        # Key -> atom id as a direct table where the keys are dense (a binary search per
        # literal is the encoding's largest cost): at most 4 bytes a key, 1/16 of the budget.
        lookup: dict[int, np.ndarray] = {}
        lut_bytes = 0.0
        for p, keys in pred_keys.items():
            span = int(keys[-1]) + 1 if len(keys) else 0
            if 0 < span <= 4 * len(keys) + (1 << 16) and \
                    lut_bytes + span * 4 <= budget / 16:
                table = np.zeros(span, dtype=lit_dtype)
                table[keys] = np.arange(len(keys), dtype=lit_dtype) + (offsets[p] + 1)
                lookup[p] = table
                lut_bytes += span * 4
        sql_int = "INTEGER" if lit_dtype == np.int32 else "BIGINT"
        stats["seconds_atoms"] = time.perf_counter() - t0 - stats["seconds_joins"]
        # 3. Encoded, canonical rows per length, with their signed weight contributions.
        lengths_made: set[int] = set()

        radix = 2 * total + 2  # every code is below it
        codecs: dict[int, _RowCodec] = {}

        def put(length: int, mat: np.ndarray, origin: int, counts: np.ndarray) -> None:
            if length not in lengths_made:
                codecs[length] = _RowCodec(radix, length, lit_dtype)
                cols = codecs[length].declare(sql_int)
                con.execute(f"CREATE TABLE r{length} ({cols}, origin INTEGER, hard BOOLEAN, "  # type: ignore[attr-defined]
                            "cnt DOUBLE, wc DOUBLE)")
                lengths_made.add(length)
            sign = np.ones(len(mat))
            hard = bool(builder.origin_hard[origin])
            if length == 1 and not hard:
                flip = (mat[:, 0] & 1) == 1  # a soft unit !a of weight w is a of weight -w
                mat = mat.copy()
                mat[flip, 0] -= 1
                sign[flip] = -1.0
            cols = codecs[length].columns(mat)
            cols["origin"] = np.full(len(mat), origin, np.int32)
            cols["hard"] = np.full(len(mat), hard)
            cols["cnt"] = counts.astype(np.float64)
            cols["wc"] = (0.0 if hard else builder.origin_weight[origin]) * counts * sign
            con.register("_mlnlite_in", pa.table(cols))  # type: ignore[attr-defined]
            con.execute(f"INSERT INTO r{length} SELECT * FROM _mlnlite_in")  # type: ignore[attr-defined]
            con.unregister("_mlnlite_in")  # type: ignore[attr-defined]

        def encode(origin: int, preds: list[int], signs: list[bool], keys: np.ndarray) -> None:
            enc = np.zeros(keys.shape, dtype=lit_dtype)
            for j, p in enumerate(preds):
                col = keys[:, j]
                ok = col >= 0
                table = lookup.get(p)
                if table is not None:
                    ids = table[col[ok]]
                else:
                    ids = np.searchsorted(pred_keys[p], col[ok]).astype(lit_dtype)
                    ids += offsets[p] + 1
                enc[ok, j] = 2 * ids + (0 if signs[j] else 1)
            mat, counts = _merge_rows(_canonical_rows(enc))
            if len(mat) == 0:
                return
            lengths = np.count_nonzero(mat, axis=1)
            for length in unique(lengths):
                sel = lengths == length
                put(int(length), mat[sel][:, mat.shape[1] - length:], origin, counts[sel])

        for i, (origin, name, lits) in enumerate(tables):
            preds = [p.table.index for p in lits]
            signs = [p.positive for p in lits]
            reading = con.cursor()  # type: ignore[attr-defined]  # inserts go on meanwhile
            for keys in evidence.chunks(f"SELECT * FROM {name}", len(lits), con=reading):
                encode(origin, preds, signs, keys)
            reading.close()
            con.execute(f"DROP TABLE {name}")  # type: ignore[attr-defined]
            say("encode", (i + 1) / max(len(tables), 1))
        for origin, preds, signs, keys in soft_parts:
            encode(origin, [int(x) for x in preds], [bool(x) for x in signs],
                   keys.astype(np.int64))
        stats["seconds_encode"] = time.perf_counter() - t0 - stats["seconds_joins"] - \
            stats["seconds_atoms"]
        # 4. Merge identical rows (per length) and stream them to the file.
        atoms = _atom_table(builder)
        value = None
        if propagate and not break_hard:
            value = _forced_by_hard_rows(con, atoms, [codecs[n] for n in sorted(lengths_made)],
                                         budget / 4, stats)
        lost = 0.0
        if value is not None:
            from mlnlite.grounding.propagate import _simplify

            new_id = np.cumsum(value < 0) - 1
            atoms = _simplify(atoms, value)
            stats["propagated_atoms"] = float((value >= 0).sum())
        with NetworkWriter(path) as writer:
            for length in sorted(lengths_made):
                codec = codecs[length]
                cs, nc = codec.sql, len(codec.names)
                group = cs + (", hard" if break_hard else "")
                q = (f"SELECT {cs}, bool_or(hard) AS h, "
                     "coalesce(sum(wc) FILTER (WHERE NOT hard), 0) AS w, min(origin) AS o, "
                     "CASE WHEN bool_or(hard) THEN sum(cnt) FILTER (WHERE hard) "
                     f"ELSE sum(cnt) END AS m FROM r{length} GROUP BY {group} ORDER BY {cs}")
                for batch in con.sql(q).to_arrow_reader(FETCH_ROWS):  # type: ignore[attr-defined]
                    n = batch.num_rows
                    if n == 0:
                        continue
                    codes = codec.codes(lambda i, b=batch: b.column(i).to_numpy(), n)
                    hard = batch.column(nc).to_numpy(zero_copy_only=False).astype(bool)
                    w = batch.column(nc + 1).to_numpy(zero_copy_only=False).astype(float)
                    w[hard] = np.inf
                    lits = _decode(codes.ravel())
                    origin = batch.column(nc + 2).to_numpy(zero_copy_only=False)
                    mult = batch.column(nc + 3).to_numpy(zero_copy_only=False)
                    lengths = np.full(n, length)
                    if value is not None:
                        from mlnlite.grounding.propagate import simplify_rows

                        keep, ptr, lits, gone = simplify_rows(
                            value, new_id, np.arange(0, n * length + 1, length), lits, w, hard)
                        lost += gone
                        lengths, w, hard = np.diff(ptr), w[keep], hard[keep]
                        origin, mult = origin[keep], mult[keep]
                    writer.add(lengths, lits, w, hard, origin, mult)
                con.execute(f"DROP TABLE r{length}")  # type: ignore[attr-defined]
                say("merge", 1.0)
            stats.update({
                "evidence_violated_soft_weight": soft_violated + lost,
                "evidence_violated_hard_groundings": float(hard_violated),
                "clauses": float(writer.n_clauses),
                "seconds": time.perf_counter() - t0,
            })
            stats["seconds_merge"] = stats["seconds"] - stats["seconds_joins"] - \
                stats["seconds_atoms"] - stats["seconds_encode"]
            writer.close(atoms, stats)
    finally:
        con.close()  # type: ignore[attr-defined]
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    return stats


# Compare-exchange pairs that sort rows of 2, 3 or 4 codes (optimal sorting networks):
# a column-wise minimum/maximum per pair is several times faster than a per-row sort.
_NETWORKS = {2: [(0, 1)], 3: [(0, 1), (1, 2), (0, 1)],
             4: [(0, 1), (2, 3), (0, 2), (1, 3), (1, 2)]}


def _sort_rows(enc: np.ndarray) -> None:
    """Sort each row of ``enc`` in place."""
    pairs = _NETWORKS.get(enc.shape[1])
    if pairs is None:
        enc.sort(axis=1)
        return
    for i, j in pairs:
        lo = np.minimum(enc[:, i], enc[:, j])
        np.maximum(enc[:, i], enc[:, j], out=enc[:, j])
        enc[:, i] = lo


def _canonical_rows(enc: np.ndarray) -> np.ndarray:
    """Canonical rows of encoded ground clauses, as ``grounder._canonical_codes`` makes them.

    Each row sorted with zeros first, duplicate literals merged, tautologies and
    empty rows dropped; equal rows are not merged here (:func:`_merge_rows`).
    """
    if enc.shape[1] == 0:
        return enc
    from mlnlite.grounding.grounder import clear_repeats_and_tautologies

    _sort_rows(enc)
    clear_repeats_and_tautologies(enc)
    _sort_rows(enc)
    return enc[enc[:, -1] != 0]


def _merge_rows(mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Equal rows of one chunk merged: ``(distinct rows, counts)``.

    Merged per chunk before DuckDB's ``GROUP BY`` merges across chunks, so a
    row's weight is summed as the in-memory grounder sums it (``w * count``
    per clause), to the last bit.
    """
    from mlnlite.grounding.grounder import _pack_rows, unique_rows

    if len(mat) == 0:
        return mat, np.zeros(0)
    key = _pack_rows(mat)
    if key is None:
        uniq, inverse = unique_rows(mat)
        return uniq.astype(mat.dtype, copy=False), np.bincount(inverse, minlength=len(uniq))
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    return mat[first], np.bincount(inverse.ravel(), minlength=len(first))


class _RowCodec:
    """How the rows of one clause length are stored in DuckDB: one packed BIGINT or k columns.

    Codes are below ``radix``; where ``radix ** length`` fits in 62 bits a row is
    stored as the number whose base-``radix`` digits are its codes, so the merge
    groups and sorts one integer column (the same order: digits compare
    lexicographically), else as columns ``c0 ..``.
    """

    def __init__(self, radix: int, length: int, lit_dtype: type) -> None:
        self.radix, self.length, self.lit_dtype = radix, length, lit_dtype
        self.packed = length * float(np.log2(max(radix, 2))) < 62.0
        self.names = ["p"] if self.packed else [f"c{j}" for j in range(length)]
        self.sql = ", ".join(self.names)

    def declare(self, sql_int: str) -> str:
        return "p BIGINT" if self.packed else ", ".join(f"{c} {sql_int}" for c in self.names)

    def columns(self, mat: np.ndarray) -> dict[str, np.ndarray]:
        if not self.packed:
            return {f"c{j}": mat[:, j] for j in range(self.length)}
        key = mat[:, 0].astype(np.int64)
        for j in range(1, self.length):
            key *= self.radix
            key += mat[:, j]
        return {"p": key}

    def codes(self, column: Callable[[int], np.ndarray], n: int) -> np.ndarray:
        """Rows from the stored columns (``column(i)`` is the i-th as numpy)."""
        out = np.empty((n, self.length), dtype=self.lit_dtype)
        if not self.packed:
            for j in range(self.length):
                out[:, j] = column(j)
            return out
        key = np.asarray(column(0), dtype=np.int64).copy()
        for j in range(self.length - 1, -1, -1):
            out[:, j] = key % self.radix
            key //= self.radix
        return out


def _forced_by_hard_rows(con: object, atoms: GroundNetwork, codecs: list[_RowCodec],
                         limit: float, stats: dict[str, float]) -> np.ndarray | None:
    """Return the values hard units and blocks force (None if none), from the hard rows alone.

    The merged hard rows of every length (the ``r<length>`` tables) are read
    into a network with ``atoms``' atom table and blocks, and
    :func:`~mlnlite.grounding.propagate.forced_values` runs on it. If their
    literals would take more than ``limit`` bytes, nothing is propagated
    (``stats["propagation_skipped_hard_literals"]`` says how many there were).
    """
    from dataclasses import replace

    from mlnlite.grounding.grounder import _decode
    from mlnlite.grounding.propagate import forced_values

    n_lits = 0
    for codec in codecs:
        length, cs = codec.length, codec.sql
        n = con.execute(  # type: ignore[attr-defined]
            f"SELECT count(*) FROM (SELECT DISTINCT {cs} FROM r{length} WHERE hard)"
        ).fetchall()[0][0]
        n_lits += n * length
    # Per literal: the code, the decoded literal and propagation's working arrays
    # (atom, sign, values, masks): about 40 bytes.
    if n_lits * 40 > limit:
        stats["propagation_skipped_hard_literals"] = float(n_lits)
        return None
    if n_lits == 0 and atoms.n_blocks == 0:
        return None
    parts, origins, sizes = [], [], []
    for codec in codecs:
        length, cs = codec.length, codec.sql
        res = con.execute(  # type: ignore[attr-defined]  # the main merge's groups
            f"SELECT {cs}, min(origin) AS o FROM r{length} GROUP BY {cs} "
            f"HAVING bool_or(hard) ORDER BY {cs}").fetchnumpy()
        n = len(res["o"])
        if n == 0:
            continue
        codes = codec.codes(lambda i, r=res, c=codec: r[c.names[i]], n)
        parts.append(_decode(codes.ravel()))
        origins.append(np.asarray(res["o"], np.int32))
        sizes.append(np.full(n, length, np.int64))
    lits = np.concatenate(parts) if parts else np.zeros(0, np.int64)
    size = np.concatenate(sizes) if sizes else np.zeros(0, np.int64)
    m = len(size)
    hard_net = replace(
        atoms, clause_ptr=np.concatenate([[0], np.cumsum(size)]).astype(np.int64),
        clause_lits=lits, weights=np.full(m, np.inf), hard=np.ones(m, bool),
        clause_origin=np.concatenate(origins) if origins else np.zeros(0, np.int32),
        multiplicity=np.ones(m))
    value = forced_values(hard_net)
    return value if (value >= 0).any() else None


# ---------------------------------------------------------------- one-pass streaming
# ground_to_disk's fast path. Atoms are numbered before any grounding is seen, from
# the domains: a literal's dense atom id is its predicate's offset plus its key (the
# mixed radix of its constants' positions), in the predicates' order, so the rows
# come out of the join already numbered, sorted as the network's compact ids will
# sort them (a compact id is the rank of the dense one among the atoms that occur:
# a monotone map). Each canonical row is packed with its origin into one int64
# (mlnlite.grounding.rows) and appended to one of SPILL_BUCKETS files per length by
# the range of its first code; the buckets are read back in order, sorted and merged
# by one compiled pass (the in-memory grounder's sums, in its order), renumbered and
# streamed to the writer. The groundings pass through DuckDB once (the join), the
# disk once (the spill), and no GROUP BY runs.
SPILL_BUCKETS = 64  # per clause length; consecutive buckets are read back together
MIN_MERGE_ROWS = 1 << 16  # rows read back at once at least (tests set 1: a bucket at a time)


class _Spill:
    """Packed rows appended to range buckets on disk, one file per (length, bucket)."""

    def __init__(self, folder: str, radix_bits: int, tag_bits: int, widest: int) -> None:
        self.folder, self.radix_bits = folder, radix_bits
        # a row of length n is >= 1 << first_shift[n] (its first code is >= 2)
        self.first_shift = np.array([tag_bits + radix_bits * max(n - 1, 0)
                                     for n in range(widest + 1)], dtype=np.int64)
        self.counts = np.zeros(widest * SPILL_BUCKETS, dtype=np.int64)
        self.rows = np.zeros(widest * SPILL_BUCKETS, dtype=np.int64)
        self.files: dict[int, object] = {}

    def _name(self, b: int) -> str:
        return os.path.join(self.folder, f"spill-{b}.bin")

    def add(self, keys: np.ndarray, lengths: np.ndarray) -> None:
        from mlnlite.grounding.rows import bucket_rows

        out = np.empty_like(keys)
        self.counts[:] = 0
        bucket_rows(keys, lengths, self.first_shift, self.radix_bits, SPILL_BUCKETS, out,
                    self.counts)
        at = 0
        for b in np.flatnonzero(self.counts):
            n = int(self.counts[b])
            fh = self.files.get(int(b))
            if fh is None:
                fh = self.files[int(b)] = open(self._name(int(b)), "wb",  # noqa: SIM115
                                               buffering=1 << 18)  # closed in finish()
            fh.write(out[at:at + n].data)  # type: ignore[attr-defined]
            at += n
            self.rows[b] += n

    def finish(self) -> None:
        for fh in self.files.values():
            fh.close()  # type: ignore[attr-defined]

    def lengths(self) -> list[int]:
        return sorted({int(b) // SPILL_BUCKETS + 1 for b in np.flatnonzero(self.rows)})

    def groups(self, length: int, max_rows: int) -> Iterator[np.ndarray]:
        """Yield the rows of ``length`` sorted, in consecutive buckets of <= ``max_rows`` rows."""
        lo = (length - 1) * SPILL_BUCKETS
        group: list[int] = []
        size = 0
        for b in [*range(lo, lo + SPILL_BUCKETS), None]:
            n = int(self.rows[b]) if b is not None else 0
            if group and (b is None or size + n > max_rows):
                parts = [np.fromfile(self._name(g), dtype=np.int64) for g in group]
                for g in group:
                    os.unlink(self._name(g))
                keys = parts[0] if len(parts) == 1 else np.concatenate(parts)
                del parts
                keys.sort()
                yield keys
                group, size = [], 0
            if b is not None and n:
                group.append(b)
                size += n


def _dense_layout(prep: object, budget: float) -> tuple[np.ndarray, int, int, int] | None:
    """``(dense offset per predicate index, atoms, origins, widest clause)``, or None.

    A predicate whose literals never stay (closed-world, no unknown atom, not a
    query) takes no dense ids. None where the fast path cannot run: a packed row of
    the widest clause with its tag must fit 63 bits, the codes int32, and the
    per-atom arrays (a flag and a compact id, 5 bytes an atom) 1/8 of the budget.
    """
    preds = list(prep.ev.predicates.values())  # type: ignore[attr-defined]
    offsets = np.zeros(max((t.index for t in preds), default=-1) + 1, dtype=np.int64)
    total = 0
    for t in preds:
        offsets[t.index] = total
        if _keeps_literals(t):
            total += int(t.n_atoms)
    # The most literals a row can keep (evidence-only predicates' literals never stay).
    widest = max((sum(_keeps_literals(q.table) for q in p.pred_lits)
                  for p in prep.plans), default=1)  # type: ignore[attr-defined]
    widest = max(widest, 1)
    n_origins = len(prep.plans) + sum(len(t.soft_keys) for t in preds)  # type: ignore[attr-defined]
    radix_bits, tag_bits = _bits(2 * total + 2), _bits(2 * n_origins + 2)
    if radix_bits > 31 or widest * radix_bits + tag_bits > 63 or total * 5 > budget / 8:
        return None
    return offsets, total, n_origins, widest


def _keeps_literals(t: object) -> bool:
    """Whether a literal of predicate table ``t`` can stay in a ground clause.

    Not for a closed-world predicate with no unknown atom that is not a query:
    evidence decides each of its atoms, so its literals are always removed.
    """
    return not (t.closed_world and len(t.unknown_keys) == 0  # type: ignore[attr-defined]
                and not t.is_query)  # type: ignore[attr-defined]


def _bits(n: int) -> int:
    """Bits that hold the numbers ``0 .. n - 1``."""
    return max(int(n - 1).bit_length(), 1)


def _stream_to_disk(prep: object, builder: object, evidence: SqlEvidence, path: object,
                    layout: tuple[np.ndarray, int, int, int], budget: float, tmp: str,
                    propagate: bool, say: Callable[[str, float], None], t0: float,
                    stats: dict[str, float]) -> None:
    """ground_to_disk's one-pass path (see the comment above :data:`SPILL_BUCKETS`)."""
    from mlnlite.errors import UnsatisfiableError
    from mlnlite.grounding.network_file import NetworkWriter
    from mlnlite.grounding.rows import encode_rows, merge_sorted_rows

    offsets, total, n_origins, widest = layout
    radix_bits, tag_bits = _bits(2 * total + 2), _bits(2 * n_origins + 2)
    seen = np.zeros(total + 1, dtype=bool)
    spill = _Spill(tmp, radix_bits, tag_bits, widest)
    hard_rows: list[np.ndarray] = []  # packed hard rows with their tags (propagation)
    origin_hard = builder.origin_hard  # type: ignore[attr-defined]
    sizes = {t.index: _keeps_literals(t)
             for t in prep.ev.predicates.values()}  # type: ignore[attr-defined]
    soft_violated, raw = 0.0, 0

    def put(origin: int, preds: list[int], signs: list[bool], keys: np.ndarray) -> int:
        for j, p in enumerate(preds):
            if not sizes[p] and (keys[:, j] >= 0).any():  # the layout's premise
                raise AssertionError(f"a literal of predicate {p} without dense ids stayed")
        out_key = np.empty(len(keys), np.int64)
        out_len = np.empty(len(keys), np.int64)
        hard = bool(origin_hard[origin])
        m, dead = encode_rows(keys, offsets[preds], np.array([not s for s in signs], np.int64),
                              radix_bits, tag_bits, 2 * origin, not hard, seen, out_key,
                              out_len)
        if m:
            spill.add(out_key[:m], out_len[:m])
            if hard and propagate:
                hard_rows.append(out_key[:m].copy())
        return dead

    try:
        for origin, plan in enumerate(prep.plans):  # type: ignore[attr-defined]
            k = len(plan.pred_lits)
            if k == 0:
                builder.add(origin, plan)  # type: ignore[attr-defined]  # only comparisons
                continue
            sql = evidence.compile(plan)
            # Only the columns of literals that can stay leave DuckDB: an evidence-only
            # predicate's column is -1 in every row (the layout's premise), so it is
            # filled here, not computed and copied through Arrow (at 10^8 clubs
            # clauses, two of the four columns).
            stay = [j for j, p in enumerate(plan.pred_lits) if sizes[p.table.index]]
            chunks = (plan.run_chunks() if sql is None else
                      evidence.chunks(sql, k, columns=stay))
            preds = [p.table.index for p in plan.pred_lits]
            signs = [p.positive for p in plan.pred_lits]
            n_dead = 0
            for keys in chunks:
                keys = np.ascontiguousarray(keys, dtype=np.int64)
                dead = put(origin, preds, signs, keys)
                n_dead += dead
                raw += len(keys) - dead
            if n_dead and plan.clause.hard:
                raise UnsatisfiableError(
                    f"the evidence violates hard clause '{plan.clause.text}' "
                    f"({n_dead} grounding{'s' if n_dead > 1 else ''} false)",
                    clause=plan.clause.text,
                    suggestion="check the evidence against this clause",
                )
            if n_dead and plan.clause.weight > 0:
                soft_violated += plan.clause.weight * n_dead
            say("joins", (origin + 1) / len(prep.plans))  # type: ignore[attr-defined]
        builder.add_soft_evidence()  # type: ignore[attr-defined]
        soft_parts, builder.parts = builder.parts, []  # type: ignore[attr-defined]
        for origin, pr, sg, keys in soft_parts:
            put(origin, [int(x) for x in pr], [bool(x) for x in sg],
                np.ascontiguousarray(keys, dtype=np.int64))
    finally:
        spill.finish()
    evidence.con.close()  # type: ignore[attr-defined]  # its buffers go before the merge
    stats["groundings"] = float(raw)
    stats["seconds_stream"] = time.perf_counter() - t0
    # Atoms: the dense ids that occur (or must be there: query atoms, open blocks).
    for p, extra in builder._required_atoms().items():  # type: ignore[attr-defined]
        for keys in extra:
            seen[np.asarray(keys, np.int64) + offsets[p]] = True
    for t in prep.ev.predicates.values():  # type: ignore[attr-defined]
        if not sizes[t.index]:
            builder.seen[t.index] = []  # type: ignore[attr-defined]
            continue
        keys = np.flatnonzero(seen[offsets[t.index]:offsets[t.index] + int(t.n_atoms)])
        builder.seen[t.index] = [keys] if len(keys) else []  # type: ignore[attr-defined]
    compact = (np.cumsum(seen, dtype=np.int64) - 1).astype(np.int32)  # dense -> compact atom
    atoms = _atom_table(builder)
    ow = np.asarray(builder.origin_weight, dtype=np.float64)  # type: ignore[attr-defined]
    oh = np.asarray(origin_hard, dtype=bool)

    def merged(keys: np.ndarray, length: int) -> tuple[np.ndarray, ...]:
        n = len(keys)
        lits = np.empty(n * length, np.int32)
        w, hard = np.empty(n), np.empty(n, bool)
        origin, mult = np.empty(n, np.int32), np.empty(n)
        u = merge_sorted_rows(keys, length, radix_bits, tag_bits, compact, ow, oh, lits, w,
                              hard, origin, mult)
        return length, lits[:u * length], w[:u], hard[:u], origin[:u], mult[:u]

    value = None
    if propagate and (hard_rows or atoms.n_blocks):
        rows = np.concatenate(hard_rows) if hard_rows else np.zeros(0, np.int64)
        hard_rows.clear()
        row_len = np.zeros(len(rows), np.int64)
        for n in range(1, widest + 1):  # a row's length from its packed value
            row_len[rows >= (1 << int(spill.first_shift[n]))] = n
        n_lits = int(row_len.sum())  # an upper bound (before merging)
        if n_lits * 40 > budget / 4:
            stats["propagation_skipped_hard_literals"] = float(n_lits)
        else:
            parts = []
            for n in range(1, widest + 1):
                sel = np.sort(rows[row_len == n])
                if len(sel):
                    _, lits, _, _, origin, _ = merged(sel, n)
                    parts.append((np.full(len(origin), n, np.int64), lits, origin))
            value = _forced_values(atoms, parts)
        del rows, row_len
    stats["seconds_atoms"] = time.perf_counter() - t0 - stats["seconds_stream"]
    new_id = None
    if value is not None:
        from mlnlite.grounding.propagate import _simplify

        new_id = np.cumsum(value < 0) - 1
        atoms = _simplify(atoms, value)
        stats["propagated_atoms"] = float((value >= 0).sum())
    max_rows = max(int(budget / 8 / 40), MIN_MERGE_ROWS)  # ~40 bytes a row while merging
    lost = 0.0
    # DuckDB is closed: the incidence's slots may take 40% of the budget (one range of
    # atoms, one read of the clause files, up to 3 * 10^8 literals in 4 GB).
    with NetworkWriter(path, incidence_bytes=0.4 * budget) as writer:  # type: ignore[arg-type]
        for length in spill.lengths():
            for keys in spill.groups(length, max_rows):
                lengths, lits, w, hard, origin, mult = merged(keys, length)
                del keys
                if value is not None:
                    from mlnlite.grounding.propagate import simplify_rows

                    n = len(w)
                    keep, ptr, lits, gone = simplify_rows(
                        value, new_id, np.arange(0, n * length + 1, length),
                        lits.astype(np.int64), w, hard)
                    lost += gone
                    lengths, w, hard = np.diff(ptr), w[keep], hard[keep]
                    origin, mult = origin[keep], mult[keep]
                writer.add(lengths, lits, w, hard, origin, mult)
            say("merge", 1.0)
        stats.update({
            "evidence_violated_soft_weight":
                soft_violated + builder.soft_violated + lost,  # type: ignore[attr-defined]
            "evidence_violated_hard_groundings": 0.0,
            "clauses": float(writer.n_clauses),
        })
        stats["seconds_merge"] = time.perf_counter() - t0 - stats["seconds_stream"] - \
            stats["seconds_atoms"]
        stats["seconds"] = time.perf_counter() - t0  # before the incidence (the writer's)
        writer.close(atoms, stats)


def _forced_values(atoms: GroundNetwork, parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
                   ) -> np.ndarray | None:
    """Values the blocks and the distinct hard rows force (None if none).

    ``parts``: the hard rows' ``(lengths, signed literals, origins)``.
    """
    from dataclasses import replace

    from mlnlite.grounding.propagate import forced_values

    def cat(i: int, dtype: type) -> np.ndarray:
        return np.concatenate([p[i] for p in parts]).astype(dtype) if parts else \
            np.zeros(0, dtype)

    size, lits, origin = cat(0, np.int64), cat(1, np.int64), cat(2, np.int32)
    m = len(size)
    hard_net = replace(
        atoms, clause_ptr=np.concatenate([[0], np.cumsum(size)]).astype(np.int64),
        clause_lits=lits, weights=np.full(m, np.inf), hard=np.ones(m, bool),
        clause_origin=origin, multiplicity=np.ones(m))
    value = forced_values(hard_net)
    return value if (value >= 0).any() else None
