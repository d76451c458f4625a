"""Cutting-plane MAP whose separation oracle is SQL in DuckDB.

:class:`SqlClauseSource` is a :class:`~mlnlite.inference.map.cpi.ClauseSource`
like :class:`~mlnlite.inference.map.lazy.LazyClauseSource` (same atoms, blocks,
row keys and weights: it inherits them), but it finds the ground clauses a state
violates in DuckDB rather than in numpy. The current assignment of the query
atoms lives in DuckDB: per predicate a table ``q<i>`` of the unknown atoms the
state makes true, beside a table ``et<i>`` of the evidence's true atoms, and a
view ``t<i>`` over both (the atoms the state makes true; every other atom is
false: the state decides them all). Each first-order clause's violated mode
(:class:`~mlnlite.grounding.joins.ClausePlan` with ``mode="violated"``) compiles
once to one query (:meth:`mlnlite.grounding.sql.SqlEvidence.compile` with
``violated=True``): its negative literals are scans of ``t<i>`` joined on shared
variables, variables no literal binds range over their type's table, each
positive literal is an anti-join on ``t<i>`` (the atom must not be true), and
comparisons filter as in grounding. Per round only ``q<i>`` is rewritten (the
state's true atoms), and the queries run again; DuckDB spills its joins to disk
beyond its memory limit, so a clause whose full grounding is far beyond RAM is
separated by a join, never by holding its groundings.

Clauses with no SQL form (functions, ``substr``, over
:data:`~mlnlite.grounding.sql.MAX_SQL_LITERALS` literals) are separated in
numpy as :class:`LazyClauseSource` does (``sql_fallback_clauses`` counts them);
negative-weight clauses, which cost when satisfied, are ground once in full,
in DuckDB (ordinary grounding's SQL).

What a result proves: :func:`~mlnlite.inference.map.cpi.solve_cpi` stops when
a round adds no clause outside the active set; if the last active-set solve
was proved optimal by the exact solver (MIP/RC2), no grounding outside the
active set is violated by its state, so that state is optimal for the whole
network (``optimal``). If a solve was not proved (time limit), the state is
only the best found and nothing is claimed.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable

import numpy as np

from mlnlite.grounding.joins import ClausePlan, GroundedClause
from mlnlite.inference.map.lazy import LazyClauseSource


class SqlClauseSource(LazyClauseSource):
    """Violated ground clauses of a model for each state, found by SQL in DuckDB.

    Parameters are those of :class:`~mlnlite.inference.map.lazy.LazyClauseSource`, and:

    max_memory : float, optional
        DuckDB's memory limit in bytes (it spills to ``temp_dir`` beyond it).
    temp_dir : str, optional
        Where DuckDB spills (default: a fresh folder under the system's temporary one).
    """

    def __init__(self, *args: object, max_memory: float | None = None,
                 temp_dir: str | None = None, **kwargs: object) -> None:
        # The model, evidence, query and options go to LazyClauseSource unchanged.
        self._max_memory = max_memory
        self._temp_dir = temp_dir
        self._con = None
        self.sql_fallback_clauses = 0
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    # ----------------------------------------------------------- connection
    def _connect(self) -> None:
        """Open DuckDB and load the type tables and the evidence's true atoms (once)."""
        if self._con is not None:
            return
        import pyarrow as pa

        from mlnlite.grounding.sql import SqlEvidence, connect

        if self._temp_dir is not None:
            os.makedirs(self._temp_dir, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix="mlnlite-cpi-", dir=self._temp_dir)
        self._con = connect(self._max_memory, tmp)
        self._tmp = tmp
        self._sql = SqlEvidence(self.ev, self._con)
        self._state_cols: dict[str, list[str]] = {}
        for name, t in self.ev.predicates.items():
            cols = ["key"] + [f"a{j}" for j in range(t.decl.arity)]
            decl = ", ".join(["key BIGINT"] + [f"a{j} INTEGER" for j in range(t.decl.arity)])
            self._con.execute(f"CREATE TEMP TABLE et{t.index} ({decl})")  # type: ignore[attr-defined]
            self._con.execute(f"CREATE TEMP TABLE q{t.index} ({decl})")  # type: ignore[attr-defined]
            true = np.asarray(t.true_keys, np.int64)
            if len(true):
                self._con.register("_mlnlite_in", pa.table(self._key_columns(t, true)))  # type: ignore[attr-defined]
                self._con.execute(f"INSERT INTO et{t.index} SELECT * FROM _mlnlite_in")  # type: ignore[attr-defined]
                self._con.unregister("_mlnlite_in")  # type: ignore[attr-defined]
            self._con.execute(  # type: ignore[attr-defined]
                f"CREATE TEMP VIEW t{t.index} AS SELECT * FROM et{t.index} "
                f"UNION ALL SELECT * FROM q{t.index}")
            self._state_cols[name] = cols
        self._queries: dict[int, tuple[ClausePlan, str | None]] = {}

    @staticmethod
    def _key_columns(t: object, keys: np.ndarray) -> dict[str, np.ndarray]:
        cols = {"key": keys}
        for j, (dom, stride) in enumerate(zip(t.domains, t.strides, strict=True)):  # type: ignore[attr-defined]
            cols[f"a{j}"] = ((keys // stride) % max(len(dom), 1)).astype(np.int32)
        return cols

    def close(self) -> None:
        """Close the DuckDB connection and remove its spill folder."""
        if self._con is not None:
            import shutil

            self._con.close()  # type: ignore[attr-defined]
            self._con = None
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __del__(self) -> None:  # noqa: D105
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()

    # -------------------------------------------------------------- clauses
    def _ground_in_full(self, plan: ClausePlan) -> GroundedClause:
        """Every grounding of a negative-weight clause, by ordinary grounding's SQL."""
        from mlnlite.grounding.sql import _SqlPlan

        self._connect()
        sql = self._sql.compile(plan)
        return plan.run() if sql is None else _SqlPlan(plan, sql, self._sql).run()

    def _write_state(self, state: np.ndarray) -> None:
        """Replace the tables ``q<i>`` by the unknown atoms ``state`` makes true."""
        import pyarrow as pa

        for name, t in self.ev.predicates.items():
            keys, lo = self.unknown[name], self.offset[name]
            self._con.execute(f"DELETE FROM q{t.index}")  # type: ignore[union-attr]
            if len(keys) == 0:
                continue
            true = keys[state[lo : lo + len(keys)]]
            if len(true) == 0:
                continue
            self._con.register("_mlnlite_in", pa.table(self._key_columns(t, true)))  # type: ignore[union-attr]
            self._con.execute(f"INSERT INTO q{t.index} SELECT * FROM _mlnlite_in")  # type: ignore[union-attr]
            self._con.unregister("_mlnlite_in")  # type: ignore[union-attr]

    def _query(self, origin: int) -> tuple[ClausePlan, str | None]:
        """Return the clause's violated-mode plan (on the evidence) and its SQL (None: numpy)."""
        got = self._queries.get(origin)
        if got is None:
            plan = ClausePlan(self.clauses[origin], self._state_tables(
                np.zeros(self.n_atoms, bool)), mode="violated")
            sql = self._sql.compile(plan, violated=True)
            if sql is None:
                self.sql_fallback_clauses += 1
            got = self._queries[origin] = (plan, sql)
        return got

    def _violated_finder(self, state: np.ndarray) -> Callable[[int, object], GroundedClause]:
        """Write the state to DuckDB; return ``find``: a clause's violated groundings by SQL."""
        self._connect()
        self._write_state(state)
        in_numpy: list[object] = []  # the state's tables, built once if a clause needs numpy

        def find(origin: int, clause: object) -> GroundedClause:
            plan, sql = self._query(origin)
            if sql is None:
                if not in_numpy:
                    in_numpy.append(self._state_tables(state))
                return ClausePlan(clause, in_numpy[0], mode="violated").run()  # type: ignore[arg-type]
            k = len(plan.pred_lits)
            res = self._con.execute(sql).fetchnumpy()  # type: ignore[union-attr]
            n = len(res["k0"]) if k else 0
            keys = np.empty((n, k), dtype=np.int64)
            for j in range(k):
                keys[:, j] = res[f"k{j}"]
            return GroundedClause(plan.pred_lits, keys, n, plan.estimate, None)

        return find


__all__ = ["SqlClauseSource"]
