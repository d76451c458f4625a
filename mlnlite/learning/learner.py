"""The weight learners, in the fit/predict style.

``GenerativeLearner`` maximises the weighted pseudo-log-likelihood
(:mod:`mlnlite.learning.pll`) with L-BFGS-B; ``DiscriminativeLearner`` maximises
the conditional log-likelihood of the non-evidence atoms given the evidence with
scaled conjugate gradient, diagonal Newton or the voted perceptron
(:mod:`mlnlite.learning.optimizers`), the expected counts exact on small networks
and from MC-SAT otherwise (:mod:`mlnlite.learning.oracles`).

Both follow scikit-learn: ``__init__`` only stores its keyword arguments,
``fit(model, databases)`` validates them, learns and returns ``self``; the learned
state ends in ``_``: ``weights_`` (one per first-order clause, ``clauses_``),
``n_iter_``, ``curve_`` (objective per iteration), ``converged_``, ``fit_seconds_``.
A :class:`ConvergenceWarning` is issued when an iteration or time limit stopped
the optimiser. ``fit_networks`` learns from ground networks directly.

Alchemy's defaults, kept here: Gaussian prior mean 0, standard deviation 100 for
generative and 2 for discriminative learning (``learnwts.cpp``:
``GEN_DEFAULT_STD_DEV``, ``DISC_DEFAULT_STD_DEV``); L-BFGS-B up to 10,000
iterations, stopping at a 1e-5 relative change of the objective
(``-gMaxIter``, ``-gConvThresh``); 100 discriminative iterations (``-dNumIter``);
SCG's initial trust parameter 100 (``-cgLambda``). One difference: Alchemy
takes each formula's weight in the input file as its prior mean; mlnlite uses
``prior_mean`` for every clause (the input weights of UW-CSE and most files are
placeholders).
"""

from __future__ import annotations

import inspect
import sys
import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.optimize import minimize

from mlnlite.errors import MLNValueError, check_param
from mlnlite.grounding.network import GroundNetwork
from mlnlite.learning._blas import one_blas_thread
from mlnlite.learning.exact import DEFAULT_MAX_WORLDS, log2_worlds
from mlnlite.learning.optimizers import (
    GaussianPrior,
    OptimizeResult,
    scaled_conjugate_gradient,
    voted_perceptron,
)
from mlnlite.learning.oracles import ExactOracle, SamplingOracle
from mlnlite.learning.pll import PseudoLikelihood

__all__ = ["ConvergenceWarning", "DiscriminativeLearner", "GenerativeLearner"]

GEN_DEFAULT_STD_DEV = 100.0
DISC_DEFAULT_STD_DEV = 2.0


class ConvergenceWarning(UserWarning):
    """The optimiser stopped at an iteration or time limit before converging."""


class _Learner:
    """What both learners share: validation, preparation, results, output."""

    _owner = "Learner"
    _default_std = GEN_DEFAULT_STD_DEV
    # Whether fit() may skip grounding and compute pseudo-likelihood moves directly.
    _pll_moves = False

    # scikit-learn's estimator contract: ``__init__`` stores each keyword argument
    # under its own name and nothing else, so get_params/set_params/clone work.
    @classmethod
    def _get_param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return sorted(
            p.name
            for p in sig.parameters.values()
            if p.name != "self" and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)
        )

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Return the constructor's keyword arguments (scikit-learn's contract).

        Parameters
        ----------
        deep : bool, default True
            Accepted for scikit-learn; no parameter is itself an estimator.
        """
        return {name: getattr(self, name) for name in self._get_param_names()}

    def set_params(self, **params: Any) -> _Learner:
        """Set constructor parameters by name; return ``self`` (scikit-learn's contract)."""
        valid = self._get_param_names()
        for name, value in params.items():
            if name not in valid:
                raise MLNValueError(
                    f"Invalid parameter {name!r} for estimator {self._owner}. "
                    f"Valid parameters are: {valid!r}."
                )
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = {
            p.name: p.default for p in inspect.signature(type(self).__init__).parameters.values()
        }
        changed = [
            f"{k}={v!r}" for k, v in self.get_params().items() if not _same(v, defaults.get(k))
        ]
        return f"{self._owner}({', '.join(changed)})"

    # ------------------------------------------------------------- fitting
    def fit(self, model: Any, databases: Sequence[Any]) -> _Learner:
        """Learn the clause weights of ``model`` from training databases; return ``self``.

        Parameters
        ----------
        model : mlnlite.logic.model.MLN
            The model (as read by :func:`mlnlite.io.read_mln`).
        databases : sequence of mlnlite.io.Database
            Training databases.
        """
        from mlnlite.learning.training import prepare

        self._validate()
        t0 = time.perf_counter()
        self._start_clock(t0)
        ts = prepare(
            model,
            databases,
            self.query_predicates,
            add_units=self.add_unit_clauses,
            multiple_databases=self.multiple_databases,
            learn_hard=self.learn_hard,
            pll_moves=self._pll_moves,
            deadline=self._deadline_at,
            max_memory=self.max_memory,
        )
        self.training_ = ts
        self.ground_seconds_ = time.perf_counter() - t0
        self._fit(ts.networks, ts.n_origins, ts.init, ts.learnable, ts.moves)
        self.clauses_ = ts.clause_texts
        self.hard_ = ts.hard
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    def fit_networks(
        self,
        networks: Sequence[GroundNetwork],
        n_origins: int,
        *,
        init: np.ndarray | None = None,
        learnable: np.ndarray | None = None,
    ) -> _Learner:
        """Learn one weight per origin from labelled ground networks; return ``self``.

        Parameters
        ----------
        networks : sequence of GroundNetwork
            Networks grounded with ``training=True``.
        n_origins : int
            Number of first-order clauses (weights).
        init : ndarray, optional
            Starting weights (and values of the non-learnable ones); zeros by default.
        learnable : ndarray of bool, optional
            Which weights to learn; all by default.
        """
        self._validate()
        t0 = time.perf_counter()
        self._start_clock(t0)
        init = np.zeros(n_origins) if init is None else np.asarray(init, dtype=np.float64)
        learn = np.ones(n_origins, bool) if learnable is None else np.asarray(learnable, bool)
        self._fit(list(networks), n_origins, init, learn)
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    def _start_clock(self, t0: float) -> None:
        # The time limit bounds the whole fit (grounding, counts, optimisation).
        self._deadline_at = np.inf if self.time_limit is None else t0 + float(self.time_limit)

    def _remaining(self) -> float | None:
        """Seconds left of the time limit (None without one; at least a millisecond)."""
        if self.time_limit is None:
            return None
        return max(self._deadline_at - time.perf_counter(), 1e-3)

    def _progress(self, total: int) -> Any:
        """Return a tqdm bar on stderr when ``verbose``, else ``None``."""
        if not getattr(self, "verbose", False):
            return None
        from tqdm import tqdm

        return tqdm(total=total, desc=self._owner, unit="it", leave=False, file=sys.stderr)

    def _prior(self, n: int) -> GaussianPrior:
        std = None if self.no_prior else (self.prior_stddev or self._default_std)
        return GaussianPrior.of(n, self.prior_mean, std)

    def _finish(self, res: OptimizeResult) -> None:
        self.weights_ = res.w
        self.n_iter_ = res.n_iter
        self.curve_ = np.asarray(res.curve, dtype=np.float64)
        self.converged_ = res.converged
        if self.time_limit is not None and res.message.startswith("time limit"):
            # The optimiser saw what was left of the limit; report the limit itself.
            res.message = f"time limit of {float(self.time_limit):g} s reached"
        self.message_ = res.message
        self.interrupted_ = bool(getattr(res, "interrupted", False))
        if not res.converged:
            warnings.warn(
                f"{self._owner} stopped before converging: {res.message}",
                ConvergenceWarning,
                stacklevel=3,
            )

    def _validate(self) -> None:
        o = self._owner
        p = self.prior_stddev
        check_param("prior_stddev", o, p, p is None or (float(p) > 0), "a float in (0, inf)")
        m = self.max_iter
        check_param("max_iter", o, m, isinstance(m, int) and m >= 1, "an int in [1, inf)")
        t = self.time_limit
        check_param("time_limit", o, t, t is None or float(t) > 0, "a float in (0, inf) or None")

    def _fit(
        self,
        networks: list[GroundNetwork],
        n: int,
        init: np.ndarray,
        learn: np.ndarray,
        moves: Sequence[Any] = (),
    ) -> None:
        raise NotImplementedError  # each learner's objective

    # ------------------------------------------------------------- predict
    def predict(
        self,
        database: Any,
        query: Sequence[str] | None = None,
        *,
        sampler: str = "mcsat",
        **options: Any,
    ) -> Any:
        """Return the marginals of the query atoms under the learned weights.

        The learned model (:func:`mlnlite.learning.output.learned_model`: the same
        clauses and weights that :meth:`write` puts in the ``.mln`` file, built in
        memory) is grounded with ``database`` as evidence and passed to
        :func:`mlnlite.inference.marginals`.

        Parameters
        ----------
        database : mlnlite.io.Database
            Evidence (its constants extend the domains).
        query : sequence of str, optional
            Query predicates; the learner's ``query_predicates`` by default.
        sampler : str, default 'mcsat'
            Sampler of :func:`mlnlite.inference.marginals`.
        **options
            Passed on to :func:`mlnlite.inference.marginals`.

        Returns
        -------
        tuple of (GroundNetwork, Marginals)
            The network (for atom names) and the marginals of its atoms.
        """
        from mlnlite.grounding import ground
        from mlnlite.inference import marginals
        from mlnlite.learning.output import learned_model

        self._check_fitted()
        learned = learned_model(self.training_, self.weights_)
        preds = list(query or self.query_predicates or self.training_.model.predicates)
        net = ground(learned, database, query=preds)
        return net, marginals(net, sampler=sampler, **options)

    # ------------------------------------------------------------- output
    def to_mln(self) -> str:
        """Return the learned model as ``.mln`` text (see :mod:`mlnlite.learning.output`)."""
        from mlnlite.learning.output import learned_mln_text

        self._check_fitted()
        return learned_mln_text(self.training_, self.weights_, header=self._header())

    def write(self, path: str, flag: str = "") -> None:
        """Write the learned model to ``path`` as a ``.mln`` file (replaced whole, atomically)."""
        from mlnlite.io.atomic import write_text_atomic

        write_text_atomic(path, self.to_mln(), flag)

    def _header(self) -> str:
        head = f"learned by mlnlite ({self._owner})"
        if getattr(self, "interrupted_", False):
            # Said inside the file, not only on stderr: the file outlives the terminal.
            return f"partial: interrupted (Ctrl-C), the best weights so far; {head}"
        if not getattr(self, "converged_", True):
            return f"{head}; stopped before converging: {self.message_}"
        return head

    def _check_fitted(self) -> None:
        if not hasattr(self, "training_"):
            raise MLNValueError(f"this {self._owner} is not fitted from a model yet: call fit()")


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(a == b)
    except Exception:  # arrays and other values without a truth value
        return a is b


class GenerativeLearner(_Learner):
    """Weighted pseudo-log-likelihood learning with L-BFGS-B (Alchemy's ``learnwts -g``).

    Parameters
    ----------
    query_predicates : sequence of str, optional
        Predicates whose atoms enter the pseudo-likelihood (``-ne``); all if empty.
    prior_mean : float, default 0
        Mean of the Gaussian prior of every weight (``-priorMean``).
    prior_stddev : float, optional
        Its standard deviation (``-priorStdDev``); default 100, as Alchemy.
    no_prior : bool, default False
        No prior at all (``-noPrior``).
    equal_predicate_weight : bool, default True
        Weight each predicate's terms by one over their number (off: ``-gNoEqualPredWt``).
    max_iter : int, default 10000
        L-BFGS-B iterations (``-gMaxIter``).
    conv_thresh : float, default 1e-5
        Relative change of the objective at which L-BFGS-B stops (``-gConvThresh``).
    time_limit : float, optional
        Seconds.
    add_unit_clauses, multiple_databases, learn_hard : bool
        See :func:`mlnlite.learning.training.prepare`.
    max_memory : float, optional
        Bytes the training grounding may use (``--max-memory``; default 80% of
        the memory available).
    verbose : bool, default False
        Show a progress bar on stderr.

    References
    ----------
    Richardson, M. and Domingos, P. (2006). Markov logic networks. *Machine
    Learning* 62, 107-136. Byrd, Lu, Nocedal and Zhu (1995), L-BFGS-B.
    """

    _owner = "GenerativeLearner"
    _default_std = GEN_DEFAULT_STD_DEV
    _pll_moves = True

    def __init__(
        self,
        *,
        query_predicates: Sequence[str] | None = None,
        prior_mean: float = 0.0,
        prior_stddev: float | None = None,
        no_prior: bool = False,
        equal_predicate_weight: bool = True,
        max_iter: int = 10000,
        conv_thresh: float = 1e-5,
        time_limit: float | None = None,
        add_unit_clauses: bool = True,
        multiple_databases: bool = False,
        learn_hard: bool = False,
        verbose: bool = False,
        max_memory: float | None = None,
    ) -> None:
        self.query_predicates = query_predicates
        self.prior_mean = prior_mean
        self.prior_stddev = prior_stddev
        self.no_prior = no_prior
        self.equal_predicate_weight = equal_predicate_weight
        self.max_iter = max_iter
        self.conv_thresh = conv_thresh
        self.time_limit = time_limit
        self.add_unit_clauses = add_unit_clauses
        self.multiple_databases = multiple_databases
        self.learn_hard = learn_hard
        self.verbose = verbose
        self.max_memory = max_memory

    def _objective(self, networks: list[GroundNetwork], n: int,
                   moves: Sequence[Any]) -> PseudoLikelihood:
        """Return the pseudo-likelihood (the distributed learner shards it over workers)."""
        if moves:
            return PseudoLikelihood.from_moves(
                moves, n, equal_predicate_weight=self.equal_predicate_weight
            )
        return PseudoLikelihood.from_networks(
            networks, n, equal_predicate_weight=self.equal_predicate_weight
        )

    def _fit(
        self,
        networks: list[GroundNetwork],
        n: int,
        init: np.ndarray,
        learn: np.ndarray,
        moves: Sequence[Any] = (),
    ) -> None:
        pll = self._objective(networks, n, moves)
        prior = self._prior(n)
        L = np.flatnonzero(learn)
        curve: list[float] = []
        deadline = getattr(self, "_deadline_at", np.inf)
        stopped = {"time": False}

        def full(theta: np.ndarray) -> np.ndarray:
            w = init.copy()
            w[L] = theta
            return w

        def negative(theta: np.ndarray) -> tuple[float, np.ndarray]:
            w = full(theta)
            v, g = pll.value_and_grad(w)
            return -(v + prior.log_density(w)), -(g + prior.grad(w))[L]

        bar = self._progress(self.max_iter)

        best = {"x": init[L].copy()}

        def callback(intermediate_result: Any) -> None:
            best["x"] = np.array(intermediate_result.x, dtype=np.float64)
            curve.append(-float(intermediate_result.fun))
            if bar is not None:
                bar.update(1)
                bar.set_postfix(objective=f"{curve[-1]:.5g}")
            if time.perf_counter() > deadline:
                stopped["time"] = True
                raise StopIteration

        if len(L) == 0:
            self._finish(OptimizeResult(init.copy(), 0, [], True, "nothing to learn"))
            return
        try:
            # One BLAS thread: L-BFGS-B's vectors, one entry per weight, are too short
            # for a second one to help (learning/_blas.py).
            with one_blas_thread():
                res = minimize(
                    negative,
                    init[L],
                    jac=True,
                    method="L-BFGS-B",
                    callback=callback,
                    options={"maxiter": self.max_iter, "ftol": self.conv_thresh, "gtol": 1e-8},
                )
        except KeyboardInterrupt:
            # Ctrl-C: keep the last iterate L-BFGS-B accepted; the caller writes it.
            if bar is not None:
                bar.close()
            out = OptimizeResult(full(best["x"]), len(curve), curve, False, "interrupted (Ctrl-C)")
            out.interrupted = True
            self._finish(out)
            self.pll_ = curve[-1] if curve else float("nan")
            return
        if bar is not None:
            bar.close()
        message = str(res.message)
        converged = bool(res.success) and not stopped["time"]
        if stopped["time"]:
            message = f"time limit of {self.time_limit:g} s reached"
        elif res.nit >= self.max_iter:
            converged, message = False, f"iteration limit of {self.max_iter} reached"
        self._finish(OptimizeResult(full(res.x), int(res.nit), curve, converged, message))
        self.pll_ = -float(res.fun)


class DiscriminativeLearner(_Learner):
    """Conditional log-likelihood learning (Alchemy's ``learnwts -d``).

    Parameters
    ----------
    query_predicates : sequence of str
        Non-evidence predicates (``-ne``); required.
    method : {'cg', 'newton', 'vp'}, default 'cg'
        Preconditioned scaled conjugate gradient (``-dCG``, Alchemy's default),
        diagonal Newton (``-dNewton``) or voted perceptron (``-dVP``).
    counts : {'auto', 'exact', 'mcsat', 'gibbs'}, default 'auto'
        Where expected counts come from: enumeration, MC-SAT, Gibbs sampling, or
        enumeration when every connected component has at most ``max_worlds``
        worlds and MC-SAT otherwise.
    n_samples : int, default 100
        MC-SAT samples per network per iteration.
    prior_mean, prior_stddev, no_prior
        Gaussian prior (standard deviation 2 by default, as Alchemy).
    max_iter : int, default 100
        Iterations (``-dNumIter``).
    time_limit : float, optional
        Seconds.
    lambda0 : float, default 100
        Initial trust parameter of SCG and diagonal Newton (``-cgLambda``).
    precondition : bool, default True
        Diagonal preconditioning (off: ``-cgNoPrecond``).
    learning_rate : float, default 0.1
        Voted perceptron step.
    tol : float, default 1e-4
        Gradient tolerance in standard deviations of the counts.
    seed : int, default 0
        Seed of MC-SAT.
    max_worlds : int, default 65536
        Size limit of exact enumeration.
    add_unit_clauses, multiple_databases, learn_hard : bool
        See :func:`mlnlite.learning.training.prepare`.
    max_memory : float, optional
        Bytes the training grounding may use (``--max-memory``; default 80% of
        the memory available).
    verbose : bool, default False
        Show a progress bar on stderr.

    References
    ----------
    Lowd, D. and Domingos, P. (2007). Efficient weight learning for Markov logic
    networks. *PKDD*. Singla, P. and Domingos, P. (2005). Discriminative training of
    Markov logic networks. *AAAI*.
    """

    _owner = "DiscriminativeLearner"
    _default_std = DISC_DEFAULT_STD_DEV

    def __init__(
        self,
        *,
        query_predicates: Sequence[str] | None = None,
        method: str = "cg",
        counts: str = "auto",
        n_samples: int = 100,
        prior_mean: float = 0.0,
        prior_stddev: float | None = None,
        no_prior: bool = False,
        max_iter: int = 100,
        time_limit: float | None = None,
        lambda0: float = 100.0,
        precondition: bool = True,
        learning_rate: float = 0.1,
        tol: float = 1e-4,
        seed: int = 0,
        max_worlds: int = DEFAULT_MAX_WORLDS,
        add_unit_clauses: bool = True,
        multiple_databases: bool = False,
        learn_hard: bool = False,
        verbose: bool = False,
        max_memory: float | None = None,
    ) -> None:
        self.query_predicates = query_predicates
        self.method = method
        self.counts = counts
        self.n_samples = n_samples
        self.prior_mean = prior_mean
        self.prior_stddev = prior_stddev
        self.no_prior = no_prior
        self.max_iter = max_iter
        self.time_limit = time_limit
        self.lambda0 = lambda0
        self.precondition = precondition
        self.learning_rate = learning_rate
        self.tol = tol
        self.seed = seed
        self.max_worlds = max_worlds
        self.add_unit_clauses = add_unit_clauses
        self.multiple_databases = multiple_databases
        self.learn_hard = learn_hard
        self.verbose = verbose
        self.max_memory = max_memory

    def _validate(self) -> None:
        super()._validate()
        o = self._owner
        check_param("method", o, self.method, self.method in ("cg", "newton", "vp"),
                    "one of {'cg', 'newton', 'vp'}")  # fmt: skip
        check_param("counts", o, self.counts, self.counts in ("auto", "exact", "mcsat", "gibbs"),
                    "one of {'auto', 'exact', 'mcsat', 'gibbs'}")  # fmt: skip
        s = self.n_samples
        check_param("n_samples", o, s, isinstance(s, int) and s >= 2, "an int in [2, inf)")

    def fit(self, model: Any, databases: Sequence[Any]) -> DiscriminativeLearner:
        """Learn the clause weights of ``model`` from training databases; return ``self``."""
        check_param(
            "query_predicates",
            self._owner,
            self.query_predicates,
            bool(self.query_predicates),
            "a non-empty list of predicates (discriminative learning needs -ne)",
        )
        super().fit(model, databases)
        return self

    def _oracle(self, networks: list[GroundNetwork], n: int) -> ExactOracle | SamplingOracle:
        use_exact = self.counts == "exact"
        if self.counts == "auto":
            limit = np.log2(self.max_worlds)
            use_exact = all(log2_worlds(net).max(initial=0.0) <= limit for net in networks)
        if use_exact:
            return ExactOracle(networks, n, max_worlds=self.max_worlds)
        sampler = "gibbs" if self.counts == "gibbs" else "mcsat"
        return SamplingOracle(
            networks, n, n_samples=self.n_samples, seed=self.seed, sampler=sampler
        )

    def _fit(
        self,
        networks: list[GroundNetwork],
        n: int,
        init: np.ndarray,
        learn: np.ndarray,
        moves: Sequence[Any] = (),
    ) -> None:
        if time.perf_counter() >= getattr(self, "_deadline_at", np.inf):
            # The limit ran out while grounding: sampling for a first gradient would run
            # seconds past it (MC-SAT steps over the whole network) and no iteration
            # could follow, so stop here with nothing learned.
            self.exact_counts_ = False
            self._finish(OptimizeResult(np.asarray(init, dtype=np.float64).copy(), 0, [],
                                        False, "time limit reached"))
            return
        oracle = self._oracle(networks, n)
        self.exact_counts_ = oracle.exact
        prior = self._prior(n)
        bar = self._progress(self.max_iter)

        def progress(it: int, obj: float) -> None:
            if bar is not None:
                bar.update(1)
                bar.set_postfix(objective=f"{obj:.5g}")

        kw: dict[str, Any] = {
            "max_iter": self.max_iter,
            "time_limit": self._remaining(),
            "progress": progress,
        }
        if self.method == "vp":
            res = voted_perceptron(
                oracle, init, learn, prior, learning_rate=self.learning_rate, **kw
            )
        else:
            res = scaled_conjugate_gradient(
                oracle,
                init,
                learn,
                prior,
                lambda0=self.lambda0,
                precondition=self.precondition,
                conjugate=self.method == "cg",
                tol=self.tol,
                **kw,
            )
        if bar is not None:
            bar.close()
        self._finish(res)
