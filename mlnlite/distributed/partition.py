"""Cut a ground network into parts of bounded size with few cut clauses.

Connected components come first: they share no clause, so packing whole
components into parts cuts nothing. A component with more atoms than a part
may hold is split by METIS (through ``pymetis``) on its atom graph.

Why METIS (pymetis) and not mt-kahypar: both install here as manylinux wheels,
and mt-kahypar minimises cut hyperedges (here: cut clauses) exactly where
METIS minimises cut graph edges of a clique expansion, an approximation. We
chose pymetis because it is single-threaded, deterministic for a seed, small
(no TBB thread pool competing with Ray's workers for the cores) and its CSR
input is what the network already stores; the clique expansion weights every
clause's pairs by ``1 / (len - 1)`` so that a cut clause costs about one unit
whatever its length, and clauses longer than :data:`CLIQUE_LIMIT` literals
connect their atoms in a chain (linear, not quadratic, in their length).

Blocks (``!`` declarations) are never split: the atoms of a block are one
METIS vertex, weighted by their number, so that every part can move the true
atom of each of its blocks without a neighbour's consent.

The part graph (parts adjacent when a clause touches both) is coloured
greedily (largest degree first); parts of one colour share no clause, so they
can be solved or sampled at the same time with everything else fixed
(:mod:`mlnlite.distributed.map`, :mod:`mlnlite.distributed.gibbs`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from mlnlite._sorted_sets import unique
from mlnlite.errors import MLNError
from mlnlite.grounding.components import component_labels
from mlnlite.grounding.network import GroundNetwork

CLIQUE_LIMIT = 12


@dataclass(frozen=True, eq=False)
class Partition:
    """An assignment of every atom to a part, and what the cut costs.

    Attributes
    ----------
    part_of : numpy.ndarray
        int32 [n_atoms]: the part of each atom.
    n_parts : int
        Number of parts.
    colour : numpy.ndarray
        int32 [n_parts]: a colour per part; adjacent parts differ.
    part_atoms : numpy.ndarray
        int64 [n_parts]: atoms per part.
    cut_clauses : numpy.ndarray
        int64 [n_parts]: clauses touching the part and another part.
    boundary_atoms : numpy.ndarray
        int64 [n_parts]: atoms of other parts that the part's clauses read.
    n_cut_clauses : int
        Clauses touching two or more parts (each counted once).
    split_components : int
        Components too big for one part, split by METIS.
    """

    part_of: np.ndarray
    n_parts: int
    colour: np.ndarray
    part_atoms: np.ndarray
    cut_clauses: np.ndarray
    boundary_atoms: np.ndarray
    n_cut_clauses: int
    split_components: int

    @property
    def n_colours(self) -> int:
        """Number of colours (sequential steps of one round)."""
        return int(self.colour.max()) + 1 if self.n_parts else 0

    def summary(self) -> str:
        """Return one line: parts, colours, cut clauses and boundary atoms."""
        return (
            f"{self.n_parts} parts ({self.n_colours} colours), atoms per part "
            f"{int(self.part_atoms.min()) if self.n_parts else 0}-"
            f"{int(self.part_atoms.max()) if self.n_parts else 0}, "
            f"{self.n_cut_clauses} cut clauses, "
            f"{int(self.boundary_atoms.sum())} boundary atoms over all parts"
        )


def _atom_units(network: GroundNetwork) -> tuple[np.ndarray, int]:
    """Return ``(unit per atom, number of units)``: a block is one unit, a free atom one."""
    block_of = network.atom_block()
    free = block_of < 0
    unit = np.empty(network.n_atoms, dtype=np.int64)
    unit[~free] = block_of[~free]
    unit[free] = network.n_blocks + np.arange(int(free.sum()))
    # Renumber densely (a block with no atoms cannot occur, but stay safe).
    uniq, unit = np.unique(unit, return_inverse=True)
    return unit.astype(np.int64), len(uniq)


def _unit_graph(network: GroundNetwork, unit: np.ndarray, n_units: int,
                clauses: np.ndarray, clause_weight: np.ndarray | None = None) -> sp.csr_matrix:
    """Return the weighted clique expansion of ``clauses`` over units (symmetric CSR).

    ``clause_weight`` (one factor per clause of the network) scales a clause's edges.
    """
    ptr = network.clause_ptr
    sizes = np.diff(ptr)[clauses]
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    for k in unique(sizes):
        if k < 2:
            continue
        cs = clauses[sizes == k]
        idx = ptr[cs][:, None] + np.arange(k)[None, :]
        u = unit[np.abs(network.clause_lits[idx]) - 1]  # [m, k]
        if k <= CLIQUE_LIMIT:
            a, b = np.triu_indices(k, 1)
            w = 1.0 / (k - 1)
        else:
            a, b = np.arange(k - 1), np.arange(1, k)
            w = 1.0
        rows.append(u[:, a].ravel())
        cols.append(u[:, b].ravel())
        f = np.ones(len(cs)) if clause_weight is None else clause_weight[cs]
        vals.append(np.repeat(w * f, len(a)))
    if not rows:
        return sp.csr_matrix((n_units, n_units))
    r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    keep = r != c
    g = sp.coo_matrix((v[keep], (r[keep], c[keep])), shape=(n_units, n_units)).tocsr()
    return (g + g.T).tocsr()


def _metis(graph: sp.csr_matrix, vweights: np.ndarray, n_parts: int, seed: int) -> np.ndarray:
    """Return METIS's part per vertex of ``graph`` (integer edge weights, scaled)."""
    if n_parts <= 1 or graph.shape[0] <= n_parts:
        return np.arange(graph.shape[0]) % max(n_parts, 1)
    try:
        import pymetis
    except ImportError:
        raise MLNError(
            "splitting a component too big for one part needs pymetis: "
            "pip install 'mlnlite[ray]' (or pip install pymetis)"
        ) from None
    if n_parts <= 1 or graph.shape[0] <= n_parts:
        return np.arange(graph.shape[0]) % max(n_parts, 1)
    graph.sum_duplicates()
    # METIS wants positive integer weights: 1/(k-1) scaled to whole units.
    ew = np.maximum(1, np.rint(graph.data * 60)).astype(np.int64)
    opts = pymetis.Options(seed=int(seed))
    _, membership = pymetis.part_graph(
        n_parts, pymetis.CSRAdjacency(graph.indptr.astype(np.int64),
                                      graph.indices.astype(np.int64)),
        eweights=ew, vweights=vweights.astype(np.int64), options=opts,
    )
    return np.asarray(membership, dtype=np.int64)


def _colour(n_parts: int, edges: np.ndarray) -> np.ndarray:
    """Return a greedy colouring (largest degree first) of the part graph."""
    adj: list[set[int]] = [set() for _ in range(n_parts)]
    for a, b in edges:
        adj[int(a)].add(int(b))
        adj[int(b)].add(int(a))
    colour = np.full(n_parts, -1, dtype=np.int32)
    for p in sorted(range(n_parts), key=lambda q: -len(adj[q])):
        used = {int(colour[q]) for q in adj[p] if colour[q] >= 0}
        c = 0
        while c in used:
            c += 1
        colour[p] = c
    return colour


def clause_parts(network: GroundNetwork, part_of: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(clause, part)`` pairs, one per part each clause touches (sorted, unique)."""
    atoms = np.abs(network.clause_lits).astype(np.int64) - 1
    clause = np.repeat(np.arange(network.n_clauses, dtype=np.int64), np.diff(network.clause_ptr))
    width = int(part_of.max()) + 1 if len(part_of) else 1
    pairs = unique(clause * width + part_of[atoms])
    return pairs // width, pairs % width


def partition_network(network: GroundNetwork, max_part_atoms: int = 100_000,
                      min_parts: int = 1, seed: int = 0,
                      clause_weight: np.ndarray | None = None) -> Partition:
    """Split ``network`` into parts of at most ``max_part_atoms`` atoms (blocks kept whole).

    Parameters
    ----------
    network : GroundNetwork
        The network (in memory or on disk: only its clause and block arrays are read).
    max_part_atoms : int, default 100_000
        Most atoms in one part; a component above it is split by METIS into
        ``ceil(size / max_part_atoms)`` parts.
    min_parts : int, default 1
        At least this many parts (e.g. a few per worker, so that every colour
        of a round has work for every worker); the largest components are split
        further when the components alone give fewer.
    seed : int, default 0
        METIS's seed.
    clause_weight : numpy.ndarray, optional
        A factor per clause on the cost of cutting it (default 1 each); see
        :func:`shifted_partition`.

    Returns
    -------
    Partition
    """
    if max_part_atoms < 1:
        raise MLNError(f"max_part_atoms must be at least 1, not {max_part_atoms}")
    n = network.n_atoms
    if n == 0:
        z = np.zeros(0, np.int64)
        return Partition(np.zeros(0, np.int32), 0, np.zeros(0, np.int32), z, z, z, 0, 0)
    unit, n_units = _atom_units(network)
    unit_size = np.bincount(unit, minlength=n_units)
    if int(unit_size.max()) > max_part_atoms:
        raise MLNError(
            f"a block of {int(unit_size.max())} atoms does not fit in a part of "
            f"{max_part_atoms} atoms: raise the part size"
        )
    n_comp, comp = component_labels(network)
    comp_size = np.bincount(comp, minlength=n_comp)
    # How many pieces each component is cut into.
    pieces = np.maximum(1, -(-comp_size // max_part_atoms))
    while pieces.sum() < min(min_parts, n):
        # Split the component whose pieces are largest once more.
        per = comp_size / pieces
        c = int(np.argmax(per))
        if per[c] <= 1:
            break
        pieces[c] += 1
    part_of = np.full(n, -1, dtype=np.int64)
    # Whole components first: pack them (largest first) into parts up to the bound.
    whole = np.flatnonzero(pieces == 1)
    order = whole[np.argsort(-comp_size[whole], kind="stable")]
    n_bins = max(0, min(min_parts, n) - int(pieces[pieces > 1].sum()))
    bins: list[int] = []  # atoms per open bin
    comp_bin = np.full(n_comp, -1, dtype=np.int64)
    for c in order:
        s = int(comp_size[c])
        # The least filled bin that fits; a new bin while fewer than asked for.
        best = -1
        if len(bins) >= max(n_bins, 1):
            fits = [i for i, b in enumerate(bins) if b + s <= max_part_atoms]
            if fits:
                best = min(fits, key=lambda i: bins[i])
        if best < 0:
            bins.append(0)
            best = len(bins) - 1
        bins[best] += s
        comp_bin[c] = best
    in_whole = pieces[comp] == 1
    part_of[in_whole] = comp_bin[comp[in_whole]]
    next_part = len(bins)
    split = np.flatnonzero(pieces > 1)
    if len(split):
        atom_clause = np.repeat(np.arange(network.n_clauses, dtype=np.int64),
                                np.diff(network.clause_ptr))
        clause_comp = np.full(network.n_clauses, -1, dtype=np.int64)
        clause_comp[atom_clause] = comp[np.abs(network.clause_lits) - 1]
    for c in split:
        atoms = np.flatnonzero(comp == c)
        units, local = np.unique(unit[atoms], return_inverse=True)
        clauses = np.flatnonzero(clause_comp == c)
        g = _component_graph(network, unit, units, clauses, clause_weight)
        member = _metis(g, unit_size[units], int(pieces[c]), seed)
        part_of[atoms] = next_part + member[local]
        next_part += int(pieces[c])
    # Dense part numbers (METIS may leave a part empty).
    _, part_of = np.unique(part_of, return_inverse=True)
    part_of = part_of.astype(np.int32)
    n_parts = int(part_of.max()) + 1
    clause, part = clause_parts(network, part_of)
    touches = np.bincount(clause, minlength=network.n_clauses)
    cut = touches[clause] > 1
    cut_per_part = np.bincount(part[cut], minlength=n_parts).astype(np.int64)
    # Part graph edges: parts sharing a cut clause.
    edges = _part_edges(clause[cut], part[cut])
    colour = _colour(n_parts, edges)
    boundary = boundary_counts(network, part_of, n_parts)
    return Partition(
        part_of=part_of, n_parts=n_parts, colour=colour,
        part_atoms=np.bincount(part_of, minlength=n_parts).astype(np.int64),
        cut_clauses=cut_per_part, boundary_atoms=boundary,
        n_cut_clauses=int((touches > 1).sum()), split_components=int(len(split)),
    )


SHIFT_WEIGHT = 200.0


def shifted_partition(network: GroundNetwork, first: Partition, max_part_atoms: int,
                      min_parts: int = 1, seed: int = 0) -> Partition:
    """Return a second partition whose cut avoids the clauses ``first`` cuts.

    Partitioned MAP alternates between the two: a move that needs atoms of two
    parts of ``first`` at once (on UW-CSE, swapping ``advisedBy(a, b)`` for
    ``advisedBy(b, a)`` across a cut) is no single part's move there, and
    block coordinate descent stops short of it; here METIS pays
    :data:`SHIFT_WEIGHT` times more for cutting those clauses, so their atoms
    mostly share a part and the move becomes one part's.
    """
    clause, _ = clause_parts(network, first.part_of)
    touches = np.bincount(clause, minlength=network.n_clauses)
    weight = np.where(touches > 1, SHIFT_WEIGHT, 1.0)
    return partition_network(network, max_part_atoms, min_parts=min_parts, seed=seed + 1,
                             clause_weight=weight)


def _component_graph(network: GroundNetwork, unit: np.ndarray, units: np.ndarray,
                     clauses: np.ndarray,
                     clause_weight: np.ndarray | None = None) -> sp.csr_matrix:
    """Return the unit graph of one component, its units renumbered ``0..len(units)-1``."""
    remap = np.zeros(int(unit.max()) + 1, dtype=np.int64)
    remap[units] = np.arange(len(units))
    return _unit_graph(network, remap[unit], len(units), clauses, clause_weight)


def _part_edges(clause: np.ndarray, part: np.ndarray) -> np.ndarray:
    """Return the unique pairs of parts that share a clause (from sorted clause-part pairs)."""
    if len(clause) == 0:
        return np.zeros((0, 2), np.int64)
    starts = np.flatnonzero(np.r_[True, clause[1:] != clause[:-1]])
    ends = np.r_[starts[1:], len(clause)]
    pairs = []
    for s, e in zip(starts, ends, strict=True):
        ps = part[s:e]
        for i in range(len(ps)):
            for j in range(i + 1, len(ps)):
                pairs.append((int(ps[i]), int(ps[j])))
    return np.unique(np.asarray(pairs, dtype=np.int64), axis=0) if pairs else np.zeros(
        (0, 2), np.int64)


def boundary_counts(network: GroundNetwork, part_of: np.ndarray, n_parts: int) -> np.ndarray:
    """Return per part the number of other parts' atoms its clauses read."""
    atoms = np.abs(network.clause_lits).astype(np.int64) - 1
    clause_part, part = clause_parts(network, part_of)
    # For each (clause, part touching it) pair, the clause's atoms of other parts.
    # Join on clause: expand each pair with the clause's literals.
    starts = network.clause_ptr[clause_part]
    sizes = np.diff(network.clause_ptr)[clause_part]
    idx = np.repeat(starts, sizes) + (np.arange(int(sizes.sum())) - np.repeat(
        np.cumsum(sizes) - sizes, sizes))
    reader = np.repeat(part, sizes)
    atom = atoms[idx]
    other = part_of[atom] != reader
    key = unique(reader[other].astype(np.int64) * network.n_atoms + atom[other])
    return np.bincount(key // max(network.n_atoms, 1), minlength=n_parts).astype(np.int64)


__all__ = ["CLIQUE_LIMIT", "SHIFT_WEIGHT", "Partition", "boundary_counts", "clause_parts",
           "partition_network", "shifted_partition"]
