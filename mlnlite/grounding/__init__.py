"""Ground networks and the grounder that builds them from a model and evidence."""

from mlnlite.grounding.evidence import EvidenceCache, QuerySpec, parse_query
from mlnlite.grounding.grounder import ClauseEstimate, estimate, ground, ground_many
from mlnlite.grounding.network import FixedAtoms, GroundNetwork

__all__ = [
    "ClauseEstimate",
    "EvidenceCache",
    "FixedAtoms",
    "GroundNetwork",
    "QuerySpec",
    "estimate",
    "ground",
    "ground_many",
    "parse_query",
]
