"""Thesis Algorithm 2 (LearnWithInstructions), one implementation: a controller of the core loop.

``SMDPQLearner.fit(env, n, controller=Algorithm2(), instructor=...)`` runs it in
the framework's episode loop (:mod:`mlnlite.instruct.control`): the core
executes the instructions, keeps ``D_I`` and updates the plain Q-learner on
every executed option; this controller keeps the second Q table (the
Phi-model's reduced-space Q-learner, bound to the attended entity), learns the
MLN models from ``D_I`` when the training period ends (and refits them after
episodes with asked-for instructions), and chooses by confidence
(:mod:`mlnlite.instruct.sorter._kernels`). The same numba hooks run in the
compiled loop (the abstract Sorter: :class:`SorterIFLearner
<mlnlite.instruct.sorter.learner.SorterIFLearner>`, the experiments,
``sorter-main``) and in the Python loop (the robot's perceived states,
``robot/loop.py``, a person at a prompt), so both give the same decisions.

Its sources are ``instruction``, ``pi``, ``phi``, ``q``, ``explore`` (the core's
``model`` is pi plus Phi: ``history_["src_model"] = src_pi + src_phi``); its
per-episode outputs ``wrong`` (drops into a basket of another colour) and
``conf_pi``, ``conf_phi``, ``conf_q`` (the mean confidence per decision).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from domains.sorter import COL, SorterEnv, relational_key
from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.arbitration import late_attribution
from mlnlite.instruct.control import (
    EXPLORATION,
    INSTRUCTION,
    MODEL,
    Q_LEARNER,
    CompiledControl,
    KernelController,
)
from mlnlite.instruct.instructions import Instruction
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.confidence import CONF_CODE, CONFIDENCES
from mlnlite.instruct.sorter.gestures import gesture_for_option, phi_reading
from mlnlite.instruct.sorter.mln_models import (
    EXAMPLES,
    STRUCTURES,
    SorterMLN,
    agreement_examples,
)

MODEL_NAMES = ("pi", "phi")


class PointingInstructor:
    """A core instructor whose instructions are pointing gestures: both readings.

    Wraps any core instructor (e.g. ``OptimalInstructor(SorterPolicy(env).policy,
    zeta=1.0, cutoff=6, n_options=8)``) and adds to each of its pi readings the Phi
    reading of the same gesture (the pointed entity's features).
    """

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.name = getattr(inner, "name", "pointing")
        self.cutoff = getattr(inner, "cutoff", None)

    def exhausted(self, episode: int) -> bool:
        """As the inner instructor's (False when it does not say)."""
        done = getattr(self.inner, "exhausted", None)
        return bool(done(episode)) if done is not None else False

    def instruct(
        self,
        obs: np.ndarray,
        episode: int,
        decision: int,
        rng: np.random.Generator,
        asked: bool = False,
    ) -> Instruction | None:
        """Return the inner instruction with its Phi reading added, or None."""
        ins = self.inner.instruct(obs, episode, decision, rng, asked=asked)
        if ins is None or ins.option is None:
            return ins
        x = gesture_for_option(np.asarray(obs), int(ins.option))
        return Instruction(
            ins.source, ins.episode, ins.decision, ins.state, ins.option, phi_reading(x)
        )


def write_decision_options(cfg: np.ndarray, options: Any, n_colors: int) -> None:
    """Write Algorithm 2's arbitration options into the kernels' ``cfg`` vector.

    ``options`` has :class:`Algorithm2`'s attributes of those names (an
    ``Algorithm2``, or a ``SorterIFLearner`` deciding one state by itself): one
    mapping from options to slots for the run and for a single decision.
    """
    cfg[kn.C_TEMP], cfg[kn.C_SCALE] = options.temperature, options.scale
    cfg[kn.C_CONF] = CONF_CODE[options.confidence]
    cfg[kn.C_USE_PI] = float("pi" in options.models)
    cfg[kn.C_USE_PHI] = float("phi" in options.models)
    cfg[kn.C_NCOL] = n_colors
    cfg[kn.C_TIES] = float(options.ties == "models")
    cfg[kn.C_MARGIN] = float(options.model_margin == "distinct")
    cfg[kn.C_CHECK] = float(options.model_check == "failures")
    cfg[kn.C_EXPLORE] = float(options.exploration == "unendorsed")
    cfg[kn.C_PI_TIES] = float(options.pi_ties == "attention")


def _sorter_of(base: Any) -> SorterEnv:
    """Return the abstract Sorter behind an env (itself, or a robot env's ``abstract``)."""
    if isinstance(base, SorterEnv):
        return base
    abstract = getattr(base, "abstract", None)
    if isinstance(abstract, SorterEnv):
        return abstract
    raise MLNValueError(
        "Algorithm 2 runs on the Sorter: a domains.sorter.SorterEnv or an env with one as "
        f"'abstract' (the robot's). Got {type(base).__name__}."
    )


class Algorithm2(KernelController):
    """Thesis Algorithm 2 (see the module docstring).

    Parameters
    ----------
    n_train : int
        Instructed episodes; the MLN models are learned from ``D_I`` after them (thesis: 6).
    models : sequence of {"pi", "phi"}
        The instruction models that compete with the Q-learner: ``("pi", "phi")``
        is IF ("Pi+Phi+Q"), ``()`` SMDP-Q that obeys the training period's instructions.
    confidence : {"egreedy", "softmax", "calibrated"}
        How a candidate's confidence is measured (:mod:`mlnlite.instruct.sorter.confidence`);
        ``"egreedy"`` is eq. 4.1 of the thesis.
    temperature, scale : float
        Of the softmax and calibrated confidences.
    prior_stddev : float
        Prior of the MLN weights.
    structure : {"templates", "learned"}
        Where the MLNs' clauses come from (see :class:`SorterMLN`).
    ties : {"q", "models"}
        Who wins when confidences are equal: the Q-learner (then pi), or the
        instruction models (pi, then Phi; the Q-learner only when strictly more
        confident). The thesis does not say. Under eq. 4.1 it matters: a pi-model
        that gives two good options equal probability (two objects left to
        fetch) has confidence 0, and so has an epsilon-greedy Q-learner at any
        state where untried options tie at ``Q0 = 0``, so after few instructed
        episodes ``"q"`` hands those decisions to a Q-learner that picks at
        random among its untried options.
    ask_threshold : float, optional
        After the training period, ask for an instruction whenever every
        candidate's confidence is below this (None: never ask).
    ask_budget : int
        Most instructions asked for.
    refit_every : int
        Refit the MLNs once this many asked-for instructions are new (and when
        the budget is spent), before the next episode.
    patterns : sequence of colour patterns, optional
        The colourings the episodes can have: their states are compiled into
        the models' lookups at each fit (the compiled loop needs every state it
        can meet). None: the start patterns of a SorterEnv, and in the Python
        loop each new colouring as it is met (the robot's perceived colours).
    examples : {"all", "agreement"}
        Which instructions the MLNs are learned from: every one (the thesis), or
        those chosen by agreement at each relational key
        (:func:`~mlnlite.instruct.sorter.mln_models.agreement_examples`: the
        plurality, the teacher's error rate estimated from its self-agreement;
        beyond the thesis, for an inconsistent teacher).
    model_margin : {"eq4.1", "distinct"}
        The pi-model's confidence: eq. 4.1 (the thesis), or its margin over
        distinct probabilities (:func:`~mlnlite.instruct.sorter.confidence.margin_distinct`:
        options the model cannot tell apart count as one recommendation; ours).
    instruction_lag : int
        Decisions by which the learner takes its instructor to be late: each
        instruction is filed under the state of that earlier decision
        (:func:`mlnlite.instruct.arbitration.attribute_late`, the Transporter's
        rule); 0 (the thesis): where it arrives.
    model_check : {"none", "failures"}
        Whether the rewards overrule a model where its own choices failed:
        ``"none"`` (the thesis), or ``"failures"`` (ours, session 9; the
        default since session 10): after
        the training period, once a model's (pi's or Phi's) choice of an
        option at a state was punished (a reward below the plain action
        reward) or closed a cycle of the episode's states that no random
        choice was part of, the option is struck off at that relational key,
        and wherever it is at a model's top there a Q-learner over the
        relational key decides
        (:func:`~mlnlite.instruct.sorter._kernels.record_failure`,
        :func:`~mlnlite.instruct.sorter._kernels.struck_off`). Models that
        never fail are never overruled, so the decisions are unchanged.
    exploration : {"always", "unendorsed"}
        Where the Q-learner explores (epsilon) after the training period:
        wherever it decides (``"always"``, the thesis), or only where no
        instruction model names its greedy option (``"unendorsed"``, ours,
        session 10: where the pi-model's strict top or the Phi-model's is the
        Q-learner's strict maximum and not struck off, it acts greedily;
        :func:`~mlnlite.instruct.sorter._kernels.endorsed`).
    silent_training : {"q", "models"}
        Who decides where the teacher is silent in the training period: the
        Q-learner (``"q"``, the thesis, whose teacher speaks at every training
        decision), or Algorithm 2's arbitration with the models learned from
        the instructions so far (``"models"``, ours, session 10): after every
        training episode, once the teacher has been silent at a decision, the
        MLNs are refitted on ``D_I`` and decide as after training (an
        instruction, when given, is executed). A teacher who is never silent
        leaves the run as the thesis's.
    pi_ties : {"random", "attention"}
        How the pi-model chooses among options it gives its top probability:
        uniformly at random (``"random"``, the thesis), or among those the
        teacher would point at the entity the Phi-model's attention ranks
        highest (``"attention"``, ours, session 11: both models read the same
        gestures; :func:`~mlnlite.instruct.sorter._kernels.pi_choice_values`).
        Where the pi-model has a strict top, or the attention ties too, nothing changes.
    """

    name = "sorter-algorithm2"
    sources = kn.SOURCES
    source_kinds = (INSTRUCTION, MODEL, MODEL, Q_LEARNER, EXPLORATION)
    outputs = ("wrong", "conf_pi", "conf_phi", "conf_q")

    def __init__(
        self,
        *,
        n_train: int = 6,
        models: Sequence[str] = MODEL_NAMES,
        confidence: str = "egreedy",
        temperature: float = 5.0,
        scale: float = 10.0,
        prior_stddev: float = 100.0,
        structure: str = "learned",
        ties: str = "q",
        ask_threshold: float | None = None,
        ask_budget: int = 0,
        refit_every: int = 10,
        patterns: Sequence[Sequence[int]] | None = None,
        examples: str = "all",
        instruction_lag: int = 0,
        model_margin: str = "eq4.1",
        model_check: str = "failures",
        exploration: str = "always",
        silent_training: str = "q",
        pi_ties: str = "random",
    ) -> None:
        self.n_train = n_train
        self.models = tuple(models)
        self.confidence = confidence
        self.temperature = temperature
        self.scale = scale
        self.prior_stddev = prior_stddev
        self.structure = structure
        self.ties = ties
        self.ask_threshold = ask_threshold
        self.ask_budget = ask_budget
        self.refit_every = refit_every
        self.patterns = patterns
        self.examples = examples
        self.instruction_lag = instruction_lag
        self.model_margin = model_margin
        self.model_check = model_check
        self.exploration = exploration
        self.silent_training = silent_training
        self.pi_ties = pi_ties
        # Extra options of the structure search over the instructions, beside
        # mln_models.SEARCH_DEFAULTS (the robot turns the unlinked pairs off).
        self.structure_options: dict[str, Any] = {}
        self.validate()

    def validate(self, owner: str = "Algorithm2") -> None:
        """Check every parameter (a clear error naming the first bad one)."""
        o = owner
        ok = set(self.models) <= set(MODEL_NAMES) and len(set(self.models)) == len(self.models)
        check_param("models", o, self.models, ok, f"a subset of {MODEL_NAMES}")
        ok = self.confidence in CONFIDENCES
        check_param("confidence", o, self.confidence, ok, f"one of {CONFIDENCES}")
        ok = self.structure in STRUCTURES
        check_param("structure", o, self.structure, ok, f"one of {STRUCTURES}")
        check_param("ties", o, self.ties, self.ties in kn.TIES, f"one of {kn.TIES}")
        ok = isinstance(self.n_train, (int, np.integer)) and self.n_train >= 0
        check_param("n_train", o, self.n_train, ok, "an int in the range [0, inf)")
        ok = (not self.models) or self.n_train >= 1 or self.ask_threshold is not None
        check_param("n_train", o, self.n_train, ok, "at least 1 when models are learned")
        for name in ("temperature", "scale"):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and v > 0
            check_param(name, o, v, ok, "a float in the range (0, inf)")
        t = self.ask_threshold
        ok = t is None or (isinstance(t, (int, float)) and 0.0 <= t <= 1.0)
        check_param("ask_threshold", o, t, ok, "None or a float in the range [0, 1]")
        ok = isinstance(self.ask_budget, (int, np.integer)) and self.ask_budget >= 0
        check_param("ask_budget", o, self.ask_budget, ok, "an int in the range [0, inf)")
        ok = isinstance(self.refit_every, (int, np.integer)) and self.refit_every >= 1
        check_param("refit_every", o, self.refit_every, ok, "an int in the range [1, inf)")
        ok = self.model_margin in kn.MODEL_MARGINS
        check_param("model_margin", o, self.model_margin, ok, f"one of {kn.MODEL_MARGINS}")
        ok = self.model_check in kn.MODEL_CHECKS
        check_param("model_check", o, self.model_check, ok, f"one of {kn.MODEL_CHECKS}")
        ok = self.exploration in kn.EXPLORATIONS
        check_param("exploration", o, self.exploration, ok, f"one of {kn.EXPLORATIONS}")
        ok = self.silent_training in kn.SILENT_TRAINING
        check_param("silent_training", o, self.silent_training, ok,
                    f"one of {kn.SILENT_TRAINING}")  # fmt: skip
        ok = self.pi_ties in kn.PI_TIES
        check_param("pi_ties", o, self.pi_ties, ok, f"one of {kn.PI_TIES}")
        ok = self.examples in EXAMPLES
        check_param("examples", o, self.examples, ok, f"one of {EXAMPLES}")
        lag = self.instruction_lag
        ok = isinstance(lag, (int, np.integer)) and not isinstance(lag, bool) and lag >= 0
        check_param("instruction_lag", o, lag, ok, "an int in the range [0, inf)")

    # ------------------------------------------------------------ the learner's hooks
    def start(self, learner: Any, env: Any) -> None:
        """Forget the models, the reduced-space Q-learner and the reliabilities."""
        from mlnlite.instruct.sorter.learner import start_patterns

        self.validate()
        base = env.unwrapped
        sorter = _sorter_of(base)
        self._learner = learner
        nc = int(sorter.n_colors)
        red = 6 * 6 * 4 * nc * 2
        q0 = float(learner.q_init)
        qp, qpn = np.full((red, 8), q0), np.zeros((red, 8), dtype=np.int64)
        qpm, qpv = np.full((red, 8), q0), np.zeros((red, 8))
        self.reliability_ = np.zeros((2, 8, 2))
        self.mln_: SorterMLN | None = None
        self.refits_ = 0
        self._fitted_on = 0
        self._trained = False  # fitted after the training period (earlier fits: silent_training)
        if self.patterns is not None:
            self._patterns: list[tuple[int, ...]] = [tuple(p) for p in self.patterns]
        elif base is sorter:
            self._patterns = start_patterns(sorter, None)
        else:
            self._patterns = []  # the robot: compiled as perceived
        cfg = np.zeros(kn.CFG_SIZE)
        cfg[kn.C_EPS], cfg[kn.C_ALPHA] = learner.epsilon, learner.alpha
        cfg[kn.C_BETA], cfg[kn.C_QINIT] = learner.var_decay, q0
        write_decision_options(cfg, self, nc)
        cfg[kn.C_GAMMA] = float(getattr(base, "gamma", sorter.gamma))
        cfg[kn.C_ASK] = -1.0 if self.ask_threshold is None else float(self.ask_threshold)
        cfg[kn.C_MAXSTEPS] = sorter.kernels.max_steps
        cfg[kn.C_NTRAIN], cfg[kn.C_BUDGET] = self.n_train, self.ask_budget
        cfg[kn.C_REFIT] = float(bool(self.models) and self.ask_threshold is not None)
        cfg[kn.C_SILENT] = float(self.silent_training == "models")
        sc = np.zeros(kn.SCRATCH)
        sc[kn.S_PEND] = -1.0
        self._mi = qk.new_index()
        # Relational key -> bit mask of the options struck off there (model_check).
        self.struck_off_ = qk.new_index()
        self._trail = np.zeros((3, int(sorter.kernels.max_steps) + 1), dtype=np.int64)
        # The Q-learner over the relational key (model_check), one row per model row.
        self._qr = np.full((1, 8), q0)
        self._q0 = q0
        self._pi_tab, self._att_tab = np.zeros((1, 8)), np.zeros((1, 6))
        self._arrays = (cfg, qp, qpn, qpm, qpv, self.reliability_)
        self._sc, self._params = sc, sorter.kernels.params.astype(np.float64)
        self._nc = nc
        self._lag = late_attribution(int(self.instruction_lag), type(self).__name__, env)

    def compiled(self) -> CompiledControl:
        """Return the hooks and the arrays they share (see :mod:`.._kernels`)."""
        state = (*self._arrays, self._mi, self._pi_tab, self._att_tab, self._sc, self._params,
                 self._lag, self.struck_off_, self._trail, self._qr)  # fmt: skip
        return CompiledControl(kn.ask, kn._decide, kn.observe, state, kn.start, kn.end)

    def between_episodes(self, learner: Any, episode: int) -> None:
        """Learn the MLNs when the training period is over; refit after asked-for ones.

        With ``silent_training="models"`` also within the training period, once
        the teacher has been silent, from the instructions received so far.
        """
        if not self.models:
            return
        n = len(learner.instructions_)
        if episode < self.n_train:
            silent = self.silent_training == "models" and self._sc[kn.S_SILENT] > 0
            if episode > 0 and silent and n > self._fitted_on:
                self.fit_models(learner)
                self.refits_ += 1
            return
        asked = int(self._sc[kn.S_ASKED])
        if n > self._fitted_on and (
            not self._trained
            or n - self._fitted_on >= self.refit_every
            or asked >= self.ask_budget
        ):
            self.fit_models(learner)
            self.refits_ += 1
            self._trained = True
        elif n == 0:
            raise MLNValueError("No instructions were given: the MLN models cannot be learned.")

    def fit_models(self, learner: Any) -> None:
        """Learn the MLN models from ``learner.instructions_`` and compile their lookups."""
        from mlnlite.instruct.sorter.learner import cached_fit

        ds = learner.instructions_
        n = len(ds)
        # Rows a known lag could not file (no earlier decision) have no option.
        rows = [i for i in range(n) if int(ds.options[i]) >= 0]
        if self.examples == "agreement":
            st = [ds.states[i] for i in rows]
            keep, self.error_rate_ = agreement_examples(st, [int(ds.options[i]) for i in rows])
            rows = [rows[j] for j in keep]
        states = [ds.states[i].copy() for i in rows]
        opts = [int(ds.options[i]) for i in rows]
        ents = [gesture_for_option(s, a) for s, a in zip(states, opts, strict=True)]
        # One BLAS thread: the fits are thousands of tiny L-BFGS problems, and with
        # two OpenBLAS threads each iteration waits on the other thread (measured on
        # 2 busy cores: 2.8 ms per iteration, 11 of the structure search's 35 s; the
        # results are the same). The limit reaches only loaded libraries: load
        # scipy's BLAS first.
        import scipy.optimize  # noqa: F401

        with threadpool_limits(1):
            self.mln_ = cached_fit(
                states, opts, ents, self.prior_stddev, self.structure, self.structure_options
            )
            if self._patterns:
                self.mln_.compile(self._patterns)
        self._fitted_on = n
        self._refresh_tables()

    def _refresh_tables(self) -> None:
        assert self.mln_ is not None
        index, self._pi_tab, self._att_tab = self.mln_.tables()
        mi = qk.new_index()
        kn.fill_index(mi, np.fromiter(index, np.int64, len(index)),
                      np.fromiter(index.values(), np.int64, len(index)))  # fmt: skip
        # The relational Q-learner's rows follow the model rows: carry its values over.
        qr = np.full((max(1, len(self._pi_tab)), 8), self._q0)
        kn.carry_rows(self._mi, self._qr, mi, qr)
        self._mi, self._qr = mi, qr

    def _ensure_compiled(self, obs: np.ndarray) -> None:
        """Python loop: compile the models on a colouring not met before (the robot's)."""
        if self.mln_ is None or not self.models:
            return
        if int(relational_key(np.asarray(obs, dtype=np.int64))) in self._mi:
            return
        self.mln_.compile([tuple(int(c) for c in np.asarray(obs)[COL : COL + 6])])
        self._refresh_tables()

    def wants_instruction(self, d: Any) -> bool:
        """Call the ``ask`` hook (the models compiled on ``d.obs`` first)."""
        if d.episode >= self.n_train:
            self._ensure_compiled(d.obs)
        return super().wants_instruction(d)

    def choose(self, d: Any, instruction: Instruction | None) -> tuple[int, int]:
        """Call the ``decide`` hook (the models compiled on ``d.obs`` first)."""
        if d.episode >= self.n_train:
            self._ensure_compiled(d.obs)
        return super().choose(d, instruction)

    # ------------------------------------------------------------------ read-outs
    @property
    def n_asked_(self) -> int:
        """Instructions given on request so far."""
        return int(self._sc[kn.S_ASKED])

    @property
    def q_reduced_(self) -> tuple[np.ndarray, ...]:
        """The reduced-space Q-learner: values, counts, running means and variances."""
        return self._arrays[1:5]

    @property
    def model_sources_(self) -> list[list[int]]:
        """Per episode of the learner, decisions by instruction, pi, Phi, Q, exploration."""
        h = self._learner.history_
        cols = [h.get(f"src_{s}", np.zeros(0)) for s in kn.SOURCES]
        return np.column_stack(cols).astype(int).tolist() if len(cols[0]) else []
