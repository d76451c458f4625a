"""Expected clause counts for discriminative learning: exactly, or from MC-SAT samples.

The gradient of the conditional log-likelihood ``log P(y | e)`` of the query atoms
``y`` given the evidence ``e`` is ``n(y, e) - E_w[n(Y, e)]`` and its Hessian is
``-Cov_w[n(Y, e)]`` (Singla and Domingos 2005; Lowd and Domingos 2007). An *oracle*
returns those moments, summed over the training networks, at given weights:

* :class:`ExactOracle` enumerates the worlds of small networks (networks of the same
  structure, e.g. many samples of one model, are enumerated once);
* :class:`SamplingOracle` draws MC-SAT samples (Poon and Domingos 2006) with the
  inference package and estimates the moments from the sampled worlds' counts,
  warm-starting each chain from its last state, as Alchemy does.

Both also give the counts of a MAP state, for the voted perceptron.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning.counts import check_labels, true_counts
from mlnlite.learning.exact import DEFAULT_MAX_WORLDS, Enumeration, components

__all__ = ["ExactOracle", "Moments", "SamplingOracle", "network_key"]


@dataclass(frozen=True)
class Moments:
    """Moments of the clause counts at some weights, summed over the training networks.

    Attributes
    ----------
    mean : ndarray, shape (n_origins,)
        ``E_w[n]``.
    cov : ndarray, shape (n_origins, n_origins)
        ``Cov_w[n]`` (the negative Hessian of the log-likelihood).
    log_likelihood : float
        Exact ``log P(y | e)`` when known; otherwise an estimate: the sum over query
        atoms of ``log`` of the (smoothed) marginal probability of the observed value.
    exact : bool
        Whether ``log_likelihood`` is exact.
    """

    mean: np.ndarray
    cov: np.ndarray
    log_likelihood: float
    exact: bool


def network_key(net: GroundNetwork) -> str:
    """Return a digest of a network's structure (clauses, origins, blocks, not its labels)."""
    h = hashlib.sha1()
    for a in (
        net.clause_ptr,
        net.clause_lits,
        net.hard,
        net.clause_origin,
        net.multiplicity,
        net.block_ptr,
        net.block_atoms,
    ):
        h.update(np.ascontiguousarray(a).tobytes())
        h.update(b"|")
    return h.hexdigest()


class ExactOracle:
    """Exact moments of the clause counts by enumeration (small components only).

    Parameters
    ----------
    networks : sequence of GroundNetwork
        Training networks (``truth`` on every atom).
    n_origins : int
        Number of first-order clauses.
    max_worlds : int, default 65536
        Refuse a network with more worlds than this.
    network_weights : sequence of float, optional
        How many times each training network counts (e.g. repeated observations).
    """

    exact = True

    def __init__(
        self,
        networks: Sequence[GroundNetwork],
        n_origins: int,
        max_worlds: int = DEFAULT_MAX_WORLDS,
        network_weights: Sequence[float] | None = None,
    ) -> None:
        self.n_origins = n_origins
        enums: dict[str, Enumeration] = {}
        self._groups: list[tuple[Enumeration, int]] = []
        observed = np.zeros(n_origins)
        multiplicity: dict[str, float] = {}
        for i, net in enumerate(networks):
            x = check_labels(net, what=f"training database {i + 1}")
            m = 1.0 if network_weights is None else float(network_weights[i])
            observed += m * true_counts(net, x, n_origins)
            # Independent components are enumerated separately, identical ones once.
            for comp in components(net):
                key = network_key(comp)
                if key not in enums:
                    enums[key] = Enumeration.of(comp, n_origins, max_worlds)
                multiplicity[key] = multiplicity.get(key, 0.0) + m
        self._groups = [(enums[k], m) for k, m in multiplicity.items()]
        self.observed = observed

    def moments(self, w: np.ndarray) -> Moments:
        """Return the exact moments and ``log P(y | e)`` at weights ``w``."""
        mean = np.zeros(self.n_origins)
        cov = np.zeros((self.n_origins, self.n_origins))
        log_z = 0.0
        for enum, m in self._groups:
            mu, c, lz = enum.moments(w)
            mean += m * mu
            cov += m * c
            log_z += m * lz
        return Moments(mean, cov, float(self.observed @ w - log_z), exact=True)

    def map_counts(self, w: np.ndarray) -> np.ndarray:
        """Return the summed counts of a most probable world of every network."""
        out = np.zeros(self.n_origins)
        for enum, m in self._groups:
            out += m * enum.counts[enum.map_index(w)]
        return out


class SamplingDeadlineError(Exception):
    """The time limit came before a sampled oracle drew the two worlds moments need."""


# A sampler draws ``n`` worlds of a weighted network, warm-started from ``start``.
StateSampler = Callable[[GroundNetwork, int, np.ndarray, int], np.ndarray]


class SamplingOracle:
    """Moments of the clause counts estimated from MC-SAT samples.

    Parameters
    ----------
    networks : sequence of GroundNetwork
        Training networks (``truth`` on every atom).
    n_origins : int
        Number of first-order clauses.
    n_samples : int, default 100
        Samples per network and per call (Alchemy's default is 5 MC-SAT steps; more
        samples give a less noisy gradient and a usable Hessian estimate).
    sampler : {'mcsat', 'gibbs'} or callable, default 'mcsat'
        MC-SAT or Gibbs sampling (blocks jointly) with the kernels of
        :mod:`mlnlite.inference`, or any
        ``sampler(weighted_network, n, start_state, seed) -> bool [n, n_atoms]``.
    seed : int, default 0
        Seed of the first call; each call uses the next one.
    max_steps : int, default 2,000,000
        Sampler steps per network and call (MC-SAT: samples x SampleSAT moves per
        sample; Gibbs: samples x atoms): the moves per sample, or the samples, are
        cut to fit, so an iteration's cost does not grow with the network.

    Attributes
    ----------
    deadline : float
        ``time.perf_counter()`` value after which a call stops sampling (keeping at
        least two samples); set by the optimisers from their time limit.
    """

    exact = False

    def __init__(
        self,
        networks: Sequence[GroundNetwork],
        n_origins: int,
        *,
        n_samples: int = 100,
        sampler: str | StateSampler = "mcsat",
        seed: int = 0,
        max_steps: int = 2_000_000,
    ) -> None:
        self.n_origins = n_origins
        self.max_steps = int(max_steps)
        self.deadline = np.inf
        self._sampler_name = sampler if isinstance(sampler, str) else ""
        self.networks = list(networks)
        self.labels = [
            check_labels(n, what=f"training database {i + 1}") for i, n in enumerate(networks)
        ]
        self.observed = sum(
            (true_counts(n, x, n_origins) for n, x in zip(self.networks, self.labels, strict=True)),
            np.zeros(n_origins),
        )
        self.n_samples = n_samples
        self.sampler = _SAMPLERS[sampler] if isinstance(sampler, str) else sampler
        self.seed = seed
        # Chains start at the training world (a state satisfying the hard clauses).
        self._starts = [x.copy() for x in self.labels]
        self.sample_seconds = 0.0

    def moments(self, w: np.ndarray) -> Moments:
        """Return moments estimated from fresh samples at weights ``w``."""
        mean = np.zeros(self.n_origins)
        cov = np.zeros((self.n_origins, self.n_origins))
        ll = 0.0
        t0 = time.perf_counter()
        for i, net in enumerate(self.networks):
            states = self._sample(i, net.with_origin_weights(w))
            if i + 1 < len(self.networks) and time.perf_counter() > self.deadline:
                # The next database would raise before sampling: counting this one's
                # worlds (a pass over every clause per world) would only add to the overrun.
                raise SamplingDeadlineError(
                    f"the time limit came before training database {i + 2} was sampled"
                )
            self._starts[i] = states[-1].copy()
            counts = true_counts(net, states, self.n_origins)
            mu = counts.mean(axis=0)
            centred = counts - mu
            mean += mu
            cov += centred.T @ centred / max(len(counts) - 1, 1)
            # Smoothed marginals, so an atom never sampled at its value costs log(1/(S+2)).
            p = (states.sum(axis=0) + 1.0) / (len(states) + 2.0)
            x = self.labels[i]
            ll += float(np.log(np.where(x, p, 1.0 - p)).sum())
        self.sample_seconds += time.perf_counter() - t0
        return Moments(mean, cov, ll, exact=False)

    def _plan(self, n_atoms: int) -> tuple[int, dict[str, int], int]:
        """Return a call's samples, the sampler's keyword arguments and the piece size."""
        n = self.n_samples
        kwargs: dict[str, int] = {}
        if self._sampler_name == "mcsat":
            moves = max(100, n_atoms)
            kwargs["moves"] = max(10, min(moves, self.max_steps // max(n, 1)))
        elif self._sampler_name == "gibbs":
            n = max(2, min(n, self.max_steps // max(n_atoms, 1)))
        piece = max(2, n // 10) if np.isfinite(self.deadline) else n
        return n, kwargs, piece

    def draws(self, i: int) -> int:
        """Return the seeds network ``i`` takes in a call the deadline does not cut short.

        A call samples the networks in order, each piece of samples with the next
        seed, so network ``i``'s first seed is ``seed + 1 + sum(draws(j), j < i)``;
        a distributed oracle uses this to give every network the seeds it gets here.
        """
        n, _, piece = self._plan(self.networks[i].n_atoms)
        return -(-n // piece)

    def _sample(self, i: int, net: GroundNetwork) -> np.ndarray:
        """Draw this call's samples of network ``i``: bounded steps, stopping at the deadline."""
        n, kwargs, piece = self._plan(net.n_atoms)
        pieces: list[np.ndarray] = []
        got = 0
        start = self._starts[i]
        timed = np.isfinite(self.deadline) and self._sampler_name in ("mcsat", "gibbs")
        while got < n:
            if time.perf_counter() > self.deadline and got < 2:
                # Fewer than two worlds give no moments: this call has no gradient, and
                # the optimiser keeps its last accepted weights (none yet: nothing learned).
                raise SamplingDeadlineError(
                    f"the time limit came before two samples of training database {i + 1}"
                )
            self.seed += 1
            take = min(piece, n - got)
            if kwargs and pieces:
                kwargs["burn_in"] = 0  # the chain continues where the last piece ended
            if timed:  # the kernels stop at the deadline, inside a step's passes too
                part = self.sampler(net, take, start, self.seed, deadline=self.deadline,
                                    **kwargs)
            else:
                part = self.sampler(net, take, start, self.seed, **kwargs)
            if len(part):
                pieces.append(part)
                got += len(part)
                start = part[-1]
            if time.perf_counter() > self.deadline:
                if got < 2:
                    continue  # raises above
                break
        return pieces[0] if len(pieces) == 1 else np.concatenate(pieces)

    def map_counts(self, w: np.ndarray) -> np.ndarray:
        """Return the summed counts of MAP states found by :func:`mlnlite.inference.map_state`."""
        from mlnlite.inference import map_state

        out = np.zeros(self.n_origins)
        for net in self.networks:
            res = map_state(net.with_origin_weights(w))
            out += true_counts(net, np.asarray(res.state, dtype=bool), self.n_origins)
        return out


def _mcsat(net: GroundNetwork, n: int, start: np.ndarray, seed: int, **kw: Any) -> np.ndarray:
    from mlnlite.learning._mcsat_adapter import mcsat_states

    return mcsat_states(net, n, start, seed, **kw)


def _gibbs(net: GroundNetwork, n: int, start: np.ndarray, seed: int, **kw: Any) -> np.ndarray:
    from mlnlite.learning._mcsat_adapter import gibbs_states

    return gibbs_states(net, n, start, seed, **kw)


_SAMPLERS: dict[str, StateSampler] = {"mcsat": _mcsat, "gibbs": _gibbs}
