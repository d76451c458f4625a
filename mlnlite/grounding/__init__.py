"""Ground networks and the grounder that builds them from a model and evidence."""

from mlnlite.grounding.network import FixedAtoms, GroundNetwork

__all__ = ["FixedAtoms", "GroundNetwork"]
