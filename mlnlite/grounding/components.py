"""Connected components of a ground network, and the sub-networks they induce.

Two atoms are connected when they share a clause or a block. Components are
independent: MAP states and marginals can be computed for each separately.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from mlnlite.grounding.network import GroundNetwork


@dataclass(frozen=True, eq=False)
class Component:
    """One connected component: global ids and the renumbered sub-network."""

    atoms: np.ndarray  # int64, sorted global atom ids
    clauses: np.ndarray  # int64, global clause ids
    network: GroundNetwork


def component_labels(network: GroundNetwork) -> tuple[int, np.ndarray]:
    """Return ``(number of components, label per atom)``.

    Uses :func:`scipy.sparse.csgraph.connected_components` on the bipartite
    graph of atoms and clauses (blocks count as clauses).
    """
    n = network.n_atoms
    if n == 0:
        return 0, np.zeros(0, dtype=np.int32)
    atoms = np.abs(network.clause_lits).astype(np.int64) - 1
    rows = np.repeat(np.arange(network.n_clauses), np.diff(network.clause_ptr))
    b_rows = np.repeat(np.arange(network.n_blocks), np.diff(network.block_ptr)) + network.n_clauses
    rows = np.concatenate([rows, b_rows])
    cols = np.concatenate([atoms, network.block_atoms.astype(np.int64)])
    m = network.n_clauses + network.n_blocks
    # atoms are nodes 0..n-1, clauses and blocks n..n+m-1
    g = sp.coo_matrix((np.ones(len(rows), dtype=np.int8), (cols, rows + n)), shape=(n + m, n + m))
    k, labels = connected_components(g, directed=False)
    atom_labels = labels[:n]
    # renumber so labels are 0..k'-1 over atoms only (clause nodes share their atoms' labels)
    uniq, atom_labels = np.unique(atom_labels, return_inverse=True)
    return len(uniq), atom_labels.astype(np.int32)


def subnetwork(network: GroundNetwork, atoms: np.ndarray, clauses: np.ndarray) -> GroundNetwork:
    """Return the network restricted to ``atoms`` (sorted) and ``clauses`` (over those atoms)."""
    atoms = np.asarray(atoms, dtype=np.int64)
    clauses = np.asarray(clauses, dtype=np.int64)
    remap = np.full(network.n_atoms, -1, dtype=np.int64)
    remap[atoms] = np.arange(len(atoms))
    sizes = np.diff(network.clause_ptr)[clauses]
    ptr = np.concatenate([[0], np.cumsum(sizes)])
    idx = (
        np.repeat(network.clause_ptr[clauses] - ptr[:-1], sizes) + np.arange(ptr[-1])
        if len(clauses)
        else np.zeros(0, dtype=np.int64)
    )
    lits = network.clause_lits[idx]
    new_lits = np.sign(lits) * (remap[np.abs(lits) - 1] + 1)
    ab = network.atom_block()
    in_comp = np.zeros(network.n_blocks, dtype=bool)
    in_comp[ab[atoms][ab[atoms] >= 0]] = True
    blocks = np.flatnonzero(in_comp)
    bsizes = np.diff(network.block_ptr)[blocks]
    bptr = np.concatenate([[0], np.cumsum(bsizes)])
    bidx = (
        np.repeat(network.block_ptr[blocks] - bptr[:-1], bsizes) + np.arange(bptr[-1])
        if len(blocks)
        else np.zeros(0, dtype=np.int64)
    )
    return GroundNetwork(
        atom_predicate=network.atom_predicate[atoms],
        atom_args=network.atom_args[atoms],
        is_query=network.is_query[atoms],
        clause_ptr=ptr,
        clause_lits=new_lits,
        weights=network.weights[clauses],
        hard=network.hard[clauses],
        clause_origin=network.clause_origin[clauses],
        block_ptr=bptr,
        block_atoms=remap[network.block_atoms[bidx]],
        predicate_names=network.predicate_names,
        constant_names=network.constant_names,
        origin_text=network.origin_text,
        multiplicity=network.multiplicity[clauses],
        truth=None if network.truth is None else network.truth[atoms],
    )


def components(network: GroundNetwork, min_atoms: int = 0) -> list[Component]:
    """Split ``network`` into its connected components.

    Parameters
    ----------
    network : GroundNetwork
        The network to split.
    min_atoms : int, default 0
        Components with fewer atoms are merged into shared groups of at least
        this many atoms (they stay independent; fewer, larger pieces save
        per-call overhead in solvers). 0 keeps every component separate.

    Returns
    -------
    list of Component
        In order of their smallest atom id; together they cover every atom and
        clause exactly once.
    """
    k, labels = component_labels(network)
    if k == 0:
        return []
    if min_atoms > 1:
        sizes = np.bincount(labels, minlength=k)
        group = np.empty(k, dtype=np.int64)
        nxt, fill = 0, 0
        for lab in range(k):
            if sizes[lab] >= min_atoms:
                group[lab] = nxt
                nxt += 1
        small_group = -1
        for lab in range(k):
            if sizes[lab] < min_atoms:
                if small_group < 0 or fill >= min_atoms:
                    small_group, fill = nxt, 0
                    nxt += 1
                group[lab] = small_group
                fill += sizes[lab]
        labels = group[labels]
        k = nxt
    first_atom = np.abs(network.clause_lits[network.clause_ptr[:-1]]) - 1
    clause_label = labels[first_atom] if network.n_clauses else np.zeros(0, dtype=np.int64)
    atom_order = np.argsort(labels, kind="stable")
    atom_bounds = np.searchsorted(labels[atom_order], np.arange(k + 1))
    clause_order = np.argsort(clause_label, kind="stable")
    clause_bounds = np.searchsorted(clause_label[clause_order], np.arange(k + 1))
    out = []
    for lab in range(k):
        atoms = np.sort(atom_order[atom_bounds[lab] : atom_bounds[lab + 1]])
        cl = clause_order[clause_bounds[lab] : clause_bounds[lab + 1]]
        out.append(Component(atoms, cl, subnetwork(network, atoms, cl)))
    out.sort(key=lambda comp: int(comp.atoms[0]))
    return out
