"""The grounder: a model and evidence in, a :class:`GroundNetwork` out.

Pipeline: domains from model and database -> first-order clauses (CNF) ->
evidence tables -> one join plan per clause, whose size bound is shown before
anything is grounded -> groundings that evidence does not decide -> atoms
numbered, literals signed, tautologies dropped, duplicates merged (per clause,
then across clauses unless grounding for learning) -> hard unit clauses and
blocks propagated -> the network's arrays.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from mlnlite._sorted_sets import union, unique
from mlnlite.errors import GroundingTooLargeError, MLNTimeLimitError, UnsatisfiableError
from mlnlite.grounding.evidence import (
    EvidenceCache,
    EvidenceTables,
    PredicateTable,
    QuerySpec,
    build_evidence,
    fixed_query_atoms,
    is_member,
    parse_query,
)
from mlnlite.grounding.joins import ClausePlan
from mlnlite.grounding.memory import (
    DEFAULT_MEMORY_SHARE,
    available_memory,
    format_bytes,
    process_rss,
)
from mlnlite.grounding.network import GroundNetwork
from mlnlite.grounding.propagate import propagate_units
from mlnlite.logic.cnf import FOClause, model_clauses
from mlnlite.logic.database import Database
from mlnlite.logic.model import MLN, Domains

DEFAULT_MAX_CLAUSES = 50_000_000
# Peak bytes of grounding per ground clause of the estimate, per literal and per clause,
# on top of what the process held before: measured 191, 212 and 264 bytes for 2-, 3-
# and 4-literal clauses (bench/RESULTS.md, session 5), rounded up to 208, 248, 288.
PEAK_BYTES_PER_LITERAL = 40
PEAK_BYTES_PER_CLAUSE = 128
# Predicates of at most this many atoms note the atoms seen in one flag per atom (the
# atoms are numbered from the flags, no sort); larger ones keep sorted key arrays.
DENSE_SEEN_ATOMS = 1 << 20


def default_memory_budget() -> float:
    """Return the default budget of peak memory: what the process holds plus 80% of what is free."""
    return process_rss() + DEFAULT_MEMORY_SHARE * available_memory()


def estimate_bytes(plans: Sequence[ClausePlan]) -> float:
    """Return an upper bound on grounding's peak bytes, from the join plans' size bounds."""
    return float(
        sum(
            p.estimate * (PEAK_BYTES_PER_CLAUSE + PEAK_BYTES_PER_LITERAL * len(p.pred_lits))
            for p in plans
        )
    )


@dataclass(frozen=True)
class ClauseEstimate:
    """An upper bound on the ground clauses of one first-order clause, before grounding."""

    clause: FOClause
    origin: int
    bound: float


@dataclass
class _Prepared:
    mln: MLN
    ev: EvidenceTables
    clauses: list[FOClause]
    plans: list[ClausePlan]


def _prepare(
    mln: MLN,
    db: Database | None,
    query: Iterable[str | QuerySpec] | str,
    closed_world: Iterable[str],
    open_world: Iterable[str],
    training: bool,
    domains: Domains | None = None,
    open_unmentioned: bool = False,
    evidence_cache: EvidenceCache | None = None,
) -> _Prepared:
    db = db if db is not None else Database()
    specs = query_specs(mln, query)
    domains = domains or Domains.build(mln, [db])
    clauses = model_clauses(mln, domains)
    ev = build_evidence(
        mln,
        db,
        specs,
        closed_world,
        open_world,
        training=training,
        domains=domains,
        open_unmentioned=open_unmentioned,
        cache=evidence_cache,
    )
    plans = [ClausePlan(c, ev) for c in clauses]
    return _Prepared(mln, ev, clauses, plans)


def _formula_location(mln: MLN, clause: object) -> object:
    # Where the formula of the largest clause was written (the error points there).
    try:
        return mln.formulas[clause.formula_index].location  # type: ignore[attr-defined]
    except (AttributeError, IndexError):
        return None


def query_specs(mln: MLN, query: Iterable[str | QuerySpec] | str) -> list[QuerySpec]:
    """Return the query as specs, from ``"P,Q(x,A)"`` text, strings or specs."""
    if isinstance(query, str):
        return parse_query(query, mln)
    specs: list[QuerySpec] = []
    for q in query:
        specs.extend([q] if isinstance(q, QuerySpec) else parse_query(q, mln))
    return specs


def estimate(
    mln: MLN,
    db: Database | None = None,
    query: Iterable[str | QuerySpec] | str = (),
    closed_world: Iterable[str] = (),
    open_world: Iterable[str] = (),
    *,
    training: bool = False,
    open_unmentioned: bool = False,
) -> list[ClauseEstimate]:
    """Return an upper bound on the number of ground clauses of every first-order clause.

    The bound follows the join plan: the product, over its steps, of the atom
    list a generator contributes (or the domain of an expanded variable). It
    is computed from evidence sizes only, without grounding.
    """
    prep = _prepare(mln, db, query, closed_world, open_world, training, None, open_unmentioned)
    return [
        ClauseEstimate(c, i, p.estimate)
        for i, (c, p) in enumerate(zip(prep.clauses, prep.plans, strict=True))
    ]


def ground(
    mln: MLN,
    db: Database | None = None,
    query: Iterable[str | QuerySpec] | str = (),
    closed_world: Iterable[str] = (),
    open_world: Iterable[str] = (),
    *,
    training: bool = False,
    max_clauses: float = DEFAULT_MAX_CLAUSES,
    propagate: bool | None = None,
    progress: bool | Callable[[int, int, str], None] = False,
    domains: Domains | None = None,
    on_estimate: Callable[[float], None] | None = None,
    break_hard: bool = False,
    open_unmentioned: bool = False,
    max_memory: float | None = None,
    deadline: float = math.inf,
    grounder: str = "memory",
    evidence_cache: EvidenceCache | None = None,
) -> GroundNetwork:
    """Ground ``mln`` given evidence ``db``.

    Parameters
    ----------
    query
        Query predicates (``"Smokes,Cancer"``, ``["advisedBy(x,Ida)"]``): open-world,
        and their unknown atoms are the network's query atoms.
    closed_world, open_world
        Per-predicate overrides of the world assumption (Alchemy's ``-cw``/``-ow``).
        By default every non-query predicate is closed-world, as in Alchemy.
    open_unmentioned
        mlnlite's earlier rule: a non-query predicate without atoms in ``db`` is
        open-world (its atoms unknown) unless ``closed_world`` names it.
    training
        Ground for weight learning: the query predicates' database atoms are labels
        (``network.truth``), not evidence, and rows are not merged across clauses.
    max_clauses
        Refuse (before grounding) when the estimated number of ground clauses
        exceeds this.
    max_memory
        Refuse (before allocating) when the peak memory estimated from the join
        plans exceeds this many bytes; by default 80% of the memory psutil
        reports available. The joins run in chunks, and the groundings held are
        compact, so the peak follows the estimate.
    propagate
        Propagate hard unit clauses and blocks (default: on, off when training).
    progress
        ``True`` for a progress bar on stderr, or a callback ``(done, total, clause)``.
    on_estimate
        Called with the upper bound on the number of ground clauses before grounding.
    break_hard
        Do not raise where evidence alone violates a hard clause: count those
        groundings (``stats["evidence_violated_hard_groundings"]``) and keep the
        rest, for solvers that minimise broken hard clauses. Implies no propagation.
    deadline
        A ``time.perf_counter()`` value: past it grounding stops between chunks of
        a join with :class:`~mlnlite.errors.MLNTimeLimitError`.
    grounder
        ``"memory"`` (default): joins in numpy; ``"duckdb"``: every clause's joins
        in DuckDB (:mod:`mlnlite.grounding.sql`; the same network); ``"auto"``:
        DuckDB where the join plans' bound exceeds the memory budget.
    evidence_cache
        An :class:`~mlnlite.grounding.evidence.EvidenceCache`: ``db``'s atoms loaded
        by an earlier call with this cache are not loaded again (``db`` must not
        have changed since). The in-memory grounder only.
    """
    if grounder not in ("memory", "duckdb", "auto"):
        raise ValueError(f"grounder must be 'memory', 'duckdb' or 'auto', not {grounder!r}")
    if grounder != "memory":
        from mlnlite.grounding.sql import choose_grounder, ground_in_duckdb

        if grounder == "duckdb" or choose_grounder(
            mln, db, query, closed_world, open_world, training=training, domains=domains,
            open_unmentioned=open_unmentioned, max_memory=max_memory,
        ) == "duckdb":
            return ground_in_duckdb(
                mln, db, query, closed_world, open_world, training=training,
                max_clauses=max_clauses, propagate=propagate, progress=progress,
                domains=domains, on_estimate=on_estimate, break_hard=break_hard,
                open_unmentioned=open_unmentioned, max_memory=max_memory,
            )
    from mlnlite.grounding.sql import _prepare_key, _take_chosen

    t0 = time.perf_counter()
    # Where choose_grounder (here, or the CLI's --grounder auto) just indexed this
    # evidence to estimate, take its index instead of indexing again.
    prep = _take_chosen(_prepare_key(mln, db, query, closed_world, open_world, training,
                                     domains, open_unmentioned)) or _prepare(
        mln, db, query, closed_world, open_world, training, domains, open_unmentioned,
        evidence_cache)
    total_bound = sum(p.estimate for p in prep.plans)
    if on_estimate is not None:
        on_estimate(float(total_bound))
    if total_bound > max_clauses:
        worst = sorted(zip(prep.plans, prep.clauses, strict=True), key=lambda x: -x[0].estimate)[:3]
        lines = "; ".join(f"{p.estimate:.3g} for {c.text}" for p, c in worst)
        raise GroundingTooLargeError(
            f"grounding could produce up to {total_bound:.3g} clauses, above the limit of "
            f"{max_clauses:.3g} ({lines})",
            estimate=float(total_bound),
            limit=float(max_clauses),
            location=_formula_location(prep.mln, worst[0][1]),
            suggestion="raise the limit (--max-clauses), add evidence, or use lazy inference",
        )
    # The budget bounds the process's peak: what it holds now counts too.
    budget = default_memory_budget() if max_memory is None else float(max_memory)
    held = process_rss()
    need = estimate_bytes(prep.plans)
    if held + need > budget:
        worst = sorted(zip(prep.plans, prep.clauses, strict=True), key=lambda x: -x[0].estimate)[:3]
        lines = "; ".join(f"{p.estimate:.3g} for {c.text}" for p, c in worst)
        source = (
            "the --max-memory budget"
            if max_memory is not None
            else ("80% of the memory available now")
        )
        raise GroundingTooLargeError(
            f"grounding could need up to {format_bytes(need)} of memory (up to "
            f"{total_bound:.3g} ground clauses: {lines}) on top of the {format_bytes(held)} "
            f"held, above {source} ({format_bytes(budget)})",
            suggestion="add evidence or make predicates closed-world (-cw) so fewer "
            "groundings remain, raise --max-memory if the machine has the memory, or use "
            "lazy inference (infer --lazy)",
            estimate=float(need),
            limit=float(budget),
            location=_formula_location(prep.mln, worst[0][1]),
        )
    builder = _NetworkBuilder(prep, training, break_hard)
    bar = _progress(progress, len(prep.plans))
    if math.isfinite(deadline):
        builder.check = _deadline_check(deadline, len(prep.plans))
    for origin, plan in enumerate(prep.plans):
        builder.origin_now = origin
        builder.add(origin, plan)
        bar(origin + 1, len(prep.plans), plan.clause.text)
    builder.add_soft_evidence()
    if propagate is None:
        # Propagating hard units is only sound where every hard clause must hold.
        propagate = not (training or break_hard)
    net = builder.build(propagate=propagate)
    if break_hard:
        net.stats["evidence_violated_hard_groundings"] = float(builder.hard_violated)
    net.stats.update(
        {
            "seconds": time.perf_counter() - t0,
            "estimate": float(total_bound),
            "first_order_clauses": float(len(prep.clauses)),
        }
    )
    return net


def _deadline_check(deadline: float, total: int) -> Callable[[int], None]:
    """Return a check that raises once ``deadline`` (a perf_counter value) is past."""

    def check(origin: int) -> None:
        if time.perf_counter() > deadline:
            raise MLNTimeLimitError(
                f"the time limit was reached while grounding (first-order clause "
                f"{origin + 1} of {total})",
                suggestion="raise --time-limit, or add evidence so fewer groundings remain",
            )

    return check


def _progress(
    progress: bool | Callable[[int, int, str], None], total: int
) -> Callable[[int, int, str], None]:
    if callable(progress):
        return progress
    if not progress or total < 2:
        return lambda done, tot, text: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc="grounding", unit="clause", file=sys.stderr, leave=False)

    def update(done: int, tot: int, text: str) -> None:
        bar.update(1)
        if done == tot:
            bar.close()

    return update


class _NetworkBuilder:
    """Collects groundings clause by clause, then numbers atoms and builds arrays."""

    def __init__(self, prep: _Prepared, training: bool, break_hard: bool = False) -> None:
        self.prep = prep
        self.break_hard = break_hard
        self.hard_violated = 0
        self.ev = prep.ev
        self.training = training
        self.pred_names = list(self.ev.predicates)
        # Per origin: (pred index per literal, literal signs, key matrix)
        self.parts: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
        self.soft_violated = 0.0
        self.n_soft_evidence = 0
        self.origin_text = [c.text for c in prep.clauses]
        biggest = max((t.n_atoms for t in self.ev.predicates.values()), default=0)
        self.key_dtype = np.int32 if biggest < 2**31 - 1 else np.int64
        self.seen: dict[int, list[np.ndarray]] = {t.index: [] for t in self.ev.predicates.values()}
        self._seen_size: dict[int, int] = {}
        self._seen_flags: dict[int, np.ndarray] = {}
        self._n_atoms = {t.index: t.n_atoms for t in self.ev.predicates.values()}
        self.origin_weight = [c.weight for c in prep.clauses]
        self.check: Callable[[int], None] | None = None  # the deadline, per join chunk
        self.origin_now = 0
        self.origin_hard = [c.hard for c in prep.clauses]

    def add(self, origin: int, plan: ClausePlan) -> None:
        check = None if self.check is None else (lambda: self.check(origin))  # type: ignore[misc]
        g = plan.run(self.key_dtype, check)
        clause = plan.clause
        if g.violated:
            if clause.hard and self.break_hard:
                # Counted, not fatal: the caller minimises broken hard clauses.
                self.hard_violated += g.violated
            elif clause.hard:
                named = self._groundings_text(g)
                raise UnsatisfiableError(
                    f"the evidence violates hard clause '{clause.text}' "
                    f"({g.violated} grounding{'s' if g.violated > 1 else ''} false{named})",
                    clause=clause.text,
                    location=self.prep.mln.formula_location(clause.formula_index),
                    suggestion="check the evidence against this clause",
                )
            if clause.weight > 0:
                self.soft_violated += clause.weight * g.violated
        if not g.literals:
            return
        keep = ~(g.keys < 0).all(axis=1)
        keys = g.keys if keep.all() else g.keys[keep]
        literals = g.literals
        del g  # the unfiltered groundings can go now
        if len(keys) == 0:
            return
        preds = np.array([p.table.index for p in literals], dtype=np.int32)
        signs = np.array([p.positive for p in literals], dtype=bool)
        self.parts.append((origin, preds, signs, keys))
        # Atoms seen so far, per predicate, kept unique as we go (not one copy per literal).
        for j, p in enumerate(preds):
            col = keys[:, j]
            self._seen_add(int(p), col[col >= 0])

    def _seen_add(self, pred: int, keys: np.ndarray) -> None:
        if len(keys) == 0:
            return
        if self._n_atoms[pred] <= DENSE_SEEN_ATOMS:
            flags = self._seen_flags.get(pred)
            if flags is None:
                flags = self._seen_flags[pred] = np.zeros(self._n_atoms[pred], dtype=bool)
            flags[keys] = True
            return
        lst = self.seen[pred]
        lst.append(unique(keys))
        size = self._seen_size.get(pred, 0) + len(lst[-1])
        if len(lst) > 8:
            merged = unique(np.concatenate(lst))
            lst[:] = [merged]
            size = len(merged)
        self._seen_size[pred] = size

    def add_soft_evidence(self) -> None:
        """Soft evidence ``p Atom`` enters as a unit clause of weight ``log(p / (1 - p))``."""
        for t in self.ev.predicates.values():
            if len(t.soft_keys) == 0:
                continue
            for key, p in zip(t.soft_keys, t.soft_probs, strict=True):
                origin = len(self.origin_text)
                self.origin_text.append(f"soft evidence {p:g} {self._atom_text(t, int(key))}")
                self.origin_weight.append(math.log(p / (1.0 - p)))
                self.origin_hard.append(False)
                self.parts.append(
                    (
                        origin,
                        np.array([t.index], np.int32),
                        np.array([True]),
                        np.array([[key]], dtype=self.key_dtype),
                    )
                )
                self._seen_add(t.index, np.array([key], dtype=np.int64))
                self.n_soft_evidence += 1

    def _groundings_text(self, g: object) -> str:
        """Return ``: a v b; c v d`` naming the first violated groundings, or ''."""
        ex = getattr(g, "violated_examples", None)
        if ex is None or not len(ex) or not g.literals:  # type: ignore[attr-defined]
            return ""
        shown = []
        for row in ex:
            lits = []
            for lit, key in zip(g.literals, row, strict=True):  # type: ignore[attr-defined]
                if key < 0:
                    continue
                text = self._atom_text(lit.table, int(key))
                lits.append(text if lit.positive else f"!{text}")
            if lits:
                shown.append(" v ".join(lits))
        if not shown:
            return ""
        more = ", ..." if g.violated > len(shown) else ""  # type: ignore[attr-defined]
        return ", e.g. " + "; ".join(shown) + more

    def _atom_text(self, t: PredicateTable, key: int) -> str:
        cols = t.decode(np.array([key], dtype=np.int64))[0]
        names = [self.ev.domains.constant_names[c] for c in cols]
        return f"{t.decl.name}({','.join(names)})" if names else t.decl.name

    # ----------------------------------------------------------------- atoms
    def _required_atoms(self) -> dict[int, list[np.ndarray]]:
        """Atoms the network must hold even outside clauses: query atoms and open blocks."""
        req: dict[int, list[np.ndarray]] = {}
        for t in self.ev.predicates.values():
            if t.is_query:
                keys = t.query_keys if t.query_keys is not None else np.arange(t.n_atoms)
                if not self.training:
                    keys = keys[~(is_member(keys, t.true_keys) | is_member(keys, t.false_keys))]
                req.setdefault(t.index, []).append(keys)
            if t.decl.block_args and not t.closed_world:
                all_keys = np.arange(t.n_atoms, dtype=np.int64)
                if not self.training:
                    all_keys = all_keys[
                        ~(is_member(all_keys, t.true_keys) | is_member(all_keys, t.false_keys))
                    ]
                req.setdefault(t.index, []).append(all_keys)
        return req

    def _tick(self) -> None:
        # The deadline between the phases of building the arrays (each is vectorised).
        if self.check is not None:
            self.check(len(self.origin_text) - 1)

    def build(self, propagate: bool) -> GroundNetwork:
        ev = self.ev
        tables = list(ev.predicates.values())
        # 1. Number atoms: per predicate, the sorted unique keys seen anywhere.
        seen = self.seen
        for p, extra in self._required_atoms().items():
            seen[p].extend(extra)
        pred_keys: dict[int, np.ndarray] = {}
        offsets: dict[int, int] = {}
        total = 0
        for t in tables:
            self._tick()
            arrs = seen[t.index]
            flags = self._seen_flags.pop(t.index, None)
            if flags is not None:
                for a in arrs:
                    flags[a] = True
                uniq = np.flatnonzero(flags).astype(np.int64)  # sorted and unique
            elif arrs:
                uniq = unique(np.concatenate(arrs)).astype(np.int64)
            else:
                uniq = np.zeros(0, np.int64)
            arrs.clear()
            pred_keys[t.index] = uniq
            offsets[t.index] = total
            total += len(uniq)
        # 2. Signed literal matrices per origin, rows sorted by atom, tautologies out.
        # Literals are encoded 2*atom + negated (0: removed), in int32 when they fit,
        # and each origin's groundings are freed once converted: the peak stays near
        # the held groundings plus the network, not several copies of both.
        lit_dtype = np.int32 if 2 * total + 2 < 2**31 else np.int64
        rows_by_len: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
        parts, self.parts = self.parts, []
        for i in range(len(parts)):
            self._tick()
            origin, preds, signs, keys = parts[i]
            parts[i] = None  # type: ignore[call-overload]
            enc = np.zeros(keys.shape, dtype=lit_dtype)
            for j, p in enumerate(preds):
                col = keys[:, j]
                ok = col >= 0
                ids = np.searchsorted(pred_keys[int(p)], col[ok]).astype(lit_dtype)
                ids += offsets[int(p)] + 1
                enc[ok, j] = 2 * ids + (0 if signs[j] else 1)
            del keys
            if enc.shape[1] > 1:
                # A literal evidence removed from every grounding (a column of zeros)
                # takes no part in any row: dropped before the row sorts.
                used = enc.any(axis=0)
                if not used.any():
                    continue  # every row empty (add() keeps none such; for safety)
                if not used.all():
                    enc = enc[:, used]
            mat, counts = _canonical_codes(enc)
            del enc
            if len(mat) == 0:
                continue
            lengths = np.count_nonzero(mat, axis=1)
            uniq_len = unique(lengths)
            for length in uniq_len:
                if len(uniq_len) == 1:  # the common case: no copy, a view
                    sub, cnt = mat[:, mat.shape[1] - length :], counts
                else:
                    sel = lengths == length
                    sub, cnt = mat[sel][:, mat.shape[1] - length :], counts[sel]
                rows_by_len.setdefault(int(length), []).append((sub, origin, cnt))
            del mat, lengths
        # 3. Merge identical rows (across origins unless training).
        ptr_parts, lit_parts, w_parts, h_parts, o_parts, m_parts = [], [], [], [], [], []
        ow = np.asarray(self.origin_weight, dtype=np.float64)
        oh = np.asarray(self.origin_hard, dtype=bool)
        for length in sorted(rows_by_len):
            self._tick()
            group = rows_by_len.pop(length)  # freed as soon as merged
            single = len(group) == 1  # one origin: its rows are unique already
            mats = group[0][0] if single else np.concatenate([r[0] for r in group])
            origins = np.concatenate([np.full(len(r[0]), r[1], dtype=np.int32) for r in group])
            counts = np.concatenate([r[2] for r in group]).astype(np.float64)
            del group
            sign: np.ndarray | float = 1.0
            if length == 1 and not self.training:
                sign = np.ones(len(mats))
                # A soft unit !a of weight w is the unit a of weight -w: the same cost in
                # every state. Alchemy merges them so; it leaves one factor per atom.
                flip = ((mats[:, 0] & 1) == 1) & ~oh[origins]
                mats[flip, 0] -= 1
                sign[flip] = -1.0
            prefixed = False
            if single and (self.training or length > 1):
                # One origin: its rows are unique already, and all hard or all soft.
                uniq, inverse = mats, np.arange(len(mats))
            elif self.training or self.break_hard:
                # Training never merges across origins. With --break-hard, hard rows may
                # break: a soft clause merged into one would lose its weight and count as
                # a hard grounding, so soft and hard rows stay apart.
                tag = origins if self.training else oh[origins]
                key = np.concatenate([tag[:, None].astype(np.int64), mats], axis=1)
                uniq, inverse = unique_rows(key)
                prefixed = True
                del key
            else:
                uniq, inverse = unique_rows(mats)
            n_u = len(uniq)
            weights = np.zeros(n_u)
            soft = ~oh[origins]
            if soft.all():
                contrib = ow[origins] * counts
                if not np.isscalar(sign):
                    contrib *= sign
                weights = np.bincount(inverse, weights=contrib, minlength=n_u)
                del contrib
            else:
                s = sign[soft] if not np.isscalar(sign) else 1.0  # type: ignore[index]
                np.add.at(weights, inverse[soft], ow[origins[soft]] * counts[soft] * s)
            hard = np.zeros(n_u, dtype=bool)
            hard[inverse[~soft]] = True
            first_origin = np.full(n_u, np.iinfo(np.int32).max, dtype=np.int32)
            np.minimum.at(first_origin, inverse, origins)
            mult = np.bincount(inverse, weights=counts, minlength=n_u)
            if not soft.all():
                # A hard row stands for its hard groundings only: a soft grounding merged
                # into it must not count as a broken hard grounding (--break-hard).
                hard_mult = np.bincount(inverse[~soft], weights=counts[~soft], minlength=n_u)
                mult = np.where(hard, hard_mult, mult)
                del hard_mult
            del inverse, counts, origins, sign, soft  # before the literals widen to int64
            codes = (uniq[:, 1:] if prefixed else uniq).ravel()
            lit_parts.append(_decode(codes))
            del mats, uniq, codes
            ptr_parts.append((length, n_u))
            weights[hard] = np.inf
            w_parts.append(weights)
            h_parts.append(hard)
            o_parts.append(first_origin.astype(np.int32))
            m_parts.append(mult)
        n_rows = sum(n for _, n in ptr_parts)
        ptr = np.empty(n_rows + 1, dtype=np.int64)
        ptr[0], row, at = 0, 0, 0
        for length, n in ptr_parts:  # rows of one length are consecutive
            ptr[row + 1 : row + n + 1] = at + length * np.arange(1, n + 1, dtype=np.int64)
            row, at = row + n, at + length * n
        if lit_parts:
            lits = _join(lit_parts)
            weights = _join(w_parts)
            hard = _join(h_parts)
            origin = _join(o_parts)
            mult = _join(m_parts)
        else:
            lits = np.zeros(0, np.int64)
            weights = np.zeros(0)
            hard = np.zeros(0, bool)
            origin = np.zeros(0, np.int32)
            mult = np.zeros(0)
        # 4. Atom table, blocks, query flags, labels.
        atom_pred = (
            np.concatenate([np.full(len(pred_keys[t.index]), t.index, np.int32) for t in tables])
            if tables
            else np.zeros(0, np.int32)
        )
        width = max((t.decl.arity for t in tables), default=0)
        atom_args = np.full((total, width), -1, dtype=np.int32)
        is_query = np.zeros(total, dtype=bool)
        truth = np.full(total, -1, dtype=np.int8) if self.training else None
        block_lists: list[np.ndarray] = []
        block_sizes: list[np.ndarray] = []
        for t in tables:
            keys = pred_keys[t.index]
            lo = offsets[t.index]
            if len(keys) == 0:
                continue
            atom_args[lo : lo + len(keys), : t.decl.arity] = t.decode(keys)
            if t.is_query:
                q = (
                    np.ones(len(keys), bool)
                    if t.query_keys is None
                    else is_member(keys, t.query_keys)
                )
                is_query[lo : lo + len(keys)] = q
                if truth is not None:
                    lab = np.zeros(len(keys), dtype=np.int8)
                    if t.label_true is not None:
                        lab[is_member(keys, t.label_true)] = 1
                    if t.label_unknown is not None:
                        lab[is_member(keys, t.label_unknown)] = -1
                    truth[lo : lo + len(keys)] = lab
            if t.decl.block_args and not t.closed_world:
                atoms, sizes = block_group_arrays(t, keys, lo, self.ev, self.training)
                block_lists.append(atoms)
                block_sizes.append(sizes)
        sizes = np.concatenate(block_sizes) if block_sizes else np.zeros(0, np.int64)
        block_ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        block_atoms = np.concatenate(block_lists) if block_lists else np.zeros(0, np.int64)
        net = GroundNetwork(
            atom_predicate=atom_pred,
            atom_args=atom_args,
            is_query=is_query,
            clause_ptr=ptr,
            clause_lits=lits,
            weights=weights,
            hard=hard,
            clause_origin=origin,
            block_ptr=block_ptr,
            block_atoms=block_atoms,
            predicate_names=tuple(self.pred_names),
            constant_names=tuple(ev.domains.constant_names),
            origin_text=tuple(self.origin_text),
            multiplicity=mult,
            truth=truth,
            fixed_query=None if self.training else fixed_query_atoms(self.ev),
            stats={
                "evidence_violated_soft_weight": self.soft_violated,
                "soft_evidence_atoms": float(self.n_soft_evidence),
            },
        )
        if propagate:
            net = propagate_units(net)
        return net


def clear_repeats_and_tautologies(enc: np.ndarray) -> None:
    """In rows sorted by code, zero a repeated literal and every literal of a tautology.

    A tautology (an atom and its negation) becomes an empty row, which the
    callers drop after sorting again: no copy.
    """
    taut = np.zeros(len(enc), dtype=bool)
    for j in range(enc.shape[1] - 1):
        a, b = enc[:, j], enc[:, j + 1]
        same_atom = (a != 0) & ((a >> 1) == (b >> 1))
        taut |= same_atom & (a != b)
        enc[same_atom & (a == b), j] = 0
    enc[taut] = 0


def _canonical_codes(enc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Canonicalise encoded ground clauses (``2 * atom + negated``, 0 removed); merge equal ones.

    Return ``(rows, multiplicity)``: each row sorted with zeros first, duplicate
    literals merged, tautologies dropped. Sorting codes sorts by atom, then
    sign, in place: no index arrays.
    """
    if enc.shape[1] == 0:
        return enc, np.zeros(0)
    enc.sort(axis=1)
    clear_repeats_and_tautologies(enc)
    enc.sort(axis=1)  # zeros lead again after merging duplicates
    keep = np.flatnonzero(enc[:, -1] != 0)
    if len(keep) == 0:
        return enc[:0], np.zeros(0)
    packed = _pack(enc)
    if packed is None:
        uniq, inverse = unique_rows(enc[keep])
        return uniq.astype(enc.dtype, copy=False), np.bincount(inverse, minlength=len(uniq))
    # One int64 per row: unique on the keys, and copy out only the distinct rows.
    key, lo, span = packed
    key = key[keep]
    dense = _dense_unique(key, span)
    if dense is not None:
        uk, inverse = dense
        uniq = _unpack(uk, lo, span, enc.dtype)
        return uniq, np.bincount(inverse, minlength=len(uniq))
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    del key
    uniq = enc[keep[first]]
    return uniq, np.bincount(inverse.ravel(), minlength=len(uniq))


def _pack(mat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Return ``(key, lo, span)``: one int64 per row ordering rows lexicographically.

    Column ``j`` is the mixed-radix digit ``mat[:, j] - lo[j]`` of base ``span[j]``;
    None when the product of the spans does not fit.
    """
    lo = mat.min(axis=0).astype(np.int64)
    span = mat.max(axis=0).astype(np.int64) - lo + 1
    if float(np.prod(span.astype(np.float64))) >= 2.0**62:
        return None
    key = np.zeros(len(mat), dtype=np.int64)
    for j in range(mat.shape[1]):
        key *= span[j]
        key += mat[:, j]
        key -= lo[j]
    return key, lo, span


def _pack_rows(mat: np.ndarray) -> np.ndarray | None:
    """Return one int64 per row that orders rows lexicographically, or None if too wide."""
    packed = _pack(mat)
    return None if packed is None else packed[0]


def _dense_unique(key: np.ndarray, span: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Return ``np.unique(key, return_inverse=True)`` by flags over the key range, or None.

    Only where the range (the product of ``span``) is at most a few times the
    number of keys: then one pass over flags replaces a sort.
    """
    n_keys = float(np.prod(span.astype(np.float64)))
    if len(key) == 0 or n_keys > 4 * len(key) + 65536:
        return None
    flags = np.zeros(int(n_keys), dtype=bool)
    flags[key] = True
    rank = np.cumsum(flags, dtype=np.int64)
    rank -= 1
    return np.flatnonzero(flags), rank[key]


def _unpack(keys: np.ndarray, lo: np.ndarray, span: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """Return the rows of packed keys (:func:`_pack`'s inverse), as ``dtype``."""
    out = np.empty((len(keys), len(span)), dtype=dtype)
    rest = keys.copy()
    for j in range(len(span) - 1, -1, -1):
        out[:, j] = rest % span[j] + lo[j]
        rest //= span[j]
    return out


def _join(parts: list[np.ndarray]) -> np.ndarray:
    """Concatenate and empty ``parts`` (no copy for a single part)."""
    out = parts[0] if len(parts) == 1 else np.concatenate(parts)
    parts.clear()
    return out


def _decode(codes: np.ndarray) -> np.ndarray:
    """Return signed 1-based literals (int64) from ``2 * atom + negated`` codes."""
    neg = (codes & 1) != 0
    lits = codes.astype(np.int64)
    lits >>= 1
    np.negative(lits, out=lits, where=neg)
    return lits


def unique_rows(mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(unique rows, inverse)`` of an int matrix, sorted lexicographically.

    Rows are packed into one int64 key each where they fit (a 1-D sort is far
    faster than ``np.unique(axis=0)``), else the general path is taken.
    """
    mat = np.asarray(mat)
    if not np.issubdtype(mat.dtype, np.integer):
        mat = mat.astype(np.int64)
    if len(mat) == 0:
        return mat, np.zeros(0, dtype=np.int64)
    packed = _pack(mat)  # column by column: an int32 matrix is never copied whole to int64
    if packed is not None:
        key, lo, span = packed
        dense = _dense_unique(key, span)
        if dense is not None:
            uk, inverse = dense
            return _unpack(uk, lo, span, mat.dtype), inverse
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        return mat[first], inverse.ravel()
    uniq, inverse = np.unique(mat, axis=0, return_inverse=True)
    return uniq, inverse.ravel()


def block_group_arrays(
    t: PredicateTable, keys: np.ndarray, offset: int, ev: EvidenceTables, training: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Group a block predicate's unknown atoms by their non-block arguments.

    Returns ``(atoms, sizes)``: the groups one after another (atoms ``offset +``
    position in ``keys``), and each group's size; :func:`block_groups` as two
    arrays, without one array per group (a block per state of a batch of
    thousands).
    """
    block_pos = list(t.decl.block_args)
    group = keys.copy()
    for i in block_pos:
        group -= ((keys // t.strides[i]) % len(t.domains[i])) * t.strides[i]
    order = np.argsort(group, kind="stable")
    g_sorted = group[order]
    bounds = np.flatnonzero(np.diff(g_sorted)) + 1
    if not training:
        _check_blocks_alive(t, unique(g_sorted), ev)
    if len(order) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    sizes = np.diff(np.concatenate([[0], bounds, [len(order)]])).astype(np.int64)
    return offset + order.astype(np.int64), sizes


def block_groups(
    t: PredicateTable, keys: np.ndarray, offset: int, ev: EvidenceTables, training: bool
) -> list[np.ndarray]:
    """Group a block predicate's unknown atoms by their non-block arguments."""
    atoms, sizes = block_group_arrays(t, keys, offset, ev, training)
    return np.split(atoms, np.cumsum(sizes)[:-1]) if len(sizes) else []


def _check_blocks_alive(t: PredicateTable, unknown_groups: np.ndarray, ev: EvidenceTables) -> None:
    """Raise if evidence made every atom of a block false (it needs one true atom)."""
    per_group = math.prod(len(t.domains[i]) for i in t.decl.block_args)
    n_groups = t.n_atoms // max(per_group, 1)
    true_groups = t.true_keys.copy()
    for i in t.decl.block_args:
        true_groups -= ((true_groups // t.strides[i]) % len(t.domains[i])) * t.strides[i]
    alive = union(unknown_groups, true_groups)
    if len(alive) >= n_groups:
        return
    # Name one dead block: its atoms with the block arguments at their first constant.
    all_groups = np.arange(t.n_atoms, dtype=np.int64)
    for i in t.decl.block_args:
        all_groups = all_groups[((all_groups // t.strides[i]) % len(t.domains[i])) == 0]
    dead = all_groups[~is_member(all_groups, alive)][0]
    cols = t.decode(np.array([dead]))[0]
    names = [
        "_" if i in t.decl.block_args else ev.domains.constant_names[c] for i, c in enumerate(cols)
    ]
    raise UnsatisfiableError(
        f"evidence makes every atom of block {t.decl.name}({','.join(names)}) false, "
        f"but the '!' in {t.decl} requires exactly one true atom",
        clause=str(t.decl),
    )


def ground_many(
    mln: MLN,
    dbs: Sequence[Database],
    query: Iterable[str | QuerySpec] | str = (),
    **kwargs: object,
) -> list[GroundNetwork]:
    """Ground one network per database."""
    return [ground(mln, db, query, **kwargs) for db in dbs]  # type: ignore[arg-type]
