"""Marginal inference: :func:`marginals` over pluggable samplers, and :func:`sample_worlds`.

Samplers: ``mcsat`` (:mod:`~mlnlite.inference.marginal.mcsat`, the default),
``gibbs`` (:mod:`~mlnlite.inference.marginal.gibbs`) and ``exact``
(:mod:`~mlnlite.inference.marginal.exact`, small networks only). MC-SAT and
Gibbs share one chain loop (:mod:`~mlnlite.inference.marginal.chains`): by
default 4 chains sampled until every atom's R-hat is below 1.01, its ESS at
least 400 and its MCSE at most 0.005, or the time budget ends,
``stats["stop_reason"]`` saying which.

Soft evidence (``0.7 Smokes(Anna)`` in a ``.db``) reaches inference as a unit
clause of weight ``log(p / (1 - p))`` made by the grounder; the samplers treat
it like any other soft clause.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mlnlite.errors import MLNValueError, check_param
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget
from mlnlite.inference.marginal.exact import exact_marginals
from mlnlite.inference.marginal.gibbs import GibbsKernel, gibbs
from mlnlite.inference.marginal.mcsat import McsatKernel, mcsat
from mlnlite.inference.options import ChainOptions, EnumerateOptions, GibbsOptions, McsatOptions
from mlnlite.inference.results import Marginals

SAMPLERS = ("mcsat", "gibbs", "exact")
DEFAULT_SAMPLING_SECONDS = 60.0
_OPTIONS = {"mcsat": McsatOptions, "gibbs": GibbsOptions, "exact": EnumerateOptions}


def marginals(
    network: GroundNetwork,
    sampler: str = "mcsat",
    *,
    chains: ChainOptions | int | None = None,
    options: object | None = None,
    n_samples: int | None = None,
    burn_in: int | None = None,
    time_limit: float | None = None,
    budget: Budget | None = None,
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
) -> Marginals:
    """Return the marginal probability of every atom of ``network``.

    Parameters
    ----------
    network : GroundNetwork
        The network.
    sampler : {"mcsat", "gibbs", "exact"}, default "mcsat"
        The algorithm.
    chains : ChainOptions or int, optional
        How the chains run (an int: that many chains, other settings default).
        Default: 4 chains until every R-hat < 1.01, ESS >= 400, MCSE <= 0.005.
    options : McsatOptions, GibbsOptions or EnumerateOptions, optional
        The sampler's own settings.
    n_samples, burn_in : int, optional
        Shortcuts for ``ChainOptions.samples`` (a fixed number, in total over the
        chains) and ``ChainOptions.burn_in``.
    time_limit : float, optional
        Seconds (ignored when ``budget`` is given); default none for a fixed
        number of samples, ``DEFAULT_SAMPLING_SECONDS`` (60) when sampling until
        convergence.
    budget : Budget, optional
        Shared deadline and stop request.
    seed : int, default 0
        Random seed; equal seeds give equal results.
    progress : callable, optional
        Called with the number of samples recorded after each batch.

    Returns
    -------
    Marginals
        Probabilities per atom and diagnostics (``stop_reason``, ``converged``,
        ``r_hat_max`` (None when no atom has a finite R-hat), ``ess_min``,
        ``mcse_max``, ``precise``, ``frozen_atoms``).

    Raises
    ------
    UnsatisfiableError
        No state satisfies the hard clauses and blocks.
    MLNError
        ``exact`` on a component that is too large.
    """
    check_param("sampler", "marginals", sampler, sampler in SAMPLERS, f"one of {SAMPLERS}")
    check_param(
        "time_limit", "marginals", time_limit,
        time_limit is None or time_limit > 0, "None or a float in the range (0, inf)",
    )
    kind = _OPTIONS[sampler]
    if options is not None and not isinstance(options, kind):
        raise MLNValueError(
            f"The 'options' parameter of marginals must be a {kind.__name__} for sampler "
            f"{sampler!r}. Got {type(options).__name__} instead."
        )
    if sampler == "exact":
        opts = options or EnumerateOptions()
        return exact_marginals(network, opts.max_worlds)  # type: ignore[attr-defined]
    plan = _plan(chains, n_samples, burn_in)
    warm_up(sampler)
    if budget is None:
        # Sampling until convergence gets a default limit, so that a call always answers.
        limit = time_limit
        if limit is None and plan.samples is None:
            limit = DEFAULT_SAMPLING_SECONDS
        budget = Budget(limit)
    if sampler == "gibbs":
        return gibbs(network, plan, options, budget, seed, progress)  # type: ignore[arg-type]
    return mcsat(network, plan, options, budget, seed, progress)  # type: ignore[arg-type]


_WARM: set[str] = set()


def warm_up(sampler: str) -> None:
    """Compile (or load from numba's disk cache) ``sampler``'s kernels, once per process.

    On a fresh install compiling MC-SAT's kernels takes tens of seconds; doing it
    on a three-atom network before the time budget starts keeps that out of the
    sampling time (with a caller's budget already running, it counts there).
    """
    if sampler not in ("mcsat", "gibbs") or sampler in _WARM:
        return
    _WARM.add(sampler)
    tiny = GroundNetwork.from_clauses(
        4, [([-1, -2], 1.0), ([-1, -3], 1.0), ([-2, -3], 1.0), ([1, 4], 0.0), ([2], 0.5)],
        hard=[False, False, False, True, False],
    )
    budget = Budget(None)
    plan = ChainOptions(chains=2, samples=4, burn_in=1, min_samples=1, check_every=1)
    if sampler == "gibbs":
        gibbs(tiny, plan, None, budget, 0)
    else:
        mcsat(tiny, plan, None, budget, 0)


def _plan(chains: ChainOptions | int | None, n_samples: int | None,
          burn_in: int | None) -> ChainOptions:
    from dataclasses import replace

    if isinstance(chains, ChainOptions):
        plan = chains
    else:
        check_param("chains", "marginals", chains, chains is None or (
            isinstance(chains, int) and chains >= 1), "None, an int >= 1 or a ChainOptions")
        plan = ChainOptions() if chains is None else ChainOptions(chains=chains)
    if n_samples is not None:
        check_param("n_samples", "marginals", n_samples, n_samples >= 1,
                    "an int in the range [1, inf)")
        plan = replace(plan, samples=n_samples)
    if burn_in is not None:
        check_param("burn_in", "marginals", burn_in, burn_in >= 0,
                    "an int in the range [0, inf)")
        plan = replace(plan, burn_in=burn_in)
    return plan


# Kernel inputs depend only on the clauses, which re-weighting keeps (same arrays),
# so weight learning's repeated calls reuse them.
_NET_CACHE: list[tuple[np.ndarray, tuple]] = []


def _cached_kernel_net(network: GroundNetwork) -> tuple:
    from mlnlite.inference.arrays import kernel_net

    for lits, kn in _NET_CACHE:
        if lits is network.clause_lits:
            return kn
    kn = kernel_net(network)
    _NET_CACHE.append((network.clause_lits, kn))
    del _NET_CACHE[:-8]
    return kn


def sample_worlds(
    network: GroundNetwork,
    n: int,
    start: np.ndarray,
    *,
    sampler: str = "mcsat",
    seed: int = 0,
    burn_in: int = 10,
    options: McsatOptions | GibbsOptions | None = None,
    deadline: float | None = None,
) -> np.ndarray:
    """Return ``n`` worlds of one chain (MC-SAT steps or Gibbs sweeps apart), after ``burn_in``.

    The chain starts at ``start``, which must satisfy every hard clause and block
    (weight learning passes the training world, as Alchemy does). The step is
    the one :func:`marginals` uses. With ``deadline`` (a ``time.perf_counter()``
    value) the kernels stop at it, inside a step's passes too, and the worlds
    drawn by then are returned: fewer than ``n`` rows, none if the burn-in was
    not finished.

    Returns
    -------
    numpy.ndarray of bool, shape (n, n_atoms), or fewer rows after ``deadline``
    """
    from mlnlite.inference.kernels.engine import seed as seed_kernels

    check_param("sampler", "sample_worlds", sampler, sampler in ("mcsat", "gibbs"),
                "'mcsat' or 'gibbs'")
    seed_kernels(int(seed) % (2**32))
    kn = _cached_kernel_net(network)
    kernel: McsatKernel | GibbsKernel
    if sampler == "mcsat":
        kernel = McsatKernel(network, options, kn)  # type: ignore[arg-type]
    else:
        kernel = GibbsKernel(network, options, kn)  # type: ignore[arg-type]
    if deadline is not None:
        budget = Budget(None)
        budget.deadline = float(deadline)
        kernel.budget = budget
    chain = kernel.chain(np.asarray(start, dtype=bool).copy())
    out = np.empty((n, network.n_atoms), dtype=bool)
    if burn_in > 0 and kernel.advance(chain, burn_in, None) < burn_in:
        return out[:0]  # the deadline came first: no world of the chain's distribution yet
    for i in range(n):
        if kernel.advance(chain, 1, None) < 1:
            return out[:i]
        out[i] = chain[0][0]
    return out


__all__ = ["SAMPLERS", "marginals", "sample_worlds", "warm_up"]
