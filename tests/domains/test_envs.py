"""Every registered env: check_env, rendering, seeding, errors."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import domains
from mlnlite.errors import MLNValueError


@pytest.mark.parametrize("env_id", domains.ENV_IDS)
@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array"])
def test_check_env(env_id, render_mode):
    env = gym.make(env_id, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure
        check_env(env.unwrapped, skip_render_check=render_mode is None)


@pytest.mark.parametrize("env_id", domains.ENV_IDS)
def test_render_modes(env_id):
    text = gym.make(env_id, render_mode="ansi")
    text.reset(seed=1)
    picture = text.render()
    assert isinstance(picture, str) and len(picture.splitlines()) >= 2
    rgb = gym.make(env_id, render_mode="rgb_array")
    rgb.reset(seed=1)
    img = rgb.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.min() < img.max()  # something is drawn


def _rollout(env, seed, n_steps=60):
    actions = np.random.default_rng(seed + 1000).integers(0, env.action_space.n, n_steps)
    obs, _ = env.reset(seed=seed)
    trace = [obs.tolist()]
    for a in actions:
        obs, r, term, trunc, info = env.step(int(a))
        trace.append((obs.tolist(), r, term, trunc, info["tau"]))
        if term or trunc:
            obs, _ = env.reset()
            trace.append(obs.tolist())
    return trace


@pytest.mark.parametrize("env_id", domains.ENV_IDS)
def test_seeded_replays_identical(env_id):
    a = _rollout(gym.make(env_id), seed=7)
    b = _rollout(gym.make(env_id), seed=7)
    assert a == b
    c = _rollout(gym.make(env_id), seed=8)
    assert a != c


@pytest.mark.parametrize("env_id", domains.ENV_IDS)
def test_invalid_action_names_range(env_id):
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    n = env.action_space.n
    with pytest.raises(
        MLNValueError, match=rf"must be an int in the range \[0, {n - 1}\].*Got {n} instead"
    ):
        env.step(n)
    with pytest.raises(MLNValueError, match="Got 'push' instead"):
        env.step("push")


def test_step_before_reset():
    env = domains.SorterEnv()
    with pytest.raises(MLNValueError, match="before reset"):
        env.step(0)


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        (
            lambda: domains.GameEnv(slip=1.5),
            r"The 'slip' parameter of Game must be a float in the range \[0, 1\)\. "
            r"Got 1\.5 instead\.",
        ),
        (
            lambda: domains.GameEnv(size=2),
            r"'size' parameter of Game must be an int in the range \[3, 20\]",
        ),
        (
            lambda: domains.GameEnv(chase=(0.5,) * 3),
            r"'chase' parameter of Game must be None or a sequence of 8",
        ),
        (lambda: domains.GameEnv(roles=(1, 1)), r"'roles' parameter of Game"),
        (
            lambda: domains.TransporterEnv(max_weight=-1),
            r"'max_weight' parameter of Transporter must be an int in the range \[0, 100\]",
        ),
        (
            lambda: domains.TransporterEnv(gamma=0.0),
            r"'gamma' parameter of Transporter must be a float in the range \(0, 1\]",
        ),
        (lambda: domains.TransporterEnv(weigth=3), r"Unknown Transporter parameter"),
        (
            lambda: domains.SorterEnv(start_colors=(0, 1, 2, 3, 3, 3)),
            r"'start_colors' parameter of Sorter must give every object",
        ),
        (
            lambda: domains.SorterEnv(n_colors=1),
            r"'n_colors' parameter of Sorter must be an int in the range \[2, 1000\]",
        ),
        (
            lambda: domains.SorterEnv(render_mode="human"),
            r"'render_mode' parameter of Sorter must be None",
        ),
    ],
)
def test_parameter_errors(factory, message):
    with pytest.raises(MLNValueError, match=message):
        factory()


def test_projection_is_first_class():
    env = domains.GameEnv()
    obs, _ = env.reset(seed=3)
    proj = env.projection(["have", "agent", "adv3", "adv5"])
    assert proj(obs) == (obs[0], obs[1], obs[2], obs[7], obs[8], obs[11], obs[12])
    assert proj.size == 2 * 25**3
    assert proj == env.projection(["have", "agent", "adv3", "adv5"])
    assert proj != env.projection(["have", "agent", "adv5", "adv3"])
    # keys are a bijection on the projected space: equal keys <=> equal projections
    rng = np.random.default_rng(0)
    seen = {}
    for _ in range(300):
        o = env.observation_space.sample()
        seen.setdefault(proj.key(o), set()).add(proj(o))
        assert 0 <= proj.key(o) < proj.size
    assert all(len(v) == 1 for v in seen.values())
    del rng
    with pytest.raises(MLNValueError, match="Unknown feature 'adv9'"):
        env.projection(["adv9"])


def test_features_and_evidence_of_transporter():
    env = domains.TransporterEnv()
    env.reset(seed=0, options={"shape": 1, "weight": 7})
    assert env.features() == {"shape": 1, "weight": 7, "position": 0, "in_arm": 0}
    assert env.evidence() == ["Shape(Cube)", "Weight(W7)", "Position(P0)", "!InArm", "!OnSlope"]
    assert domains.GameEnv().evidence(np.zeros(19, dtype=np.int64))[:2] == [
        "Have(V0)",
        "Agent(V0, V0)",
    ]
