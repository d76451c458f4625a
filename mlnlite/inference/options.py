"""One small immutable options object per solver and sampler.

Each solver reads only its own object (``map_state(net, "walksat",
options=WalksatOptions(max_flips=10_000))``); what every solver shares (the time
budget, the seed, ``break_hard``) stays a keyword of the front door. Values are
checked when the object is made, with the one message shape of
:func:`mlnlite.errors.check_param`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mlnlite.errors import check_param


def _int_at_least(owner: str, name: str, value: object, low: int) -> None:
    check_param(
        name, owner, value, isinstance(value, int) and value >= low,
        f"an int in the range [{low}, inf)",
    )


def _unit(owner: str, name: str, value: float) -> None:
    check_param(name, owner, value, 0.0 <= float(value) <= 1.0, "a float in the range [0, 1]")


@dataclass(frozen=True)
class WalksatOptions:
    """MaxWalkSAT: flips per try, restarts, noise, tabu, hard weight, steepest descent."""

    max_flips: int = 1_000_000
    tries: int = 1
    noise: float = 0.5
    tabu_length: int = 10
    hard_weight: float | None = None  # default: sum of soft |w| + 10 per grounding
    descent: bool = True

    def __post_init__(self) -> None:
        _int_at_least("WalksatOptions", "max_flips", self.max_flips, 1)
        _int_at_least("WalksatOptions", "tries", self.tries, 1)
        _int_at_least("WalksatOptions", "tabu_length", self.tabu_length, 0)
        _unit("WalksatOptions", "noise", self.noise)


@dataclass(frozen=True)
class ExactOptions:
    """The exact phase of the anytime MAP solver (``auto``, ``rc2``, ``mip``).

    ``rc2_share`` is the part of the remaining budget RC2 gets on a component
    before the MIP takes over (``auto`` only); ``rc2_max_seconds`` caps it.
    ``walksat`` is the first, fast phase (a good state, and the fallback of every
    component the exact phase does not finish; by default 20 flips per clause,
    at least 10,000 and at most 300,000); ``walksat_share`` its part of the
    budget.
    """

    walksat: WalksatOptions | None = None  # default: 20 flips per clause, 10,000 to 300,000
    walksat_share: float = 0.2
    rc2_share: float = 0.25
    rc2_max_seconds: float = 10.0
    mip_threads: int = 1

    def __post_init__(self) -> None:
        _unit("ExactOptions", "walksat_share", self.walksat_share)
        _unit("ExactOptions", "rc2_share", self.rc2_share)
        check_param(
            "rc2_max_seconds", "ExactOptions", self.rc2_max_seconds,
            self.rc2_max_seconds > 0, "a float in the range (0, inf)",
        )
        _int_at_least("ExactOptions", "mip_threads", self.mip_threads, 1)


@dataclass(frozen=True)
class CpiOptions:
    """Cutting-plane inference: round cap and the exact options of each round's solve."""

    max_rounds: int = 1000
    exact: ExactOptions = field(default_factory=ExactOptions)

    def __post_init__(self) -> None:
        _int_at_least("CpiOptions", "max_rounds", self.max_rounds, 1)


@dataclass(frozen=True)
class EnumerateOptions:
    """Exhaustive enumeration: the largest component it accepts, in worlds."""

    max_worlds: int = 2**20

    def __post_init__(self) -> None:
        _int_at_least("EnumerateOptions", "max_worlds", self.max_worlds, 1)


@dataclass(frozen=True)
class McsatOptions:
    """MC-SAT's SampleSAT step.

    ``moves`` per sample (default ``max(100, atoms the selection leaves free)``,
    per step); ``p_walk``: share of
    WalkSAT moves while a selected constraint is unsatisfied; ``noise`` inside
    them; ``temperature`` of the annealing moves; ``restart``: start each
    SampleSAT call from a uniformly random state (as Alchemy does), which keeps
    near-deterministic models from freezing; ``max_walk``: moves allowed to reach a
    solution from that random start (default ``20 * moves``) before the step keeps
    the previous state; ``gibbs_sweeps``: Gibbs sweeps (with pair moves) after
    each MC-SAT step (0: plain MC-SAT); ``cliques``: treat each soft at-most-one
    clique (pair clauses ``!a v !b`` of one weight) as one factor, sliced with
    one draw (:mod:`mlnlite.inference.kernels.samplesat`) instead of one coin
    per pair clause (False: the pair clauses as they are).
    """

    moves: int | None = None
    p_walk: float = 0.5
    noise: float = 0.5
    temperature: float = 0.5
    restart: bool = True
    max_walk: int | None = None
    gibbs_sweeps: int = 1
    cliques: bool = True

    def __post_init__(self) -> None:
        if self.moves is not None:
            _int_at_least("McsatOptions", "moves", self.moves, 1)
        if self.max_walk is not None:
            _int_at_least("McsatOptions", "max_walk", self.max_walk, 1)
        _int_at_least("McsatOptions", "gibbs_sweeps", self.gibbs_sweeps, 0)
        _unit("McsatOptions", "p_walk", self.p_walk)
        _unit("McsatOptions", "noise", self.noise)
        check_param(
            "temperature", "McsatOptions", self.temperature, self.temperature > 0,
            "a float in the range (0, inf)",
        )


@dataclass(frozen=True)
class GibbsOptions:
    """Gibbs sampling.

    ``hard_weight`` stands for a hard clause (default ``1000 + 2 sum |w|``);
    ``pair_moves`` resamples jointly each pair of free atoms sharing a soft
    two-literal clause of ``|w| >= pair_weight`` once per sweep; ``cliques``:
    treat each soft at-most-one clique as one factor, with a move per sweep
    that resamples which of its atoms is the true one (False: its pair clauses).
    """

    hard_weight: float | None = None
    pair_moves: bool = True
    pair_weight: float = 1.0
    cliques: bool = True

    def __post_init__(self) -> None:
        check_param(
            "pair_weight", "GibbsOptions", self.pair_weight, self.pair_weight >= 0,
            "a float in the range [0, inf)",
        )


@dataclass(frozen=True)
class ChainOptions:
    """How long the chains of a sampler run (shared by MC-SAT and Gibbs).

    ``samples``: recorded samples in total over the chains, or ``None`` (the
    default) to sample until every atom that varies has split R-hat across the
    chains below ``r_hat_target``, an effective sample size of at least
    ``ess_target`` and a Monte Carlo standard error of at most ``mcse_target``
    (checked every ``check_every`` samples per chain, after at least
    ``min_samples`` per chain; see :mod:`mlnlite.inference.marginal.chains`)
    or the time budget ends. ``max_samples`` caps the adaptive run. The
    defaults (R-hat 1.01, ESS 400, Vehtari et al. 2021; MCSE 0.005, so an
    error above 0.02 is a 4-sigma event) give marginals within 0.02 of the
    exact ones on small models for every seed tested
    (``tests/inference/test_marginal_precision.py``).
    """

    chains: int = 4
    samples: int | None = None
    burn_in: int = 100
    r_hat_target: float = 1.01
    min_samples: int = 100
    check_every: int = 100
    max_samples: int = 1_000_000
    ess_target: float = 400.0
    mcse_target: float = 0.005

    def __post_init__(self) -> None:
        _int_at_least("ChainOptions", "chains", self.chains, 1)
        if self.samples is not None:
            _int_at_least("ChainOptions", "samples", self.samples, 1)
        _int_at_least("ChainOptions", "burn_in", self.burn_in, 0)
        _int_at_least("ChainOptions", "min_samples", self.min_samples, 1)
        _int_at_least("ChainOptions", "check_every", self.check_every, 1)
        _int_at_least("ChainOptions", "max_samples", self.max_samples, 1)
        check_param(
            "r_hat_target", "ChainOptions", self.r_hat_target, self.r_hat_target > 1.0,
            "a float in the range (1, inf)",
        )
        check_param(
            "ess_target", "ChainOptions", self.ess_target, self.ess_target >= 0,
            "a float in the range [0, inf)",
        )
        check_param(
            "mcse_target", "ChainOptions", self.mcse_target, self.mcse_target > 0,
            "a float in the range (0, inf)",
        )


__all__ = [
    "ChainOptions",
    "CpiOptions",
    "EnumerateOptions",
    "ExactOptions",
    "GibbsOptions",
    "McsatOptions",
    "WalksatOptions",
]
