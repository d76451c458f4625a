"""The Game's DOS, IF and IF-greedy on the core loop reproduce the former Game loop exactly.

Pinned figures: the per-episode histories (steps, return, discounted return,
delayer weight updates and steps to identify, identified, instructed) that
``run_game_episodes``, the Game's own compiled loop of main at 3ac7566, gave
for DOS (its training tail, its game-world episodes, ``evaluate`` with the
weights' and with the true roles), IF with IF-greedy evaluations, and IF with
the CHASE classifier (trusted and with a 2-SE confidence), at a few seeds.
Since issue 23 these learners run as controllers of the core loop
(:func:`mlnlite.instruct._qkernels.run_controlled`): the same draws in the same
order, so the same histories. IF runs with ``initial_values="fixed"`` (the
only Q0 of that loop; the lifted Q0 is a float fed to the same loop).
"""

import json
from pathlib import Path

import numpy as np

from domains.game import GameEnv
from mlnlite.instruct.game_learners import DOSLearner, IFGameLearner

fixed = {"initial_values": "fixed"}


def rl(x):
    """Run-length text of an integer sequence ("11x6" is six 11s)."""
    x = [int(v) for v in x]
    out, i = [], 0
    while i < len(x):
        j = i
        while j < len(x) and x[j] == x[i]:
            j += 1
        out.append(f"{x[i]}x{j - i}" if j - i > 1 else f"{x[i]}")
        i = j
    return " ".join(out)


def summ(h):
    """The pinned columns of a history (NaN written as -1)."""
    upd = np.nan_to_num(h["id_updates"], nan=-1)
    ids = np.nan_to_num(h["identified"], nan=-1)
    return {
        "steps": rl(h["steps"]),
        "ret": round(float(h["return"].sum()), 6),
        "disc": round(float(h["disc_return"].sum()), 6),
        "upd": rl(upd),
        "idsteps": rl(np.nan_to_num(h["id_steps"], nan=-1)),
        "ident": rl(ids),
        "instr": rl(h["instructed"]),
    }


def histories():
    """Run every pinned case; return its figures by name."""
    res = {}
    small = {"size": 4, "n_adversaries": 6}
    for seed in (0, 5):
        d = DOSLearner(train_episodes=1500, seed=seed).fit(
            GameEnv(world_seed=seed + 2, **small), 40, env_seed=seed + 4
        )
        res[f"dos-{seed}"] = {"train": rl(d.training_history_["steps"][-50:]), **summ(d.history_)}
        ev = d.evaluate(GameEnv(world_seed=seed + 2, **small), 15, env_seed=3, seed=9)
        res[f"dos-eval-{seed}"] = summ(ev)
        ev = d.evaluate(
            GameEnv(world_seed=seed + 2, **small), 15, true_roles=True, env_seed=3, seed=9
        )
        res[f"dos-eval-true-{seed}"] = summ(ev)
    for seed in (1, 7, 11):
        lrn = IFGameLearner(eval_every=10, seed=seed, **fixed).fit(
            GameEnv(world_seed=seed), 120, env_seed=seed + 1
        )
        res[f"if-{seed}"] = summ(lrn.history_)
        res[f"if-greedy-{seed}"] = summ(lrn.greedy_history_)
        res[f"if-seen-{seed}"] = int(lrn.seen_.sum())
        res[f"if-q-{seed}"] = round(float(lrn.q_[lrn.seen_].sum()), 6)
    for seed, z in ((2, 0.0), (4, 2.0)):
        env = GameEnv(delayer_chase_max=0.7, world_seed=seed + 5)
        lrn = IFGameLearner(
            chase_classifier=True,
            confidence_z=z,
            instructed_fraction=0.3,
            eval_every=20,
            seed=seed,
            **fixed,
        ).fit(env, 150, env_seed=seed)
        res[f"chase-{seed}"] = summ(lrn.history_)
        res[f"chase-greedy-{seed}"] = summ(lrn.greedy_history_)
        res[f"chase-allow-{seed}"] = [
            lrn.allow_delayer_.astype(int).tolist(),
            lrn.allow_retriever_.astype(int).tolist(),
        ]
        res[f"chase-stats-{seed}"] = round(float(lrn.stats_.sum()), 6)
    return res


# What run_game_episodes gave (main at 3ac7566), written by ``histories()`` there.
PINNED = json.loads((Path(__file__).parent / "game_loop_pins.json").read_text())


def test_game_learners_reproduce_the_former_loop():
    got = histories()
    assert got.keys() == PINNED.keys()
    for name, want in PINNED.items():
        assert got[name] == want, name
