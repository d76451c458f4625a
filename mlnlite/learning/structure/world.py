"""Training databases as fully observed worlds, indexed together for counting groundings.

Structure learning reads the training databases once: each becomes the grounder's
:class:`~mlnlite.grounding.evidence.EvidenceTables` (every predicate closed
world, the non-evidence predicates' atoms loaded as the labels they are). From
those tables one :class:`World` stacks every database: per predicate a dense
truth array, the databases' atoms one after the other, each database's atoms
indexed by the grounder's keys (the mixed-radix number of the arguments'
positions in their types, which differ between databases). A grounding binds
its variables to positions *within one database*, and carries that database's
index, so every database is grounded by the same array operations at once
(with ``-multipleDatabases`` each is its own domain; otherwise they were merged
into one before).

Rows: database by database, the atoms of each non-evidence predicate in key
order; the groundings' count changes are computed per row (per atom flip).
Pseudo-likelihood terms and their moves: an atom of a predicate without a ``!``
block is one term whose one move is its flip; the atoms of a ``!`` block
(Alchemy: exactly one of them true) are one term whose moves swap the truth
from the observed atom to each other atom (``moves``, a sparse moves x rows
matrix with a 1 at both atoms; ``None`` when no predicate has a block).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from mlnlite.errors import MLNEvidenceError, MLNValueError
from mlnlite.grounding.evidence import (
    EvidenceTables,
    PredicateTable,
    build_evidence,
    evidence_skeleton,
    load_atoms,
)
from mlnlite.io.db_reader import Database
from mlnlite.logic.model import MLN, Domains

__all__ = ["IndexCache", "World", "build_world"]

# Dense truth arrays above this many atoms per predicate would not fit comfortably.
MAX_DENSE_ATOMS = 200_000_000


@dataclass(eq=False)
class World:
    """The training databases, fully observed, side by side.

    Attributes
    ----------
    evs : list of EvidenceTables
        The grounder's tables of each database.
    n_db : int
        Number of databases.
    type_size : dict of str to ndarray of int64, shape (n_db,)
        Constants of each type in each database.
    strides : dict of str to ndarray of int64, shape (n_db, arity)
        Key strides of each predicate in each database.
    base : dict of str to ndarray of int64, shape (n_db,)
        Where each database's atoms of a predicate start in its truth array.
    truth : dict of str to ndarray of bool
        Every atom's value (databases concatenated).
    true_pos, true_db : dict of str to ndarray of int64
        Argument positions (``n_true x arity``) and database of each true atom.
    row_base : dict of str to ndarray of int64, shape (n_db,)
        First move row of each non-evidence predicate in each database.
    row_predicate : ndarray of int64
        Per move row, the index of its predicate in ``query``.
    row_db : ndarray of int64
        Per move row, its database.
    n_rows : int
        Number of rows (non-evidence atoms).
    query : list of str
        The non-evidence predicates.
    moves : scipy.sparse.csr_matrix or None
        ``n_moves x n_rows``: the atoms each move flips (None: every move is one
        row's flip, in row order).
    move_term : ndarray of int64, shape (n_moves,)
        The term of each move, ascending.
    term_predicate : ndarray of int64, shape (n_terms,)
        Per term, the index of its predicate in ``query``.
    """

    evs: list[EvidenceTables]
    n_db: int
    type_size: dict[str, np.ndarray]
    strides: dict[str, np.ndarray]
    base: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]
    true_pos: dict[str, np.ndarray]
    true_db: dict[str, np.ndarray]
    row_base: dict[str, np.ndarray]
    row_predicate: np.ndarray
    row_db: np.ndarray
    n_rows: int
    query: list[str]
    moves: sp.csr_matrix | None = None
    move_term: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    term_predicate: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    _positions: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)

    def position(self, type_name: str, constant: str) -> np.ndarray:
        """Return the position of ``constant`` in its type per database (``-1`` where absent)."""
        key = (type_name, constant)
        out = self._positions.get(key)
        if out is None:
            out = np.full(self.n_db, -1, dtype=np.int64)
            for d, ev in enumerate(self.evs):
                cid = ev.domains.constant_ids.get(constant)
                if cid is not None and type_name in ev.type_position:
                    out[d] = int(ev.type_position[type_name][cid])
            self._positions[key] = out
        return out


class IndexCache:
    """Databases' evidence tables, built once and shared by every world that asks again.

    The Sorter's five structure searches (one model per option) read the same
    instructed states, each model declaring the same evidence predicates plus its
    own query predicate: indexing every state again for every model cost more
    than a fifth of a search. Passed to :func:`build_world` (or to
    :class:`~mlnlite.learning.structure.StructureLearner` as ``index_cache``), it
    keeps per model declarations and domains the tables with no atom loaded (the
    grounder's skeleton), and per predicate, domains and atoms the loaded table:
    a database's tables are then the ones :func:`build_evidence` would build
    (the same arrays, shared between worlds; nothing in a world changes them).
    Bounded: past ``max_entries`` tables it starts again empty.
    """

    def __init__(self, max_entries: int = 100_000) -> None:
        self.max_entries = max_entries
        self._skeletons: dict[tuple, EvidenceTables] = {}
        self._tables: dict[tuple, PredicateTable] = {}
        self._domains: dict[tuple, Domains] = {}
        self._model: tuple[MLN | None, tuple] = (None, ())  # the last model and its key
        self._model_ids: dict[tuple, int] = {}
        self._domain_ids: dict[tuple, int] = {}
        self.hits = 0  # tables reused, for the tests and the benchmark
        self.built = 0  # tables loaded
        # Per predicate, its world arrays over a list of shared tables (by the tables'
        # identities; the tables are held, so the identities stay theirs).
        self._arrays: dict[tuple[int, ...], tuple[list, tuple]] = {}

    def _model_key(self, mln: MLN) -> tuple:
        """Return the model's key, its types' key, and per predicate its declaration's key.

        The model's key is its declarations in order (the skeleton's tables); a
        predicate's is its declaration, place and the model's types (its loaded
        table, shared with other models declaring it alike). Numbered, and made once
        per model: keys of declaration objects cost their hashing and comparing at
        every look-up.
        """
        if self._model[0] is not mln:
            ids = self._model_ids
            types = tuple((t, e) for t, e in mln.types.items())
            consts = tuple((t, tuple(c)) for t, c in mln.type_constants.items())
            model = ids.setdefault(("model", tuple(mln.predicates.values()), types), len(ids))
            type_key = ids.setdefault(("types", types, consts), len(ids))
            decl = {
                name: ids.setdefault(("decl", d, i, types), len(ids))
                for i, (name, d) in enumerate(mln.predicates.items())
            }
            self._model = (mln, (model, type_key, decl))
        return self._model[1]

    def domains(self, mln: MLN, databases: Sequence[Database]) -> Domains:
        """Return ``Domains.build(mln, databases)``, shared by databases with the same constants.

        ``Domains.build`` reads of a database the constants of its atoms, in order,
        with the types of their arguments, and its typed constants: the key. The
        Domains returned is shared: not to be changed.
        """
        preds = mln.predicates
        key = (
            self._model_key(mln)[1],
            tuple(
                (
                    tuple(
                        (preds[p].arg_types, tuple(table))
                        for p, table in db.atoms.items()
                        if p in preds
                    ),
                    tuple((t, tuple(c)) for t, c in db.type_constants.items()),
                    bool(db.functions),
                )
                for db in databases
            ),
        )
        out = self._domains.get(key) if not any(db.functions for db in databases) else None
        if out is None:
            out = Domains.build(mln, databases)
            if not any(db.functions for db in databases):  # functions' constants: not keyed
                self._domains[key] = out
        return out

    def predicate_arrays(self, tabs: list) -> tuple | None:
        """Return the world arrays made before over these very tables (None: not made)."""
        hit = self._arrays.get(tuple(map(id, tabs)))
        return None if hit is None else hit[1]

    def keep_predicate_arrays(self, tabs: list, arrays: tuple) -> None:
        """Remember a predicate's world arrays over ``tabs`` (``build_world`` reads them only)."""
        if len(self._arrays) >= 1_000:
            self._arrays.clear()
        self._arrays[tuple(map(id, tabs))] = (list(tabs), arrays)

    def evidence(self, mln: MLN, db: Database, domains: Domains) -> EvidenceTables:
        """Return :func:`build_evidence` of ``db`` (every predicate closed-world), shared."""
        dkey = (
            tuple(domains.constant_names),
            tuple((t, tuple(ids)) for t, ids in domains.of_type.items()),
        )
        if len(self._tables) + len(self._skeletons) + len(self._domains) >= self.max_entries:
            # Before numbering the domains: their numbers key the tables dropped here.
            self._skeletons.clear()
            self._tables.clear()
            self._domains.clear()
            self._domain_ids.clear()
        model, _, decl = self._model_key(mln)
        did = self._domain_ids.setdefault(dkey, len(self._domain_ids))
        skey = (model, did)
        sk = self._skeletons.get(skey)
        if sk is None:
            sk = self._skeletons[skey] = evidence_skeleton(
                mln, domains, [], list(mln.predicates), (), set()
            )
        preds: dict[str, PredicateTable] = {}
        for name, empty in sk.predicates.items():
            atoms = db.atoms.get(name)
            if not atoms:  # nothing to load: the skeleton's table, never changed
                preds[name] = empty
                continue
            tkey = (decl[name], did, tuple(atoms.items()))
            t = self._tables.get(tkey)
            if t is None:
                t = dataclasses.replace(empty)
                load_atoms(sk, t, atoms, False)  # as build_evidence loads them
                self._tables[tkey] = t
                self.built += 1
            else:
                self.hits += 1
            preds[name] = t
        return dataclasses.replace(sk, mln=mln, predicates=preds, warnings=[])


def _index(mln: MLN, db: Database, cache: IndexCache | None = None) -> EvidenceTables:
    shareable = (
        cache is not None
        and not db.functions
        and not mln.functions
        and all(p in mln.predicates for p in db.atoms)  # else build_evidence's own error
    )
    if shareable:
        domains = cache.domains(mln, [db])  # type: ignore[union-attr]
        ev = cache.evidence(mln, db, domains)  # type: ignore[union-attr]
    else:
        domains = Domains.build(mln, [db])
        ev = build_evidence(mln, db, closed_world=list(mln.predicates), domains=domains)
    for name, t in ev.predicates.items():
        if len(t.unknown_keys):
            key = int(t.unknown_keys[0])
            args = [ev.domains.constant_names[c] for c in t.decode(np.array([key]))[0]]
            raise MLNEvidenceError(
                f"training database {db.source} leaves {name}({', '.join(args)}) unknown "
                "('?' or soft evidence); structure learning needs every atom true or false",
                suggestion="remove the '?' and probability lines (absent atoms are false)",
            )
        if t.n_atoms > MAX_DENSE_ATOMS:
            raise MLNValueError(
                f"predicate {t.decl.signature} has {t.n_atoms:.3g} ground atoms in "
                f"{db.source}: too many for structure learning's dense world"
            )
    return ev


def build_world(
    mln: MLN,
    databases: Sequence[Database],
    query: Sequence[str],
    index_cache: IndexCache | None = None,
) -> World:
    """Index ``databases`` (each its own domain) as one observed world.

    With ``index_cache`` the databases' evidence tables come from it (built there
    once; see :class:`IndexCache`), the same arrays as without.

    Raises
    ------
    MLNEvidenceError
        When a database has unknown (``?``) or soft atoms: structure learning,
        like weight learning, needs every atom true or false.
    """
    evs = [_index(mln, db, index_cache) for db in databases]
    n_db = len(evs)
    type_size = {
        ty: np.array([len(ev.domains.of_type.get(ty, [])) for ev in evs], dtype=np.int64)
        for ty in mln.types
    }
    strides, base, truth, true_pos, true_db = {}, {}, {}, {}, {}
    for name, decl in mln.predicates.items():
        tabs = [ev.predicates[name] for ev in evs]
        arrays = None if index_cache is None else index_cache.predicate_arrays(tabs)
        if arrays is None:
            arrays = _predicate_arrays(tabs, decl.arity)
            if index_cache is not None:
                index_cache.keep_predicate_arrays(tabs, arrays)
        base[name], strides[name], truth[name], true_pos[name], true_db[name] = arrays
    row_base = {p: np.zeros(n_db, dtype=np.int64) for p in query}
    pred_parts, db_parts = [], []
    n = 0
    for d in range(n_db):
        for i, p in enumerate(query):
            row_base[p][d] = n
            k = evs[d].predicates[p].n_atoms
            pred_parts.append(np.full(k, i, dtype=np.int64))
            db_parts.append(np.full(k, d, dtype=np.int64))
            n += k

    def cat(parts: list[np.ndarray]) -> np.ndarray:
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)

    world = World(
        evs, n_db, type_size, strides, base, truth, true_pos, true_db, row_base,
        cat(pred_parts), cat(db_parts), n, list(query),
    )  # fmt: skip
    world.moves, world.move_term, world.term_predicate = _terms_and_moves(world, mln, databases)
    return world


def _predicate_arrays(tabs: list, arity: int) -> tuple[np.ndarray, ...]:
    """Return one predicate's world arrays over its tables (one per database).

    ``(base, strides, truth, true_pos, true_db)``: each database's first index in the
    dense truth array, its strides, the truth array, and the true atoms' argument
    positions and databases.
    """
    n_db = len(tabs)
    n_atoms = np.array([t.n_atoms for t in tabs], dtype=np.int64)
    base = np.concatenate([[0], np.cumsum(n_atoms)[:-1]]).astype(np.int64)
    strides = np.array([t.strides for t in tabs], dtype=np.int64).reshape(n_db, arity)
    tv = np.zeros(int(n_atoms.sum()), dtype=bool)
    # Every database's true atoms at once (hundreds of small databases: the Sorter's
    # states): per atom its database's strides and domain sizes.
    keys = np.concatenate([t.true_keys for t in tabs]).astype(np.int64)
    adb = np.repeat(
        np.arange(n_db, dtype=np.int64), [len(t.true_keys) for t in tabs]
    )  # fmt: skip
    tv[base[adb] + keys] = True
    sizes = np.array([[len(dom) for dom in t.domains] for t in tabs], dtype=np.int64)
    sizes = np.maximum(sizes.reshape(n_db, arity), 1)
    return base, strides, tv, (keys[:, None] // strides[adb]) % sizes[adb], adb


def _terms_and_moves(
    world: World, mln: MLN, databases: Sequence[Database]
) -> tuple[sp.csr_matrix | None, np.ndarray, np.ndarray]:
    """Return the moves matrix (None without blocks), each move's term, each term's predicate.

    Raises
    ------
    MLNEvidenceError
        When a block of a training database has no true atom or more than one.
    """
    blocked = {p for p in world.query if mln.predicates[p].block_args}
    if not blocked:
        return None, np.arange(world.n_rows, dtype=np.int64), world.row_predicate.copy()
    move_rows: list[np.ndarray] = []  # per move, its atoms' rows (one or two)
    move_term: list[np.ndarray] = []
    term_pred: list[np.ndarray] = []
    n_terms = 0
    for d in range(world.n_db):
        for i, p in enumerate(world.query):
            t = world.evs[d].predicates[p]
            first = int(world.row_base[p][d])
            if p not in blocked:
                k = t.n_atoms
                move_rows.append(np.stack([first + np.arange(k), np.full(k, -1)], axis=1))
                move_term.append(n_terms + np.arange(k, dtype=np.int64))
                term_pred.append(np.full(k, i, dtype=np.int64))
                n_terms += k
                continue
            if t.n_atoms == 0:
                continue
            keys = np.arange(t.n_atoms, dtype=np.int64)
            free = [a for a in range(len(t.domains)) if a not in t.decl.block_args]
            block = np.zeros(t.n_atoms, dtype=np.int64)
            for a in free:  # the block: the mixed-radix number of the non-'!' arguments
                block = block * max(len(t.domains[a]), 1) + (keys // t.strides[a]) % len(
                    t.domains[a]
                )
            value = world.truth[p][world.base[p][d] + keys]
            _, block = np.unique(block, return_inverse=True)
            n_blocks = int(block.max()) + 1 if len(block) else 0
            n_true = np.bincount(block[value], minlength=n_blocks)
            bad = np.flatnonzero(n_true != 1)
            if len(bad):
                atom = int(keys[block == bad[0]][0])
                names = world.evs[d].domains.constant_names
                ids = t.decode(np.array([atom]))[0]
                args = ", ".join(
                    "*" if a in t.decl.block_args else names[c] for a, c in enumerate(ids)
                )
                raise MLNEvidenceError(
                    f"training database {databases[d].source}: the block {p}({args}) has "
                    f"{int(n_true[bad[0]])} true atoms; a '!' block needs exactly one",
                    suggestion="give the block exactly one true atom, or declare the "
                    "predicate without '!'",
                )
            true_row = np.zeros(n_blocks, dtype=np.int64)
            true_row[block[value]] = first + keys[value]
            others = np.flatnonzero(~value)
            order = np.argsort(block[others], kind="stable")
            others = others[order]
            move_rows.append(np.stack([true_row[block[others]], first + others], axis=1))
            move_term.append(n_terms + block[others])
            term_pred.append(np.full(n_blocks, i, dtype=np.int64))
            n_terms += n_blocks
    rows = np.concatenate(move_rows) if move_rows else np.zeros((0, 2), dtype=np.int64)
    n_moves = len(rows)
    take = rows >= 0
    mi = np.repeat(np.arange(n_moves, dtype=np.int64), take.sum(axis=1))
    moves = sp.csr_matrix(
        (np.ones(len(mi)), (mi, rows[take])), shape=(n_moves, world.n_rows)
    )  # fmt: skip
    return (
        moves,
        np.concatenate(move_term) if move_term else np.zeros(0, dtype=np.int64),
        np.concatenate(term_pred) if term_pred else np.zeros(0, dtype=np.int64),
    )
