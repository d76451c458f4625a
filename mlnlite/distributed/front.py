"""The front door's Ray path: :class:`RayBackend`, passed as ``backend=``.

:func:`~mlnlite.inference.front.infer_map` and
:func:`~mlnlite.inference.front.infer_marginals` hand the full ground network
to the backend's :meth:`~RayBackend.map` / :meth:`~RayBackend.marginals` (the
inference layer does not import this one: layers point one way). A lazy
grounding is for cutting-plane MAP in one process. Progress lines (parts done
and the cost, or the R-hat) go to ``on_note``, the channel the command line
prints notes from; at most one a second.

Example::

    from mlnlite.distributed import RayBackend
    from mlnlite.inference import infer_map
    ans = infer_map(mln, db, ["Smokes"], backend=RayBackend(address="auto", workers=32))
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.budget import Budget
from mlnlite.inference.results import MapResult, Marginals

#: Gibbs sweeps of a part between boundary exchanges (the front door's default).
SWEEPS_PER_ROUND = 10


@dataclass(frozen=True)
class RayBackend:
    """Partitioned inference on Ray: a cluster's ``address`` (None: a local Ray), ``workers``.

    ``max_part_atoms``: most atoms per part (default: two parts per worker).
    """

    address: str | None = None
    workers: int | None = None
    max_part_atoms: int | None = None

    def __str__(self) -> str:
        where = self.address or "a local Ray"
        return f"--backend ray ({where})"

    def warm(self, kind: str) -> None:
        """Start Ray and the workers and load the kernels of ``kind`` ("map"/"marginal")."""
        from mlnlite.distributed.workers import warm_workers

        warm_workers(kind, self.workers, self.address)

    def map(self, network: GroundNetwork, budget: Budget, seed: int,
            on_note: Callable[[str], None] | None) -> MapResult:
        """Return partitioned MAP (see :func:`ray_map`)."""
        return ray_map(network, budget, seed, self, on_note)

    def marginals(self, network: GroundNetwork, budget: Budget, seed: int,
                  on_note: Callable[[str], None] | None, chains: object | None,
                  sampler: str) -> tuple[Marginals, list[str]]:
        """Return partitioned Gibbs marginals and notes (see :func:`ray_marginals`)."""
        return ray_marginals(network, budget, seed, self, on_note, chains, sampler)


def _throttled(say: Callable[[str], None], every: float = 1.0) -> Callable[[str], None]:
    """Return ``say`` passing at most one line per ``every`` seconds (plus the first)."""
    import time

    last = [-float("inf")]

    def out(line: str) -> None:
        now = time.perf_counter()
        if now - last[0] >= every:
            last[0] = now
            say(line)

    return out


def ray_map(network: GroundNetwork, budget: Budget, seed: int, ray: RayBackend,
            on_note: Callable[[str], None] | None, max_flips: int | None = None) -> MapResult:
    """Return partitioned MAP over ``network`` on Ray (see :mod:`mlnlite.distributed.map`)."""
    from mlnlite.distributed.map import partitioned_map

    say = _throttled(on_note or (lambda _: None))
    return partitioned_map(
        network, backend="ray", workers=ray.workers, address=ray.address,
        max_part_atoms=ray.max_part_atoms, seed=seed, budget=budget,
        progress=lambda rep: say(rep.line()),
        **({} if max_flips is None else {"max_flips": max_flips}),
    )


def ray_marginals(network: GroundNetwork, budget: Budget, seed: int, ray: RayBackend,
                  on_note: Callable[[str], None] | None, chains: object | None,
                  sampler: str) -> tuple[Marginals, list[str]]:
    """Return partitioned marginals over ``network`` on Ray, and notes.

    ``sampler`` ``"gibbs"`` (``-p``) runs Gibbs sweeps per part (Rao-Blackwellised,
    several times faster per sample), anything else MC-SAT steps, as one process
    samples by default.

    ``chains`` (:class:`~mlnlite.inference.options.ChainOptions`) gives the
    chains, the burn-in and a fixed number of samples per chain (rounded up to
    whole rounds of :data:`SWEEPS_PER_ROUND` sweeps); without one, sampling runs
    until every R-hat is at most 1.01 or the time limit.
    """
    from mlnlite.distributed.gibbs import partitioned_gibbs

    notes: list[str] = []
    part_sampler = "gibbs" if sampler == "gibbs" else "mcsat"
    if sampler not in ("gibbs", "auto", "mcsat"):
        notes.append(f"--backend ray samples by partitioned MC-SAT ({sampler} is not "
                     "partitioned)")
    n_chains = int(getattr(chains, "chains", 4) or 4)
    samples = getattr(chains, "samples", None)
    burn = int(getattr(chains, "burn_in", 100) or 0)
    rounds = {} if samples is None else {
        "min_rounds": -(-int(samples) // SWEEPS_PER_ROUND),
        "max_rounds": -(-int(samples) // SWEEPS_PER_ROUND), "r_hat_target": 0.0,
    }
    say = _throttled(on_note or (lambda _: None))
    marg = partitioned_gibbs(
        network, backend="ray", workers=ray.workers, address=ray.address,
        max_part_atoms=ray.max_part_atoms, chains=max(2, n_chains), sampler=part_sampler,
        sweeps_per_round=SWEEPS_PER_ROUND, burn_in_rounds=-(-burn // SWEEPS_PER_ROUND),
        seed=seed, budget=budget, progress=lambda rep: say(rep.line()), **rounds,
    )
    return marg, notes


__all__ = ["SWEEPS_PER_ROUND", "RayBackend", "ray_map", "ray_marginals"]
