"""The README's first command (the main job) at its smallest setting."""

from pathlib import Path

from mlnlite.cli import main


def test_main_job_prints_its_table_and_saves_its_plot(tmp_path, capsys):
    out = tmp_path / "main"
    code = main(
        ["experiment", "run", "sorter-main", "--runs", "2", "--episodes", "220", "--workers", "1",
         "--out", str(out), "--quiet"]
    )
    text = capsys.readouterr().out
    assert code == 0
    assert "IF (Pi+Phi+Q)" in text and "SMDP-Q" in text and "optimum" in text
    assert "pi-MLN" in text and "Q-learner" in text  # which model chose how often
    assert "-15.5892" in text  # the learned clauses beside thesis table 4.2
    assert f"plot: {out / 'plot.png'}" in text and Path(out / "plot.png").stat().st_size > 0
    rows = [ln.split() for ln in text.splitlines() if ln.startswith(("IF (Pi+Phi+Q)", "SMDP-Q "))]
    assert float(rows[0][-1]) < float(rows[1][-1])  # IF ends closer to the optimum


def test_experiment_list_names_the_sorter_experiments(capsys):
    assert main(["experiment", "list"]) == 0
    text = capsys.readouterr().out
    for name in ("sorter-main", "sorter-if-exp1", "sorter-if-exp2", "sorter-interactive"):
        assert name in text


def test_models_templates_runs_the_hand_written_clauses(tmp_path, capsys):
    out = tmp_path / "tmpl"
    code = main(["experiment", "run", "sorter-main", "--runs", "1", "--episodes", "8",
                 "--workers", "1", "--out", str(out), "--quiet", "--no-plot",
                 "--models", "templates"])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0
    assert "hand-written templates" in text and "structure learning" not in text
    assert (out / "clauses.tsv").exists() and not list(out.glob("clauses-L*.tsv"))


def test_models_is_refused_for_an_experiment_without_mlns(capsys):
    code = main(["experiment", "run", "transporter-if", "--models", "templates"])
    assert code == 1
    assert "--models is for the Sorter" in capsys.readouterr().err
