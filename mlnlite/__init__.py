"""mlnlite: Markov logic networks in Python, and learners that take human instructions.

The public API, importable from the top (``import mlnlite as ml``)::

    mln = ml.read_mln("mlnlite/examples/smokers.mln")
    db = ml.read_db("mlnlite/examples/smokers.db", mln)
    answer = ml.infer_marginals(mln, db, "Cancer")

Reading and writing: :func:`read_mln`, :func:`parse_mln`, :func:`read_db`,
:func:`read_dbs`, :func:`parse_db`, :func:`parse_dbs`, :func:`write_mln`. The
model and evidence: :class:`MLN`, :class:`Database`. Grounding: :func:`ground`,
:func:`estimate`, :class:`GroundNetwork`. Inference from a model and evidence:
:func:`infer_map`, :func:`infer_marginals`; over a ground network:
:func:`map_state`, :func:`marginals`. Learning: :class:`GenerativeLearner`,
:class:`DiscriminativeLearner` (weights), :class:`StructureLearner` (clauses).
Errors: :class:`MLNError` and its subclasses in :mod:`mlnlite.errors`.

Each name is imported on first use (PEP 562), so ``import mlnlite`` loads
neither numba nor SciPy's optimisers.
"""

from mlnlite._lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "read_mln": "mlnlite.io.mln_reader",
    "parse_mln": "mlnlite.io.mln_reader",
    "read_db": "mlnlite.io.db_reader",
    "read_dbs": "mlnlite.io.db_reader",
    "parse_db": "mlnlite.io.db_reader",
    "parse_dbs": "mlnlite.io.db_reader",
    "write_mln": "mlnlite.io.mln_writer",
    "MLN": "mlnlite.logic.model",
    "Database": "mlnlite.logic.database",
    "ground": "mlnlite.grounding.grounder",
    "estimate": "mlnlite.grounding.grounder",
    "GroundNetwork": "mlnlite.grounding.network",
    "infer_map": "mlnlite.inference.front",
    "infer_marginals": "mlnlite.inference.front",
    "map_state": "mlnlite.inference.map",
    "marginals": "mlnlite.inference.marginal",
    "GenerativeLearner": "mlnlite.learning.learner",
    "DiscriminativeLearner": "mlnlite.learning.learner",
    "StructureLearner": "mlnlite.learning.structure.learner",
    "MLNError": "mlnlite.errors",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
