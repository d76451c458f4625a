"""Typed results of inference: :class:`MapResult` and :class:`Marginals`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class MapResult:
    """A most probable state and how far from optimal it may be.

    Attributes
    ----------
    state : numpy.ndarray
        Boolean value per atom of the network.
    cost : float
        ``network.cost(state)``: the weight of violated positive soft clauses plus
        ``|w|`` of satisfied negative ones (the plain sum; hard clauses excluded).
    lower_bound : float
        A proved lower bound on the optimal cost (0 when nothing better is known).
    gap : float
        ``cost - lower_bound`` (>= 0); 0 when ``optimal``.
    optimal : bool
        Whether ``cost`` is proved to be the optimum (all hard clauses satisfied).
    stats : dict
        Solver, seconds, ``hard_violations``, ``timed_out``, components and
        solver-specific counters.
    """

    state: np.ndarray
    cost: float
    lower_bound: float
    gap: float
    optimal: bool
    stats: dict[str, object] = field(default_factory=dict)

    def to_frame(self, network: object) -> object:
        """Return the query atoms' values (0/1) as a pandas DataFrame.

        Columns ``atom``, ``predicate``, ``a1 ..``, ``value``; ``network`` is the
        one the state belongs to.
        """
        return _frame(network, self.state.astype(float))

    @property
    def relative_gap(self) -> float:
        """``gap / max(cost, 1e-12)``; 0 for an optimal state."""
        return 0.0 if self.gap <= 0 else self.gap / max(self.cost, 1e-12)


@dataclass(frozen=True, eq=False)
class Marginals:
    """Marginal probability of each atom being true.

    Attributes
    ----------
    probabilities : numpy.ndarray
        ``P(atom = true)`` per atom of the network (float64).
    stats : dict
        Sampler, samples, seconds, and diagnostics: ``r_hat_max`` (Gelman-Rubin
        potential scale reduction, over atoms; present with two or more chains),
        ``log_z`` for exact enumeration.
    r_hat : numpy.ndarray or None
        Per-atom split R-hat where it was computed (``nan`` for atoms whose
        samples never varied).
    """

    probabilities: np.ndarray
    stats: dict[str, object] = field(default_factory=dict)
    r_hat: np.ndarray | None = None

    def to_frame(self, network: object) -> object:
        """Return the query atoms' probabilities as a pandas DataFrame.

        Columns ``atom``, ``predicate``, ``a1 ..``, ``value``; ``network`` is the
        one sampled.
        """
        return _frame(network, self.probabilities)


def _frame(network: object, values: np.ndarray) -> object:
    """Return one row per query atom (fixed ones included) as a DataFrame."""
    import pandas as pd

    from mlnlite.grounding.network import query_values
    from mlnlite.logic.tables import atom_columns

    rows = query_values(network, values)  # type: ignore[arg-type]
    preds, columns = atom_columns([r[0] for r in rows])
    data: dict[str, object] = {"atom": [r[0] for r in rows], "predicate": preds}
    for j, column in enumerate(columns):
        data[f"a{j + 1}"] = column
    data["value"] = np.array([r[1] for r in rows], dtype=np.float64)
    return pd.DataFrame(data)
