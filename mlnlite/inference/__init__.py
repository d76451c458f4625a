"""Inference: MAP states and marginals, from a model and evidence or from a ground network.

Front doors: :func:`infer_map` and :func:`infer_marginals` (model + evidence:
grounding policy, solver, time budget, Ctrl-C), and below them
:func:`map_state` (solvers ``auto``, ``mip``, ``rc2``, ``walksat``, ``cpi``,
``enumerate``), :func:`marginals` (samplers ``mcsat``, ``gibbs``, ``exact``)
and :func:`sample_worlds` over a :class:`~mlnlite.grounding.network.GroundNetwork`.
Each solver and sampler takes one immutable options object
(:mod:`mlnlite.inference.options`). This package uses the grounding layer,
never the parser.
"""

from mlnlite._lazy import lazy_exports

# Imported on first use (PEP 562): the solvers and samplers import numba, and the
# command line's small networks are answered without them.
_EXPORTS = {
    "Component": "mlnlite.grounding.components",
    "components": "mlnlite.grounding.components",
    "Budget": "mlnlite.inference.budget",
    "MapAnswer": "mlnlite.inference.front",
    "MarginalAnswer": "mlnlite.inference.front",
    "infer_map": "mlnlite.inference.front",
    "infer_marginals": "mlnlite.inference.front",
    "SOLVERS": "mlnlite.inference.map",
    "map_state": "mlnlite.inference.map",
    "ClauseRows": "mlnlite.inference.map.cpi",
    "ClauseSource": "mlnlite.inference.map.cpi",
    "NetworkClauseSource": "mlnlite.inference.map.cpi",
    "SAMPLERS": "mlnlite.inference.marginal",
    "marginals": "mlnlite.inference.marginal",
    "sample_worlds": "mlnlite.inference.marginal",
    "ChainOptions": "mlnlite.inference.options",
    "CpiOptions": "mlnlite.inference.options",
    "EnumerateOptions": "mlnlite.inference.options",
    "ExactOptions": "mlnlite.inference.options",
    "GibbsOptions": "mlnlite.inference.options",
    "McsatOptions": "mlnlite.inference.options",
    "WalksatOptions": "mlnlite.inference.options",
    "MapResult": "mlnlite.inference.results",
    "Marginals": "mlnlite.inference.results",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = [
    "SAMPLERS",
    "SOLVERS",
    "Budget",
    "ChainOptions",
    "ClauseRows",
    "ClauseSource",
    "Component",
    "CpiOptions",
    "EnumerateOptions",
    "ExactOptions",
    "GibbsOptions",
    "MapAnswer",
    "MapResult",
    "MarginalAnswer",
    "Marginals",
    "McsatOptions",
    "NetworkClauseSource",
    "WalksatOptions",
    "components",
    "infer_map",
    "infer_marginals",
    "map_state",
    "marginals",
    "sample_worlds",
]
