"""Convergence diagnostics for binary samples (Gelman and Rubin 1992; split R-hat)."""

from __future__ import annotations

import numpy as np


def r_hat(means: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Return the potential scale reduction per atom from per-sequence means of 0/1 samples.

    Parameters
    ----------
    means : numpy.ndarray
        ``[m, n_atoms]``: fraction of samples in which each atom was true, per
        sequence (a chain or half a chain, as in split R-hat).
    counts : numpy.ndarray
        ``[m]``: samples per sequence.

    Returns
    -------
    numpy.ndarray
        R-hat per atom; ``inf`` where sequences are constant but disagree; ``nan``
        where every sample had the same value, or with fewer than two sequences.
    """
    means = np.asarray(means, dtype=float)
    counts = np.asarray(counts, dtype=float)
    keep = counts >= 2
    means, counts = means[keep], counts[keep]
    if len(counts) < 2:
        return np.full(means.shape[1] if means.ndim == 2 else 0, np.nan)
    n = float(counts.min())
    # Variance of 0/1 samples follows from their mean.
    within = (counts / (counts - 1))[:, None] * means * (1.0 - means)
    w = within.mean(axis=0)
    b_over_n = means.var(axis=0, ddof=1)
    var_plus = (n - 1.0) / n * w + b_over_n
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.sqrt(var_plus / w)
    # Sequences that never vary but disagree have not mixed at all.
    out[w <= 0] = np.where(b_over_n[w <= 0] > 0, np.inf, np.nan)
    return out
