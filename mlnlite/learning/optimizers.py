"""Discriminative weight optimisers: scaled conjugate gradient, diagonal Newton, voted perceptron.

All minimise ``f(w) = -log P(y | e; w) - log prior(w)`` over the learnable weights,
with the moments of the clause counts from an oracle (:mod:`mlnlite.learning.oracles`):

* :func:`scaled_conjugate_gradient` -- preconditioned scaled conjugate gradient
  (Lowd and Domingos 2007, sec. 3; Moller 1993), Alchemy's default. Each step moves
  along a conjugate direction by ``alpha = -d.g / (d.H.d + lambda d.d)``, with the
  Hessian-vector product ``H d = Cov[n] d`` from the same samples as the gradient,
  and a Levenberg-Marquardt trust parameter ``lambda``: halved when the step's
  improvement is more than 3/4 of the quadratic model's prediction, quadrupled
  below 1/4, and the step rejected when there is no improvement. Without the
  exact objective, the improvement is bounded by convexity with the new gradient,
  ``f(w') - f(w) <= g(w') . (w' - w)``, as in the paper. The preconditioner is the
  inverse diagonal of the Hessian.
* :func:`scaled_conjugate_gradient` with ``conjugate=False`` -- diagonal Newton
  (Lowd and Domingos 2007, sec. 3): the direction is ``-diag(H)^-1 g``, same step rule.
* :func:`voted_perceptron` -- Collins (2002) as used for MLNs by Singla and Domingos
  (2005): gradient steps with MAP counts in place of expected counts, per-weight
  learning rates scaled by the true counts (Alchemy's default), averaged weights.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from mlnlite.learning.oracles import Moments, SamplingDeadlineError

__all__ = [
    "GaussianPrior",
    "OptimizeResult",
    "scaled_conjugate_gradient",
    "voted_perceptron",
]


class CountOracle(Protocol):
    """What the optimisers need: observed counts, moments, MAP counts."""

    observed: np.ndarray
    exact: bool

    def moments(self, w: np.ndarray) -> Moments:
        """Return the moments of the counts at ``w``."""
        ...

    def map_counts(self, w: np.ndarray) -> np.ndarray:
        """Return the counts of a MAP state at ``w``."""
        ...


@dataclass(frozen=True)
class GaussianPrior:
    """Independent Gaussian priors on the weights (precision 0 means no prior).

    Attributes
    ----------
    mean : ndarray, shape (n_origins,)
    precision : ndarray, shape (n_origins,)
        ``1 / stddev**2`` per weight.
    """

    mean: np.ndarray
    precision: np.ndarray

    @classmethod
    def of(cls, n: int, mean: float | np.ndarray, stddev: float | None) -> GaussianPrior:
        """Return the prior ``N(mean, stddev^2)`` on ``n`` weights (``None``: no prior)."""
        m = np.broadcast_to(np.asarray(mean, dtype=np.float64), (n,)).copy()
        tau = np.zeros(n) if stddev is None else np.full(n, 1.0 / float(stddev) ** 2)
        return cls(m, tau)

    def log_density(self, w: np.ndarray) -> float:
        """Return the log-density up to a constant."""
        return float(-0.5 * (self.precision * (w - self.mean) ** 2).sum())

    def grad(self, w: np.ndarray) -> np.ndarray:
        """Return the gradient of :meth:`log_density`."""
        return -self.precision * (w - self.mean)


@dataclass
class OptimizeResult:
    """What an optimiser returns.

    Attributes
    ----------
    w : ndarray
        Final weights (all origins; non-learnable ones untouched).
    n_iter : int
        Iterations run.
    curve : list of float
        Objective (log-likelihood plus log-prior, to be maximised) after each
        iteration; an estimate when the oracle is not exact (see :class:`Moments`).
    converged : bool
        Whether the stopping criterion was met (not an iteration or time limit).
    message : str
        Why it stopped.
    """

    w: np.ndarray
    n_iter: int
    curve: list[float] = field(default_factory=list)
    converged: bool = False
    message: str = ""
    interrupted: bool = False


Progress = Callable[[int, float], None]


def _deadline(time_limit: float | None) -> float:
    return np.inf if time_limit is None else time.perf_counter() + float(time_limit)


def _share_deadline(oracle: object, deadline: float) -> None:
    """Tell a sampling oracle the deadline, so one call cannot overrun the time limit."""
    if hasattr(oracle, "deadline"):
        oracle.deadline = deadline  # type: ignore[attr-defined]


def scaled_conjugate_gradient(
    oracle: CountOracle,
    w0: np.ndarray,
    learnable: np.ndarray,
    prior: GaussianPrior,
    *,
    max_iter: int = 100,
    time_limit: float | None = None,
    lambda0: float = 100.0,
    max_lambda: float = np.inf,
    precondition: bool = True,
    conjugate: bool = True,
    tol: float = 1e-4,
    progress: Progress | None = None,
) -> OptimizeResult:
    """Maximise the conditional log-likelihood plus log-prior by (preconditioned) SCG.

    Parameters
    ----------
    oracle : CountOracle
        Gives observed counts and the moments of the counts at any weights.
    w0 : ndarray, shape (n_origins,)
        Starting weights (also the values of the non-learnable weights).
    learnable : ndarray of bool, shape (n_origins,)
        Which weights are optimised.
    prior : GaussianPrior
        Gaussian prior on the weights.
    max_iter : int, default 100
        Iterations (Alchemy's ``-dNumIter``); a rejected step counts as one.
    time_limit : float, optional
        Seconds; checked after each iteration.
    lambda0, max_lambda : float
        Initial and largest trust parameter (Alchemy's ``-cgLambda``, ``-cgMaxLambda``;
        no largest by default, as Alchemy).
    precondition : bool, default True
        Scale by the inverse diagonal Hessian (off: Alchemy's ``-cgNoPrecond``).
    conjugate : bool, default True
        Conjugate directions (SCG); ``False`` gives diagonal Newton.
    tol : float, default 1e-4
        Converged when every learnable gradient entry is below ``tol`` standard
        deviations of its count (``|g_k| / sqrt(H_kk)``).
    progress : callable, optional
        Called as ``progress(iteration, objective)``.

    Returns
    -------
    OptimizeResult
    """
    L = np.flatnonzero(np.asarray(learnable, dtype=bool))
    w = np.asarray(w0, dtype=np.float64).copy()
    out = OptimizeResult(w=w, n_iter=0)
    if len(L) == 0:
        out.converged, out.message = True, "nothing to learn"
        return out
    deadline = _deadline(time_limit)

    def local(mom: Moments, at: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        g = -(oracle.observed - mom.mean) - prior.grad(at)
        H = mom.cov[np.ix_(L, L)] + np.diag(prior.precision[L])
        return g[L], H, mom.log_likelihood + prior.log_density(at)

    def precond(H: np.ndarray) -> np.ndarray:
        dg = np.diag(H).copy()
        # A count that never varies (zero variance, no prior) gets unit scaling.
        dg[dg <= 1e-12] = 1.0
        return 1.0 / dg if precondition else np.ones(len(dg))

    _share_deadline(oracle, deadline)
    try:
        g, H, obj = local(oracle.moments(w), w)
        Minv = precond(H)
        d = -Minv * g
        lam = float(lambda0)
        for it in range(1, max_iter + 1):
            out.n_iter = it
            scale = np.sqrt(np.maximum(np.diag(H), 1e-12))
            if np.max(np.abs(g) / scale) < tol:
                out.converged, out.message = True, f"gradient below {tol:g} standard deviations"
                out.n_iter = it - 1
                break
            if time.perf_counter() > deadline:  # no new step once the time is up
                out.message = f"time limit of {time_limit:g} s reached"
                out.n_iter = it - 1
                break
            Hd = H @ d
            dHd, dd, dg_ = float(d @ Hd), float(d @ d), float(d @ g)
            if dd == 0.0:  # a zero gradient: nothing left to move
                out.converged, out.message = True, "the gradient is zero"
                out.n_iter = it - 1
                break
            alpha = -dg_ / (dHd + lam * dd)
            predicted = alpha * dg_ + 0.5 * alpha**2 * dHd
            w_new = w.copy()
            w_new[L] += alpha * d
            mom_new = oracle.moments(w_new)
            g_new, H_new, obj_new = local(mom_new, w_new)
            # The improvement: exact when the oracle is, else its convexity bound.
            actual = -(obj_new - obj) if mom_new.exact else float(g_new @ (alpha * d))
            if not actual < 0:
                if mom_new.exact and -predicted <= 1e-13 * max(1.0, abs(obj)):
                    # Any further gain is below the objective's rounding error.
                    out.converged, out.message = True, "objective converged to machine precision"
                    out.curve.append(obj)
                    break
                lam = min(lam * 4.0, max_lambda)
                out.curve.append(obj)
                if progress:
                    progress(it, obj)
                if lam >= max_lambda:
                    out.message = "trust parameter reached its maximum"
                    break
                if time.perf_counter() > deadline:
                    out.message = f"time limit of {time_limit:g} s reached"
                    break
                continue
            rho = actual / predicted if predicted < 0 else 0.0
            if rho > 0.75:
                lam /= 2.0
            elif rho < 0.25:
                lam = min(lam * 4.0, max_lambda)
            Minv_new = precond(H_new)
            beta = 0.0
            if conjugate:
                # Preconditioned Polak-Ribiere, restarted when it is negative.
                beta = max(0.0, float((g_new - g) @ (Minv_new * g_new)) / float(g @ (Minv * g)))
            d = -Minv_new * g_new + beta * d
            if d @ g_new >= 0:
                d = -Minv_new * g_new
            w, g, H, Minv, obj = w_new, g_new, H_new, Minv_new, obj_new
            out.curve.append(obj)
            if progress:
                progress(it, obj)
            if time.perf_counter() > deadline:
                out.message = f"time limit of {time_limit:g} s reached"
                break
        else:
            out.message = f"iteration limit of {max_iter} reached"
    except SamplingDeadlineError:
        # The time ran out before this iteration's samples: no gradient to step on, so
        # the last accepted weights stand (before the first gradient: none, n_iter 0).
        out.message = f"time limit of {time_limit:g} s reached"
        out.n_iter = max(out.n_iter - 1, 0)
    except KeyboardInterrupt:
        # Ctrl-C: stop and keep the last accepted (best) weights; the caller writes them.
        out.message = "interrupted (Ctrl-C)"
        out.interrupted = True
    out.w = w
    return out


def voted_perceptron(
    oracle: CountOracle,
    w0: np.ndarray,
    learnable: np.ndarray,
    prior: GaussianPrior,
    *,
    max_iter: int = 100,
    time_limit: float | None = None,
    learning_rate: float = 0.1,
    per_weight_rates: bool = True,
    progress: Progress | None = None,
) -> OptimizeResult:
    """Learn weights by the voted perceptron with MAP states (returns averaged weights).

    Parameters
    ----------
    oracle, w0, learnable, prior, max_iter, time_limit, progress
        As for :func:`scaled_conjugate_gradient`.
    learning_rate : float, default 0.1
        Step size.
    per_weight_rates : bool, default True
        Divide each weight's step by its observed true count (at least 1), so rules
        with many groundings do not take huge steps (off: Alchemy's ``-dNoPW``).

    Returns
    -------
    OptimizeResult
        ``curve`` is the exact objective when the oracle is exact, otherwise the
        negative L1 distance between observed and MAP counts; ``converged`` is set
        when the MAP counts equal the observed ones.
    """
    L = np.flatnonzero(np.asarray(learnable, dtype=bool))
    w = np.asarray(w0, dtype=np.float64).copy()
    out = OptimizeResult(w=w, n_iter=0)
    if len(L) == 0:
        out.converged, out.message = True, "nothing to learn"
        return out
    deadline = _deadline(time_limit)
    rate = np.full(len(w), float(learning_rate))
    if per_weight_rates:
        rate /= np.maximum(np.abs(oracle.observed), 1.0)
    total = np.zeros_like(w)
    exact = bool(oracle.exact)
    out.message = f"iteration limit of {max_iter} reached"
    done = 0
    try:
        for it in range(1, max_iter + 1):
            if time.perf_counter() > deadline:  # no new step once the time is up
                out.message = f"time limit of {time_limit:g} s reached"
                break
            gap = oracle.observed - oracle.map_counts(w)
            step = rate * (gap + prior.grad(w))
            w[L] += step[L]
            total += w
            done = out.n_iter = it
            if exact:
                obj = oracle.moments(total / it).log_likelihood + prior.log_density(total / it)
            else:
                obj = -float(np.abs(gap[L]).sum())
            out.curve.append(obj)
            if progress:
                progress(it, obj)
            if np.all(np.abs(gap[L]) < 1e-9):
                out.converged, out.message = True, "MAP counts equal the observed counts"
                break
            if time.perf_counter() > deadline:
                out.message = f"time limit of {time_limit:g} s reached"
                break
    except KeyboardInterrupt:
        out.message = "interrupted (Ctrl-C)"
        out.interrupted = True
    out.w = total / done if done else np.asarray(w0, dtype=np.float64).copy()
    return out
