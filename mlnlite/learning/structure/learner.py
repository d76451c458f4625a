"""``StructureLearner``: MLN structure learning as an estimator (scikit-learn's contract).

``__init__`` only stores its keyword arguments; ``get_params``/``set_params``
expose them, so ``sklearn.base.clone`` works; ``fit(model, databases)`` validates
them, learns and returns ``self``; the learned state ends in ``_``.

Defaults beside Alchemy's ``learnstruct`` (``learnstruct.cpp`` of Alchemy 2):

=========================  =================  ===========  =====================================
parameter                  mlnlite            Alchemy      flag
=========================  =================  ===========  =====================================
beam_size                  5                  5            ``-beamSize``
max_vars                   6                  6            ``-maxVars``
max_literals               4                  6            ``-maxNumPredicates`` (4 in the issue's
                                                           command; 6 is Alchemy's built-in)
penalty                    0.01               0.01         ``-penalty``
min_weight                 0.01               0.01         ``-minWt``
best_gain_unchanged_limit  2                  2            ``-bestGainUnchangedLimit``
num_reeval                 10                 10           ``-numClausesReEval``
loose_max_iter             10                 10           ``-looseMaxIter``
loose_conv_thresh          1e-3               1e-3         ``-looseConvThresh``
tight_max_iter             10000              10000        ``-tightMaxIter``
tight_conv_thresh          1e-5               1e-5         ``-tightConvThresh``
prior_stddev               100                100          ``-priorStdDev`` (mean 0)
equal_predicate_weight     True               True         ``-noWtPredsEqually`` turns off
epsilon, delta             0.2, 0.05          0.2, 0.05    ``-epsilon``, ``-delta``
sample_clauses             True               True         ``-noSampleClauses`` turns off
max_expansion_rows         2,000,000          (none)       rows before an expansion is sampled
fract_atoms                1.0                0.8          ``-fractAtoms`` (mlnlite: all atoms)
lookahead                  True               (none)       ``-noLookahead`` turns off
max_candidate_rows         4,000,000          (none)       rows of one binding table of a candidate
=========================  =================  ===========  =====================================

Beyond Alchemy's operators, the search also adds *linked pairs* (``lookahead``):
a negative evidence literal with new variables and a literal that uses them and
adds none, in one step and at the penalty of two edits
(:func:`~mlnlite.learning.structure.operators.add_linked_pair`). Without them a
rule whose condition needs two literals about a new variable, such as the
Sorter's ``Goto(a1) v !colorequal(a1, a2) v !Carrying(a2)``, is only reached
through ``Goto(a1) v !colorequal(a1, a2)``, which gains nothing and does not
make the beam.

The score is the weighted pseudo-log-likelihood of the non-evidence atoms (a
``!`` block is one term, over which of its atoms is true, as in ``learnwts``),
each predicate's terms weighted by one over their number in all training
databases together (Kok and Domingos' ``c_r = 1/g_r``), plus the Gaussian log-prior, minus
``penalty`` per literal edit. With one database this is exactly the objective of
:class:`~mlnlite.learning.learner.GenerativeLearner` (``learnwts -g``), which
weights per database when there are several. Clauses (input ones included, unit
clauses excepted) whose final weight is below ``min_weight`` are dropped.

What is sampled differs: Alchemy samples a clause's groundings to estimate its
true-grounding count; mlnlite counts exactly every grounding that a single flip
can change (joins over the true atoms) and samples only a domain expansion that
would exceed ``max_expansion_rows``, drawing ``ceil(ln(2/delta) / (2 epsilon^2))``
tuples (47 by default), which bounds each atom's estimated count change within
``epsilon`` of its largest possible value with probability ``1 - delta``
(Hoeffding; see :mod:`mlnlite.learning.structure.groundings`).
"""

from __future__ import annotations

import inspect
import signal
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from mlnlite.errors import MLNEvidenceError, MLNValueError, check_param
from mlnlite.learning._blas import one_blas_thread
from mlnlite.learning._gc import gc_frozen
from mlnlite.learning.structure.clauses import (
    Clause,
    Lit,
    canonical,
    clause_text,
    from_foclause,
)
from mlnlite.learning.structure.groundings import samples_for
from mlnlite.learning.structure.operators import block_conflict
from mlnlite.learning.structure.scoring import Scorer
from mlnlite.learning.structure.search import ModelClause, SearchSettings, beam_search
from mlnlite.learning.structure.world import IndexCache, build_world
from mlnlite.logic.cnf import model_clauses
from mlnlite.logic.model import MLN, Domains

__all__ = ["StructureLearner"]


def _check_blocks(clause: Clause, blocks: dict[str, tuple[int, ...]]) -> None:
    """Refuse an input clause with two literals that can bind two atoms of one block."""
    if blocks and block_conflict(clause, blocks):
        text = clause_text(clause)
        raise MLNValueError(
            f"the clause {text} has two literals of a '!' block predicate that can bind two "
            "atoms of one block; structure learning cannot score a block move that changes "
            "one grounding twice",
            suggestion="drop the clause (the block already says that exactly one atom is "
            "true), or learn this model's weights with learnwts",
        )


class StructureLearner:
    """Learn MLN clauses and weights by beam search (Kok and Domingos 2005).

    Parameters
    ----------
    query_predicates : sequence of str, optional
        Non-evidence predicates (``-ne``): the atoms the pseudo-likelihood is over;
        all predicates when empty.
    beam_size : int, default 5
        Candidates kept per beam step.
    max_vars : int, default 6
        Most variables in a clause.
    max_literals : int, default 4
        Most literals in a clause.
    penalty : float, default 0.01
        Score subtracted per literal edit from the clause a candidate came from.
    min_weight : float, default 0.01
        Candidates and final clauses with a smaller absolute weight are dropped.
    start_from_empty : bool, default False
        Start from unit clauses only; the input model's clauses then only seed the
        first beam (Alchemy's ``-startFromEmptyMLN``). Otherwise the model starts
        with them (and they may be refined). Hard clauses always stay in the model.
    multiple_databases : bool, default False
        Each database is its own domain; otherwise they form one.
    best_gain_unchanged_limit : int, default 2
        Beam steps without a better best candidate before a beam search stops.
    num_reeval : int, default 10
        Best candidates (by the one-weight gain) re-scored with every weight optimised.
    loose_max_iter, loose_conv_thresh : int, float
        L-BFGS-B settings when scoring candidates.
    tight_max_iter, tight_conv_thresh : int, float
        L-BFGS-B settings when refitting the model.
    prior_stddev : float, default 100
        Standard deviation of the Gaussian prior (mean 0) on every weight.
    no_prior : bool, default False
        No prior.
    equal_predicate_weight : bool, default True
        Weight each predicate's pseudo-likelihood terms by one over their number.
    sample_clauses : bool, default True
        Sample domain expansions larger than ``max_expansion_rows``.
    epsilon, delta : float
        Error bound of the sampled counts (see the module docstring).
    max_expansion_rows : int, default 2000000
        Largest exact expansion.
    fract_atoms : float, default 1.0
        Fraction of each predicate's atoms in the pseudo-likelihood.
    lookahead : bool, default True
        Also add linked pairs of literals in one step (see the module docstring).
    unlinked_pairs : bool, default False
        With ``lookahead``, a linked pair may also start with a negative evidence
        literal that shares no variable with the clause (the pair's second literal
        links back to its new variables): a condition on the world, such as the
        Sorter's ``!Goto(a1) v !Botat(a2) v !isObject(a2)``, which the
        connected-clause rule never builds
        (:func:`~mlnlite.learning.structure.operators.add_linked_pair`).
    max_candidate_rows : int, default 4000000
        A candidate whose grounding needs a binding table of more rows (checked
        before the table is built) is not scored, and counted in ``n_too_large_``.
    max_rounds : int, optional
        Most clauses added.
    time_limit : float, optional
        Seconds of search; the best model so far is kept.
    seed : int, default 0
        Seeds the samples.
    index_cache : IndexCache, optional
        Shares the databases' evidence tables with other fits given the same
        cache (:class:`~mlnlite.learning.structure.world.IndexCache`): fits over
        the same databases' evidence (the Sorter's five models) index each once.
        The model learned is the same.
    verbose : bool, default False
        Progress lines on stderr.

    Attributes
    ----------
    clauses_ : list of str
        Learned model's clauses (soft ones, then hard ones), as ``.mln`` text.
    weights_ : ndarray
        Their weights (``inf`` for hard clauses).
    hard_ : ndarray of bool
        Which clauses are hard.
    mln_ : MLN
        The learned model, as read back from :meth:`to_mln`.
    added_ : list of str
        Clauses the search added.
    score_curve_ : ndarray
        Score after each accepted round (never decreasing).
    accepted_ : list of dict
        Details of each accepted round.
    pll_ : float
        Final weighted pseudo-log-likelihood plus log-prior.
    n_candidates_ : int
        Candidates scored.
    n_too_large_ : int
        Candidates not scored because of ``max_candidate_rows``.
    n_bounded_ : int
        Candidates among ``n_candidates_`` whose gain bound showed they could not
        join the beam: their best weight was not searched for (the model is the same).
    search_log_ : list of dict
        Per beam step: ``round``, ``step``, ``tried``, ``best`` (the best clause so
        far in this round's beam search, ``.mln`` text), ``best_gain``, ``seconds``.
    stopped_ : str
        Why the search ended.
    interrupted_ : bool
        Ctrl-C ended the search; the written model says ``// partial: ...`` first.
    fit_seconds_ : float
    sampled_clauses_ : list of str
        Clauses whose counts were estimated by sampling.

    References
    ----------
    Kok, S. and Domingos, P. (2005). Learning the structure of Markov logic
    networks. *ICML*, 441-448.
    """

    _owner = "StructureLearner"

    def __init__(
        self,
        *,
        query_predicates: Sequence[str] | None = None,
        beam_size: int = 5,
        max_vars: int = 6,
        max_literals: int = 4,
        penalty: float = 0.01,
        min_weight: float = 0.01,
        start_from_empty: bool = False,
        multiple_databases: bool = False,
        best_gain_unchanged_limit: int = 2,
        num_reeval: int = 10,
        loose_max_iter: int = 10,
        loose_conv_thresh: float = 1e-3,
        tight_max_iter: int = 10000,
        tight_conv_thresh: float = 1e-5,
        prior_stddev: float = 100.0,
        no_prior: bool = False,
        equal_predicate_weight: bool = True,
        sample_clauses: bool = True,
        epsilon: float = 0.2,
        delta: float = 0.05,
        max_expansion_rows: int = 2_000_000,
        fract_atoms: float = 1.0,
        lookahead: bool = True,
        unlinked_pairs: bool = False,
        max_candidate_rows: int = 4_000_000,
        max_rounds: int | None = None,
        time_limit: float | None = None,
        seed: int = 0,
        index_cache: IndexCache | None = None,
        verbose: bool = False,
    ) -> None:
        self.query_predicates = query_predicates
        self.beam_size = beam_size
        self.max_vars = max_vars
        self.max_literals = max_literals
        self.penalty = penalty
        self.min_weight = min_weight
        self.start_from_empty = start_from_empty
        self.multiple_databases = multiple_databases
        self.best_gain_unchanged_limit = best_gain_unchanged_limit
        self.num_reeval = num_reeval
        self.loose_max_iter = loose_max_iter
        self.loose_conv_thresh = loose_conv_thresh
        self.tight_max_iter = tight_max_iter
        self.tight_conv_thresh = tight_conv_thresh
        self.prior_stddev = prior_stddev
        self.no_prior = no_prior
        self.equal_predicate_weight = equal_predicate_weight
        self.sample_clauses = sample_clauses
        self.epsilon = epsilon
        self.delta = delta
        self.max_expansion_rows = max_expansion_rows
        self.fract_atoms = fract_atoms
        self.lookahead = lookahead
        self.unlinked_pairs = unlinked_pairs
        self.max_candidate_rows = max_candidate_rows
        self.max_rounds = max_rounds
        self.time_limit = time_limit
        self.seed = seed
        self.index_cache = index_cache
        self.verbose = verbose

    # ------------------------------------------------------ the estimator contract
    @classmethod
    def _param_names(cls) -> list[str]:
        sig = inspect.signature(cls.__init__)
        return [p.name for p in sig.parameters.values() if p.kind == p.KEYWORD_ONLY]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Return the constructor's parameters (``deep`` is accepted for scikit-learn)."""
        return {name: getattr(self, name) for name in self._param_names()}

    def set_params(self, **params: Any) -> StructureLearner:
        """Set constructor parameters; return ``self``."""
        valid = set(self._param_names())
        for k, v in params.items():
            if k not in valid:
                raise MLNValueError(
                    f"{self._owner} has no parameter '{k}'; valid ones are {sorted(valid)}"
                )
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        defaults = type(self)().get_params()
        changed = {k: v for k, v in self.get_params().items() if v != defaults[k]}
        return f"{self._owner}({', '.join(f'{k}={v!r}' for k, v in changed.items())})"

    def _validate(self) -> None:
        o = self._owner

        def pos_int(name: str, lo: int = 1) -> None:
            v = getattr(self, name)
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= lo
            check_param(name, o, v, ok, f"an int in [{lo}, inf)")

        for name in (
            "beam_size",
            "max_vars",
            "max_literals",
            "best_gain_unchanged_limit",
            "num_reeval",
            "loose_max_iter",
            "tight_max_iter",
            "max_expansion_rows",
            "max_candidate_rows",
        ):
            pos_int(name)  # fmt: skip
        for name in ("penalty", "min_weight"):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0
            check_param(name, o, v, ok, "a float in [0, inf)")
        for name in ("epsilon", "delta", "loose_conv_thresh", "tight_conv_thresh"):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and 0 < v < 1
            check_param(name, o, v, ok, "a float in (0, 1)")
        v = self.fract_atoms
        check_param("fract_atoms", o, v, isinstance(v, (int, float)) and 0 < v <= 1,
                    "a float in (0, 1]")  # fmt: skip
        v = self.prior_stddev
        check_param("prior_stddev", o, v, isinstance(v, (int, float)) and v > 0,
                    "a float in (0, inf)")  # fmt: skip
        v = self.time_limit
        check_param("time_limit", o, v, v is None or (isinstance(v, (int, float)) and v > 0),
                    "a float in (0, inf) or None")  # fmt: skip
        v = self.max_rounds
        check_param("max_rounds", o, v, v is None or (isinstance(v, int) and v >= 0),
                    "an int in [0, inf) or None")  # fmt: skip
        v = self.seed
        check_param("seed", o, v, isinstance(v, (int, np.integer)), "an int")
        v = self.index_cache
        check_param("index_cache", o, v, v is None or isinstance(v, IndexCache),
                    "an IndexCache or None")  # fmt: skip

    # -------------------------------------------------------------------- fit
    def fit(self, model: MLN, databases: Sequence[Any]) -> StructureLearner:
        """Learn clauses and weights from training databases; return ``self``.

        Parameters
        ----------
        model : MLN
            Declarations, and clauses to start from (or to seed the search with).
        databases : sequence of mlnlite.io.Database
            Training databases; every atom of the non-evidence predicates is a label
            (absent atoms false), every other predicate is closed-world evidence.
        """
        from mlnlite.learning.training import merge_databases, query_predicates

        self._validate()
        t0 = time.perf_counter()
        if not databases:
            raise MLNValueError("structure learning needs at least one training database")
        query = query_predicates(model, self.query_predicates)
        blocks = {p: d.block_args for p in query if (d := model.predicates[p]).block_args}
        for i, db in enumerate(databases):
            if db.n_atoms == 0:
                raise MLNEvidenceError(
                    f"training database {i + 1} ({db.source}) is empty: it has no ground atom"
                )
        dbs = list(databases) if self.multiple_databases else [merge_databases(databases)]
        world = build_world(model, dbs, query, self.index_cache)
        budget = self.max_expansion_rows if self.sample_clauses else np.inf
        scorer = Scorer(
            world,
            model,
            equal_predicate_weight=self.equal_predicate_weight,
            prior_stddev=None if self.no_prior else float(self.prior_stddev),
            budget=budget,
            n_samples=samples_for(self.epsilon, self.delta),
            fract_atoms=float(self.fract_atoms),
            seed=int(self.seed),
            candidate_row_cap=float(self.max_candidate_rows),
        )
        soft, hard, seeds = self._start(model, query, dbs)
        for mc in [*soft, *seeds]:
            _check_blocks(mc.clause, blocks)
        for h in hard:
            _check_blocks(h, blocks)
        for h in hard:
            scorer.add_hard(h)
        settings = SearchSettings(
            beam_size=self.beam_size,
            max_vars=self.max_vars,
            max_literals=self.max_literals,
            penalty=float(self.penalty),
            min_weight=float(self.min_weight),
            best_gain_unchanged_limit=self.best_gain_unchanged_limit,
            num_reeval=self.num_reeval,
            loose_max_iter=self.loose_max_iter,
            loose_conv_thresh=float(self.loose_conv_thresh),
            tight_max_iter=self.tight_max_iter,
            tight_conv_thresh=float(self.tight_conv_thresh),
            max_rounds=self.max_rounds,
            lookahead=bool(self.lookahead),
            unlinked_pairs=bool(self.unlinked_pairs),
            blocks=blocks,
        )
        deadline = np.inf if self.time_limit is None else t0 + float(self.time_limit)
        self.search_log_: list[dict] = []
        # The search's thousands of refits are L-BFGS-B problems of a few weights: one
        # BLAS thread (learning/_blas.py); the process' older objects out of the
        # collector's way while the search allocates (learning/_gc.py).
        with _InterruptsAsKeyboard(), one_blas_thread(), gc_frozen():
            res = beam_search(
                scorer,
                model,
                soft,
                predicates=list(model.predicates),
                query=query,
                settings=settings,
                seeds=seeds,
                deadline=deadline,
                progress=self._record,
            )
        self.model_clauses_ = res.clauses
        self.hard_clauses_ = hard
        texts = [clause_text(mc.clause) for mc in res.clauses] + [clause_text(h) for h in hard]
        self.clauses_ = texts
        self.weights_ = np.concatenate([res.weights, np.full(len(hard), np.inf)])
        self.hard_ = np.array([False] * len(res.clauses) + [True] * len(hard))
        self.added_ = [a["clause"] for a in res.accepted]
        self.accepted_ = res.accepted
        self.pruned_ = res.pruned
        self.score_curve_ = np.asarray(res.score_curve)
        self.pll_ = res.value
        self.n_candidates_ = res.n_candidates
        self.n_too_large_ = res.n_too_large
        self.n_bounded_ = res.n_bounded
        self.stopped_ = res.stopped
        self.interrupted_ = res.stopped.startswith("interrupted")
        self.sampled_clauses_ = sorted(clause_text(c) for c in scorer.sampled)
        self._declarations = model
        from mlnlite.io import parse_mln

        self.mln_text_ = self.to_mln()
        self.mln_ = parse_mln(self.mln_text_, filename="<learned structure>")
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    def _start(
        self, model: MLN, query: list[str], dbs: list[Any]
    ) -> tuple[list[ModelClause], list[Clause], list[ModelClause]]:
        """Return the starting soft clauses, the hard clauses and the first beam's seeds."""
        units: list[ModelClause] = []
        for p in query:
            decl = model.predicates[p]
            units.append(ModelClause((Lit(p, True, tuple(range(decl.arity))),), 0, "unit"))
        have = {canonical(u.clause) for u in units}
        soft: list[ModelClause] = []
        hard: list[Clause] = []
        cache = self.index_cache
        domains = Domains.build(model, dbs) if cache is None else cache.domains(model, dbs)
        for fc in model_clauses(model, domains):
            c = from_foclause(fc, model)
            if c is None:
                raise MLNValueError(
                    f"clause '{fc.text}' uses a function or a comparison; structure learning "
                    "handles clauses of predicate literals only",
                    suggestion="remove it from the input model (learn its weight with learnwts)",
                )
            if fc.hard:
                hard.append(c)
                continue
            key = canonical(c)
            if key in have:
                continue
            have.add(key)
            soft.append(ModelClause(c, 0, "input", clause_text(c)))
        if self.start_from_empty:
            return units, hard, soft
        return units + soft, hard, []

    def _record(self, info: dict) -> None:
        if "accepted" not in info:
            self.search_log_.append(dict(info))
        if self.verbose:
            self._progress(info)

    def _progress(self, info: dict) -> None:
        if "accepted" in info:
            a = info["accepted"]
            print(
                f"learnstruct: round {info['round']}: added {a['weight']:+.4g} {a['clause']} "
                f"(gain {a['gain']:.5g}, score {a['score']:.6g}, {a['tried']} tried, "
                f"{a['seconds']:.1f} s)",
                file=sys.stderr,
                flush=True,
            )
            return
        best = "none" if info["best"] is None else f"{info['best']} (gain {info['best_gain']:.4g})"
        print(
            f"learnstruct: round {info['round']} step {info['step']}: {info['tried']} tried"
            + (f" ({info['too_large']} too large)" if info.get("too_large") else "")
            + ", "
            f"best {best}, score {info['score']:.6g}, {info['seconds']:.1f} s",
            file=sys.stderr,
            flush=True,
        )

    # ----------------------------------------------------------------- output
    def to_mln(self) -> str:
        """Return the learned model as ``.mln`` text that ``infer`` and ``learnwts`` read."""
        from mlnlite.io.mln_writer import declaration_lines

        if not hasattr(self, "clauses_"):
            raise MLNValueError(f"this {self._owner} is not fitted yet: call fit()")
        lines = [f"// learned by mlnlite ({self._owner}): {len(self.clauses_)} clauses"]
        if self.interrupted_:
            # Said inside the file, not only on stderr: the file outlives the terminal.
            lines.insert(0, f"// partial: {self.stopped_}")
        lines += declaration_lines(self._declarations)
        lines.append("")
        added = set(self.added_)
        for text, w, h, mc in zip(
            self.clauses_, self.weights_, self.hard_,
            list(self.model_clauses_) + [None] * len(self.hard_clauses_), strict=True,
        ):  # fmt: skip
            if h:
                lines.append(f"{text}.")
                continue
            if mc is not None and text in added:
                lines.append(f"// learned, from {mc.derived_from or 'a unit clause'}")
            lines.append(f"{float(w):.8g} {text}")
        return "\n".join(lines) + "\n"

    def write(self, path: str, flag: str = "") -> None:
        """Write the learned model to ``path`` (replaced whole, atomically)."""
        from mlnlite.io.atomic import write_text_atomic

        write_text_atomic(path, self.to_mln(), flag)


class _InterruptsAsKeyboard:
    """Make SIGINT raise KeyboardInterrupt during the search even if a caller changed it."""

    def __enter__(self) -> None:
        try:
            self._old = signal.signal(signal.SIGINT, signal.default_int_handler)
        except ValueError:  # not the main thread
            self._old = None

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
