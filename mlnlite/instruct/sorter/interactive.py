"""A person instructs the Sorter learner at a prompt.

``mlnlite experiment run sorter-interactive`` runs :func:`interactive_session`.

The state is shown as text; the person types the entity to point at (``O1`` ..
``B3``; ``Pickup``/``Drop`` are spelt as pointing at where the robot stands, see
:mod:`.gestures`), ``auto`` to let the optimal instructor point for the rest of
that episode, or ``quit``. A state the person already answered (up to a renaming of
colours) is not asked again. After the instructed episodes the MLN models are
learned from the answers, the learner runs on its own (Algorithm 2), and the
session prints what it learned and how it did.

The instructed episodes are replayed by the learner exactly as the person saw
them: the Sorter is deterministic, the learner's env is seeded like the session's,
and during the training period the learner executes the instructions.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from domains.sorter import ENTITIES, OPTIONS, SorterEnv, relational_key
from mlnlite.errors import MLNError, MLNValueError
from mlnlite.instruct.sorter.gestures import pi_reading
from mlnlite.instruct.sorter.instructors import OptimalInstructor, SorterInstructor

HELP = (
    "Point at an entity by typing its name: O1 O2 O3 (objects) or B1 B2 B3 (baskets).\n"
    "Pointing at where the robot stands means Pickup (an object) or Drop (a basket).\n"
    "'auto' lets the optimal instructor finish this episode; 'quit' ends the session."
)


class AnswersInstructor(SorterInstructor):
    """Points where a person pointed in the same state (up to colour renaming)."""

    name = "person"

    def __init__(self, env: SorterEnv, answers: dict[int, int]) -> None:
        super().__init__(env)
        self.answers = dict(answers)

    def option(self, obs: np.ndarray) -> int:
        """Return the option of the person's answer (the optimal one where none was given)."""
        e = self.answers.get(int(relational_key(np.asarray(obs, dtype=np.int64))))
        return super().option(obs) if e is None else pi_reading(obs, e)


def _parse(text: str) -> str | int:
    t = text.strip()
    if t.lower() in ("auto", "quit", "q", "?", "help", ""):
        return {"q": "quit", "help": "?", "": "?"}.get(t.lower(), t.lower())
    for i, e in enumerate(ENTITIES):
        if t.upper() == e:
            return i
    return "?"


def _ask(input_fn: Callable[[str], str], ep: int, n_train: int) -> str:
    """Read one answer; the end of standard input is a clean error, not EOFError.

    Exit status 1, not 130: 130 (128 + SIGINT) says Ctrl-C, which still gives
    it; an input that runs out (``< /dev/null``, a script with too few answers,
    Ctrl-D) is bad input, like every other the command line refuses.
    """
    try:
        return input_fn("point at> ")
    except EOFError:
        raise MLNError(
            f"standard input ended during instructed episode {ep + 1} of {n_train}: "
            "sorter-interactive reads each answer from the terminal; nothing was learned",
            suggestion="run it in a terminal, type 'auto' to let the optimal instructor "
            "finish an episode, or 'quit' to end the instructions",
        ) from None


def interactive_session(
    input_fn: Callable[[str], str],
    write: Callable[[str], None],
    *,
    n_train: int = 2,
    n_episodes: int = 300,
    seed: int = 0,
    random_start: bool = True,
) -> dict[str, object]:
    """Run a session; return the learner and what it reached (for tests and notebooks)."""
    from mlnlite.instruct.sorter.learner import SorterIFLearner

    if n_episodes <= n_train:
        raise MLNValueError(f"--episodes ({n_episodes}) must exceed --train ({n_train}).")
    env = SorterEnv(render_mode="ansi", random_start=random_start)
    optimal = OptimalInstructor(env)
    env_seed = int(np.random.SeedSequence([seed, 0]).generate_state(1)[0])
    env.reset(seed=env_seed)  # the learner draws its starts after the same reset
    answers: dict[int, int] = {}
    write(HELP)
    stop = False
    for ep in range(n_train):
        obs, _ = env.reset()
        auto = False
        write(f"\n--- instructed episode {ep + 1} of {n_train} ---")
        while True:
            key = int(relational_key(obs))
            if key not in answers:
                entity = -1
                while entity < 0 and not (auto or stop):
                    write(env.render())
                    reply = _parse(_ask(input_fn, ep, n_train))
                    if reply == "quit":
                        stop = True
                    elif reply == "auto":
                        auto = True
                    elif reply == "?":
                        write(HELP)
                    else:
                        entity = int(reply)
                if auto or stop:
                    entity = int(np.asarray(optimal.point(obs, np.random.default_rng(0))))
                answers[key] = entity
            a = pi_reading(obs, answers[key])
            obs, _r, term, trunc, _ = env.step(a)
            if not (auto or stop):
                write(f"  -> {OPTIONS[a]}")
            if term or trunc:
                break
        if stop and ep == n_train - 1:
            write("(the optimal instructor finished the instructed episodes)")
    learner = SorterIFLearner(n_train=n_train, seed=seed)
    learner.fit(
        SorterEnv(random_start=random_start),
        n_episodes,
        instructor=AnswersInstructor(env, answers),
        env_seed=env_seed,
    )
    h = learner.history_
    tail = h["steps"][-min(100, n_episodes - n_train) :]
    src = h["sources"][n_train:].sum(0)
    frac = src / max(int(src.sum()), 1)
    write(
        f"\nthe learner ran {n_episodes - n_train} episodes on its own after your "
        f"{len(learner.instructions_)} instructions"
    )
    write(f"steps to sort in its last {tail.size} episodes: {tail.mean():.2f} (optimum 11)")
    write(
        "options chosen by: "
        + ", ".join(
            f"{n} {100 * v:.1f}%"
            for n, v in zip(
                ("instruction", "pi-MLN", "Phi-MLN", "Q-learner", "exploration"), frac, strict=True
            )
            if v > 0
        )
    )
    if learner.mln_ is not None:
        write("what the Goto(basket) MLN learned from you (weights by mlnlite):")
        for c in learner.mln_.learned_clauses():
            if c.model == "Goto(basket)" and not c.hard:
                write(f"  {c.weight:9.3f}  {c.clause}")
    return {"learner": learner, "answers": answers, "final_steps": float(tail.mean())}
