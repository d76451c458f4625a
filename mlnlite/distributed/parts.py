"""A part's clauses with the other parts' atoms fixed: the unit of work a worker gets.

A :class:`PartNetwork` holds what one part needs for the whole run and is sent
to its worker once: the clauses that touch the part's atoms, over local atom
ids where the part's own atoms come first (``0 .. n_inner-1``) and the
boundary atoms (other parts' atoms those clauses read) after them. Every round
the worker receives only the boundary atoms' current values and
:func:`condition` simplifies the clauses under them (a clause a fixed literal
satisfies drops out, a false fixed literal is removed), leaving a network over
the part's atoms alone that the project's solvers and samplers take as they
are. The dropped clauses' cost is the same whatever the part does, so
improving the conditioned network's cost improves the whole network's by as
much (what makes Gauss-Seidel rounds monotone).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mlnlite._sorted_sets import unique
from mlnlite.distributed.partition import Partition, clause_parts
from mlnlite.grounding.network import GroundNetwork


@dataclass(frozen=True, eq=False)
class PartNetwork:
    """One part: its atoms, its boundary and the clauses touching it (local ids).

    Attributes
    ----------
    part : int
        The part's number.
    atoms : numpy.ndarray
        int64: global ids of the part's atoms (local ids ``0 .. n_inner-1``).
    boundary : numpy.ndarray
        int64: global ids of the boundary atoms (local ids ``n_inner ..``).
    clause_ptr, clause_lits : numpy.ndarray
        CSR of the clauses touching the part, literals over local ids.
    weights : numpy.ndarray
        float64 weight per clause (``inf`` when hard).
    hard : numpy.ndarray
        bool per clause.
    multiplicity : numpy.ndarray
        float64 per clause.
    block_ptr, block_atoms : numpy.ndarray
        The part's blocks (all inside it), over local ids.
    """

    part: int
    atoms: np.ndarray
    boundary: np.ndarray
    clause_ptr: np.ndarray
    clause_lits: np.ndarray
    weights: np.ndarray
    hard: np.ndarray
    multiplicity: np.ndarray
    block_ptr: np.ndarray
    block_atoms: np.ndarray

    @property
    def n_inner(self) -> int:
        """Number of the part's own atoms."""
        return int(len(self.atoms))

    @property
    def cost(self) -> int:
        """Estimated work of a call on the part: its literals plus its atoms (for dealing)."""
        return int(len(self.clause_lits) + self.n_inner)

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays (what sending the part to a worker costs)."""
        return int(sum(a.nbytes for a in (self.atoms, self.boundary, self.clause_ptr,
                                          self.clause_lits, self.weights, self.hard,
                                          self.multiplicity, self.block_ptr, self.block_atoms)))


def build_parts(network: GroundNetwork, partition: Partition) -> list[PartNetwork]:
    """Return the :class:`PartNetwork` of every part of ``partition``."""
    part_of = partition.part_of.astype(np.int64)
    clause, part = clause_parts(network, part_of)
    order = np.argsort(part, kind="stable")
    clause, part = clause[order], part[order]
    bounds = np.searchsorted(part, np.arange(partition.n_parts + 1))
    atom_order = np.argsort(part_of, kind="stable")
    atom_bounds = np.searchsorted(part_of[atom_order], np.arange(partition.n_parts + 1))
    block_of = network.atom_block()
    sizes_all = np.diff(network.clause_ptr)
    out = []
    for p in range(partition.n_parts):
        cs = clause[bounds[p]:bounds[p + 1]]
        inner = np.sort(atom_order[atom_bounds[p]:atom_bounds[p + 1]]).astype(np.int64)
        sizes = sizes_all[cs]
        ptr = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        idx = np.repeat(network.clause_ptr[cs] - ptr[:-1], sizes) + np.arange(ptr[-1])
        lits = network.clause_lits[idx].astype(np.int64)
        glob = np.abs(lits) - 1
        outside = unique(glob[part_of[glob] != p])
        local = np.concatenate([inner, outside])
        remap = np.full(network.n_atoms, -1, dtype=np.int64)
        remap[local] = np.arange(len(local))
        new_lits = (np.sign(lits) * (remap[glob] + 1)).astype(np.int32)
        blocks = unique(block_of[inner][block_of[inner] >= 0])
        bsizes = np.diff(network.block_ptr)[blocks]
        bptr = np.concatenate([[0], np.cumsum(bsizes)]).astype(np.int64)
        bidx = np.repeat(network.block_ptr[blocks] - bptr[:-1], bsizes) + np.arange(bptr[-1])
        out.append(PartNetwork(
            part=p, atoms=inner, boundary=outside, clause_ptr=ptr, clause_lits=new_lits,
            weights=np.asarray(network.weights[cs], np.float64),
            hard=np.asarray(network.hard[cs], bool),
            multiplicity=np.asarray(network.multiplicity[cs], np.float64),
            block_ptr=bptr, block_atoms=remap[network.block_atoms[bidx]].astype(np.int32),
        ))
    return out


def condition(part: PartNetwork, boundary_values: np.ndarray) -> tuple[GroundNetwork, float, int]:
    """Return the part's clauses simplified under fixed boundary values.

    Returns
    -------
    network : GroundNetwork
        Over the part's atoms only (clauses with a literal left and not satisfied
        by the boundary), blocks kept.
    constant_cost : float
        Cost of the soft clauses the boundary alone decides (the same whatever the
        part's atoms are).
    constant_hard : int
        Hard clauses the boundary alone violates (none has a literal in the part).
    """
    n_in = part.n_inner
    lits = part.clause_lits.astype(np.int64)
    atom = np.abs(lits) - 1
    is_b = atom >= n_in
    bvals = np.asarray(boundary_values, dtype=bool)
    b_true = np.zeros(len(lits), dtype=bool)
    b_true[is_b] = bvals[atom[is_b] - n_in] == (lits[is_b] > 0)
    n_c = len(part.weights)
    sizes = np.diff(part.clause_ptr)
    clause_of = np.repeat(np.arange(n_c), sizes)
    sat_by_b = np.bincount(clause_of[b_true], minlength=n_c) > 0
    inner_left = np.bincount(clause_of[~is_b], minlength=n_c)
    keep = ~sat_by_b & (inner_left > 0)
    w, hard = part.weights, part.hard
    # Decided by the boundary: satisfied (a negative weight costs |w|) or empty (w > 0 costs w).
    decided_sat = sat_by_b & ~hard
    empty = ~sat_by_b & (inner_left == 0)
    constant = float(np.abs(w[decided_sat & (w < 0)]).sum() + w[empty & ~hard & (w > 0)].sum())
    constant_hard = int((empty & hard).sum())
    lit_keep = keep[clause_of] & ~is_b
    new_sizes = inner_left[keep]
    net = GroundNetwork(
        atom_predicate=np.zeros(n_in, np.int32),
        atom_args=np.zeros((n_in, 0), np.int32),
        is_query=np.ones(n_in, bool),
        clause_ptr=np.concatenate([[0], np.cumsum(new_sizes)]),
        clause_lits=lits[lit_keep],
        weights=w[keep],
        hard=hard[keep],
        clause_origin=np.zeros(int(keep.sum()), np.int32),
        block_ptr=part.block_ptr,
        block_atoms=part.block_atoms,
        multiplicity=part.multiplicity[keep],
    )
    return net, constant, constant_hard


def export_atoms(parts: list[PartNetwork], n_atoms: int) -> list[np.ndarray]:
    """Return, per part, the local ids of its atoms that another part's clauses read."""
    read = np.zeros(n_atoms, bool)
    for p in parts:
        read[p.boundary] = True
    return [np.flatnonzero(read[p.atoms]) for p in parts]


__all__ = ["PartNetwork", "build_parts", "condition", "export_atoms"]
