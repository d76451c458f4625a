"""Algorithm 2 as a controller on the framework core (:mod:`mlnlite.instruct.control`).

``SMDPQLearner.fit(env, n, controller=Algorithm2(), instructor=PointingInstructor(...))``
runs thesis Algorithm 2 in the core's learner loop: the core executes the
instructions, keeps ``D_I`` and updates the plain Q-learner on every executed
option; this controller learns the MLN models from ``D_I`` at the first decision
after the instructed episodes, keeps the reduced-space Q-learner, and chooses by
confidence with the same compiled :func:`~mlnlite.instruct.sorter._kernels.decide`
as the fast :class:`~mlnlite.instruct.sorter.learner.SorterIFLearner`. It runs in
the core's Python loop (a few tens of microseconds per decision), which is what a
person or a robot instructing it needs; the experiments use the compiled learner.

The core has one source for "an instruction model chose"; ``model_sources_``
tells the pi-model from the Phi-model per episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from domains.sorter import COL
from mlnlite.errors import MLNValueError
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.control import EXPLORATION, INSTRUCTION, MODEL, Q_LEARNER, Controller
from mlnlite.instruct.instructions import Instruction
from mlnlite.instruct.sorter import _kernels as kn
from mlnlite.instruct.sorter.confidence import CONF_CODE
from mlnlite.instruct.sorter.gestures import deictic_key, gesture_for_option, phi_reading
from mlnlite.instruct.sorter.mln_models import SorterMLN

_SOURCE = {kn.PI: MODEL, kn.PHI: MODEL, kn.QLEARNER: Q_LEARNER, kn.EXPLORE: EXPLORATION}


class PointingInstructor:
    """A core instructor whose instructions are pointing gestures: both readings.

    Wraps any core instructor (e.g. ``OptimalInstructor(SorterPolicy(env).policy,
    zeta=1.0, cutoff=6, n_options=8)``) and adds to each of its pi readings the Phi
    reading of the same gesture (the pointed entity's features).
    """

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.name = getattr(inner, "name", "pointing")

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


class Algorithm2(Controller):
    """Thesis Algorithm 2 (see the module docstring).

    Parameters
    ----------
    n_train : int
        Episodes after which the MLN models are learned from ``D_I`` (thesis: 6).
    models : sequence of {"pi", "phi"}
        The instruction models that compete with the Q-learner.
    confidence : {"egreedy", "softmax", "calibrated"}
        See :mod:`mlnlite.instruct.sorter.confidence`.
    temperature, scale : float
        Of the softmax and calibrated confidences.
    prior_stddev : float
        Prior of the MLN weights.
    structure : {"templates", "learned"}
        Where the MLNs' clauses come from (see :class:`SorterMLN`).
    ties : {"q", "models"}
        Who wins when confidences are equal: the Q-learner (then pi; the
        compiled learner's rule), or the instruction models (pi, then Phi; the
        Q-learner only when strictly more confident). The thesis does not say.
        Under eq. 4.1 it matters: a pi-model that gives two good options equal
        probability (two objects left to fetch) has confidence 0, and so has an
        epsilon-greedy Q-learner at any state where untried options tie at
        ``Q0 = 0``, so after few instructed episodes ``"q"`` hands those
        decisions to a Q-learner that picks at random among its untried options.
    """

    name = "sorter-algorithm2"

    def __init__(
        self,
        *,
        n_train: int = 6,
        models: Sequence[str] = ("pi", "phi"),
        confidence: str = "egreedy",
        temperature: float = 5.0,
        scale: float = 10.0,
        prior_stddev: float = 100.0,
        structure: str = "templates",
        ties: str = "q",
    ) -> None:
        if ties not in kn.TIES:
            raise MLNValueError(f"'ties' must be one of {kn.TIES}. Got {ties!r} instead.")
        self.ties = ties
        self.n_train = n_train
        self.models = tuple(models)
        self.confidence = confidence
        self.temperature = temperature
        self.scale = scale
        self.prior_stddev = prior_stddev
        self.structure = structure

    def start(self, learner: Any, env: Any) -> None:
        """Forget the models and the reduced-space Q-learner."""
        base = env.unwrapped
        self._nc = int(base.n_colors)
        red = 6 * 6 * 4 * self._nc * 2
        self._qp = np.zeros((red, 8))
        self._qpn = np.zeros((red, 8), dtype=np.int64)
        self._qpm, self._qpv = np.zeros((red, 8)), np.zeros((red, 8))
        self._rel = np.zeros((2, 8, 2))
        self._pending: tuple[int, int, float, float] | None = None
        self._gamma = float(base.gamma)
        self.mln_: SorterMLN | None = None
        self._mi = qk.new_index()
        self.model_sources_: list[list[int]] = []
        cfg = np.zeros(kn.CFG_SIZE)
        cfg[kn.C_TEMP], cfg[kn.C_SCALE] = self.temperature, self.scale
        cfg[kn.C_CONF] = CONF_CODE[self.confidence]
        cfg[kn.C_USE_PI] = float("pi" in self.models)
        cfg[kn.C_USE_PHI] = float("phi" in self.models)
        cfg[kn.C_NCOL] = self._nc
        cfg[kn.C_TIES] = float(self.ties == "models")
        self._cfg = cfg

    def _fit(self, learner: Any) -> None:
        ds = learner.instructions_
        states = [np.asarray(i.state, dtype=np.int64) for i in ds if i.option is not None]
        opts = [int(i.option) for i in ds if i.option is not None]
        ents = [gesture_for_option(s, a) for s, a in zip(states, opts, strict=True)]
        self.mln_ = SorterMLN(prior_stddev=self.prior_stddev, structure=self.structure).fit(
            states, opts, ents
        )

    def _tables(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        assert self.mln_ is not None
        self.mln_.compile([tuple(int(c) for c in obs[COL : COL + 6])])  # no-op once compiled
        index, pi_tab, att_tab = self.mln_.tables()
        for k, r in index.items():
            if k not in self._mi:
                self._mi[k] = r
        return pi_tab, att_tab

    def _finish_pending(self, obs: np.ndarray, x: int) -> None:
        if self._pending is None:
            return
        k, a, r, g = self._pending
        target = r + g * float(self._qp[deictic_key(obs, x, self._nc)].max())
        qk.update(self._qp, self._qpn, self._qpm, self._qpv, k, a, target, 0.0, k, True,
                  float(self._alpha), float(self._beta))  # fmt: skip
        self._pending = None

    def choose(self, d: Any, instruction: Instruction | None) -> tuple[int, int]:
        """Execute an instruction, or let the most confident model choose."""
        obs = np.asarray(d.obs, dtype=np.int64)
        L = d.learner
        self._alpha, self._beta = L.alpha, L.var_decay
        while len(self.model_sources_) <= d.episode:
            self.model_sources_.append([0] * len(kn.SOURCES))
        if instruction is not None and instruction.option is not None:
            a, src, x = int(instruction.option), kn.INSTRUCTION, -1
        elif self.models and d.episode < self.n_train:
            a, src = qk.select(L.q_, d.row, float(L.epsilon), d.rng), kn.QLEARNER
            x = -1
        else:
            if self.models and self.mln_ is None:
                self._fit(L)
            pi_tab, att_tab = (
                self._tables(obs) if self.models else (np.zeros((1, 8)), np.zeros((1, 6)))
            )
            self._cfg[kn.C_EPS] = float(L.epsilon)
            confs = np.empty(3)
            a, src, x = kn.decide(
                obs, self._cfg, d.row, L.q_, L.counts_, L.q_mean_, L.q_var_, self._qp,
                self._qpn, self._qpm, self._qpv, self._mi, pi_tab, att_tab, self._rel, d.rng,
                confs,
            )  # fmt: skip
        if x < 0:
            x = gesture_for_option(obs, int(a))
        self._finish_pending(obs, x)
        self._bind = x
        self.model_sources_[d.episode][src] += 1
        return int(a), INSTRUCTION if src == kn.INSTRUCTION else _SOURCE[int(src)]

    def observe(
        self,
        d: Any,
        option: int,
        source: int,
        reward: float,
        tau: int,
        next_obs: np.ndarray,
        terminal: bool,
    ) -> None:
        """Update the reduced-space Q-learner bound to this decision's entity."""
        obs = np.asarray(d.obs, dtype=np.int64)
        k = deictic_key(obs, self._bind, self._nc)
        g = self._gamma**tau
        if terminal:
            qk.update(self._qp, self._qpn, self._qpm, self._qpv, k, option, float(reward), 0.0,
                      k, True, float(self._alpha), float(self._beta))  # fmt: skip
            self._pending = None
        else:
            self._pending = (k, option, float(reward), g)
