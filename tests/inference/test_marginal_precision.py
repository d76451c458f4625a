"""The default marginals are precise: within 0.02 of exact enumeration for every seed.

The defaults (split R-hat < 1.01, ESS >= 400, MCSE <= 0.005; see
:mod:`mlnlite.inference.marginal.chains`) are checked against exact marginals
on 30 random small networks, one seed each, and the issue's 2-atom model over
five seeds; the summary reports the precision reached. The diagnostics
themselves are checked against closed forms on independent draws.
"""

from __future__ import annotations

import numpy as np
import pytest

from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference import marginals
from mlnlite.inference.marginal.chains import MAX_BATCHES, _merge, precision
from mlnlite.io import parse_mln


def _random_network(seed: int) -> GroundNetwork:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 5))
    clauses = []
    for _ in range(int(rng.integers(1, 5))):
        k = int(rng.integers(1, min(3, n) + 1))
        atoms = rng.choice(n, size=k, replace=False)
        lits = [int(a + 1) * (1 if rng.random() < 0.5 else -1) for a in atoms]
        clauses.append((lits, round(float(rng.uniform(-2.0, 2.0)), 3)))
    return GroundNetwork.from_clauses(n, clauses)


@pytest.mark.parametrize("seed", range(30))
def test_default_marginals_within_002_of_exact(seed):
    net = _random_network(seed)
    exact = marginals(net, "exact").probabilities
    got = marginals(net, "mcsat", seed=seed)
    assert got.stats["stop_reason"] == "converged", got.stats
    assert np.abs(got.probabilities - exact).max() <= 0.02
    if got.stats["ess_min"] is not None:
        assert got.stats["ess_min"] >= 400 and got.stats["mcse_max"] <= 0.005
        assert got.stats["r_hat_max"] < 1.01


def test_the_issues_two_atom_model_for_five_seeds():
    from mlnlite.grounding import ground

    mln = parse_mln("t = {A}\nP(t)\nQ(t)\n1 P(x) => Q(x)\n")
    net = ground(mln, None, "P,Q")
    exact = marginals(net, "exact").probabilities
    for seed in range(5):
        got = marginals(net, "mcsat", seed=seed)
        assert np.abs(got.probabilities - exact).max() <= 0.02, seed


def test_batch_means_ess_of_independent_draws_is_about_n():
    rng = np.random.default_rng(0)
    m, k, b, n = 4, 32, 200, 3
    p = np.array([0.5, 0.2, 0.05])
    draws = rng.random((m, k, b, n)) < p
    sums = draws.sum(axis=2).astype(np.float32)
    sizes = np.full((m, k), b)
    rh, ess, mcse = precision(sums, sizes, [k] * m)
    total = m * k * b
    # Independent draws: ESS near N (batch-variance noise about 1/sqrt(K/2)), R-hat near 1.
    assert np.all(ess > 0.7 * total) and np.all(ess <= total)
    np.testing.assert_allclose(mcse, np.sqrt(p * (1 - p) / ess), rtol=0.05)
    assert np.all(rh < 1.01)


def test_batch_means_see_autocorrelation():
    # A sticky two-state chain (stay with probability 0.99): ESS = N (1 - 0.98) / (1 + 0.98).
    rng = np.random.default_rng(1)
    m, k, b = 4, 32, 2000
    x = np.zeros((m, k * b), bool)
    for i in range(m):
        state = rng.random() < 0.5
        flips = rng.random(k * b) < 0.01
        for t in range(k * b):
            state ^= flips[t]
            x[i, t] = state
    sums = x.reshape(m, k, b).sum(axis=2)[..., None].astype(np.float32)
    sizes = np.full((m, k), b)
    _, ess, _ = precision(sums, sizes, [k] * m)
    want = m * k * b * 0.02 / 1.98
    assert 0.5 * want < ess[0] < 2.0 * want


def test_merging_batches_keeps_the_counts():
    sums = np.arange(2 * MAX_BATCHES * 2, dtype=np.float32).reshape(2, MAX_BATCHES, 2)
    sizes = np.full((2, MAX_BATCHES), 3)
    before = sums.sum(axis=(0, 1)).copy()
    filled = [MAX_BATCHES, MAX_BATCHES - 1]
    sums[1, MAX_BATCHES - 1] = 0
    sizes[1, MAX_BATCHES - 1] = 0
    before = sums.sum(axis=(0, 1)).copy()
    n_before = sizes.sum()
    _merge(sums, sizes, filled)
    assert filled == [MAX_BATCHES // 2, MAX_BATCHES // 2]
    np.testing.assert_array_equal(sums.sum(axis=(0, 1)), before)
    assert sizes.sum() == n_before


def test_summary_states_the_precision(tmp_path, capsys):
    from mlnlite.cli import main

    m = tmp_path / "m.mln"
    m.write_text("t = {A}\nP(t)\nQ(t)\n1 P(x) => Q(x)\n")
    out = tmp_path / "o.result"
    # -ms: MC-SAT asked for (without it a network this small is answered exactly)
    assert main(["infer", "-i", str(m), "-r", str(out), "-q", "P,Q", "-ms"]) == 0
    err = capsys.readouterr().err
    assert "max R-hat" in err and "min ESS" in err and "max MCSE" in err
