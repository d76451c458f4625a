"""Beam search for clauses (Kok and Domingos 2005, "Learning the structure of MLNs").

The model starts as the unit clauses of the non-evidence predicates plus the
input model's clauses (or, with ``start_from_empty``, only the unit clauses; the
input clauses then seed the first beam). Each *round* runs one beam search and
adds the best clause it found:

1. The beam starts as the model's soft clauses (and the seeds).
2. Every operator (:mod:`mlnlite.learning.structure.operators`) is applied to
   every clause of the beam. Each new candidate is grounded incrementally and
   scored by its gain: the score of the model plus the candidate minus the
   model's score, minus ``penalty`` per literal edit between the candidate and
   the model clause (or unit clause) it was derived from. Candidates whose
   weight is below ``min_weight`` in magnitude are discarded.
   Once ``max(num_reeval, beam_size)`` candidates are kept, a candidate whose gain
   bound (:func:`~mlnlite.learning.structure.kernels.one_weight_gain_bound`, one pass
   over its column) is below the least kept gain is not searched for its weight:
   it could join neither the beam nor the re-scored few, so the result is the same.
3. The best ``num_reeval`` candidates by the fast gain (one weight optimised) are
   re-scored with every weight optimised loosely; the best ``beam_size`` form
   the next beam. The search stops when the best gain has not improved for
   ``best_gain_unchanged_limit`` steps, or the beam is empty.
4. If the best gain is positive, its clause joins the model and all weights are
   refitted tightly; otherwise learning stops.

Candidates come from the operators of :mod:`~mlnlite.learning.structure.operators`,
including linked pairs (``lookahead``: two literals at once, penalised as two edits); a
candidate whose grounding would need a binding table above the scorer's
``candidate_row_cap`` is skipped and counted. When the time limit falls inside a beam
search, its best re-scored candidate with a positive gain is kept (anytime).

At the end, soft clauses other than the unit clauses whose weight is below
``min_weight`` are removed and the weights refitted tightly. The score of the
model after every accepted round never decreases (a clause is accepted only
with a positive gain measured with looser optimisation than the refit, which
starts from the accepted weights).
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from mlnlite.learning.structure.clauses import Clause, canonical, clause_text
from mlnlite.learning.structure.groundings import Grounded, TooManyRowsError
from mlnlite.learning.structure.operators import refinements
from mlnlite.learning.structure.scoring import Scorer, column_matrix, with_column
from mlnlite.logic.model import MLN

__all__ = ["SearchSettings", "ModelClause", "SearchResult", "beam_search"]


@dataclass(frozen=True)
class SearchSettings:
    """The knobs of the search (see :class:`~mlnlite.learning.structure.StructureLearner`)."""

    beam_size: int = 5
    max_vars: int = 6
    max_literals: int = 4
    penalty: float = 0.01
    min_weight: float = 0.01
    best_gain_unchanged_limit: int = 2
    num_reeval: int = 10
    loose_max_iter: int = 10
    loose_conv_thresh: float = 1e-3
    tight_max_iter: int = 10000
    tight_conv_thresh: float = 1e-5
    max_rounds: int | None = None
    flips: bool = True
    removals: bool = True
    lookahead: bool = True
    unlinked_pairs: bool = False  # see operators.add_linked_pair
    blocks: dict[str, tuple[int, ...]] = field(default_factory=dict)  # see operators.py


@dataclass
class ModelClause:
    """A clause of the model being learned."""

    clause: Clause
    edits: int = 0  # literal edits from the clause it was derived from
    origin: str = "unit"  # "unit", "input" or "learned"
    derived_from: str = ""


@dataclass
class _Candidate:
    clause: Clause
    edits: int
    derived_from: str
    operator: str
    rows: np.ndarray  # the column's non-zero rows (ascending) ...
    values: np.ndarray  # ... and values; the sparse column only for those refitted
    n_moves: int
    weight: float
    gain: float
    w_full: np.ndarray | None = None
    value: float = 0.0

    @property
    def col(self) -> sp.csc_matrix:
        """The candidate's column of the move matrix."""
        return column_matrix(self.rows, self.values, self.n_moves)


@dataclass
class SearchResult:
    """What the search found.

    Attributes
    ----------
    clauses : list of ModelClause
        Soft clauses of the final model.
    weights : ndarray
        Their weights.
    value : float
        Final objective (weighted pseudo-log-likelihood plus log-prior).
    score_curve : list of float
        Score (objective minus penalties) of the model after each accepted round,
        the first entry being the starting model.
    accepted : list of dict
        Per accepted round: clause text, operator, gain, weight, candidates tried.
    n_candidates : int
        Candidates scored.
    n_too_large : int
        Candidates not scored: a binding table would exceed the scorer's
        ``candidate_row_cap``.
    n_bounded : int
        Candidates among ``n_candidates`` grounded but not searched for their best
        weight: an upper bound on their gain showed they could not join the beam.
    stopped : str
        Why the search ended.
    """

    clauses: list[ModelClause]
    weights: np.ndarray
    value: float
    score_curve: list[float] = field(default_factory=list)
    accepted: list[dict] = field(default_factory=list)
    n_candidates: int = 0
    stopped: str = ""
    pruned: list[str] = field(default_factory=list)
    n_too_large: int = 0
    n_bounded: int = 0


Progress = Callable[[dict], None]


class _TimeLimitError(Exception):
    """The time limit was reached."""


def beam_search(
    scorer: Scorer,
    mln: MLN,
    model: list[ModelClause],
    *,
    predicates: Sequence[str],
    query: Sequence[str],
    settings: SearchSettings,
    seeds: Sequence[ModelClause] = (),
    deadline: float = np.inf,
    progress: Progress | None = None,
) -> SearchResult:
    """Learn clauses by beam search, starting from ``model``; see the module docstring."""
    s = settings
    t_start = time.perf_counter()
    query_set = set(query)
    pair_predicates = [p for p in predicates if p not in query_set] if s.lookahead else []
    cols = [scorer.column(mc.clause, keep=True) for mc in model]
    D = sp.hstack(cols, format="csc") if cols else sp.csc_matrix((scorer.n_moves, 0))
    w, value = scorer.fit(
        D,
        np.zeros(D.shape[1]),
        max_iter=s.tight_max_iter,
        conv_thresh=s.tight_conv_thresh,
        deadline=deadline,
    )
    model = list(model)
    for mc in seeds:  # their refinements extend their cached groundings
        scorer.keep(mc.clause, scorer.ground(mc.clause))
    scorer.deadline = deadline  # from here on a grounding stops at the time limit
    result = SearchResult(model, w, value)

    def score() -> float:
        return value - s.penalty * sum(mc.edits for mc in model)

    result.score_curve.append(score())
    n_tried = 0
    n_too_large = 0
    n_bounded = 0  # candidates tried whose gain bound kept them out of the beam
    pending: _Candidate | None = None  # the running beam search's best (not yet accepted)
    rounds = 0
    stopped = "no candidate improves the score"
    first_seeds = list(seeds)
    # A clause's refinements that some move changes the count of, with their canonical
    # forms: the same every round (each round's beam starts from the unit clauses).
    refined: dict[Clause, list[tuple[str, Clause, Clause]]] = {}

    def children(clause: Clause) -> list[tuple[str, Clause, Clause]]:
        out = refined.get(clause)
        if out is None:
            if len(refined) >= 2_000:  # bounded: a long search's old beams are not asked again
                refined.clear()
            # An added literal keeps the clause's own: its query literal stays (if any).
            has_query = any(lit.pred in query_set for lit in clause)
            out = refined[clause] = [
                (op, child, canonical(child))
                for op, child in refinements(
                    clause,
                    mln,
                    predicates,
                    max_vars=s.max_vars,
                    max_literals=s.max_literals,
                    flips=s.flips,
                    removals=s.removals,
                    pair_predicates=pair_predicates,
                    blocks=s.blocks,
                    unlinked_pairs=s.unlinked_pairs,
                )
                if (has_query and op in ("add", "add2"))
                or any(lit.pred in query_set for lit in child)  # else weight 0
            ]
        return out

    try:
        while s.max_rounds is None or rounds < s.max_rounds:
            in_model = {canonical(mc.clause) for mc in model}
            z = -(D @ w) if D.shape[1] else np.zeros(scorer.n_moves)
            # The beam starts from the model's clauses, the seeds (first round) and the
            # negated unit clauses: a unit's sign does not matter to the model (the
            # weight absorbs it), but refinements of !P(x) are other clauses.
            negated_units = [
                ModelClause((mc.clause[0].negated(),), 0, "unit", clause_text(mc.clause))
                for mc in model
                if mc.origin == "unit"
            ]
            beam = list(model) + first_seeds + negated_units
            first_seeds = []
            tried: set[Clause] = set(in_model) | {canonical(mc.clause) for mc in negated_units}
            best: _Candidate | None = None
            unchanged = 0
            step = 0
            while beam and unchanged < s.best_gain_unchanged_limit:
                step += 1
                cands: list[_Candidate] = []
                n_keep = max(s.num_reeval, s.beam_size)
                # Groundings of the best n_keep candidates so far (the next beam's
                # clauses come from them, and their refinements extend them).
                kept: list[tuple[float, int, Clause]] = []  # min-heap of (gain, tie, clause)
                groundings: dict[Clause, Grounded] = {}
                for mc in beam:
                    for op, child, key in children(mc.clause):
                        if key in tried:
                            continue
                        tried.add(key)
                        if time.perf_counter() > deadline:
                            raise _TimeLimitError
                        try:
                            g_child, rows, vals = scorer.grounded_parts(child, capped=True)
                        except TooManyRowsError:
                            n_too_large += 1
                            continue
                        n_tried += 1
                        edits = mc.edits + (2 if op == "add2" else 1)
                        # Exact pruning: once n_keep candidates are kept, one whose gain
                        # cannot beat the least of them (an upper bound, one pass) would
                        # enter neither the next beam nor the re-scored few.
                        if len(kept) >= n_keep and (
                            scorer.one_weight_bound(z, rows, vals) - s.penalty * edits
                            < kept[0][0]
                        ):
                            n_bounded += 1
                            continue
                        u, g = scorer.one_weight_parts(z, rows, vals)
                        gain = g - s.penalty * edits
                        cands.append(
                            _Candidate(
                                child,
                                edits,
                                mc.derived_from or clause_text(mc.clause),
                                op,
                                rows,
                                vals,
                                scorer.n_moves,
                                u,
                                gain,
                            )  # fmt: skip
                        )
                        if abs(u) >= s.min_weight and (len(kept) < n_keep or gain > kept[0][0]):
                            heapq.heappush(kept, (gain, n_tried, child))
                            groundings[child] = g_child
                            if len(kept) > n_keep:
                                groundings.pop(heapq.heappop(kept)[2], None)
                cands = [c for c in cands if abs(c.weight) >= s.min_weight]
                cands.sort(key=lambda c: -c.gain)
                top = cands[:n_keep]
                for c in top[: s.num_reeval]:
                    if time.perf_counter() > deadline:
                        raise _TimeLimitError
                    D2 = with_column(D, c.rows, c.values)
                    w2, v2 = scorer.fit(
                        D2, np.append(w, c.weight),
                        max_iter=s.loose_max_iter, conv_thresh=s.loose_conv_thresh,
                        deadline=deadline,
                    )  # fmt: skip
                    c.w_full, c.value = w2, v2
                    c.weight = float(w2[-1])
                    c.gain = v2 - value - s.penalty * c.edits
                top = [c for c in top if abs(c.weight) >= s.min_weight]
                top.sort(key=lambda c: -c.gain)
                new_beam = top[: s.beam_size]
                # Only re-scored candidates (all weights fitted) can be accepted.
                scored = [c for c in new_beam if c.w_full is not None]
                improved = bool(scored) and (best is None or scored[0].gain > best.gain)
                if improved:
                    best = pending = scored[0]
                    unchanged = 0
                else:
                    unchanged += 1
                beam = []
                for c in new_beam:
                    scorer.keep(c.clause, groundings.get(c.clause) or scorer.ground(c.clause))
                    beam.append(ModelClause(c.clause, c.edits, "learned", c.derived_from))
                if progress:
                    progress({
                        "round": rounds + 1, "step": step, "tried": n_tried,
                        "too_large": n_too_large,
                        "candidates": len(cands), "best_gain": best.gain if best else None,
                        "best": clause_text(best.clause) if best else None,
                        "best_weight": best.weight if best else None,
                        "score": score(), "seconds": time.perf_counter() - t_start,
                    })  # fmt: skip
            pending = None
            if best is None or best.gain <= 0 or best.w_full is None:
                break
            D = with_column(D, best.rows, best.values)
            w, value = scorer.fit(
                D,
                best.w_full,
                max_iter=s.tight_max_iter,
                conv_thresh=s.tight_conv_thresh,
                deadline=deadline,
            )
            model.append(ModelClause(best.clause, best.edits, "learned", best.derived_from))
            rounds += 1
            result.score_curve.append(score())
            result.accepted.append({
                "clause": clause_text(best.clause), "operator": best.operator,
                "derived_from": best.derived_from, "gain": best.gain,
                "weight": float(w[-1]), "tried": n_tried, "score": score(),
                "seconds": time.perf_counter() - t_start,
            })  # fmt: skip
            if progress:
                progress({"accepted": result.accepted[-1], "round": rounds})
        else:
            stopped = f"round limit of {s.max_rounds} reached"
    except (_TimeLimitError, TimeoutError):
        stopped = "time limit reached"
        # Anytime: the best candidate of the interrupted beam search, re-scored with
        # every weight, already improves the score; keep it (refitted below).
        if pending is not None and pending.gain > 0 and pending.w_full is not None:
            D = with_column(D, pending.rows, pending.values)
            w, value = pending.w_full, pending.value
            model.append(
                ModelClause(pending.clause, pending.edits, "learned", pending.derived_from)
            )
            result.score_curve.append(score())
            result.accepted.append({
                "clause": clause_text(pending.clause), "operator": pending.operator,
                "derived_from": pending.derived_from, "gain": pending.gain,
                "weight": float(w[-1]), "tried": n_tried, "score": score(),
                "seconds": time.perf_counter() - t_start, "at_time_limit": True,
            })  # fmt: skip
            stopped = "time limit reached (the interrupted round's best candidate kept)"
    except KeyboardInterrupt:
        stopped = "interrupted (Ctrl-C): kept the best model found so far"
    scorer.deadline = np.inf
    # Drop weak learned and input clauses, keep units; refit.
    keep = [i for i, mc in enumerate(model) if mc.origin == "unit" or abs(w[i]) >= s.min_weight]
    result.pruned = [clause_text(model[i].clause) for i in range(len(model)) if i not in keep]
    if len(keep) < len(model) or stopped.startswith("time limit reached"):
        # Refit after pruning, or after a refit the time limit cut short (no deadline:
        # warm-started and convex, it is quick; a Ctrl-C keeps the weights as they are).
        model = [model[i] for i in keep]
        D = D[:, keep]
        w = w[keep]
        try:
            w, value = scorer.fit(D, w, max_iter=s.tight_max_iter, conv_thresh=s.tight_conv_thresh)
        except KeyboardInterrupt:
            value = float("nan")
            stopped = "interrupted (Ctrl-C) while refitting: weights not refitted after pruning"
    result.clauses, result.weights, result.value = model, w, value
    result.n_candidates = n_tried
    result.n_too_large = n_too_large
    result.n_bounded = n_bounded
    result.stopped = stopped
    return result
