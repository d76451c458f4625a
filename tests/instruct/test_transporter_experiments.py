"""Short seeded versions of every Transporter instruction experiment, and its CLI table."""

import numpy as np
import pytest

from mlnlite.instruct.experiments import (
    EXPERIMENTS,
    convergence_episode,
    get_experiment,
    reference_line,
    run_experiment,
    summarize,
)

NAMES = sorted(n for n in EXPERIMENTS if n.startswith("transporter-") and n != "transporter-smdpq")


def test_every_curve_family_is_shipped():
    assert set(NAMES) == {
        "transporter-if",
        "transporter-peers",
        "transporter-noisy",
        "transporter-oblivious",
        "transporter-calibrated",
        "transporter-checked",
        "transporter-ask",
        "transporter-confidence",
        "transporter-human",
    }


@pytest.mark.parametrize("name", NAMES)
def test_short_seeded_experiment(name, tmp_path):
    exp = get_experiment(name).with_overrides(n_runs=2, n_episodes=60)
    out = run_experiment(exp, tmp_path / name, workers=1, progress=False)
    rows = summarize(out)
    assert [r["learner"] for r in rows] == [ls.label for ls in exp.learners]
    for r, spec in zip(rows, exp.learners, strict=True):
        assert r["band"] > 0 and r["target"] < r["optimum"] < 0
        assert r["converged_at"] is None or 1 <= r["converged_at"] <= 60
        assert r["auc"] < 0 and np.isfinite(r["regret"])
        # only learners with an instructor get instructions (the cut-off is at 1000)
        assert (r["instructions"] > 0) == (spec.instructor is not None)
    # the tested average's noise, recomputed from the run files (after episode 59 here)
    from mlnlite.instruct.experiments.store import load_runs

    for j, r in enumerate(rows[:2]):
        x = np.stack([run["return"] for run in load_runs(out, j, 2)]).astype(np.float64)
        assert r["late_mean"] == pytest.approx(x[:, 59:].mean())
        assert r["window_sd"] == pytest.approx(np.sqrt(x[:, 59:].var(axis=0).mean() / 200))


def test_against_thesis_names_the_noise_or_the_late_entry():
    from mlnlite.instruct.experiments.reports import _against_thesis

    base = {"learner": "IF x", "target": -60.0, "band": 1.4, "final": -60.2,
            "converged_at": None, "n_runs": 50, "window_sd": 0.35}  # fmt: skip
    (inside,) = _against_thesis([{**base, "late_mean": -60.3}])
    assert "3.1 standard deviations" in inside and "66%" in inside
    (late,) = _against_thesis([{**base, "late_mean": -61.9}])
    assert "enters the band late" in late and "-61.90" in late and "-61.40" in late
    (ok,) = _against_thesis([{**base, "late_mean": -60.1, "converged_at": 1500}])
    assert "as the thesis's IF" in ok


def test_band_is_narrower_than_the_gap_to_the_best_single_option():
    ref = reference_line(get_experiment("transporter-if"))
    gap = ref["explore_value"] - ref["single_option_value"]
    assert ref["value"] == pytest.approx(-58.253, abs=1e-3)
    assert ref["explore_value"] == pytest.approx(-59.870, abs=1e-3)
    assert ref["single_option_value"] == pytest.approx(-63.965, abs=1e-3)
    assert ref["band"] == pytest.approx(gap / 3) and ref["band"] < gap


def test_convergence_episode_definition():
    target, band = -60.0, 1.0
    curve = np.full(1000, -60.0)
    assert convergence_episode(curve, target, band) == 1
    curve[:300] = -80.0
    # the window ending at index i holds 399 - i values of -80: within 1 from i = 394
    assert convergence_episode(curve, target, band) == 395
    curve[-1] = -200.0  # outside at the end: never converged
    assert convergence_episode(curve, target, band) is None
    curve[-1] = -60.0
    curve[800:850] = -80.0  # inside only for the last 56 episodes (< 10%): not converged
    assert convergence_episode(curve, target, band) is None
    assert convergence_episode(curve, target, band, min_tail=0.04) == 945


def test_cli_prints_the_convergence_table(tmp_path, capsys, monkeypatch):
    import mlnlite.cli as cli

    monkeypatch.setattr(cli, "COMMANDS", ("experiment",))
    args = ["experiment", "run", "transporter-ask", "--runs", "2", "--episodes", "30"]
    assert cli.main([*args, "--out", str(tmp_path / "a"), "--workers", "1", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "converged at" in text and "IF asks for help" in text and "-59.870" in text
