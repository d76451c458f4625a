"""The Game domain (thesis 3.6.1) as a Gymnasium environment.

A room of ``size x size`` cells holds one diamond, the agent and ``n_adversaries``
adversaries (8 in the thesis): one delayer, one retriever, the rest benign. The
agent must step on the diamond (``have`` becomes 1) and leave through the door
in the east wall. Moves are the usual stochastic gridworld ones: with
probability ``slip`` the move goes in a uniformly drawn direction instead.

Rules (thesis 3.6.1; the order within a step is ours): the agent moves first,
then the adversaries in index order, each by one cell or not at all.

* Benign adversaries random-walk (uniform over N, E, S, W, stay) and are
  obstacles: the agent cannot enter a cell holding one (even if the delayer is
  there too), and they do not enter the agent's. Adversaries may share cells.
* The delayer chases the agent with probability ``CHASE`` (a step along the axis
  of larger distance), else random-walks. When it and the agent meet (either one
  moving onto the other) the agent is captured and makes no move for a
  geometric(``HOLD``) number of steps (at least 1) while the delayer stays.
* The retriever is benign until the agent has the diamond, then chases like a
  delayer with its own ``CHASE``; when they meet, the diamond goes back to its
  place (``have`` = 0) and the retriever is benign again. It is also benign again
  once the delayer captures the agent; a new pick-up of the diamond wakes it.
* Adversaries never leave the room; the door opens only for an agent with the
  diamond (ours), and leaving ends the episode.

Two draws, kept apart. The *run's* draw fixes every adversary's ``CHASE`` and
``HOLD`` (unless given) once per env: from ``world_seed`` when given, else from
the seed of the first seeded ``reset``, through its own generator (so it never
shifts the episodes' random stream); later resets, seeded or not, keep them
("each adversary keeps its own CHASE and HOLD"), and :meth:`GameEnv.new_world`
redraws them on purpose. The *episode's* draw (``reset``, from ``np_random``)
picks a new delayer and retriever and scatters the adversaries. Reward is -1 per
step; every option lasts one step.

Who sees what. The observation (the learner's view) is ``have``, the agent's cell
and every adversary's cell; the roles and the hidden flags ``held`` (the delayer
holds the agent) and ``calm`` (the retriever is benign while the agent has the
diamond) are not in it, and the default rendering (``view="learner"``) does not
show them either. A Phi-instructor (thesis 3.6.2) needs only ``env.roles``. A
pi-instructor answering from the optimal policy needs the option MDP's full
state, i.e. also ``held`` and ``calm``: it reads :meth:`GameEnv.instructor_view`.
``GameEnv(view="instructor")`` renders roles and flags, for people watching.

Parameter table (``T`` = the thesis gives the value, ``ours`` = it does not):

=================  ============  ======  =============================================
parameter          default       source  meaning
=================  ============  ======  =============================================
size               5             ours    room side (the thesis does not give it)
n_adversaries      8             T       1 delayer, 1 retriever, the rest benign
slip               0.1           ours    probability that a move goes astray
chase              drawn         ours    per-adversary CHASE; drawn U(chase_range)
hold               drawn         ours    per-adversary HOLD; drawn U(hold_range)
chase_range        (0.3, 1.0)    ours    range CHASE is drawn from
hold_range         (0.2, 0.6)    ours    range HOLD is drawn from
delayer_chase_max  None          T       3.6.3 variant: 0.7 (delayer CHASE <= 0.7)
roles              None          ours    fix (delayer, retriever) instead of drawing
diamond            (0, 0)        ours    the diamond's cell
door_y             size // 2     ours    row of the door in the east wall
start              door cell     ours    the agent's start cell
gamma              0.99          ours    discount
max_steps          200           ours    steps before truncation
world_seed         None          ours    seed of the run's CHASE/HOLD draw (None: first reset's)
view               "learner"     ours    rendering: "learner" (no roles) or "instructor"
=================  ============  ======  =============================================
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numba
import numpy as np

from domains._base import KernelEnv, Kernels, check_float, check_int
from domains.features import Feature, FeatureSpace
from domains.game_option import option_mdp_kwargs
from mlnlite.errors import MLNValueError, check_param

OPTIONS = ("north", "east", "south", "west")
N, E, S, W, STAY = 0, 1, 2, 3, 4
HAVE, AX, AY, ADV = 0, 1, 2, 3

# Packed parameters; per-adversary CHASE and HOLD follow the scalars.
_SIZE, _NADV, _SLIP, _DOOR, _DX, _DY, _SX, _SY, _GAMMA, _DMAX, _RDEL, _RRET = range(12)
_CHASE = 12
# Tag of the run's (world) random stream, so it never coincides with an episode stream.
_WORLD_STREAM = 0x6A3E
VIEWS = ("learner", "instructor")


@numba.njit(cache=True)
def _move(x: int, y: int, d: int, n: int) -> tuple[int, int]:
    if d == N and y > 0:
        return x, y - 1
    if d == S and y < n - 1:
        return x, y + 1
    if d == E and x < n - 1:
        return x + 1, y
    if d == W and x > 0:
        return x - 1, y
    return x, y


@numba.njit(cache=True)
def _toward(x: int, y: int, tx: int, ty: int) -> int:
    dx, dy = tx - x, ty - y
    if dx != 0 and abs(dx) >= abs(dy):
        return E if dx > 0 else W
    if dy != 0:
        return S if dy > 0 else N
    return STAY


@numba.njit(cache=True)
def reset_kernel(
    state: np.ndarray, p: np.ndarray, rng: np.random.Generator, start: np.ndarray
) -> None:
    """Start an episode: agent at its start, new delayer and retriever, adversaries scattered."""
    n, na = int(p[_SIZE]), int(p[_NADV])
    h = ADV + 2 * na  # hidden columns: held, calm, delayer, retriever
    state[HAVE], state[AX], state[AY] = 0, int(p[_SX]), int(p[_SY])
    state[h], state[h + 1] = 0, 0
    if p[_RDEL] >= 0:
        dl, rt = int(p[_RDEL]), int(p[_RRET])
    elif p[_DMAX] >= 0:
        # Thesis 3.6.3: delayers come from the slow chasers, retrievers from the rest.
        n_low = 0
        for i in range(na):
            if p[_CHASE + i] <= p[_DMAX]:
                n_low += 1
        k, m = (
            min(int(rng.random() * n_low), n_low - 1),
            min(int(rng.random() * (na - n_low)), na - n_low - 1),
        )
        dl = rt = -1
        for i in range(na):
            if p[_CHASE + i] <= p[_DMAX]:
                if k == 0 and dl < 0:
                    dl = i
                k -= 1
            else:
                if m == 0 and rt < 0:
                    rt = i
                m -= 1
    else:
        dl = min(int(rng.random() * na), na - 1)
        rt = min(int(rng.random() * (na - 1)), na - 2)
        if rt >= dl:
            rt += 1
    state[h + 2], state[h + 3] = dl, rt
    for i in range(na):
        while True:  # distinct cells, off the agent's start and the diamond
            c = min(int(rng.random() * n * n), n * n - 1)
            x, y = c % n, c // n
            ok = not (x == state[AX] and y == state[AY]) and not (x == p[_DX] and y == p[_DY])
            for j in range(i):
                if state[ADV + 2 * j] == x and state[ADV + 2 * j + 1] == y:
                    ok = False
            if ok:
                break
        state[ADV + 2 * i], state[ADV + 2 * i + 1] = x, y


@numba.njit(cache=True)
def step_kernel(
    state: np.ndarray, a: int, p: np.ndarray, rng: np.random.Generator
) -> tuple[float, int, bool]:
    """Run one move of the agent and one of every adversary; return (reward, 1, escaped)."""
    n, na = int(p[_SIZE]), int(p[_NADV])
    h = ADV + 2 * na
    dl, rt = state[h + 2], state[h + 3]
    ax, ay = state[AX], state[AY]
    if state[h] == 1:
        if rng.random() < p[_CHASE + na + dl]:
            state[h] = 0  # released at the end of this step
    else:
        d = a
        if rng.random() < p[_SLIP]:
            d = min(int(rng.random() * 4), 3)
        if state[HAVE] == 1 and d == E and ax == n - 1 and ay == int(p[_DOOR]):
            return -1.0, 1, True
        nx, ny = _move(ax, ay, d, n)
        if nx != ax or ny != ay:
            at_del = state[ADV + 2 * dl] == nx and state[ADV + 2 * dl + 1] == ny
            at_ret = state[ADV + 2 * rt] == nx and state[ADV + 2 * rt + 1] == ny
            hunting = state[HAVE] == 1 and state[h + 1] == 0
            # Any adversary acting benign in the target cell blocks it, even when the
            # delayer stands there too: benign adversaries never share the agent's cell.
            blocked = at_ret and not hunting
            for i in range(na):
                if (
                    i != dl
                    and i != rt
                    and state[ADV + 2 * i] == nx
                    and state[ADV + 2 * i + 1] == ny
                ):
                    blocked = True
            if not blocked:
                ax, ay = nx, ny
                if state[HAVE] == 0 and ax == int(p[_DX]) and ay == int(p[_DY]):
                    state[HAVE], state[h + 1] = 1, 0
                if at_del:
                    state[h], state[h + 1] = 1, 1
                elif at_ret and hunting:
                    state[HAVE], state[h + 1] = 0, 1
        state[AX], state[AY] = ax, ay
    for i in range(na):
        if i == dl and state[h] == 1:
            continue  # the delayer holds the agent
        x, y = state[ADV + 2 * i], state[ADV + 2 * i + 1]
        chasing = i == dl or (i == rt and state[HAVE] == 1 and state[h + 1] == 0)
        if chasing and rng.random() < p[_CHASE + i]:
            d = _toward(x, y, ax, ay)
        else:
            d = min(int(rng.random() * 5), 4)
        nx, ny = _move(x, y, d, n)
        if nx == ax and ny == ay and (nx != x or ny != y):
            if i == dl:
                state[h], state[h + 1] = 1, 1
            elif chasing:
                state[HAVE], state[h + 1] = 0, 1
            else:
                continue  # benign adversaries do not step onto the agent
        state[ADV + 2 * i], state[ADV + 2 * i + 1] = nx, ny
    return -1.0, 1, False


class GameEnv(KernelEnv):
    """The Game domain; keyword arguments are those of the module's parameter table.

    Observation: ``(have, agent_x, agent_y, adv1_x, adv1_y, ..., advK_x, advK_y)``.
    Features: ``have``, ``agent`` (x, y) and ``adv1`` .. ``advK`` (x, y), so the
    thesis's ``D' = {have, agent, adv_k, adv_l}`` is ``env.projection(["have",
    "agent", "adv3", "adv5"])``. The true roles are in ``env.roles`` (what a
    Phi-instruction tells) and never in the observation.
    """

    owner = "Game"
    option_names = OPTIONS

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        size: int = 5,
        n_adversaries: int = 8,
        slip: float = 0.1,
        chase: tuple[float, ...] | None = None,
        hold: tuple[float, ...] | None = None,
        chase_range: tuple[float, float] = (0.3, 1.0),
        hold_range: tuple[float, float] = (0.2, 0.6),
        delayer_chase_max: float | None = None,
        roles: tuple[int, int] | None = None,
        diamond: tuple[int, int] = (0, 0),
        door_y: int | None = None,
        start: tuple[int, int] | None = None,
        gamma: float = 0.99,
        max_steps: int = 200,
        world_seed: int | None = None,
        view: str = "learner",
    ) -> None:
        o = self.owner
        n = check_int("size", o, size, 3, 20)
        na = check_int("n_adversaries", o, n_adversaries, 2, min(16, n * n - 3))
        check_float("slip", o, slip, 0.0, 1.0, "[)")
        self.chase_range = self._check_range("chase_range", chase_range, 0.0, 1.0)
        self.hold_range = self._check_range("hold_range", hold_range, 1e-9, 1.0)
        self.chase_given = self._check_vector("chase", chase, na, 0.0, 1.0, "[]")
        self.hold_given = self._check_vector("hold", hold, na, 0.0, 1.0, "(]")
        door = n // 2 if door_y is None else check_int("door_y", o, door_y, 0, n - 1)
        dmd = self._check_cell("diamond", diamond, n)
        st = (n - 1, door) if start is None else self._check_cell("start", start, n)
        if dmd == st:
            raise MLNValueError("The 'diamond' and 'start' cells of Game must differ.")
        dmax = -1.0
        if delayer_chase_max is not None:
            dmax = check_float("delayer_chase_max", o, delayer_chase_max, 0.0, 1.0, "[)")
        if roles is not None:
            ok = (
                isinstance(roles, (tuple, list))
                and len(roles) == 2
                and all(isinstance(r, int) and 0 <= r < na for r in roles)
                and roles[0] != roles[1]
            )
            check_param(
                "roles", o, roles, ok, f"a pair of distinct adversary indices in [0, {na - 1}]"
            )
        g = check_float("gamma", o, gamma, 0.0, 1.0, "(]")
        self.size, self.n_adversaries, self.delayer_chase_max = n, na, delayer_chase_max
        p = np.zeros(_CHASE + 2 * na)
        p[_SIZE], p[_NADV], p[_SLIP], p[_DOOR] = n, na, slip, door
        p[_DX], p[_DY], p[_SX], p[_SY], p[_GAMMA], p[_DMAX] = *dmd, *st, g, dmax
        p[_RDEL], p[_RRET] = (roles[0], roles[1]) if roles is not None else (-1, -1)
        self.observation_space = gym.spaces.MultiDiscrete([2] + [n] * (2 + 2 * na), dtype=np.int64)
        self.feature_space = FeatureSpace(
            (
                Feature("have", (HAVE,), (2,)),
                Feature("agent", (AX, AY), (n, n)),
                *(
                    Feature(f"adv{i + 1}", (ADV + 2 * i, ADV + 2 * i + 1), (n, n))
                    for i in range(na)
                ),
            )
        )
        self.max_steps = check_int("max_steps", o, max_steps, 1, 1_000_000)
        self.kernels = Kernels(reset_kernel, step_kernel, p, ADV + 2 * na + 4, 4, g, self.max_steps)
        if world_seed is not None:
            check_int("world_seed", o, world_seed, 0, None)
        check_param("view", o, view, view in VIEWS, f"one of {VIEWS}")
        self.world_seed, self.view = world_seed, view
        self._init_common(render_mode)
        self._world_drawn = False
        if self.chase_given is not None and self.hold_given is not None:
            self._set_world(np.asarray(self.chase_given), np.asarray(self.hold_given))
            self._world_drawn = True
        elif world_seed is not None:
            self.new_world(world_seed)

    def option_mdp_kwargs(self) -> dict[str, Any]:
        """Return the keyword arguments of this room's option MDP (DOS's training world).

        :func:`option_mdp_kwargs` (two adversaries with known roles and the option
        MDP's CHASE and HOLD) in this room's layout: its ``slip``, ``diamond``,
        ``door_y``, ``start``, ``gamma`` and ``max_steps``. A policy trained there
        and lifted into this game world meets the same room and the same SLIP
        the Bayesian weights assume.
        """
        p = self.kernels.params
        return {
            **option_mdp_kwargs(self.size),
            "slip": float(p[_SLIP]),
            "diamond": (int(p[_DX]), int(p[_DY])),
            "door_y": int(p[_DOOR]),
            "start": (int(p[_SX]), int(p[_SY])),
            "gamma": float(p[_GAMMA]),
            "max_steps": int(self.max_steps),
        }

    def _check_range(self, name: str, v: Any, low: float, high: float) -> tuple[float, float]:
        ok = (
            isinstance(v, (tuple, list))
            and len(v) == 2
            and all(isinstance(x, (int, float)) for x in v)
            and low <= v[0] <= v[1] <= high
        )
        check_param(
            name, self.owner, v, ok, f"a pair (low, high) with {low:g} <= low <= high <= {high:g}"
        )
        return float(v[0]), float(v[1])

    def _check_vector(
        self, name: str, v: Any, na: int, low: float, high: float, closed: str
    ) -> tuple[float, ...] | None:
        if v is None:
            return None
        ok = isinstance(v, (tuple, list, np.ndarray)) and len(v) == na
        check_param(
            name, self.owner, v, ok, f"None or a sequence of {na} floats (one per adversary)"
        )
        return tuple(check_float(name, self.owner, x, low, high, closed) for x in v)

    def _check_cell(self, name: str, v: Any, n: int) -> tuple[int, int]:
        ok = (
            isinstance(v, (tuple, list))
            and len(v) == 2
            and all(isinstance(x, int) and 0 <= x < n for x in v)
        )
        check_param(name, self.owner, v, ok, f"a cell (x, y) with coordinates in [0, {n - 1}]")
        return int(v[0]), int(v[1])

    def _set_world(self, chase: np.ndarray, hold: np.ndarray) -> None:
        na = self.n_adversaries
        dmax = self.delayer_chase_max
        if dmax is not None and not (np.any(chase <= dmax) and np.any(chase > dmax)):
            raise MLNValueError(
                f"With delayer_chase_max={dmax}, Game needs adversaries with CHASE <= {dmax} "
                f"and with CHASE > {dmax}; got CHASE {tuple(np.round(chase, 3))}."
            )
        self.kernels.params[_CHASE : _CHASE + na] = chase
        self.kernels.params[_CHASE + na : _CHASE + 2 * na] = hold

    def draw_world(self, rng: np.random.Generator) -> None:
        """Draw every adversary's CHASE and HOLD that was not given (kept across episodes)."""
        na = self.n_adversaries
        lo, hi = self.chase_range
        while True:
            chase = lo + (hi - lo) * rng.random(na)
            dmax = self.delayer_chase_max
            if dmax is None or (np.any(chase <= dmax) and np.any(chase > dmax)):
                break
            if not (lo <= dmax < hi):
                raise MLNValueError(
                    f"The 'delayer_chase_max' parameter of Game must lie inside chase_range "
                    f"[{lo:g}, {hi:g}). Got {dmax!r} instead."
                )
        hold = self.hold_range[0] + (self.hold_range[1] - self.hold_range[0]) * rng.random(na)
        if self.chase_given is not None:
            chase = np.asarray(self.chase_given)
        if self.hold_given is not None:
            hold = np.asarray(self.hold_given)
        self._set_world(chase, hold)

    def new_world(self, seed: int | None = None) -> None:
        """Redraw the run's CHASE and HOLD (those not given) from ``seed``.

        The draw uses its own generator, derived from ``seed``, never ``np_random``:
        the episodes' random stream is the same whatever worlds were drawn.
        """
        ss = np.random.SeedSequence(None if seed is None else [int(seed), _WORLD_STREAM])
        self.draw_world(np.random.default_rng(ss))
        self._world_drawn = True

    def _on_seed(self, seed: int | None) -> None:
        # The run's draw happens once: at the first reset (from its seed) unless
        # the world was given or drawn from world_seed. Episodes never redraw it.
        if not self._world_drawn:
            self.new_world(seed)

    @property
    def chase(self) -> np.ndarray:
        """Every adversary's CHASE."""
        return self.kernels.params[_CHASE : _CHASE + self.n_adversaries].copy()

    @property
    def hold(self) -> np.ndarray:
        """Every adversary's HOLD."""
        na = self.n_adversaries
        return self.kernels.params[_CHASE + na : _CHASE + 2 * na].copy()

    @property
    def roles(self) -> tuple[int, int]:
        """The (delayer, retriever) indices of the current episode (0-based)."""
        h = ADV + 2 * self.n_adversaries
        return int(self._state[h + 2]), int(self._state[h + 3])

    @property
    def held(self) -> bool:
        """Whether the delayer holds the agent (hidden from the learner)."""
        return bool(self._state[ADV + 2 * self.n_adversaries])

    @property
    def calm(self) -> bool:
        """Whether the retriever is benign although the agent has the diamond (hidden)."""
        return bool(self._state[ADV + 2 * self.n_adversaries + 1])

    def instructor_view(self) -> dict[str, Any]:
        """Return what an instructor may see beyond the observation.

        ``roles`` is what a Phi-instruction tells; ``option_state`` is the state of
        the option MDP under the true roles, ``(have, agent, delayer, retriever,
        held, calm)``, which is what the optimal policy of
        :func:`domains.solvers.game_value_iteration` is indexed by (a
        pi-instructor needs the hidden flags ``held`` and ``calm``).
        """
        s, (dl, rt) = self._state, self.roles
        opt = (
            int(s[HAVE]),
            int(s[AX]),
            int(s[AY]),
            int(s[ADV + 2 * dl]),
            int(s[ADV + 2 * dl + 1]),
            int(s[ADV + 2 * rt]),
            int(s[ADV + 2 * rt + 1]),
            int(self.held),
            int(self.calm),
        )
        return {"roles": (dl, rt), "held": self.held, "calm": self.calm, "option_state": opt}

    def render_text(self, view: str | None = None) -> str:
        """Return the text picture; ``view`` "learner" (default: the env's) or "instructor".

        The learner's view shows adversaries by their 1-based index (last digit) and
        ``have``; the instructor's marks the delayer ``D``, the retriever ``R`` and
        a held agent ``#``, and prints ``held`` and ``calm``.
        """
        view = self.view if view is None else view
        check_param("view", self.owner, view, view in VIEWS, f"one of {VIEWS}")
        reveal = view == "instructor"
        n, s = self.size, self._state
        grid = [["." for _ in range(n)] for _ in range(n)]
        p = self.kernels.params
        if not s[HAVE]:
            grid[int(p[_DY])][int(p[_DX])] = "*"
        dl, rt = self.roles
        for i in range(self.n_adversaries):
            mark = str(i + 1)[-1]
            if reveal:
                mark = "D" if i == dl else "R" if i == rt else mark
            grid[int(s[ADV + 2 * i + 1])][int(s[ADV + 2 * i])] = mark
        grid[int(s[AY])][int(s[AX])] = "#" if reveal and self.held else "@"
        rows = []
        for y in range(n):
            door = ">" if y == int(p[_DOOR]) else "|"
            rows.append("|" + "".join(grid[y]) + door)
        border = "+" + "-" * n + "+"
        status = f"have={int(s[HAVE])}"
        if reveal:
            status += f" held={int(self.held)} calm={int(self.calm)} roles=D{dl + 1},R{rt + 1}"
        return "\n".join([border, *rows, border]) + "\n" + status + "\n"

    def _render_text(self) -> str:
        return self.render_text()

    def _render_rgb(self) -> np.ndarray:
        n, s, c = self.size, self._state, 16
        p = self.kernels.params
        reveal = self.view == "instructor"
        img = np.full((n * c, (n + 1) * c, 3), 235, dtype=np.uint8)
        img[:, n * c :] = 90
        img[int(p[_DOOR]) * c : (int(p[_DOOR]) + 1) * c, n * c :] = (120, 200, 120)

        def box(x: int, y: int, colour: tuple[int, int, int], m: int = 3) -> None:
            img[y * c + m : (y + 1) * c - m, x * c + m : (x + 1) * c - m] = colour

        if not s[HAVE]:
            box(int(p[_DX]), int(p[_DY]), (80, 200, 255), 5)
        dl, rt = self.roles
        for i in range(self.n_adversaries):
            colour = (110, 110, 110)
            if reveal:
                colour = (200, 40, 40) if i == dl else (230, 140, 20) if i == rt else colour
            box(int(s[ADV + 2 * i]), int(s[ADV + 2 * i + 1]), colour)
        box(int(s[AX]), int(s[AY]), (30, 60, 220), 4)
        return img
