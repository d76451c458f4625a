"""Experiments: specs, backends agreeing on the curves, resuming, references, plots, CLI."""

import json

import numpy as np
import pytest

from mlnlite.errors import MLNValueError
from mlnlite.instruct.experiments import (
    EXPERIMENTS,
    Experiment,
    LearnerSpec,
    get_experiment,
    plot,
    reference_line,
    run_experiment,
    summarize,
)


def small(name="transporter-smdpq", runs=3, episodes=40):
    return get_experiment(name).with_overrides(n_runs=runs, n_episodes=episodes)


def curves(out):
    with np.load(out / "curves.npz") as z:
        return {k: z[k] for k in z.files}


def assert_same_curves(a, b):
    ca, cb = curves(a), curves(b)
    assert ca.keys() == cb.keys()
    for k in ca:
        np.testing.assert_array_equal(ca[k], cb[k], err_msg=k)


def test_spec_round_trip_and_fingerprint():
    for exp in EXPERIMENTS.values():
        back = type(exp).from_dict(json.loads(json.dumps(exp.to_dict())))
        assert back == exp and back.fingerprint() == exp.fingerprint()
    exp = small()
    assert exp.with_overrides(n_runs=7).fingerprint() == exp.fingerprint()
    assert exp.with_overrides(n_episodes=41).fingerprint() != exp.fingerprint()
    # learners of one run meet the same world, runs differ
    two = Experiment("x", "sorter", (LearnerSpec("a"), LearnerSpec("b")), 5)
    assert two.seeds(0, 0)[0] == two.seeds(0, 1)[0] and two.seeds(0, 0)[1] != two.seeds(0, 1)[1]
    assert two.seeds(0, 0)[0] != two.seeds(1, 0)[0]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"domain": "chess"}, "'domain' parameter of Experiment 'x' must be one of"),
        ({"metric": "reward"}, "'metric' parameter"),
        (
            {"n_episodes": 0},
            r"'n_episodes' parameter of Experiment 'x' must be an int in the range \[1, inf\)",
        ),
        ({"learners": (LearnerSpec("a"), LearnerSpec("a"))}, "distinct labels"),
    ],
)
def test_spec_errors(kwargs, message):
    base = {"name": "x", "domain": "sorter", "learners": (LearnerSpec("a"),), "n_episodes": 5}
    with pytest.raises(MLNValueError, match=message):
        Experiment(**{**base, **kwargs})


def test_unknown_experiment_suggests_a_name():
    with pytest.raises(MLNValueError, match="Did you mean 'sorter-exp1-smdpq'"):
        get_experiment("sorter-exp1-smdp")


def test_local_pool_and_in_process_give_the_same_curves(tmp_path):
    exp = small("sorter-exp1-smdpq", runs=3, episodes=30)
    a = run_experiment(exp, tmp_path / "one", workers=1, progress=False)
    b = run_experiment(exp, tmp_path / "pool", workers=2, progress=False)
    assert_same_curves(a, b)
    c = curves(a)
    assert c["SMDP-Q/steps/mean"].shape == (30,) and int(c["SMDP-Q/n_runs"]) == 3
    assert (c["SMDP-Q/steps/mean"] >= 11).all()
    csv = (a / "curves.csv").read_text().splitlines()
    assert csv[0].startswith("episode,SMDP-Q:return:mean") and len(csv) == 31


def test_ray_and_local_backends_agree(tmp_path):
    ray = pytest.importorskip("ray", reason="the Ray backend is an optional extra (mlnlite[ray])")
    from domains.game import option_mdp_kwargs

    learners = (LearnerSpec("Q"), LearnerSpec("Q-eps0.2", epsilon=0.2))
    exp = Experiment(
        "g", "game", learners, 20, n_runs=2, env_kwargs=option_mdp_kwargs(size=3), metric="steps"
    )
    local = run_experiment(exp, tmp_path / "local", workers=1, progress=False)
    # Ray >= 2.x dropped local_mode: a one-CPU local instance stands in for a cluster.
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        remote = run_experiment(exp, tmp_path / "ray", backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert_same_curves(local, remote)


def test_resume_computes_only_missing_runs(tmp_path):
    out = tmp_path / "exp"
    run_experiment(small(runs=2), out, workers=1, progress=False)
    first = (out / "runs" / "L0_R000.npz").stat().st_mtime_ns
    (out / "runs" / "L0_R001.npz").unlink()  # as if interrupted
    run_experiment(small(runs=3), out, workers=1, progress=False)
    assert (out / "runs" / "L0_R000.npz").stat().st_mtime_ns == first
    assert_same_curves(
        out, run_experiment(small(runs=3), tmp_path / "fresh", workers=1, progress=False)
    )
    with pytest.raises(MLNValueError, match="holds results of a different experiment"):
        run_experiment(small(runs=3, episodes=41), out, workers=1, progress=False)


def test_reference_lines_are_the_exact_optima():
    assert reference_line(small("sorter-exp2-smdpq"))["value"] == 11.0
    t = reference_line(small("transporter-smdpq"))["value"]
    from domains.solvers import transporter_value_iteration

    assert t == pytest.approx(transporter_value_iteration().start_value)
    assert t < -40


def test_summary_and_plot(tmp_path):
    out = run_experiment(
        small("sorter-exp2-smdpq", runs=2, episodes=60), tmp_path / "s", workers=1, progress=False
    )
    (row,) = summarize(out)
    assert row["learner"] == "SMDP-Q" and row["optimum"] == 11.0 and row["final"] >= 11.0
    (png,) = plot(out)
    assert png == out / "plot.png" and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 10_000
    with pytest.raises(Exception, match="holds no finished experiment"):
        plot(tmp_path / "nothing")


def test_cli_run_and_plot(tmp_path, capsys, monkeypatch):
    import mlnlite.cli as cli

    # only this subcommand: the front door must not depend on other commands' modules here
    monkeypatch.setattr(cli, "COMMANDS", ("experiment",))
    out = tmp_path / "cli"
    args = ["experiment", "run", "sorter-exp2-smdpq", "--runs", "2", "--episodes", "25"]
    assert cli.main([*args, "--out", str(out), "--workers", "1", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert (
        "sorter-exp2-smdpq: 2 runs x 25 episodes" in text and "SMDP-Q" in text and "11.000" in text
    )
    assert (out / "plot.png").exists() and (out / "curves.csv").exists()
    before = (out / "plot.png").stat().st_mtime_ns
    assert cli.main(["experiment", "plot", str(out), "--output", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").exists()
    assert f"plot: {tmp_path / 'p.png'}" in capsys.readouterr().out
    assert (out / "plot.png").stat().st_mtime_ns == before  # --output: the folder's plot stays
    assert cli.main(["experiment", "list"]) == 0
    assert "game-dos-training" in capsys.readouterr().out
    assert cli.main(["experiment", "run", "nope", "--out", str(tmp_path / "x")]) == 1
    assert "Unknown experiment 'nope'" in capsys.readouterr().err
