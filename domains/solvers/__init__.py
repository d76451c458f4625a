"""Exact optima of the three domains: the ceilings every learning curve is drawn against.

* :func:`transporter_value_iteration` -- the Transporter SMDP solved exactly
  (its option model is known; it is acyclic in position, so value iteration
  reaches the fixed point in one backward sweep).
* :func:`sorter_optimum` -- the deterministic Sorter task solved by exhaustive
  dynamic programming over its finite state graph.
* :func:`game_value_iteration` -- value iteration in the reduced (option) MDP of
  thesis 3.6 for a known delayer and retriever.
"""

from domains.solvers.game import GameSolution, game_value_iteration
from domains.solvers.sorter import SorterPolicy, SorterSolution, sorter_optimum
from domains.solvers.transporter import (
    TransporterSolution,
    single_option_values,
    transporter_option_values,
    transporter_policy_value,
    transporter_slope_blind_policy,
    transporter_value_iteration,
)

__all__ = [
    "GameSolution",
    "SorterPolicy",
    "SorterSolution",
    "TransporterSolution",
    "game_value_iteration",
    "single_option_values",
    "sorter_optimum",
    "transporter_option_values",
    "transporter_policy_value",
    "transporter_slope_blind_policy",
    "transporter_value_iteration",
]
