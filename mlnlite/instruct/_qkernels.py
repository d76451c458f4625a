"""Compiled inner loops of SMDP Q-learning over integer-encoded (projected) states.

The Q table is a set of dense arrays indexed by *row*; a typed dict maps a
projected state's integer key to its row, rows being added on first visit.
So a learner can work on any projection, however large its nominal space,
while paying only for the states it meets.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np
from numba import types
from numba.typed import Dict


def new_index() -> Dict:
    """Return an empty key -> row map the kernels can use."""
    return Dict.empty(key_type=types.int64, value_type=types.int64)


@numba.njit(cache=True)
def row_of(index: Dict, keys: np.ndarray, meta: np.ndarray, key: int) -> int:
    """Return the row of ``key``, adding a row (initialised by the caller) when new."""
    if key in index:
        return index[key]
    r = meta[0]
    index[key] = r
    keys[r] = key
    meta[0] = r + 1
    return r


@numba.njit(cache=True)
def state_key(state: np.ndarray, cols: np.ndarray, mult: np.ndarray) -> int:
    """Return the mixed-radix key of the projection of ``state``."""
    k = 0
    for i in range(cols.shape[0]):
        k += state[cols[i]] * mult[i]
    return k


# The row forms index the table in place (no row view): they run at every decision.
@numba.njit(cache=True)
def greedy(q: np.ndarray, row: int, rng: np.random.Generator) -> int:
    """Return an option of maximal value in row ``row``, ties broken uniformly at random.

    One draw from ``rng`` only when two or more options tie.
    """
    n_a = q.shape[1]
    best = q[row, 0]
    ties = 1
    for a in range(1, n_a):
        v = q[row, a]
        if v > best:
            best, ties = v, 1
        elif v == best:
            ties += 1
    k = min(int(rng.random() * ties), ties - 1) if ties > 1 else 0
    for a in range(n_a):
        if q[row, a] == best:
            if k == 0:
                return a
            k -= 1
    return 0


@numba.njit(cache=True)
def first_argmax(q: np.ndarray, row: int) -> int:
    """Return the lowest-index option of maximal value in row ``row``."""
    b = 0
    for a in range(1, q.shape[1]):
        if q[row, a] > q[row, b]:
            b = a
    return b


@numba.njit(cache=True)
def argmax_first(p: np.ndarray) -> int:
    """Return the lowest index of a maximal entry of the (contiguous) vector ``p``; no draw."""
    return first_argmax(p.reshape((1, p.shape[0])), 0)


@numba.njit(cache=True)
def argmax_random(p: np.ndarray, rng: np.random.Generator) -> int:
    """Return an index of a maximal entry of ``p``, ties broken uniformly at random.

    One draw from ``rng`` only when two or more entries tie.
    """
    return greedy(p.reshape((1, p.shape[0])), 0, rng)


@numba.njit(cache=True)
def explore(q: np.ndarray, eps: float, rng: np.random.Generator) -> int:
    """Return a uniformly drawn option with probability ``eps``, else -1."""
    if rng.random() < eps:
        return min(int(rng.random() * q.shape[1]), q.shape[1] - 1)
    return -1


@numba.njit(cache=True)
def select(q: np.ndarray, row: int, eps: float, rng: np.random.Generator) -> int:
    """Epsilon-greedy choice: a uniform option with probability ``eps``, else greedy."""
    a = explore(q, eps, rng)
    return a if a >= 0 else greedy(q, row, rng)


@numba.njit(cache=True)
def update(
    q: np.ndarray,
    n: np.ndarray,
    mean: np.ndarray,
    var: np.ndarray,
    row: int,
    a: int,
    reward: float,
    discount: float,
    next_row: int,
    terminal: bool,
    alpha: float,
    beta: float,
) -> None:
    """Apply thesis eq. 2.2 to ``Q(row, a)`` and track its running mean and variance.

    ``discount`` is ``gamma ** tau``. The mean and variance are exponentially
    weighted (rate ``beta``) over the successive values of the estimate, so they
    forget the transient: a low variance says the estimate has settled. The
    variance starts at the square of the first move away from the initial value
    (not at 0), so that a few small updates do not look settled: it must decay
    from the scale of that first correction.
    """
    target = reward
    if not terminal:
        m = q[next_row, 0]
        for b in range(1, q.shape[1]):
            m = max(m, q[next_row, b])
        target += discount * m
    old = q[row, a]
    new = (1.0 - alpha) * old + alpha * target
    q[row, a] = new
    n[row, a] += 1
    if n[row, a] == 1:
        mean[row, a] = new
        var[row, a] = (new - old) * (new - old)
    else:
        d = new - mean[row, a]
        mean[row, a] += beta * d
        var[row, a] = (1.0 - beta) * (var[row, a] + beta * d * d)


@numba.njit(cache=True)
def _init_row(q: np.ndarray, r: int, q_init: float) -> None:
    for a in range(q.shape[1]):
        q[r, a] = q_init


@numba.njit(cache=True)
def no_instruct(ins, obs, key, ep, k, asked, rng):  # type: ignore[no-untyped-def]
    """Give no instruction (the instructor kernel of a loop without an instructor)."""
    return -1


# ---------------------------------------------------------------- the one loop
# The compiled loop's arguments, grouped (numba takes named tuples of arrays and
# scalars as they are). Each group is made once per ``fit`` chunk in Python.
class EnvArrays(NamedTuple):
    """The domain's side: its parameters, per-episode starts, state and generator."""

    params: np.ndarray
    starts: np.ndarray
    state: np.ndarray
    rng: np.random.Generator


class QTable(NamedTuple):
    """The learner's Q table: key -> row map, row keys, rows in use, values and statistics."""

    index: Any
    keys: np.ndarray
    meta: np.ndarray
    q: np.ndarray
    n: np.ndarray
    mean: np.ndarray
    var: np.ndarray


class Projections(NamedTuple):
    """Mixed-radix keys: the learner's projection (Q rows) and the full one (tables)."""

    cols: np.ndarray
    mult: np.ndarray
    fcols: np.ndarray
    fmult: np.ndarray


class LoopConfig(NamedTuple):
    """The learner's constants, whether an instructor is consulted, which episodes to run."""

    alpha: float
    eps: float
    beta: float
    gamma: float
    q_init: float
    max_steps: int
    first_reset: bool
    instruct: bool
    ep0: int
    ep1: int
    ep_off: int


class Dataset(NamedTuple):
    """``D_I``: episode, decision, option and observation of each instruction; ``meta[0]`` rows."""

    episodes: np.ndarray
    decisions: np.ndarray
    options: np.ndarray
    states: np.ndarray
    meta: np.ndarray


class Outputs(NamedTuple):
    """Per-episode outputs of the loop.

    Return, discounted return, options, time, decisions by source, requests
    for help, and the controller's own columns (``ctl``).
    """

    ret: np.ndarray
    disc: np.ndarray
    steps: np.ndarray
    time: np.ndarray
    src: np.ndarray
    req: np.ndarray
    ctl: np.ndarray


@numba.njit(cache=True)
def row_carry(cs, tab, state, carried, rng):  # type: ignore[no-untyped-def]
    """Return the row of a decision: the next-state row the last step found (the default)."""
    return carried


@numba.njit(cache=True)
def row_projected(cs, tab, proj, state, q_init):  # type: ignore[no-untyped-def]
    """Return the row of ``state``'s projection, added on first visit (the default)."""
    r0 = tab.meta[0]
    row = row_of(tab.index, tab.keys, tab.meta, state_key(state, proj.cols, proj.mult))
    if row == r0:
        _init_row(tab.q, row, q_init)
    return row


# Not cached: numba cannot match a cache entry for functions taking dispatchers
# (the domain's, controller's and instructor's kernels) as arguments. This is the
# loop's one source: :func:`run_loop` compiles it, with the hooks named as
# globals, into a generated module that numba caches (mlnlite.instruct._loopgen),
# and calls it here only for hooks that cannot be imported by name.
@numba.njit(cache=False)
def run_controlled(
    reset_k,
    step_k,
    ask_k,
    decide_k,
    observe_k,
    start_k,
    end_k,
    row_k,
    next_row_k,
    instruct_k,
    cs,
    ins,
    env: EnvArrays,
    tab: QTable,
    proj: Projections,
    cfg: LoopConfig,
    rng,
    irng,
    ds: Dataset,
    out: Outputs,
):  # type: ignore[no-untyped-def]
    """Run episodes ``cfg.ep0 .. cfg.ep1 - 1`` with per-decision control; return the first not run.

    The loop of :mod:`mlnlite.instruct.control`: at an episode's start the
    controller's ``start`` hook, which may make it an evaluation episode
    (greedy, no instructor, no Q update); at each decision the controller's
    ``row`` hook gives the Q row (by default the row of the projected state),
    then ask, instruct (record in ``D_I``), decide, execute (an instruction
    overrides), find the next state's row (``next_row``), update Q on every
    executed option, observe; at the episode's end the controller's ``end``
    hook, which writes its per-episode columns and may return True to hand
    control back to Python before the next episode (e.g. to refit a model).
    Returns early, before an episode, when the Q table or ``D_I`` might not hold
    one more. ``ep`` indexes the outputs; the instructor, the controller and
    ``D_I`` see episode ``ep + cfg.ep_off`` (episodes of earlier calls count).
    """
    cap = tab.q.shape[0]
    dcap = ds.options.shape[0]
    n_obs = ds.states.shape[1]
    max_steps = cfg.max_steps
    q, n, mean, var = tab.q, tab.n, tab.mean, tab.var
    prev = np.empty(n_obs, dtype=np.int64)
    state = env.state
    for ep in range(cfg.ep0, cfg.ep1):
        if tab.meta[0] + max_steps + 1 > cap or ds.meta[0] + max_steps > dcap:
            return ep
        if ep > cfg.ep0 or cfg.first_reset:
            reset_k(state, env.params, env.rng, env.starts[ep % env.starts.shape[0]])
        e = ep + cfg.ep_off
        frozen = start_k(cs, state[:n_obs], e)
        eps = 0.0 if frozen else cfg.eps
        consult = cfg.instruct and not frozen
        nxt = next_row_k(cs, tab, proj, state, cfg.q_init)
        total = 0.0
        disc = 0.0
        g_acc = 1.0
        t = 0
        k = 0
        term = False
        while True:
            row = row_k(cs, tab, state, nxt, rng)
            obs = state[:n_obs]
            fkey = state_key(state, proj.fcols, proj.fmult)
            m = ds.meta[0]
            asked = ask_k(cs, obs, fkey, row, q, n, mean, var, ds.states, ds.options, m, e, k)
            if asked:
                out.req[ep] += 1
            instr = instruct_k(ins, obs, fkey, e, k, asked, irng) if consult else -1
            if instr >= 0:
                ds.episodes[m] = e
                ds.decisions[m] = k
                ds.options[m] = instr
                ds.states[m, :] = obs
                m += 1
                ds.meta[0] = m
            a, src = decide_k(
                cs, obs, fkey, row, q, n, mean, var, instr, ds.states, ds.options, m, e, k,
                eps, rng,
            )  # fmt: skip
            if instr >= 0:
                a, src = instr, 0
            out.src[ep, src] += 1
            prev[:] = obs
            reward, tau, term = step_k(state, a, env.params, env.rng)
            k += 1
            t += tau
            total += reward
            disc += g_acc * reward
            g = cfg.gamma**tau
            g_acc *= g
            nxt = next_row_k(cs, tab, proj, state, cfg.q_init)
            if not frozen:
                update(q, n, mean, var, row, a, reward, g, nxt, term, cfg.alpha, cfg.beta)
            observe_k(cs, prev, a, src, reward, tau, state[:n_obs], term, e, k - 1)
            if term or k >= max_steps:
                break
        out.ret[ep] = total
        out.disc[ep] = disc
        out.steps[ep] = k
        out.time[ep] = t
        if end_k(cs, state[:n_obs], term, e, k, out.ctl[ep]):
            return ep + 1
    return cfg.ep1


class LoopHooks(NamedTuple):
    """The kernels the loop calls: the domain's, the controller's and the instructor's."""

    reset: Any
    step: Any
    ask: Any
    decide: Any
    observe: Any
    start: Any
    end: Any
    row: Any
    next_row: Any
    instruct: Any


def run_loop(
    hooks: LoopHooks,
    cs: Any,
    ins: Any,
    env: EnvArrays,
    tab: QTable,
    proj: Projections,
    cfg: LoopConfig,
    rng: np.random.Generator,
    irng: np.random.Generator,
    ds: Dataset,
    out: Outputs,
) -> int:
    """Run :func:`run_controlled` with ``hooks``: the cached specialised loop where there is one.

    Returns the first episode not run (see :func:`run_controlled`).
    """
    from mlnlite.instruct._loopgen import specialised

    loop = specialised(hooks)
    if loop is None:
        return run_controlled(*hooks, cs, ins, env, tab, proj, cfg, rng, irng, ds, out)
    return loop(cs, ins, env, tab, proj, cfg, rng, irng, ds, out)
