"""The k-NN instruction model of thesis 3.5.2, over states with mixed features.

Metric. A state is a vector of feature values; some features are categorical
(the Transporter's ``shape`` and ``in_arm``), the others ordered (``weight``,
``position``). The squared distance is

    d(x, y)^2 = sum over categorical f of [x_f != y_f]
              + sum over ordered f of ((x_f - y_f) / range_f)^2

with ``range_f`` the feature's span (number of values - 1) unless given. So a
different shape or arm state alone is distance 1, and the whole span of an
ordered feature is distance 1.

Confidence (thesis): the inverse squared distance to the nearest neighbour of
the predicted class, ``inf`` at distance 0. What CThresh = 50 means under this
scaling: confidence > 50 iff that neighbour is within ``1 / sqrt(50) = 0.141``,
i.e. on the Transporter (ranges 15 lb and 15 ft) an instruction of the same
shape and arm state within ``dw^2 + dp^2 < 4.5`` (in lb and ft): at most 2 lb
*or* 2 ft away, or 1 lb *and* 1 ft. A neighbour with another shape or arm state
never makes the model confident.

Prediction: the majority class of the ``k`` nearest instructions (ties in
distance: the earlier instruction first; ties in votes: the class of the
nearest neighbour among the tied classes). Every instruction counts, repeats
included, so repeated (e.g. noisy) instructions at a state vote.

Calibrated posterior (beyond the thesis): ``P(c | s) = (1/K + sum_i w_i [y_i = c])
/ (1 + sum_i w_i)`` over the ``k`` nearest, ``w_i = exp(-d_i^2 / (2 h^2))``, a
symmetric Dirichlet prior of total mass 1 over the ``K`` options and ``h`` one
step of the finest ordered feature (``1 / range``): no, far or conflicting
neighbours leave it near ``1 / K``; one instruction at the state itself gives
``(1/K + 1) / 2`` (2/3 for three options).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numba
import numpy as np

from mlnlite.errors import MLNValueError, check_param

MAX_CACHE = 1 << 22  # largest observation space whose predictions are cached per state


def metric_arrays(
    space: Any,
    categorical: Sequence[str] = (),
    ranges: Mapping[str, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Return per observation column ``(inverse scale, is categorical)`` of the mixed metric.

    Parameters
    ----------
    space : FeatureSpace
        The env's features.
    categorical : sequence of str
        Features compared for equality only.
    ranges : mapping, optional
        Range of an ordered feature (default: its number of values - 1).
    """
    ranges = dict(ranges or {})
    unknown = (set(categorical) | set(ranges)) - set(space.names)
    if unknown:
        raise MLNValueError(
            f"Unknown feature(s) {sorted(unknown)} in the k-NN metric; the features are "
            f"{', '.join(space.names)}."
        )
    n_cols = 1 + max(c for f in space.features for c in f.columns)
    inv = np.zeros(n_cols)
    cat = np.zeros(n_cols, dtype=np.int64)
    for f in space.features:
        for c, size in zip(f.columns, f.sizes, strict=True):
            if f.name in categorical:
                inv[c], cat[c] = 1.0, 1
            else:
                r = float(ranges.get(f.name, max(size - 1, 1)))
                if not r > 0:
                    raise MLNValueError(f"The range of feature {f.name!r} must be > 0; got {r}.")
                inv[c] = 1.0 / r
    return inv, cat


@numba.njit(cache=True)
def sq_distance(x: np.ndarray, y: np.ndarray, inv: np.ndarray, cat: np.ndarray) -> float:
    """Return the squared mixed distance of two states (see the module docstring)."""
    d = 0.0
    for j in range(inv.shape[0]):
        if cat[j]:
            if x[j] != y[j]:
                d += inv[j]
        else:
            z = (x[j] - y[j]) * inv[j]
            d += z * z
    return d


@numba.njit(cache=True)
def knn_neighbours(obs, ds_s, ds_o, i0, n, k, inv, cat, best_d, best_i, m):  # type: ignore[no-untyped-def]
    """Merge instructions ``i0 .. n - 1`` into the ``m`` nearest so far; return the new ``m``.

    ``best_d[:m], best_i[:m]`` hold the nearest of the instructions before
    ``i0`` (none: ``i0 = m = 0``), nearest first; afterwards the ``m <= k``
    nearest of the first ``n``. Ties in distance: the earlier instruction first,
    so the list is the first ``k`` of a stable sort by distance and its first
    ``j`` entries are the ``j`` nearest for every ``j <= k``. Rows with ``ds_o < 0``
    are skipped; the labels are not read otherwise, so the neighbours of a state
    change only with ``D_I``'s states (not its labels).
    """
    for i in range(i0, n):
        if ds_o[i] < 0:
            continue
        d2 = sq_distance(obs, ds_s[i], inv, cat)
        if m < k or d2 < best_d[m - 1]:
            j = m if m < k else k - 1
            # insertion: strictly nearer moves up, so earlier instructions win ties
            while j > 0 and best_d[j - 1] > d2:
                best_d[j] = best_d[j - 1]
                best_i[j] = best_i[j - 1]
                j -= 1
            best_d[j] = d2
            best_i[j] = i
            if m < k:
                m += 1
    return m


@numba.njit(cache=True)
def knn_vote(lab, idx, best_d, m, bw, post):  # type: ignore[no-untyped-def]
    """Return ``(predicted option, confidence)`` of the ``m`` neighbours; fill ``post``.

    Neighbour ``j`` (distance ``best_d[j]``, nearest first) votes for
    ``lab[idx[j]]``. With no neighbour: ``(-1, 0.0)`` and the uniform posterior.
    """
    n_cls = post.shape[0]
    for c in range(n_cls):
        post[c] = 1.0 / n_cls
    if m == 0:
        return -1, 0.0
    votes = np.zeros(n_cls, dtype=np.int64)
    wsum = 0.0
    for j in range(m):
        c = lab[idx[j]]
        votes[c] += 1
        w = np.exp(-best_d[j] / (2.0 * bw * bw))
        post[c] += w
        wsum += w
    for c in range(n_cls):
        post[c] /= 1.0 + wsum
    top = votes.max()
    pred = -1
    conf = 0.0
    for j in range(m):
        c = lab[idx[j]]
        if votes[c] == top:
            pred = c
            conf = np.inf if best_d[j] == 0.0 else 1.0 / best_d[j]
            break
    return pred, conf


@numba.njit(cache=True)
def knn_query(obs, ds_s, ds_o, n, k, inv, cat, bw, post, best_d, best_i):  # type: ignore[no-untyped-def]
    """Return ``(predicted option, confidence)`` from ``ds_s[:n], ds_o[:n]``; fill ``post``.

    ``post`` (length K) receives the calibrated class posterior; ``best_d`` and
    ``best_i`` (length >= k) are scratch. With no instruction: ``(-1, 0.0)``.
    """
    m = knn_neighbours(obs, ds_s, ds_o, 0, n, k, inv, cat, best_d, best_i, 0)
    return knn_vote(ds_o, best_i, best_d, m, bw, post)


@numba.njit(cache=True)
def knn_cached(kn, obs, key, ds_s, ds_o, n):  # type: ignore[no-untyped-def]
    """Return ``(prediction, confidence, posterior)``, cached per state key until ``n`` changes.

    ``kn`` is the tuple built by :meth:`KNNInstructionModel.kernel_state`.
    """
    inv, cat, par, pred_c, conf_c, post_c, ver, best_d, best_i = kn
    k, bw = int(par[0]), par[1]
    if pred_c.shape[0] > 1 and ver[key] == n:
        return pred_c[key], conf_c[key], post_c[key]
    slot = key if pred_c.shape[0] > 1 else 0
    p, c = knn_query(obs, ds_s, ds_o, n, k, inv, cat, bw, post_c[slot], best_d, best_i)
    pred_c[slot] = p
    conf_c[slot] = c
    ver[slot] = n
    return p, c, post_c[slot]


class KNNInstructionModel:
    """k-NN classifier of pi-instructions: state -> option, with the thesis's confidence.

    Parameters
    ----------
    k : int
        Neighbours (thesis: 3).
    categorical : sequence of str
        Features compared for equality (Transporter: ``shape``, ``in_arm``).
    ranges : mapping, optional
        Range of ordered features (default: number of values - 1).

    Examples
    --------
    >>> from domains.transporter import TransporterEnv
    >>> m = KNNInstructionModel(categorical=("shape", "in_arm"))
    >>> m = m.fit([[0, 3, 0, 0], [0, 4, 0, 0], [0, 5, 1, 0]], [0, 0, 1], TransporterEnv())
    >>> m.predict([0, 4, 1, 0]), round(m.confidence([0, 4, 1, 0]), 1)
    (0, 225.0)
    """

    def __init__(
        self,
        k: int = 3,
        categorical: Sequence[str] = (),
        ranges: Mapping[str, float] | None = None,
    ) -> None:
        self.k = k
        self.categorical = tuple(categorical)
        self.ranges = dict(ranges or {})

    def prepare(self, env: Any) -> KNNInstructionModel:
        """Build the metric and the per-state cache for ``env``'s features."""
        ok = isinstance(self.k, (int, np.integer)) and self.k >= 1
        check_param("k", "KNNInstructionModel", self.k, ok, "an int in the range [1, inf)")
        base = env.unwrapped
        space = base.feature_space
        self.inv_, self.cat_ = metric_arrays(space, self.categorical, self.ranges)
        self.n_classes_ = int(base.action_space.n)
        ordered = self.inv_[self.cat_ == 0]
        # bandwidth: one step of the finest ordered feature
        self.bandwidth_ = float(ordered.max()) if ordered.size else 1.0
        size = space.projection().size
        self._proj = space.projection()
        n_keys = size if size <= MAX_CACHE else 1
        self._kn = (
            self.inv_,
            self.cat_,
            np.array([float(self.k), self.bandwidth_]),
            np.full(n_keys, -1, dtype=np.int64),
            np.zeros(n_keys),
            np.zeros((n_keys, self.n_classes_)),
            np.full(n_keys, -1, dtype=np.int64),
            np.zeros(self.k),
            np.zeros(self.k, dtype=np.int64),
        )
        return self

    def kernel_state(self) -> tuple[np.ndarray, ...]:
        """Return the arrays :func:`knn_cached` reads (after :meth:`prepare`)."""
        return self._kn

    def fit(self, states: Any, options: Any, env: Any) -> KNNInstructionModel:
        """Store the instructions ``(states[i], options[i])`` (a k-NN only remembers)."""
        self.prepare(env)
        s = np.asarray(states, dtype=np.int64)
        o = np.asarray(options, dtype=np.int64)
        if s.ndim != 2 or s.shape[0] != o.shape[0]:
            raise MLNValueError(
                f"fit needs a 2-D array of states and one option per state; got shapes "
                f"{s.shape} and {o.shape}."
            )
        if o.size and (o.min() < 0 or o.max() >= self.n_classes_):
            raise MLNValueError(f"Options must be in the range [0, {self.n_classes_ - 1}].")
        self.states_, self.options_ = s, o
        self._kn[6][:] = -1  # invalidate the cache
        return self

    def _query(self, obs: Any) -> tuple[int, float, np.ndarray]:
        if not hasattr(self, "states_"):
            raise MLNValueError("This KNNInstructionModel is not fitted yet; call fit().")
        x = np.asarray(obs, dtype=np.int64)
        key = int(self._proj.key(x)) if self._kn[3].shape[0] > 1 else 0
        p, c, post = knn_cached(self._kn, x, key, self.states_, self.options_, len(self.options_))
        return int(p), float(c), post.copy()

    def predict(self, obs: Any) -> int:
        """Return the predicted option (-1 with no instructions)."""
        return self._query(obs)[0]

    def confidence(self, obs: Any) -> float:
        """Return the inverse squared distance to the nearest neighbour of the predicted class."""
        return self._query(obs)[1]

    def predict_proba(self, obs: Any) -> np.ndarray:
        """Return the calibrated class posterior (see the module docstring)."""
        return self._query(obs)[2]


__all__ = ["KNNInstructionModel", "knn_cached", "knn_query", "metric_arrays", "sq_distance"]
