"""Scoring clause sets by weighted pseudo-log-likelihood, with every clause's counts cached.

The score of a set of soft clauses is the optimum over their weights of the
weighted pseudo-log-likelihood plus the Gaussian log-prior, exactly the
objective of :class:`~mlnlite.learning.learner.GenerativeLearner`, evaluated by
the same :class:`~mlnlite.learning.pll.PseudoLikelihood` and
:class:`~mlnlite.learning.optimizers.GaussianPrior` on a move matrix whose
columns come from :mod:`mlnlite.learning.structure.groundings` instead of a
ground network. Every non-evidence atom is one term (its flip the one move);
moves that break a hard clause get term weight zero, which is what dropping
them does in ``PseudoLikelihood.from_networks``.

A candidate is scored three ways, cheapest first: with the model's weights
fixed and only its own weight optimised (a one-dimensional Newton search over
the rows its column touches); then the best few with every weight optimised
loosely (L-BFGS-B, few iterations); the chosen one tightly.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.optimize import minimize

from mlnlite.errors import UnsatisfiableError
from mlnlite.learning.optimizers import GaussianPrior
from mlnlite.learning.pll import PseudoLikelihood
from mlnlite.learning.structure.clauses import Clause, clause_text
from mlnlite.learning.structure.flat import FlatGrounded, FlatGrounder, hide_flags_from
from mlnlite.learning.structure.groundings import Grounded, Grounder
from mlnlite.learning.structure.kernels import (
    csc_times,
    csc_transpose_times,
    move_sums,
    one_weight_gain_at,
    one_weight_gain_blocks,
    one_weight_gain_blocks_bound,
    one_weight_gain_bound,
    softplus_all,
)
from mlnlite.learning.structure.world import World
from mlnlite.logic.model import MLN

__all__ = ["Scorer"]


class Scorer:
    """Counts and scores over all training worlds.

    Parameters
    ----------
    world : World
        The training databases (each its own domain, or one merged database).
    mln : MLN
        Declarations (argument types).
    equal_predicate_weight : bool
        Weight each predicate's terms by one over their number in each world.
    prior_stddev : float or None
        Standard deviation of the Gaussian prior on every weight (None: no prior).
    budget : float
        Largest exact domain expansion (rows) before sampling.
    n_samples : int
        Tuples drawn per sampled expansion.
    fract_atoms : float
        Fraction of each predicate's atoms whose terms are kept (the rest get
        weight zero and the kept ones are scaled up), as Alchemy's ``-fractAtoms``.
    seed : int
        Seeds the samples.
    cache_rows : int
        Binding-table rows kept cached for incremental grounding.
    candidate_row_cap : float
        Most rows of one binding table while grounding a candidate
        (:meth:`grounded_column` with ``capped``).
    """

    def __init__(
        self,
        world: World,
        mln: MLN,
        *,
        equal_predicate_weight: bool = True,
        prior_stddev: float | None = 100.0,
        budget: float = 2e6,
        n_samples: int = 47,
        fract_atoms: float = 1.0,
        seed: int = 0,
        cache_rows: int = 20_000_000,
        candidate_row_cap: float = np.inf,
    ) -> None:
        self.rng = np.random.default_rng(seed)
        arg_types = {n: d.arg_types for n, d in mln.predicates.items()}
        self.world = world
        self.grounder = Grounder(world, arg_types, budget=budget, n_samples=n_samples, rng=self.rng)
        # The search's groundings are flat (flat.py): most literals added by one compiled call.
        self.flat = FlatGrounder(self.grounder)
        self.prior_precision = 0.0 if prior_stddev is None else 1.0 / float(prior_stddev) ** 2
        # Term weights: one over the predicate's number of terms in all the databases
        # (Kok and Domingos 2005's c_r = 1/g_r), so the score is a sum of per-predicate
        # averages whatever the number of databases, and the penalty per literal keeps
        # its meaning. With one database this is learnwts' weighting (pll.py). A term
        # is an atom, or a '!' block (world.py).
        group = world.term_predicate
        n_terms = len(group)
        _, inverse, counts = np.unique(group, return_inverse=True, return_counts=True)
        a = 1.0 / counts[inverse] if equal_predicate_weight else np.ones(n_terms)
        if fract_atoms < 1.0:
            keep = np.zeros(n_terms, dtype=bool)
            for gi in range(len(counts)):
                idx = np.flatnonzero(inverse == gi)
                k = max(1, round(fract_atoms * len(idx)))
                keep[self.rng.choice(idx, size=k, replace=False)] = True
                a[idx] *= len(idx) / k
            a[~keep] = 0.0
        self.term_weight = np.asarray(a, dtype=np.float64)
        # Moves: rows of the move matrix D. Without blocks, one per atom (its flip, term
        # = row) and world.moves is None; with blocks, world.moves maps atom flips to
        # moves, and a move a hard clause forbids is dropped (alive False).
        self.moves = world.moves
        self.n_moves = world.n_rows if self.moves is None else self.moves.shape[0]
        self.move_term = np.asarray(world.move_term, dtype=np.int64)
        self.alive = np.ones(self.n_moves, dtype=bool)
        self._move_ptr = self._move_atoms = np.zeros(1, dtype=np.int64)
        if self.moves is not None:  # every entry is 1 (world.py): the atoms each move flips
            self._move_ptr = np.asarray(self.moves.indptr, dtype=np.int64)
            self._move_atoms = np.asarray(self.moves.indices, dtype=np.int64)
        self._term_start = np.searchsorted(self.move_term, np.arange(n_terms + 1))
        self._terms: tuple | None = None  # see pll
        self._cache: OrderedDict[Clause, FlatGrounded] = OrderedDict()
        self._cache_rows = 0
        self.cache_limit = cache_rows
        # Intermediate groundings of recent candidates, by (prefix, summed out or not per
        # literal, start's length): see ground. Bounded by rows, oldest evicted first.
        self._steps: OrderedDict[tuple, tuple[FlatGrounded | None, FlatGrounded, int]] = (
            OrderedDict()
        )
        self._steps_rows = 0
        self.steps_limit = min(cache_rows, 2_000_000)
        # Per clause scored: (start, peak rows, groundings, column rows, column values),
        # see grounded_parts; bounded like the steps.
        self._columns: OrderedDict[Clause, tuple] = OrderedDict()
        self._columns_rows = 0
        self.n_grounded = 0  # clauses grounded (one extension step or more)
        self.sampled: set[Clause] = set()
        self.deadline = np.inf  # time.perf_counter() past which grounding raises TimeoutError
        self.candidate_row_cap = candidate_row_cap
        self._softplus_z: tuple[np.ndarray | None, np.ndarray] = (None, np.zeros(0))  # see bound

    # ------------------------------------------------------------ grounding
    def ground(self, clause: Clause) -> FlatGrounded:
        """Return the clause's groundings, extending its longest cached prefix.

        The start is the longest prefix kept by :meth:`keep` (or the empty clause).
        From there, the intermediate groundings of recent clauses on the same path
        (same start, same literals, each literal summed out or not alike) are reused:
        a linked pair's candidates ``C + L1 + L2`` share ``C + L1``. Only an
        intermediate built without a sampled expansion and within today's row cap
        is reused, so the tables are the ones grounding step by step would build.
        """
        hit = self._cache.get(clause)
        if hit is not None:
            self._cache.move_to_end(clause)
            return hit
        start, k0 = self._start(clause)
        return self._ground_from(clause, start, k0)[0]

    def _start(self, clause: Clause) -> tuple[FlatGrounded | None, int]:
        """Return the longest kept prefix ``clause`` can extend and its length (None, 0: none)."""
        for k in range(len(clause) - 1, 0, -1):
            prefix = self._cache.get(clause[:k])
            if prefix is not None and prefix.extensible_by(clause[k:]):
                return prefix, k
        return None, 0

    def _ground_from(
        self, clause: Clause, start: FlatGrounded | None, k0: int, with_column: bool = False
    ) -> tuple[FlatGrounded, int, bool, tuple[np.ndarray, np.ndarray] | None]:
        """Ground ``clause`` from ``start`` (its first ``k0`` literals); see :meth:`ground`.

        Returns the groundings, the largest table checked against the row cap,
        whether an expansion was sampled on the way, and with ``with_column`` the
        column's non-zeros (made with the last step: :meth:`FlatGrounder.extend_column`).
        """
        gr = self.grounder
        n = len(clause)
        hide = hide_flags_from(clause, gr.query, k0, 0 if start is None else start.var_bits)
        g, peak, i0 = start, 0, k0
        for k in range(n - 1, k0, -1):
            step = self._steps.get((clause[:k], hide[: k - k0], k0))
            if step is not None and step[0] is start and step[2] <= gr.row_cap:
                self._steps.move_to_end((clause[:k], hide[: k - k0], k0))
                g, peak, i0 = step[1], step[2], k
                break
        if g is None:
            g = self.flat.empty()
        draws = gr.n_sampled
        col = None
        for i in range(i0, n):
            if time.perf_counter() > self.deadline:
                raise TimeoutError("time limit reached while grounding a candidate")
            if with_column and i == n - 1:
                g, step_peak, *parts = self.flat.extend_column(
                    g, clause[i], hide[i - k0], self._move_ptr, self._move_atoms,
                    self.moves is not None,
                )  # fmt: skip
                col = (parts[0], parts[1])
            else:
                g, step_peak = self.flat.extend(g, clause[i], hide[i - k0])
            peak = max(peak, step_peak)
            if i < n - 1 and gr.n_sampled == draws:
                self._remember_step((clause[: i + 1], hide[: i + 1 - k0], k0), start, g, peak)
        self.n_grounded += 1
        if g.sampled:
            self.sampled.add(clause)
        return g, peak, gr.n_sampled != draws, col

    def _remember_step(
        self, key: tuple, start: FlatGrounded | None, g: FlatGrounded, peak: int
    ) -> None:
        if key in self._steps or g.rows > self.steps_limit:
            return
        self._steps[key] = (start, g, peak)
        self._steps_rows += g.rows
        while self._steps_rows > self.steps_limit:
            _, (_, old, _) = self._steps.popitem(last=False)
            self._steps_rows -= old.rows

    def keep(self, clause: Clause, g: FlatGrounded | Grounded) -> None:
        """Cache a clause's groundings (so its refinements extend them), evicting the oldest."""
        if clause in self._cache or g.rows > self.cache_limit:
            return
        self._cache[clause] = self.flat.of(g)
        self._cache_rows += g.rows
        while self._cache_rows > self.cache_limit and self._cache:
            _, old = self._cache.popitem(last=False)
            self._cache_rows -= old.rows

    def parts(self, g: FlatGrounded | Grounded) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(gain, loss)`` count changes over all moves.

        A block move flips two atoms; their count changes add, because no clause
        has two literals that can bind two atoms of one block (the operators and
        the learner see to it), so no grounding holds both.
        """
        plus, minus = self.grounder.column(g)
        if self.moves is not None:  # self.moves @ x, summed in the same order
            ptr, atoms = self._move_ptr, self._move_atoms
            plus, minus = move_sums(ptr, atoms, plus), move_sums(ptr, atoms, minus)
        return plus, minus

    def column(self, clause: Clause, *, keep: bool = False) -> sp.csc_matrix:
        """Return the clause's column of the move matrix (``n_moves x 1``, sparse)."""
        gs, col = self.grounded_column(clause)
        if keep:
            self.keep(clause, gs)
        return col

    def grounded_column(
        self, clause: Clause, *, capped: bool = False
    ) -> tuple[FlatGrounded, sp.csc_matrix]:
        """Return the clause's groundings and its column of the move matrix.

        With ``capped`` no binding table may exceed ``candidate_row_cap`` rows.

        Raises
        ------
        TooManyRowsError
            When ``capped`` and a table would exceed the cap (checked before it is built).
        """
        gs, rows, vals = self.grounded_parts(clause, capped=capped)
        return gs, column_matrix(rows, vals, self.n_moves)

    def grounded_parts(
        self, clause: Clause, *, capped: bool = False
    ) -> tuple[FlatGrounded, np.ndarray, np.ndarray]:
        """Return the clause's groundings and its column's non-zeros: ascending rows, values.

        What :meth:`grounded_column` returns without building the sparse matrix
        (:func:`column_matrix` builds it): the search scores thousands of
        candidates by these arrays and needs the matrix of only the few it refits.
        """
        cap = self.candidate_row_cap if capped else np.inf
        kept = clause in self._cache
        if not kept:
            start, k0 = self._start(clause)
            seen = self._columns.get(clause)
            # A clause scored before (each round re-scores the unit clauses' refinements
            # against new weights) from the same start, within the cap: its groundings
            # and column are what grounding it again would give (nothing was sampled).
            if seen is not None and seen[0] is start and seen[1] <= cap:
                self._columns.move_to_end(clause)
                return seen[2], seen[3], seen[4]
        self.grounder.row_cap = cap
        col = None
        try:
            if kept:
                gs, peak, drew = self.ground(clause), np.inf, True  # no memo
            else:
                gs, peak, drew, col = self._ground_from(clause, start, k0, with_column=True)
        finally:
            self.grounder.row_cap = np.inf
        if col is None:  # a kept clause: its cached groundings
            col = self.flat.column(gs, self._move_ptr, self._move_atoms, self.moves is not None)
        rows, vals = col
        if not (kept or drew or gs.sampled):
            self._remember_column(clause, (start, peak, gs, rows, vals))
        return gs, rows, vals

    def _remember_column(self, clause: Clause, entry: tuple) -> None:
        g = entry[2]
        if g.rows > self.steps_limit:
            return
        self._columns[clause] = entry
        self._columns_rows += g.rows
        while self._columns_rows > self.steps_limit:
            _, old = self._columns.popitem(last=False)
            self._columns_rows -= old[2].rows

    def add_hard(self, clause: Clause) -> None:
        """Make moves that break the hard ``clause`` impossible (term weight zero).

        Raises
        ------
        UnsatisfiableError
            When the training databases violate the clause.
        """
        saved = self.grounder.budget
        self.grounder.budget = np.inf  # hard clauses are never sampled
        try:
            g = self.grounder.ground(clause)
            plus, minus = self.parts(g)
        finally:
            self.grounder.budget = saved
        text = clause_text(clause)
        if g.t0.n and g.t0.w.sum() > 0:
            raise UnsatisfiableError(
                f"the training databases violate the hard clause {text}.", clause=text
            )
        if self.moves is None:  # one move per term: forbidding it drops the term
            self.term_weight = np.where(plus > 0, 0.0, self.term_weight)
        else:
            self.alive &= ~(plus > 0)

    # ------------------------------------------------------------- scoring
    def pll(self, D: sp.csr_matrix) -> PseudoLikelihood:
        """Return the pseudo-likelihood over move matrix ``D`` (``n_moves x K``).

        Its term structure (which moves make each term, their weights) is the same
        for every refit while the term weights and the live moves stay: made once
        by ``PseudoLikelihood`` itself (on an empty matrix) and given to each.
        """
        key = (self.term_weight.tobytes(), self.alive.tobytes())
        if self._terms is None or self._terms[0] != key:
            mt = self.move_term if self.moves is None else self.move_term[self.alive]
            ref = PseudoLikelihood(sp.csr_matrix((len(mt), 0)), mt, self.term_weight, 0)
            self._terms = (key, mt, {a: getattr(ref, a) for a in _PLL.SHARED})
        _, mt, shared = self._terms
        if isinstance(D, sp.csc_matrix) and D.has_canonical_format:
            # The CSC matrix as it is: its product with a vector adds each row's entries
            # in column order from zero, as the CSR product does (the same floats), and
            # its arrays are the CSR arrays of the transpose (_PLL). With blocks, its
            # live rows (the CSR path's D.tocsr()[alive], the same entries in order).
            if self.moves is not None:
                D = _live_rows(D, self.alive)
            out = _PLL(D, mt, self.term_weight, D.shape[1])
        else:
            D = D.tocsr() if self.moves is None else D.tocsr()[self.alive]
            out = _PLL(D, mt, self.term_weight, D.shape[1])
        for a, v in shared.items():
            object.__setattr__(out, a, v)
        return out

    def fit(
        self,
        D: sp.spmatrix,
        w0: np.ndarray,
        *,
        max_iter: int,
        conv_thresh: float,
        deadline: float = np.inf,
    ) -> tuple[np.ndarray, float]:
        """Optimise every weight by L-BFGS-B from ``w0``; return ``(weights, objective)``.

        The objective is the weighted pseudo-log-likelihood plus the log-prior,
        to be maximised, as :class:`GenerativeLearner` optimises it. Past
        ``deadline`` (``time.perf_counter()``) the current iterate is returned.
        """
        K = D.shape[1]
        w0 = np.asarray(w0, dtype=np.float64)
        if K == 0:
            return w0, 0.0
        pll = self.pll(D)
        std = None if self.prior_precision == 0 else 1.0 / np.sqrt(self.prior_precision)
        prior = GaussianPrior.of(K, 0.0, std)

        def evaluate(w: np.ndarray) -> tuple[float, np.ndarray]:
            v, g = pll.value_and_grad(w)
            return -(v + prior.log_density(w)), -(g + prior.grad(w))

        f0, g0 = evaluate(w0)
        x, f = lbfgsb(evaluate, w0, f0, g0, max_iter=max_iter, ftol=conv_thresh, deadline=deadline)
        if f > f0:  # never worse than the warm start
            return w0, -f0
        return np.asarray(x), -float(f)

    def one_weight(
        self, z: np.ndarray, col: sp.csc_matrix, max_iter: int = 30
    ) -> tuple[float, float]:
        """Return ``(weight, gain)`` of a candidate with the model's log-odds ``z`` fixed."""
        return self.one_weight_parts(z, col.indices, col.data, max_iter)

    def one_weight_parts(
        self, z: np.ndarray, rows: np.ndarray, values: np.ndarray, max_iter: int = 30
    ) -> tuple[float, float]:
        """:meth:`one_weight` of the column with non-zeros ``values`` at ascending ``rows``."""
        c = np.asarray(values, dtype=np.float64)
        if self.moves is None:  # one move per term; every move is live
            return one_weight_gain_at(
                z, rows, c, self.term_weight, self.alive, self.prior_precision, max_iter
            )
        # Every live move of each term the candidate touches: a block term's
        # normaliser sums over all its moves, changed or not.
        return one_weight_gain_blocks(
            z, rows, c, self.move_term, self._term_start, self.alive, self.term_weight,
            self.prior_precision, max_iter,
        )  # fmt: skip


    def one_weight_bound(self, z: np.ndarray, rows: np.ndarray, values: np.ndarray) -> float:
        """Return an upper bound on :meth:`one_weight_parts`' gain.

        See :func:`~mlnlite.learning.structure.kernels.one_weight_gain_bound`; a
        margin covers the rounding of both sums. ``softplus(z)`` is computed once per
        ``z`` object (a round's log-odds, never changed in place).
        """
        c = np.asarray(values, dtype=np.float64)
        if self.moves is None:
            if self._softplus_z[0] is not z:  # a new round's log-odds
                self._softplus_z = (z, softplus_all(z))
            b = one_weight_gain_bound(self._softplus_z[1], rows, c, self.term_weight)
        else:
            b = one_weight_gain_blocks_bound(
                z, rows, c, self.move_term, self._term_start, self.alive, self.term_weight
            )
        return b + 1e-9 * abs(b) + 1e-9


class _PLL(PseudoLikelihood):
    """A refit's :class:`PseudoLikelihood`, its term structure given by :meth:`Scorer.pll`.

    ``PseudoLikelihood`` derives the structure from the move terms (``np.unique``,
    the per-move weights) at every construction: the refits' is always the same.
    A canonical CSC matrix is read as it is by two compiled products (scipy's
    ``@`` cost more in its checks than in its sums at the search's sizes): ``D @ w``
    adds each row's entries in column order from zero, as scipy's CSC and CSR
    products do, and ``D.T @ x`` each column's entries in row order, as scipy's
    product of the transpose's CSR arrays does; the same floats (the tests compare).
    """

    SHARED = ("_terms", "_starts", "_sizes", "_a_m")

    def __post_init__(self) -> None:
        D = self.D
        if not isinstance(D, sp.csc_matrix):
            object.__setattr__(self, "_DT", D.T.tocsr())

    def _moves_times(self, w: np.ndarray) -> np.ndarray:
        D = self.D
        if not isinstance(D, sp.csc_matrix):
            return super()._moves_times(w)
        return csc_times(D.indptr, D.indices, D.data, D.shape[0], np.asarray(w, dtype=np.float64))

    def _clauses_times(self, x: np.ndarray) -> np.ndarray:
        D = self.D
        if not isinstance(D, sp.csc_matrix):
            return super()._clauses_times(x)
        return csc_transpose_times(D.indptr, D.indices, D.data, x)


def _live_rows(D: sp.csc_matrix, alive: np.ndarray) -> sp.csc_matrix:
    """Return ``D``'s rows where ``alive`` (renumbered in order), still CSC and canonical."""
    keep = alive[D.indices]
    kept = np.zeros(len(keep) + 1, dtype=np.int64)
    np.cumsum(keep, out=kept[1:])
    renumber = np.cumsum(alive) - 1
    return sp.csc_matrix(
        (D.data[keep], renumber[D.indices[keep]].astype(D.indices.dtype), kept[D.indptr]),
        shape=(int(alive.sum()), D.shape[1]),
    )


def lbfgsb(
    evaluate: Callable[[np.ndarray], tuple[float, np.ndarray]],
    w0: np.ndarray,
    f0: float,
    g0: np.ndarray,
    *,
    max_iter: int,
    ftol: float,
    deadline: float = np.inf,
) -> tuple[np.ndarray, float]:
    """Minimise ``evaluate`` (value, gradient) by scipy's L-BFGS-B from ``w0``; return ``(x, f)``.

    ``scipy.optimize.minimize(method="L-BFGS-B", jac=True)`` with ``gtol`` 1e-8 and
    ``ftol``, stopped past ``deadline`` (``time.perf_counter()``) at an iteration;
    ``f0, g0`` are ``evaluate(w0)``, which L-BFGS-B asks first. (Session 11 tried
    scipy's private ``setulb`` driven directly, without ``minimize``'s wrappers: that
    repeats scipy's own loop against an interface scipy does not publish, so it is
    not kept.)
    """
    start = [w0.tobytes()]

    def negative(w: np.ndarray) -> tuple[float, np.ndarray]:
        # L-BFGS-B evaluates the start first: that is f0, g0 (the same bits of w).
        if start and np.asarray(w, dtype=np.float64).tobytes() == start.pop():
            return f0, g0.copy()
        return evaluate(w)

    def stop_at_deadline(intermediate_result: object) -> None:
        if time.perf_counter() > deadline:
            raise StopIteration

    res = minimize(
        negative,
        w0,
        jac=True,
        method="L-BFGS-B",
        # No deadline, no callback: scipy inspects a callback's signature at every call.
        callback=stop_at_deadline if np.isfinite(deadline) else None,
        options={"maxiter": max_iter, "ftol": ftol, "gtol": 1e-8},
    )
    return np.asarray(res.x), float(res.fun)


def column_matrix(rows: np.ndarray, values: np.ndarray, n: int) -> sp.csc_matrix:
    """Return the ``n x 1`` CSC column with ``values`` at ascending ``rows`` (int32, no zeros).

    The matrix ``csc_matrix(v[:, None])`` is for the dense vector ``v``, built from its
    parts: going through scipy's dense-to-COO-to-CSC path cost more than the
    grounding of a short clause (thousands of candidate columns per search).
    """
    ptr = np.array([0, len(rows)], dtype=np.int32)
    return sp.csc_matrix((values, rows, ptr), shape=(n, 1))


def with_column(D: sp.csc_matrix, rows: np.ndarray, values: np.ndarray) -> sp.csc_matrix:
    """Return ``sp.hstack([D, column_matrix(rows, values, n)], format="csc")``: the same arrays.

    A refit's matrix is the model's plus one candidate's column; ``hstack``'s checks
    and block bookkeeping cost more than the copy. The stacked arrays are the
    concatenations ``hstack`` makes (int32 indices while they fit, as it picks them).
    """
    n, k = D.shape
    nnz = D.nnz + len(rows)
    if not (
        isinstance(D, sp.csc_matrix)
        and D.indices.dtype == np.int32
        and D.indptr.dtype == np.int32
        and nnz < np.iinfo(np.int32).max
        and n < np.iinfo(np.int32).max
    ):
        return sp.hstack([D, column_matrix(rows, values, n)], format="csc")
    indptr = np.empty(k + 2, dtype=np.int32)
    indptr[: k + 1] = D.indptr
    indptr[k + 1] = nnz
    indices = np.concatenate([D.indices, np.asarray(rows, dtype=np.int32)])
    data = np.concatenate([D.data, np.asarray(values, dtype=D.data.dtype)])
    return sp.csc_matrix((data, indices, indptr), shape=(n, k + 1))


def _column(v: np.ndarray) -> sp.csc_matrix:
    """Return the dense vector ``v`` as an ``n x 1`` CSC column: ``csc_matrix(v[:, None])``."""
    v = np.asarray(v, dtype=np.float64)
    rows = np.flatnonzero(v).astype(np.int32)
    return column_matrix(rows, v[rows], len(v))
