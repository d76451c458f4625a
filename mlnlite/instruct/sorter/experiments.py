"""The Sorter experiments of thesis chapter 4 with MLN instruction models (Figs 4.3-4.5).

An :class:`IFExperiment` is plain data (JSON next to its results). Run ``i``
seeds the env from ``(seed, i)`` for every learner, so all learners meet the
same worlds and the same instructions, and one task computes every learner of a
run: learners that got the same instructions share one fitted and compiled set
of MLNs (:func:`~mlnlite.instruct.sorter.learner.cached_fit`). Runs go to the
local process pool by default or to Ray (:mod:`mlnlite.instruct.experiments.backends`),
each saved as it finishes; the same command resumes.

The output directory has the layout of every experiment
(:mod:`mlnlite.instruct.experiments.store`: ``config.json``, ``runs/``,
``curves.npz``, ``curves.csv``, ``plot.png``). The Sorter adds per learner
``<label>/sources/mean`` to ``curves.npz`` (per episode, the fraction of
decisions each source chose: instruction, pi-MLN, Phi-MLN, Q-learner,
exploration), ``clauses.tsv`` (the learned clauses of the first learner with
template MLN models: mean and std of each weight over runs, beside thesis table
4.2), ``clauses-L<j>.tsv`` for learners with learned structure, and
``sources.png`` (Fig 4.5).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from mlnlite.errors import MLNValueError
from mlnlite.instruct.experiments.store import (
    check_backend,
    episode_stats,
    execute,
    load_config,
    load_curves,
    load_runs,
    prepare,
    run_path,
    save_npz,
    write_curves,
)

SETTINGS = ("exp1", "exp2")
# The per-episode metrics every Sorter run saves; the plotted one is "steps".
METRICS = ("steps", "return", "disc_return", "wrong")
SOURCES = ("instruction", "pi-MLN", "Phi-MLN", "Q-learner", "exploration")
# Thesis table 4.2 (the Goto(basket) model), clause -> weight, in our clause spelling.
THESIS_TABLE_4_2 = (
    ("!isBasket(a1) v !isObject(a1)", 17.015, "!isBasket(a) v !isObject(a)"),
    ("botat(a1)", 16.4008, None),
    (
        "!Carrying(a1) v !colorequal(a1,a2) v !Goto(a2)",
        -15.5892,
        "!Carrying(a1) v !colorequal(a1, a2) v !Goto(a2)",
    ),
    ("isObject(a1)", 7.9959, None),
    ("isBasket(a1)", 8.28407, None),
    ("Goto(a1)", -8.25381, "Goto(a)"),
    ("colorequal(a1,a2)", -9.01076, None),
    ("!inBasket(a1) v !botat(a1)", 10.1116, None),
)


@dataclass(frozen=True)
class IFLearnerSpec:
    """One learner: the keyword arguments of :class:`SorterIFLearner` plus its instructor."""

    label: str
    models: tuple[str, ...] = ("pi", "phi")
    confidence: str = "egreedy"
    n_train: int = 6
    instructor: str = "optimal"
    noise: float = 0.0
    ask_threshold: float | None = None
    ask_budget: int = 0
    structure: str = "learned"
    # Beyond the thesis (sorter-human): a peer on the core loop instead of IF
    # ("policy-shaping", "tamer-rl"; mlnlite.instruct.sorter.peers) and its keyword
    # arguments, and a human-like wrapper of the scheduled instructor (the keyword
    # arguments of human_instructors.human_like), as (name, value) pairs.
    peer: str = ""
    peer_kwargs: tuple[tuple[str, Any], ...] = ()
    human: tuple[tuple[str, Any], ...] = ()
    # Beyond the thesis (sorter-human): the MLNs' training examples ("all": the
    # thesis; "agreement": the plurality at each relational key) and a known lag of
    # the instructor (decisions), see mlnlite.instruct.sorter.controller.Algorithm2.
    examples: str = "all"
    instruction_lag: int = 0
    # The pi-model's confidence: "eq4.1" (the thesis) or "distinct" (tied options one
    # recommendation; mlnlite.instruct.sorter.confidence.margin_distinct).
    model_margin: str = "eq4.1"
    # Whether a model's failed choices hand their relational key to the rewards
    # ("none": the thesis; "failures": session 9, see Algorithm2's model_check; the
    # default since session 10. Saved runs without the key had "none": from_dict).
    model_check: str = "failures"
    # Where the Q-learner explores after training ("always": the thesis;
    # "unendorsed": session 10, see Algorithm2's exploration).
    exploration: str = "always"
    # Who decides at the teacher's silences in training ("q": the thesis; "models":
    # session 10, see Algorithm2's silent_training).
    silent_training: str = "q"
    # How the pi-model chooses among its tied top options ("random": the thesis;
    # "attention": session 11, see Algorithm2's pi_ties).
    pi_ties: str = "random"


@dataclass(frozen=True)
class IFExperiment:
    """A Sorter instruction-framework experiment.

    Parameters
    ----------
    name : str
        ``mlnlite experiment run NAME``.
    setting : {"exp1", "exp2"}
        Thesis experiment 1 (one start per ``block`` episodes, then one colour
        replaced by a new one) or 2 (random starts).
    learners : tuple of IFLearnerSpec
        The learners compared.
    n_episodes, n_runs, seed : int
        Episodes per run (the instructed ones included), runs, root seed.
    block : int
        Block length of experiment 1 (thesis: 200).
    env_kwargs : dict
        Sorter parameters.
    smooth : int
        Moving-average window of the plots.
    """

    name: str
    setting: str
    learners: tuple[IFLearnerSpec, ...]
    n_episodes: int = 1000
    n_runs: int = 50
    seed: int = 0
    block: int = 200
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    smooth: int = 10
    title: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        from mlnlite.errors import check_param

        o = f"Experiment {self.name!r}"
        check_param("setting", o, self.setting, self.setting in SETTINGS, f"one of {SETTINGS}")
        for k in ("n_episodes", "n_runs", "block", "smooth"):
            v = getattr(self, k)
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 1
            check_param(k, o, v, ok, "an int in the range [1, inf)")
        labels = [s.label for s in self.learners]
        ok = bool(labels) and len(set(labels)) == len(labels)
        check_param("learners", o, labels, ok, "learners with distinct labels")

    @property
    def domain(self) -> str:
        """The domain: always the Sorter (as :attr:`Experiment.domain`)."""
        return "sorter"

    def with_models(self, structure: str) -> IFExperiment:
        """Return a copy whose learners take their MLN clauses from ``structure``.

        ``"templates"``: the hand-written clause templates (weights learned), the
        comparison of ``mlnlite experiment run NAME --models templates``;
        ``"learned"``: structure learning on the instructions (the default).
        """
        from mlnlite.errors import check_param
        from mlnlite.instruct.sorter.mln_models import STRUCTURES

        ok = structure in STRUCTURES
        check_param("models", f"Experiment {self.name!r}", structure, ok, f"one of {STRUCTURES}")
        return replace(self, learners=tuple(replace(s, structure=structure) for s in self.learners))

    def with_overrides(self, n_runs: int | None = None, n_episodes: int | None = None):
        """Return a copy with another number of runs and/or episodes."""
        return replace(
            self,
            n_runs=self.n_runs if n_runs is None else n_runs,
            n_episodes=self.n_episodes if n_episodes is None else n_episodes,
        )

    def to_dict(self) -> dict[str, Any]:
        """Return the experiment as JSON-ready data."""
        d = asdict(self)
        d["learners"] = [asdict(s) for s in self.learners]
        for s in d["learners"]:
            # Templates are written only as they were before the option existed (no
            # key), so template experiments keep their fingerprints and saved runs
            # resume; learned structure, the default since session 6, is written.
            if s["structure"] == "templates":
                del s["structure"]
            for k in ("peer", "peer_kwargs", "human"):  # written only when set (fingerprints)
                if not s[k]:
                    del s[k]
            if s["examples"] == "all":  # written only when not the thesis's (fingerprints)
                del s["examples"]
            if not s["instruction_lag"]:
                del s["instruction_lag"]
            if s["model_margin"] == "eq4.1":
                del s["model_margin"]
            if s["model_check"] == "none":
                del s["model_check"]
            if s["exploration"] == "always":
                del s["exploration"]
            if s["silent_training"] == "q":
                del s["silent_training"]
            if s["pi_ties"] == "random":
                del s["pi_ties"]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IFExperiment:
        """Rebuild an experiment from :meth:`to_dict` data."""
        d = dict(d)
        learners = []
        for s in d.pop("learners"):
            s = dict(s)
            s["models"] = tuple(s["models"])
            s.setdefault("structure", "templates")  # see to_dict
            s.setdefault("model_check", "none")  # written unless "none" (see to_dict)
            for k in ("peer_kwargs", "human"):
                s[k] = tuple(tuple(kv) for kv in s.get(k, ()))
            learners.append(IFLearnerSpec(**s))
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("env_kwargs").items()}
        return cls(learners=tuple(learners), env_kwargs=kw, **d)

    def fingerprint(self) -> str:
        """Return a hash of what determines the results (not ``n_runs`` or the looks)."""
        import hashlib

        d = self.to_dict()
        for k in ("n_runs", "title", "description", "smooth"):
            d.pop(k)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    def make_env(self) -> Any:
        """Return the experiment's Sorter env."""
        from domains.sorter import SorterEnv

        kw = dict(self.env_kwargs)
        if self.setting == "exp2":
            kw.setdefault("random_start", True)
        return SorterEnv(**kw)

    def starts(self) -> np.ndarray | None:
        """Return experiment 1's per-episode starts (None for random starts)."""
        if self.setting != "exp1":
            return None
        from domains.sorter import color_change_schedule

        env = self.make_env()
        return color_change_schedule(
            self.n_episodes, self.block, env.start_colors, env.start_robot, env.n_colors
        )

    def seeds(self, run: int) -> tuple[int, int]:
        """Return ``(env seed, learner seed)`` of run ``run`` (the same for every learner)."""
        env_seed = int(np.random.SeedSequence([self.seed, run]).generate_state(1)[0])
        seed = int(np.random.SeedSequence([self.seed, run, 1]).generate_state(1)[0])
        return env_seed, seed


def _opt(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    return env_kwargs


THESIS = "egreedy"
_IF = IFLearnerSpec("IF (Pi+Phi+Q)")
# No models, nothing to check (the key unwritten keeps the row's fingerprint).
_SMDPQ = IFLearnerSpec("SMDP-Q", models=(), model_check="none")
# The comparison row: the hand-written clause templates, weights learned. Rows
# measured before session 10 made model_check="failures" the default keep "none"
# (their recorded figures; bench/RESULTS.md, session 10).
_IF_TEMPLATES = IFLearnerSpec("IF, templates", structure="templates", model_check="none")
# The thesis's Algorithm 2 (the default before session 10) as a row.
_IF_UNCHECKED = IFLearnerSpec("IF, no model check", model_check="none")



def _human_trio(
    tag: str, wrap: dict[str, Any], consistency: float, session10: bool = False
) -> tuple[IFLearnerSpec, ...]:
    """Return IF, Policy Shaping and TAMER+RL with one human-like instructor (sorter-human).

    The instructor kinds and the consistency Policy Shaping is told are the
    Transporter's (``definitions.HUMAN_KINDS``): the true C where there is one.
    As there, with the late instructor every learner knows its teacher speaks one
    decision late (``instruction_lag=1``). IF learns its MLNs from the instructions
    chosen by agreement (``examples="agreement"``) and reads options its pi-model
    cannot tell apart as one recommendation (``model_margin="distinct"``); "IF
    (thesis)" is Algorithm 2 as the thesis has it (every instruction, where it
    arrives, eq. 4.1, no model check). With a consistent teacher both learn the
    same MLNs (the agreement rule keeps every instruction), fitted once per run.

    ``session10`` (sorter-human): "IF <tag>" also explores only where no model
    endorses the Q-learner's choice and lets models fitted so far decide the
    teacher's silences in training (``exploration="unendorsed"``,
    ``silent_training="models"``), and (session 11) chooses among the
    pi-model's tied options by the Phi-model's attention (``pi_ties="attention"``),
    with the model check (the default); "IF
    checked <tag>" is session 9's row (session 8's options and the check).
    Without it (sorter-human-exp2, as measured in session 8): "IF <tag>" is
    session 8's row, without the check.
    """
    kind = wrap.get("kind")
    human = tuple(wrap.items()) if kind != "none" else ()
    if kind == "inconsistent":
        human += (("n_options", 8),)  # the Sorter's eight options (ScheduledPointing has none)
    lag = 1 if kind == "late" else 0
    peer_lag = (("instruction_lag", 1),) if lag else ()
    opts: dict[str, Any] = dict(human=human, examples="agreement", instruction_lag=lag,
                                model_margin="distinct")  # fmt: skip
    if session10:
        ifs: tuple[IFLearnerSpec, ...] = (
            IFLearnerSpec(f"IF {tag}", exploration="unendorsed", silent_training="models",
                          pi_ties="attention", **opts),  # fmt: skip
            IFLearnerSpec(f"IF checked {tag}", **opts),
        )
    else:
        ifs = (IFLearnerSpec(f"IF {tag}", model_check="none", **opts),)
    peers = (
        IFLearnerSpec(f"PolicyShaping {tag}", models=(), peer="policy-shaping",
                      peer_kwargs=(("consistency", consistency), *peer_lag), human=human,
                      model_check="none"),  # fmt: skip
        IFLearnerSpec(f"TAMER+RL {tag}", models=(), peer="tamer-rl", peer_kwargs=peer_lag,
                      human=human, model_check="none"),  # fmt: skip
    )
    thesis = IFLearnerSpec(f"IF (thesis) {tag}", human=human, model_check="none")
    return (ifs[0], *peers, thesis, *ifs[1:])


def _human_learners(session10: bool = False) -> tuple[IFLearnerSpec, ...]:
    from mlnlite.instruct.experiments.definitions import HUMAN_KINDS

    return (_SMDPQ, *(s for kind in HUMAN_KINDS for s in _human_trio(*kind, session10)))


EXPERIMENTS: dict[str, IFExperiment] = {
    e.name: e
    for e in (
        IFExperiment(
            name="sorter-main",
            setting="exp1",
            learners=(_IF, _SMDPQ),
            title="Sorter, thesis experiment 1: MLN instruction models (IF) against SMDP-Q",
            description="The main job: Fig 4.3, IF with MLN instruction models vs SMDP-Q.",
        ),
        IFExperiment(
            name="sorter-if-exp1",
            setting="exp1",
            learners=(
                _IF,
                _SMDPQ,
                IFLearnerSpec("IF, calibrated", confidence="calibrated", model_check="none"),
                _IF_TEMPLATES,
                # Session 10: model_check="failures" is the default; this row is without.
                _IF_UNCHECKED,
            ),
            title="Sorter experiment 1: a colour replaced every 200 episodes (thesis Fig 4.3)",
            description="Fig 4.3: IF (MLN models) vs SMDP-Q, new colour every 200 episodes.",
        ),
        IFExperiment(
            name="sorter-if-exp2",
            setting="exp2",
            learners=(
                # Measured before session 10's default (25 runs with the check: Pi+Q
                # 14.47, Phi+Q 11.87 in the last block; bench/RESULTS.md, session 10).
                IFLearnerSpec("Pi+Q", models=("pi",), model_check="none"),
                IFLearnerSpec("Phi+Q", models=("phi",), model_check="none"),
                IFLearnerSpec("Pi+Phi+Q"),
                _SMDPQ,
                IFLearnerSpec("Pi+Phi+Q, softmax", confidence="softmax", model_check="none"),
                IFLearnerSpec("Pi+Phi+Q, calibrated", confidence="calibrated",
                              model_check="none"),  # fmt: skip
                IFLearnerSpec("Pi+Phi+Q, templates", structure="templates", model_check="none"),
                IFLearnerSpec("Pi+Phi+Q, no model check", model_check="none"),
            ),
            smooth=25,
            title="Sorter experiment 2: random starts (thesis Figs 4.4, 4.5)",
            description="Figs 4.4/4.5: Pi+Q, Phi+Q, Pi+Phi+Q, SMDP-Q with random starts.",
        ),
        IFExperiment(
            name="sorter-if-learnstruct",
            setting="exp1",
            learners=(_IF_TEMPLATES, IFLearnerSpec("IF, learned structure"), _SMDPQ,
                      IFLearnerSpec("IF, learned structure, no model check",
                                    model_check="none")),  # fmt: skip
            title="Sorter experiment 1: MLN structure learned from the instructions (thesis 4.2.2)",
            description="Fig 4.3: clauses found by learnstruct (the default) beside templates.",
        ),
        IFExperiment(
            name="sorter-if-robust",
            setting="exp1",
            learners=(
                # Session 10: the model check (session 9's "IF checked") is the default;
                # the rows "IF unchecked" are the thesis's Algorithm 2.
                IFLearnerSpec("IF, noisy p=0.2", noise=0.2),
                IFLearnerSpec("IF calibrated, noisy p=0.2", confidence="calibrated", noise=0.2,
                              model_check="none"),  # fmt: skip
                IFLearnerSpec("IF, oblivious", instructor="oblivious"),
                IFLearnerSpec("IF calibrated, oblivious", confidence="calibrated",
                              instructor="oblivious", model_check="none"),  # fmt: skip
                IFLearnerSpec("IF unchecked, noisy p=0.2", noise=0.2, model_check="none"),
                IFLearnerSpec("IF unchecked, oblivious", instructor="oblivious",
                              model_check="none"),  # fmt: skip
            ),
            title="Sorter experiment 1: a noisy and an oblivious instructor",
            description="Beyond the thesis: noisy (p=0.2) and colour-blind instructors.",
        ),
        IFExperiment(
            name="sorter-if-ask",
            setting="exp1",
            learners=(
                # Measured before session 10's default: model_check="none" (as recorded).
                IFLearnerSpec("IF, 6 instructed episodes", model_check="none"),
                IFLearnerSpec("IF, 1 episode + asks", n_train=1, ask_threshold=0.5, ask_budget=60,
                              model_check="none"),  # fmt: skip
                IFLearnerSpec(
                    "IF calibrated, 1 episode + asks",
                    n_train=1,
                    confidence="calibrated",
                    ask_threshold=0.5,
                    ask_budget=60,
                    model_check="none",
                ),
            ),
            title="Sorter experiment 1: asking for an instruction when every model is unsure",
            description="Beyond the thesis: instructions asked for instead of 6 given episodes.",
        ),
        IFExperiment(
            name="sorter-human",
            setting="exp1",
            learners=_human_learners(session10=True),
            # 10 runs (not 50): every silent or inconsistent run's instructions differ,
            # so IF learns its MLNs' structure once per run and instructor.
            n_runs=10,
            title="Sorter experiment 1, instructors that behave like people: IF vs peers",
            description="Beyond the thesis: silent, inconsistent (C 0.9/0.8), late "
            "instructors; IF vs Policy Shaping, TAMER+RL.",
        ),
        IFExperiment(
            name="sorter-human-exp2",
            setting="exp2",
            learners=_human_learners(),
            # As sorter-human; random starts make every run's instructions differ.
            n_runs=10,
            smooth=25,
            title="Sorter experiment 2 (random starts), instructors that behave like people",
            description="Beyond the thesis: sorter-human with random starts (4,836 states).",
        ),
    )
}


def get_experiment(name: str) -> IFExperiment:
    """Return a shipped Sorter experiment by name (unknown: the registry's suggestion)."""
    if name in EXPERIMENTS:
        return EXPERIMENTS[name]
    from mlnlite.instruct.experiments.catalog import get_experiment as any_experiment

    exp = any_experiment(name)  # raises for an unknown name, suggesting one of all
    raise MLNValueError(f"{name!r} is not a Sorter experiment with MLN models ({exp.domain}).")


# --------------------------------------------------------------------- running
def run_one(exp_data: dict[str, Any], _learner: int, run: int) -> dict[str, Any]:
    """Run every learner of one run; a pure function of its arguments (any backend)."""
    from mlnlite.instruct.sorter.instructors import INSTRUCTORS
    from mlnlite.instruct.sorter.learner import SorterIFLearner

    exp = IFExperiment.from_dict(exp_data)
    env_seed, seed = exp.seeds(run)
    starts = exp.starts()
    out: dict[str, Any] = {}
    clauses_done = False
    for j, spec in enumerate(exp.learners):
        env = exp.make_env()
        wrap = _human_wrapper(spec, exp, run)
        if spec.peer:
            _run_peer(out, j, spec, exp, env, INSTRUCTORS[spec.instructor](env), wrap, run)
            continue
        learner = SorterIFLearner(
            models=spec.models,
            confidence=spec.confidence,
            n_train=spec.n_train,
            ask_threshold=spec.ask_threshold,
            ask_budget=spec.ask_budget,
            structure=spec.structure,
            examples=spec.examples,
            instruction_lag=spec.instruction_lag,
            model_margin=spec.model_margin,
            model_check=spec.model_check,
            exploration=spec.exploration,
            silent_training=spec.silent_training,
            pi_ties=spec.pi_ties,
            seed=seed,
        )
        instructor = INSTRUCTORS[spec.instructor](env)
        learner.fit(
            env,
            exp.n_episodes,
            instructor=instructor,
            noise=spec.noise,
            starts=starts,
            env_seed=env_seed,
            wrap_instructor=wrap,
        )
        h = learner.history_
        for m in METRICS:
            out[f"L{j}/{m}"] = h[m].astype(np.float32)
        out[f"L{j}/sources"] = h["sources"].astype(np.int32)
        out[f"L{j}/n_instructions"] = np.int64(len(learner.instructions_))
        out[f"L{j}/n_asked"] = np.int64(learner.n_asked_)
        out[f"L{j}/n_states"] = np.int64(learner._meta[0])
        if learner.mln_ is not None and spec.structure == "learned":
            # Each run may find other clauses: kept per learner, counted in aggregate().
            cl = learner.mln_.learned_clauses()
            out[f"L{j}/clauses/text"] = np.array([f"{c.model}\t{c.clause}" for c in cl])
            out[f"L{j}/clauses/weight"] = np.array([c.weight for c in cl])
            out[f"L{j}/clauses/hard"] = np.array([c.hard for c in cl])
        elif learner.mln_ is not None and not clauses_done:
            # The first learner with template models: its clauses go to clauses.tsv.
            cl = learner.mln_.learned_clauses()
            out[f"L{j}/clauses/text"] = np.array([f"{c.model}\t{c.clause}" for c in cl])
            out[f"L{j}/clauses/weight"] = np.array([c.weight for c in cl])
            out[f"L{j}/clauses/hard"] = np.array([c.hard for c in cl])
            clauses_done = True
    return out


def _human_wrapper(spec: IFLearnerSpec, exp: IFExperiment, run: int) -> Any:
    """Return the spec's human-like wrapper of the scheduled instructor (None: none).

    Its own generator is seeded from the run, the same for every learner of a run.
    """
    if not spec.human:
        return None
    from mlnlite.instruct.human_instructors import human_like

    kw = dict(spec.human)
    kind = kw.pop("kind")
    seed = np.random.SeedSequence([exp.seed, run, 2])
    return lambda scheduled: human_like(scheduled, kind, seed=seed, **kw)


def _run_peer(out: dict[str, Any], j: int, spec: IFLearnerSpec, exp: IFExperiment, env: Any,
              instructor: Any, wrap: Any, run: int) -> None:  # fmt: skip
    """Run a Sorter peer (Policy Shaping, TAMER+RL) into ``out`` as learner ``j``."""
    from mlnlite.instruct.control import SOURCES as CORE_SOURCES
    from mlnlite.instruct.sorter.peers import fit_peer, make_peer

    env_seed, seed = exp.seeds(run)
    core = fit_peer(env, exp.n_episodes, make_peer(spec.peer, **dict(spec.peer_kwargs)),
                    instructor=instructor, n_train=spec.n_train, wrap_instructor=wrap,
                    starts=exp.starts(), env_seed=env_seed, seed=seed)  # fmt: skip
    h = core.history_
    for m in METRICS:
        out[f"L{j}/{m}"] = h[m].astype(np.float32)
    # The Sorter's five source columns; the peer's feedback model goes in the second.
    col = {"instruction": 0, "model": 1, "q": 3, "explore": 4}
    src = np.zeros((len(h["steps"]), 5), dtype=np.int32)
    for name in CORE_SOURCES:
        src[:, col[name]] = h[f"src_{name}"]
    out[f"L{j}/sources"] = src
    out[f"L{j}/n_instructions"] = np.int64(len(core.instructions_))
    out[f"L{j}/n_asked"] = np.int64(0)
    out[f"L{j}/n_states"] = np.int64(core._meta[0])


def optimum(exp: IFExperiment) -> float:
    """Return the mean fewest options over the experiment's starts (exact search)."""
    from domains.solvers import SorterPolicy
    from mlnlite.instruct.sorter.learner import start_patterns

    env = exp.make_env()
    pol = SorterPolicy(env)
    starts = exp.starts()
    vals = []
    if starts is not None:
        for row in np.unique(starts, axis=0):
            s = np.array([row[0], 0, 0, 0, 0, *row[1:]])
            vals.append(pol.steps_to_go(s))
    else:
        for p in start_patterns(env, None):
            for r in range(3):
                vals.append(pol.steps_to_go(np.array([r, 0, 0, 0, 0, *p])))
    return float(np.mean(vals))


def reference(exp: IFExperiment) -> dict[str, Any]:
    """Return the experiment's reference line: the exact optimum (see :func:`optimum`)."""
    return {"value": optimum(exp), "label": "optimum (exact search)"}


def run_experiment(
    exp: IFExperiment,
    out: str | Path,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> Path:
    """Run every missing run of ``exp`` into ``out``, then aggregate; return ``out``."""
    check_backend(backend)
    out = Path(out)
    prepare(out, exp, reference)
    _split_legacy_runs(out, exp)
    n = len(exp.learners)
    tasks = [
        (0, i) for i in range(exp.n_runs) if not all(run_path(out, j, i).exists() for j in range(n))
    ]
    execute(
        exp,
        out,
        run_one,
        tasks,
        per_run=True,
        backend=backend,
        workers=workers,
        address=address,
        progress=progress,
    )
    aggregate(out)
    return out


def _split_legacy_runs(out: Path, exp: IFExperiment) -> None:
    """Split runs saved before the common layout (``runs/R<i>.npz``, every learner of run i).

    Each becomes ``runs/L<j>_R<i>.npz``, so a directory of an earlier version resumes
    instead of computing its runs again. Its ``clauses/*`` arrays were the first
    template learner's.
    """
    first = next(
        (j for j, s in enumerate(exp.learners) if s.models and s.structure != "learned"), None
    )
    for old in sorted((out / "runs").glob("R[0-9][0-9][0-9].npz")):
        i = int(old.stem[1:])
        with np.load(old) as z:
            data = {k: z[k] for k in z.files}
        for k in [k for k in data if k.startswith("clauses/")]:
            v = data.pop(k)
            if first is not None:
                data[f"L{first}/{k}"] = v
        for j in range(len(exp.learners)):
            pre = f"L{j}/"
            mine = {k[len(pre) :]: v for k, v in data.items() if k.startswith(pre)}
            save_npz(run_path(out, j, i), mine)
        old.unlink()


def _load(out: Path) -> tuple[IFExperiment, dict[str, Any]]:
    cfg = load_config(out)
    return IFExperiment.from_dict(cfg["experiment"]), cfg


def aggregate(out: str | Path) -> dict[str, np.ndarray]:
    """Combine the saved runs into ``curves.npz``, ``curves.csv`` and the clause tables."""
    out = Path(out)
    exp, _cfg = _load(out)
    curves: dict[str, np.ndarray] = {}
    cols: list[tuple[str, np.ndarray]] = []
    template_runs: list[dict[str, Any]] | None = None
    for j, spec in enumerate(exp.learners):
        lab = spec.label
        runs = load_runs(out, j, exp.n_runs)
        curves[f"{lab}/n_runs"] = np.array(len(runs))
        for m in METRICS:
            x = np.stack([r[m].astype(np.float64) for r in runs])
            episode_stats(curves, lab, m, x, exp.smooth)
            cols.append((f"{lab}:{m}:mean", x.mean(0)))
            if m == "steps":
                cols.append((f"{lab}:{m}:std", x.std(0)))
        src = np.stack([r["sources"].astype(np.float64) for r in runs])  # runs, ep, 5
        frac = src / np.maximum(src.sum(axis=2, keepdims=True), 1)
        curves[f"{lab}/sources/mean"] = frac.mean(0)
        curves[f"{lab}/sources/total"] = src.sum(axis=(0, 1))
        for k in ("n_instructions", "n_asked", "n_states"):
            curves[f"{lab}/{k}"] = np.array([int(r[k]) for r in runs])
        if spec.structure == "learned":
            _write_learned_clauses(out / f"clauses-L{j}.tsv", runs)
        elif template_runs is None and all("clauses/text" in r for r in runs):
            template_runs = runs
    write_curves(out, curves, exp.n_episodes, cols)
    texts = [r["clauses/text"] for r in template_runs or ()]
    if texts and all(len(t) == len(texts[0]) for t in texts):
        assert template_runs is not None
        w = np.stack([r["clauses/weight"] for r in template_runs])
        hard = template_runs[0]["clauses/hard"]
        lines = ["model\tclause\tmean_weight\tstd_weight\thard"]
        for k, t in enumerate(texts[0]):
            lines.append(f"{t}\t{w[:, k].mean():.4f}\t{w[:, k].std():.4f}\t{bool(hard[k])}")
        (out / "clauses.tsv").write_text("\n".join(lines) + "\n")
    return curves


def _write_learned_clauses(path: Path, runs: list[dict[str, Any]]) -> None:
    """Write one learned-structure learner's clauses: how many runs found each, its weights."""
    found: dict[tuple[str, str], list[float]] = {}
    hard: dict[tuple[str, str], bool] = {}
    n = 0
    for r in runs:
        if "clauses/text" not in r:
            continue
        n += 1
        for t, w, h in zip(r["clauses/text"], r["clauses/weight"], r["clauses/hard"],
                           strict=True):  # fmt: skip
            key = tuple(str(t).split("\t", 1))
            found.setdefault(key, []).append(float(w))  # type: ignore[arg-type]
            hard[key] = bool(h)  # type: ignore[index]
    lines = ["model\tclause\truns_found\tmean_weight\tstd_weight\thard"]
    for (model, clause), ws in found.items():
        lines.append(f"{model}\t{clause}\t{len(ws)}/{n}\t{np.mean(ws):.4f}\t{np.std(ws):.4f}"
                     f"\t{hard[model, clause]}")  # fmt: skip
    path.write_text("\n".join(lines) + "\n")


# --------------------------------------------------------------------- reports
def block_table(out: str | Path) -> str:
    """Return the printed table: steps per block of episodes, optimum, model choices."""
    out = Path(out)
    exp, cfg = _load(out)
    curves = load_curves(out)
    opt = cfg["reference"]["value"]
    block = exp.block if exp.setting == "exp1" else max(1, exp.n_episodes // 5)
    edges = list(range(0, exp.n_episodes, block)) + [exp.n_episodes]
    heads = [f"{a + 1}-{b}" for a, b in zip(edges[:-1], edges[1:], strict=True)]
    width = max(12, max(len(s.label) for s in exp.learners) + 2)
    lines = [
        f"{exp.name}: {exp.title}",
        f"{int(curves[exp.learners[0].label + '/n_runs'])} runs x {exp.n_episodes} episodes; "
        "steps (options) to sort "
        f"all three objects, mean over runs per block of {block} episodes",
        "".ljust(width) + "".join(f"{h:>11s}" for h in heads),
    ]
    for spec in exp.learners:
        m = curves[f"{spec.label}/steps/mean"]
        row = "".join(f"{m[a:b].mean():11.2f}" for a, b in zip(edges[:-1], edges[1:], strict=True))
        lines.append(spec.label.ljust(width) + row)
        if exp.setting == "exp1":
            first = "".join(
                f"{m[a : min(a + 10, b)].mean():11.2f}"
                for a, b in zip(edges[:-1], edges[1:], strict=True)
            )
            lines.append(("  first 10").ljust(width) + first)
        w = curves[f"{spec.label}/wrong/mean"]
        if w.sum() > 0:
            wrong = "".join(
                f"{w[a:b].mean():11.3f}" for a, b in zip(edges[:-1], edges[1:], strict=True)
            )
            lines.append(("  wrong drops").ljust(width) + wrong)
    lines.append("optimum".ljust(width) + "".join(f"{opt:11.2f}" for _ in heads))
    lines.append("(optimum: fewest options from each start, exact search over the state graph;")
    if exp.setting == "exp1":
        lines.append(" 'first 10': the mean of each block's first 10 episodes, just after a colour")
        lines.append(" was replaced (block 1: the first start): what a change costs a learner;")
    lines.append(" 'wrong drops': objects per episode dropped into a basket of another colour,")
    lines.append(" shown where there are any: a wrong drop also ends an object's trip)")
    lines.append("")
    lines.append("who chose the options after the instructed episodes (all runs):")
    names = ("instruction", "pi-MLN", "Phi-MLN", "Q-learner", "exploration")
    peer_names = ("instruction", "feedback model", "-", "Q-learner", "exploration")
    for spec in exp.learners:
        m = curves[f"{spec.label}/sources/mean"]
        tot = m[spec.n_train :].mean(0) if m.shape[0] > spec.n_train else m.mean(0)
        who = peer_names if spec.peer else names
        parts = [f"{n} {100 * v:5.1f}%" for n, v in zip(who, tot, strict=True) if v > 0]
        asked = curves[f"{spec.label}/n_instructions"].mean()
        lines.append(
            f"  {spec.label:{width}s} " + ", ".join(parts) + f"  [{asked:.0f} instructions per run]"
        )
    if any(spec.peer for spec in exp.learners):
        lines.extend(human_table(out))
    lines.extend(_against_the_thesis(exp))
    return "\n".join(lines)


def human_table(out: str | Path) -> list[str]:
    """Return IF against the peers per instructor: last block, AUC, instructions, budget.

    AUC is the mean steps per episode over the whole run (the area under the
    steps curve divided by the episodes: lower is better). The feedback budget
    is the instructions per run divided by the steps saved over SMDP-Q in the
    run (its AUC times the episodes minus the learner's): instructions per step saved.
    """
    out = Path(out)
    exp, _cfg = _load(out)
    curves = load_curves(out)
    n = exp.n_episodes
    last = slice(max(0, n - exp.block), n)
    base = curves["SMDP-Q/steps/mean"].mean() if "SMDP-Q/steps/mean" in curves else None
    lines = ["", "IF against the peers, per instructor (steps; AUC = mean steps per episode):",
             f"  {'learner':28s} {'last block':>10s} {'AUC':>8s} {'instructions':>12s}"
             f" {'instr. per step saved':>22s}"]  # fmt: skip
    for spec in exp.learners:
        m = curves[f"{spec.label}/steps/mean"]
        auc = float(m.mean())
        k = float(curves[f"{spec.label}/n_instructions"].mean())
        saved = (base - auc) * n if base is not None else float("nan")
        budget = f"{k / saved:22.4f}" if saved > 0 and k > 0 else f"{'-':>22s}"
        lines.append(f"  {spec.label:28s} {m[last].mean():10.3f} {auc:8.3f} {k:12.1f} {budget}")
    return lines + _human_verdicts(exp, curves)


def _human_verdicts(exp: IFExperiment, curves: dict[str, np.ndarray]) -> list[str]:
    """Return, per teacher and IF row, whether IF's AUC is at least as good as each peer's.

    The teachers are the tags of the Policy Shaping rows; every IF row of a
    teacher (a label starting with "IF" and ending with the tag) gets a verdict.
    """
    auc = {s.label: float(curves[f"{s.label}/steps/mean"].mean()) for s in exp.learners}
    pre = "PolicyShaping "
    tags = [s.label[len(pre) :] for s in exp.learners if s.peer and s.label.startswith(pre)]
    out = ["", "IF's AUC against the peers' (lower is better; the target: IF no worse than each):"]
    lost = False
    for tag in tags:
        peers_auc = {p: auc.get(f"{p} {tag}") for p in ("PolicyShaping", "TAMER+RL")}
        shown = ", ".join(f"{p} {v:.3f}" for p, v in peers_auc.items() if v is not None)
        rows = [s.label for s in exp.learners if not s.peer and s.label.startswith("IF")
                and s.label.endswith(f" {tag}")]  # fmt: skip
        for label in rows:
            worse = [p for p, v in peers_auc.items() if v is not None and auc[label] > v]
            if "(thesis)" not in label:
                lost |= "PolicyShaping" in worse
            verdict = "met" if not worse else "NOT met (worse than " + ", ".join(worse) + ")"
            name = label[: -len(tag) - 1]
            out.append(f"  {tag:7s} {name:12s} {auc[label]:.3f}; {shown}: {verdict}")
    if lost and exp.setting == "exp1":
        out += [
            "  (experiment 1: the six instructed episodes cover the optimal path's states under",
            "  the relational key, so Policy Shaping's per-state counts follow them almost",
            "  surely, whatever the colours; IF generalises from rules: where a learned pi-model",
            "  ties options the teacher told apart, its colour-keyed Q-learners correct it only",
            "  until a colour is replaced (session 11's rows 'IF <teacher>' break such ties by",
            "  the attention), and the rows without session 10's rules pay for the Q-learner's",
            "  exploration and the training's silences)",
        ]
    return out


def _against_the_thesis(exp: IFExperiment) -> list[str]:
    """Return where the figures of this experiment differ from the thesis's, and why."""
    labels = {s.label for s in exp.learners}
    out = ["", "against the thesis:"]
    if labels & {"IF (Pi+Phi+Q)", "Pi+Phi+Q", "IF, learned structure"}:
        out += [
            "- control does not shift to the Q-learner over time (thesis 4.3.1): eq. 4.1 gives",
            "  an epsilon-greedy Q-learner at most 1 - epsilon, less than a model sure of one",
            "  option, so it wins only where the models tie or are unsure.",
        ]
    if exp.setting == "exp2" and "Pi+Q" in labels:
        out += [
            "- Pi+Q ends above Pi+Phi+Q (thesis Fig 4.4: about as good): a pi-model tie has",
            "  eq. 4.1 confidence 0 and goes to the Q-learner (ties='q'), which cannot learn",
            "  with random starts; in Pi+Phi+Q the Phi-model settles those ties.",
        ]
    if exp.setting == "exp2" and "Phi+Q" in labels:
        out += [
            "- Phi+Q is not stuck near 40 steps: our reduced space keeps the robot's location",
            "  and load besides the pointed entity's features.",
        ]
    return out if len(out) > 2 else []


def clause_table(out: str | Path) -> str:
    """Return the Goto(basket) model beside thesis table 4.2 (learned models first).

    With learned structure (the default) every row of table 4.2 is accounted
    for: the background clause is hard in every model, the clauses over
    evidence atoms only are not searched (they cancel in ``P(Goto | state)``),
    and the colour-match clause and ``Goto(a1)`` are looked up among the
    clauses found; the Drop model's colour check is shown after it.
    """
    out = Path(out)
    exp, _cfg = _load(out)
    lines: list[str] = []
    learned = [
        (j, spec) for j, spec in enumerate(exp.learners)
        if spec.structure == "learned" and spec.models and (out / f"clauses-L{j}.tsv").exists()
    ]  # fmt: skip
    if learned:
        j, spec = learned[0]
        lines += _learned_table(out / f"clauses-L{j}.tsv", spec.label)
    path = out / "clauses.tsv"
    if path.exists():
        if lines:
            lines.append("")
        lines += _template_table(path)
    return "\n".join(lines) if lines else "(no learned clauses: no learner with MLN models)"


def _learned_rows(path: Path) -> list[tuple[str, str, str, float, float, bool]]:
    rows = []
    for row in path.read_text().splitlines()[1:]:
        k, c, runs, m, sd, h = row.split("\t")
        rows.append((k, c, runs, float(m), float(sd), h == "True"))
    return rows


def _learned_table(path: Path, label: str) -> list[str]:
    rows = _learned_rows(path)
    goto = [r for r in rows if r[0] == "Goto(basket)"]

    def wt(r: tuple[str, str, str, float, float, bool]) -> str:
        return "hard" if r[5] else f"{r[3]:9.3f} +- {r[4]:6.3f} ({r[2]} runs)"

    def colour_match(c: str) -> bool:
        return "colorequal" in c and "Carrying" in c and "Goto" in c

    lines = [
        f"Goto(basket) model of {label!r}, clauses found by structure learning on the "
        "instructions, beside thesis table 4.2:",
        f"{'thesis weight':>14s}  {'thesis clause':48s} ours",
    ]
    evidence_only = "not searched: a clause over evidence atoms only cancels in P(Goto | state)"
    used: set[str] = set()
    for text, w, _ourname in THESIS_TABLE_4_2:
        if text.startswith("!isBasket"):
            mine = "hard background knowledge in every model (thesis 4.2.2)"
        elif text == "Goto(a1)":
            hits = [r for r in goto if r[1] == "Goto(a1)"]
            mine = f"Goto(a1) {wt(hits[0])}" if hits else "not found"
            used.update(r[1] for r in hits)
        elif "colorequal" in text and "Goto" in text:
            hits = [r for r in goto if colour_match(r[1])]
            mine = "; ".join(f"{r[1]} {wt(r)}" for r in hits) if hits else "NOT FOUND"
            used.update(r[1] for r in hits)
        else:
            mine = evidence_only
        lines.append(f"{w:14.4f}  {text:48s} {mine}")
    lines.append("our other Goto(basket) clauses:")
    for r in goto:
        if r[1] not in used and not r[1].startswith("!isBasket"):
            lines.append(f"{'':14s}  {r[1]:48s} {wt(r)}")
    lines.append("the Drop model (Drop(x): the carried object goes into x; asked at the robot):")
    for r in rows:
        if r[0] == "Drop" and not r[5]:
            lines.append(f"{'':14s}  {r[1]:48s} {wt(r)}")
    lines.append("(weights: mean +- std over the runs that found the clause)")
    return lines


def _template_table(path: Path) -> list[str]:
    rows = [ln.split("\t") for ln in path.read_text().splitlines()[1:]]
    ours = {c: (float(m), float(s), h == "True") for k, c, m, s, h in rows if k == "Goto(basket)"}
    lines = [
        "Goto(basket) model (hand-written templates, weights learned by mlnlite) beside "
        "thesis table 4.2:",
        f"{'thesis weight':>14s}  {'thesis clause':48s} {'ours (mean +- std over runs)':>28s}",
    ]
    for text, w, ourname in THESIS_TABLE_4_2:
        if ourname is not None and ourname in ours:
            m, s, h = ours[ourname]
            mine = "hard" if h else f"{m:9.3f} +- {s:6.3f}"
        else:
            mine = "(evidence only: no effect on the conditional model)"
        lines.append(f"{w:14.4f}  {text:48s} {mine}")
    lines.append("our other Goto(basket) clauses:")
    shown = {t[2] for t in THESIS_TABLE_4_2}
    for c, (m, s, h) in ours.items():
        if c not in shown:
            lines.append(f"{'':14s}  {c:48s} {('hard' if h else f'{m:9.3f} +- {s:6.3f}')}")
    lines.append("(+- is the standard deviation over runs)")
    return lines
