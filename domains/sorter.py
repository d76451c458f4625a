"""The Sorter domain (thesis 4.1) as a Gymnasium environment.

Three objects and three baskets stand at six fixed positions; the robot must
drop every object into a basket of the object's colour. Actions: ``Pickup``,
``Drop``, ``Goto(O1..O3)``, ``Goto(B1..B3)``. A drop into a basket of the same
colour earns +50, into another -50; every other action -1. An object in a basket
cannot be picked up again; the episode ends when every object is in a basket.

Parameter table (``T`` = the thesis gives the value, ``ours`` = it does not):

==============  ==================  ======  ==============================================
parameter       default             source  meaning
==============  ==================  ======  ==============================================
n_colors        8                   ours    size of the colour palette (colours grow into it)
draw_colors     4                   ours    random starts draw colours from the first ones
start_colors    (0, 1, 2, 1, 2, 0)  ours    colours of O1 O2 O3 B1 B2 B3 in the default start
start_robot     0 (at O1)           T       start at an object: the optimum is 11 actions
random_start    False               ours    draw colours and robot object at every reset
gamma           0.95                ours    discount per time unit
reward_match    +50                 T       drop into a basket of the object's colour
reward_wrong    -50                 T       drop into a basket of another colour
reward_action   -1                  T       every other action
max_steps       100                 ours    options before an episode is truncated
==============  ==================  ======  ==============================================

Positions (ours): objects at ``(0,0) (1,0) (2,0)``, baskets at ``(0,1) (1,1) (2,1)``;
``Goto`` takes as many time units as the Manhattan distance (at least 1), the
other actions 1. ``Pickup`` needs the robot at an object that is not in a
basket and empty hands; ``Drop`` needs a carried object and the robot at a
basket; otherwise the action does nothing and costs -1. ``Goto`` an object
already in a basket does nothing (table 4.2: "cannot be near an object that is
already in a basket").
"""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import numba
import numpy as np

from domains._base import KernelEnv, Kernels, check_float, check_int
from domains.features import Feature, FeatureSpace
from mlnlite.errors import MLNValueError, check_param

ENTITIES = ("O1", "O2", "O3", "B1", "B2", "B3")
OPTIONS = ("Pickup", "Drop", "Goto(O1)", "Goto(O2)", "Goto(O3)", "Goto(B1)", "Goto(B2)", "Goto(B3)")
PICKUP, DROP = 0, 1
# Observation columns: robot location, carried object (0 = none), 3 in-basket flags, 6 colours.
BOTAT, CARRY, INB, COL = 0, 1, 2, 5
N_OBS = 11
_X = np.array([0, 1, 2, 0, 1, 2], dtype=np.int64)
_Y = np.array([0, 0, 0, 1, 1, 1], dtype=np.int64)

# Packed parameter vector.
_NCOL, _DRAW, _RAND, _GAMMA, _RM, _RW, _RA, _ROBOT, _SCOL = 0, 1, 2, 3, 4, 5, 6, 7, 8
_P_SIZE = 14

SORTER_DECLARATIONS = """\
// Sorter state predicates (thesis table 4.1) and actions, for mlnlite's .db reader.
// Zero-arity predicates are declared with "()": a bare name would read as a formula.
isCarrying()
Carrying(ent)
Color(ent, color)
inBasket(ent)
Botat(ent)
colorequal(ent, ent)
isObject(ent)
isBasket(ent)
Pickup()
Drop()
Goto(ent)
"""


@numba.njit(cache=True)
def _draw_colors(state: np.ndarray, n_draw: int, rng: np.random.Generator) -> None:
    # Rejection sampling keeps the draw uniform over configurations with a solution.
    while True:
        for i in range(6):
            state[COL + i] = min(int(rng.random() * n_draw), n_draw - 1)
        ok = True
        for o in range(3):
            match = False
            for b in range(3):
                if state[COL + o] == state[COL + 3 + b]:
                    match = True
            ok = ok and match
        if ok:
            return


@numba.njit(cache=True)
def reset_kernel(
    state: np.ndarray, p: np.ndarray, rng: np.random.Generator, start: np.ndarray
) -> None:
    """Start an episode: default colours or random ones, robot at an object, hands empty."""
    state[CARRY] = 0
    for o in range(3):
        state[INB + o] = 0
    if p[_RAND] > 0:
        _draw_colors(state, int(p[_DRAW]), rng)
        state[BOTAT] = min(int(rng.random() * 3), 2)
    else:
        for i in range(6):
            state[COL + i] = int(p[_SCOL + i])
        state[BOTAT] = int(p[_ROBOT])
    if start.shape[0] >= 7:
        if start[0] >= 0:
            state[BOTAT] = start[0]
        for i in range(6):
            if start[1 + i] >= 0:
                # Colour ids key the learners' tables in a radix of n_colors: an id
                # outside the palette would alias another state silently.
                if start[1 + i] >= p[_NCOL]:
                    raise ValueError("Sorter start colour id outside the palette (n_colors)")
                state[COL + i] = start[1 + i]


@numba.njit(cache=True)
def step_kernel(
    state: np.ndarray, a: int, p: np.ndarray, rng: np.random.Generator
) -> tuple[float, int, bool]:
    """Run one action; return (reward, duration, every object in a basket)."""
    reward = p[_RA]
    tau = 1
    loc, carry = state[BOTAT], state[CARRY]
    if a == PICKUP:
        if carry == 0 and loc < 3 and state[INB + loc] == 0:
            state[CARRY] = loc + 1
    elif a == DROP:
        if carry > 0 and loc >= 3:
            o = carry - 1
            state[INB + o] = 1
            state[CARRY] = 0
            reward = p[_RM] if state[COL + o] == state[COL + loc] else p[_RW]
    else:
        target = a - 2
        # An object in a basket is no longer a place to go to.
        if not (target < 3 and state[INB + target] == 1):
            tau = max(1, abs(_X[target] - _X[loc]) + abs(_Y[target] - _Y[loc]))
            state[BOTAT] = target
    done = state[INB] + state[INB + 1] + state[INB + 2] == 3
    return reward, tau, done


class SorterEnv(KernelEnv):
    """The Sorter domain; keyword arguments are those of the module's parameter table.

    ``reset(options={"colors": (o1, o2, o3, b1, b2, b3), "robot": i})`` fixes the
    start (``robot`` is the entity index the robot stands at).
    """

    owner = "Sorter"
    option_names = OPTIONS

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        n_colors: int = 8,
        draw_colors: int = 4,
        start_colors: tuple[int, ...] = (0, 1, 2, 1, 2, 0),
        start_robot: int = 0,
        random_start: bool = False,
        gamma: float = 0.95,
        reward_match: float = 50.0,
        reward_wrong: float = -50.0,
        reward_action: float = -1.0,
        max_steps: int = 100,
    ) -> None:
        o = self.owner
        self.n_colors = check_int("n_colors", o, n_colors, 2, 1000)
        self.draw_colors = check_int("draw_colors", o, draw_colors, 1, n_colors)
        ok = (
            isinstance(start_colors, (tuple, list))
            and len(start_colors) == 6
            and all(isinstance(c, (int, np.integer)) and 0 <= c < n_colors for c in start_colors)
        )
        check_param("start_colors", o, start_colors, ok, f"6 colour ids in [0, {n_colors - 1}]")
        if not has_solution(tuple(start_colors)):
            raise MLNValueError(
                f"The 'start_colors' parameter of Sorter must give every object a basket of its "
                f"colour. Got {tuple(start_colors)!r} instead."
            )
        self.start_colors = tuple(int(c) for c in start_colors)
        self.start_robot = check_int("start_robot", o, start_robot, 0, 5)
        check_param("random_start", o, random_start, isinstance(random_start, bool), "a bool")
        self.random_start = random_start
        g = check_float("gamma", o, gamma, 0.0, 1.0, "(]")
        self.max_steps = check_int("max_steps", o, max_steps, 11, 100_000)
        p = np.zeros(_P_SIZE)
        p[_NCOL], p[_DRAW], p[_RAND], p[_GAMMA] = n_colors, draw_colors, float(random_start), g
        p[_RM] = check_float("reward_match", o, reward_match, -1e6, 1e6)
        p[_RW] = check_float("reward_wrong", o, reward_wrong, -1e6, 1e6)
        p[_RA] = check_float("reward_action", o, reward_action, -1e6, 1e6)
        p[_ROBOT] = self.start_robot
        p[_SCOL : _SCOL + 6] = self.start_colors
        self.observation_space = gym.spaces.MultiDiscrete(
            [6, 4, 2, 2, 2] + [n_colors] * 6, dtype=np.int64
        )
        self.feature_space = FeatureSpace(
            (
                Feature("botat", (BOTAT,), (6,)),
                Feature("carrying", (CARRY,), (4,)),
                *(Feature(f"inBasket_O{i + 1}", (INB + i,), (2,)) for i in range(3)),
                *(Feature(f"color_{e}", (COL + i,), (n_colors,)) for i, e in enumerate(ENTITIES)),
            )
        )
        self.kernels = Kernels(reset_kernel, step_kernel, p, N_OBS, 8, g, self.max_steps)
        self._init_common(render_mode)

    def _start_vector(self, options: dict[str, Any] | None) -> np.ndarray:
        start = np.full(7, -1, dtype=np.int64)
        if not options:
            return start
        unknown = set(options) - {"colors", "robot"}
        if unknown:
            raise MLNValueError(
                f"Sorter.reset() options are 'colors' and 'robot'; got {sorted(unknown)}."
            )
        if "robot" in options:
            start[0] = check_int("robot", self.owner, options["robot"], 0, 5)
        if "colors" in options:
            cols = options["colors"]
            ok = (
                isinstance(cols, (tuple, list))
                and len(cols) == 6
                and all(isinstance(c, (int, np.integer)) and 0 <= c < self.n_colors for c in cols)
                and has_solution(tuple(int(c) for c in cols))
            )
            check_param(
                "colors",
                self.owner,
                cols,
                ok,
                f"6 colour ids in [0, {self.n_colors - 1}] giving every object a matching basket",
            )
            start[1:] = cols
        return start

    def ground_atoms(
        self, obs: np.ndarray | None = None
    ) -> list[tuple[str, tuple[str, ...], bool]]:
        """Return the state as ground predicates ``(predicate, args, value)`` (thesis table 4.1)."""
        return sorter_atoms(self._obs() if obs is None else obs)

    def evidence(self, obs: np.ndarray | None = None) -> list[str]:
        """Return the state as Alchemy ``.db`` lines: ``Botat(O1)``, ``!isCarrying``, ..."""
        return atoms_to_db(self.ground_atoms(obs))

    def _render_text(self) -> str:
        s = self._state
        cells = []
        for i, e in enumerate(ENTITIES):
            mark = "*" if s[BOTAT] == i else " "
            done = "in basket" if i < 3 and s[INB + i] else ""
            cells.append(f"{mark}{e}:c{int(s[COL + i]) + 1} {done}".rstrip())
        carry = f"carrying O{int(s[CARRY])}" if s[CARRY] else "hands empty"
        return (
            " | ".join(cells[:3])
            + "\n"
            + " | ".join(cells[3:])
            + f"\nrobot at {ENTITIES[int(s[BOTAT])]}, {carry}\n"
        )

    def _render_rgb(self) -> np.ndarray:
        s, cell = self._state, 32
        img = np.full((2 * cell, 3 * cell, 3), 255, dtype=np.uint8)
        for i in range(6):
            x0, y0 = int(_X[i]) * cell, int(_Y[i]) * cell
            colour = _palette(int(s[COL + i]))
            if i < 3:
                if not (s[INB + i] or s[CARRY] == i + 1):
                    img[y0 + 10 : y0 + 22, x0 + 10 : x0 + 22] = colour
            else:
                img[y0 + 4 : y0 + 28, x0 + 4 : x0 + 28] = colour
                img[y0 + 8 : y0 + 24, x0 + 8 : x0 + 24] = 255
        x0, y0 = int(_X[s[BOTAT]]) * cell, int(_Y[s[BOTAT]]) * cell
        img[y0 : y0 + 3, x0 : x0 + cell] = 0
        return img


def _palette(c: int) -> tuple[int, int, int]:
    rng = np.random.default_rng(c + 7)  # a fixed, distinct colour per id
    return tuple(int(v) for v in rng.integers(40, 230, 3))  # type: ignore[return-value]


def has_solution(colors: tuple[int, ...]) -> bool:
    """Return whether every object has a basket of its colour."""
    return all(any(colors[o] == colors[3 + b] for b in range(3)) for o in range(3))


def sorter_atoms(obs: np.ndarray) -> list[tuple[str, tuple[str, ...], bool]]:
    """Return a Sorter state as ground atoms ``(predicate, args, value)``.

    Every atom of ``isCarrying``, ``Carrying``, ``inBasket``, ``Botat``, ``isObject``,
    ``isBasket`` and ``colorequal`` is listed with its value; ``Color`` lists only its
    true atoms (one colour per entity), so the colour palette can grow without
    changing the form. Colours are the constants ``C1, C2, ...``.
    """
    atoms: list[tuple[str, tuple[str, ...], bool]] = [("isCarrying", (), bool(obs[CARRY] > 0))]
    for i, e in enumerate(ENTITIES[:3]):
        atoms.append(("Carrying", (e,), bool(obs[CARRY] == i + 1)))
    for i, e in enumerate(ENTITIES):
        atoms.append(("Color", (e, f"C{int(obs[COL + i]) + 1}"), True))
    for i, e in enumerate(ENTITIES[:3]):
        atoms.append(("inBasket", (e,), bool(obs[INB + i])))
    for i, e in enumerate(ENTITIES):
        atoms.append(("Botat", (e,), bool(obs[BOTAT] == i)))
    for i, e in enumerate(ENTITIES):
        atoms.append(("isObject", (e,), i < 3))
        atoms.append(("isBasket", (e,), i >= 3))
    for i, a in enumerate(ENTITIES):
        for j, b in enumerate(ENTITIES):
            if i != j:
                atoms.append(("colorequal", (a, b), bool(obs[COL + i] == obs[COL + j])))
    return atoms


def obs_from_atoms(atoms: list[tuple[str, tuple[str, ...], bool]]) -> np.ndarray:
    """Return the observation that :func:`sorter_atoms` describes (its inverse).

    The state predicates (``isCarrying``, ``Carrying``, ``Color``, ``inBasket``,
    ``Botat``) fix the observation; the derived ones (``colorequal``,
    ``isObject``, ``isBasket``) are checked against it, so an inconsistent set
    of atoms raises :class:`~mlnlite.errors.MLNValueError` instead of giving a
    state that other atoms contradict.
    """
    obs = np.full(N_OBS, -1, dtype=np.int64)
    obs[CARRY] = 0
    obs[INB : INB + 3] = 0
    carrying_flag = None
    index = {e: i for i, e in enumerate(ENTITIES)}
    derived = []
    for pred, args, value in atoms:
        if pred == "isCarrying":
            carrying_flag = bool(value)
        elif pred == "Carrying" and value:
            obs[CARRY] = index[args[0]] + 1
        elif pred == "Color" and value:
            obs[COL + index[args[0]]] = int(args[1][1:]) - 1
        elif pred == "inBasket":
            obs[INB + index[args[0]]] = int(bool(value))
        elif pred == "Botat" and value:
            obs[BOTAT] = index[args[0]]
        elif pred in ("colorequal", "isObject", "isBasket"):
            derived.append((pred, args, bool(value)))
        elif pred not in ("Carrying", "Color", "Botat"):
            raise MLNValueError(f"{pred!r} is not a Sorter state predicate.")
    if obs[BOTAT] < 0 or (obs[COL : COL + 6] < 0).any():
        raise MLNValueError("The atoms give no robot location (Botat) or not every Color.")
    if carrying_flag is not None and carrying_flag != bool(obs[CARRY] > 0):
        raise MLNValueError("isCarrying contradicts the Carrying atoms.")
    truth = {(p, a): v for p, a, v in sorter_atoms(obs)}
    for pred, args, value in derived:
        if truth.get((pred, args)) != value:
            raise MLNValueError(f"{pred}({', '.join(args)}) = {value} contradicts the state.")
    return obs


@numba.njit(cache=True)
def relational_key(obs: np.ndarray) -> int:
    """Return an integer that names a state up to a renaming of its colours.

    Colours are relabelled by first occurrence over ``O1 .. B3``, so two states
    have the same key exactly when they agree on ``Botat``, ``Carrying``,
    ``inBasket`` and every ``colorequal`` atom: the state as an MLN sees it when
    its formulas never name a colour constant. Experiment 1 replaces colours by
    new ones; under this key the new states are old ones.
    """
    lab = np.full(6, -1, dtype=np.int64)
    cols = np.empty(6, dtype=np.int64)
    nxt = 0
    for i in range(6):
        c = obs[COL + i]
        j = -1
        for k in range(i):
            if obs[COL + k] == c:
                j = lab[k]
                break
        if j < 0:
            j = nxt
            nxt += 1
        lab[i] = j
        cols[i] = j
    key = obs[BOTAT] * 4 + obs[CARRY]
    for i in range(3):
        key = key * 2 + obs[INB + i]
    for i in range(6):
        key = key * 6 + cols[i]
    return key


def reachable_states(colors: tuple[int, ...]) -> list[np.ndarray]:
    """Return every non-terminal state reachable with these colours from any start.

    Starts have empty hands, no object in a basket and the robot at any entity;
    the colours never change within an episode, so this is the whole state
    space an episode with this colouring can visit (93 states). Searched once
    per colouring and process (the caller gets its own copies).
    """
    return [s.copy() for s in _reachable(tuple(int(c) for c in colors))]


@functools.lru_cache(maxsize=4096)
def _reachable(colors: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    params = SorterEnv().kernels.params  # reachability does not depend on the rewards
    rng = np.random.default_rng(0)  # the task is deterministic: the kernel never draws
    seen: dict[tuple[int, ...], np.ndarray] = {}
    stack = [np.array([r, 0, 0, 0, 0, *colors], dtype=np.int64) for r in range(6)]
    while stack:
        s = stack.pop()
        key = tuple(int(v) for v in s)
        if key in seen:
            continue
        seen[key] = s
        for a in range(8):
            t = s.copy()
            _r, _tau, done = step_kernel(t, a, params, rng)
            if not done and tuple(int(v) for v in t) not in seen:
                stack.append(t)
    return tuple(seen[k] for k in sorted(seen))


def atoms_to_db(atoms: list[tuple[str, tuple[str, ...], bool]]) -> list[str]:
    """Return ground atoms as Alchemy ``.db`` lines (``P(a, b)`` or ``!P(a, b)``)."""
    lines = []
    for pred, args, value in atoms:
        text = f"{pred}({', '.join(args)})" if args else pred
        lines.append(text if value else f"!{text}")
    return lines


def color_change_schedule(
    n_episodes: int,
    block: int = 200,
    start_colors: tuple[int, ...] = (0, 1, 2, 1, 2, 0),
    robot: int = 0,
    n_colors: int = 8,
) -> np.ndarray:
    """Return per-episode start vectors for thesis experiment 1 (Fig 4.3).

    Every ``block`` episodes share one start; after each block one colour in use is
    replaced everywhere by a colour never used before (the oldest colour first).
    Rows are ``[robot, o1, o2, o3, b1, b2, b3]`` as ``SorterEnv`` kernels read them.

    Raises
    ------
    MLNValueError
        When the schedule needs more than ``n_colors`` colours (the env's palette):
        ``n_episodes / block - 1`` new colours are drawn after the start's own.
    """
    o = "color_change_schedule"
    check_int("block", o, block, 1, None)
    check_int("n_colors", o, n_colors, 2, 1000)
    n_blocks = -(-int(n_episodes) // block)
    cols = list(start_colors)
    need = max(cols) + n_blocks
    if need > n_colors:
        raise MLNValueError(
            f"{n_episodes} episodes in blocks of {block} need {need} colour ids, more than "
            f"the palette's n_colors={n_colors}; pass n_colors={need} here and to SorterEnv."
        )
    in_use = sorted(set(cols), key=cols.index)
    new = max(cols) + 1
    out = np.empty((n_episodes, 7), dtype=np.int64)
    for ep in range(n_episodes):
        if ep > 0 and ep % block == 0:
            old = in_use.pop(0)
            cols = [new if c == old else c for c in cols]
            in_use.append(new)
            new += 1
        out[ep, 0] = robot
        out[ep, 1:] = cols
    return out
