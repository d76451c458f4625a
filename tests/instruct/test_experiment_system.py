"""One experiment system: one registry over every domain, one output layout, one plotting module."""

import csv
import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mlnlite.cli import main
from mlnlite.errors import MLNValueError
from mlnlite.instruct.experiments import EXPERIMENTS, get_experiment, plot, report, run_experiment
from mlnlite.instruct.experiments.catalog import INTERACTIVE, names
from mlnlite.instruct.experiments.palette import style
from mlnlite.instruct.experiments.spec import Experiment
from mlnlite.instruct.experiments.store import smooth


def test_one_registry_holds_every_domain():
    every = names()
    assert len(every) == len(set(every))
    for name in ("transporter-if", "game-if", "sorter-exp1-smdpq", "sorter-main", INTERACTIVE):
        assert name in every
    assert {e.domain for e in EXPERIMENTS.values()} == {"transporter", "game", "sorter"}


@pytest.mark.parametrize(
    ("typo", "meant"),
    [
        ("sorter-mian", "sorter-main"),
        ("transporter-smdq", "transporter-smdpq"),
        ("game-iff", "game-if"),
        ("sorter-if-robst", "sorter-if-robust"),
        ("sorter-interactiv", INTERACTIVE),
    ],
)
def test_one_suggestion_over_all_names(typo, meant, capsys):
    with pytest.raises(MLNValueError, match=f"Did you mean '{meant}'"):
        get_experiment(typo)
    assert main(["experiment", "run", typo, "--quiet"]) == 1
    assert f"Did you mean '{meant}'?" in capsys.readouterr().err


def test_list_names_every_experiment_once(capsys):
    assert main(["experiment", "list"]) == 0
    first = [ln.split()[0] for ln in capsys.readouterr().out.splitlines() if ln.strip()]
    assert first == names()


def _game(name="game-if", runs=2, episodes=200):
    data = get_experiment(name).with_overrides(n_runs=runs, n_episodes=episodes).to_dict()
    for ls in data["learners"]:
        if ls["controller"] == "game-dos":
            ls["controller_kwargs"] = {"train_episodes": 500}
    data["env_kwargs"] = {**data["env_kwargs"], "size": 4, "n_adversaries": 6}
    return Experiment.from_dict(data)


TINY = {
    "transporter": lambda: get_experiment("transporter-if").with_overrides(n_runs=2, n_episodes=30),
    "game": _game,
    "sorter-smdpq": lambda: get_experiment("sorter-exp1-smdpq").with_overrides(
        n_runs=2, n_episodes=25
    ),
    "sorter-mln": lambda: get_experiment("sorter-main").with_overrides(n_runs=2, n_episodes=12),
}
PLOTTED = {"transporter": "return", "game": "steps", "sorter-smdpq": "steps", "sorter-mln": "steps"}


@pytest.mark.parametrize("family", sorted(TINY))
def test_every_family_writes_the_one_layout(family, tmp_path):
    exp = TINY[family]()
    out = run_experiment(exp, tmp_path / family, workers=1, progress=False)
    labels = [s.label for s in exp.learners]
    n, n_ep, metric = exp.n_runs, exp.n_episodes, PLOTTED[family]
    cfg = json.loads((out / "config.json").read_text())
    assert {"experiment", "fingerprint", "reference"} <= cfg.keys()
    assert cfg["reference"] is None or np.isfinite(cfg["reference"]["value"])
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == sorted(f"L{j}_R{i:03d}.npz" for j in range(len(labels)) for i in range(n))
    curves = np.load(out / "curves.npz")
    with open(out / "curves.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == n_ep and [int(r["episode"]) for r in table] == list(range(1, n_ep + 1))
    for j, lab in enumerate(labels):
        assert int(curves[f"{lab}/n_runs"]) == n
        # the mean over runs, recomputed from the run files
        per_run = np.stack([np.load(out / "runs" / f"L{j}_R{i:03d}.npz")[metric] for i in range(n)])
        np.testing.assert_allclose(curves[f"{lab}/{metric}/mean"], per_run.mean(0), rtol=1e-6)
        np.testing.assert_allclose(curves[f"{lab}/{metric}/std"], per_run.std(0), rtol=1e-6)
        for k in ("smooth_mean", "smooth_std"):
            assert curves[f"{lab}/{metric}/{k}"].shape == (n_ep,)
        col = np.array([float(r[f"{lab}:{metric}:mean"]) for r in table])
        np.testing.assert_allclose(col, per_run.mean(0), rtol=1e-5)
        assert f"{lab}:{metric}:std" in table[0]
    files = plot(out)
    assert files[0] == out / "plot.png" and all(p.stat().st_size > 10_000 for p in files)
    text = report(out)
    assert all(lab in text for lab in labels)


def test_plot_output_writes_there_and_leaves_the_folders_plots(tmp_path, capsys):
    out = run_experiment(TINY["sorter-mln"](), tmp_path / "m", workers=1, progress=False)
    folder = plot(out)
    assert [p.name for p in folder] == ["plot.png", "sources.png"]
    before = {p: p.stat().st_mtime_ns for p in folder}
    dest = tmp_path / "figs" / "main.png"
    assert main(["experiment", "plot", str(out), "--output", str(dest)]) == 0
    printed = capsys.readouterr().out
    for p in (dest, dest.with_name("main-sources.png")):
        assert p.stat().st_size > 10_000 and f"plot: {p}" in printed
    assert {p: p.stat().st_mtime_ns for p in folder} == before
    assert main(["experiment", "plot", str(tmp_path / "none")]) == 1
    assert "holds no finished experiment" in capsys.readouterr().err


def test_one_style_per_learner_everywhere_and_distinct_within_a_figure():
    for exp in EXPERIMENTS.values():
        looks = [(style(s.label)["color"], style(s.label)["ls"]) for s in exp.learners]
        assert len(set(looks)) == len(looks), exp.name
    assert style("IF (Pi+Phi+Q)") == style("IF") == style("IF z=0.1")  # the default IF
    assert style("SMDP-Q") != style("IF")


@settings(max_examples=40, deadline=None)
@given(
    arrays(np.float64, st.tuples(st.integers(1, 3), st.integers(1, 30)),
           elements=st.floats(-1e3, 1e3)),
    st.integers(1, 40),
)  # fmt: skip
def test_smooth_is_the_trailing_mean(x, w):
    got = smooth(x, w)
    want = np.array([[row[max(0, t - w + 1) : t + 1].mean() for t in range(len(row))] for row in x])
    np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_allclose(smooth(x.T, w, axis=0), want.T, atol=1e-9)


def test_an_experiment_of_another_kind_is_refused_in_its_directory(tmp_path):
    out = run_experiment(TINY["sorter-smdpq"](), tmp_path / "d", workers=1, progress=False)
    other = dataclasses.replace(TINY["sorter-mln"]())
    with pytest.raises(MLNValueError, match="different experiment"):
        run_experiment(other, out, workers=1, progress=False)


def _straight(line) -> bool:
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    return len(x) == 2 and (x[0] == x[1] or y[0] == y[1])


@pytest.mark.parametrize("family", ["transporter", "game", "sorter-mln"])
def test_figures_read_at_a_glance(family, tmp_path, monkeypatch):
    """Linear axes, every line in a legend, optimum behind the curves, legends off the axes."""
    from mlnlite.instruct.experiments import plotting

    out = run_experiment(TINY[family](), tmp_path / family, workers=1, progress=False)
    problems: list[str] = []
    real_save = plotting._save

    def check(fig, dest):
        fig.canvas.draw()  # lay out, so the legends' boxes are final
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()]
        texts = {t.get_text() for lg in legends for t in lg.texts}
        for ax in fig.axes:
            if ax.get_yscale() != "linear":
                problems.append(f"{dest.name}: {ax.get_yscale()} y axis")
            refs = [ln for ln in ax.lines if _straight(ln)]  # axhline / axvline
            curves = [ln for ln in ax.lines if not _straight(ln)]
            named = [ln.get_label() for ln in curves + refs if not ln.get_label().startswith("_")]
            problems.extend(f"{dest.name}: {n!r} not in a legend" for n in named if n not in texts)
            if curves and refs and max(r.get_zorder() for r in refs) >= min(
                c.get_zorder() for c in curves
            ):
                problems.append(f"{dest.name}: a reference line above a curve")
            for lg in legends:
                if ax.get_window_extent().overlaps(lg.get_window_extent()):
                    problems.append(f"{dest.name}: a legend covers the axes")
        return real_save(fig, dest)

    monkeypatch.setattr(plotting, "_save", check)
    assert plot(out)
    assert problems == []


def _headlines_module():
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "bench" / "bench_headlines.py"
    spec = importlib.util.spec_from_file_location("bench_headlines", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_headlines"] = mod  # its dataclass looks its module up there
    spec.loader.exec_module(mod)
    return mod


def test_the_headline_harness_covers_every_experiment_and_its_interval():
    from scipy import stats

    h = _headlines_module()
    covered = {x.experiment for x in h.HEADLINES} | set(h.UNRECORDED)
    assert covered == set(EXPERIMENTS)
    for x in h.HEADLINES:
        assert x.learner in [s.label for s in get_experiment(x.experiment).learners], x
        assert x.stat in h.STATS and 0 <= x.window[0] < x.window[1] <= 1
    v = np.array([1.0, 2.0, 4.0, 7.0])
    mean, half = h.interval(v)
    lo, hi = stats.t.interval(0.95, len(v) - 1, loc=v.mean(), scale=stats.sem(v))
    assert mean == pytest.approx(v.mean()) and half == pytest.approx((hi - lo) / 2)


def test_the_harness_runs_only_the_headline_learners_into_the_same_files(tmp_path):
    h = _headlines_module()
    exp = get_experiment("transporter-if").with_overrides(n_runs=2, n_episodes=30)
    labels = [s.label for s in exp.learners]
    part, full = tmp_path / "part", tmp_path / "full"
    h.run_learners(exp, part, ["IF z=0.1", "SMDP-Q"], workers=1)
    saved = sorted(p.name for p in (part / "runs").glob("*.npz"))
    want = [labels.index("SMDP-Q"), labels.index("IF z=0.1")]
    assert saved == [f"L{j}_R{i:03d}.npz" for j in sorted(want) for i in range(2)]
    h.run_experiment(exp, full, workers=1, progress=False)
    for name in saved:
        with np.load(part / "runs" / name) as a, np.load(full / "runs" / name) as b:
            assert set(a.files) == set(b.files)
            for k in a.files:
                np.testing.assert_array_equal(a[k], b[k], err_msg=f"{name} {k}")
