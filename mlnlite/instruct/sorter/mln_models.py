"""The Sorter's instruction models as Markov logic networks, learned and queried with mlnlite.

Thesis 4.2.2: a state is evidence (table 4.1's predicates plus ``colorequal``,
``isObject`` and ``isBasket``), an instruction is a query atom, and

* the pi-model is a set of MLNs, one per option type (``Pickup``, ``Drop``,
  ``Goto(basket)``, ``Goto(object)``); the marginals of their action atoms,
  normalised over the eight options, are its action policy;
* the Phi-model is an MLN over ``Attend(ent)`` (exactly one entity attended),
  which picks the entity whose features the learner should attend to.

Every model is learned by :class:`mlnlite.learning.learner.GenerativeLearner`
(pseudo-likelihood of the action atoms given the state; with one action atom
per clause it equals the conditional likelihood) and queried by
:func:`mlnlite.grounding.ground` and :func:`mlnlite.inference.marginals` with
``sampler="exact"``: only the engine's public front door is used.

Many states in one query
    Every predicate takes a first argument ``st``, the state's name. One
    database then holds many states, and since every clause mentions one state
    only, the ground network falls apart into one component per state: one
    grounding answers for all of them exactly as one grounding per state would
    (a test checks this), but one ``ground`` call costs about as much as a
    single-state query (10 ms), so a batch costs 0.5 ms per state instead of
    10 ms. The formulas are written without ``st`` and the argument is added
    when the model is built; printed clauses drop it again.

Compiled lookup
    The formulas never name a colour constant, so a model's answer depends on a
    state only through :func:`domains.sorter.relational_key` (colours up to
    renaming). :meth:`SorterMLN.compile` queries every reachable state of the
    given colour patterns in one batch and keeps the answers in a table that the
    compiled learners index by that key; a test checks table against the direct
    query.

Learned structure or formula templates
    By default (``structure="learned"``) each model's clauses are found from
    the instructions as the thesis did ("the techniques of Domingos et al.
    2006"): :class:`mlnlite.learning.structure.StructureLearner` (beam search
    from the unit clauses, one database per instructed state without the state
    argument, the background knowledge hard, ``Attend``'s ``!`` block kept),
    then weighted. The learned Drop model reads the gesture's entity,
    ``Drop(x)`` ("the carried object goes into x", see ``_labels``): with a
    zero-arity ``Drop`` no instructed state shows a wrong drop, so no colour
    check can be learned. With ``structure="templates"`` the clauses are
    hand-written templates (below; ours) whose weights are learned; they
    include the colour-match clause of thesis table 4.2 in its printed form.

One query for five models
    :meth:`SorterMLN.query` renames each model's query predicate apart and
    grounds the five models as one MLN over one database: every clause
    mentions one query predicate, so the network falls apart into the same
    components as five groundings would give, for one grounding's cost.
"""

from __future__ import annotations

import hashlib
import re
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from domains.sorter import ENTITIES, OPTIONS, relational_key, sorter_atoms
from mlnlite.errors import MLNValueError

# Declarations with the state argument first (see the module docstring).
_STATE_DECLARATIONS = """\
isCarrying(st)
Carrying(st, ent)
Color(st, ent, color)
inBasket(st, ent)
Botat(st, ent)
colorequal(st, ent, ent)
isObject(st, ent)
isBasket(st, ent)
"""
_ZERO_ARY = ("isCarrying", "Pickup", "Drop")
_STATE_PREDICATES = (
    "isCarrying",
    "Carrying",
    "Color",
    "inBasket",
    "Botat",
    "colorequal",
    "isObject",
    "isBasket",
)

# The state predicates whose false atoms the weight fits keep (see SorterMLN._fit_weights).
_NUMBERING = ("isCarrying", "Carrying")

# Background knowledge (thesis 4.2.2), hard in every model.
BACKGROUND = ("isBasket(a) => !isObject(a).",)

# Hand-written clause templates (ours); weights are learned. Each template has at
# most one action atom, so the action atoms of a state are independent given it.
_GOTO_TEMPLATES = (
    "Goto(a)",
    "isBasket(a) => Goto(a)",
    "isObject(a) => Goto(a)",
    "!Carrying(a1) v !colorequal(a1, a2) v !Goto(a2)",
    "isCarrying ^ isBasket(a) => Goto(a)",
    "!isCarrying ^ isObject(a) ^ !inBasket(a) => Goto(a)",
    "!isCarrying ^ Botat(b) ^ isObject(b) => !Goto(a)",
    "Botat(a) => !Goto(a)",
    "inBasket(a) => !Goto(a)",
    "Carrying(a) => !Goto(a)",
)
TEMPLATES: dict[str, tuple[str, ...]] = {
    "Pickup": (
        "isCarrying => !Pickup.",
        "Pickup",
        "Botat(a) ^ isObject(a) ^ !inBasket(a) => Pickup",
        "Botat(a) ^ isBasket(a) => Pickup",
    ),
    "Drop": (
        "Drop",
        "Carrying(a1) ^ Botat(a2) ^ colorequal(a1, a2) => Drop",
        "Carrying(a1) ^ Botat(a2) ^ isBasket(a2) => Drop",
        "Botat(a) ^ isObject(a) => Drop",
        "!isCarrying => Drop",
    ),
    "Goto(basket)": _GOTO_TEMPLATES,
    "Goto(object)": _GOTO_TEMPLATES,
    "Attend": (
        "Attend(a)",
        "isBasket(a) => Attend(a)",
        "!Carrying(a1) v !colorequal(a1, a2) v !Attend(a2)",
        "isCarrying ^ isBasket(a) => Attend(a)",
        "!isCarrying ^ isObject(a) ^ !inBasket(a) => Attend(a)",
        "Botat(a) => Attend(a)",
        "Botat(a) ^ isBasket(a) => Attend(a)",
        "inBasket(a) => !Attend(a)",
        "Carrying(a) => Attend(a)",
    ),
}
# The query predicate and its declaration per model; Attend has one entity per state.
_QUERY = {
    "Pickup": ("Pickup", "Pickup(st)"),
    "Drop": ("Drop", "Drop(st)"),
    "Goto(basket)": ("Goto", "Goto(st, ent)"),
    "Goto(object)": ("Goto", "Goto(st, ent)"),
    "Attend": ("Attend", "Attend(st, ent!)"),
}
# With learned structure the Drop model reads the gesture's entity (see ``_labels``):
# ``Drop(x)``, "the carried object goes into x", queried at the entity the robot is at.
_LEARNED_QUERY = {**_QUERY, "Drop": ("Drop", "Drop(st, ent)")}
PI_MODELS = ("Pickup", "Drop", "Goto(basket)", "Goto(object)")
# Query predicate of each model in the joint query MLN (SorterMLN._joint_text).
_JOINT_NAME = {
    "Pickup": "pickupModel",
    "Drop": "dropModel",
    "Goto(basket)": "gotoBasketModel",
    "Goto(object)": "gotoObjectModel",
    "Attend": "attendModel",
}
STRUCTURES = ("templates", "learned")
# The structure search's settings for every model (StructureLearner's defaults otherwise).
# ``unlinked_pairs``: a state is one database, so a condition on the state need not share
# a variable with the action atom: ``!Goto(a1) v !Botat(a2) v !isObject(a2)`` (at an
# object: go nowhere) is linked to the state through Botat's one true atom, and without
# it the Goto(object) model cannot say that the pick-up states want no Goto (session 7).
SEARCH_DEFAULTS = {"seed": 0, "unlinked_pairs": True}

_ATOM_RE = re.compile(r"\b([A-Za-z]\w*)\(")
_ZERO_RE = re.compile(r"\b(" + "|".join(_ZERO_ARY) + r")\b(?!\()")


def with_state_argument(formula: str) -> str:
    """Return a formula with the state variable ``s`` added as every atom's first argument."""
    text = _ATOM_RE.sub(r"\1(s, ", formula)
    return _ZERO_RE.sub(r"\1(s)", text)


def without_state_argument(clause: str) -> str:
    """Return a learned clause with the state argument removed (the thesis's form)."""
    text = re.sub(r"\((s|st)\)", "", clause)
    return re.sub(r"\((s|st), ", "(", text)


def _queries(structure: str) -> dict[str, tuple[str, str]]:
    return _LEARNED_QUERY if structure == "learned" else _QUERY


def model_text(
    kind: str, templates: Sequence[str] | None = None, structure: str = "templates"
) -> str:
    """Return the ``.mln`` text of one model (declarations, background, templates)."""
    if kind not in _QUERY:
        raise MLNValueError(f"Unknown Sorter MLN {kind!r}; the models are {', '.join(_QUERY)}.")
    body = list(BACKGROUND) + list(TEMPLATES[kind] if templates is None else templates)
    lines = [f"// Sorter {kind} model: predicates of thesis table 4.1 with a state argument"]
    lines.append(_STATE_DECLARATIONS + _queries(structure)[kind][1])
    lines.extend(with_state_argument(f) for f in body)
    return "\n".join(lines) + "\n"


# sorter_atoms per state: every fit reads its instructed states seven times (five
# structure searches, the weights, the queries), and each time cost a quarter of a
# millisecond of numpy scalar reads per state. A state's atoms depend on its array only.
# About 8 KB per state (tracemalloc, session 12); a run of experiment 2 adds ~5,000
# (the queried states) and each later run ~66, so the bound keeps it under ~160 MB.
_STATE_ATOMS: dict[tuple, tuple[tuple[str, tuple[str, ...], bool], ...]] = {}
_STATE_ATOMS_LIMIT = 20_000


def _per_state(cache: dict, limit: int, obs: np.ndarray, make: Callable) -> Any:
    """Return ``make(obs)`` remembered in ``cache`` by the state's array (cleared at ``limit``)."""
    arr = np.asarray(obs)
    key = (arr.dtype.str, arr.shape, arr.tobytes())
    out = cache.get(key)
    if out is None:
        if len(cache) >= limit:
            cache.clear()
        out = cache[key] = make(arr)
    return out


def state_atoms(obs: np.ndarray) -> tuple[tuple[str, tuple[str, ...], bool], ...]:
    """Return :func:`domains.sorter.sorter_atoms` of ``obs`` (remembered; not to be changed)."""
    return _per_state(_STATE_ATOMS, _STATE_ATOMS_LIMIT, obs, lambda a: tuple(sorter_atoms(a)))


def state_database_lines(obs: np.ndarray, name: str) -> list[tuple[str, tuple[str, ...], bool]]:
    """Return the evidence atoms of one state under the state constant ``name``."""
    return [(p, (name, *a), v) for p, a, v in state_atoms(obs)]


def _labels(
    kind: str, option: int, entity: int, carrying: bool = False, structure: str = "templates"
) -> list[tuple[str, tuple[str, ...], bool]]:
    """Return the query atoms of one instruction for one model (all of them, true or false).

    A ``Pickup`` instruction while carrying (a noisy instructor gives them)
    contradicts the hard background ``isCarrying => !Pickup``; the learner knows
    better, so it is recorded as ``!Pickup`` (the other models see their atoms false).

    With ``structure="learned"`` the Drop model reads the gesture's entity:
    ``Drop(x)`` is true when the robot carries an object and the instructor
    points at basket ``x`` -- to send the robot there (``Goto(x)``) or to drop
    where it stands at ``x`` (``Drop``): both gestures say "the carried object
    goes into x". Every other entity, and every state without a load, is a
    ``!Drop(x)`` example. This is where the examples of a colour check come
    from: the optimal instructor never takes the robot to a basket of another
    colour, so a zero-arity ``Drop`` sees no state where a drop would be wrong,
    and the shortest rule that fits its examples (carrying, away from where the
    object was: drop) needs no colour; the baskets not pointed at, while the
    robot carries, are such states.
    """
    if kind == "Pickup":
        return [("Pickup", (), option == 0 and not carrying)]
    if kind == "Drop" and structure == "learned":
        goal = carrying and entity >= 3 and option in (1, 5, 6, 7)
        return [("Drop", (e,), goal and i == entity) for i, e in enumerate(ENTITIES)]
    if kind == "Drop":
        return [("Drop", (), option == 1)]
    if kind == "Attend":
        return [("Attend", (e,), i == entity) for i, e in enumerate(ENTITIES)]
    lo = 5 if kind == "Goto(basket)" else 2
    return [
        ("Goto", (e,), option == 2 + i and lo <= option < lo + 3) for i, e in enumerate(ENTITIES)
    ]


def structure_model_text(kind: str) -> str:
    """Return one model's declarations and background without the state argument.

    This is the form structure learning searches in: one database per state, so
    no clause can mix two states. ``Attend`` keeps its ``!`` block (one entity
    attended per state).
    """
    if kind not in _QUERY:
        raise MLNValueError(f"Unknown Sorter MLN {kind!r}; the models are {', '.join(_QUERY)}.")
    decl = without_state_argument(_STATE_DECLARATIONS.replace("(st)", "()"))
    query = without_state_argument(_LEARNED_QUERY[kind][1].replace("(st)", "()"))
    background = [b for b in (*BACKGROUND, *TEMPLATES[kind]) if b.endswith(".")]
    return "\n".join([decl.rstrip(), query, *dict.fromkeys(background)]) + "\n"


# A state's evidence as Database tables ({predicate: {arguments: value}}), per state
# array: the five structure searches of a fit build one database per instructed state
# each, and setting its ~100 atoms one by one cost ~0.05 s per fit. Only instructed
# states come here (about 66 per run), so the bound is small.
_STATE_TABLES: dict[tuple, dict[str, dict[tuple[str, ...], float]]] = {}
_STATE_TABLES_LIMIT = 2_000


def _state_tables(obs: np.ndarray) -> dict[str, dict[tuple[str, ...], float]]:
    """Return the tables ``Database.set`` makes of :func:`state_atoms` (shared: copy them)."""

    def make(arr: np.ndarray) -> dict[str, dict[tuple[str, ...], float]]:
        from mlnlite.io import Database

        db = Database()
        for p, a, v in state_atoms(arr):
            db.set(p, a, 1.0 if v else 0.0)
        return db.atoms

    return _per_state(_STATE_TABLES, _STATE_TABLES_LIMIT, obs, make)


def structure_databases(
    kind: str,
    states: Sequence[np.ndarray],
    options: Sequence[int],
    entities: Sequence[int],
) -> list[list[tuple[str, tuple[str, ...], bool]]]:
    """Return one list of ground atoms per instructed state: its evidence and its labels."""
    out = []
    for s, o, e in zip(states, options, entities, strict=True):
        obs = np.asarray(s)
        atoms = list(state_atoms(obs))
        atoms.extend(_labels(kind, int(o), int(e), bool(obs[1] > 0), "learned"))
        out.append(atoms)
    return out


def learn_templates(
    kind: str,
    states: Sequence[np.ndarray],
    options: Sequence[int],
    entities: Sequence[int],
    **structure_options,
) -> list[str]:
    """Return the soft clauses structure learning finds for one model.

    :class:`~mlnlite.learning.structure.StructureLearner` searches from the unit
    clauses over one database per instructed state (``structure_model_text``,
    the background hard); the returned clauses, without the state argument,
    are weighted afterwards as templates are.
    """
    from mlnlite.io import Database, parse_mln
    from mlnlite.learning.learner import ConvergenceWarning
    from mlnlite.learning.structure import StructureLearner

    mln = parse_mln(structure_model_text(kind), filename=f"<Sorter {kind} structure>")
    dbs = []
    for k, (s, o, e) in enumerate(zip(states, options, entities, strict=True)):
        # structure_databases' atoms set in order: the state's tables copied, then labels.
        obs = np.asarray(s)
        db = Database(
            atoms={p: dict(t) for p, t in _state_tables(obs).items()},
            source=f"<instructed state {k}>",
        )
        for p, a, v in _labels(kind, int(o), int(e), bool(obs[1] > 0), "learned"):
            db.set(p, a, 1.0 if v else 0.0)
        dbs.append(db)
    opts = {**SEARCH_DEFAULTS, **structure_options}
    learner = StructureLearner(query_predicates=[_QUERY[kind][0]], multiple_databases=True, **opts)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        learner.fit(mln, dbs)
    return [c for c, h in zip(learner.clauses_, learner.hard_, strict=True) if not h]


EXAMPLES = ("all", "agreement")


def error_rate_from_agreement(n_pairs: int, n_differ: int, n_options: int) -> float:
    """Return a teacher's error rate ``p`` from how often it contradicts itself at one state.

    A teacher right with probability ``1 - p`` and else naming a uniformly drawn
    other option gives two labels at one state that differ with probability
    ``d = 2p - K/(K-1) p^2`` (``K`` options); this inverts the measured ``d``
    (the Transporter's agreement rule, :func:`mlnlite.instruct.arbitration.self_agreement_k`).
    No pair: 0.
    """
    if n_pairs <= 0:
        return 0.0
    d = n_differ / n_pairs
    a = n_options / (n_options - 1.0)
    return float((1.0 - np.sqrt(max(0.0, 1.0 - a * d))) / a)


def agreement_examples(
    states: Sequence[np.ndarray], options: Sequence[int], n_options: int = len(OPTIONS)
) -> tuple[list[int], float]:
    """Return the instructions kept as training examples, chosen by agreement, and ``p``.

    The instructor's rule is a function of the relational key (colours up to
    renaming), so all instructions at one key name one right option. Under the
    noise model of :func:`error_rate_from_agreement` the posterior that option
    ``a`` is the right one at a key with counts ``n`` is ``r**n_a / sum_b r**n_b``
    (uniform prior over the ``K`` options, ``r = (1 - p)(K - 1) / p``), whose
    mode is the plurality for every ``p < (K - 1) / K``: the rule needs no
    estimate of ``p``. An instruction is kept when it names its key's plurality
    option; a key whose plurality is tied teaches nothing and is dropped, a lone
    label is kept (its own mode), and the labels that disagree with the plurality
    are dropped. A consistent teacher loses nothing: every instruction is kept.
    When every key is tied, every instruction is kept (nothing to choose by).
    ``p``, estimated from the pairs of instructions at one key, is returned for
    the record.

    Returns
    -------
    keep : list of int
        Indices of the kept instructions, in their order.
    p : float
        The teacher's error rate estimated from its self-agreement.
    """
    by_key: dict[int, list[int]] = {}
    for i, s in enumerate(states):
        by_key.setdefault(int(relational_key(np.asarray(s, dtype=np.int64))), []).append(i)
    pairs = differ = 0
    keep: list[int] = []
    for rows in by_key.values():
        c = np.bincount([int(options[i]) for i in rows], minlength=n_options)
        m = len(rows)
        pairs += m * (m - 1) // 2
        differ += (m * (m - 1) - int((c * (c - 1)).sum())) // 2
        winners = np.flatnonzero(c == c.max())
        if len(winners) == 1:
            keep.extend(i for i in rows if int(options[i]) == int(winners[0]))
    p = error_rate_from_agreement(pairs, differ, n_options)
    if not keep:
        keep = list(range(len(states)))
    return sorted(keep), p


@dataclass(frozen=True)
class LearnedClause:
    """One learned first-order clause of a model (the state argument removed)."""

    model: str
    clause: str
    weight: float
    hard: bool


@dataclass
class _Model:
    kind: str
    text: str
    weights: np.ndarray | None = None
    learned_text: str | None = None
    clauses: list[LearnedClause] = field(default_factory=list)


class SorterMLN:
    """The pi- and Phi-instruction models of the Sorter, as MLNs (see the module docstring).

    Parameters
    ----------
    prior_stddev : float
        Standard deviation of the Gaussian prior on every weight (Alchemy's
        generative default, 100). Instructions from a deterministic instructor
        separate the data, so only the prior keeps the weights finite.
    templates : dict, optional
        Clause templates per model (``TEMPLATES`` by default).
    structure : {"templates", "learned"}, default "learned"
        Where each model's clauses come from: the templates, or structure
        learning on the instructions (see the module docstring).
    structure_options : dict, optional
        Keyword arguments for :class:`~mlnlite.learning.structure.StructureLearner`
        with ``structure="learned"`` (its defaults otherwise, with a seed of 0).

    Attributes
    ----------
    n_instructions_ : int
        Instructions the models were fitted on.
    fingerprint_ : str
        Hash of the learned weights (equal fingerprints answer identically).
    """

    def __init__(
        self,
        *,
        prior_stddev: float = 100.0,
        templates: dict[str, Sequence[str]] | None = None,
        structure: str = "learned",
        structure_options: dict | None = None,
    ) -> None:
        if structure not in STRUCTURES:
            raise MLNValueError(
                f"The 'structure' parameter of SorterMLN must be one of {STRUCTURES}. "
                f"Got {structure!r} instead."
            )
        self.prior_stddev = prior_stddev
        self.structure = structure
        self.structure_options = dict(structure_options or {})
        self.templates = dict(TEMPLATES if templates is None else templates)
        self._query = _queries(structure)
        self._models = {
            k: _Model(k, model_text(k, self.templates[k], structure)) for k in _QUERY
        }
        self._joint: str | None = None
        self._table_index: dict[int, int] = {}
        # The compiled answers: one block of rows per compile call, joined when read.
        self._pi_rows: list[np.ndarray] = []
        self._phi_rows: list[np.ndarray] = []
        self._joined: tuple[np.ndarray, np.ndarray] | None = None
        self._patterns: set[tuple[int, ...]] = set()

    # ---------------------------------------------------------------- fitting
    def fit(self, states: Sequence[np.ndarray], options: Sequence[int], entities: Sequence[int]):
        """Learn every model's weights from instructions; return ``self``.

        Parameters
        ----------
        states : sequence of observations
            The state each instruction was given in.
        options : sequence of int
            The pi reading of each instruction (an option index).
        entities : sequence of int
            The entity each instruction pointed at (its Phi reading).
        """
        if not len(states) == len(options) == len(entities) or len(states) == 0:
            raise MLNValueError(
                "SorterMLN.fit needs as many options and entities as states, at least one."
            )
        if self.structure == "learned":
            from mlnlite.learning.structure.world import IndexCache

            states_index = IndexCache()  # the five searches read the same states: index once
            for kind, m in self._models.items():
                # The model's own hard templates stay (Pickup's background); the rest is learned.
                hard = [t for t in self.templates[kind] if t.endswith(".")]
                found = learn_templates(
                    kind, states, options, entities,
                    **{"index_cache": states_index, **self.structure_options},
                )  # fmt: skip
                m.text = model_text(kind, hard + found, "learned")
        self._fit_weights(states, options, entities)
        self._joint = None
        self.n_instructions_ = len(states)
        digest = hashlib.sha256()
        for m in self._models.values():
            digest.update(np.round(m.weights, 10).tobytes())  # type: ignore[union-attr]
        self.fingerprint_ = digest.hexdigest()[:16]
        self._table_index.clear()
        self._pi_rows.clear()
        self._phi_rows.clear()
        self._joined = None
        self._patterns.clear()
        return self

    def _fit_weights(
        self, states: Sequence[np.ndarray], options: Sequence[int], entities: Sequence[int]
    ) -> None:
        """Learn every model's weights (its clauses are ``m.text``)."""
        from mlnlite.io import Database, parse_mln
        from mlnlite.learning.learner import ConvergenceWarning, GenerativeLearner

        # The states' evidence is every model's: built once, copied per model, which
        # then adds its labels (after the evidence, atoms in state order, as one
        # database per model built state by state had them). Training reads every
        # evidence predicate closed-world, so a false atom need not be listed -- but
        # the atoms listed first number the constants: isCarrying (every state, in
        # order) and Carrying (every object) stay whole, so the domains are the ones
        # the whole database gave (colours come only from Color's true atoms, and the
        # other predicates name no new constant); a table's place among the tables
        # numbers nothing.
        evidence = Database(source="<instructions>")
        for k, s in enumerate(states):
            for p, a, v in state_database_lines(np.asarray(s), f"S{k}"):
                if v or p in _NUMBERING:
                    evidence.set(p, a, 1.0 if v else 0.0)
        carrying = [bool(np.asarray(s)[1] > 0) for s in states]
        for kind, m in self._models.items():
            db = Database(source="<instructions>")
            db.atoms = {p: dict(table) for p, table in evidence.atoms.items()}
            for k, (o, e) in enumerate(zip(options, entities, strict=True)):
                name = f"S{k}"
                for p, a, v in _labels(kind, int(o), int(e), carrying[k], self.structure):
                    db.set(p, (name, *a), 1.0 if v else 0.0)
            mln = parse_mln(m.text, filename=f"<Sorter {kind} model>")
            learner = GenerativeLearner(
                query_predicates=[self._query[kind][0]],
                add_unit_clauses=False,
                equal_predicate_weight=False,
                prior_stddev=self.prior_stddev,
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                learner.fit(mln, [db])
            m.weights = np.asarray(learner.weights_, dtype=np.float64)
            m.learned_text = learner.to_mln()
            m.clauses = [
                LearnedClause(kind, without_state_argument(c), float(w), bool(h))
                for c, w, h in zip(learner.clauses_, learner.weights_, learner.hard_, strict=True)
            ]

    def _check_fitted(self) -> None:
        if not hasattr(self, "fingerprint_"):
            raise MLNValueError("This SorterMLN is not fitted yet; call fit(states, options, ...).")

    # ---------------------------------------------------------------- queries
    def query(self, states: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Ask mlnlite for the models' answers on states, in one batch per model.

        Returns
        -------
        pi : ndarray, shape (n, 8)
            The pi-model's action policy: the marginals of ``Pickup``, ``Drop``,
            ``Goto(O1..O3)`` (object model) and ``Goto(B1..B3)`` (basket model),
            normalised to sum to one (uniform where every marginal is 0).
        attend : ndarray, shape (n, 6)
            The Phi-model's ``P(Attend(x))`` for ``O1 .. B3``.
        """
        from mlnlite.grounding import ground
        from mlnlite.inference import marginals
        from mlnlite.io import parse_mln

        self._check_fitted()
        n = len(states)
        raw = {k: np.zeros((n, 6 if "ent" in q[1] else 1)) for k, q in self._query.items()}
        if n == 0:
            return np.zeros((0, 8)), np.zeros((0, 6))
        # One grounding and one inference for all five models: each model's query
        # predicate is renamed apart (_joint_text), every clause mentions one of
        # them, so the network splits into the same components as five groundings.
        joint = parse_mln(self._joint_text(), filename="<learned Sorter models>")
        names = {_JOINT_NAME[k]: k for k in self._models}
        db, domains, columns = _state_evidence(states, joint)
        net = ground(joint, db, query=list(names), closed_world=_STATE_PREDICATES,
                     domains=domains, evidence_cache=_evidence_cache())  # fmt: skip
        probs = marginals(net, sampler="exact").probabilities
        # Per constant its state and entity column: the answers go in by array indexing.
        # The network's constants are the domains' (grounding appends any it adds).
        if len(net.constant_names) == len(columns[0]):
            state_arr, col_arr = columns
        else:
            state_arr, col_arr = _constant_columns(net.constant_names)

        def put(preds: np.ndarray, args: np.ndarray, values: np.ndarray) -> None:
            for pred, pname in enumerate(net.predicate_names):
                if pname not in names:
                    continue
                sel = preds == pred
                if not sel.any():
                    continue
                out, a = raw[names[pname]], args[sel]
                out[state_arr[a[:, 0]], col_arr[a[:, 1]] if out.shape[1] == 6 else 0] = values[sel]

        put(net.atom_predicate, net.atom_args, probs)
        # Atoms that evidence fixed (unit propagation of the hard clauses) are
        # not atoms of the network; they are in fixed_query.
        fixed = net.fixed_query
        if fixed is not None:
            put(fixed.predicate, fixed.args, np.asarray(fixed.value, dtype=np.float64))
        pi = np.zeros((n, 8))
        pi[:, 0] = raw["Pickup"][:, 0]
        if raw["Drop"].shape[1] == 6:
            # Drop(x) at the entity the robot is at (see _labels).
            here = np.array([int(np.asarray(s)[0]) for s in states], dtype=np.int64)
            pi[:, 1] = raw["Drop"][np.arange(n), here]
        else:
            pi[:, 1] = raw["Drop"][:, 0]
        pi[:, 2:5] = raw["Goto(object)"][:, :3]
        pi[:, 5:8] = raw["Goto(basket)"][:, 3:]
        total = pi.sum(axis=1, keepdims=True)
        pi = np.where(total > 0, pi / np.where(total > 0, total, 1.0), 1.0 / 8)
        return pi, raw["Attend"]

    def _joint_text(self) -> str:
        """Return the five learned models as one ``.mln``, their query predicates renamed apart."""
        if self._joint is None:
            decls: dict[str, None] = {}
            body: dict[str, None] = {}
            for kind, m in self._models.items():
                pred = re.compile(r"\b" + self._query[kind][0] + r"\(")
                ren = _JOINT_NAME[kind] + "("
                lines = (m.learned_text or "").splitlines()
                for ln in lines:
                    t = ln.strip()
                    if not t or t.startswith("//"):
                        continue
                    t = pred.sub(ren, t)
                    is_decl = re.fullmatch(r"[A-Za-z]\w*\([^()]*\)", t) is not None
                    (decls if is_decl else body).setdefault(t, None)
            self._joint = "\n".join([*decls, *body]) + "\n"
        return self._joint

    def compile(self, patterns: Iterable[Sequence[int]]) -> None:
        """Answer every reachable state of the colour patterns in one batch and keep a table.

        ``patterns`` are colour tuples ``(o1, o2, o3, b1, b2, b3)``; every state
        reachable from a start at an object with that colouring is queried once.
        Patterns compiled before are skipped.
        """
        self._check_fitted()
        todo: list[np.ndarray] = []
        keys: dict[int, None] = {}  # insertion-ordered; a list made this quadratic
        index = self._table_index
        for p in patterns:
            canon = _canonical(tuple(int(c) for c in p))
            if canon in self._patterns:
                continue
            self._patterns.add(canon)
            for k, s in zip(*_pattern_states(canon), strict=True):
                if k not in index and k not in keys:
                    keys[k] = None
                    todo.append(s)
        if not todo:
            return
        pi, att = self.query(todo)
        base = sum(len(b) for b in self._pi_rows)
        index.update(zip(keys, range(base, base + len(keys)), strict=True))
        self._pi_rows.append(pi)
        self._phi_rows.append(att)
        self._joined = None

    def _rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Return every compiled pi row and attend row (the blocks joined, kept until changed)."""
        if self._joined is None:
            pi = np.concatenate(self._pi_rows) if self._pi_rows else np.zeros((0, 8))
            att = np.concatenate(self._phi_rows) if self._phi_rows else np.zeros((0, 6))
            self._joined = (pi, att)
        return self._joined

    def tables(self) -> tuple[dict[int, int], np.ndarray, np.ndarray]:
        """Return the compiled lookup: ``{relational key: row}``, pi rows, attend rows."""
        self._check_fitted()
        pi, att = self._rows()
        return dict(self._table_index), pi.copy(), att.copy()

    def predict_proba(self, obs: np.ndarray) -> np.ndarray:
        """Return the pi-model's action policy at one state (compiled table when it has it)."""
        k = int(relational_key(np.asarray(obs, dtype=np.int64)))
        row = self._table_index.get(k)
        if row is None:
            return self.query([obs])[0][0]
        return self._rows()[0][row].copy()

    def predict_attend(self, obs: np.ndarray) -> np.ndarray:
        """Return the Phi-model's ``P(Attend(x))`` over ``O1 .. B3`` at one state."""
        k = int(relational_key(np.asarray(obs, dtype=np.int64)))
        row = self._table_index.get(k)
        if row is None:
            return self.query([obs])[1][0]
        return self._rows()[1][row].copy()

    def predict(self, obs: np.ndarray) -> int:
        """Return the pi-model's most probable option (lowest index among ties)."""
        return int(np.argmax(self.predict_proba(obs)))

    # ---------------------------------------------------------------- output
    def learned_clauses(self) -> list[LearnedClause]:
        """Return every model's learned clauses with their weights."""
        self._check_fitted()
        return [c for m in self._models.values() for c in m.clauses]

    def learned_mln(self, kind: str) -> str:
        """Return one learned model as ``.mln`` text (what ``mlnlite infer`` reads)."""
        self._check_fitted()
        return self._models[kind].learned_text  # type: ignore[return-value]


# The states' evidence and its constants per process: every fit of every run of an
# experiment queries the same reachable states (its colour patterns'), and building
# them (the atoms, then interning every constant of every atom) was most of a query.
_EVIDENCE: dict[bytes, tuple[object, object, tuple[np.ndarray, np.ndarray]]] = {}
# Their atoms as the grounder loads them (constant names to ids, ~0.07 s for the ~5,000
# states of a run): the same databases, never changed, so loaded once per process.
_LOADED = None


def _evidence_cache():  # noqa: ANN202 - mlnlite.grounding is imported late, as in query
    global _LOADED
    if _LOADED is None:
        from mlnlite.grounding import EvidenceCache

        _LOADED = EvidenceCache()
    return _LOADED


def _constant_columns(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Return per constant its state (``S<k>``: k) and its entity column (-1: neither)."""
    ent_index = {e: i for i, e in enumerate(ENTITIES)}
    state_arr = np.array(
        [int(c[1:]) if c[:1] == "S" and c[1:].isdigit() else -1 for c in names], dtype=np.int64
    )
    col_arr = np.array([ent_index.get(c, -1) for c in names], dtype=np.int64)
    return state_arr, col_arr


def _state_evidence(
    states: Sequence[np.ndarray], mln: object
) -> tuple[object, object, tuple[np.ndarray, np.ndarray]]:
    """Return the database of ``states`` (true atoms), a fresh copy of its domains, and columns.

    The columns are per constant of the domains its state and entity column
    (:func:`_constant_columns`), kept with the evidence.

    The domains depend on the model only through its types (every Sorter model
    declares the same evidence predicates, types ``st``, ``ent``, ``color`` and
    no constants), which are part of the key, so a cached copy is the one
    ``ground`` would build: the same constants in the same order.
    """
    global _LOADED
    from mlnlite.io import Database
    from mlnlite.logic.model import Domains

    arr = np.stack([np.asarray(s, dtype=np.int64) for s in states])
    types = tuple((t, tuple(e or ())) for t, e in mln.types.items())  # type: ignore[attr-defined]
    tconsts = tuple((t, tuple(c)) for t, c in mln.type_constants.items())  # type: ignore[attr-defined]
    decls = tuple(
        (p, tuple(mln.predicates[p].arg_types))  # type: ignore[attr-defined]
        for p in _STATE_PREDICATES
    )
    key = arr.tobytes() + repr((arr.shape, types, tconsts, decls)).encode()
    hit = _EVIDENCE.get(key)
    if hit is None:
        # Inference reads evidence predicates closed-world, so the true atoms are the
        # whole state (a third of the lines, and grounding time scales with them).
        db = Database(source="<states>")
        for k, s in enumerate(arr):
            for p, a, v in state_database_lines(s, f"S{k}"):
                if v:
                    db.set(p, a, 1.0)
        if len(_EVIDENCE) >= 8:
            _EVIDENCE.clear()
            _LOADED = None  # its tables are of the databases dropped here
        d = Domains.build(mln, [db])  # type: ignore[arg-type]
        hit = (db, d, _constant_columns(d.constant_names))
        _EVIDENCE[key] = hit
    db, d, columns = hit
    copy = Domains(
        constant_names=list(d.constant_names),  # type: ignore[attr-defined]
        constant_ids=dict(d.constant_ids),  # type: ignore[attr-defined]
        of_type={t: list(v) for t, v in d.of_type.items()},  # type: ignore[attr-defined]
    )
    return db, copy, columns


# Per colour pattern its reachable states and their relational keys: a function of the
# pattern, and every fit of every run of an experiment compiles the same patterns.
_PATTERN_STATES: dict[tuple[int, ...], tuple[tuple[int, ...], tuple[np.ndarray, ...]]] = {}


def _pattern_states(canon: tuple[int, ...]) -> tuple[tuple[int, ...], tuple[np.ndarray, ...]]:
    """Return the relational keys and the states (read-only) reachable with a colouring."""
    hit = _PATTERN_STATES.get(canon)
    if hit is None:
        from domains.sorter import reachable_states

        states = tuple(reachable_states(canon))
        keys = tuple(int(relational_key(s)) for s in states)
        for s in states:
            s.flags.writeable = False  # shared by every compile
        if len(_PATTERN_STATES) >= 4096:
            _PATTERN_STATES.clear()
        hit = _PATTERN_STATES[canon] = (keys, states)
    return hit


def _canonical(colors: tuple[int, ...]) -> tuple[int, ...]:
    relabel: dict[int, int] = {}
    return tuple(relabel.setdefault(c, len(relabel)) for c in colors)


__all__ = [
    "BACKGROUND",
    "EXAMPLES",
    "OPTIONS",
    "PI_MODELS",
    "TEMPLATES",
    "LearnedClause",
    "agreement_examples",
    "error_rate_from_agreement",
    "SorterMLN",
    "model_text",
    "with_state_argument",
    "without_state_argument",
]
