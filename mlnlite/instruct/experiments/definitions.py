"""The shipped experiments: the SMDP-Q baselines of thesis figs 3.3, 3.5 and 4.3/4.4.

Later issues add learners (instruction models) to these definitions; the domain,
episodes, runs and seeds stay, so curves remain comparable.
"""

from __future__ import annotations

from dataclasses import replace

from domains.game_option import option_mdp_kwargs
from mlnlite.errors import MLNValueError
from mlnlite.instruct.experiments.spec import Experiment, LearnerSpec

# Thesis 3.5.3: epsilon = 0.07, alpha = 0.1 (used for every SMDP-Q baseline here).
SMDPQ = LearnerSpec("SMDP-Q", alpha=0.1, epsilon=0.07)

# ---- Transporter, pi-instructions (thesis 3.5, Fig 3.3) -------------------------
# The thesis gives no zeta and no cut-off. Ours: zeta in {0.05, 0.1, 0.3} (about
# 0.3, 0.6 and 1.8 instructions per episode of ~6 decisions) and instructions
# only in the first 1000 episodes, half the thesis's convergence time, so that
# each curve shows whether the learner carries on without them.
ZETAS = (0.05, 0.1, 0.3)
CUTOFF = 1000
TRANSPORTER_METRIC = {"categorical": ("shape", "in_arm")}  # weight, position scaled by 15


def _instructed(
    label: str, controller: str, zeta: float, instructor: str = "transporter-optimal", **kw: object
) -> LearnerSpec:
    ikw: dict[str, object] = {"zeta": zeta, "cutoff": CUTOFF}
    if instructor == "transporter-noisy":
        ikw["p"] = NOISE
    return LearnerSpec(
        label,
        alpha=0.1,
        epsilon=0.07,
        controller=controller,
        controller_kwargs=dict(kw),
        instructor=instructor,
        instructor_kwargs=ikw,
    )


NOISE = 0.2  # the noisy instructor's error rate (issue 8)
INSTRUCTOR_KINDS = (
    ("clean", "transporter-optimal"),
    ("noisy", "transporter-noisy"),
    ("slope-blind", "transporter-oblivious"),
)

# The model checked by Q (beyond the thesis): Q overrules the k-NN with tail
# averages of Q after 30 updates (chosen on 10-run trials of 3, 10 and 30).
CHECKED = {"nmin": 30, "averaged": True}


def _q_instr(zeta: float, instructor: str = "transporter-optimal") -> LearnerSpec:
    return _instructed(f"Q+instr z={zeta:g}", "follow-instructions", zeta, instructor)


# Session 8 made Algorithm 1's default conf(Q) the evidence of realised returns;
# session 9 its balanced test of the advice with relabelled instructions.
# The experiments not re-run since keep the rule their recorded figures were
# measured with (session 6's scale-free conf(Q); the same streams bit for bit):
# transporter-peers, -calibrated, -ask, -human. transporter-if (Fig 3.3),
# -noisy, -oblivious and -confidence's "IF balanced+relabel" rows run session
# 9's default (SESSION9_RULE, spelled out). Session 10 appended to -human an
# "IF default rule" row per teacher on SESSION9_RULE (the recorded rows unchanged).
# Session 11 moved all of those rows to its default (SESSION11_RULE, below).
RECORDED_RULE: dict[str, object] = {"confidence": "scale-free"}
# Session 8's evidence rule with its greedy test of the advice (the default then),
# and session 9's default, both spelled out so that a later default leaves their
# rows as measured.
SESSION8_RULE: dict[str, object] = {
    "confidence": "evidence",
    "advice_test": "greedy",
    "relabel": False,
    "fallback": "q",
}
SESSION9_RULE: dict[str, object] = {
    "confidence": "evidence",
    "advice_test": "balanced",
    "relabel": True,
    "fallback": "q",
}
# Session 11: where the model is not confident and every option has a target, the
# highest evidence mean instead of Q's greedy option (the default since). The rows
# that ran SESSION9_RULE run it in place (same seeds), re-measured at 50 runs.
SESSION11_RULE: dict[str, object] = {**SESSION9_RULE, "fallback": "evidence"}


def _if(
    zeta: float,
    instructor: str = "transporter-optimal",
    label: str = "IF",
    rule: dict[str, object] | None = None,
) -> LearnerSpec:
    kw = {**TRANSPORTER_METRIC, **(RECORDED_RULE if rule is None else rule)}
    return _instructed(f"{label} z={zeta:g}", "algorithm-1", zeta, instructor, **kw)


# Instructors that behave like people (beyond the thesis, issue 24): the optimal
# instructor wrapped (mlnlite.instruct.human_instructors). Tag, wrapper keyword
# arguments, and the consistency Policy Shaping is told (Griffith et al.'s C: the
# true one where there is one; 0.99 as for the clean instructor otherwise).
HUMAN_KINDS: tuple[tuple[str, dict[str, object], float], ...] = (
    ("clean", {"kind": "none"}, 0.99),
    ("silent", {"kind": "silent", "p_answer": 0.7}, 0.99),
    ("C=0.9", {"kind": "inconsistent", "consistency": 0.9}, 0.9),
    ("C=0.8", {"kind": "inconsistent", "consistency": 0.8}, 0.8),
    ("late", {"kind": "late"}, 0.99),
)


def _human_trio(tag: str, wrap: dict[str, object], consistency: float) -> tuple[LearnerSpec, ...]:
    """Return IF, Policy Shaping and TAMER+RL with one human-like instructor (zeta 0.1).

    With the late instructor every learner knows its teacher speaks one decision
    late (``instruction_lag=1``: each instruction is filed under the state it was
    meant for); the row "IF late, as given" is IF taking it where it arrives.
    """
    ikw = {"zeta": 0.1, "cutoff": CUTOFF, **wrap}
    lag = {"instruction_lag": 1} if wrap.get("kind") == "late" else {}

    def spec(label: str, controller: str, **kw: object) -> LearnerSpec:
        return LearnerSpec(
            f"{label} {tag}",
            controller=controller,
            controller_kwargs=dict(kw),
            instructor="transporter-human",
            instructor_kwargs=dict(ikw),
        )

    trio = (
        spec("IF", "algorithm-1", **TRANSPORTER_METRIC, **RECORDED_RULE, **lag),
        spec("PolicyShaping", "policy-shaping", consistency=consistency, **lag),
        spec("TAMER+RL", "tamer-rl", **TRANSPORTER_METRIC, **lag),
    )
    if lag:
        trio += (spec("IF", "algorithm-1", **TRANSPORTER_METRIC, **RECORDED_RULE),)
        trio = (*trio[:3], replace(trio[3], label=f"IF {tag}, as given"))
    return trio


def _human_if(
    tag: str, wrap: dict[str, object], consistency: float, rule: dict[str, object]
) -> tuple[LearnerSpec, ...]:
    """Return :func:`_human_trio`'s IF rows (the late teacher's two), Algorithm 1 on ``rule``."""
    rows = tuple(ls for ls in _human_trio(tag, wrap, consistency) if ls.label.startswith("IF "))
    return tuple(
        replace(
            ls,
            label=ls.label.replace("IF ", "IF default rule ", 1),
            controller_kwargs={**ls.controller_kwargs, **rule},
        )
        for ls in rows
    )


def _peers(
    instructor: str, consistency: float, rule: dict[str, object] | None = None
) -> tuple[LearnerSpec, ...]:
    z = 0.1
    return (
        SMDPQ,
        _q_instr(z, instructor),
        _if(z, instructor, rule=rule),
        _instructed("kNN-only z=0.1", "knn-only", z, instructor, **TRANSPORTER_METRIC),
        _instructed(
            "PolicyShaping z=0.1", "policy-shaping", z, instructor, consistency=consistency
        ),
        _instructed("TAMER+RL z=0.1", "tamer-rl", z, instructor, **TRANSPORTER_METRIC),
    )


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            name="transporter-smdpq",
            domain="transporter",
            learners=(SMDPQ,),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=250,
            title="Transporter: SMDP Q-learning (thesis Fig 3.3 baseline)",
            description="Fig 3.3 baseline: SMDP-Q on the Transporter, 15,000 episodes, 50 runs.",
        ),
        Experiment(
            name="transporter-if",
            domain="transporter",
            learners=(
                SMDPQ,
                *(_q_instr(z) for z in ZETAS),
                *(_if(z, rule=SESSION11_RULE) for z in ZETAS),  # Fig 3.3: the default (session 11)
                _instructed("kNN-only z=0.1", "knn-only", 0.1, **TRANSPORTER_METRIC),
            ),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter: instruction framework (Algorithm 1) vs SMDP-Q (thesis Fig 3.3)",
            description="Fig 3.3: IF and SMDP-Q following instructions, zeta 0.05/0.1/0.3.",
        ),
        Experiment(
            name="transporter-peers",
            domain="transporter",
            learners=_peers("transporter-optimal", 0.99),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter, clean instructor (zeta 0.1): IF vs Policy Shaping vs TAMER+RL",
            description="IF against Policy Shaping and TAMER+RL, optimal instructor.",
        ),
        Experiment(
            name="transporter-noisy",
            domain="transporter",
            learners=_peers("transporter-noisy", 1.0 - NOISE, rule=SESSION11_RULE),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter, noisy instructor (p = 0.2, zeta 0.1): IF vs peers",
            description="Robustness: a wrong option in 20% of the instructions.",
        ),
        Experiment(
            name="transporter-oblivious",
            domain="transporter",
            learners=_peers("transporter-oblivious", 0.99, rule=SESSION11_RULE),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter, instructor blind to the slope (zeta 0.1): IF vs peers",
            description="Robustness: instructions optimal as if there were no slope.",
        ),
        Experiment(
            name="transporter-calibrated",
            domain="transporter",
            learners=(
                SMDPQ,
                *(_if(z) for z in (0.05, 0.1)),
                *(
                    _instructed(f"calibrated z={z:g}", "calibrated", z, **TRANSPORTER_METRIC)
                    for z in (0.05, 0.1)
                ),
                _if(0.1, "transporter-noisy", label="IF noisy"),
                _instructed(
                    "calibrated noisy z=0.1",
                    "calibrated",
                    0.1,
                    "transporter-noisy",
                    **TRANSPORTER_METRIC,
                ),
            ),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter: calibrated confidences vs Algorithm 1's thresholds",
            description="Beyond the thesis: posterior and standard error instead of thresholds.",
        ),
        Experiment(
            name="transporter-checked",
            domain="transporter",
            learners=(
                SMDPQ,
                *(
                    _instructed(
                        f"checked {tag} z=0.1",
                        "model-checked",
                        0.1,
                        ins,
                        **TRANSPORTER_METRIC,
                        **CHECKED,
                    )
                    for tag, ins in (
                        ("clean", "transporter-optimal"),
                        ("noisy", "transporter-noisy"),
                        ("slope-blind", "transporter-oblivious"),
                    )
                ),
            ),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter: the k-NN model checked by Q's tail averages, three instructors",
            description="Beyond the thesis: Q overrules the model where it has shown it wrong.",
        ),
        Experiment(
            name="transporter-ask",
            domain="transporter",
            learners=(
                SMDPQ,
                _if(0.1),
                _if(0.3),
                LearnerSpec(
                    "IF asks for help",
                    controller="algorithm-1",
                    controller_kwargs={**TRANSPORTER_METRIC, **RECORDED_RULE, "ask_for_help": True},
                    instructor="transporter-optimal",
                    instructor_kwargs={"zeta": 0.0, "cutoff": CUTOFF},
                ),
            ),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter: asking for help when both confidences are low",
            description="Beyond the thesis: instructions on request instead of at random.",
        ),
        Experiment(
            name="transporter-confidence",
            domain="transporter",
            learners=(
                SMDPQ,
                *(
                    _instructed(
                        f"IF {rule} {tag} z=0.1",
                        "algorithm-1",
                        0.1,
                        ins,
                        **TRANSPORTER_METRIC,
                        confidence=conf,
                        neighbours="fixed",
                    )
                    for rule, conf in (("QThresh=0.5", "variance"), ("scale-free", "scale-free"))
                    for tag, ins in INSTRUCTOR_KINDS
                ),
                # Session 7 (issue 24): the k-NN's k from the instructor's self-agreement,
                # the default; the rows above keep the thesis's fixed k = 3.
                *(
                    _instructed(
                        f"IF scale-free+agreement {tag} z=0.1",
                        "algorithm-1",
                        0.1,
                        ins,
                        **TRANSPORTER_METRIC,
                        confidence="scale-free",
                        neighbours="agreement",
                    )
                    for tag, ins in INSTRUCTOR_KINDS
                ),
                # Session 8 (issue 24 item 2): conf(Q) from the evidence of realised
                # returns (visit-count steps, Welch's t); k from agreement. Its test of
                # the model's advice was the greedy one (pinned since session 9).
                *(
                    _instructed(
                        f"IF evidence {tag} z=0.1",
                        "algorithm-1",
                        0.1,
                        ins,
                        **TRANSPORTER_METRIC,
                        **SESSION8_RULE,
                    )
                    for tag, ins in INSTRUCTOR_KINDS
                ),
                # Session 9 (issue 24 item 2): the balanced test of the advice and
                # instructions relabelled where the evidence refutes them; since
                # session 11 with the evidence fallback (the default, SESSION11_RULE).
                *(
                    _instructed(
                        f"IF balanced+relabel {tag} z=0.1",
                        "algorithm-1",
                        0.1,
                        ins,
                        **TRANSPORTER_METRIC,
                        **SESSION11_RULE,
                    )
                    for tag, ins in INSTRUCTOR_KINDS
                ),
            ),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter: Algorithm 1 with the thesis's QThresh vs a scale-free conf(Q)",
            description="Scale-free conf(Q) (gap in standard errors) vs QThresh = 0.5, "
            "k from the instructor's self-agreement, the evidence of realised "
            "returns, and its balanced test with relabelled instructions; 3 instructors.",
        ),
        Experiment(
            name="transporter-human",
            domain="transporter",
            learners=(
                SMDPQ,
                *(ls for kind in HUMAN_KINDS for ls in _human_trio(*kind)),
                # Session 10: IF on session 9's default rule beside the recorded rows
                # (appended, so the rows above keep their seeds and streams).
                *(ls for kind in HUMAN_KINDS for ls in _human_if(*kind, rule=SESSION11_RULE)),
            ),
            n_episodes=15000,
            n_runs=50,
            metric="return",
            smooth=100,
            title="Transporter, instructors that behave like people (zeta 0.1): IF vs peers",
            description="Beyond the thesis: silent (0.7), inconsistent (C 0.9/0.8), "
            "late instructors.",
        ),
        Experiment(
            name="game-dos-training",
            domain="game",
            # Q0 = -20 (ours, near the true values of about -20): with the optimistic
            # Q0 = 0 the 31,250-state table is still exploring after 60,000
            # episodes (71 steps per episode at the end, against 36 with Q0 = -20).
            learners=(LearnerSpec("SMDP-Q", alpha=0.1, epsilon=0.07, q_init=-20.0),),
            n_episodes=60000,
            n_runs=50,
            env_kwargs=option_mdp_kwargs(size=5),
            metric="steps",
            smooth=1000,
            title="Game: DOS training in the option MDP (thesis Fig 3.5 baseline)",
            description="Fig 3.5: the option-MDP training of DOS, 60,000 episodes, 50 runs.",
        ),
        Experiment(
            name="sorter-exp1-smdpq",
            domain="sorter",
            learners=(SMDPQ,),
            n_episodes=1000,
            n_runs=50,
            starts="sorter_color_blocks",
            block=200,
            metric="steps",
            smooth=10,
            title="Sorter experiment 1: a colour replaced every 200 episodes (Fig 4.3)",
            description="Fig 4.3 baseline: SMDP-Q, one start per 200 episodes, then a new colour.",
        ),
        Experiment(
            name="sorter-exp2-smdpq",
            domain="sorter",
            learners=(SMDPQ,),
            n_episodes=1000,
            n_runs=50,
            env_kwargs={"random_start": True},
            metric="steps",
            smooth=25,
            title="Sorter experiment 2: random starts (Fig 4.4)",
            description="Fig 4.4 setting: SMDP-Q with random starts, 1000 episodes, 50 runs.",
        ),
    )
}


# Thesis 3.6: DOS and IF on the Game (Fig 3.5). The Q-learners' settings are the
# game-dos-training ones (alpha 0.1, epsilon 0.07, Q0 = -20, ours); nu = 0.01 (ours,
# see docs/DOMAINS.md); IF-greedy evaluations every 100 episodes. IF's Q0 is by
# default the lifted option-MDP policy's return in the run's world (issue 24 item 3,
# docs/DOMAINS.md); "IF (Q0 -20)" keeps the fixed setting as a row. The CHASE
# experiments measure weight updates and keep the fixed Q0 of their figures.
_DOS = LearnerSpec(
    "DOS", q_init=-20.0, controller="game-dos", controller_kwargs={"train_episodes": 60000}
)
_IF = LearnerSpec(
    "IF",
    q_init=-20.0,
    controller="game-if",
    controller_kwargs={"eval_every": 100, "initial_values": "lifted"},
    instructor="game-roles",
    instructor_kwargs={"fraction": 0.5},
)
_IF_FIXED = LearnerSpec(
    "IF (Q0 -20)",
    q_init=-20.0,
    controller="game-if",
    controller_kwargs={"eval_every": 100, "initial_values": "fixed"},
    instructor="game-roles",
    instructor_kwargs={"fraction": 0.5},
)


def _chase_if(label: str, fraction: float, **kw: object) -> LearnerSpec:
    return LearnerSpec(
        label,
        q_init=-20.0,
        controller="game-if",
        controller_kwargs={"eval_every": 100, "initial_values": "fixed", **kw},
        instructor="game-roles",
        instructor_kwargs={"fraction": fraction},
    )


for _e in (
    Experiment(
        name="game-dos",
        domain="game",
        learners=(_DOS,),
        n_episodes=120000,
        n_runs=50,
        metric="steps",
        smooth=1000,
        title="Game: DOS, 60,000 episodes in the option MDP, then the game world (Fig 3.5a)",
        description="Fig 3.5a: DOS trained 60,000 episodes, lifted by eq. 3.2, 120,000 in the game",
    ),
    Experiment(
        name="game-if",
        domain="game",
        learners=(_DOS, _IF, _IF_FIXED),
        n_episodes=120000,
        n_runs=50,
        metric="steps",
        smooth=1000,
        title="Game: DOS, IF and IF-greedy (thesis Fig 3.5a)",
        description="Fig 3.5a: DOS vs IF (instructions in 60,000 of 120,000) and IF-greedy;"
        " IF's Q0 lifted from the option MDP, and -20.",
    ),
    Experiment(
        name="game-if-chase",
        domain="game",
        learners=(_chase_if("IF", 0.5), _chase_if("chase", 0.5, chase_classifier=True)),
        n_episodes=120000,
        n_runs=50,
        env_kwargs={"delayer_chase_max": 0.7},
        metric="steps",
        smooth=1000,
        title="Game, delayers only among CHASE <= 0.7: IF with and without the CHASE classifier",
        description="Fig 3.5b: weight updates to find the delayer, IF vs the CHASE classifier.",
    ),
    Experiment(
        name="game-if-scarce",
        domain="game",
        learners=(
            _chase_if("chase", 0.05, chase_classifier=True),
            _chase_if("chase+confidence", 0.05, chase_classifier=True, confidence_z=2.0),
        ),
        n_episodes=120000,
        n_runs=50,
        env_kwargs={"delayer_chase_max": 0.7},
        metric="steps",
        smooth=1000,
        title="Game, 5% instructed: the CHASE classifier with and without a confidence",
        description="Beyond 3.6.5: scarce instructions (5%), classifier trusted vs confidence.",
    ),
):
    EXPERIMENTS[_e.name] = _e


def get_experiment(name: str) -> Experiment:
    """Return a shipped experiment by name."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        import difflib

        close = difflib.get_close_matches(name, EXPERIMENTS, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise MLNValueError(
            f"Unknown experiment {name!r}.{hint} The experiments are: {', '.join(EXPERIMENTS)}."
        ) from None
