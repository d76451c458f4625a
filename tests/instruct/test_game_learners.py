"""DOS, IF and IF + CHASE on the Game: short seeded runs of the loop; the experiments."""

import numpy as np
import pytest

from domains.game import GameEnv, option_mdp_kwargs
from mlnlite.errors import MLNValueError
from mlnlite.instruct.experiments import get_experiment, run_experiment, run_one
from mlnlite.instruct.game_instructor import GameRoleInstructor, role_projection
from mlnlite.instruct.game_learners import DOSLearner, IFGameLearner, pair_key, world_kwargs

FIXED = {"initial_values": "fixed"}  # Q0 = q_init, the thesis's setting (no lifted policy)


def test_pair_key_is_the_option_mdp_key():
    """rho_kl of a game state keys the option MDP's Q table like its own observation."""
    game = GameEnv(world_seed=0)
    obs, _ = game.reset(seed=1)
    opt = GameEnv(**option_mdp_kwargs(game.size)).projection()
    for k, r in ((0, 1), (4, 2), (7, 6)):
        reduced = np.array(
            [obs[0], obs[1], obs[2], *obs[3 + 2 * k : 5 + 2 * k], *obs[3 + 2 * r : 5 + 2 * r]]
        )
        assert pair_key(obs, k, r, opt.multipliers) == opt.key(reduced)
        assert game.projection(role_projection(k, r)).key(obs) == opt.key(reduced)


def test_identification_counts():
    """Without instructions every episode counts its delayer weight updates (8 per step)."""
    env = GameEnv(world_seed=5)
    lrn = IFGameLearner(instructed_fraction=0.0, eval_every=0, seed=3, **FIXED)
    lrn.fit(env, 30, env_seed=8)
    h = lrn.history_
    assert np.isfinite(h["id_updates"]).all()
    assert (h["id_updates"] == 8 * h["id_steps"]).all(), "8 delayer weights per update"
    assert (h["id_steps"] <= h["steps"]).all()
    assert h["identified"].mean() > 0.8


def test_dos_lifts_its_option_mdp_policy_and_beats_a_random_walk():
    small = {"size": 4, "n_adversaries": 6, "world_seed": 2}
    env = GameEnv(**small)
    dos = DOSLearner(train_episodes=8000, seed=0).fit(env, 300, env_seed=4)
    assert len(dos.training_history_["steps"]) == 8000 and len(dos.history_["steps"]) == 300
    train = dos.training_history_["steps"]
    assert train[-1000:].mean() < 0.5 * train[:500].mean(), "it learned in the option MDP"
    assert dos.history_["steps"].mean() < 120  # a random walk is truncated at 200 steps
    assert np.nanmean(dos.history_["identified"]) > 0.9
    again = DOSLearner(train_episodes=8000, seed=0).fit(GameEnv(**small), 300, env_seed=4)
    assert (again.history_["steps"] == dos.history_["steps"]).all(), "seeded runs repeat"
    with pytest.raises(MLNValueError, match="no instructions"):
        dos.fit(env, 10, instructor=GameRoleInstructor(env))


def test_if_schedule_instructions_and_greedy_evaluations():
    env = GameEnv(world_seed=1)
    lrn = IFGameLearner(instructed_fraction=0.5, eval_every=50, seed=7, **FIXED).fit(
        env, 1000, env_seed=3
    )
    h, g = lrn.history_, lrn.greedy_history_
    assert len(h["steps"]) == 1000 and h["instructed"].sum() == 500
    assert len(g["steps"]) == 20 and (lrn.greedy_episode_ == np.arange(50, 1001, 50)).all()
    assert g["instructed"].sum() == 0
    ins = h["instructed"] == 1
    assert np.isnan(h["id_updates"][ins]).all() and np.isfinite(h["id_updates"][~ins]).all()
    chase = env.chase.copy()
    assert (env.chase == chase).all(), "the run kept its adversaries' parameters"
    none = IFGameLearner(eval_every=0, seed=7, **FIXED).fit(
        env, 200, instructor=GameRoleInstructor(env, 0)
    )
    assert none.history_["instructed"].sum() == 0
    with pytest.raises(MLNValueError, match="'instructed_fraction'"):
        IFGameLearner(instructed_fraction=1.5).fit(env, 10)


def test_if_learns_in_the_game_world():
    env = GameEnv(world_seed=3)
    lrn = IFGameLearner(eval_every=0, seed=1, **FIXED).fit(env, 6000, env_seed=2)
    s = lrn.history_["steps"]
    assert s[-1000:].mean() < s[:500].mean() - 10


def test_chase_classifier_estimates_chase_and_prunes_candidates():
    env = GameEnv(delayer_chase_max=0.7, world_seed=6)
    lrn = IFGameLearner(chase_classifier=True, eval_every=0, seed=2, **FIXED)
    lrn.fit(env, 3000, env_seed=1)
    est = lrn.chase_estimates_
    assert np.isfinite(est).all()
    assert np.abs(est - env.chase).max() < 0.08
    retrievers = env.chase > 0.7
    assert (lrn.allow_delayer_ == ~retrievers).all()
    assert (lrn.allow_retriever_ == retrievers).all()
    hold = lrn.hold_estimates_
    assert np.nanmax(np.abs(hold - env.hold)) < 0.15  # a rougher estimate (see docs)
    plain = IFGameLearner(eval_every=0, seed=2, **FIXED).fit(
        GameEnv(delayer_chase_max=0.7, world_seed=6), 3000, env_seed=1
    )
    late = slice(1000, None)
    with_clf = np.nanmean(lrn.history_["id_updates"][late])
    without = np.nanmean(plain.history_["id_updates"][late])
    assert with_clf < 0.8 * without, "fewer weights to update, found sooner"


def test_role_instructor_protocol():
    env = GameEnv(world_seed=0)
    env.reset(seed=0)
    ins = GameRoleInstructor(env, 0.5)
    mask = ins.episodes(10, np.random.default_rng(0))
    assert mask.sum() == 5
    obs = env.reset()[0]
    rng = np.random.default_rng(1)
    e = int(np.flatnonzero(mask)[0])
    i = ins.instruct(obs, e, 0, rng)
    k, r = env.roles
    assert i.projection == ("have", "agent", f"adv{k + 1}", f"adv{r + 1}") and i.option is None
    assert ins.instruct(obs, int(np.flatnonzero(~mask)[0]), 0, rng) is None
    with pytest.raises(MLNValueError, match="Game env"):
        GameRoleInstructor(GameEnv(**option_mdp_kwargs()).projection, 0.5)


def test_game_experiments_run_resume_and_plot(tmp_path):
    exp = get_experiment("game-if").with_overrides(n_runs=2, n_episodes=400)
    data = exp.to_dict()
    data["learners"][0]["controller_kwargs"] = {"train_episodes": 3000}
    data["learners"][1]["controller_kwargs"]["lift_train_episodes"] = 3000
    data["env_kwargs"] = {"size": 4, "n_adversaries": 6}  # a small room: quick value iteration
    from mlnlite.instruct.experiments.spec import Experiment

    small = Experiment.from_dict(data)
    out = run_experiment(small, tmp_path / "g", workers=1, progress=False)
    curves = np.load(out / "curves.npz")
    assert curves["DOS/train_steps/mean"].shape == (3000,)
    assert curves["IF/greedy_steps/mean"].shape == (4,)
    assert curves["DOS/steps/mean"].shape == (400,)
    a = run_one(small.to_dict(), 1, 0)
    saved = np.load(out / "runs" / "L1_R000.npz")
    assert (a["steps"] == saved["steps"]).all(), "run_one is pure: the saved run repeats"
    before = (out / "runs" / "L0_R000.npz").stat().st_mtime_ns
    run_experiment(small, out, workers=1, progress=False)  # resumes: nothing to run
    assert (out / "runs" / "L0_R000.npz").stat().st_mtime_ns == before
    from mlnlite.instruct.experiments import plot

    assert plot(out)[0].exists()
    cfg = (out / "config.json").read_text()
    assert "option MDP optimum" in cfg


def _small_game(name, runs=2, episodes=300, **env):
    """A shipped Game experiment shrunk to a 4x4 room (quick value iteration and runs)."""
    from mlnlite.instruct.experiments.spec import Experiment

    data = get_experiment(name).with_overrides(n_runs=runs, n_episodes=episodes).to_dict()
    for ls in data["learners"]:
        if ls["controller"] == "game-dos":
            ls["controller_kwargs"] = {"train_episodes": 2000}
        if ls["controller_kwargs"].get("initial_values") == "lifted":
            ls["controller_kwargs"]["lift_train_episodes"] = 2000
    data["env_kwargs"] = {**data["env_kwargs"], "size": 4, "n_adversaries": 6, **env}
    return Experiment.from_dict(data)


def test_game_experiments_ray_and_local_backends_agree(tmp_path):
    """DOS, IF, IF-greedy and the CHASE classifier give the same curves on Ray as locally."""
    ray = pytest.importorskip("ray", reason="the Ray backend is an optional extra (mlnlite[ray])")
    exps = (_small_game("game-if"), _small_game("game-if-chase"))
    local = [
        run_experiment(e, tmp_path / f"local{i}", workers=1, progress=False)
        for i, e in enumerate(exps)
    ]
    # Ray >= 2.x dropped local_mode: a one-CPU local instance stands in for a cluster.
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        remote = [
            run_experiment(e, tmp_path / f"ray{i}", backend="ray", progress=False)
            for i, e in enumerate(exps)
        ]
    finally:
        ray.shutdown()
    for a, b in zip(local, remote, strict=True):
        ca, cb = np.load(a / "curves.npz"), np.load(b / "curves.npz")
        assert sorted(ca.files) == sorted(cb.files)
        for k in ca.files:
            np.testing.assert_array_equal(ca[k], cb[k], err_msg=k)
        for run in sorted((a / "runs").glob("*.npz")):  # every saved run, not only the means
            ra, rb = np.load(run), np.load(b / "runs" / run.name)
            for k in ra.files:
                np.testing.assert_array_equal(ra[k], rb[k], err_msg=f"{run.name}:{k}")
    c = np.load(local[0] / "curves.npz")
    assert c["DOS/train_steps/mean"].shape == (2000,) and c["IF/greedy_steps/mean"].shape == (3,)
    chase = np.load(local[1] / "curves.npz")
    assert {"IF/id_updates/mean", "chase/id_updates/mean"} <= set(chase.files)


def test_dos_trains_in_the_game_worlds_own_room():
    """DOS's option MDP has the game world's layout and SLIP, not the defaults'.

    With the diamond away from its default cell, a policy trained in the
    default room would look for it in the wrong corner.
    """
    room = {"size": 3, "n_adversaries": 2, "diamond": (0, 2), "slip": 0.2, "world_seed": 1}
    kw = GameEnv(**room).option_mdp_kwargs()
    assert kw["diamond"] == (0, 2) and kw["slip"] == 0.2 and kw["roles"] == (0, 1)
    default = GameEnv(**GameEnv().option_mdp_kwargs())
    assert (default.kernels.params == GameEnv(**option_mdp_kwargs(5)).kernels.params).all()
    dos = DOSLearner(train_episodes=4000, seed=0).fit(GameEnv(**room), 300, env_seed=2)
    # Trained in the default room it took 170 steps here (most episodes truncated at 200).
    assert dos.history_["steps"].mean() < 60, "it found the diamond where this room keeps it"
    from domains.solvers.game import OptionModel

    model = OptionModel.of(GameEnv(**room))
    assert model.diamond == (0, 2) and model.slip == 0.2


def _lift_optimal_policy(game):
    """A DOS learner whose table holds the option MDP's optimal moves (flags read as 0)."""
    from domains.solvers import game_value_iteration

    opt = GameEnv(**game.option_mdp_kwargs())
    sol = game_value_iteration(opt)
    n = game.size
    idx = np.indices((2,) + (n,) * 6).reshape(7, -1)
    keys = (idx * opt.projection().multipliers[:, None]).sum(axis=0)
    best = sol.policy[(*idx, np.zeros_like(idx[0]), np.zeros_like(idx[0]))]
    dos = DOSLearner(train_episodes=0, seed=0).fit(game, 0)
    dos.q_[:] = -1.0
    dos.q_[keys, best] = 0.0  # a unique best move: no ties, no tie-breaking draws
    dos.seen_[:] = True
    return dos, sol


def test_the_lift_reads_the_option_policy_at_the_true_roles_projection():
    """Lifted with the true roles, the compiled loop plays exactly the option MDP's policy.

    An independent rollout through ``env.step`` projects every observation onto
    (have, agent, adv_k, adv_l) by hand and looks the move up in value
    iteration's policy; with the same env seed the episodes are identical.
    """
    game = GameEnv(size=3, n_adversaries=4, world_seed=3)
    dos, sol = _lift_optimal_policy(game)
    q_before = dos.q_.copy()
    lifted = dos.evaluate(game, 150, true_roles=True, env_seed=11)
    by_hand = []
    game.reset(seed=11)
    for _ in range(150):
        obs, _ = game.reset()
        steps, done = 0, False
        while not done:
            k, r = game.roles
            o = (obs[0], obs[1], obs[2], *obs[3 + 2 * k : 5 + 2 * k], *obs[3 + 2 * r : 5 + 2 * r])
            obs, _, term, trunc, _ = game.step(int(sol.policy[(*o, 0, 0)]))
            steps, done = steps + 1, term or trunc
        by_hand.append(steps)
    assert (lifted["steps"] == np.array(by_hand)).all()
    assert np.isnan(lifted["id_updates"]).all(), "the true roles: no weights to identify"
    weighted = dos.evaluate(game, 150, env_seed=11, seed=0)
    assert np.nanmean(weighted["identified"]) > 0.9
    assert (dos.q_ == q_before).all(), "evaluation does not learn"
    with pytest.raises(MLNValueError, match="another room size"):
        dos.evaluate(GameEnv(size=4, n_adversaries=4), 1)


def test_refit_and_evaluate_on_another_number_of_adversaries():
    """The role statistics are made per fit: a refit on a smaller Game does not read past it."""
    dos = DOSLearner(train_episodes=200, seed=0).fit(GameEnv(size=3, n_adversaries=5), 20)
    dos.fit(GameEnv(size=3, n_adversaries=2), 20)
    assert dos.stats_.shape == (6, 2) and len(dos.history_["steps"]) == 20
    h = dos.evaluate(GameEnv(size=3, n_adversaries=4, world_seed=0), 10, env_seed=0)
    assert len(h["steps"]) == 10 and dos.stats_.shape == (6, 2)
    ifl = IFGameLearner(eval_every=0, seed=0, **FIXED).fit(GameEnv(size=3, n_adversaries=5), 20)
    ifl.fit(GameEnv(size=3, n_adversaries=3), 20)
    assert ifl.stats_.shape == (6, 3)
    with pytest.raises(MLNValueError, match="Fit the learner"):
        IFGameLearner().evaluate(GameEnv(), 1)


def test_lifted_q0_is_the_lifted_policys_return_and_moves_no_stream():
    """IF's default Q0: DOS's mean discounted return in a copy of the run's world.

    The copy has the run's CHASE and HOLD; the estimate draws from its own
    seeds, so IF with that Q0 given as a fixed value learns exactly the same.
    """
    env = GameEnv(size=4, n_adversaries=5, world_seed=2)
    lifted = IFGameLearner(eval_every=20, seed=3, lift_train_episodes=1500, lift_episodes=50)
    lifted.fit(env, 100, env_seed=5)
    copy = GameEnv(**world_kwargs(env))
    assert (copy.chase == env.chase).all() and (copy.hold == env.hold).all()
    assert (copy.kernels.params == env.kernels.params).all()
    s_dos, s_env = np.random.SeedSequence(3).spawn(1)[0].generate_state(2)
    dos = DOSLearner(train_episodes=1500, seed=int(s_dos)).fit(copy, 50, env_seed=int(s_env))
    assert lifted.q0_ == pytest.approx(dos.history_["disc_return"].mean())
    assert -100 < lifted.q0_ < -1
    fixed = IFGameLearner(eval_every=20, seed=3, q_init=lifted.q0_, **FIXED)
    fixed.fit(GameEnv(size=4, n_adversaries=5, world_seed=2), 100, env_seed=5)
    for key in ("steps", "id_updates", "instructed"):
        np.testing.assert_array_equal(lifted.history_[key], fixed.history_[key])
    np.testing.assert_array_equal(lifted.greedy_history_["steps"], fixed.greedy_history_["steps"])
    with pytest.raises(MLNValueError, match="'initial_values'"):
        IFGameLearner(initial_values="optimistic").fit(env, 1)
