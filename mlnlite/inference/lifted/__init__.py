"""Lifted inference: exact answers on symmetric models without grounding them.

* :mod:`~mlnlite.inference.lifted.liftable`: is the model FO^2 with unary evidence; its lifted form.
* :mod:`~mlnlite.inference.lifted.cells`: the cell decomposition (weighted model counting).
* :mod:`~mlnlite.inference.lifted.marginals`: exact marginals and ``log Z``.
* :mod:`~mlnlite.inference.lifted.map`: exact MAP in the (max, +) semiring.
* :mod:`~mlnlite.inference.lifted.bp`: colour passing and lifted (counting) BP, approximate.
* :mod:`~mlnlite.inference.lifted.dispatch`: the front door's ``lifted=`` option.
"""

from mlnlite.inference.lifted.bp import colour_refinement, lifted_bp
from mlnlite.inference.lifted.liftable import LiftedTheory, NotLiftableError, lift
from mlnlite.inference.lifted.map import LiftedMap, lifted_map
from mlnlite.inference.lifted.marginals import LiftedMarginals, lifted_marginals

__all__ = [
    "LiftedMap", "LiftedMarginals", "LiftedTheory", "NotLiftableError", "colour_refinement",
    "lift", "lifted_bp", "lifted_map", "lifted_marginals",
]
