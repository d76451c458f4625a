"""Short seeded versions of the Sorter IF experiments, resumability, the interactive mode."""

import json
from dataclasses import replace

import numpy as np
import pytest

from mlnlite.errors import MLNValueError
from mlnlite.instruct.experiments import plot
from mlnlite.instruct.sorter.experiments import (
    EXPERIMENTS,
    IFExperiment,
    IFLearnerSpec,
    aggregate,
    block_table,
    clause_table,
    get_experiment,
    run_experiment,
)
from mlnlite.instruct.sorter.interactive import interactive_session


def test_experiments_round_trip_through_json():
    for exp in EXPERIMENTS.values():
        again = IFExperiment.from_dict(json.loads(json.dumps(exp.to_dict())))
        assert again == exp and again.fingerprint() == exp.fingerprint()
    with pytest.raises(MLNValueError, match="Unknown"):
        get_experiment("sorter-exp3")


def test_experiment_2_short_interpretations_and_fig_4_5(tmp_path):
    # random starts from 3 colours (fewer colour patterns to compile than the default 4)
    exp = replace(
        get_experiment("sorter-if-exp2"),
        env_kwargs={"random_start": True, "draw_colors": 3},
        learners=(
            IFLearnerSpec("Pi+Q", models=("pi",)),
            IFLearnerSpec("Phi+Q", models=("phi",)),
            IFLearnerSpec("Pi+Phi+Q"),
            IFLearnerSpec("SMDP-Q", models=()),
        ),
    ).with_overrides(n_runs=2, n_episodes=300)
    out = run_experiment(exp, tmp_path / "e2", workers=1, progress=False)
    c = np.load(out / "curves.npz")
    last = {s.label: c[f"{s.label}/steps/mean"][-100:].mean() for s in exp.learners}
    assert last["Pi+Phi+Q"] < 12.5 and last["SMDP-Q"] > last["Pi+Phi+Q"] + 10
    src = c["Pi+Phi+Q/sources/mean"][6:].mean(0)
    assert src[1] > 0.3 and src[2] > 0.0  # both interpretations are chosen somewhere
    assert c["Pi+Q/sources/mean"][6:, 2].sum() == 0  # Pi+Q has no Phi model
    text = block_table(out)
    assert "Pi+Phi+Q" in text and "optimum" in text and "Phi-MLN" in text
    assert "-15.5892" in clause_table(out)
    p1, p2 = plot(out)
    assert p1.stat().st_size > 10_000 and p2.stat().st_size > 10_000


def test_runs_resume_and_another_experiment_is_refused(tmp_path):
    exp = get_experiment("sorter-main").with_overrides(n_runs=2, n_episodes=30)
    out = run_experiment(exp, tmp_path / "m", workers=1, progress=False)
    before = (out / "runs" / "L0_R000.npz").stat().st_mtime_ns
    run_experiment(exp.with_overrides(n_runs=3), out, workers=1, progress=False)
    assert (out / "runs" / "L0_R000.npz").stat().st_mtime_ns == before
    assert (out / "runs" / "L1_R002.npz").exists()
    assert int(aggregate(out)["SMDP-Q/n_runs"]) == 3
    with pytest.raises(MLNValueError, match="different experiment"):
        run_experiment(exp.with_overrides(n_episodes=31), out, workers=1, progress=False)


def test_interactive_session_learns_from_what_the_person_points_at():
    said = []
    # the person points well for a few states, asks for help once, then lets 'auto' finish
    replies = iter(["O1", "?", "B3", "nonsense", "auto"] + ["auto"] * 100)
    res = interactive_session(
        lambda prompt: next(replies), said.append, n_train=2, n_episodes=60, random_start=False
    )
    text = "\n".join(said)
    assert "Point at an entity" in text and "-> Pickup" in text
    assert res["final_steps"] < 13
    assert len(res["learner"].instructions_) == 22


def test_a_directory_of_the_earlier_layout_resumes(tmp_path):
    # The earlier layout was written by template-model experiments.
    exp = get_experiment("sorter-main").with_models("templates")
    exp = exp.with_overrides(n_runs=2, n_episodes=12)
    out = run_experiment(exp, tmp_path / "old", workers=1, progress=False)
    want = dict(np.load(out / "curves.npz"))
    for i in range(2):  # what an earlier version wrote: one file per run, every learner
        merged = {}
        for j in range(2):
            path = out / "runs" / f"L{j}_R{i:03d}.npz"
            for k, v in np.load(path).items():
                merged[k if k.startswith("clauses/") else f"L{j}/{k}"] = v
            path.unlink()
        np.savez(out / "runs" / f"R{i:03d}.npz", **merged)
    run_experiment(exp, out, workers=1, progress=False)
    assert sorted(p.name for p in (out / "runs").iterdir()) == [
        "L0_R000.npz", "L0_R001.npz", "L1_R000.npz", "L1_R001.npz"
    ]
    again = np.load(out / "curves.npz")
    for k, v in want.items():
        np.testing.assert_array_equal(again[k], v, err_msg=k)
    assert (out / "clauses.tsv").exists()
