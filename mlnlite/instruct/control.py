"""Per-decision control: who picks the option at each decision point of the learner loop.

:meth:`SMDPQLearner.fit(env, n, controller=..., instructor=...)
<mlnlite.instruct.qlearning.SMDPQLearner.fit>` runs one loop for every learner of
the framework. At each decision point it

1. asks the controller whether it wants help (``wants_instruction``);
2. asks the instructor (if any) for an instruction (``asked`` tells it whether
   help was requested); a given instruction is appended to the learner's
   dataset ``learner.instructions_`` (``D_I``) *before* the controller chooses;
3. lets the controller choose ``(option, source)``; when an instruction was
   given, the loop executes it whatever the controller returns (instructions
   are inviolate, thesis 3.2), and the controller still sees it, to learn from it;
4. runs the option, applies the SMDP-Q update to **every executed option**,
   whoever chose it (thesis 3.5.2: "Q function updates continue to take place
   in parallel as in a standard Q-learner"), and calls ``observe``;
5. counts the source of each decision per episode (``history_["src_instruction"]``,
   ``"src_model"``, ``"src_q"``, ``"src_explore"``) and the requests for help
   (``history_["requests"]``).

So Algorithm 1, Algorithm 2 and the peers are controllers, not forks of the loop.

Sources (``SOURCES[i]`` names source ``i``): ``INSTRUCTION`` (an instruction was
executed), ``MODEL`` (an instruction model chose), ``Q_LEARNER`` (greedy in Q),
``EXPLORATION`` (a random exploratory option).

Writing a controller in Python
------------------------------
Subclass :class:`Controller` and implement ``choose``; everything else is
optional::

    class Greedy(Controller):
        name = "greedy"
        def choose(self, d, instruction):
            if instruction is not None and instruction.option is not None:
                return instruction.option, INSTRUCTION
            return int(np.argmax(d.q)), Q_LEARNER

``d`` is a :class:`Decision`: the observation, episode, decision index, the Q row
of the learner and the learner itself (``d.q``, ``d.counts``, ``d.q_var``,
``d.learner.instructions_``), ``d.rng``, the learner's exploration generator, and
``d.evaluation``, True in an evaluation episode (choose greedily: epsilon 0).
``start(learner, env)`` is called at the start of ``fit`` (reset the models
there), ``observe(d, option, source, reward, tau, next_obs, terminal)`` after
each option. A Python controller runs in the Python loop (``env.step`` per
option): right for models that call the MLN engine, slow for 10^6 decisions.

Writing a compiled controller
-----------------------------
Subclass :class:`KernelController` and give three numba functions and a tuple of
numpy arrays (the controller's parameters and mutable state, ``cs``)::

    ask(cs, obs, key, row, q, n, mean, var, ds_states, ds_options, ds_n, ep, k) -> bool
    decide(cs, obs, key, row, q, n, mean, var, instr,
           ds_states, ds_options, ds_n, ep, k, eps, rng) -> (option, source)
    observe(cs, prev_obs, option, source, reward, tau, obs, terminal, ep, k) -> None

``obs`` is the observation vector, ``key`` its full-projection key (for
state-indexed tables of the controller), ``row`` the learner's Q row of the
(projected) state, ``q, n, mean, var`` the learner's Q table, update counts and
the running mean and variance of each estimate, ``instr`` the instructed option
or -1, ``ds_states[:ds_n], ds_options[:ds_n]`` the instruction dataset ``D_I``
(this decision's instruction included), ``eps`` the learner's epsilon and
``rng`` its exploration generator. The whole episode loop then runs compiled
(``ask_noop`` and ``observe_noop`` are ready-made no-ops). Two optional hooks
frame each episode::

    start(cs, obs, ep) -> bool
    end(cs, obs, terminal, ep, n_decisions, out) -> bool

``start`` returns True to make the episode an evaluation: greedy (epsilon 0),
no instructor, no Q update (e.g. the Game's IF-greedy episodes). ``end`` writes
the controller's per-episode columns (``out[j]`` for ``outputs[j]``) and returns
True to hand control back to Python before the next episode, where
``between_episodes`` runs (a model refit, say) and the loop resumes with the
arrays ``compiled()`` then gives. The same functions also serve the Python loop
(``choose`` calls ``decide``), so both loops give the same results.

Two more optional hooks pick the Q rows, for a controller that projects the
state itself (the Game's per-step projection onto the instructed features)::

    row(cs, tab, state, carried, rng) -> int
    next_row(cs, tab, proj, state, q_init) -> int

``next_row`` gives the row of the state reached (the update's target; also
called at an episode's start), ``row`` the row of each decision given the one
``next_row`` found (``carried``); ``tab`` is the :class:`QTable`, ``proj`` the
:class:`Projections` and ``state`` the env's whole state vector. The defaults,
``qk.row_projected`` and ``qk.row_carry``, key the learner's projection into
rows added on first visit. Such a controller runs in the compiled loop only.

Examples: :class:`FollowInstructions` here (the default),
:class:`mlnlite.instruct.arbitration.Algorithm1`, and thesis Algorithm 2,
:class:`mlnlite.instruct.sorter.controller.Algorithm2` (a second Q table, its
own sources and outputs, and a model refit between episodes).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numba
import numpy as np

from mlnlite.errors import MLNValueError
from mlnlite.instruct import _qkernels as qk
from mlnlite.instruct.instructions import Instruction

if TYPE_CHECKING:
    from mlnlite.instruct.qlearning import SMDPQLearner

INSTRUCTION, MODEL, Q_LEARNER, EXPLORATION = 0, 1, 2, 3
SOURCES = ("instruction", "model", "q", "explore")


@dataclass
class Decision:
    """One decision point, as a Python controller sees it."""

    obs: np.ndarray
    episode: int
    index: int
    row: int
    key: int
    learner: SMDPQLearner
    rng: np.random.Generator
    evaluation: bool = False  # an evaluation episode: choose greedily (epsilon 0)

    @property
    def q(self) -> np.ndarray:
        """``Q(s, .)`` of the learner (a view: do not write)."""
        return self.learner.q_[self.row]

    @property
    def counts(self) -> np.ndarray:
        """Updates of each ``Q(s, o)`` so far."""
        return self.learner.counts_[self.row]

    @property
    def q_var(self) -> np.ndarray:
        """Running variance of each ``Q(s, o)`` estimate (0 before the second update)."""
        return self.learner.q_var_[self.row]


class Controller:
    """Base class of a per-decision controller (see the module docstring).

    ``sources`` names what ``choose`` may return as a source (source 0 is always
    the executed instruction) and ``source_kinds`` maps each to the core's four
    (:data:`SOURCES`), so that every learner's history has ``src_instruction``,
    ``src_model``, ``src_q`` and ``src_explore``; a finer source gets its own
    ``src_<name>`` too. ``outputs`` names per-episode columns the controller
    writes at each episode's end (``history_[name]``).
    """

    name = "controller"
    sources: tuple[str, ...] = SOURCES
    source_kinds: tuple[int, ...] = (INSTRUCTION, MODEL, Q_LEARNER, EXPLORATION)
    outputs: tuple[str, ...] = ()

    def start(self, learner: SMDPQLearner, env: Any) -> None:
        """Reset whatever the controller learned (called at the start of ``fit``)."""

    def between_episodes(self, learner: SMDPQLearner, episode: int) -> None:
        """Run in Python before episode ``episode``, when the loop hands back.

        The compiled loop hands back when ``end`` returns True (and between its
        chunks); the Python loop after every episode whose ``episode_end`` returned
        True. A controller refits its models here (e.g. Algorithm 2's MLNs).
        """

    def episode_start(self, obs: np.ndarray, episode: int) -> bool:
        """Start an episode of the Python loop (the compiled loop calls ``start``).

        Return True for an evaluation episode (greedy, no instructor, no Q update).
        """
        return False

    def episode_end(
        self, obs: np.ndarray, terminal: bool, episode: int, n_decisions: int, out: np.ndarray
    ) -> bool:
        """End an episode of the Python loop: write ``out[j]`` for ``outputs[j]``.

        Return True to be called back (``between_episodes``) before the next episode.
        """
        return False

    def wants_instruction(self, d: Decision) -> bool:
        """Return True to ask the instructor for help at this decision point."""
        return False

    def choose(self, d: Decision, instruction: Instruction | None) -> tuple[int, int]:
        """Return ``(option, source)`` for this decision point."""
        raise NotImplementedError

    def observe(
        self,
        d: Decision,
        option: int,
        source: int,
        reward: float,
        tau: int,
        next_obs: np.ndarray,
        terminal: bool,
    ) -> None:
        """Learn from the option that ran (called after the Q update)."""


@numba.njit(cache=True)
def start_noop(cs, obs, ep):  # type: ignore[no-untyped-def]
    """Do nothing at an episode's start: a learning episode."""
    return False


@numba.njit(cache=True)
def end_noop(cs, obs, term, ep, k, out):  # type: ignore[no-untyped-def]
    """Do nothing at an episode's end; never hand back to Python."""
    return False


class CompiledControl(NamedTuple):
    """The compiled form of a controller: its numba hooks and the arrays they share."""

    ask: Any
    decide: Any
    observe: Any
    state: tuple[Any, ...]
    start: Any = start_noop
    end: Any = end_noop
    row: Any = qk.row_carry
    next_row: Any = qk.row_projected

    @property
    def own_rows(self) -> bool:
        """True when the controller picks the Q rows itself (the compiled loop only)."""
        return self.row is not qk.row_carry or self.next_row is not qk.row_projected


@numba.njit(cache=True)
def ask_noop(cs, obs, key, row, q, n, mean, var, ds_s, ds_o, ds_n, ep, k):  # type: ignore[no-untyped-def]
    """Never ask for help."""
    return False


@numba.njit(cache=True)
def observe_noop(cs, prev, a, src, reward, tau, obs, term, ep, k):  # type: ignore[no-untyped-def]
    """Learn nothing from transitions."""
    return None


@numba.njit(cache=True)
def epsilon_greedy(q: np.ndarray, row: int, eps: float, rng: np.random.Generator):  # type: ignore[no-untyped-def]
    """Return ``(option, source)`` of an epsilon-greedy choice (the draws of ``qk.select``)."""
    a = qk.explore(q, eps, rng)
    if a >= 0:
        return a, EXPLORATION
    return qk.greedy(q, row, rng), Q_LEARNER


@numba.njit(cache=True)
def q_confidence(var: np.ndarray, n: np.ndarray, row: int, a: int) -> float:
    """Return the Q-learner's confidence in ``Q(row, a)``: ``1 / variance`` (thesis 3.5.2).

    0 for an estimate updated fewer than twice (no variance yet), ``inf`` for a
    variance of exactly 0 after two or more updates.
    """
    if n[row, a] < 2:
        return 0.0
    v = var[row, a]
    if v <= 0.0:
        return np.inf
    return 1.0 / v


class KernelController(Controller):
    """A controller given by numba functions (see "Writing a compiled controller")."""

    def compiled(self) -> CompiledControl:
        """Return the kernels and the arrays they read (valid after :meth:`start`)."""
        raise NotImplementedError

    def _call_args(self, d: Decision) -> tuple[Any, ...]:
        L = d.learner
        ds = L.instructions_
        return (
            np.asarray(d.obs, dtype=np.int64),
            int(d.key),
            int(d.row),
            L.q_,
            L.counts_,
            L.q_mean_,
            L.q_var_,
        ), (ds.states, ds.options, int(ds.meta[0]))

    def wants_instruction(self, d: Decision) -> bool:
        """Call the ``ask`` kernel."""
        c = self.compiled()
        head, (s, o, m) = self._call_args(d)
        return bool(c.ask(c.state, *head, s, o, m, d.episode, d.index))

    def choose(self, d: Decision, instruction: Instruction | None) -> tuple[int, int]:
        """Call the ``decide`` kernel."""
        c = self.compiled()
        head, (s, o, m) = self._call_args(d)
        instr = -1 if instruction is None or instruction.option is None else instruction.option
        eps = 0.0 if d.evaluation else float(d.learner.epsilon)
        a, src = c.decide(c.state, *head, instr, s, o, m, d.episode, d.index, eps, d.rng)
        return int(a), int(src)

    def observe(
        self,
        d: Decision,
        option: int,
        source: int,
        reward: float,
        tau: int,
        next_obs: np.ndarray,
        terminal: bool,
    ) -> None:
        """Call the ``observe`` kernel."""
        c = self.compiled()
        prev = np.asarray(d.obs, dtype=np.int64)
        nxt = np.asarray(next_obs, dtype=np.int64)
        c.observe(
            c.state, prev, option, source, float(reward), int(tau), nxt, bool(terminal),
            d.episode, d.index,
        )  # fmt: skip

    def episode_start(self, obs: np.ndarray, episode: int) -> bool:
        """Call the ``start`` kernel."""
        c = self.compiled()
        if c.own_rows:
            raise MLNValueError(
                f"The controller {self.name!r} picks its Q rows itself: it runs in the "
                "compiled loop only (a domain env of domains/, a compiled instructor)."
            )
        return bool(c.start(c.state, np.asarray(obs, dtype=np.int64), int(episode)))

    def episode_end(
        self, obs: np.ndarray, terminal: bool, episode: int, n_decisions: int, out: np.ndarray
    ) -> bool:
        """Call the ``end`` kernel."""
        c = self.compiled()
        o = np.asarray(obs, dtype=np.int64)
        return bool(c.end(c.state, o, bool(terminal), int(episode), int(n_decisions), out))


# --------------------------------------------------------------- the two basics
@numba.njit(cache=True)
def _decide_follow(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    if instr >= 0:
        return instr, INSTRUCTION
    return epsilon_greedy(q, row, eps, rng)


_EMPTY = (np.zeros(1, dtype=np.int64),)


class FollowInstructions(KernelController):
    """SMDP-Q that follows the instructions when they are given (the thesis's fair baseline).

    Thesis 3.5.3: "the SMDP Q-learner follows the same set of instructions
    whenever available"; otherwise epsilon-greedy in Q. It builds no model.
    """

    name = "follow-instructions"

    def compiled(self) -> CompiledControl:
        """Return the kernels (no model, no state)."""
        return CompiledControl(ask_noop, _decide_follow, observe_noop, _EMPTY)


__all__ = [
    "EXPLORATION",
    "INSTRUCTION",
    "MODEL",
    "Q_LEARNER",
    "SOURCES",
    "CompiledControl",
    "Controller",
    "Decision",
    "FollowInstructions",
    "KernelController",
    "ask_noop",
    "end_noop",
    "epsilon_greedy",
    "observe_noop",
    "q_confidence",
    "start_noop",
]
