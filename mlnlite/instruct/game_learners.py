"""DOS and the instruction framework (IF) on the Game (thesis 3.6.2-3.6.5), compiled.

Both act in the game world through a projection ``rho_kl`` onto the option MDP
(``(have, agent, adv_k, adv_l)``, keyed exactly like the option MDP's own
observation), chosen at every step:

* **DOS** (Ravindran et al. 2007; thesis 3.6.4): SMDP Q-learning in the option
  MDP of the game world's room (:meth:`domains.game.GameEnv.option_mdp_kwargs`)
  for ``train_episodes``, then the greedy policy is lifted into the game world
  with the projection of highest Bayesian weight (eq. 3.2). No learning in the
  game world.
* **IF** (thesis 3.6.2, 3.6.5): Q-learning in the reduced space from the first
  game-world episode. In an instructed episode the instruction (the true
  delayer and retriever, read from ``env.roles`` by the Phi-instructor) gives the
  projection; otherwise the Bayesian argmax does. Every ``eval_every`` episodes
  an extra evaluation episode runs without instruction, with epsilon 0 and no
  updates: **IF-greedy**, IF "made to imitate DOS".
* **IF + CHASE** (thesis 3.6.3): instructed episodes also feed CHASE and HOLD
  estimates of the named delayer and retriever; a threshold classifier on CHASE
  learned from them rules out candidates, whose weights are then never
  updated. ``confidence_z`` makes the classifier rule out only adversaries whose
  estimate is that many standard errors from the threshold (the scarce-
  instruction variant, thesis end of 3.6.5).

All of them run in the framework's one compiled episode loop
(:func:`mlnlite.instruct._qkernels.run_controlled`) as the controller
:class:`GameProjection`: its ``row`` hook projects each step onto the instructed
features (the true roles in an instructed episode, the weights' argmax pair
otherwise), ``observe`` applies eq. 3.2 (or, instructed, counts CHASE/HOLD
evidence), ``start`` makes DOS's and the IF-greedy episodes frozen (greedy, no
update) and ``end`` writes the identification columns and runs the CHASE
classifier after an instructed episode. The Bayesian update over all
candidates runs inside that compiled loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from domains.game import _RDEL, _RRET, ADV, GameEnv, option_mdp_kwargs
from domains.solvers.game import OptionModel
from mlnlite.errors import MLNValueError, check_param
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct import game_weights as gw
from mlnlite.instruct.control import (
    EXPLORATION,
    CompiledControl,
    KernelController,
    ask_noop,
    epsilon_greedy,
)
from mlnlite.instruct.game_instructor import GameRoleInstructor
from mlnlite.instruct.qlearning import SMDPQLearner

PLAIN, INSTRUCTED, EVALUATION = 0, 1, 2
OUTPUTS = (
    "return",
    "disc_return",
    "steps",
    "time",
    "instructed",
    "id_updates",
    "id_steps",
    "identified",
)


@numba.njit(cache=True)
def pair_key(state: np.ndarray, k: int, r: int, mult: np.ndarray) -> int:
    """Key of ``rho_kl(state)`` in the option MDP's Q table (its observation's mixed radix)."""
    return (
        state[0] * mult[0]
        + state[1] * mult[1]
        + state[2] * mult[2]
        + state[ADV + 2 * k] * mult[3]
        + state[ADV + 2 * k + 1] * mult[4]
        + state[ADV + 2 * r] * mult[5]
        + state[ADV + 2 * r + 1] * mult[6]
    )


# ------------------------------------------------- the controller's hooks
# The Game's learners are controllers of the core loop
# (:func:`mlnlite.instruct._qkernels.run_controlled`): a per-step projection
# picks the Q row, the Bayesian weights learn from each step, the CHASE
# classifier from each instructed episode. Their shared arrays:
# cs = (sc, seen, mult, modes, w1, w2, held, calm, allow_del, allow_ret, all_true,
#       stats, chase, se, m, par, game_state)
# sc: the scratch integers below; par: nu, contrast, confidence z.
(G_K, G_L, G_TK, G_TL, G_MODE, G_UPD, G_UPD_STEPS, G_WRONG, G_WRONG_STEPS) = range(9)
G_LEARN, G_CLF = 9, 10
G_SCRATCH = 11


@numba.njit(cache=True)
def _start(cs, obs, ep):  # type: ignore[no-untyped-def]
    """Read the episode's mode and the true roles; reset the weights; frozen unless learning."""
    sc, _seen, _mult, modes, w1, w2, held, calm, allow_del, allow_ret, all_true = cs[:11]
    state = cs[16]
    h = ADV + 2 * w1.shape[0]
    mode = modes[ep]
    sc[G_MODE] = mode
    # The Phi-instructor's roles (what GameRoleInstructor tells in its episodes).
    sc[G_TK], sc[G_TL] = state[h + 2], state[h + 3]
    if sc[G_CLF] and mode != INSTRUCTED:
        gw.reset_weights(w1, w2, held, calm, allow_del, allow_ret)
    else:
        gw.reset_weights(w1, w2, held, calm, all_true, all_true)
    for j in range(G_UPD, G_WRONG_STEPS + 1):
        sc[j] = 0
    return sc[G_LEARN] == 0 or mode == EVALUATION


@numba.njit(cache=True)
def _row(cs, tab, state, carried, rng):  # type: ignore[no-untyped-def]
    """Project onto the instructed features (the true roles) or the weights' argmax pair."""
    sc, seen, mult, _modes, w1, w2 = cs[:6]
    if sc[G_MODE] == INSTRUCTED:
        k, r = sc[G_TK], sc[G_TL]
    else:
        k, r = gw.best_pair(w1, w2, rng)
    sc[G_K], sc[G_L] = k, r
    row = pair_key(state, k, r, mult)
    if sc[G_LEARN] and sc[G_MODE] != EVALUATION:
        seen[row] = True
    return row


@numba.njit(cache=True)
def _next_row(cs, tab, proj, state, q_init):  # type: ignore[no-untyped-def]
    """Return the row of the state reached under this step's projection (the target's)."""
    sc, mult = cs[0], cs[2]
    return pair_key(state, sc[G_K], sc[G_L], mult)


@numba.njit(cache=True)
def _decide(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    """Epsilon-greedy in Q; at random in a row never learned (a lifted policy's unseen state)."""
    if not cs[1][row]:
        return min(int(rng.random() * q.shape[1]), q.shape[1] - 1), EXPLORATION
    return epsilon_greedy(q, row, eps, rng)


@numba.njit(cache=True)
def _observe(cs, prev, a, src, reward, tau, obs, term, ep, k):  # type: ignore[no-untyped-def]
    """Eq. 3.2 on an uninstructed step, CHASE/HOLD evidence on an instructed one; the flags."""
    sc, _seen, _mult, _modes, w1, w2, held, calm, allow_del, allow_ret, all_true = cs[:11]
    stats, m, par = cs[11], cs[14], cs[15]
    if term:
        return None
    tk = sc[G_TK]
    if sc[G_MODE] == INSTRUCTED:
        if sc[G_CLF]:
            gw.record_roles(prev, obs, tk, sc[G_TL], held[tk], calm[tk], stats[0], stats[1],
                            stats[2], stats[3], m)  # fmt: skip
    else:
        ad, ar = (allow_del, allow_ret) if sc[G_CLF] else (all_true, all_true)
        sc[G_UPD] += gw.update_weights(prev, obs, w1, w2, held, calm, ad, ar, m, par[0],
                                       par[1] > 0)  # fmt: skip
        sc[G_UPD_STEPS] += 1
        if gw.best_delayer(w1) != tk:
            sc[G_WRONG], sc[G_WRONG_STEPS] = sc[G_UPD], sc[G_UPD_STEPS]
    gw.track_flags(prev, obs, held, calm, m)
    return None


@numba.njit(cache=True)
def _end(cs, obs, term, ep, k, out):  # type: ignore[no-untyped-def]
    """Write :data:`OUTPUTS`' own columns; after an instructed episode, the CHASE classifier."""
    sc, w1, allow_del, allow_ret = cs[0], cs[4], cs[8], cs[9]
    stats, chase, se, par = cs[11], cs[12], cs[13], cs[15]
    instructed = sc[G_MODE] == INSTRUCTED
    out[0] = 1.0 if instructed else 0.0
    if instructed:
        out[1] = np.nan
        out[2] = np.nan
        out[3] = np.nan
    else:
        ok = gw.best_delayer(w1) == sc[G_TK]
        out[1] = sc[G_WRONG] if ok else sc[G_UPD]
        out[2] = sc[G_WRONG_STEPS] if ok else sc[G_UPD_STEPS]
        out[3] = 1.0 if ok else 0.0
    if instructed and sc[G_CLF]:
        stats[4, sc[G_TK]] += 1
        stats[5, sc[G_TL]] += 1
        for i in range(w1.shape[0]):
            chase[i] = gw.chase_estimate(stats[0, i], stats[1, i])
            se[i] = gw.chase_std_error(stats[0, i], stats[1, i])
        gw.classify_roles(chase, se, stats[4], stats[5], par[2], allow_del, allow_ret)
    return False


class GameProjection(KernelController):
    """The Game's controller of the core loop: per-step projection, eq. 3.2, the CHASE classifier.

    What DOS (``learn=False``: the lifted policy, frozen), IF and IF-greedy
    (``modes``: plain, instructed or evaluation episodes) run. The Q table is
    dense over the option MDP's keys; ``seen`` marks the rows learned.
    """

    name = "game-projection"
    outputs = OUTPUTS[4:]

    def __init__(
        self,
        base: GameEnv,
        seen: np.ndarray,
        mult: np.ndarray,
        modes: np.ndarray,
        roles: tuple[np.ndarray, np.ndarray, np.ndarray],
        *,
        learn: bool,
        use_clf: bool,
        nu: float,
        contrast: bool,
        conf_z: float,
    ) -> None:
        na = base.n_adversaries
        stats, allow_del, allow_ret = roles
        sc = np.zeros(G_SCRATCH, dtype=np.int64)
        sc[G_LEARN], sc[G_CLF] = int(learn), int(use_clf)
        par = np.array([nu, float(contrast), conf_z])
        self._state = (
            sc, seen, mult, np.asarray(modes, dtype=np.int64), np.zeros(na), np.zeros((na, na)),
            np.zeros(na, dtype=np.bool_), np.zeros(na, dtype=np.bool_), allow_del, allow_ret,
            np.ones(na, dtype=np.bool_), stats, np.zeros(na), np.zeros(na),
            OptionModel.of(base).packed(), par, base._state,
        )  # fmt: skip

    def compiled(self) -> CompiledControl:
        """Return the hooks and the arrays they share."""
        return CompiledControl(
            ask_noop, _decide, _observe, self._state, _start, _end, _row, _next_row
        )


INITIAL_VALUES = ("lifted", "fixed")


def world_kwargs(game: GameEnv) -> dict[str, Any]:
    """Return the keyword arguments of a new Game with ``game``'s room, rules and world."""
    p = game.kernels.params
    roles = None if p[_RDEL] < 0 else (int(p[_RDEL]), int(p[_RRET]))
    return {
        **game.option_mdp_kwargs(),
        "n_adversaries": game.n_adversaries,
        "chase": tuple(float(c) for c in game.chase),
        "hold": tuple(float(h) for h in game.hold),
        "delayer_chase_max": game.delayer_chase_max,
        "roles": roles,
    }


def _option_multipliers(size: int) -> np.ndarray:
    env = GameEnv(**option_mdp_kwargs(size))
    return env.projection().multipliers.copy()


def _check_game(env: Any, who: str) -> GameEnv:
    base = getattr(env, "unwrapped", env)
    if not isinstance(base, GameEnv):
        raise MLNValueError(f"{who} needs a Game env (domains.game.GameEnv); got {type(base)}.")
    if base.n_adversaries < 2:
        raise MLNValueError(f"{who} needs at least 2 adversaries.")
    return base


class _GameWorldActor:
    """What DOS and IF share: the Q table in the option MDP's keys and the game-world kernel."""

    nu: float
    contrast: bool
    _rng: np.random.Generator

    def _init_table(self, size: int, q_init: float) -> None:
        self._mult = _option_multipliers(size)
        rows = 2 * size**6
        self.q_ = np.full((rows, 4), float(q_init))
        self.counts_ = np.zeros((rows, 4), dtype=np.int64)
        self.q_mean_, self.q_var_ = np.full((rows, 4), float(q_init)), np.zeros((rows, 4))
        self.seen_ = np.zeros(rows, dtype=np.bool_)

    def _forget_roles(self) -> None:
        # A new fit may meet another number of adversaries: the kernel sizes its
        # loops by these arrays, so they must be made afresh for the new env.
        for attr in ("stats_", "allow_delayer_", "allow_retriever_"):
            if hasattr(self, attr):
                delattr(self, attr)

    def _play(
        self,
        base: GameEnv,
        modes: np.ndarray,
        *,
        learn: bool,
        eps: float,
        alpha: float,
        q_init: float,
        use_clf: bool,
        conf_z: float,
        progress: Callable[[int], None] | None,
        rng: np.random.Generator | None = None,
        roles: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """Run the episodes ``modes`` in ``base``; return their :data:`OUTPUTS` rows.

        ``rng`` (default: the learner's) draws exploration and ties; ``roles``
        (default: the learner's own, made on first use) are the CHASE/HOLD
        statistics and the classifier's allowed delayers and retrievers.
        """
        n_ep = len(modes)
        na = base.n_adversaries
        out = np.zeros((n_ep, len(OUTPUTS)))
        if roles is None:
            if not hasattr(self, "stats_"):
                self.stats_ = np.zeros((6, na))
                self.allow_delayer_ = np.ones(na, dtype=np.bool_)
                self.allow_retriever_ = np.ones(na, dtype=np.bool_)
            roles = (self.stats_, self.allow_delayer_, self.allow_retriever_)
        stats, allow_del, allow_ret = roles
        if stats.shape != (6, na) or allow_del.shape != (na,) or allow_ret.shape != (na,):
            raise MLNValueError(
                f"The learner's role statistics are for {allow_del.shape[0]} adversaries; "
                f"this Game has {na}."
            )
        rng = self._rng if rng is None else rng
        kern = base.kernels
        ctl = GameProjection(
            base, self.seen_, self._mult, modes, roles, learn=learn, use_clf=use_clf,
            nu=float(self.nu), contrast=bool(self.contrast), conf_z=float(conf_z),
        ).compiled()  # fmt: skip
        n_obs = ADV + 2 * na
        none = np.zeros(0, dtype=np.int64)
        envs = qk.EnvArrays(kern.params, np.full((1, 1), -1, dtype=np.int64), base._state,
                            base.np_random)  # fmt: skip
        # Dense rows: no key -> row map (``meta[0]`` stays 0), no projection of the loop's own.
        tab = qk.QTable(qk.new_index(), none, np.zeros(1, dtype=np.int64), self.q_,
                        self.counts_, self.q_mean_, self.q_var_)  # fmt: skip
        proj = qk.Projections(none, none, none, none)
        cap = int(kern.max_steps) + 1  # no instruction is recorded: D_I stays empty
        ds = qk.Dataset(np.zeros(cap, dtype=np.int64), np.zeros(cap, dtype=np.int64),
                        np.zeros(cap, dtype=np.int64), np.zeros((cap, n_obs), dtype=np.int64),
                        np.zeros(1, dtype=np.int64))  # fmt: skip
        outs = qk.Outputs(out[:, 0], out[:, 1], out[:, 2], out[:, 3],
                          np.zeros((n_ep, 4), dtype=np.int64), np.zeros(n_ep, dtype=np.int64),
                          out[:, 4:])  # fmt: skip
        no_ins = (np.zeros(1, dtype=np.int64),)
        hooks = qk.LoopHooks(kern.reset, kern.step, ctl.ask, ctl.decide, ctl.observe, ctl.start,
                             ctl.end, ctl.row, ctl.next_row, qk.no_instruct)  # fmt: skip
        chunk = max(1, min(n_ep, 2000))
        ep = 0
        while ep < n_ep:
            stop = min(n_ep, ep + chunk)
            cfg = qk.LoopConfig(float(alpha), float(eps), 0.1, base.gamma, float(q_init),
                                int(kern.max_steps), True, False, ep, stop, 0)  # fmt: skip
            qk.run_loop(hooks, ctl.state, no_ins, envs, tab, proj, cfg, rng, rng, ds, outs)
            if progress is not None:
                progress(stop - ep)
            ep = stop
        base._done = True
        return out

    def evaluate(
        self,
        env: Any,
        n_episodes: int,
        *,
        true_roles: bool = False,
        env_seed: int | None = None,
        seed: int | None = None,
    ) -> dict[str, np.ndarray]:
        """Play the greedy policy for ``n_episodes`` in ``env``: no learning, no exploration.

        The learner's table is read as it is; nothing of the learner changes.
        The projection at every step is the Bayesian argmax (as DOS and
        IF-greedy act), or, with ``true_roles``, the true delayer and retriever
        (an instructor's in every step), which separates what the weights cost
        from what the policy costs. The CHASE classifier is not used. ``env`` may
        be any Game of the learner's room size, e.g. its option MDP.

        Returns
        -------
        dict of numpy.ndarray
            Per episode, the columns of :data:`OUTPUTS`.
        """
        if not hasattr(self, "q_"):
            raise MLNValueError("Fit the learner before evaluating it.")
        base = _check_game(env, type(self).__name__)
        if 2 * base.size**6 != self.q_.shape[0]:
            raise MLNValueError(
                f"The learner's table is for another room size; this Game has size {base.size}."
            )
        ok = isinstance(n_episodes, (int, np.integer)) and n_episodes >= 0
        check_param("n_episodes", "evaluate", n_episodes, ok, "an int >= 0")
        na = base.n_adversaries
        roles = (np.zeros((6, na)), np.ones(na, dtype=np.bool_), np.ones(na, dtype=np.bool_))
        base.reset(seed=env_seed)
        modes = np.full(int(n_episodes), INSTRUCTED if true_roles else PLAIN, dtype=np.int64)
        out = self._play(
            base,
            modes,
            learn=False,
            eps=0.0,
            alpha=0.1,
            q_init=0.0,
            use_clf=False,
            conf_z=0.0,
            progress=None,
            rng=np.random.default_rng(seed),
            roles=roles,
        )
        return _history(out)

    @property
    def chase_estimates_(self) -> np.ndarray:
        """Estimated CHASE per adversary from the instructed episodes (NaN: never seen)."""
        s = self.stats_
        est = np.array([gw.chase_estimate(s[0, i], s[1, i]) for i in range(s.shape[1])])
        return np.where(est < 0, np.nan, est)

    @property
    def hold_estimates_(self) -> np.ndarray:
        """Estimated HOLD per adversary (hold ends per held step; NaN: never seen holding)."""
        s = self.stats_
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(s[2] > 0, s[3] / np.maximum(s[2], 1), np.nan)


def _history(out: np.ndarray) -> dict[str, np.ndarray]:
    return {name: out[:, j].copy() for j, name in enumerate(OUTPUTS)}


def _run_arrays(history: dict[str, np.ndarray], seen: np.ndarray) -> dict[str, np.ndarray]:
    out: dict[str, Any] = {k: v.astype(np.float32) for k, v in history.items()}
    out["n_states"] = np.int64(seen.sum())  # reduced states the Q table has values for
    return out


def _check_common(owner: str, nu: float, alpha: float, epsilon: float, q_init: float) -> None:
    check_param("nu", owner, nu, isinstance(nu, (int, float)) and 0 < nu <= 1, "a float in (0, 1]")
    ok = isinstance(alpha, (int, float)) and 0 < alpha <= 1
    check_param("alpha", owner, alpha, ok, "a float in the range (0, 1]")
    ok = isinstance(epsilon, (int, float)) and 0 <= epsilon <= 1
    check_param("epsilon", owner, epsilon, ok, "a float in the range [0, 1]")
    ok = isinstance(q_init, (int, float)) and np.isfinite(q_init)
    check_param("q_init", owner, q_init, ok, "a finite float")


class DOSLearner(_GameWorldActor):
    """Deictic Option Schemas: train in the option MDP, lift by Bayesian weights.

    Parameters
    ----------
    train_episodes : int
        Episodes of SMDP Q-learning in the option MDP (thesis: 60,000).
    alpha, epsilon, q_init : float
        The training Q-learner's (as the ``game-dos-training`` experiment).
    nu : float
        Floor of eq. 3.2.
    contrast : bool
        Score candidates against the benign model (ours; see
        :func:`mlnlite.instruct.game_weights.update_weights`).
    seed : int, optional
        Seeds the training env, the training learner and the lifted policy's ties.

    Attributes
    ----------
    training_history_, history_ : dict of numpy.ndarray
        Per episode of the training and of the game world (see :data:`OUTPUTS`).
    """

    def __init__(
        self,
        *,
        train_episodes: int = 60000,
        alpha: float = 0.1,
        epsilon: float = 0.07,
        q_init: float = -20.0,
        nu: float = 0.01,
        contrast: bool = False,
        seed: int | None = None,
    ) -> None:
        self.train_episodes, self.alpha, self.epsilon = train_episodes, alpha, epsilon
        self.q_init, self.nu, self.contrast, self.seed = q_init, nu, contrast, seed

    def fit(
        self,
        env: Any,
        n_episodes: int,
        *,
        env_seed: int | None = None,
        instructor: Any = None,
        progress: Callable[[int], None] | None = None,
    ) -> DOSLearner:
        """Train in the option MDP of ``env``'s room, then play ``n_episodes`` in ``env``.

        DOS takes no instructions: ``instructor`` must be None.
        """
        if instructor is not None:
            raise MLNValueError("DOS takes no instructions; give the learner no instructor.")
        _check_common("DOSLearner", self.nu, self.alpha, self.epsilon, self.q_init)
        ok = isinstance(self.train_episodes, (int, np.integer)) and self.train_episodes >= 0
        check_param("train_episodes", "DOSLearner", self.train_episodes, ok, "an int >= 0")
        base = _check_game(env, "DOSLearner")
        ss = np.random.SeedSequence(self.seed)
        s_train, s_play, s_env = (int(x) for x in ss.generate_state(3))
        trainer = SMDPQLearner(
            alpha=self.alpha, epsilon=self.epsilon, q_init=self.q_init, seed=s_train
        )
        # The option MDP in the game world's own room (SLIP, diamond, door, start),
        # so the lifted policy and the weights' model (OptionModel.of) agree with it.
        opt_env = GameEnv(**base.option_mdp_kwargs())
        trainer.fit(opt_env, int(self.train_episodes), progress=progress)
        self.trainer_ = trainer
        self.training_history_ = {k: v.copy() for k, v in trainer.history_.items()}
        # The lifted policy reads the trained table through the option MDP's keys.
        self._init_table(base.size, self.q_init)
        self._forget_roles()
        if trainer.projection_.multipliers.tolist() != self._mult.tolist():
            raise MLNValueError("The option MDP's keys changed; DOS cannot read its table.")
        used = trainer.n_states_
        keys = trainer._keys[:used]
        self.q_[keys] = trainer.q_[:used]
        self.counts_[keys] = trainer.counts_[:used]
        self.q_mean_[keys], self.q_var_[keys] = trainer.q_mean_[:used], trainer.q_var_[:used]
        self.seen_[keys] = True
        self._rng = np.random.default_rng(s_play)
        base.reset(seed=s_env if env_seed is None else env_seed)
        modes = np.zeros(int(n_episodes), dtype=np.int64)
        out = self._play(
            base,
            modes,
            learn=False,
            eps=0.0,
            alpha=self.alpha,
            q_init=self.q_init,
            use_clf=False,
            conf_z=0.0,
            progress=progress,
        )
        self.history_ = _history(out)
        return self

    def run_outputs(self) -> dict[str, np.ndarray]:
        """Return the arrays an experiment saves for one run (game world and training)."""
        out = _run_arrays(self.history_, self.seen_)
        out["train_steps"] = self.training_history_["steps"].astype(np.float32)
        out["train_return"] = self.training_history_["return"].astype(np.float32)
        return out


class IFGameLearner(_GameWorldActor):
    """The instruction framework with Phi-instructions on the Game (thesis 3.6.2, 3.6.3).

    Parameters
    ----------
    instructed_fraction : float
        Fraction of the episodes, drawn at random without replacement, in which
        the Phi-instructor names the true delayer and retriever (thesis: 0.5,
        60,000 of 120,000).
    eval_every : int
        Every this many episodes, one extra IF-greedy evaluation episode (no
        instruction, epsilon 0, no updates); 0 for none.
    chase_classifier : bool
        Estimate CHASE from instructed episodes and prune candidates (3.6.3).
    confidence_z : float
        With the classifier: rule out only adversaries whose CHASE estimate is
        more than this many standard errors from the threshold (0: always trust).
    alpha, epsilon : float
        Q-learning in the reduced space.
    initial_values : {"lifted", "fixed"}
        Where ``Q0`` comes from. ``"lifted"`` (the default, ours): the mean
        discounted return that the option MDP's policy, lifted by eq. 3.2 (DOS,
        trained ``lift_train_episodes`` episodes), earns in ``lift_episodes``
        episodes of a copy of this game world (its own seeds: no stream of the
        learner moves), i.e. what the option MDP's values are worth once the
        obstacles and the run's CHASE/HOLD are met. ``"fixed"``: ``q_init``
        (the thesis's setting, -20, about the option MDP's own values).
    q_init : float
        ``Q0`` with ``initial_values="fixed"``; also the lifted policy's training ``Q0``.
    lift_train_episodes, lift_episodes : int
        Of the ``"lifted"`` estimate.
    nu : float
        Floor of eq. 3.2.
    contrast : bool
        Score candidates against the benign model (ours).
    seed : int, optional
        Seeds the instruction schedule, the exploration and the ties.

    Attributes
    ----------
    history_ : dict of numpy.ndarray
        Per game-world learning episode (see :data:`OUTPUTS`).
    greedy_history_ : dict of numpy.ndarray
        Per IF-greedy evaluation episode; ``greedy_episode_`` gives after how many
        learning episodes each ran.
    q0_ : float
        The ``Q0`` the fit used.
    """

    def __init__(
        self,
        *,
        instructed_fraction: float = 0.5,
        eval_every: int = 100,
        chase_classifier: bool = False,
        confidence_z: float = 0.0,
        alpha: float = 0.1,
        epsilon: float = 0.07,
        q_init: float = -20.0,
        initial_values: str = "lifted",
        lift_train_episodes: int = 60000,
        lift_episodes: int = 1000,
        nu: float = 0.01,
        contrast: bool = False,
        seed: int | None = None,
    ) -> None:
        self.contrast = contrast
        self.initial_values = initial_values
        self.lift_train_episodes, self.lift_episodes = lift_train_episodes, lift_episodes
        self.instructed_fraction, self.eval_every = instructed_fraction, eval_every
        self.chase_classifier, self.confidence_z = chase_classifier, confidence_z
        self.alpha, self.epsilon, self.q_init, self.nu, self.seed = (
            alpha,
            epsilon,
            q_init,
            nu,
            seed,
        )

    def _validate(self) -> None:
        o = "IFGameLearner"
        _check_common(o, self.nu, self.alpha, self.epsilon, self.q_init)
        f = self.instructed_fraction
        ok = isinstance(f, (int, float)) and 0.0 <= f <= 1.0
        check_param("instructed_fraction", o, f, ok, "a float in the range [0, 1]")
        ok = isinstance(self.eval_every, (int, np.integer)) and self.eval_every >= 0
        check_param("eval_every", o, self.eval_every, ok, "an int in the range [0, inf)")
        ok = isinstance(self.confidence_z, (int, float)) and self.confidence_z >= 0
        check_param("confidence_z", o, self.confidence_z, ok, "a float in the range [0, inf)")
        ok = self.initial_values in INITIAL_VALUES
        check_param("initial_values", o, self.initial_values, ok, f"one of {INITIAL_VALUES}")
        for name in ("lift_train_episodes", "lift_episodes"):
            v = getattr(self, name)
            ok = isinstance(v, (int, np.integer)) and v >= (0 if name[5] == "t" else 1)
            check_param(name, o, v, ok, "an int >= 0" if name[5] == "t" else "an int >= 1")

    def lifted_q0(self, base: GameEnv) -> float:
        """Return the mean discounted return of the lifted option-MDP policy in ``base``'s world.

        DOS (trained ``lift_train_episodes`` in the option MDP of the room) plays
        ``lift_episodes`` episodes in a copy of the world (the same CHASE, HOLD
        and rules), seeded from the learner's seed apart from its other streams.
        """
        apart = np.random.SeedSequence(self.seed).spawn(1)[0]
        s_dos, s_env = (int(x) for x in apart.generate_state(2))
        world = GameEnv(**world_kwargs(base))
        dos = DOSLearner(
            train_episodes=int(self.lift_train_episodes),
            alpha=self.alpha,
            epsilon=self.epsilon,
            q_init=self.q_init,
            nu=self.nu,
            contrast=self.contrast,
            seed=s_dos,
        ).fit(world, int(self.lift_episodes), env_seed=s_env)
        return float(np.mean(dos.history_["disc_return"]))

    def schedule(
        self, n_episodes: int, rng: np.random.Generator, instructor: Any = None
    ) -> np.ndarray:
        """Return the mode of every episode: instructed ones as the instructor draws them.

        The instructor (by default a :class:`GameRoleInstructor` instructing
        ``instructed_fraction`` of the episodes) picks the instructed episodes;
        IF-greedy evaluations are interleaved every ``eval_every`` episodes.
        """
        if instructor is None:
            instructor = GameRoleInstructor(self._env, self.instructed_fraction)
        if not hasattr(instructor, "episodes"):
            raise MLNValueError(
                "IFGameLearner needs an instructor that draws its instructed episodes "
                "(an episodes(n, rng) method, e.g. GameRoleInstructor)."
            )
        learn = np.full(n_episodes, PLAIN, dtype=np.int64)
        learn[np.asarray(instructor.episodes(n_episodes, rng), dtype=bool)] = INSTRUCTED
        if not self.eval_every:
            return learn
        parts = []
        for b in range(0, n_episodes, self.eval_every):
            parts.append(learn[b : b + self.eval_every])
            if b + self.eval_every <= n_episodes:
                parts.append(np.array([EVALUATION], dtype=np.int64))
        return np.concatenate(parts)

    def fit(
        self,
        env: Any,
        n_episodes: int,
        *,
        env_seed: int | None = None,
        instructor: Any = None,
        progress: Callable[[int], None] | None = None,
    ) -> IFGameLearner:
        """Learn for ``n_episodes`` game-world episodes of ``env`` (plus the evaluations).

        ``instructor`` gives the Phi-instructions (default: a
        :class:`GameRoleInstructor` with ``instructed_fraction``). In its episodes
        the compiled loop reads the true roles from the env's state, which is
        what that instructor tells.
        """
        self._validate()
        base = _check_game(env, "IFGameLearner")
        self._env = base
        ss = np.random.SeedSequence(self.seed)
        s_sched, s_act, s_env = (int(x) for x in ss.generate_state(3))
        self._forget_roles()
        self._rng = np.random.default_rng(s_act)
        modes = self.schedule(int(n_episodes), np.random.default_rng(s_sched), instructor)
        base.reset(seed=s_env if env_seed is None else env_seed)  # draws the run's world
        self.q0_ = float(self.q_init)
        if self.initial_values == "lifted":
            self.q0_ = self.lifted_q0(base)
        self._init_table(base.size, self.q0_)
        out = self._play(
            base,
            modes,
            learn=True,
            eps=self.epsilon,
            alpha=self.alpha,
            q_init=self.q0_,
            use_clf=bool(self.chase_classifier),
            conf_z=float(self.confidence_z),
            progress=progress,
        )
        ev = modes == EVALUATION
        self.history_ = _history(out[~ev])
        self.greedy_history_ = _history(out[ev])
        self.greedy_episode_ = np.cumsum(~ev)[ev]
        return self

    def run_outputs(self) -> dict[str, np.ndarray]:
        """Return the arrays an experiment saves for one run (learning and IF-greedy episodes)."""
        out = _run_arrays(self.history_, self.seen_)
        out["greedy_steps"] = self.greedy_history_["steps"].astype(np.float32)
        out["greedy_return"] = self.greedy_history_["return"].astype(np.float32)
        out["greedy_identified"] = self.greedy_history_["identified"].astype(np.float32)
        out["greedy_id_updates"] = self.greedy_history_["id_updates"].astype(np.float32)
        # How well CHASE was estimated from the instructions (mean absolute error
        # over the adversaries with an estimate; NaN without the classifier).
        err = np.abs(self.chase_estimates_ - self._env.chase)
        mae = float(np.nanmean(err)) if self.chase_classifier and np.isfinite(err).any() else np.nan
        out["chase_mae"] = np.array([mae], dtype=np.float32)
        return out
