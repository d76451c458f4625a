"""Algorithm 2 on the Sorter, compiled: the hooks of its controller on the core loop.

:class:`~mlnlite.instruct.sorter.controller.Algorithm2` runs in the framework's
one episode loop (:func:`mlnlite.instruct._qkernels.run_controlled`) through
the hooks here: ``ask`` measures every candidate's confidence (eq. 4.1 or the
calibrated one) and asks for help when all are below the threshold, ``decide``
lets the most confident candidate choose and binds the reduced-space
Q-learner, ``observe`` updates that Q-learner, the reward-aware reliability
and the wrong-drop count, and ``end`` bootstraps a truncated episode's last
reduced-space update, writes the per-episode columns and hands back to Python
when the MLNs are due to be (re)fitted. The instruction models are compiled
lookups, so a decision costs microseconds.

With ``cfg[C_CHECK]`` (``Algorithm2(model_check="failures")``, ours, session 9)
``decide`` also keeps the episode's trail of decisions and a Q-learner over the
relational key, and ``observe`` strikes off a model's option at a relational
key once its choice there failed (:func:`record_failure`); where a struck
option is at a model's top, that Q-learner decides (:func:`confidences`).
"""

from __future__ import annotations

import numba
import numpy as np

from domains.sorter import BOTAT, CARRY, DROP, PICKUP, relational_key
from mlnlite.instruct._qkernels import argmax_first, argmax_random, explore, update
from mlnlite.instruct.arbitration import attribute_late
from mlnlite.instruct.sorter.confidence import (
    egreedy_dist,
    margin,
    margin_distinct,
    p_best,
    softmax_dist,
)
from mlnlite.instruct.sorter.gestures import deictic_key

# Who chose an option: the controller's sources (the per-episode counts' columns).
INSTRUCTION, PI, PHI, QLEARNER, EXPLORE = 0, 1, 2, 3, 4
SOURCES = ("instruction", "pi", "phi", "q", "explore")
# Configuration vector slots.
(C_EPS, C_ALPHA, C_BETA, C_TEMP, C_SCALE, C_QINIT, C_GAMMA, C_NOISE, C_ASK, C_CONF) = range(10)
(C_USE_PI, C_USE_PHI, C_NCOL, C_MAXSTEPS, C_NTRAIN, C_BUDGET, C_REFIT) = range(10, 17)
# Who wins a tie of confidences: 0 = the Q-learner, then pi (the default); 1 = the
# instruction models, pi before Phi (see :mod:`.confidence`, "Ties").
C_TIES = 17
# How the pi-model's eq. 4.1 margin reads options it gives equal probability:
# 0 = as doubt (the thesis), 1 = as one recommendation (:func:`.confidence.margin_distinct`).
C_MARGIN = 18
# Whether a model's failed choices strike its option off at their relational key
# (0 = never, the thesis; 1 = :func:`struck_off` / :func:`record_failure`).
C_CHECK = 19
# Where the Q-learner explores after the training period: 0 = at every decision it
# makes (the thesis); 1 = only where no instruction model names its greedy option
# (:func:`endorsed`; ours, session 10).
C_EXPLORE = 20
# Who decides where the teacher is silent in the training period: 0 = the
# Q-learner (the thesis, whose teacher speaks at every training decision); 1 =
# Algorithm 2's arbitration with the models learned from the instructions so far
# (ours, session 10; refitted after each training episode once a silence was met).
C_SILENT = 21
# How the pi-model's choice among options it gives equal probability is made: 0 =
# uniformly at random (the thesis); 1 = among them, the options whose gesture the
# Phi-model's attention ranks highest (:func:`pi_choice_values`; ours, session 11).
C_PI_TIES = 22
CFG_SIZE = 23
TIES = ("q", "models")
MODEL_MARGINS = ("eq4.1", "distinct")
MODEL_CHECKS = ("none", "failures")
EXPLORATIONS = ("always", "unendorsed")
SILENT_TRAINING = ("q", "models")
PI_TIES = ("random", "attention")
# Scratch slots of the controller (one float vector; the per-episode ones are reset
# at each episode's start, S_ASKED and S_SILENT count over the whole run).
S_CONF = 0  # 0..2: this decision's confidences of pi, Phi, Q
S_CONF_SUM = 3  # 3..5: their sums over the episode
S_WRONG = 6  # drops into a basket of another colour this episode
S_ASKED_EP = 7  # an asked-for instruction came this episode
S_ASKED = 8  # asked-for instructions so far (the budget's count)
S_CACHED, S_SRC, S_X, S_MROW = 9, 10, 11, 12  # the choice ``ask`` measured
S_PEND = 13  # 13..16: the reduced-space update waiting for the next binding (key, a, r, g)
S_BIND = 17  # the reduced-space key of this decision
S_TRAIL = 18  # decisions in this episode's trail (model_check)
S_RPEND = 19  # 19..22: the relational Q-learner's update waiting for the next state (row, a, r, g)
S_RROW = 23  # the model row (relational key) of this decision
S_SILENT = 24  # training decisions without an instruction so far, over the run (C_SILENT)
SCRATCH = 25
# pick's code for the Q-learner over the relational key (counted as QLEARNER).
RELATIONAL = 5
# The Sorter's parameter vector (domains.sorter): the wrong-drop and action rewards.
P_WRONG, P_ACTION = 5, 6


@numba.njit(cache=True)
def fill_index(index, keys: np.ndarray, rows: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """Set ``index[keys[i]] = rows[i]`` for every ``i``.

    A typed dict filled from Python costs microseconds per item; a table has thousands.
    """
    for i in range(len(keys)):
        index[keys[i]] = rows[i]


@numba.njit(cache=True)
def carry_rows(old_index, old_q: np.ndarray, new_index, new_q: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """Copy ``old_q``'s row of every key of ``old_index`` that ``new_index`` has to its new row."""
    for k, r in old_index.items():
        if k in new_index:
            new_q[new_index[k]] = old_q[r]


@numba.njit(cache=True)
def _q_dist(
    code: int,
    q: np.ndarray,
    mean: np.ndarray,
    var: np.ndarray,
    n: np.ndarray,
    eps: float,
    temp: float,
    scale: float,
    out: np.ndarray,
) -> float:
    """Fill a Q-learner's action distribution; return its confidence."""
    if code == 0:
        egreedy_dist(q, eps, out)
        return margin(out)
    if code == 1:
        softmax_dist(q, temp, out)
        return margin(out)
    p_best(mean, var, n.astype(np.float64), scale, out)
    return out[argmax_first(q)]


@numba.njit(cache=True)
def _pi_reading(state: np.ndarray, e: int) -> int:
    if state[BOTAT] == e:
        return PICKUP if e < 3 else DROP
    return 2 + e


@numba.njit(cache=True)
def _gesture(state: np.ndarray, a: int) -> int:
    if a in (PICKUP, DROP):
        return state[BOTAT]
    return a - 2


@numba.njit(cache=True)
def n_top(values: np.ndarray) -> int:
    """Return how many entries equal the maximum (the options :func:`pick` draws among)."""
    best = values[0]
    for v in values:
        best = max(best, v)
    n = 0
    for v in values:
        if v == best:
            n += 1
    return n


@numba.njit(cache=True)
def struck_off(values: np.ndarray, mask: int) -> bool:
    """Return whether an option at the top of ``values`` is in ``mask``.

    ``mask`` has bit ``a`` set for every option struck off at the state. The
    model's choice is drawn among its top options (exact ties, as :func:`pick`
    draws), so it is out when any of them could be a choice that failed there.
    """
    if mask == 0:
        return False
    best = values[0]
    for v in values:
        best = max(best, v)
    hit = False
    for a in range(values.shape[0]):
        if values[a] == best and (mask >> a) & 1:
            hit = True
    return hit


@numba.njit(cache=True)
def unique_top(values: np.ndarray) -> int:
    """Return the index of the strict maximum of ``values`` (-1 when two or more tie)."""
    return argmax_first(values) if n_top(values) == 1 else -1


@numba.njit(cache=True)
def pi_choice_values(state, pi_row, att_row, by_attention, out):  # type: ignore[no-untyped-def]
    """Fill ``out`` with the values the pi-model's choice is drawn among (their top).

    Without ``by_attention`` (the thesis) they are the pi-model's probabilities
    ``pi_row``. With it (``cfg[C_PI_TIES] == 1``; ours, session 11), where the
    pi-model gives two or more options its top probability, the choice among
    them follows the other reading of the same gesture: each tied option is
    scored by the Phi-model's attention ``att_row`` at the entity the teacher
    would point at for it (:func:`_gesture`), and ``out`` is 1 at the tied
    options of the highest score, 0 elsewhere. A strict top, or attention that
    ties too, leaves the pi-model's top set unchanged.
    """
    out[:] = pi_row
    if not by_attention or n_top(pi_row) < 2:
        return
    best = pi_row[0]
    for v in pi_row:
        best = max(best, v)
    top_att = -1.0
    for a in range(pi_row.shape[0]):
        if pi_row[a] == best:
            top_att = max(top_att, att_row[_gesture(state, a)])
    for a in range(pi_row.shape[0]):
        keep = pi_row[a] == best and att_row[_gesture(state, a)] == top_att
        out[a] = 1.0 if keep else 0.0


@numba.njit(cache=True)
def pi_choice(state, pi_row, att_row, by_attention):  # type: ignore[no-untyped-def]
    """Return :func:`pi_choice_values` of ``pi_row``: ``pi_row`` itself where nothing changes.

    Without ``by_attention`` (the thesis, the default) or at a strict top the
    values are the pi-model's own, so the decision's hot path allocates nothing.
    """
    if not by_attention or n_top(pi_row) < 2:
        return pi_row
    out = np.empty(pi_row.shape[0])
    pi_choice_values(state, pi_row, att_row, True, out)
    return out


@numba.njit(cache=True)
def endorsed(cfg, state, x, mrow, qvals, qp, pi_tab, mask, att_tab) -> bool:  # type: ignore[no-untyped-def]
    """Return whether an instruction model names the Q-learner's greedy option at ``state``.

    ``qvals`` is the deciding Q-learner's row (the plain one's, or the
    relational one's where a model failed). Endorsed: its strict maximum is the
    strict top of the pi-model's choice (:func:`pi_choice_values`) or of the Phi-model's
    reduced-space values at the attended entity ``x``, and that option is not
    struck off at the state (``mask``, model_check). Where it is, the
    teacher's generalisation and the rewards name one option, and the
    Q-learner does not explore there (``cfg[C_EXPLORE] == 1``; ours, session 10).
    """
    g = unique_top(qvals)
    if g < 0 or mrow < 0 or (mask >> g) & 1:
        return False
    by_attention = cfg[C_PI_TIES] > 0
    if cfg[C_USE_PI] > 0 and unique_top(pi_choice(state, pi_tab[mrow], att_tab[mrow],
                                                  by_attention)) == g:  # fmt: skip
        return True
    if cfg[C_USE_PHI] > 0 and x >= 0:
        return unique_top(qp[deictic_key(state, x, int(cfg[C_NCOL]))]) == g
    return False


@numba.njit(cache=True)
def exploration_rate(cfg, src, state, x, mrow, qrow, q, qp, pi_tab, veto, qr, eps,  # type: ignore[no-untyped-def]
                     att_tab) -> float:  # fmt: skip
    """Return the Q-learner's epsilon at this decision after the training period.

    ``eps`` (the thesis: wherever the Q-learner decides), or 0 with
    ``cfg[C_EXPLORE] == 1`` where an instruction model endorses its greedy
    option (:func:`endorsed`).
    """
    if cfg[C_EXPLORE] == 0 or PI <= src <= PHI:
        return eps
    mask = np.int64(0)
    if mrow >= 0 and cfg[C_CHECK] > 0:
        rk = relational_key(state)
        if rk in veto:
            mask = veto[rk]
    qvals = qr[mrow] if src == RELATIONAL else q[qrow]
    return 0.0 if endorsed(cfg, state, x, mrow, qvals, qp, pi_tab, mask, att_tab) else eps


@numba.njit(cache=True)
def strike(veto, rk: int, a: int) -> None:
    """Strike option ``a`` off at relational key ``rk``."""
    bit = np.int64(1) << np.int64(a)
    if rk in veto:
        veto[rk] = veto[rk] | bit
    else:
        veto[rk] = bit


@numba.njit(cache=True)
def record_choice(trail, n: int, rk: int, a: int, src: int, drawn: bool) -> int:
    """Append one decision of this episode to ``trail``; return the new length.

    ``trail[0]`` the state's relational key, ``trail[1]`` the option when a
    model (pi or Phi) chose it (else -1), ``trail[2]`` 1 when the choice was drawn at
    random (exploration, a tie broken at random) or given (an instruction).
    """
    if n >= trail.shape[1]:
        return n
    trail[0, n] = rk
    trail[1, n] = a if PI <= src <= PHI else -1
    given = drawn or src == EXPLORE
    if src == INSTRUCTION:
        given = True
    trail[2, n] = 1 if given else 0
    return n + 1


@numba.njit(cache=True)
def record_failure(veto, trail, n, prev, a, src, reward, obs, term, action_reward):  # type: ignore[no-untyped-def]
    """Strike off the models' choices that failed; return how many were struck.

    Two failures (ours, session 9; ``model_check="failures"``):

    * punished: a model (pi or Phi) chose ``a`` at ``prev`` and the reward is
      below the plain action reward (a wrong drop): ``a`` is struck off at
      ``prev``'s relational key;
    * a cycle closed without a random choice: ``obs`` is a state of this
      episode's ``trail`` (within an episode the colours are fixed, so the
      relational key names the state), and no decision since that visit was
      drawn at random or given. The dynamics are deterministic, the pi-model
      a fixed function of the relational key (between fits) and the
      Phi-model's attention too, so the same choices would close the same
      cycle again; each model choice in it is struck off at its key (an
      option that leaves the state unchanged is a cycle of one decision). The
      Phi-model's reduced-space Q-learner is keyed by absolute colours, so
      after a colour replacement it would meet the same failure afresh.
    """
    struck = 0
    if PI <= src <= PHI and reward < action_reward:
        strike(veto, relational_key(prev), a)
        struck += 1
    if term or n == 0:
        return struck
    rk = relational_key(obs)
    j = n - 1
    while j >= 0 and trail[0, j] != rk:
        j -= 1
    if j < 0:
        return struck
    for i in range(j, n):
        if trail[2, i] != 0:
            return struck
    for i in range(j, n):
        if trail[1, i] >= 0:
            strike(veto, trail[0, i], trail[1, i])
            struck += 1
    return struck


@numba.njit(cache=True)
def confidences(state, cfg, qrow, q, qn, qmean, qvar, qp, qpn, qpmean, qpvar, mi, pi_tab, att_tab,
                rel, confs, veto):  # fmt: skip
    """Measure every candidate's confidence at ``state``; return ``(source, binding, model row)``.

    The source is the most confident candidate (ties go to the Q-learner, then
    the pi-model; with ``cfg[C_TIES]`` set, to the pi-model, then the
    Phi-model), the binding is the entity the Phi-model attends to (the
    reduced-space Q-learner's), the model row that of ``state`` in the compiled
    lookups (-1 without models). ``confs`` receives the confidence of pi, Phi
    and Q (``-1`` for a model not in use, and, with ``cfg[C_CHECK]``, for a
    model whose top option was struck off at the state's relational key in
    ``veto``: the source is then ``RELATIONAL``, the Q-learner over the
    relational key, whatever the other confidences). Draws nothing; with the
    calibrated confidence it updates the reliability where the Q-learner is sure.
    """
    code = int(cfg[C_CONF])
    eps, temp, scale = cfg[C_EPS], cfg[C_TEMP], cfg[C_SCALE]
    nc = int(cfg[C_NCOL])
    use_pi, use_phi = cfg[C_USE_PI] > 0, cfg[C_USE_PHI] > 0
    dq = np.empty(8)
    conf_q = _q_dist(code, q[qrow], qmean[qrow], qvar[qrow], qn[qrow], eps, temp, scale, dq)
    confs[:] = -1.0
    confs[2] = conf_q
    greedy = argmax_first(q[qrow])
    x = -1
    row = -1
    mask = np.int64(0)
    failed = False
    if use_pi or use_phi:
        rk = relational_key(state)
        if cfg[C_CHECK] > 0 and rk in veto:
            mask = veto[rk]
        if rk not in mi:
            raise ValueError("a Sorter state is missing from the compiled model table")
        row = mi[rk]
        x = argmax_first(att_tab[row])
    dpi = np.zeros(8)
    if use_pi:
        dpi[:] = pi_tab[row]
        choice = pi_choice(state, dpi, att_tab[row], cfg[C_PI_TIES] > 0)  # drawn among
        if code == 2:
            a_pi = argmax_first(dpi)
            confs[0] = (
                dpi[a_pi] * (rel[0, a_pi, 0] + 1.0) / (rel[0, a_pi, 0] + rel[0, a_pi, 1] + 2.0)
            )
        elif cfg[C_MARGIN] > 0:
            confs[0] = margin_distinct(dpi)
        else:
            confs[0] = margin(dpi)
        if struck_off(choice, mask):
            confs[0] = -1.0
            failed = True
    dphi = np.zeros(8)
    if use_phi:
        # The Phi-MLN picks the entity to attend; the reduced-space Q-learner at
        # rho_x(s) gives the action distribution (lifted unchanged).
        k = deictic_key(state, x, nc)
        c = _q_dist(code, qp[k], qpmean[k], qpvar[k], qpn[k], eps, temp, scale, dphi)
        if code == 2:
            g = argmax_first(qp[k])
            c = att_tab[row][x] * dphi[g]
            dphi[:] = 0.0
            dphi[g] = 1.0
            confs[1] = c * (rel[1, g, 0] + 1.0) / (rel[1, g, 0] + rel[1, g, 1] + 2.0)
        else:
            confs[1] = c
        if struck_off(qp[k], mask):  # Phi's choice is drawn among qp[k]'s top options
            confs[1] = -1.0
            failed = True
    # Most confident candidate; the Q-learner wins ties, then pi (or, with
    # C_TIES, pi wins ties, then Phi, and the Q-learner only when strictly ahead).
    if cfg[C_TIES] > 0 and (use_pi or use_phi):
        if use_pi:
            best, src = confs[0], PI
            if use_phi and confs[1] > best:
                best, src = confs[1], PHI
        else:
            best, src = confs[1], PHI
        if conf_q > best:
            best, src = conf_q, QLEARNER
    else:
        best, src = conf_q, QLEARNER
        if use_pi and confs[0] > best:
            best, src = confs[0], PI
        if use_phi and confs[1] > best:
            best, src = confs[1], PHI
    if failed:
        # A model failed here (model_check): the rewards decide, through the
        # Q-learner over the relational key (it keeps what it learns across colourings).
        src = RELATIONAL
    if code == 2 and (use_pi or use_phi) and dq[greedy] > 0.95:
        # Reliability: where the Q-learner is sure, does each model agree with it?
        if use_pi:
            ap = argmax_first(dpi)
            rel[0, ap, 0 if ap == greedy else 1] += 1.0
        if use_phi:
            af = argmax_first(dphi)
            rel[1, af, 0 if af == greedy else 1] += 1.0
    return src, x, row


@numba.njit(cache=True)
def pick(src, x, mrow, state, nc, qrow, q, qp, pi_tab, eps, rng, qr, att_tab, by_attention):  # type: ignore[no-untyped-def]
    """Return ``(option, source)`` of the chosen candidate (its ties broken at random).

    The pi-model's ties are first narrowed by the attention with ``by_attention``
    (:func:`pi_choice_values`).

    The Q-learner explores with probability ``eps`` (source ``EXPLORE``); the
    one over the relational key (``RELATIONAL``, values ``qr[mrow]``) likewise,
    and its choices count as the Q-learner's.
    """
    if src == PI:
        return argmax_random(pi_choice(state, pi_tab[mrow], att_tab[mrow], by_attention), rng), PI
    if src == PHI:
        return argmax_random(qp[deictic_key(state, x, nc)], rng), PHI
    a = explore(q, eps, rng)
    if a >= 0:
        return a, EXPLORE
    if src == RELATIONAL:
        return argmax_random(qr[mrow], rng), QLEARNER
    return argmax_random(q[qrow], rng), QLEARNER


@numba.njit(cache=True)
def decide(state, cfg, qrow, q, qn, qmean, qvar, qp, qpn, qpmean, qpvar, mi, pi_tab, att_tab, rel,
           rng, confs, veto, qr):  # fmt: skip
    """Algorithm 2's post-training choice at one state: ``(option, source, binding)``.

    :func:`confidences`, then :func:`pick` with the learner's epsilon
    ``cfg[C_EPS]`` (:func:`exploration_rate`).
    """
    src, x, mrow = confidences(state, cfg, qrow, q, qn, qmean, qvar, qp, qpn, qpmean, qpvar, mi,
                               pi_tab, att_tab, rel, confs, veto)  # fmt: skip
    e = exploration_rate(cfg, src, state, x, mrow, qrow, q, qp, pi_tab, veto, qr, cfg[C_EPS],
                         att_tab)  # fmt: skip
    a, src = pick(src, x, mrow, state, int(cfg[C_NCOL]), qrow, q, qp, pi_tab, e, rng, qr, att_tab,
                  cfg[C_PI_TIES] > 0)  # fmt: skip
    return a, src, x


# ------------------------------------------------------ the controller's hooks
# cs = (cfg, qp, qpn, qpmean, qpvar, rel, mi, pi_tab, att_tab, scratch, params, lag, veto,
#       trail, qr)
@numba.njit(cache=True)
def _max_row(q, r):  # type: ignore[no-untyped-def]
    m = q[r, 0]
    for a in range(1, q.shape[1]):
        m = max(m, q[r, a])
    return m


@numba.njit(cache=True)
def ask(cs, obs, key, row, q, n, mean, var, ds_s, ds_o, ds_n, ep, k):  # type: ignore[no-untyped-def]
    """Measure the candidates (after the training period); ask when all are unsure."""
    cfg, qp, qpn, qpm, qpv, rel, mi, pi_tab, att_tab, sc, _params, lag, veto, trail, qr = cs
    sc[S_CACHED] = 0.0
    if ep < cfg[C_NTRAIN]:
        return False
    confs = sc[S_CONF : S_CONF + 3]
    src, x, mrow = confidences(obs, cfg, row, q, n, mean, var, qp, qpn, qpm, qpv, mi, pi_tab,
                               att_tab, rel, confs, veto)  # fmt: skip
    top = confs[0]
    for m in range(3):
        sc[S_CONF_SUM + m] += confs[m]
        top = max(top, confs[m])
    sc[S_CACHED], sc[S_SRC], sc[S_X], sc[S_MROW] = 1.0, src, x, mrow
    if cfg[C_ASK] >= 0.0 and sc[S_ASKED] < cfg[C_BUDGET]:
        return top < cfg[C_ASK]
    return False


@numba.njit(cache=True)
def _decide(cs, obs, key, row, q, n, mean, var, instr, ds_s, ds_o, ds_n, ep, k, eps, rng):  # type: ignore[no-untyped-def]
    """Execute an instruction, or let the most confident candidate choose; bind Q'."""
    cfg, qp, qpn, qpm, qpv, rel, mi, pi_tab, att_tab, sc, _params, lag, veto, trail, qr = cs
    # A teacher known to be late: file the instruction under the state it was meant for.
    attribute_late(lag, obs, key, ep, k, instr, ds_s, ds_o, ds_n)
    nc = int(cfg[C_NCOL])
    x = -1
    training = ep < cfg[C_NTRAIN]
    if training and instr < 0:
        sc[S_SILENT] += 1.0
    # C_SILENT: once models were learned from the training's instructions (after a
    # silence), the training decisions go through the arbitration below too, an
    # instruction overriding it as an asked-for one does.
    early = training and cfg[C_SILENT] > 0 and len(mi) > 0
    if training and not early:
        if instr >= 0:
            a, src = instr, INSTRUCTION
        else:  # a training episode without an instruction: plain epsilon-greedy
            a, src = pick(QLEARNER, -1, -1, obs, nc, row, q, qp, pi_tab, eps, rng, qr, att_tab,
                          False)  # fmt: skip
    else:
        if sc[S_CACHED] > 0.0:
            src, x, mrow = int(sc[S_SRC]), int(sc[S_X]), int(sc[S_MROW])
        else:  # called without ``ask`` (a prediction): measure now, count nothing
            src, x, mrow = confidences(obs, cfg, row, q, n, mean, var, qp, qpn, qpm, qpv, mi,
                                       pi_tab, att_tab, rel, np.empty(3), veto)  # fmt: skip
        # The candidate draws even when an asked-for instruction overrides it,
        # so that asking never shifts the learner's random stream.
        relational = src == RELATIONAL
        e = exploration_rate(cfg, src, obs, x, mrow, row, q, qp, pi_tab, veto, qr, eps, att_tab)
        ties = cfg[C_PI_TIES] > 0
        a, src = pick(src, x, mrow, obs, nc, row, q, qp, pi_tab, e, rng, qr, att_tab, ties)
        if instr >= 0:
            a, src, x = instr, INSTRUCTION, -1
            if not training:
                sc[S_ASKED] += 1.0
                sc[S_ASKED_EP] = 1.0
        if cfg[C_CHECK] > 0:
            if src == PI:
                drawn = n_top(pi_choice(obs, pi_tab[mrow], att_tab[mrow], ties)) > 1
            elif src == PHI:
                drawn = n_top(qp[deictic_key(obs, x, nc)]) > 1
            else:
                drawn = src != QLEARNER or n_top(qr[mrow] if relational else q[row]) > 1
            sc[S_TRAIL] = record_choice(trail, int(sc[S_TRAIL]), relational_key(obs), a, src, drawn)
            # The Q-learner over the relational key: finish the previous update.
            if sc[S_RPEND] >= 0.0:
                pr, pa = int(sc[S_RPEND]), int(sc[S_RPEND + 1])
                target = sc[S_RPEND + 2] + sc[S_RPEND + 3] * _max_row(qr, mrow)
                qr[pr, pa] += cfg[C_ALPHA] * (target - qr[pr, pa])
                sc[S_RPEND] = -1.0
            sc[S_RROW] = mrow
    sc[S_CACHED] = 0.0
    if x < 0:
        x = _gesture(obs, a)
    # The reduced-space Q-learner: finish the previous update now that the
    # binding at this state is known.
    kx = deictic_key(obs, x, nc)
    if sc[S_PEND] >= 0.0:
        pk, pa, pr, pg = int(sc[S_PEND]), int(sc[S_PEND + 1]), sc[S_PEND + 2], sc[S_PEND + 3]
        target = pr + pg * _max_row(qp, kx)
        update(qp, qpn, qpm, qpv, pk, pa, target, 0.0, kx, True, cfg[C_ALPHA], cfg[C_BETA])
        sc[S_PEND] = -1.0
    sc[S_BIND] = kx
    return a, src


@numba.njit(cache=True)
def observe(cs, prev, a, src, reward, tau, obs, term, ep, k):  # type: ignore[no-untyped-def]
    """Count a wrong drop, distrust a punished model choice, queue the reduced-space update."""
    cfg, qp, qpn, qpm, qpv, rel, mi, pi_tab, att_tab, sc, params, lag, veto, trail, qr = cs
    if a == DROP and prev[CARRY] > 0 and obs[CARRY] == 0 and reward == params[P_WRONG]:
        sc[S_WRONG] += 1.0
    if PI <= src <= PHI and reward < params[P_ACTION]:
        # Reward-aware reliability: an option this model chose was punished
        # (below the plain action reward): trust its choices of this option less.
        rel[src - PI, a, 1] += 1.0
    checked = ep >= cfg[C_NTRAIN] or (cfg[C_SILENT] > 0 and len(mi) > 0)
    if cfg[C_CHECK] > 0 and checked:
        # The models' failed choices strike their options off at their relational keys.
        record_failure(veto, trail, int(sc[S_TRAIL]), prev, a, src, reward, obs, term,
                       params[P_ACTION])  # fmt: skip
        r = int(sc[S_RROW])
        if term:
            qr[r, a] += cfg[C_ALPHA] * (reward - qr[r, a])
            sc[S_RPEND] = -1.0
        else:
            sc[S_RPEND], sc[S_RPEND + 1] = r, a
            sc[S_RPEND + 2], sc[S_RPEND + 3] = reward, cfg[C_GAMMA] ** tau
    kx = int(sc[S_BIND])
    if term:
        update(qp, qpn, qpm, qpv, kx, a, reward, 0.0, kx, True, cfg[C_ALPHA], cfg[C_BETA])
        sc[S_PEND] = -1.0
    else:
        sc[S_PEND], sc[S_PEND + 1] = kx, a
        sc[S_PEND + 2], sc[S_PEND + 3] = reward, cfg[C_GAMMA] ** tau


@numba.njit(cache=True)
def start(cs, obs, ep):  # type: ignore[no-untyped-def]
    """Reset the episode's counts (a learning episode, never an evaluation)."""
    sc = cs[9]
    for m in range(S_CONF_SUM, S_ASKED_EP + 1):
        sc[m] = 0.0
    sc[S_CACHED] = 0.0
    sc[S_PEND] = -1.0
    sc[S_TRAIL] = 0.0
    sc[S_RPEND] = -1.0
    return False


@numba.njit(cache=True)
def end(cs, obs, term, ep, k, out):  # type: ignore[no-untyped-def]
    """Bootstrap a truncated episode, write its columns; hand back when the MLNs are due.

    ``out``: wrong drops, then the mean confidence of pi, Phi and Q per decision.
    """
    cfg, qp, qpn, qpm, qpv, rel, mi, pi_tab, att_tab, sc, _params, lag, veto, trail, qr = cs
    if sc[S_PEND] >= 0.0:
        # Truncated: bootstrap from the binding the state would get next.
        kb = deictic_key(obs, _gesture(obs, 0), int(cfg[C_NCOL]))
        pk, pa, pr, pg = int(sc[S_PEND]), int(sc[S_PEND + 1]), sc[S_PEND + 2], sc[S_PEND + 3]
        update(qp, qpn, qpm, qpv, pk, pa, pr, pg, kb, False, cfg[C_ALPHA], cfg[C_BETA])
        sc[S_PEND] = -1.0
    if sc[S_RPEND] >= 0.0:
        # Truncated: the relational Q-learner bootstraps from the state reached.
        rk = relational_key(obs)
        if rk in mi:
            pr, pa = int(sc[S_RPEND]), int(sc[S_RPEND + 1])
            target = sc[S_RPEND + 2] + sc[S_RPEND + 3] * _max_row(qr, mi[rk])
            qr[pr, pa] += cfg[C_ALPHA] * (target - qr[pr, pa])
        sc[S_RPEND] = -1.0
    out[0] = sc[S_WRONG]
    for m in range(3):
        out[1 + m] = sc[S_CONF_SUM + m] / k if k > 0 else 0.0
    models = cfg[C_USE_PI] > 0 or cfg[C_USE_PHI] > 0
    if models and ep == cfg[C_NTRAIN] - 1:
        return True  # the training period is over: learn the MLNs
    if models and cfg[C_SILENT] > 0 and ep < cfg[C_NTRAIN] and sc[S_SILENT] > 0.0:
        return True  # the teacher was silent in training: learn them from what it said
    return sc[S_ASKED_EP] > 0.0 and cfg[C_REFIT] > 0
