"""Weighted pseudo-log-likelihood of training networks, and its L-BFGS-B optimisation.

The pseudo-log-likelihood (Besag 1975; Richardson and Domingos 2006, sec. 6.1)
is the sum over ground atoms of ``log P(X_l = x_l | MB(X_l))``. Each conditional
depends on the weights only through the change of the clause counts when the
atom is flipped, so the whole objective is a function of one sparse matrix
``D`` (moves x first-order clauses) computed once from the training world:

    log P(x_l | MB) = -log(1 + sum_m exp(-D[m] @ w))

where ``m`` runs over the moves of term ``l``: for a free atom, its flip; for a
``!`` block (Alchemy semantics: exactly one atom of the block is true), moving the
truth from the observed atom to each other atom of the block, so the conditional
is over *which* atom of the block is true. Moves that would break a hard clause
have probability zero and are dropped. Objective and gradient then cost one sparse
product each way.

By default each predicate's terms are weighted by ``1 / (number of its terms)``
in each database, as Alchemy does (``-gNoEqualPredWt`` turns it off), so that
predicates with many groundings do not drown the others.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning.counts import check_labels, move_deltas
from mlnlite.learning.pll_moves import MoveMatrix

__all__ = ["PseudoLikelihood", "build_moves"]


def build_moves(net: GroundNetwork, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the moves of every pseudo-likelihood term of ``net`` at world ``x``.

    Returns
    -------
    move_ptr, move_atoms : ndarray
        CSR lists of the atoms each move flips.
    move_term : ndarray of int64
        The term (conditional) each move belongs to; terms are numbered free atoms
        first (in atom order), then blocks (in block order).
    """
    block_of = net.atom_block()
    free = np.flatnonzero(block_of < 0)
    n_free = len(free)
    # Free atoms: one move per atom, flipping it alone.
    ptr_parts = [np.arange(n_free + 1, dtype=np.int64) * 1]
    atoms_parts = [free.astype(np.int64)]
    term_parts = [np.arange(n_free, dtype=np.int64)]
    if net.n_blocks:
        sizes = np.diff(net.block_ptr)
        ba = net.block_atoms.astype(np.int64)
        member_block = np.repeat(np.arange(net.n_blocks, dtype=np.int64), sizes)
        true_atom = np.full(net.n_blocks, -1, dtype=np.int64)
        is_true = x[ba]
        true_atom[member_block[is_true]] = ba[is_true]
        others = ~is_true
        # Block moves: {observed true atom, one other atom}.
        m_block = member_block[others]
        pairs = np.stack([true_atom[m_block], ba[others]], axis=1).reshape(-1)
        start = ptr_parts[0][-1]
        ptr_parts.append(start + 2 * np.arange(1, len(m_block) + 1, dtype=np.int64))
        atoms_parts.append(pairs)
        term_parts.append(n_free + m_block)
    return (
        np.concatenate(ptr_parts),
        np.concatenate(atoms_parts),
        np.concatenate(term_parts),
    )


@dataclass(frozen=True, eq=False)
class PseudoLikelihood:
    """The weighted pseudo-log-likelihood of one or several training networks.

    Build with :meth:`from_networks`; evaluate with :meth:`value_and_grad`.

    Attributes
    ----------
    D : scipy.sparse.csr_matrix, shape (n_moves, n_origins)
        Count decrease of every possible move (hard-breaking moves removed).
    move_term : ndarray of int64, shape (n_moves,)
        Term of each move, sorted ascending.
    term_weight : ndarray of float64, shape (n_terms,)
        Weight of each term (``1 / terms of its predicate`` or 1).
    n_origins : int
        Number of first-order clauses (length of the weight vector).
    constant : float
        The value of the terms left out of ``D`` because no weight moves them
        (a single move changing no count: ``-a log 2`` each).
    """

    D: sp.csr_matrix
    move_term: np.ndarray
    term_weight: np.ndarray
    n_origins: int
    constant: float = 0.0

    def __post_init__(self) -> None:
        # The term structure is fixed: compute it once, not at every evaluation.
        terms, starts = np.unique(self.move_term, return_index=True)
        sizes = np.diff(np.append(starts, len(self.move_term)))
        object.__setattr__(self, "_terms", terms)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_sizes", sizes)
        object.__setattr__(self, "_a_m", np.repeat(self.term_weight[terms], sizes))
        object.__setattr__(self, "_DT", self.D.T.tocsr())

    @classmethod
    def from_networks(
        cls,
        networks: Sequence[GroundNetwork],
        n_origins: int,
        *,
        equal_predicate_weight: bool = True,
        network_weights: Sequence[float] | None = None,
    ) -> PseudoLikelihood:
        """Precompute the move matrix of every training network.

        Parameters
        ----------
        networks : sequence of GroundNetwork
            Networks grounded with ``training=True`` (``truth`` set on every atom).
        n_origins : int
            Number of first-order clauses.
        equal_predicate_weight : bool, default True
            Weight each predicate's terms by ``1 / (number of its terms)`` per network.
        network_weights : sequence of float, optional
            Multiply every term of network ``i`` by ``network_weights[i]`` (e.g. how
            many times an identical training world was observed).
        """
        Ds: list[sp.csr_matrix] = []
        terms: list[np.ndarray] = []
        tweights: list[np.ndarray] = []
        offset = 0
        for i, net in enumerate(networks):
            x = check_labels(net, what=f"training database {i + 1}")
            ptr, atoms, term = build_moves(net, x)
            D, breaks = move_deltas(net, x, ptr, atoms, n_origins)
            n_terms = int(term.max()) + 1 if len(term) else 0
            # A term's predicate: that of its first flipped atom (for a block, the true atom).
            first_atom = np.zeros(n_terms, dtype=np.int64)
            first_atom[term[::-1]] = atoms[ptr[:-1]][::-1]
            pred = net.atom_predicate[first_atom]
            if equal_predicate_weight and n_terms:
                per_pred = np.bincount(pred)
                w = 1.0 / per_pred[pred]
            else:
                w = np.ones(n_terms)
            if network_weights is not None:
                w = w * float(network_weights[i])
            keep = ~breaks
            Ds.append(D[keep])
            terms.append(term[keep] + offset)
            tweights.append(w)
            offset += n_terms
        D_all = sp.vstack(Ds, format="csr") if Ds else sp.csr_matrix((0, n_origins))
        move_term = np.concatenate(terms) if terms else np.zeros(0, dtype=np.int64)
        order = np.argsort(move_term, kind="stable")
        return cls(
            D=D_all[order].tocsr(),
            move_term=move_term[order],
            term_weight=np.concatenate(tweights) if tweights else np.zeros(0),
            n_origins=n_origins,
        )

    @classmethod
    def from_moves(
        cls,
        moves: Sequence[MoveMatrix],
        n_origins: int,
        *,
        equal_predicate_weight: bool = True,
    ) -> PseudoLikelihood:
        """Build the objective from move matrices (:mod:`mlnlite.learning.pll_moves`).

        Every query atom is a term with one move (its flip); the terms of a
        predicate are weighted by one over their number per database, as in
        :meth:`from_networks`.
        """
        Ds, terms, tweights = [], [], []
        offset = 0
        constant = 0.0
        for mm in moves:
            n_terms = mm.D.shape[0]
            pred = mm.move_predicate
            if equal_predicate_weight and n_terms:
                per_pred = np.bincount(pred)
                w = 1.0 / per_pred[pred]
            else:
                w = np.ones(n_terms)
            # An atom whose flip changes no count has the constant conditional 1/2: its
            # term is counted once here, not carried through every evaluation (with all
            # predicates as query predicates most atoms are such).
            moved = mm.D.getnnz(axis=1) > 0
            keep = ~mm.breaks_hard & moved
            constant -= float(w[~mm.breaks_hard & ~moved].sum()) * np.log(2.0)
            Ds.append(mm.D[keep])
            terms.append(np.flatnonzero(keep).astype(np.int64) + offset)
            tweights.append(w)
            offset += n_terms
        D_all = sp.vstack(Ds, format="csr") if Ds else sp.csr_matrix((0, n_origins))
        return cls(
            D=D_all,
            move_term=np.concatenate(terms) if terms else np.zeros(0, dtype=np.int64),
            term_weight=np.concatenate(tweights) if tweights else np.zeros(0),
            n_origins=n_origins,
            constant=constant,
        )

    @property
    def n_terms(self) -> int:
        """Number of conditionals (free atoms plus blocks)."""
        return int(len(self.term_weight))

    def value_and_grad(self, w: np.ndarray) -> tuple[float, np.ndarray]:
        """Return the weighted pseudo-log-likelihood at ``w`` and its gradient.

        Parameters
        ----------
        w : ndarray of float64, shape (n_origins,)
            One weight per first-order clause.

        Returns
        -------
        value : float
            ``sum_l a_l log P(x_l | MB(x_l))`` (to be maximised).
        grad : ndarray of float64, shape (n_origins,)
        """
        w = np.asarray(w, dtype=np.float64)
        if len(self.move_term) == 0:
            return self.constant, np.zeros(self.n_origins)
        z = -self._moves_times(w)  # log-odds of each moved world against the observed one
        terms, starts, sizes = self._terms, self._starts, self._sizes  # type: ignore[attr-defined]
        # The observed world contributes exp(0); stabilise with max(0, max z).
        if len(terms) == len(z):
            # One move per term (free atoms only): no segment reductions needed.
            mx = np.maximum(z, 0.0)
            lse = mx + np.log(np.exp(-mx) + np.exp(z - mx))
            lse_m = lse
        else:
            mx = np.maximum(np.maximum.reduceat(z, starts), 0.0)
            s = np.add.reduceat(np.exp(z - np.repeat(mx, sizes)), starts)
            lse = mx + np.log(np.exp(-mx) + s)
            lse_m = np.repeat(lse, sizes)
        value = self.constant - float(self.term_weight[terms] @ lse)
        p = np.exp(z - lse_m)  # conditional probability of each moved world
        grad = self._clauses_times(self._a_m * p)  # type: ignore[attr-defined]
        return value, grad

    def _moves_times(self, w: np.ndarray) -> np.ndarray:
        """Return ``D @ w`` (one entry per move)."""
        return self.D @ w

    def _clauses_times(self, x: np.ndarray) -> np.ndarray:
        """Return ``D.T @ x`` (one entry per clause)."""
        return np.asarray(self._DT @ x).ravel()  # type: ignore[attr-defined]

    def value(self, w: np.ndarray) -> float:
        """Return the weighted pseudo-log-likelihood at ``w``."""
        return self.value_and_grad(w)[0]
