"""Soft at-most-one cliques: found among pair clauses, used by the MIP and the samplers.

"At most one advisor" grounds to one soft clause ``!x_i v !x_j`` of weight
``w`` for every pair of a clique ``S`` (on Tuffy's ``cse``: 154,904 of the
161,932 clauses). With ``t`` true atoms they cost ``w t (t - 1) / 2``: one
factor of ``t`` instead of ``|S| (|S| - 1) / 2`` clauses. The integer program
(:mod:`mlnlite.inference.map.mip`) prices it with tangent rows; the samplers
(:mod:`mlnlite.inference.kernels.engine`) keep it as one clique factor, which
MC-SAT slices with one draw (:mod:`mlnlite.inference.kernels.samplesat`).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, replace

import numpy as np

from mlnlite.grounding.network import GroundNetwork


@dataclass(frozen=True, eq=False)
class Cliques:
    """Soft at-most-one cliques found among a network's negative pair clauses.

    ``atoms[ptr[s]:ptr[s + 1]]`` are the atoms of clique ``s``, each pair of which
    carries a clause ``!a v !b`` of weight ``weight[s]``; ``covered`` lists the
    clause rows the cliques replace.
    """

    ptr: np.ndarray  # int64 [n_cliques + 1]
    atoms: np.ndarray  # int64
    weight: np.ndarray  # float64 [n_cliques]
    covered: np.ndarray  # int64, clause rows

    @property
    def n_cliques(self) -> int:
        """Number of cliques."""
        return len(self.weight)


def _both_negative(network: GroundNetwork, lo: int, hi: int, sizes: np.ndarray) -> np.ndarray:
    """Per clause ``lo..hi-1``: two literals, both negative (``!a v !b``; the others False).

    In the row selection, so a network whose two-literal clauses are not of this
    form (smokers' ``!Smokes(x) v Smokes(y)``: 10^8 of them) selects none instead
    of holding every two-literal row's offsets and literals (~3 GB at 10^8).
    """
    starts = np.asarray(network.clause_ptr[lo:hi], dtype=np.int64)
    lits = network.clause_lits
    out = sizes == 2
    first = starts[out]
    out[out] = (np.asarray(lits[first]) < 0) & (np.asarray(lits[first + 1]) < 0)
    return out


def find_cliques(network: GroundNetwork, min_size: int = 3) -> Cliques:
    """Cover the soft ``!a v !b`` clauses of equal weight greedily by cliques (``min_size``+ atoms).

    For each weight, atoms are visited by decreasing degree; a clique grows from
    an atom over its neighbours (in id order) that are adjacent to every member
    so far; the clique's pair clauses are then removed from the graph. Only
    cliques whose every pair has a clause are returned, so pricing a clique by
    ``w k (k - 1) / 2`` is exact.
    """
    from mlnlite.inference.disk_state import select_rows

    # (over a network on disk, in pieces: one pass's temporaries and pages not in RAM)
    two = select_rows(network, lambda lo, hi, sizes: ~network.hard[lo:hi] & (sizes == 2) & (
        network.weights[lo:hi] > 0) & _both_negative(network, lo, hi, sizes))
    starts = network.clause_ptr[two]
    a = -network.clause_lits[starts].astype(np.int64) - 1
    b = -network.clause_lits[starts + 1].astype(np.int64) - 1
    by_weight: dict[float, list[int]] = defaultdict(list)
    for k, w in enumerate(network.weights[two].tolist()):
        by_weight[w].append(k)
    ptr = [0]
    members: list[int] = []
    weights: list[float] = []
    covered: list[int] = []
    for w, ks in by_weight.items():
        if len(ks) < 3:
            continue
        adj: dict[int, dict[int, int]] = defaultdict(dict)
        for k in ks:
            u, v = int(a[k]), int(b[k])
            adj[u][v] = int(two[k])
            adj[v][u] = int(two[k])
        for v in sorted(adj, key=lambda x: -len(adj[x])):
            while len(adj[v]) >= min_size - 1:
                clique = [v]
                for u in sorted(adj[v]):
                    if all(u in adj[c] for c in clique[1:]):
                        clique.append(u)
                if len(clique) < min_size:
                    break
                for i, u in enumerate(clique):
                    for x in clique[i + 1 :]:
                        covered.append(adj[u].pop(x))
                        del adj[x][u]
                members.extend(sorted(clique))
                ptr.append(len(members))
                weights.append(w)
    return Cliques(
        np.asarray(ptr, np.int64),
        np.asarray(members, np.int64),
        np.asarray(weights, np.float64),
        np.asarray(sorted(covered), np.int64),
    )


def factor_cliques(network: GroundNetwork) -> tuple[GroundNetwork, Cliques]:
    """Return ``network`` without the pair clauses of its cliques, and those cliques.

    The cliques are those of :func:`find_cliques` restricted for the samplers'
    engine: pairwise disjoint and over atoms in no ``!`` block (a clique that
    breaks either rule keeps its pair clauses). The returned network has the
    same atoms; its cost plus each clique's ``w t (t - 1) / 2`` is the cost of
    ``network``.
    """
    from mlnlite.inference.map.cpi import _with_rows, rows_of

    found = find_cliques(network)
    empty = Cliques(np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0),
                    np.zeros(0, np.int64))
    if found.n_cliques == 0:
        return network, empty
    in_block = network.atom_block() >= 0
    clique_of = np.full(network.n_atoms, -1, np.int64)
    ptr = [0]
    members: list[np.ndarray] = []
    weights: list[float] = []
    for s in range(found.n_cliques):
        atoms = found.atoms[found.ptr[s] : found.ptr[s + 1]]
        if in_block[atoms].any() or (clique_of[atoms] >= 0).any():
            continue
        clique_of[atoms] = len(weights)
        members.append(atoms)
        ptr.append(ptr[-1] + len(atoms))
        weights.append(float(found.weight[s]))
    if not weights:
        return network, empty
    # A covered row belongs to a kept clique when both its atoms do and it has the
    # clique's weight (find_cliques covers each pair once per weight; rows of
    # another weight over the same atoms belong to a clique that was not kept).
    rows = found.covered
    starts = network.clause_ptr[rows]
    u = clique_of[np.abs(network.clause_lits[starts]) - 1]
    v = clique_of[np.abs(network.clause_lits[starts + 1]) - 1]
    kept_w = np.asarray(weights, np.float64)
    mine = (u >= 0) & (u == v)
    mine[mine] = network.weights[rows[mine]] == kept_w[u[mine]]
    drop = rows[mine]
    keep = np.ones(network.n_clauses, bool)
    keep[drop] = False
    rest = _with_rows(network, rows_of(network, np.flatnonzero(keep)))
    rest = replace(rest, multiplicity=network.multiplicity[keep])
    cliques = Cliques(np.asarray(ptr, np.int64), np.concatenate(members).astype(np.int64),
                      np.asarray(weights, np.float64), np.asarray(drop, np.int64))
    return rest, cliques


__all__ = ["Cliques", "factor_cliques", "find_cliques"]
