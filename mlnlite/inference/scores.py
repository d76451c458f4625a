"""A state's cost, broken hard groundings and blocks, from one compiled pass over the clauses.

The same quantities as :meth:`GroundNetwork.cost`, :meth:`~GroundNetwork.hard_violations`
and :meth:`~GroundNetwork.blocks_respected` (the same numpy sums over the same
masks, so the same floats), but the satisfied-clause mask comes from one
compiled pass (:func:`mlnlite.inference.kernels.evaluate.clause_satisfied`)
and a :class:`Scorer` remembers the last state it scored: the MAP drivers
check the same best state several times, and on millions of clauses each
numpy check took seconds under load, past any time limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mlnlite.grounding.network import GroundNetwork


@dataclass(frozen=True)
class Score:
    """What a state costs on a network (the network's cost convention)."""

    cost: float  # weight of what the soft clauses lose
    hard_rows: int  # hard rows broken
    hard_groundings: float  # hard groundings broken (merged rows count multiply)
    blocks_respected: bool

    @property
    def key(self) -> tuple[float, float]:
        """Ranking of states: fewest broken hard groundings, then lowest cost."""
        return self.hard_groundings, self.cost

    @property
    def zero(self) -> bool:
        """No soft weight lost, no hard grounding broken, every block respected."""
        return self.cost <= 0.0 and self.hard_groundings == 0 and self.blocks_respected


def satisfied(network: GroundNetwork, state: np.ndarray) -> np.ndarray:
    """Return per clause whether ``state`` satisfies it (as :meth:`GroundNetwork.satisfied`)."""
    from mlnlite.inference.kernels.evaluate import clause_satisfied

    return clause_satisfied(
        np.ascontiguousarray(network.clause_ptr, dtype=np.int64),
        np.ascontiguousarray(network.clause_lits, dtype=np.int32),
        np.ascontiguousarray(state, dtype=np.bool_),
    )


def score(network: GroundNetwork, state: np.ndarray, between: object | None = None,
          chunk: int = 1 << 22) -> Score:
    """Return the :class:`Score` of ``state`` on ``network``.

    With ``between`` (a network on disk: its store's release) the clauses are
    scored in pieces of ``chunk`` with ``between()`` after each, so the pass
    never holds the network's pages and per-clause masks at once (at 10^8
    clauses one pass touched 3 GB above the walk's state). One piece gives the
    one-pass floats; more pieces sum the cost piece by piece (the last bits
    may differ from one numpy sum).
    """
    state = np.asarray(state, dtype=bool)
    if between is not None and network.n_clauses > chunk:
        return _score_in_pieces(network, state, between, chunk)
    sat = satisfied(network, state)
    w = network.weights
    lost = np.where(w > 0, ~sat, sat) & ~network.hard
    broken = network.hard & ~sat
    return Score(
        float(np.abs(w[lost]).sum()),
        int(np.count_nonzero(broken)),
        float(network.multiplicity[broken].sum()),
        network.blocks_respected(state),
    )


def _score_in_pieces(network: GroundNetwork, state: np.ndarray, between: object,
                     chunk: int) -> Score:
    from mlnlite.inference.kernels.evaluate import clause_satisfied

    cost = 0.0
    rows = 0
    groundings = 0.0
    truth = np.ascontiguousarray(state, dtype=np.bool_)
    for lo in range(0, network.n_clauses, chunk):
        hi = min(lo + chunk, network.n_clauses)
        p = np.asarray(network.clause_ptr[lo:hi + 1], dtype=np.int64)
        sat = clause_satisfied(p - p[0], np.ascontiguousarray(
            network.clause_lits[p[0]:p[-1]], dtype=np.int32), truth)
        w = np.asarray(network.weights[lo:hi])
        hard = np.asarray(network.hard[lo:hi])
        lost = np.where(w > 0, ~sat, sat) & ~hard
        broken = hard & ~sat
        cost += float(np.abs(w[lost]).sum())
        rows += int(np.count_nonzero(broken))
        groundings += float(np.asarray(network.multiplicity[lo:hi])[broken].sum())
        between()  # type: ignore[operator]
    return Score(cost, rows, groundings, network.blocks_respected(state))


class Scorer:
    """:func:`score` over one network, remembering the last state scored."""

    def __init__(self, network: GroundNetwork) -> None:
        self.network = network
        self._last: tuple[np.ndarray, Score] | None = None

    def __call__(self, state: np.ndarray) -> Score:
        """Return the :class:`Score` of ``state`` (no pass when it equals the last one)."""
        state = np.asarray(state, dtype=bool)
        if self._last is not None and np.array_equal(self._last[0], state):
            return self._last[1]
        out = score(self.network, state)
        self._last = (state.copy(), out)
        return out


__all__ = ["Score", "Scorer", "satisfied", "score"]
