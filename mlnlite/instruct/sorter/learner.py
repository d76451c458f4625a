"""Algorithm 2 of the thesis (LearnWithInstructions) on the Sorter, fit/predict style.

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
(:func:`~mlnlite.instruct.sorter.gestures.deictic_key`); the Phi-model's action
policy is their mixture ``sum_x P(x | s) pi_Q'(. | rho_x(s))``, and the Q-learner
in the reduced space is bound to ``argmax_x P(x | s)`` (thesis 4.2.1: the lifted
action is the same action). Beyond the thesis: ``ask_threshold`` makes the
learner ask for an instruction whenever every model's confidence is below it
(up to ``ask_budget`` times), refitting the MLNs after each such episode.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from domains.solvers.sorter import _canonical_colors
from domains.sorter import COL, N_OBS, SorterEnv, has_solution
from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.instructions import Instruction
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.confidence import CONF_CODE, CONFIDENCES
from mlnlite.instruct.sorter.gestures import phi_reading, pi_reading
from mlnlite.instruct.sorter.instructors import OptimalInstructor, SorterInstructor
from mlnlite.instruct.sorter.mln_models import STRUCTURES, SorterMLN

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
        pats = {
            _canonical_colors(c)
            for c in itertools.product(range(env.draw_colors), repeat=6)
            if has_solution(c)
        }
        return sorted(pats)
    return [_canonical_colors(env.start_colors)]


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
        structure: str = "templates",
        refit_every: int = 10,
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
        self.seed = seed

    def _validate(self) -> None:
        o = "SorterIFLearner"
        ok = set(self.models) <= set(MODEL_NAMES) and len(set(self.models)) == len(self.models)
        check_param("models", o, self.models, ok, f"a subset of {MODEL_NAMES}")
        ok = self.confidence in CONFIDENCES
        check_param("confidence", o, self.confidence, ok, f"one of {CONFIDENCES}")
        ok = self.structure in STRUCTURES
        check_param("structure", o, self.structure, ok, f"one of {STRUCTURES}")
        ok = isinstance(self.n_train, int) and self.n_train >= 0
        check_param("n_train", o, self.n_train, ok, "an int in the range [0, inf)")
        ok = (not self.models) or self.n_train >= 1 or self.ask_threshold is not None
        check_param("n_train", o, self.n_train, ok, "at least 1 when models are learned")
        for name, lo, hi in (("alpha", 0.0, 1.0), ("epsilon", -1e-12, 1.0)):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and lo < v <= hi
            check_param(name, o, v, ok, f"a float in the range ({max(lo, 0):g}, {hi:g}]")
        for name in ("temperature", "scale"):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and v > 0
            check_param(name, o, v, ok, "a float in the range (0, inf)")
        t = self.ask_threshold
        ok = t is None or (isinstance(t, (int, float)) and 0.0 <= t <= 1.0)
        check_param("ask_threshold", o, t, ok, "None or a float in the range [0, 1]")
        ok = isinstance(self.ask_budget, int) and self.ask_budget >= 0
        check_param("ask_budget", o, self.ask_budget, ok, "an int in the range [0, inf)")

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
        """
        self._validate()
        base = env.unwrapped
        if not isinstance(base, SorterEnv):
            raise MLNValueError("SorterIFLearner runs on the Sorter domain (domains.sorter).")
        ok = isinstance(n_episodes, (int, np.integer)) and n_episodes >= 0
        check_param("n_episodes", "SorterIFLearner.fit", n_episodes, ok, "an int in [0, inf)")
        ok = isinstance(noise, (int, float)) and 0.0 <= noise < 1.0
        check_param("noise", "SorterIFLearner.fit", noise, ok, "a float in the range [0, 1)")
        instructor = instructor if instructor is not None else OptimalInstructor(base)
        ss = np.random.SeedSequence(self.seed)
        rng = np.random.default_rng(ss.spawn(1)[0])
        if env_seed is None:
            env_seed = int(ss.generate_state(1)[0])
        base.reset(seed=env_seed)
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
        ii, ins_opt, ins_ent = instructor.table(patterns)
        self._instructor_name = instructor.name
        kern = base.kernels
        proj = base.projection()
        cfg = np.zeros(kn.CFG_SIZE)
        cfg[kn.C_EPS], cfg[kn.C_ALPHA], cfg[kn.C_BETA] = self.epsilon, self.alpha, self.var_decay
        cfg[kn.C_TEMP], cfg[kn.C_SCALE], cfg[kn.C_QINIT] = self.temperature, self.scale, self.q_init
        cfg[kn.C_GAMMA], cfg[kn.C_NOISE] = kern.gamma, noise
        cfg[kn.C_ASK] = -1.0 if self.ask_threshold is None else self.ask_threshold
        cfg[kn.C_CONF] = CONF_CODE[self.confidence]
        cfg[kn.C_USE_PI] = float("pi" in self.models)
        cfg[kn.C_USE_PHI] = float("phi" in self.models)
        cfg[kn.C_NCOL], cfg[kn.C_MAXSTEPS] = base.n_colors, kern.max_steps
        cfg[kn.C_NTRAIN], cfg[kn.C_BUDGET] = self.n_train, self.ask_budget
        cfg[kn.C_REFIT] = float(bool(self.models) and self.ask_threshold is not None)
        index = qk.new_index()
        cap = 4096
        keys = np.zeros(cap, dtype=np.int64)
        meta = np.zeros(1, dtype=np.int64)
        q = np.full((cap, 8), float(self.q_init))
        qn = np.zeros((cap, 8), dtype=np.int64)
        qmean, qvar = np.full((cap, 8), float(self.q_init)), np.zeros((cap, 8))
        red = 6 * 6 * 4 * base.n_colors * 2
        qp = np.full((red, 8), float(self.q_init))
        qpn = np.zeros((red, 8), dtype=np.int64)
        qpmean, qpvar = np.full((red, 8), float(self.q_init)), np.zeros((red, 8))
        rel = np.zeros((2, 8, 2))
        n_buf = self.n_train * kern.max_steps + self.ask_budget
        buf_state = np.zeros((max(n_buf, 1), N_OBS), dtype=np.int64)
        buf_ent = np.zeros(max(n_buf, 1), dtype=np.int64)
        buf_ep = np.zeros((max(n_buf, 1), 2), dtype=np.int64)  # episode, decision
        buf_meta = np.zeros(2, dtype=np.int64)
        out = {k: np.zeros(n_episodes) for k in ("return", "disc_return", "steps", "time", "wrong")}
        out_src = np.zeros((n_episodes, len(SOURCES)), dtype=np.int64)
        out_conf = np.zeros((n_episodes, 3))
        self.mln_ = None
        mi = qk.new_index()
        pi_tab, att_tab = np.zeros((1, 8)), np.zeros((1, 6))
        self.refits_ = 0
        fitted_on = 0
        ep = 0
        while ep < n_episodes:
            stop = n_episodes
            if self.models and ep < self.n_train:
                stop = min(n_episodes, self.n_train)
            elif self.models and buf_meta[0] > fitted_on and (
                fitted_on == 0
                or buf_meta[0] - fitted_on >= self.refit_every
                or buf_meta[1] >= self.ask_budget
            ):
                mi, pi_tab, att_tab = self._fit_models(buf_state, buf_ent, buf_meta, patterns)
                fitted_on = int(buf_meta[0])
                self.refits_ += 1
            elif self.models and buf_meta[0] == 0:
                raise MLNValueError("No instructions were given: the MLN models cannot be learned.")
            nxt = kn.run_if_episodes(
                kern.params,
                st,
                base._state,
                base.np_random,
                rng,
                cfg,
                proj.columns,
                proj.multipliers,
                index,
                keys,
                meta,
                q,
                qn,
                qmean,
                qvar,
                qp,
                qpn,
                qpmean,
                qpvar,
                mi,
                pi_tab,
                att_tab,
                rel,
                ii,
                ins_opt,
                ins_ent,
                buf_state,
                buf_ent,
                buf_ep,
                buf_meta,
                ep,
                stop,
                out["return"],
                out["disc_return"],
                out["steps"],
                out["time"],
                out["wrong"],
                out_src,
                out_conf,
            )
            if nxt == ep or meta[0] + kern.max_steps + 1 > q.shape[0]:
                cap2 = 2 * q.shape[0] + kern.max_steps
                grow = cap2 - q.shape[0]
                keys = np.concatenate([keys, np.zeros(grow, dtype=np.int64)])
                q = np.concatenate([q, np.full((grow, 8), float(self.q_init))])
                qn = np.concatenate([qn, np.zeros((grow, 8), dtype=np.int64)])
                qmean = np.concatenate([qmean, np.full((grow, 8), float(self.q_init))])
                qvar = np.concatenate([qvar, np.zeros((grow, 8))])
            if progress is not None and nxt > ep:
                progress(nxt - ep)
            ep = nxt
        if self.models and self.mln_ is None and buf_meta[0] > 0:
            self._fit_models(buf_state, buf_ent, buf_meta, patterns)
        base._done = True
        self.history_ = dict(out)
        self.history_["sources"] = out_src
        self.history_["confidence"] = out_conf
        self.q_, self.counts_, self._index, self._meta = q, qn, index, meta
        self.q_mean_, self.q_var_ = qmean, qvar
        self.q_reduced_ = qp
        self._reduced = (qp, qpn, qpmean, qpvar)
        self.reliability_ = rel
        self._proj = proj
        self._n_colors = base.n_colors
        n = int(buf_meta[0])
        self.instructions_ = [
            Instruction(
                self._instructor_name,
                int(buf_ep[i, 0]),
                int(buf_ep[i, 1]),
                tuple(buf_state[i].tolist()),
                option=pi_reading(buf_state[i], int(buf_ent[i])),
                projection=phi_reading(int(buf_ent[i])),
            )
            for i in range(n)
        ]
        self.n_asked_ = int(buf_meta[1])
        return self

    def _fit_models(self, buf_state, buf_ent, buf_meta, patterns):
        from domains.sorter import BOTAT, DROP, PICKUP

        n = int(buf_meta[0])
        states = [buf_state[i] for i in range(n)]
        ents = [int(buf_ent[i]) for i in range(n)]
        opts = [
            (PICKUP if e < 3 else DROP) if int(s[BOTAT]) == e else 2 + e
            for s, e in zip(states, ents, strict=True)
        ]
        mln = _cached_fit(states, opts, ents, self.prior_stddev, self.structure)
        mln.compile(patterns)
        self.mln_ = mln
        index, pi_tab, att_tab = mln.tables()
        mi = qk.new_index()
        for k, r in index.items():
            mi[k] = r
        return mi, pi_tab, att_tab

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
        cfg = np.zeros(kn.CFG_SIZE)
        cfg[kn.C_EPS] = self.epsilon  # enters the Q-learner's confidence; not drawn below
        cfg[kn.C_TEMP], cfg[kn.C_SCALE] = self.temperature, self.scale
        cfg[kn.C_CONF] = CONF_CODE[self.confidence]
        cfg[kn.C_USE_PI] = float("pi" in self.models)
        cfg[kn.C_USE_PHI] = float("phi" in self.models)
        cfg[kn.C_NCOL] = self._n_colors
        mi = qk.new_index()
        pi_tab, att_tab = np.zeros((1, 8)), np.zeros((1, 6))
        if self.mln_ is not None:
            pi_tab = self.mln_.predict_proba(o)[None, :]
            att_tab = self.mln_.predict_attend(o)[None, :]
            mi[int(relational_key(o))] = 0
        qp, qpn, qpmean, qpvar = self._reduced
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
        )
        if src == kn.EXPLORE:  # a decision here is greedy, not exploratory
            a, src = int(np.argmax(q[row])), kn.QLEARNER
        names = ("pi", "phi", "q")
        return int(a), SOURCES[src], {n: float(c) for n, c in zip(names, confs, strict=True)}


_FIT_CACHE: dict[tuple[Any, ...], SorterMLN] = {}


def _cached_fit(states, opts, ents, prior_stddev, structure="templates") -> SorterMLN:
    """Fit (or reuse, within a process) the MLNs for one set of instructions.

    Experiment 1's runs all see the same six instructed episodes (one start, a
    deterministic instructor), so their models are identical: fitting and
    compiling them once per worker is the "cache by distinct ground state".
    """
    key = (
        prior_stddev,
        structure,
        np.asarray(states, dtype=np.int64)[:, :COL].tobytes(),
        tuple(_canonical_colors(tuple(int(c) for c in s[COL:])) for s in states),
        tuple(opts),
        tuple(ents),
    )
    mln = _FIT_CACHE.get(key)
    if mln is None:
        if len(_FIT_CACHE) > 64:
            _FIT_CACHE.clear()
        mln = SorterMLN(prior_stddev=prior_stddev, structure=structure).fit(states, opts, ents)
        _FIT_CACHE[key] = mln
    return mln
