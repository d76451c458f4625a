"""Inference on a :class:`~mlnlite.grounding.network.GroundNetwork`: MAP states and marginals.

Front doors: :func:`map_state` (solvers ``rc2``, ``walksat``, ``cpi``,
``enumerate``) and :func:`marginals` (samplers ``mcsat``, ``gibbs``, ``exact``).
This package imports only :mod:`mlnlite.grounding.network` from the rest of
mlnlite (never the parser).
"""

from mlnlite.grounding.components import Component, components
from mlnlite.inference.map import SOLVERS, map_state
from mlnlite.inference.map.cpi import ClauseRows, ClauseSource, NetworkClauseSource
from mlnlite.inference.marginal import SAMPLERS, marginals
from mlnlite.inference.results import MapResult, Marginals

__all__ = [
    "SAMPLERS",
    "SOLVERS",
    "ClauseRows",
    "ClauseSource",
    "Component",
    "MapResult",
    "Marginals",
    "NetworkClauseSource",
    "components",
    "map_state",
    "marginals",
]
