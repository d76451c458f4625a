"""Issue 25 item 17: a pickled ``curves.npz`` given to ``experiment plot`` is refused cleanly."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from mlnlite.cli import main
from mlnlite.errors import MLNFileError
from mlnlite.instruct.experiments.npz import load_npz


def _object_npz(path):
    np.savez(path, curves=np.array([{"a": 1}, None], dtype=object))


def _pickle_named_npz(path):
    path.write_bytes(pickle.dumps({"n_runs": 3}))


def _not_a_zip(path):
    path.write_bytes(b"PK\x03\x04 truncated")


@pytest.mark.parametrize("make, said", [(_object_npz, "pickled"), (_pickle_named_npz, "pickled"),
                                        (_not_a_zip, "")])  # fmt: skip
@pytest.mark.parametrize("kind", ["game", "sorter"])
def test_experiment_plot_refuses_a_bad_npz(tmp_path, capsys, make, said, kind):
    if kind == "sorter":
        from mlnlite.instruct.sorter.experiments import EXPERIMENTS, get_experiment

        cfg = {"experiment": get_experiment(next(iter(EXPERIMENTS))).to_dict()}
    else:
        cfg = {"experiment": {}}
    (tmp_path / "config.json").write_text(json.dumps(cfg))
    make(tmp_path / "curves.npz")
    status = main(["experiment", "plot", str(tmp_path)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert status == 1, err
    assert "curves.npz" in err and said in err


def test_load_npz_reads_plain_arrays_and_refuses_objects(tmp_path):
    np.savez(tmp_path / "ok.npz", a=np.arange(3), b=np.ones(2))
    got = load_npz(tmp_path / "ok.npz")
    assert sorted(got) == ["a", "b"] and got["a"].tolist() == [0, 1, 2]
    _object_npz(tmp_path / "bad.npz")
    with pytest.raises(MLNFileError, match="pickled"):
        load_npz(tmp_path / "bad.npz")
