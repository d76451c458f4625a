"""Lifted inference: exact answers on symmetric models without grounding them.

* :mod:`~mlnlite.inference.lifted.liftable`: is the model FO^2 with unary evidence; its lifted form.
* :mod:`~mlnlite.inference.lifted.cells`: the cell decomposition (weighted model counting).
* :mod:`~mlnlite.inference.lifted.marginals`: exact marginals and ``log Z``.
* :mod:`~mlnlite.inference.lifted.map`: exact MAP in the (max, +) semiring.
* :mod:`~mlnlite.inference.lifted.bp`: colour passing and lifted (counting) BP, approximate.
* :mod:`~mlnlite.inference.lifted.dispatch`: the front door's ``lifted=`` option.
"""

from mlnlite._lazy import lazy_exports

# Imported on first use (PEP 562): the front door's liftability check (``liftable``)
# runs on every `infer`, and must not import SciPy, which the decomposition needs.
_EXPORTS = {
    "colour_refinement": "mlnlite.inference.lifted.bp",
    "lifted_bp": "mlnlite.inference.lifted.bp",
    "LiftedTheory": "mlnlite.inference.lifted.liftable",
    "NotLiftableError": "mlnlite.inference.lifted.liftable",
    "lift": "mlnlite.inference.lifted.liftable",
    "LiftedMap": "mlnlite.inference.lifted.map",
    "lifted_map": "mlnlite.inference.lifted.map",
    "LiftedMarginals": "mlnlite.inference.lifted.marginals",
    "lifted_marginals": "mlnlite.inference.lifted.marginals",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = sorted(_EXPORTS)
