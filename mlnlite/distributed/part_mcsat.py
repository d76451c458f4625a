"""A part's MC-SAT sampler, built once per part; each round only refreshes its boundary.

Partitioned MC-SAT samples a part's atoms from its clauses conditioned on the
current boundary values (:func:`~mlnlite.distributed.parts.condition`).
Conditioning and then building an MC-SAT kernel on the result for every chain
and round (the occurrence lists, and the Gibbs sweep's coupled pairs and their
links) cost a third of a round on UW-CSE theory, where a round of 10 steps
should be the sampling alone. So :class:`PartMcsat` builds the kernel once, on
the part's clauses with their boundary literals left out (each clause keeps its
literals over the part's own atoms; a clause with none is dropped, as the
boundary alone decides it). Under given boundary values the conditioned network
is that one with the clauses a true boundary literal satisfies removed, and
the boundary literals of the others false. :meth:`PartMcsat.refresh` gives the
satisfied clauses weight 0 and the others their own: the engine skips a
zero-weight clause in every pass (cost, moves, selection, unit forcing, pair
moves) without drawing a random number, so the kernel takes the same steps, draws
and samples for a seed as a kernel built on the conditioned network
(``tests/distributed/test_part_mcsat.py`` checks it bit for bit).

Why not keep the boundary atoms in the kernel, clamped: SampleSAT's WalkSAT
moves and uniform restarts would pick them too (moves to undo, a different and
slower walk), and a clause that a false boundary literal leaves with one literal
would not be forced as the unit it is in the conditioned network.

Per chain and round the refresh costs a pass over the part's boundary literals
and its clauses (numpy), against the kernel's 8 passes over the clauses and its
SampleSAT moves per step. The kernels are kept beside the parts on the worker
(:func:`part_mcsat`), not in the part's slot: a checkpoint fetches the slots,
and the kernel is a pure function of the part (a replacement worker builds it
again, the same).
"""

from __future__ import annotations

import weakref
from dataclasses import replace

import numpy as np

from mlnlite.distributed.parts import PartNetwork
from mlnlite.grounding.network import GroundNetwork


class PartMcsat:
    """One part's MC-SAT kernel over its own atoms; boundary values set by :meth:`refresh`.

    Attributes
    ----------
    kernel : McsatKernel
        The kernel over the part's atoms (local ids ``0 .. n_inner - 1``) and its
        clauses that have a literal over them, boundary literals left out.
    """

    def __init__(self, part: PartNetwork, cliques: bool = True) -> None:
        """Build the kernel of ``part`` (its clauses, boundary literals left out).

        ``cliques``: the soft at-most-one cliques among the clauses over the part's
        own atoms alone become clique factors, as one process samples
        (:func:`~mlnlite.inference.cliques.factor_cliques`); clauses with a
        boundary literal never join one (whether they bind changes with the
        boundary).
        """
        from mlnlite.inference.cliques import Cliques, factor_cliques
        from mlnlite.inference.marginal.mcsat import McsatKernel
        from mlnlite.inference.options import GibbsOptions, McsatOptions

        n_in = part.n_inner
        lits = part.clause_lits.astype(np.int64)
        atom = np.abs(lits) - 1
        is_b = atom >= n_in
        n_c = len(part.weights)
        clause_of = np.repeat(np.arange(n_c), np.diff(part.clause_ptr))
        inner_left = np.bincount(clause_of[~is_b], minlength=n_c)
        rows = inner_left > 0
        found = Cliques(np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0),
                        np.zeros(0, np.int64))
        if cliques:
            with_boundary = np.bincount(clause_of[is_b], minlength=n_c) > 0
            every = _rows_network(part, rows, lits, is_b, clause_of, inner_left)
            # Marked hard, the clauses with a boundary literal join no clique.
            _, found = factor_cliques(replace(every, hard=every.hard | with_boundary[rows]))
            covered = np.flatnonzero(rows)[found.covered]
            rows = rows.copy()
            rows[covered] = False
        row_of = np.cumsum(rows) - 1  # a kept clause's row in the kernel
        on_row = is_b & rows[clause_of]
        # The boundary literals of the kept clauses: row, boundary atom, sign.
        self._b_row = row_of[clause_of[on_row]]
        self._b_atom = atom[on_row] - n_in
        self._b_pos = lits[on_row] > 0
        self.n_rows = int(rows.sum())
        net = _rows_network(part, rows, lits, is_b, clause_of, inner_left)
        self.weights = net.weights
        self.hard = net.hard
        sizes = inner_left[rows]
        self.kernel = McsatKernel(net, McsatOptions(cliques=False), factored=(net, found))
        self._p_select = self.kernel.model[2]
        self._clique_w = self.kernel.model[3]
        gibbs = self.kernel.gibbs
        if gibbs is not None:
            # The Gibbs sweep's coupled pairs: free atoms sharing a soft two-literal clause
            # (as :func:`~mlnlite.inference.marginal.gibbs.coupled_pairs` finds them). Built
            # here with every clause present; a round keeps the pairs one of whose clauses
            # the boundary leaves in, and their links (a link to a clause of weight 0 adds
            # nothing to a pair's cost).
            pw = GibbsOptions().pair_weight
            cand = np.flatnonzero(~self.hard & (sizes == 2) & (np.abs(self.weights) >= pw))
            starts = net.clause_ptr[cand]
            a = np.abs(net.clause_lits[starts]) - 1
            b = np.abs(net.clause_lits[starts + 1]) - 1
            free = net.atom_block() < 0
            keep = free[a] & free[b]
            cand, a, b = cand[keep], a[keep], b[keep]
            keys = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
            if len(keys):
                pairs, inverse = np.unique(keys, axis=0, return_inverse=True)
            else:
                pairs, inverse = np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
            if not np.array_equal(pairs, gibbs.pairs):
                raise RuntimeError("the part's coupled pairs differ from its Gibbs kernel's")
            self._pair_rows = cand
            self._pair_of_row = np.asarray(inverse, np.int64).ravel()
            self._all_pairs = gibbs.pairs
            self._all_links = gibbs.links

    def refresh(self, boundary_values: np.ndarray) -> None:
        """Condition the kernel on ``boundary_values`` (one chain's, bool per boundary atom).

        The clauses a true boundary literal satisfies get weight 0, the others
        their own (selection, SampleSAT and the Gibbs sweep alike); the Gibbs
        sweep's hard weight and coupled pairs are those of the conditioned network.
        """
        bvals = np.asarray(boundary_values, dtype=bool)
        satisfied = np.zeros(self.n_rows, dtype=bool)
        satisfied[self._b_row[bvals[self._b_atom] == self._b_pos]] = True
        active = ~satisfied
        soft = active & ~self.hard
        hard = self.hard & active
        k = self.kernel
        k.model = (np.where(soft, self.weights, 0.0), hard, self._p_select, self._clique_w)
        gibbs = k.gibbs
        if gibbs is None:
            return
        # As GibbsKernel weighs the conditioned network's hard clauses.
        hw = 1000.0 if not hard.any() else 1000.0 + 2.0 * float(np.abs(self.weights[soft]).sum())
        gibbs.w = np.where(active, np.where(self.hard, hw, self.weights), 0.0)
        present = np.zeros(len(self._all_pairs), dtype=bool)
        present[self._pair_of_row[active[self._pair_rows]]] = True
        if present.all():
            gibbs.pairs, gibbs.links = self._all_pairs, self._all_links
            return
        ptr, clause, sign_a, sign_b = self._all_links
        lengths = np.diff(ptr)[present]
        new_ptr = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        idx = np.repeat(ptr[:-1][present] - new_ptr[:-1], lengths) + np.arange(new_ptr[-1])
        gibbs.pairs = np.ascontiguousarray(self._all_pairs[present])
        gibbs.links = (new_ptr, np.ascontiguousarray(clause[idx]),
                       np.ascontiguousarray(sign_a[idx]), np.ascontiguousarray(sign_b[idx]))

    def advance(self, state: np.ndarray, boundary_values: np.ndarray, steps: int,
                counts: np.ndarray | None) -> np.ndarray:
        """Return ``state`` after ``steps`` MC-SAT steps given the boundary (adds to ``counts``)."""
        self.refresh(boundary_values)
        chain = self.kernel.chain(state)
        self.kernel.advance(chain, steps, counts)
        return chain[0][0]


def _rows_network(part: PartNetwork, rows: np.ndarray, lits: np.ndarray, is_b: np.ndarray,
                  clause_of: np.ndarray, inner_left: np.ndarray) -> GroundNetwork:
    """Return the part's clauses ``rows`` over its own atoms, their boundary literals left out."""
    n_in = part.n_inner
    return GroundNetwork(
        atom_predicate=np.zeros(n_in, np.int32), atom_args=np.zeros((n_in, 0), np.int32),
        is_query=np.ones(n_in, bool),
        clause_ptr=np.concatenate([[0], np.cumsum(inner_left[rows])]).astype(np.int64),
        clause_lits=lits[~is_b & rows[clause_of]],
        weights=np.asarray(part.weights[rows], np.float64),
        hard=np.asarray(part.hard[rows], bool),
        clause_origin=np.zeros(int(rows.sum()), np.int32),
        block_ptr=part.block_ptr, block_atoms=part.block_atoms,
        multiplicity=np.asarray(part.multiplicity[rows], np.float64),
    )


_SAMPLERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def part_mcsat(part: PartNetwork, cliques: bool = True) -> PartMcsat:
    """Return the part's :class:`PartMcsat`, built on its first use and kept with the part."""
    kept = _SAMPLERS.setdefault(part, {})
    sampler = kept.get(cliques)
    if sampler is None:
        sampler = kept[cliques] = PartMcsat(part, cliques)
    return sampler


__all__ = ["PartMcsat", "part_mcsat"]
