"""The Transporter domain (thesis 3.5.1) as a Gymnasium environment.

An agent moves an object (sphere, cube or cylinder, 0-15 lb) along a 15 ft path
to the goal: 0-5 ft level floor, 5-10 ft slope, 10-15 ft level floor. Three
options, each moving the object at most 5 ft and stopping early at a segment
boundary or when the object is dropped: ``carry_one_arm``, ``carry_two_arms``,
``push``. Reward is -1 per time unit until the goal.

Parameter table (``T`` = the thesis gives the value, ``ours`` = it does not):

=================  ===================  ======  ==========================================
parameter          default              source  meaning
=================  ===================  ======  ==========================================
length             15                   T       path length in ft (goal at ``length``)
slope              (5, 10)              T       the slope's start and end in ft
max_move           5                    T       ft an option moves at most
max_weight         15                   T       weights are the integers 0..max_weight
shapes             (0, 1, 2)            ours    shapes drawn at reset (sphere, cube, cylinder)
gamma              1.0                  ours    discount (1: return = -total time)
foot_time          (1.0, 1.5, 2.0)      ours    level-floor time per ft, per option
weight_time        (0.12, 0.1, 0.08)    ours    relative slow-down per lb, per option
push_shape_time    (1.0, 1.7, 1.05)     ours    push time factor for sphere, cube, cylinder
slope_time         (2.2, 1.3, 2.5)      ours    time factor on the slope, per option
pickup_time        0.7                  ours    time per lb to lift an object off the floor
drop_base          (0.01, 0.005)        ours    drop probability per ft (one arm, two arms)
drop_weight        (0.02, 0.008)        ours    added drop probability per ft and lb
cube_drop          (4.0, 1.0)           ours    drop factor for a cube (one arm, two arms)
slope_drop         3.0                  ours    drop factor on the slope
=================  ===================  ======  ==========================================

An option of ``n`` ft takes ``ceil(pickup) + ceil(n * foot time)`` time units,
where the pick-up (only when a carry option starts with the object on the floor)
is ``pickup_time * weight``; each foot carried ends with a drop with the
per-foot probability, after which the object lies where it fell
(``in_arm = 0``). Every option moves the object at least 1 ft, so every
episode ends within ``length`` options and the SMDP is acyclic in position.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numba
import numpy as np

from domains._base import KernelEnv, Kernels, check_float, check_int, discounted_cost
from domains.features import Feature, FeatureSpace
from mlnlite.errors import MLNValueError, check_param

OPTIONS = ("carry_one_arm", "carry_two_arms", "push")
SHAPES = ("sphere", "cube", "cylinder")
ONE_ARM, TWO_ARMS, PUSH = 0, 1, 2
SPHERE, CUBE, CYLINDER = 0, 1, 2

# Layout of the packed parameter vector read by the kernels.
_LEN, _S0, _S1, _MOVE, _WMAX, _GAMMA, _PICK, _SLOPE_DROP = range(8)
_FT, _WT, _PUSH_SHAPE, _SLOPE_T = 8, 11, 14, 17
_DROP_B, _DROP_W, _CUBE_DROP = 20, 22, 24
_NSHAPES, _SHAPES = 26, 27
_P_SIZE = 30


@dataclass(frozen=True)
class TransporterParams:
    """The dynamics of the Transporter domain; see the module's parameter table."""

    length: int = 15
    slope: tuple[int, int] = (5, 10)
    max_move: int = 5
    max_weight: int = 15
    shapes: tuple[int, ...] = (SPHERE, CUBE, CYLINDER)
    gamma: float = 1.0
    foot_time: tuple[float, float, float] = (1.0, 1.5, 2.0)
    weight_time: tuple[float, float, float] = (0.12, 0.1, 0.08)
    push_shape_time: tuple[float, float, float] = (1.0, 1.7, 1.05)
    slope_time: tuple[float, float, float] = (2.2, 1.3, 2.5)
    pickup_time: float = 0.7
    drop_base: tuple[float, float] = (0.01, 0.005)
    drop_weight: tuple[float, float] = (0.02, 0.008)
    cube_drop: tuple[float, float] = (4.0, 1.0)
    slope_drop: float = 3.0

    def __post_init__(self) -> None:
        o = "Transporter"
        check_int("length", o, self.length, 2, 60)
        ok = (
            isinstance(self.slope, tuple)
            and len(self.slope) == 2
            and all(isinstance(v, int) for v in self.slope)
            and 0 <= self.slope[0] <= self.slope[1] <= self.length
        )
        check_param(
            "slope",
            o,
            self.slope,
            ok,
            f"a pair (start, end) with 0 <= start <= end <= {self.length}",
        )
        check_int("max_move", o, self.max_move, 1, self.length)
        check_int("max_weight", o, self.max_weight, 0, 100)
        ok = (
            isinstance(self.shapes, tuple)
            and 1 <= len(self.shapes) <= 3
            and len(set(self.shapes)) == len(self.shapes)
            and all(s in (0, 1, 2) for s in self.shapes)
        )
        check_param("shapes", o, self.shapes, ok, "a tuple of distinct shape ids in {0, 1, 2}")
        check_float("gamma", o, self.gamma, 0.0, 1.0, "(]")
        for name, n, hi in (
            ("foot_time", 3, 100.0),
            ("weight_time", 3, 10.0),
            ("push_shape_time", 3, 100.0),
            ("slope_time", 3, 100.0),
            ("drop_base", 2, 1.0),
            ("drop_weight", 2, 1.0),
            ("cube_drop", 2, 100.0),
        ):
            v = getattr(self, name)
            ok = isinstance(v, tuple) and len(v) == n
            check_param(name, o, v, ok, f"a tuple of {n} floats")
            low = 0.0 if name in ("weight_time", "drop_base", "drop_weight") else 1e-9
            for x in v:
                check_float(name, o, x, low, hi)
        check_float("pickup_time", o, self.pickup_time, 0.0, 100.0)
        check_float("slope_drop", o, self.slope_drop, 0.0, 100.0)

    def pack(self) -> np.ndarray:
        """Return the parameter vector the kernels read."""
        p = np.zeros(_P_SIZE, dtype=np.float64)
        p[_LEN], (p[_S0], p[_S1]) = self.length, self.slope
        p[_MOVE], p[_WMAX], p[_GAMMA] = self.max_move, self.max_weight, self.gamma
        p[_PICK], p[_SLOPE_DROP] = self.pickup_time, self.slope_drop
        p[_FT : _FT + 3] = self.foot_time
        p[_WT : _WT + 3] = self.weight_time
        p[_PUSH_SHAPE : _PUSH_SHAPE + 3] = self.push_shape_time
        p[_SLOPE_T : _SLOPE_T + 3] = self.slope_time
        p[_DROP_B : _DROP_B + 2] = self.drop_base
        p[_DROP_W : _DROP_W + 2] = self.drop_weight
        p[_CUBE_DROP : _CUBE_DROP + 2] = self.cube_drop
        p[_NSHAPES] = len(self.shapes)
        p[_SHAPES : _SHAPES + len(self.shapes)] = self.shapes
        return p


@numba.njit(cache=True)
def foot_time(p: np.ndarray, a: int, shape: int, weight: int, slope: bool) -> float:
    """Return the time per foot of option ``a`` (thesis tendencies in the comments)."""
    # Heavier is slower for every option; pushing depends on the shape.
    t = p[_FT + a] * (1.0 + p[_WT + a] * weight)
    if a == PUSH:
        t *= p[_PUSH_SHAPE + shape]
    if slope:
        t *= p[_SLOPE_T + a]
    return t


@numba.njit(cache=True)
def drop_prob(p: np.ndarray, a: int, shape: int, weight: int, slope: bool) -> float:
    """Return the per-foot drop probability of carry option ``a`` (0 for ``push``)."""
    if a == PUSH:
        return 0.0
    d = p[_DROP_B + a] + p[_DROP_W + a] * weight
    if shape == CUBE:
        d *= p[_CUBE_DROP + a]
    if slope:
        d *= p[_SLOPE_DROP]
    return min(d, 0.95)


@numba.njit(cache=True)
def _plan(p: np.ndarray, state: np.ndarray, a: int) -> tuple[int, int, float, float, bool]:
    """Return (pick-up time, feet to the option's end, time per ft, drop prob, on slope)."""
    shape, weight, pos, arm = state[0], state[1], state[2], state[3]
    s0, s1, length = int(p[_S0]), int(p[_S1]), int(p[_LEN])
    end = pos + int(p[_MOVE])
    # An option stops early at the next segment boundary.
    for b in (s0, s1, length):
        if pos < b < end:
            end = b
    end = min(end, length)
    slope = s0 <= pos < s1
    pick = 0
    if a != PUSH and arm == 0:
        pick = int(math.ceil(p[_PICK] * weight - 1e-9))
    return (
        pick,
        end - pos,
        foot_time(p, a, shape, weight, slope),
        drop_prob(p, a, shape, weight, slope),
        slope,
    )


@numba.njit(cache=True)
def _duration(pick: int, feet: int, ft: float) -> int:
    return pick + int(math.ceil(feet * ft - 1e-9))


@numba.njit(cache=True)
def reset_kernel(
    state: np.ndarray, p: np.ndarray, rng: np.random.Generator, start: np.ndarray
) -> None:
    """Draw a start: shape and weight uniform (unless fixed by ``start``), at 0 ft, on the floor."""
    n_shapes = int(p[_NSHAPES])
    shape = int(p[_SHAPES + min(int(rng.random() * n_shapes), n_shapes - 1)])
    wmax = int(p[_WMAX])
    weight = min(int(rng.random() * (wmax + 1)), wmax)
    if start.shape[0] >= 2 and start[0] >= 0:
        shape, weight = start[0], start[1]
    state[0], state[1], state[2], state[3] = shape, weight, 0, 0


@numba.njit(cache=True)
def step_kernel(
    state: np.ndarray, a: int, p: np.ndarray, rng: np.random.Generator
) -> tuple[float, int, bool]:
    """Run option ``a`` to its end; return (discounted reward, duration, goal reached)."""
    pick, feet, ft, d, _ = _plan(p, state, a)
    moved = 0
    dropped = False
    for _k in range(feet):
        moved += 1
        if d > 0.0 and rng.random() < d:
            dropped = True
            break
    tau = _duration(pick, moved, ft)
    state[2] += moved
    state[3] = 0 if (a == PUSH or dropped) else 1
    gamma = p[_GAMMA]
    reward = -float(tau) if gamma == 1.0 else -(1.0 - gamma**tau) / (1.0 - gamma)
    return reward, tau, state[2] >= int(p[_LEN])


class TransporterEnv(KernelEnv):
    """The Transporter domain; keyword arguments are the fields of :class:`TransporterParams`.

    Observation: ``(shape, weight, position, in_arm)`` as a ``MultiDiscrete`` vector.
    Actions: 0 ``carry_one_arm``, 1 ``carry_two_arms``, 2 ``push``.
    ``reset(options={"shape": s, "weight": w})`` fixes the object.
    """

    owner = "Transporter"
    option_names = OPTIONS

    def __init__(self, render_mode: str | None = None, **params: Any) -> None:
        unknown = set(params) - set(TransporterParams.__dataclass_fields__)
        if unknown:
            raise MLNValueError(
                f"Unknown Transporter parameter(s) {sorted(unknown)}; the parameters are "
                f"{sorted(TransporterParams.__dataclass_fields__)}."
            )
        self.params = TransporterParams(**params)
        pr = self.params
        self.observation_space = gym.spaces.MultiDiscrete(
            [3, pr.max_weight + 1, pr.length + 1, 2], dtype=np.int64
        )
        self.feature_space = FeatureSpace(
            (
                Feature("shape", (0,), (3,)),
                Feature("weight", (1,), (pr.max_weight + 1,)),
                Feature("position", (2,), (pr.length + 1,)),
                Feature("in_arm", (3,), (2,)),
            )
        )
        self.kernels = Kernels(reset_kernel, step_kernel, pr.pack(), 4, 3, pr.gamma, pr.length + 1)
        self._init_common(render_mode)

    def _start_vector(self, options: dict[str, Any] | None) -> np.ndarray:
        if not options:
            return np.full(2, -1, dtype=np.int64)
        unknown = set(options) - {"shape", "weight"}
        if unknown:
            raise MLNValueError(
                f"Transporter.reset() options are 'shape' and 'weight'; got {sorted(unknown)}."
            )
        shape = options.get("shape", self.params.shapes[0])
        weight = options.get("weight", 0)
        check_int("shape", self.owner, shape, 0, 2)
        check_int("weight", self.owner, weight, 0, self.params.max_weight)
        return np.array([shape, weight], dtype=np.int64)

    def evidence(self, obs: np.ndarray | None = None) -> list[str]:
        """Return the state as Alchemy ``.db`` lines (``Shape(Cube)``, ``!InArm``, ...)."""
        s = self._obs() if obs is None else obs
        on_slope = self.params.slope[0] <= s[2] < self.params.slope[1]
        return [
            f"Shape({SHAPES[int(s[0])].capitalize()})",
            f"Weight(W{int(s[1])})",
            f"Position(P{int(s[2])})",
            "InArm" if s[3] else "!InArm",
            "OnSlope" if on_slope else "!OnSlope",
        ]

    def _render_text(self) -> str:
        pr, s = self.params, self._state
        path = "".join("/" if pr.slope[0] <= x < pr.slope[1] else "=" for x in range(pr.length))
        cells = list(path + "G")
        glyph = "sqc"[int(s[0])]  # sphere, cube, cylinder; capital when carried
        cells[int(s[2])] = glyph.upper() if s[3] else glyph
        last = getattr(self, "_last", {}).get("option", "-")
        return (
            f"{''.join(cells)}\n{SHAPES[int(s[0])]} {int(s[1])} lb at {int(s[2])} ft, "
            f"{'in arm' if s[3] else 'on the floor'}; last option: {last}\n"
        )

    def _render_rgb(self) -> np.ndarray:
        pr, s = self.params, self._state
        scale = 16
        img = np.full((4 * scale, (pr.length + 1) * scale, 3), 255, dtype=np.uint8)
        for x in range(pr.length):
            colour = (180, 140, 90) if pr.slope[0] <= x < pr.slope[1] else (120, 120, 120)
            img[3 * scale :, x * scale : (x + 1) * scale - 1] = colour
        img[:, pr.length * scale :] = (90, 200, 90)
        x0 = int(s[2]) * scale
        y0 = scale if s[3] else 2 * scale
        colour = ((220, 60, 60), (60, 60, 220), (220, 180, 40))[int(s[0])]
        img[y0 : y0 + scale - 2, x0 + 1 : x0 + scale - 1] = colour
        return img


def option_outcomes(
    params: TransporterParams, state: tuple[int, int, int, int], a: int
) -> list[tuple[float, tuple[int, int, int, int], int]]:
    """Return every outcome ``(probability, next state, duration)`` of option ``a``.

    This is the exact model the simulator samples from; value iteration and the
    tests use it as the oracle.
    """
    p = params.pack()
    st = np.asarray(state, dtype=np.int64)
    pick, feet, ft, d, _ = _plan(p, st, a)
    shape, weight, pos, _arm = state
    out: list[tuple[float, tuple[int, int, int, int], int]] = []
    if a == PUSH or d == 0.0:
        arm = 0 if a == PUSH else 1
        return [(1.0, (shape, weight, pos + feet, arm), _duration(pick, feet, ft))]
    for k in range(1, feet + 1):
        prob = (1.0 - d) ** (k - 1) * d
        out.append((prob, (shape, weight, pos + k, 0), _duration(pick, k, ft)))
    out.append(((1.0 - d) ** feet, (shape, weight, pos + feet, 1), _duration(pick, feet, ft)))
    return out


def params_table(params: TransporterParams | None = None) -> dict[str, Any]:
    """Return the parameter values as a plain dict (for configs and docs)."""
    return asdict(params or TransporterParams())


__all__ = [
    "OPTIONS",
    "SHAPES",
    "TransporterEnv",
    "TransporterParams",
    "discounted_cost",
    "option_outcomes",
    "params_table",
]
