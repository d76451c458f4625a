"""``bench/bench_scale.py`` names each generated model's folder by everything that
changes its network, so two runs of one size never overwrite each other."""

from __future__ import annotations

import importlib.util
import itertools
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "bench" / "bench_scale.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_scale", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # main() runs only as a script
    return module


def test_run_folders_differ_by_model_size_degree_and_transitivity():
    run_folder = _bench().run_folder
    runs = list(
        itertools.product(("smokers", "clubs", "er"), (465, 5750000), (3, 20, 106), (False, True))
    )
    names = {(m, n, d, t and m == "smokers"): run_folder(m, n, d, t) for m, n, d, t in runs}
    assert len(set(names.values())) == len(names)  # one folder per distinct network
    assert run_folder("clubs", 11500000, 106, False) == "clubs-11500000-d106"
    assert run_folder("smokers", 10, 4, True) == "smokers-10-d4-transitive"
    assert "/" not in "".join(names.values())
