"""Tabular SMDP Q-learning (Bradtke and Duff 1994; thesis eq. 2.2) with epsilon-greedy.

``Q(s, o) <- (1 - alpha) Q(s, o) + alpha [R + gamma**tau max_o' Q(s', o')]``, where
``R`` is the discounted reward an option collected and ``tau`` its duration
(``info["tau"]``). States are projected (``rho_D'``, thesis 2.3) before they index
the table, so a learner can work on a subset of the features.

On the thesis's domains (:mod:`domains`) whole episodes run in compiled kernels
that call the domain's own dynamics with the env's own random generator: the
result is exactly what stepping the Gymnasium env would give, without a Python
object per step. Any other env with hashable observations runs through
``env.step`` with the same update rule.

Per-decision control (:mod:`mlnlite.instruct.control`): ``fit(env, n,
controller=..., instructor=...)`` lets a controller choose the option at every
decision point and an instructor give instructions, which the learner keeps in
``instructions_`` (``D_I``). Q is updated on every executed option, whoever
chose it. A compiled controller with a compiled (or no) instructor runs in the
compiled loop; anything else in the Python loop, with identical results.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numba.typed import Dict

from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.control import (
    SOURCES,
    Controller,
    Decision,
    FollowInstructions,
    KernelController,
)
from mlnlite.instruct.instructions import InstructionSet

History = dict[str, np.ndarray]
HISTORY_KEYS = (
    "return",
    "disc_return",
    "steps",
    "time",
    *(f"src_{s}" for s in SOURCES),
    "requests",
    "instructions",
)


def _blank(arrays: tuple[Any, ...]) -> tuple[Any, ...]:
    """Return empty arrays (and maps) of the same types: an instructor's state, emptied."""
    out: list[Any] = []
    for a in arrays:
        if isinstance(a, np.ndarray):
            out.append(np.zeros((0,) * a.ndim, dtype=a.dtype))
        elif isinstance(a, Dict):
            t = a._dict_type
            out.append(Dict.empty(key_type=t.key_type, value_type=t.value_type))
        else:
            out.append(a)
    return tuple(out)


def _is_kernel_env(env: Any) -> bool:
    return hasattr(env, "kernels") and hasattr(env, "feature_space")


class SMDPQLearner:
    """Tabular SMDP Q-learner with epsilon-greedy exploration.

    Parameters
    ----------
    alpha : float
        Learning rate in (0, 1] (thesis 3.5.3: 0.1).
    epsilon : float
        Exploration probability in [0, 1] (thesis 3.5.3: 0.07).
    projection : sequence of str, optional
        Feature names ``D'`` the learner sees (all features when None).
    q_init : float
        Initial value of every ``Q(s, o)``.
    var_decay : float
        Rate in (0, 1] of the exponentially weighted running mean and variance of
        each ``Q(s, o)`` estimate (the Q-learner's confidence, thesis 3.5.2).
    seed : int, optional
        Seeds the env (``reset(seed=seed)`` at the start of :meth:`fit`) and,
        independently, the learner's exploration.

    Attributes
    ----------
    q_ : numpy.ndarray
        ``Q`` values, one row per state met (``n_states_`` rows are in use).
    counts_ : numpy.ndarray
        Updates of every ``(state, option)``.
    q_mean_, q_var_ : numpy.ndarray
        Running mean and variance of every estimate.
    history_ : dict of numpy.ndarray
        Per episode: ``return`` (sum of option rewards), ``disc_return``
        (discounted from the start), ``steps`` (options), ``time`` (sum of tau),
        decisions by source (``src_instruction``, ``src_model``, ``src_q``,
        ``src_explore``), ``requests`` (for help) and ``instructions`` (given).
    instructions_ : InstructionSet
        Every instruction the learner got (``D_I``), in order.
    controller_ : Controller
        The controller of the last :meth:`fit`.
    """

    def __init__(
        self,
        *,
        alpha: float = 0.1,
        epsilon: float = 0.07,
        projection: Sequence[str] | None = None,
        q_init: float = 0.0,
        var_decay: float = 0.1,
        seed: int | None = None,
    ) -> None:
        self.alpha = alpha
        self.epsilon = epsilon
        self.projection = projection
        self.q_init = q_init
        self.var_decay = var_decay
        self.seed = seed

    def _validate(self) -> None:
        o = "SMDPQLearner"
        ok = isinstance(self.alpha, (int, float)) and 0.0 < self.alpha <= 1.0
        check_param("alpha", o, self.alpha, ok, "a float in the range (0, 1]")
        ok = isinstance(self.epsilon, (int, float)) and 0.0 <= self.epsilon <= 1.0
        check_param("epsilon", o, self.epsilon, ok, "a float in the range [0, 1]")
        ok = isinstance(self.var_decay, (int, float)) and 0.0 < self.var_decay <= 1.0
        check_param("var_decay", o, self.var_decay, ok, "a float in the range (0, 1]")
        ok = isinstance(self.q_init, (int, float)) and np.isfinite(self.q_init)
        check_param("q_init", o, self.q_init, ok, "a finite float")
        ok = self.seed is None or (isinstance(self.seed, (int, np.integer)) and self.seed >= 0)
        check_param("seed", o, self.seed, ok, "None or an int in the range [0, inf)")

    # ------------------------------------------------------------------ fitting
    def fit(
        self,
        env: Any,
        n_episodes: int,
        *,
        starts: np.ndarray | None = None,
        progress: Callable[[int], None] | None = None,
        compiled: bool = True,
        env_seed: int | None = None,
        controller: Controller | None = None,
        instructor: Any = None,
    ) -> SMDPQLearner:
        """Learn from scratch for ``n_episodes`` episodes of ``env``.

        Parameters
        ----------
        env : gymnasium.Env
            One of the thesis's domains (fast path) or any env with a ``Discrete``
            action space, hashable observations and ``info["tau"]`` (1 if absent).
        n_episodes : int
            Episodes to run.
        starts : numpy.ndarray, optional
            Per-episode start vectors of a domain's kernel (row ``ep % len``),
            e.g. :func:`domains.sorter.color_change_schedule`.
        progress : callable, optional
            Called with the number of episodes just finished, in chunks.
        compiled : bool
            Use the compiled kernels when the env has them (False forces
            ``env.step``; both give identical results).
        env_seed : int, optional
            Seed of the env's ``reset``; derived from ``seed`` when None (an
            experiment passes one per run so that its learners meet the same worlds).
        controller : Controller, optional
            Chooses the option at each decision point
            (:mod:`mlnlite.instruct.control`); the default,
            :class:`~mlnlite.instruct.control.FollowInstructions`, is
            epsilon-greedy SMDP-Q that executes the instructions it is given.
        instructor : Instructor, optional
            Gives instructions (:mod:`mlnlite.instruct.instructors`); none when None.

        Returns
        -------
        SMDPQLearner
            ``self``.
        """
        self._validate()
        base = env.unwrapped
        self._setup(base)
        ss = np.random.SeedSequence(self.seed)
        self._rng = np.random.default_rng(ss.spawn(1)[0])
        # The instructor draws from its own stream, so that its draws never shift
        # the learner's exploration.
        self._irng = np.random.default_rng(ss.spawn(1)[0])
        if env_seed is None:
            env_seed = int(ss.generate_state(1)[0])
        self.controller_ = controller if controller is not None else FollowInstructions()
        self.instructor_ = instructor
        self._instructor_name = (
            None if instructor is None else getattr(instructor, "name", "instructor")
        )
        self.controller_.start(self, env)
        return self._run(env, n_episodes, starts, progress, compiled, env_seed)

    def partial_fit(
        self,
        env: Any,
        n_episodes: int,
        *,
        starts: np.ndarray | None = None,
        progress: Callable[[int], None] | None = None,
        compiled: bool = True,
    ) -> SMDPQLearner:
        """Continue for ``n_episodes`` more episodes (same controller and instructor; no reseed).

        Episode indices continue, so an instructor's cut-off counts every episode.
        """
        if not hasattr(self, "q_"):
            return self.fit(env, n_episodes, starts=starts, progress=progress, compiled=compiled)
        return self._run(env, n_episodes, starts, progress, compiled, None)

    def _setup(self, base: Any) -> None:
        n_act = getattr(base.action_space, "n", None)
        if n_act is None:
            raise MLNValueError("SMDPQLearner needs a Discrete action space (the options).")
        self.n_actions_ = int(n_act)
        self.gamma_ = float(getattr(base, "gamma", 1.0))
        if _is_kernel_env(base):
            self.projection_ = base.projection(self.projection)
            self._cols, self._mult = self.projection_.columns, self.projection_.multipliers
        else:
            if self.projection is not None:
                raise MLNValueError("A projection needs an env with named features (domains/).")
            self.projection_ = None
        self._index = qk.new_index()
        self._pyindex: dict[Any, int] = {}
        self._meta = np.zeros(1, dtype=np.int64)
        self._alloc(1024)
        self.history_ = {k: np.zeros(0) for k in HISTORY_KEYS}
        n_obs = getattr(base.observation_space, "shape", None)
        self._n_obs = int(n_obs[0]) if n_obs else 1
        self.instructions_ = InstructionSet(self._n_obs)
        if _is_kernel_env(base):
            full = base.projection(None)
            self._fcols, self._fmult = full.columns, full.multipliers
        else:
            self._fcols = self._fmult = None

    def _alloc(self, cap: int) -> None:
        old = getattr(self, "q_", None)
        a = self.n_actions_
        q, n = np.full((cap, a), float(self.q_init)), np.zeros((cap, a), dtype=np.int64)
        mean, var = np.full((cap, a), float(self.q_init)), np.zeros((cap, a))
        keys = np.zeros(cap, dtype=np.int64)
        if old is not None:
            m = old.shape[0]
            q[:m], n[:m], mean[:m], var[:m] = self.q_, self.counts_, self.q_mean_, self.q_var_
            keys[:m] = self._keys
        self.q_, self.counts_, self.q_mean_, self.q_var_, self._keys = q, n, mean, var, keys

    def _run(
        self,
        env: Any,
        n_episodes: int,
        starts: np.ndarray | None,
        progress: Callable[[int], None] | None,
        compiled: bool,
        env_seed: int | None,
    ) -> SMDPQLearner:
        ok = isinstance(n_episodes, (int, np.integer)) and n_episodes >= 0
        check_param(
            "n_episodes", "SMDPQLearner.fit", n_episodes, ok, "an int in the range [0, inf)"
        )
        base = env.unwrapped
        out = {k: np.zeros(n_episodes) for k in HISTORY_KEYS}
        self._ep_off = int(self.history_["return"].shape[0])
        ins_k = self._compiled_instructor(base)
        if (
            _is_kernel_env(base)
            and compiled
            and isinstance(self.controller_, KernelController)
            and ins_k is not None
        ):
            self._run_compiled(base, n_episodes, starts, progress, env_seed, out, ins_k)
            if self._instructor_name is not None:
                self.instructions_.label_compiled(self._instructor_name)
        else:
            if starts is not None:
                raise MLNValueError("'starts' needs a domain env run by the compiled kernels.")
            self._run_python(env, n_episodes, progress, env_seed, out)
        self._instructor_done(self._ep_off + n_episodes)  # let go of a spent instructor
        out["instructions"] = self.instructions_.per_episode(self._ep_off + n_episodes)[
            self._ep_off :
        ].astype(np.float64)
        self.history_ = {
            k: np.concatenate([self.history_.get(k, np.zeros(0)), v]) for k, v in out.items()
        }
        return self

    def _compiled_instructor(self, base: Any) -> tuple[Any, tuple[np.ndarray, ...]] | None:
        if self.instructor_ is None:
            return qk.no_instruct, (np.zeros(1, dtype=np.int64),)
        make = getattr(self.instructor_, "compiled", None)
        if make is None or not _is_kernel_env(base):
            return None
        return make(base.feature_space)

    def _run_compiled(
        self,
        base: Any,
        n_ep: int,
        starts: np.ndarray | None,
        progress: Any,
        env_seed: Any,
        out: History,
        ins_k: tuple[Any, tuple[np.ndarray, ...]],
    ) -> None:
        kern = base.kernels
        if env_seed is not None:
            base.reset(seed=env_seed)  # seeds np_random and draws what the world keeps
        st = (
            np.full((1, 1), -1, dtype=np.int64)
            if starts is None
            else np.asarray(starts, dtype=np.int64)
        )
        if st.ndim != 2 or st.shape[0] == 0:
            raise MLNValueError(
                f"'starts' must be a non-empty 2-D int array. Got shape {st.shape} instead."
            )
        ctl_py = self.controller_
        src = np.zeros((n_ep, len(ctl_py.sources)), dtype=np.int64)
        req = np.zeros(n_ep, dtype=np.int64)
        ctl_out = np.zeros((n_ep, max(1, len(ctl_py.outputs))))
        ds = self.instructions_
        envs = qk.EnvArrays(kern.params, st, base._state, base.np_random)
        proj = qk.Projections(self._cols, self._mult, self._fcols, self._fmult)
        outs = qk.Outputs(out["return"], out["disc_return"], out["steps"], out["time"], src, req,
                          ctl_out)  # fmt: skip
        chunk = max(1, min(n_ep, 2000))
        ep, first_reset = 0, env_seed is None or starts is not None
        while ep < n_ep:
            stop = min(n_ep, ep + chunk, self._schedule_break(ep))
            ctl_py.between_episodes(self, self._ep_off + ep)
            consult = not self._instructor_done(self._ep_off + ep)
            if not consult:
                # Same kernel types (no recompilation), none of the oracle's arrays.
                ins_k = (ins_k[0], _blank(ins_k[1]))
            ctl = ctl_py.compiled()
            ds.reserve(kern.max_steps + 1)
            tab = qk.QTable(self._index, self._keys, self._meta, self.q_, self.counts_,
                            self.q_mean_, self.q_var_)  # fmt: skip
            cfg = qk.LoopConfig(
                float(self.alpha), float(self.epsilon), float(self.var_decay), self.gamma_,
                float(self.q_init), int(kern.max_steps), first_reset, consult, ep, stop,
                self._ep_off,
            )  # fmt: skip
            dsa = qk.Dataset(ds.episodes, ds.decisions, ds.options, ds.states, ds.meta)
            hooks = qk.LoopHooks(kern.reset, kern.step, ctl.ask, ctl.decide, ctl.observe,
                                 ctl.start, ctl.end, ctl.row, ctl.next_row, ins_k[0])  # fmt: skip
            nxt = qk.run_loop(
                hooks, ctl.state, ins_k[1], envs, tab, proj, cfg, self._rng, self._irng, dsa, outs
            )
            if nxt == ep:
                if self._meta[0] + kern.max_steps + 1 > self.q_.shape[0]:
                    self._alloc(2 * self.q_.shape[0] + kern.max_steps)
                ds.reserve(max(ds.capacity, kern.max_steps + 1))
            first_reset = True
            if progress is not None and nxt > ep:
                progress(nxt - ep)
            ep = nxt
        self._finish_sources(out, src, ctl_out)
        out["requests"] = req.astype(np.float64)
        base._done = True  # the kernels ran the env past any episode it knew of

    def _schedule_break(self, ep: int) -> int:
        """Return where a chunk must end so that the instructor is dropped at its cut-off."""
        cut = getattr(self.instructor_, "cutoff", None)
        if cut is None or self._ep_off + ep >= cut:
            return 1 << 62
        return int(cut) - self._ep_off

    def _instructor_done(self, episode: int) -> bool:
        """Release the instructor once it can answer nothing more; True when there is none.

        The oracle is out of reach after its schedule (issue 23, item 4).
        """
        ins = self.instructor_
        if ins is None:
            return True
        done = getattr(ins, "exhausted", None)
        if done is not None and done(episode):
            self.instructor_ = None  # the learner keeps no reference to the oracle
            return True
        return False

    def _finish_sources(self, out: History, src: np.ndarray, ctl_out: np.ndarray) -> None:
        ctl = self.controller_
        for i, name in enumerate(SOURCES):
            cols = [j for j, kind in enumerate(ctl.source_kinds) if kind == i]
            out[f"src_{name}"] = src[:, cols].sum(axis=1).astype(np.float64)
        for j, name in enumerate(ctl.sources):
            if name not in SOURCES:
                out[f"src_{name}"] = src[:, j].astype(np.float64)
        for j, name in enumerate(ctl.outputs):
            out[name] = ctl_out[:, j].copy()

    def _key(self, obs: Any) -> Any:
        if self.projection_ is not None:
            return self.projection_.key(obs)
        return tuple(np.asarray(obs).ravel().tolist()) if isinstance(obs, np.ndarray) else obs

    def _row(self, obs: Any) -> int:
        key = self._key(obs)
        if self.projection_ is not None:
            if self._meta[0] >= self.q_.shape[0]:
                self._alloc(2 * self.q_.shape[0])
            r0 = int(self._meta[0])
            r = int(qk.row_of(self._index, self._keys, self._meta, int(key)))
        else:
            r0 = len(self._pyindex)
            r = self._pyindex.setdefault(key, r0)
            self._meta[0] = len(self._pyindex)
            if r >= self.q_.shape[0]:
                self._alloc(2 * self.q_.shape[0])
        if r == r0:
            self.q_[r] = self.q_init
        return r

    def _run_python(self, env: Any, n_ep: int, progress: Any, env_seed: Any, out: History) -> None:
        g = self.gamma_
        base = env.unwrapped
        max_steps = getattr(getattr(base, "kernels", None), "max_steps", 10**9)
        ctl = self.controller_
        ds = self.instructions_
        full = base.projection(None) if _is_kernel_env(base) else None
        src = np.zeros((n_ep, len(ctl.sources)), dtype=np.int64)
        ctl_out = np.zeros((n_ep, max(1, len(ctl.outputs))))
        call_back = True
        for ep in range(n_ep):
            e = self._ep_off + ep
            if call_back:
                ctl.between_episodes(self, e)
            ins = None if self._instructor_done(e) else self.instructor_
            obs, _ = env.reset(seed=env_seed) if (ep == 0 and env_seed is not None) else env.reset()
            frozen = bool(ctl.episode_start(obs, e))  # an evaluation: greedy, told nothing
            if frozen:
                ins = None
            row = self._row(obs)
            total = disc = 0.0
            g_acc, k, t = 1.0, 0, 0
            term = False
            while True:
                key = full.key(obs) if full is not None else 0
                d = Decision(obs, e, k, row, key, self, self._rng, frozen)
                asked = bool(ctl.wants_instruction(d))
                out["requests"][ep] += asked
                given = None if ins is None else ins.instruct(obs, e, k, self._irng, asked=asked)
                if given is not None:
                    ds.append(given)
                a, source = ctl.choose(d, given)
                if given is not None and given.option is not None:
                    a, source = given.option, 0
                src[ep, source] += 1
                obs, r, term, trunc, info = env.step(int(a))
                tau = int(info.get("tau", 1))
                k, t = k + 1, t + tau
                total += float(r)
                disc += g_acc * float(r)
                g_acc *= g**tau
                nxt = self._row(obs)
                if not frozen:
                    qk.update(self.q_, self.counts_, self.q_mean_, self.q_var_, row, int(a),
                              float(r), g**tau, nxt, bool(term), float(self.alpha),
                              float(self.var_decay))  # fmt: skip
                ctl.observe(d, int(a), int(source), float(r), tau, obs, bool(term))
                row = nxt
                if term or trunc or k >= max_steps:
                    break
            out["return"][ep], out["disc_return"][ep], out["steps"][ep], out["time"][ep] = (
                total,
                disc,
                k,
                t,
            )
            call_back = ctl.episode_end(obs, bool(term), e, k, ctl_out[ep])
            if progress is not None:
                progress(1)
        self._finish_sources(out, src, ctl_out)

    # --------------------------------------------------------------- predicting
    @property
    def n_states_(self) -> int:
        """Number of (projected) states met so far."""
        return int(self._meta[0])

    def _lookup(self, obs: Any) -> int:
        if not hasattr(self, "q_"):
            raise MLNValueError("This SMDPQLearner is not fitted yet; call fit(env, n_episodes).")
        key = self._key(obs)
        if self.projection_ is not None:
            return int(self._index[int(key)]) if int(key) in self._index else -1
        return self._pyindex.get(key, -1)

    def act(self, obs: Any) -> int:
        """Return the option the fitted controller chooses in a state, without exploring.

        The controller's choice with epsilon = 0 and no instruction at this
        point (for Algorithm 1: the k-NN model or Q, whichever it trusts), i.e.
        the learned policy; :meth:`predict` is Q's greedy option alone. A state
        never met is seen as a fresh row (nothing is added to the table).
        """
        r = self._lookup(obs)
        if r < 0:
            if self._meta[0] >= self.q_.shape[0]:
                self._alloc(2 * self.q_.shape[0])
            r = int(self._meta[0])  # the next free row: not in the index, never updated
            self.q_[r], self.counts_[r], self.q_var_[r] = self.q_init, 0, 0.0
        key = self.projection_.space.projection().key(obs) if self.projection_ is not None else 0
        d = Decision(np.asarray(obs), self._ep_off_total(), 0, r, key, self, self._rng)
        eps = self.epsilon
        self.epsilon = 0.0
        try:
            a, _ = self.controller_.choose(d, None)
        finally:
            self.epsilon = eps
        return int(a)

    def _ep_off_total(self) -> int:
        return int(self.history_["return"].shape[0])

    def q_values(self, obs: Any) -> np.ndarray:
        """Return ``Q(s, .)`` of a state (``q_init`` everywhere for a state never met)."""
        r = self._lookup(obs)
        return np.full(self.n_actions_, float(self.q_init)) if r < 0 else self.q_[r].copy()

    def predict(self, obs: Any) -> int:
        """Return the greedy option of a state (the lowest index among equal values)."""
        return int(np.argmax(self.q_values(obs)))

    def value_stats(self, obs: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return per option the running mean, variance (inf if never updated) and count."""
        r = self._lookup(obs)
        if r < 0:
            z = np.zeros(self.n_actions_, dtype=np.int64)
            return np.full(self.n_actions_, float(self.q_init)), np.full(self.n_actions_, np.inf), z
        var = np.where(self.counts_[r] > 0, self.q_var_[r], np.inf)
        return self.q_mean_[r].copy(), var, self.counts_[r].copy()
