"""Marginal inference: one front door, :func:`marginals`, over pluggable samplers.

Samplers: ``mcsat`` (:mod:`~mlnlite.inference.marginal.mcsat`, the default),
``gibbs`` (:mod:`~mlnlite.inference.marginal.gibbs`) and ``exact``
(:mod:`~mlnlite.inference.marginal.exact`, small networks only).

Soft evidence (``0.7 Smokes(Anna)`` in a ``.db``) reaches inference as a unit
clause of weight ``log(p / (1 - p))`` made by the grounder; the samplers treat
it like any other soft clause.
"""

from __future__ import annotations

from collections.abc import Callable

from mlnlite.errors import check_param
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.marginal.exact import DEFAULT_MAX_WORLDS, exact_marginals
from mlnlite.inference.marginal.gibbs import gibbs
from mlnlite.inference.marginal.mcsat import mcsat
from mlnlite.inference.results import Marginals

SAMPLERS = ("mcsat", "gibbs", "exact")


def marginals(
    network: GroundNetwork,
    sampler: str = "mcsat",
    *,
    n_samples: int = 1000,
    burn_in: int = 100,
    seed: int = 0,
    time_limit: float | None = None,
    chains: int | None = None,
    max_worlds: int = DEFAULT_MAX_WORLDS,
    progress: Callable[[int], None] | None = None,
) -> Marginals:
    """Return the marginal probability of every atom of ``network``.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    sampler : {"mcsat", "gibbs", "exact"}, default "mcsat"
        The algorithm.
    n_samples : int, default 1000
        Recorded samples (sweeps for Gibbs), in total over chains.
    burn_in : int, default 100
        Discarded steps per chain.
    seed : int, default 0
        Random seed; equal seeds give equal results.
    time_limit : float, optional
        Seconds; samplers stop early and say so in ``stats["timed_out"]``.
    chains : int, optional
        Independent chains; default 1 for MC-SAT, 4 for Gibbs.
    max_worlds : int, default 2**20
        Per-component size limit of ``exact``.
    progress : callable, optional
        Called with the number of samples recorded after each chunk.

    Returns
    -------
    Marginals
        Probabilities per atom and diagnostics.

    Raises
    ------
    UnsatisfiableError
        No state satisfies the hard clauses and blocks.
    MLNError
        ``exact`` on a component that is too large.
    """
    check_param("sampler", "marginals", sampler, sampler in SAMPLERS, f"one of {SAMPLERS}")
    check_param("n_samples", "marginals", n_samples, n_samples >= 1, "an int in the range [1, inf)")
    check_param("burn_in", "marginals", burn_in, burn_in >= 0, "an int in the range [0, inf)")
    check_param(
        "chains", "marginals", chains, chains is None or chains >= 1, "None or an int >= 1"
    )
    check_param(
        "time_limit", "marginals", time_limit,
        time_limit is None or time_limit > 0, "None or a float in the range (0, inf)",
    )
    if sampler == "exact":
        return exact_marginals(network, max_worlds)
    if sampler == "gibbs":
        return gibbs(network, n_samples, burn_in, seed, time_limit, chains or 4, progress=progress)
    return mcsat(network, n_samples, burn_in, seed, time_limit, chains or 1, progress=progress)


__all__ = ["SAMPLERS", "marginals"]
