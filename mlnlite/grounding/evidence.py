"""Evidence as sorted key arrays, and the world assumption of every predicate.

Each ground atom of predicate ``p`` has an integer *key*: the mixed-radix
number of its arguments' positions within their types' domains. Evidence is
kept as sorted key arrays per predicate, so that looking up the truth value
of a million candidate atoms is one ``searchsorted``.

World assumptions, as in Alchemy's ``infer`` and ``learnwts``: every predicate
that is not a query predicate is closed-world (an absent atom is false) unless
named by ``-ow`` -- also one without any atom in the database; a query predicate
is open-world. Tuffy's ``*`` declares a predicate closed-world. With
``open_unmentioned`` (mlnlite's earlier rule, ``--open-unmentioned``), a
predicate without atoms in the database is open-world in inference unless named
by ``-cw``. Query atoms are always open, but a database atom of a query
predicate is evidence for that atom.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from operator import itemgetter

import numpy as np

from mlnlite._sorted_sets import unique
from mlnlite.errors import MLNEvidenceError, MLNGroundingError
from mlnlite.grounding.network import FixedAtoms
from mlnlite.logic.database import Database
from mlnlite.logic.model import MLN, Domains
from mlnlite.logic.syntax import PredicateDecl

TRUE, FALSE, UNKNOWN = np.int8(1), np.int8(0), np.int8(-1)
_MAX_KEY = 2**62


@dataclass(frozen=True)
class QuerySpec:
    """A query: a predicate, optionally with some arguments fixed (``advisedBy(x, Ida)``)."""

    predicate: str
    args: tuple[str | None, ...] | None = None  # None: every atom; per position constant or None

    def __str__(self) -> str:
        if self.args is None:
            return self.predicate
        return f"{self.predicate}({','.join(a or '_' for a in self.args)})"


def parse_query(text: str, mln: MLN) -> list[QuerySpec]:
    """Parse ``Pred``, ``Pred/2`` or ``Pred(x, Const)`` items separated by commas."""
    specs: list[QuerySpec] = []
    depth, cur = 0, ""
    items: list[str] = []
    for ch in text:
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
        else:
            cur += ch
    items.append(cur)
    for item in (i.strip() for i in items):
        if not item:
            continue
        if "(" in item:
            name, _, rest = item.partition("(")
            decl = mln.predicate(name.strip())
            args = [a.strip() for a in rest.rstrip(")").split(",")]
            if len(args) != decl.arity:
                raise MLNEvidenceError(
                    f"query atom {item} has {len(args)} arguments; {decl.name} takes {decl.arity}"
                )
            specs.append(QuerySpec(decl.name, tuple(None if a[:1].islower() else a for a in args)))
        else:
            specs.append(QuerySpec(mln.predicate(item).name))
    return specs


@dataclass
class PredicateTable:
    """Everything the grounder needs about one predicate."""

    index: int
    decl: PredicateDecl
    domains: list[np.ndarray]  # constant ids per argument position
    strides: np.ndarray  # int64 per position
    n_atoms: int
    closed_world: bool
    true_keys: np.ndarray  # sorted int64
    false_keys: np.ndarray  # sorted int64 (explicit; only matters for open-world)
    unknown_keys: np.ndarray  # sorted int64 (explicit '?', and soft evidence)
    soft_keys: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    soft_probs: np.ndarray = field(default_factory=lambda: np.zeros(0))
    is_query: bool = False
    query_keys: np.ndarray | None = None  # sorted; None = every atom of a query predicate
    label_true: np.ndarray | None = None  # training: keys true in the database
    label_unknown: np.ndarray | None = None  # training: keys '?' in the database
    # What the join plans derive from this table's evidence alone (candidate atoms,
    # fan-outs), shared by every table an EvidenceCache loads from the same entry.
    shared: dict | None = field(default=None, repr=False, compare=False)

    def values(self, keys: np.ndarray) -> np.ndarray:
        """Return TRUE/FALSE/UNKNOWN (int8) for each key."""
        out = np.full(len(keys), FALSE if self.closed_world else UNKNOWN, dtype=np.int8)
        if self.closed_world:
            out[is_member(keys, self.unknown_keys)] = UNKNOWN
        else:
            out[is_member(keys, self.false_keys)] = FALSE
        out[is_member(keys, self.true_keys)] = TRUE
        return out

    def decode(self, keys: np.ndarray) -> np.ndarray:
        """Return constant ids, one column per argument, for atom keys."""
        cols = [
            dom[(keys // stride) % len(dom)]
            for dom, stride in zip(self.domains, self.strides, strict=True)
        ]
        if not cols:
            return np.zeros((len(keys), 0), dtype=np.int32)
        return np.stack(cols, axis=1).astype(np.int32)


def is_member(keys: np.ndarray, sorted_set: np.ndarray) -> np.ndarray:
    """Return, per key, whether it is in ``sorted_set`` (sorted, unique): one searchsorted."""
    if len(sorted_set) == 0:
        return np.zeros(len(keys), dtype=bool)
    pos = np.searchsorted(sorted_set, keys)
    pos = np.minimum(pos, len(sorted_set) - 1)
    return sorted_set[pos] == keys


@dataclass
class EvidenceTables:
    """Domains, constant lookups and per-predicate evidence for one database."""

    mln: MLN
    domains: Domains
    predicates: dict[str, PredicateTable]
    type_position: dict[str, np.ndarray]  # type -> position of constant id in the type, or -1
    const_int: np.ndarray  # int64 value of integer constants
    const_is_int: np.ndarray  # bool
    functions: dict[str, tuple[np.ndarray, np.ndarray]]  # name -> (sorted arg keys, value ids)
    warnings: list[str] = field(default_factory=list)
    # What the join plans of one grounding share (candidate atoms per literal shape,
    # their fan-outs): every clause over the same tables asks the same questions.
    # Not an init field, so ``dataclasses.replace`` (lazy inference's per-state
    # tables) starts with an empty one; entries also check their table's arrays.
    plan_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n_constants(self) -> int:
        """Number of distinct constants."""
        return len(self.domains.constant_names)

    def keys_for(self, table: PredicateTable, args: Sequence[np.ndarray]) -> np.ndarray:
        """Return atom keys for columns of constant ids (``-1`` where a constant is out of type)."""
        key = np.zeros(len(args[0]) if args else 1, dtype=np.int64)
        valid = np.ones(len(key), dtype=bool)
        for col, ty, stride in zip(args, table.decl.arg_types, table.strides, strict=True):
            pos = self.type_position[ty][col]
            valid &= pos >= 0
            key += pos.astype(np.int64) * stride
        key[~valid] = -1
        return key


class EvidenceCache:
    """Loaded evidence kept between groundings of the same, unchanged database.

    Loading a :class:`~mlnlite.logic.database.Database` turns every atom's
    constant names into ids, one dictionary look-up per argument (about 0.07 s
    for the 128,000 atoms of 4,836 states); a caller that grounds one database
    again and again (other models, refitted weights) passes one cache to
    :func:`~mlnlite.grounding.ground` (``evidence_cache``) and pays it once.
    A predicate's atoms are found by identity (the database's own table of
    that predicate, and its size) and by the constants, in order, of its
    argument types; the loaded arrays are the ones :func:`load_atoms` computes.
    The database must not change while it is cached (a changed value of an
    atom is not noticed); bounded: past ``max_entries`` tables it starts again
    empty.
    """

    def __init__(self, max_entries: int = 64) -> None:
        self.max_entries = max_entries
        self._tables: dict[tuple, tuple[object, tuple[np.ndarray | None, ...], dict]] = {}
        self.hits = 0  # tables reused, for the tests
        self.built = 0  # tables loaded

    def load(
        self,
        ev: EvidenceTables,
        t: PredicateTable,
        atoms: dict[tuple[str, ...], float | None],
        as_labels: bool,
        type_names: dict[str, tuple],
    ) -> None:
        """:func:`load_atoms` of ``atoms`` into ``t``, or the arrays loaded before.

        ``type_names``: per type its constants' ids and names, in order (the key).
        The table also gets the entry's ``shared`` store of what join plans derive
        from its evidence (see :func:`mlnlite.grounding.joins._shared`).
        """
        key = (
            id(atoms),
            len(atoms),
            t.decl.arg_types,
            as_labels,
            tuple(type_names[ty] for ty in t.decl.arg_types),
        )
        hit = self._tables.get(key)
        if hit is not None and hit[0] is atoms:
            self.hits += 1
            if as_labels:
                t.label_true, t.label_unknown = hit[1]
            else:
                t.true_keys, t.false_keys, t.soft_keys, t.soft_probs, t.unknown_keys = hit[1]
                t.shared = hit[2]
            return
        load_atoms(ev, t, atoms, as_labels)
        self.built += 1
        if len(self._tables) >= self.max_entries:
            self._tables.clear()
        arrays = (
            (t.label_true, t.label_unknown)
            if as_labels
            else (t.true_keys, t.false_keys, t.soft_keys, t.soft_probs, t.unknown_keys)
        )
        for a in arrays:
            if a is not None:
                a.flags.writeable = False  # shared by every grounding that hits
        shared: dict = {}
        if not as_labels:
            t.shared = shared
        self._tables[key] = (atoms, arrays, shared)  # the atoms held: their id stays theirs


def build_evidence(
    mln: MLN,
    db: Database,
    query: Iterable[QuerySpec] = (),
    closed_world: Iterable[str] = (),
    open_world: Iterable[str] = (),
    *,
    training: bool = False,
    domains: Domains | None = None,
    open_unmentioned: bool = False,
    cache: EvidenceCache | None = None,
) -> EvidenceTables:
    """Index ``db`` against ``mln`` for grounding.

    With ``training``, query predicates are the learner's non-evidence
    predicates: their database atoms become labels, not evidence. With
    ``open_unmentioned``, a non-query predicate the database never mentions is
    open-world (outside training) unless ``closed_world`` names it; by default
    it is closed-world, as in Alchemy. ``cache``: atoms loaded from this
    database before are taken from it (:class:`EvidenceCache`).
    """
    domains = domains or Domains.build(mln, [db])
    query = list(query)
    mentioned = {name for name, atoms in db.atoms.items() if atoms}
    ev = evidence_skeleton(mln, domains, query, closed_world, open_world, mentioned,
                           training=training, open_unmentioned=open_unmentioned)
    query_preds = {q.predicate for q in query}
    if cache is not None:
        names = domains.constant_names
        type_names = {
            ty: (tuple(ids), tuple(names[c] for c in ids)) for ty, ids in domains.of_type.items()
        }
        type_names.update({ty: ((), ()) for ty in mln.types if ty not in type_names})
    for name, atoms in db.atoms.items():
        as_labels = training and name in query_preds
        if cache is not None and atoms and name in ev.predicates:
            cache.load(ev, ev.predicates[name], atoms, as_labels, type_names)
        else:
            load_atoms(ev, ev.predicates[name], atoms, as_labels)
    finish_evidence(ev, query)
    type_position = ev.type_position
    for fname, values in db.functions.items():
        fd = mln.functions[fname]
        arg_pos = [type_position[t] for t in fd.arg_types]
        keys, vals = [], []
        for args, val in values.items():
            k = 0
            for a, pos_arr, t in zip(args, arg_pos, fd.arg_types, strict=True):
                k = k * max(len(domains.of_type.get(t, [])), 1) + int(
                    pos_arr[domains.constant_ids[a]]
                )
            keys.append(k)
            vals.append(domains.constant_ids[val])
        order = np.argsort(keys)
        ev.functions[fname] = (
            np.asarray(keys, np.int64)[order],
            np.asarray(vals, np.int32)[order],
        )
    return ev


def evidence_skeleton(
    mln: MLN,
    domains: Domains,
    query: list[QuerySpec],
    closed_world: Iterable[str],
    open_world: Iterable[str],
    mentioned: set[str],
    *,
    training: bool = False,
    open_unmentioned: bool = False,
) -> EvidenceTables:
    """Return the tables of every predicate with no atoms loaded yet: domains, world assumptions.

    ``mentioned``: the predicates the evidence gives at least one atom of (the
    rule of ``open_unmentioned`` needs it). :func:`build_evidence` and the table
    path (:mod:`mlnlite.grounding.table_evidence`) both start here, load their
    atoms with :func:`set_atoms`, then call :func:`finish_evidence`.
    """
    cw = {mln.predicate(p).name for p in closed_world}
    ow = {mln.predicate(p).name for p in open_world}
    both = cw & ow
    if both:
        raise MLNEvidenceError(
            f"predicate {sorted(both)[0]} is named both closed-world (-cw) and open-world (-ow)"
        )
    query_preds = {q.predicate for q in query}
    for q in query_preds & cw:
        raise MLNEvidenceError(
            f"query predicate {q} cannot be closed-world: query atoms are always open"
        )
    n_const = len(domains.constant_names)
    type_position: dict[str, np.ndarray] = {}
    for ty in mln.types:
        pos = np.full(n_const, -1, dtype=np.int64)
        ids = np.asarray(domains.of_type.get(ty, []), dtype=np.int64)
        pos[ids] = np.arange(len(ids))
        type_position[ty] = pos
    integers = getattr(domains, "integer_constants", None)  # the table path's, vectorised
    if integers is not None:
        const_is_int, const_int = integers()
    else:
        # Most names start with a letter: _is_int only for those that may be numbers.
        names = domains.constant_names
        const_is_int = np.array(
            [(c[:1] == "-" or c[:1].isdigit()) and _is_int(c) for c in names],
            dtype=bool, ndmin=1,
        )  # fmt: skip
        const_int = np.zeros(len(names), dtype=np.int64)
        for i in np.flatnonzero(const_is_int):
            const_int[i] = int(names[i])
    tables: dict[str, PredicateTable] = {}
    warnings: list[str] = []
    for index, (name, decl) in enumerate(mln.predicates.items()):
        doms = [np.asarray(domains.of_type.get(t, []), dtype=np.int32) for t in decl.arg_types]
        sizes = [len(d) for d in doms]
        n_atoms = math.prod(sizes)
        if n_atoms >= _MAX_KEY:
            raise MLNGroundingError(
                f"predicate {decl.signature} has {n_atoms:.3g} ground atoms: too many to number"
            )
        strides = np.ones(len(sizes), dtype=np.int64)
        for i in range(len(sizes) - 2, -1, -1):
            strides[i] = strides[i + 1] * sizes[i + 1]
        in_db = name in mentioned
        if name in query_preds:
            closed = False
        elif name in cw:
            closed = True
        elif name in ow:
            closed = False
        elif decl.closed_world is not None:
            closed = decl.closed_world
        else:
            # Alchemy closes every non-query predicate, mentioned or not; a training
            # database is complete for its evidence predicates in either rule.
            closed = in_db or training or not open_unmentioned
        tables[name] = PredicateTable(
            index=index,
            decl=decl,
            domains=doms,
            strides=strides,
            n_atoms=n_atoms,
            closed_world=closed,
            true_keys=np.zeros(0, np.int64),
            false_keys=np.zeros(0, np.int64),
            unknown_keys=np.zeros(0, np.int64),
            is_query=name in query_preds,
        )
    return EvidenceTables(mln, domains, tables, type_position, const_int, const_is_int, {},
                          warnings)


def finish_evidence(ev: EvidenceTables, query: list[QuerySpec]) -> None:
    """After the atoms are loaded: close open blocks, mark the query atoms."""
    for t in ev.predicates.values():
        if t.decl.block_args and not t.closed_world:
            _close_blocks(ev, t)
    for q in query:
        _mark_query(ev, ev.predicates[q.predicate], q)


def load_atoms(
    ev: EvidenceTables,
    t: PredicateTable,
    atoms: dict[tuple[str, ...], float | None],
    as_labels: bool,
) -> None:
    """Load a ``Database``'s atoms of one predicate (arguments -> value) into ``t`` of ``ev``."""
    ids = ev.domains.constant_ids
    if not atoms:
        return
    arg_lists = list(atoms)
    # Per argument position, the constants' ids: map() in C, streamed (no list of names).
    cols = [
        np.fromiter(
            map(ids.__getitem__, map(itemgetter(i), arg_lists)),
            dtype=np.int64,
            count=len(arg_lists),
        )
        for i in range(t.decl.arity)
    ]
    keys = ev.keys_for(t, cols) if cols else np.zeros(len(arg_lists), dtype=np.int64)
    vals = np.array([-1.0 if v is None else v for v in atoms.values()])
    set_atoms(t, keys, vals, as_labels)


def set_atoms(t: PredicateTable, keys: np.ndarray, vals: np.ndarray, as_labels: bool) -> None:
    """Load one predicate's atoms: distinct ``keys`` (``-1``: out of type, skipped) and values.

    A value is 1.0 true, 0.0 false, -1.0 unknown or a probability (soft evidence),
    in the order the evidence lists the atoms (soft evidence keeps that order).
    """
    ok = keys >= 0
    keys, vals = keys[ok], vals[ok]
    if as_labels:
        t.label_true = unique(keys[vals == 1.0])
        t.label_unknown = unique(keys[(vals != 1.0) & (vals != 0.0)])
        return
    t.true_keys = unique(keys[vals == 1.0])
    t.false_keys = unique(keys[vals == 0.0])
    soft = (vals > 0.0) & (vals < 1.0)
    t.soft_keys = keys[soft]
    t.soft_probs = vals[soft]
    t.unknown_keys = unique(np.concatenate([keys[vals == -1.0], t.soft_keys]))


def _close_blocks(ev: EvidenceTables, t: PredicateTable) -> None:
    """Make the rest of a block false where evidence makes one of its atoms true."""
    if len(t.true_keys) == 0:
        return
    cols = t.decode(t.true_keys)
    # Every atom sharing the non-block arguments of a true atom, but for itself.
    extra: list[np.ndarray] = []
    for row, key in zip(cols, t.true_keys, strict=True):
        base = key - sum(
            int(ev.type_position[t.decl.arg_types[i]][row[i]]) * int(t.strides[i])
            for i in t.decl.block_args
        )
        grid = np.array([base], dtype=np.int64)
        for i in t.decl.block_args:
            grid = (grid[:, None] + np.arange(len(t.domains[i]))[None, :] * t.strides[i]).ravel()
        extra.append(grid[grid != key])
    more = np.concatenate(extra) if extra else np.zeros(0, np.int64)
    # A block with two true atoms contradicts itself; report the first.
    clash = is_member(more, t.true_keys)
    if clash.any():
        from mlnlite.errors import UnsatisfiableError

        bad = more[clash][0]
        cols = t.decode(np.array([bad]))[0]
        names = [ev.domains.constant_names[c] for c in cols]
        raise UnsatisfiableError(
            f"evidence gives two true atoms in one block of {t.decl} (one is "
            f"{t.decl.name}({','.join(names)})): the '!' argument allows exactly one"
        )
    t.false_keys = unique(np.concatenate([t.false_keys, more]))


def _mark_query(ev: EvidenceTables, t: PredicateTable, q: QuerySpec) -> None:
    if q.args is None:
        t.query_keys = None
        t.is_query = True
        return
    ids = ev.domains.constant_ids
    grids = []
    for i, a in enumerate(q.args):
        if a is None:
            grids.append(np.arange(len(t.domains[i]), dtype=np.int64))
        else:
            if a not in ids or ev.type_position[t.decl.arg_types[i]][ids[a]] < 0:
                raise MLNEvidenceError(
                    f"query {q}: constant '{a}' is not of type '{t.decl.arg_types[i]}'"
                )
            grids.append(np.array([ev.type_position[t.decl.arg_types[i]][ids[a]]]))
    keys = np.zeros(1, dtype=np.int64)
    for g, stride in zip(grids, t.strides, strict=True):
        keys = (keys[:, None] + g[None, :] * stride).ravel()
    prev = t.query_keys if t.query_keys is not None and t.is_query else np.zeros(0, np.int64)
    t.query_keys = unique(np.concatenate([prev, keys]))


def _is_int(text: str) -> bool:
    # At most 18 digits: the value must fit the int64 arrays arithmetic runs on; a
    # longer digit string is a constant's name, never a number.
    digits = text[1:] if text.startswith("-") else text
    return digits.isdigit() and len(digits) <= 18


def fixed_query_atoms(ev: EvidenceTables) -> FixedAtoms | None:
    """Return the query atoms the evidence fixes, with their values (Alchemy reports them)."""
    preds, args, vals = [], [], []
    width = max((t.decl.arity for t in ev.predicates.values() if t.is_query), default=0)
    for t in ev.predicates.values():
        if not t.is_query:
            continue
        for keys, value in ((t.true_keys, True), (t.false_keys, False)):
            if t.query_keys is not None:
                keys = keys[is_member(keys, t.query_keys)]
            if len(keys) == 0:
                continue
            preds.append(np.full(len(keys), t.index, np.int32))
            a = np.full((len(keys), width), -1, np.int32)
            a[:, : t.decl.arity] = t.decode(keys)
            args.append(a)
            vals.append(np.full(len(keys), value))
    if not preds:
        return None
    return FixedAtoms(np.concatenate(preds), np.concatenate(args), np.concatenate(vals))
