"""Transporter: the thesis's tendencies, the option model, and the optimal policy's structure."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from domains.solvers import (
    transporter_option_values,
    transporter_policy_value,
    transporter_value_iteration,
)
from domains.transporter import (
    CUBE,
    CYLINDER,
    ONE_ARM,
    PUSH,
    SPHERE,
    TWO_ARMS,
    TransporterEnv,
    TransporterParams,
    drop_prob,
    foot_time,
    option_outcomes,
)

P = TransporterParams().pack()
SHAPES = (SPHERE, CUBE, CYLINDER)


@pytest.fixture(scope="module")
def solution():
    return transporter_value_iteration()


def test_tendencies_of_the_dynamics():
    for shape in SHAPES:
        for slope in (False, True):
            for a in (ONE_ARM, TWO_ARMS, PUSH):
                times = [foot_time(P, a, shape, w, slope) for w in range(16)]
                assert all(x < y for x, y in zip(times, times[1:], strict=False)), "heavier: slower"
            for w in range(16):
                t1, t2, tp = (foot_time(P, a, shape, w, slope) for a in (ONE_ARM, TWO_ARMS, PUSH))
                assert t1 < t2 < tp or slope, "one arm < two arms < push on the level"
                for a in (ONE_ARM, TWO_ARMS, PUSH):
                    assert foot_time(P, a, shape, w, True) > foot_time(P, a, shape, w, False)
        for a in (ONE_ARM, TWO_ARMS):
            drops = [drop_prob(P, a, shape, w, False) for w in range(16)]
            # heavy objects drop more easily (until the 0.95 cap)
            assert all(x < y or x == y == 0.95 for x, y in zip(drops, drops[1:], strict=False))
            assert drop_prob(P, a, shape, 5, True) > drop_prob(P, a, shape, 5, False)
    for w in range(16):
        assert foot_time(P, PUSH, SPHERE, w, False) < foot_time(P, PUSH, CUBE, w, False)
        assert foot_time(P, PUSH, CYLINDER, w, False) < foot_time(P, PUSH, CUBE, w, False)
        assert drop_prob(P, ONE_ARM, CUBE, w, False) > drop_prob(P, TWO_ARMS, CUBE, w, False)
    # pick-up time proportional to the weight
    pr = TransporterParams()
    t = [
        option_outcomes(pr, (SPHERE, w, 0, 0), ONE_ARM)[-1][2]
        - option_outcomes(pr, (SPHERE, w, 0, 1), ONE_ARM)[-1][2]
        for w in (0, 10)
    ]
    assert t == [0, 7]  # 0.7 time units per lb


def test_options_end_at_segment_boundaries():
    pr = TransporterParams()
    for pos, end in [(0, 5), (3, 5), (5, 10), (7, 10), (12, 15)]:
        outs = option_outcomes(pr, (SPHERE, 3, pos, 1), ONE_ARM)
        assert max(nxt[2] for _, nxt, _ in outs) == end
        assert abs(sum(p for p, _, _ in outs) - 1.0) < 1e-12
        assert all(nxt[2] > pos for _, nxt, _ in outs), "every option moves at least 1 ft"


def test_simulator_samples_the_option_model():
    env = TransporterEnv()
    pr = env.params
    env.reset(seed=11)
    state = (CUBE, 12, 5, 1)
    counts: dict = {}
    n = 20000
    for _ in range(n):
        env.set_state(np.array(state))
        obs, r, _, _, info = env.step(ONE_ARM)
        key = (tuple(obs.tolist()), info["tau"])
        counts[key] = counts.get(key, 0) + 1
        assert r == -info["tau"]
    for prob, nxt, tau in option_outcomes(pr, state, ONE_ARM):
        freq = counts.get((nxt, tau), 0) / n
        assert abs(freq - prob) < 4 * np.sqrt(prob * (1 - prob) / n) + 1e-3


def test_optimal_policy_has_the_thesis_structure(solution):
    pol = solution.policy
    # "carry light objects using 1 arm" (level floor, whether on the floor or in arm)
    for shape in SHAPES:
        for w in (0, 1, 2):
            for pos in (0, 10):
                assert pol[shape, w, pos, 0] == ONE_ARM and pol[shape, w, pos, 1] == ONE_ARM
    # "push heavy objects", "push a sphere or a cylinder"
    for shape in (SPHERE, CYLINDER):
        for w in range(13, 16):
            assert pol[shape, w, 0, 0] == PUSH and pol[shape, w, 10, 0] == PUSH
    # "carry cubes using 2 arms" (a cube heavier than light is never pushed off the start)
    for w in range(3, 16):
        assert pol[CUBE, w, 0, 0] == TWO_ARMS and pol[CUBE, w, 0, 1] == TWO_ARMS
    # "carry objects using 2 arms on the slope"
    for shape in SHAPES:
        for w in range(3, 16):
            for arm in (0, 1):
                assert pol[shape, w, 5, arm] == TWO_ARMS


def test_value_iteration_is_optimal_and_matches_simulation(solution):
    pr = TransporterParams()
    v, start = transporter_policy_value(pr, solution.policy)
    assert np.allclose(v, solution.v) and start == pytest.approx(solution.start_value)
    # Bellman optimality: the value of every non-goal state is its best option's value
    assert np.allclose(solution.v[:, :, :15], solution.q[:, :, :15].max(axis=-1))
    rng = np.random.default_rng(0)
    for _ in range(5):
        other = rng.integers(0, 3, solution.policy.shape)
        assert transporter_policy_value(pr, other)[1] <= solution.start_value + 1e-9
    # Monte Carlo return of the optimal policy in the env
    env = TransporterEnv()
    env.reset(seed=5)
    returns = []
    for _ in range(3000):
        obs, _ = env.reset()
        total, done = 0.0, False
        while not done:
            obs, r, done, _, _ = env.step(int(solution.policy[tuple(obs)]))
            total += r
        returns.append(total)
    se = np.std(returns) / np.sqrt(len(returns))
    assert abs(np.mean(returns) - solution.start_value) < 4 * se


def test_epsilon_greedy_evaluation(solution):
    pr = TransporterParams()
    values = [transporter_policy_value(pr, solution.policy, e)[1] for e in (0.0, 0.07, 0.5)]
    assert values[0] == pytest.approx(solution.start_value)
    assert values[0] > values[1] > values[2]
    # epsilon = 1 is the uniform random policy, whatever policy it is built around
    other = np.zeros_like(solution.policy)
    v1 = transporter_policy_value(pr, other, 1.0)[1]
    assert v1 == pytest.approx(transporter_policy_value(pr, solution.policy, 1.0)[1])


@settings(max_examples=15, deadline=None)
@given(
    length=st.integers(2, 6),
    max_weight=st.integers(0, 4),
    epsilon=st.sampled_from([0.0, 0.07, 0.5]),
    seed=st.integers(0, 2**16),
)
def test_stochastic_evaluation_agrees_with_the_deterministic_one(length, max_weight, epsilon, seed):
    pr = TransporterParams(length=length, slope=(1, length - 1), max_move=1, max_weight=max_weight)
    sol = transporter_value_iteration(pr)
    pol = np.random.default_rng(seed).integers(0, 3, sol.policy.shape)
    # a one-hot distribution is the deterministic choice
    q, start = transporter_option_values(pr, np.eye(3)[pol], epsilon)
    assert start == pytest.approx(transporter_policy_value(pr, pol, epsilon)[1], abs=1e-9)
    # an option's value is its outcome's time plus the behaviour's value after it
    v, _ = transporter_policy_value(pr, pol, epsilon)
    s = (int(pr.shapes[0]), max_weight, 0, 0)
    for a in range(3):
        want = sum(p * (-t + v[n]) for p, n, t in option_outcomes(pr, s, a))
        assert q[s][a] == pytest.approx(want, abs=1e-9)
    # the uniform distribution without exploration is the uniform random policy
    uniform = np.full((*sol.policy.shape, 3), 1.0 / 3.0)
    assert transporter_option_values(pr, uniform)[1] == pytest.approx(
        transporter_policy_value(pr, pol, 1.0)[1], abs=1e-9
    )
    # the optimal policy's option values without exploration are value iteration's
    q_opt, _ = transporter_option_values(pr, np.eye(3)[sol.policy])
    np.testing.assert_allclose(q_opt, sol.q, atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(
    length=st.integers(2, 6),
    max_move=st.integers(1, 2),
    max_weight=st.integers(0, 4),
    gamma=st.sampled_from([1.0, 0.9]),
    seed=st.integers(0, 2**16),
)
def test_value_iteration_beats_every_policy_on_small_configs(
    length, max_move, max_weight, gamma, seed
):
    pr = TransporterParams(
        length=length, slope=(1, length - 1), max_move=max_move, max_weight=max_weight, gamma=gamma
    )
    sol = transporter_value_iteration(pr)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        pol = rng.integers(0, 3, sol.policy.shape)
        v, _ = transporter_policy_value(pr, pol)
        assert np.all(v <= sol.v + 1e-9)


def test_one_rule_policies_are_clearly_worse_than_the_optimum():
    from domains.solvers import single_option_values, transporter_value_iteration

    opt = transporter_value_iteration().start_value
    singles = single_option_values()
    # always two arms is the best one-rule policy, and still 7% slower than optimal
    assert int(np.argmax(singles)) == 1
    assert singles.max() < opt * 1.07 < opt  # returns are negative
    assert singles.max() == pytest.approx(-62.5696, abs=1e-3)


def test_best_option_reads_the_policy_table_on_every_state():
    from domains.solvers import transporter_value_iteration

    sol = transporter_value_iteration()
    for s in [(0, 0, 0, 0), (1, 15, 7, 1), (2, 9, 14, 0)]:
        assert sol.best_option(np.array(s)) == sol.policy[s]
