"""Algorithm 2 of the thesis (LearnWithInstructions) on the Sorter, fit/predict style.

:class:`SorterIFLearner` is a front for the one implementation of Algorithm 2,
the controller :class:`~mlnlite.instruct.sorter.controller.Algorithm2` on the
framework's compiled loop (:class:`~mlnlite.instruct.SMDPQLearner`), with a
Sorter instructor given the schedule of the thesis
(:class:`~mlnlite.instruct.sorter.instructors.ScheduledPointing`).

Training period (the first ``n_train`` episodes, thesis 4.3: six): the instructor
points at every decision point; the learner executes the gesture's pi reading,
stores the instruction (both readings), and updates both Q-learners -- the plain
SMDP Q-learner over the full state and the one in the Phi-model's reduced space,
bound to the pointed entity. Then the MLN models are learned from the stored
instructions (:class:`~mlnlite.instruct.sorter.mln_models.SorterMLN`) and
compiled into lookups, and at every later decision point the most confident of
the pi-model, the Phi-model and the Q-learner chooses the option
(:func:`~mlnlite.instruct.sorter._kernels.decide`); both Q-learners are updated
on every executed option.

The Phi-model: the Phi-MLN gives ``P(attend x | s)``; the reduced-space
Q-learner gives an action distribution at ``rho_x(s)``
(:func:`~mlnlite.instruct.sorter.gestures.deictic_key`), bound to
``argmax_x P(x | s)`` (thesis 4.2.1: the lifted action is the same action).
Beyond the thesis: ``ask_threshold`` makes the learner ask for an instruction
whenever every model's confidence is below it (up to ``ask_budget`` times),
refitting the MLNs after such episodes.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from domains.solvers.sorter import _canonical_colors
from domains.sorter import COL, SorterEnv, has_solution
from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.instructions import Instruction
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.gestures import gesture_for_option, phi_reading
from mlnlite.instruct.sorter.instructors import (
    OptimalInstructor,
    ScheduledPointing,
    SorterInstructor,
)
from mlnlite.instruct.sorter.mln_models import SorterMLN

MODEL_NAMES = ("pi", "phi")
SOURCES = kn.SOURCES


def start_patterns(env: SorterEnv, starts: np.ndarray | None) -> list[tuple[int, ...]]:
    """Return the colour patterns (colours up to renaming) an experiment's episodes can have."""
    if starts is not None:
        st = np.asarray(starts)
        pats = set()
        for row in st:
            cols = tuple(int(c) for c in row[1:7])
            if min(cols) < 0:
                cols = env.start_colors
            pats.add(_canonical_colors(cols))
        return sorted(pats)
    if env.random_start:
        return list(_random_start_patterns(int(env.draw_colors)))
    return [_canonical_colors(env.start_colors)]


@functools.lru_cache(maxsize=16)
def _random_start_patterns(draw_colors: int) -> tuple[tuple[int, ...], ...]:
    # Every solvable colouring of a random start, up to renaming: a function of the
    # palette's size, searched once per process (4,096 colourings of 4 colours).
    pats = {
        _canonical_colors(c)
        for c in itertools.product(range(draw_colors), repeat=6)
        if has_solution(c)
    }
    return tuple(sorted(pats))


class SorterIFLearner:
    """The instruction framework of thesis chapter 4 on the Sorter.

    Parameters
    ----------
    models : sequence of {"pi", "phi"}
        The instruction models competing with the Q-learner: ``("pi", "phi")`` is
        IF ("Pi+Phi+Q"), ``("pi",)`` "Pi+Q", ``("phi",)`` "Phi+Q", ``()`` SMDP-Q
        that obeys the instructions of the training period.
    confidence : {"egreedy", "softmax", "calibrated"}
        How a model's confidence is measured (see
        :mod:`mlnlite.instruct.sorter.confidence`); ``"egreedy"`` is the thesis.
    n_train : int
        Instructed episodes (thesis: 6).
    alpha, epsilon : float
        Learning rate and exploration of both Q-learners (thesis 3.5.3: 0.1, 0.07).
    temperature : float
        Softmax temperature (``confidence="softmax"``).
    scale : float
        Prior standard error of a never-updated Q value (``"calibrated"``).
    q_init, var_decay : float
        As :class:`~mlnlite.instruct.SMDPQLearner`.
    ask_threshold : float, optional
        Ask for an instruction when every confidence is below this (None: never).
    ask_budget : int
        Most instructions asked for after the training period.
    refit_every : int
        Refit the MLNs once this many asked-for instructions are new (and when the
        budget is spent); refitting after every one costs a second each.
    prior_stddev : float
        Prior of the MLN weights (see :class:`SorterMLN`).
    structure : {"templates", "learned"}
        Where the MLNs' clauses come from: the hand-written templates, or
        structure learning on the instructions (see :class:`SorterMLN`).
    ties : {"q", "models"}
        Who wins a tie of confidences (see
        :class:`~mlnlite.instruct.sorter.controller.Algorithm2`); ``"q"``, the
        Q-learner, is what every shipped experiment uses.
    examples : {"all", "agreement"}
        The instructions the MLNs are learned from (see
        :class:`~mlnlite.instruct.sorter.controller.Algorithm2`).
    instruction_lag : int
        Decisions by which the instructor is known to be late (see ``Algorithm2``).
    model_margin : {"eq4.1", "distinct"}
        The pi-model's confidence (see ``Algorithm2``); ``"eq4.1"`` is the thesis.
    model_check : {"none", "failures"}
        Whether a model's failed choices hand its state to the Q-learner (see
        ``Algorithm2``); ``"none"`` is the thesis, ``"failures"`` the default
        (since session 10).
    exploration : {"always", "unendorsed"}
        Where the Q-learner explores after the training period (see
        ``Algorithm2``); ``"always"`` is the thesis.
    silent_training : {"q", "models"}
        Who decides where the teacher is silent in the training period (see
        ``Algorithm2``); ``"q"`` is the thesis.
    pi_ties : {"random", "attention"}
        How the pi-model chooses among its tied top options (see ``Algorithm2``);
        ``"random"`` is the thesis.
    seed : int, optional
        Seeds the env and, independently, the learner.

    Attributes
    ----------
    history_ : dict of numpy.ndarray
        Per episode ``return``, ``disc_return``, ``steps``, ``time``, ``wrong`` (drops
        into a basket of another colour); ``sources``
        (episodes x 5: options chosen by the instruction, pi, Phi, Q-learner, and
        by exploration); ``confidence`` (mean confidence of pi, Phi, Q per decision).
    mln_ : SorterMLN or None
        The learned instruction models.
    instructions_ : list of Instruction
        Every instruction received.
    """

    def __init__(
        self,
        *,
        models: Sequence[str] = MODEL_NAMES,
        confidence: str = "egreedy",
        n_train: int = 6,
        alpha: float = 0.1,
        epsilon: float = 0.07,
        temperature: float = 5.0,
        scale: float = 10.0,
        q_init: float = 0.0,
        var_decay: float = 0.1,
        ask_threshold: float | None = None,
        ask_budget: int = 0,
        prior_stddev: float = 100.0,
        structure: str = "learned",
        refit_every: int = 10,
        ties: str = "q",
        examples: str = "all",
        instruction_lag: int = 0,
        model_margin: str = "eq4.1",
        model_check: str = "failures",
        exploration: str = "always",
        silent_training: str = "q",
        pi_ties: str = "random",
        seed: int | None = None,
    ) -> None:
        self.models = tuple(models)
        self.confidence = confidence
        self.n_train = n_train
        self.alpha = alpha
        self.epsilon = epsilon
        self.temperature = temperature
        self.scale = scale
        self.q_init = q_init
        self.var_decay = var_decay
        self.ask_threshold = ask_threshold
        self.ask_budget = ask_budget
        self.prior_stddev = prior_stddev
        self.structure = structure
        self.refit_every = refit_every
        self.ties = ties
        self.examples = examples
        self.instruction_lag = instruction_lag
        self.model_margin = model_margin
        self.model_check = model_check
        self.exploration = exploration
        self.silent_training = silent_training
        self.pi_ties = pi_ties
        self.seed = seed

    def _controller(self, patterns: Any = None) -> Any:
        from mlnlite.instruct.sorter.controller import Algorithm2

        return Algorithm2(
            n_train=self.n_train, models=self.models, confidence=self.confidence,
            temperature=self.temperature, scale=self.scale, prior_stddev=self.prior_stddev,
            structure=self.structure, ties=self.ties, ask_threshold=self.ask_threshold,
            ask_budget=self.ask_budget, refit_every=self.refit_every, patterns=patterns,
            examples=self.examples, instruction_lag=self.instruction_lag,
            model_margin=self.model_margin, model_check=self.model_check,
            exploration=self.exploration, silent_training=self.silent_training,
            pi_ties=self.pi_ties,
        )  # fmt: skip

    def _validate(self) -> None:
        o = "SorterIFLearner"
        for name, lo, hi in (("alpha", 0.0, 1.0), ("epsilon", -1e-12, 1.0)):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and lo < v <= hi
            check_param(name, o, v, ok, f"a float in the range ({max(lo, 0):g}, {hi:g}]")
        self._controller().validate(o)

    # ------------------------------------------------------------------ fitting
    def fit(
        self,
        env: Any,
        n_episodes: int,
        *,
        instructor: SorterInstructor | None = None,
        noise: float = 0.0,
        starts: np.ndarray | None = None,
        env_seed: int | None = None,
        progress: Any = None,
        wrap_instructor: Any = None,
    ) -> SorterIFLearner:
        """Learn for ``n_episodes`` episodes of a Sorter env; return ``self``.

        Parameters
        ----------
        env : SorterEnv
            The domain (``gymnasium.make("instructrl/Sorter-v0")`` works too).
        n_episodes : int
            Episodes, the training period included.
        instructor : SorterInstructor, optional
            Who points (the optimal instructor by default).
        noise : float
            Probability that the instructor gives a wrong option (drawn by the learner's
            generator), on top of the instructor's own rule.
        starts : numpy.ndarray, optional
            Per-episode start vectors, e.g. :func:`domains.sorter.color_change_schedule`.
        env_seed : int, optional
            Seed of the env's ``reset``; derived from ``seed`` when None.
        progress : callable, optional
            Called with the number of episodes just finished.
        wrap_instructor : callable, optional
            Applied to the scheduled instructor before the loop, e.g. a human-like
            wrapper of :mod:`mlnlite.instruct.human_instructors` (``sorter-human``).
        """
        self._validate()
        base = env.unwrapped
        if not isinstance(base, SorterEnv):
            raise MLNValueError("SorterIFLearner runs on the Sorter domain (domains.sorter).")
        ok = isinstance(n_episodes, (int, np.integer)) and n_episodes >= 0
        check_param("n_episodes", "SorterIFLearner.fit", n_episodes, ok, "an int in [0, inf)")
        ok = isinstance(noise, (int, float)) and 0.0 <= noise < 1.0
        check_param("noise", "SorterIFLearner.fit", noise, ok, "a float in the range [0, 1)")
        from mlnlite.instruct.qlearning import SMDPQLearner

        inner = instructor if instructor is not None else OptimalInstructor(base)
        ss = np.random.SeedSequence(self.seed)
        if env_seed is None:
            env_seed = int(ss.generate_state(1)[0])
        st = np.full((1, 7), -1, dtype=np.int64) if starts is None else np.asarray(starts)
        st = st.astype(np.int64)
        if st.ndim != 2 or st.shape[0] == 0 or st.shape[1] != 7:
            raise MLNValueError(f"'starts' must be an (n, 7) int array. Got shape {st.shape}.")
        if st[:, 1:].max() >= base.n_colors:
            raise MLNValueError(
                f"'starts' use colour id {int(st[:, 1:].max())}, outside the env's palette "
                f"(n_colors={base.n_colors})."
            )
        patterns = start_patterns(base, None if starts is None else st)
        self.patterns_ = patterns
        # The instructor's own noise applies where the fit gives none.
        p = float(noise) if noise > 0.0 else float(getattr(inner, "noise", 0.0))
        budget = self.ask_budget if self.ask_threshold is not None else 0
        # The oracle's table lives in this instructor only; the core loop lets go of
        # it once its schedule (the training period, the asked budget) is over.
        scheduled = ScheduledPointing(inner, patterns, cutoff=self.n_train, ask_budget=budget,
                                      noise=p)  # fmt: skip
        if wrap_instructor is not None:
            scheduled = wrap_instructor(scheduled)
        ctl = self._controller(patterns)
        core = SMDPQLearner(
            alpha=self.alpha, epsilon=self.epsilon, q_init=self.q_init,
            var_decay=self.var_decay, seed=self.seed,
        )  # fmt: skip
        core.fit(base, int(n_episodes), starts=st, env_seed=env_seed, controller=ctl,
                 instructor=scheduled, progress=progress)  # fmt: skip
        del scheduled
        if self.models and ctl.mln_ is None and len(core.instructions_) > 0:
            ctl.fit_models(core)  # fewer episodes than the training period
        h = core.history_
        self.history_ = {k: h[k].copy() for k in ("return", "disc_return", "steps", "time")}
        self.history_["wrong"] = h["wrong"].copy()
        self.history_["sources"] = (
            np.column_stack([h[f"src_{s}"] for s in SOURCES])
            .astype(np.int64)
            .reshape(-1, len(SOURCES))
        )
        self.history_["confidence"] = np.column_stack(
            [h[f"conf_{m}"] for m in ("pi", "phi", "q")]
        ).reshape(-1, 3)
        self.learner_, self.controller_ = core, ctl
        self.mln_ = ctl.mln_
        self.refits_ = ctl.refits_
        self.q_, self.counts_ = core.q_, core.counts_
        self.q_mean_, self.q_var_ = core.q_mean_, core.q_var_
        self._index, self._meta = core._index, core._meta
        self._reduced = ctl.q_reduced_
        self.q_reduced_ = self._reduced[0]
        self.reliability_ = ctl.reliability_
        self.struck_off_ = ctl.struck_off_
        self._relational_q = (ctl._mi, ctl._qr)
        self._proj = core.projection_
        self._n_colors = base.n_colors
        ds = core.instructions_
        self.instructions_ = [
            Instruction(
                ins.source,
                ins.episode,
                ins.decision,
                ins.state,
                option=ins.option,
                projection=phi_reading(gesture_for_option(np.asarray(ins.state), ins.option)),
            )  # fmt: skip
            for ins in ds
            if ins.option is not None and ins.option >= 0  # a lag's unfiled rows: none
        ]
        self.n_asked_ = ctl.n_asked_
        return self

    # --------------------------------------------------------------- predicting
    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Return the plain Q-learner's ``Q(s, .)``."""
        key = self._proj.key(obs)
        r = self._index.get(key, -1)
        return np.full(8, float(self.q_init)) if r < 0 else self.q_[r].copy()

    def predict(self, obs: np.ndarray) -> int:
        """Return the option Algorithm 2 chooses at ``obs`` (no exploration: the greedy one)."""
        return int(self.decide(obs)[0])

    def decide(self, obs: np.ndarray, rng: np.random.Generator | None = None):
        """Return ``(option, source, confidences)`` of Algorithm 2 at ``obs``.

        ``source`` names the model that chose (``"pi"``, ``"phi"``, ``"q"``,
        ``"explore"``); ``confidences`` maps each model to its confidence.
        """
        from domains.sorter import relational_key

        if not hasattr(self, "q_"):
            raise MLNValueError("This SorterIFLearner is not fitted yet; call fit(env, n).")
        o = np.asarray(obs, dtype=np.int64)
        rng = rng if rng is not None else np.random.default_rng(0)
        key = self._proj.key(o)
        if key in self._index:
            row = self._index[key]
            q, qn, qm, qv = self.q_, self.counts_, self.q_mean_, self.q_var_
        else:
            row = 0
            q = np.full((1, 8), float(self.q_init))
            qn = np.zeros((1, 8), dtype=np.int64)
            qm, qv = q.copy(), np.zeros((1, 8))
        from mlnlite.instruct.sorter.controller import write_decision_options

        cfg = np.zeros(kn.CFG_SIZE)
        cfg[kn.C_EPS] = self.epsilon  # enters the Q-learner's confidence; not drawn below
        write_decision_options(cfg, self, self._n_colors)
        mi = qk.new_index()
        pi_tab, att_tab = np.zeros((1, 8)), np.zeros((1, 6))
        if self.mln_ is not None:
            pi_tab = self.mln_.predict_proba(o)[None, :]
            att_tab = self.mln_.predict_attend(o)[None, :]
            mi[int(relational_key(o))] = 0
        qp, qpn, qpmean, qpvar = self._reduced
        # The relational Q-learner's row of this state (model_check), as row 0.
        cmi, cqr = self._relational_q
        rk = int(relational_key(o))
        qr = cqr[cmi[rk]][None, :].copy() if rk in cmi else np.full((1, 8), float(self.q_init))
        confs = np.empty(3)
        a, src, _x = kn.decide(
            o,
            cfg,
            row,
            q,
            qn,
            qm,
            qv,
            qp,
            qpn,
            qpmean,
            qpvar,
            mi,
            pi_tab,
            att_tab,
            self.reliability_.copy(),
            rng,
            confs,
            self.struck_off_,
            qr,
        )
        if src == kn.EXPLORE:  # a decision here is greedy, not exploratory
            a, src = int(np.argmax(q[row])), kn.QLEARNER
        names = ("pi", "phi", "q")
        return int(a), SOURCES[src], {n: float(c) for n, c in zip(names, confs, strict=True)}


_FIT_CACHE: dict[tuple[Any, ...], SorterMLN] = {}


def cached_fit(
    states, opts, ents, prior_stddev, structure="learned", structure_options=None
) -> SorterMLN:
    """Fit (or reuse, within a process) the MLNs for one set of instructions.

    Experiment 1's runs all see the same six instructed episodes (one start, a
    deterministic instructor), so their models are identical: fitting and
    compiling them once per worker is the "cache by distinct ground state".
    """
    from mlnlite.instruct.sorter.mln_models import SEARCH_DEFAULTS

    structure_options = dict(structure_options or {})
    key = (
        prior_stddev,
        structure,
        tuple(sorted({**SEARCH_DEFAULTS, **structure_options}.items())),
        np.asarray(states, dtype=np.int64)[:, :COL].tobytes(),
        tuple(_canonical_colors(tuple(int(c) for c in s[COL:])) for s in states),
        tuple(opts),
        tuple(ents),
    )
    mln = _FIT_CACHE.get(key)
    if mln is None:
        if len(_FIT_CACHE) > 64:
            _FIT_CACHE.clear()
        mln = SorterMLN(
            prior_stddev=prior_stddev, structure=structure, structure_options=structure_options
        ).fit(states, opts, ents)
        _FIT_CACHE[key] = mln
    return mln
