"""Exact clause-count moments of small networks, by enumerating every possible world.

The learners' oracle, and the expected counts of discriminative learning on
networks small enough to enumerate. The worlds respect ``!`` blocks (exactly one
true atom per block) and hard clauses (worlds violating one are dropped), so
``E[n]``, ``Cov[n]``, ``log Z`` and the MAP state are exact under the model

    P(x) = exp(w . n(x)) / Z,

where ``n(x)`` are the counts of true soft groundings of every first-order
clause (learnable or fixed) and ``w`` their weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from mlnlite.errors import MLNGroundingError, UnsatisfiableError
from mlnlite.grounding.components import component_labels
from mlnlite.grounding.components import components as split_components
from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning.counts import satisfied_many, true_counts

__all__ = [
    "DEFAULT_MAX_WORLDS",
    "Enumeration",
    "components",
    "enumerate_worlds",
    "log2_worlds",
    "n_worlds",
]

DEFAULT_MAX_WORLDS = 1 << 16


def n_worlds(net: GroundNetwork) -> float:
    """Return the number of candidate worlds (2 per free atom, a block's size per block)."""
    return float(np.exp2(min(log2_worlds(net).max(initial=0.0), 1e4)))


def log2_worlds(net: GroundNetwork) -> np.ndarray:
    """Return ``log2`` of the number of candidate worlds of each connected component."""
    n_comp, label = component_labels(net)
    per_atom = np.ones(net.n_atoms)  # a free atom doubles the worlds
    if net.n_blocks:
        sizes = np.diff(net.block_ptr).astype(np.float64)
        per_atom[net.block_atoms] = 0.0
        first = net.block_atoms[net.block_ptr[:-1]]
        per_atom[first] = np.log2(sizes)
    return np.bincount(label, weights=per_atom, minlength=n_comp)


def components(net: GroundNetwork) -> list[GroundNetwork]:
    """Split ``net`` into independent sub-networks (atoms linked by a clause or a block).

    Clause counts add up over components and their distributions are independent,
    so moments and ``log Z`` are sums over components. Sub-networks keep clause
    origins, multiplicities, hard flags and labels; atoms are renumbered in order.
    """
    if net.n_atoms == 0:
        return []
    if component_labels(net)[0] == 1:
        return [net]
    return [c.network for c in split_components(net)]


def enumerate_worlds(net: GroundNetwork, max_worlds: int = DEFAULT_MAX_WORLDS) -> np.ndarray:
    """Return every world of ``net`` that respects its blocks and hard clauses.

    Parameters
    ----------
    net : GroundNetwork
        A small network.
    max_worlds : int, default 65536
        Refuse networks with more candidate worlds than this.

    Returns
    -------
    ndarray of bool, shape (n_worlds, n_atoms)

    Raises
    ------
    MLNGroundingError
        When the network has more candidate worlds than ``max_worlds``.
    UnsatisfiableError
        When no world satisfies the hard clauses and blocks.
    """
    block_of = net.atom_block()
    free = np.flatnonzero(block_of < 0)
    sizes = np.diff(net.block_ptr)
    radices = np.concatenate([np.full(len(free), 2), sizes]).astype(np.int64)
    n_worlds = float(np.prod(radices.astype(np.float64))) if len(radices) else 1.0
    if n_worlds > max_worlds:
        raise MLNGroundingError(
            f"exact enumeration needs {n_worlds:.3g} worlds ({len(free)} free atoms, "
            f"{net.n_blocks} blocks); the limit is {max_worlds} (use MC-SAT instead)"
        )
    total = int(n_worlds)
    # Mixed-radix digits of 0..total-1: one digit per free atom, one per block.
    idx = np.arange(total, dtype=np.int64)
    digits = np.empty((total, len(radices)), dtype=np.int64)
    for j, r in enumerate(radices):
        digits[:, j] = idx % r
        idx //= r
    states = np.zeros((total, net.n_atoms), dtype=bool)
    states[:, free] = digits[:, : len(free)].astype(bool)
    for b in range(net.n_blocks):
        atoms = net.block(b)
        states[np.arange(total), atoms[digits[:, len(free) + b]]] = True
    if net.n_hard:
        sat = satisfied_many(net, states)
        states = states[np.all(sat[:, net.hard], axis=1)]
    if len(states) == 0:
        raise UnsatisfiableError("no world satisfies the hard clauses and blocks of the network")
    return states


@dataclass(frozen=True, eq=False)
class Enumeration:
    """The worlds of one network with their clause counts, for exact moments.

    Attributes
    ----------
    states : ndarray of bool, shape (n_worlds, n_atoms)
    counts : ndarray of float64, shape (n_worlds, n_origins)
    """

    states: np.ndarray
    counts: np.ndarray

    @classmethod
    def of(
        cls, net: GroundNetwork, n_origins: int, max_worlds: int = DEFAULT_MAX_WORLDS
    ) -> Enumeration:
        """Enumerate ``net`` and count every world's true groundings per origin."""
        states = enumerate_worlds(net, max_worlds)
        return cls(states=states, counts=true_counts(net, states, n_origins))

    def log_probs(self, w: np.ndarray) -> np.ndarray:
        """Return ``log P(x)`` of every world under origin weights ``w``."""
        lw = self.counts @ np.asarray(w, dtype=np.float64)
        return lw - logsumexp(lw)

    def moments(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Return ``E[n]``, ``Cov[n]`` and ``log Z`` under origin weights ``w``."""
        lw = self.counts @ np.asarray(w, dtype=np.float64)
        log_z = float(logsumexp(lw))
        p = np.exp(lw - log_z)
        mean = p @ self.counts
        centred = self.counts - mean
        cov = (centred * p[:, None]).T @ centred
        return mean, cov, log_z

    def map_index(self, w: np.ndarray) -> int:
        """Return the index of a most probable world under ``w``."""
        return int(np.argmax(self.counts @ np.asarray(w, dtype=np.float64)))
