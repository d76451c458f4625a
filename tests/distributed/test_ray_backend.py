"""The Ray backend gives the local backend's answers, and survives (or reports) a lost worker."""

from __future__ import annotations

import numpy as np
import pytest

from mlnlite.distributed.map import partitioned_map
from mlnlite.distributed.workers import WorkerLostError
from mlnlite.grounding.network import GroundNetwork


def grid(n: int, seed: int = 0) -> GroundNetwork:
    """An n x n grid of atoms with random couplings and fields (one component)."""
    rng = np.random.default_rng(seed)
    clauses = []
    for i in range(n):
        for j in range(n):
            a = i * n + j + 1
            for b in ([a + 1] if j + 1 < n else []) + ([a + n] if i + 1 < n else []):
                w = float(rng.uniform(0.2, 1.5))
                clauses += [([a, -b], w), ([-a, b], w)]
            clauses.append(([a if rng.random() < 0.5 else -a], float(rng.uniform(0.1, 1.0))))
    return GroundNetwork.from_clauses(n * n, clauses)


def test_ray_map_equals_the_local_run(local_ray) -> None:
    net = grid(12)
    kw = dict(max_part_atoms=20, seed=3, exact_parts=False, max_flips=5000)
    local = partitioned_map(net, backend="local", **kw)
    remote = partitioned_map(net, backend="ray", workers=2, **kw)
    np.testing.assert_array_equal(local.state, remote.state)
    assert remote.cost == local.cost == net.cost(remote.state)
    assert remote.stats["workers"] == 2 and remote.stats["bytes_per_round"] > 0


def test_a_killed_worker_is_replaced_and_the_answer_unchanged(local_ray) -> None:
    net = grid(10, seed=1)
    kw = dict(max_part_atoms=15, seed=1, exact_parts=False, max_flips=3000)
    ref = partitioned_map(net, backend="local", **kw)

    def kill(r: int, executor: object) -> None:
        if r == 1:
            local_ray.kill(executor.actors[0], no_restart=True)  # type: ignore[attr-defined]

    res = partitioned_map(net, backend="ray", workers=2, on_round=kill, **kw)
    np.testing.assert_array_equal(ref.state, res.state)
    assert not res.stats["partial"]


def test_a_worker_lost_beyond_its_restarts_stops_the_run(local_ray) -> None:
    net = grid(8, seed=2)

    def kill(r: int, executor: object) -> None:
        local_ray.kill(executor.actors[0], no_restart=True)  # type: ignore[attr-defined]

    with pytest.raises(WorkerLostError, match="died and was restarted 0 times"):
        partitioned_map(net, backend="ray", workers=2, max_part_atoms=16, on_round=kill,
                        max_restarts=0)


@pytest.mark.parametrize("sampler", ["gibbs", "mcsat"])
def test_ray_sampling_equals_the_local_run(local_ray, sampler: str) -> None:
    from mlnlite.distributed.gibbs import partitioned_gibbs

    net = grid(6)
    kw = dict(max_part_atoms=9, seed=2, chains=2, min_rounds=30, max_rounds=30,
              r_hat_target=0.0, sampler=sampler)
    local = partitioned_gibbs(net, backend="local", **kw)
    remote = partitioned_gibbs(net, backend="ray", workers=2, **kw)
    np.testing.assert_array_equal(local.probabilities, remote.probabilities)
    assert remote.stats["workers"] == 2


def test_ray_workers_learn_the_single_process_weights(local_ray) -> None:
    from pathlib import Path

    import mlnlite
    from mlnlite.distributed.learning import DistributedGenerativeLearner
    from mlnlite.io import read_db, read_mln
    from mlnlite.learning.learner import GenerativeLearner

    examples = Path(mlnlite.__file__).parent / "examples"
    mln = read_mln(examples / "smokers.mln")
    db = read_db(examples / "smokers.db", mln)
    one = GenerativeLearner().fit(mln, [db])
    ray_fit = DistributedGenerativeLearner(backend="ray", workers=2).fit(mln, [db])
    np.testing.assert_allclose(ray_fit.weights_, one.weights_, atol=1e-6)
    assert ray_fit.traffic_.tasks >= 2 * ray_fit.n_iter_


def _example(name: str) -> str:
    from pathlib import Path

    import mlnlite

    return str(Path(mlnlite.__file__).parent / "examples" / name)


def test_cli_infer_and_learnwts_on_ray(local_ray, tmp_path, capsys) -> None:
    from mlnlite.cli import main
    from mlnlite.io import read_db, read_mln
    from mlnlite.learning.learner import GenerativeLearner

    mln, db = _example("smokers.mln"), _example("smokers.db")
    out = tmp_path / "map.result"
    base = ["infer", "-i", mln, "-e", db, "-q", "Smokes,Cancer", "--backend", "ray",
            "--workers", "2"]
    assert main([*base, "-r", str(out), "-a"]) == 0
    err = capsys.readouterr().err
    assert "partitioned-walksat (ray)" in err and "not proved optimal" in err
    assert "round 1:" in err and "parts done" in err
    assert len(out.read_text().splitlines()) == 16
    out = tmp_path / "marg.result"
    assert main([*base, "-r", str(out), "-maxSteps", "200"]) == 0
    err = capsys.readouterr().err
    assert "partitioned-mcsat (ray): 200 samples per chain" in err
    assert main([*base, "-r", str(out), "-maxSteps", "200", "-p"]) == 0
    assert "partitioned-gibbs (ray): 200 samples per chain" in capsys.readouterr().err
    assert not out.read_text().startswith("// partial")
    # A network ground before: the time limit is all inference's, and ends the rounds.
    net = tmp_path / "smk.mlnnet"
    assert main(["ground", "-i", mln, "-e", db, "-q", "Smokes,Cancer", "--out", str(net)]) == 0
    out = tmp_path / "partial.result"
    assert main(["infer", "--network", str(net), "-r", str(out), "-a", "--backend", "ray",
                 "--time-limit", "0.001"]) == 0
    assert out.read_text().startswith("// partial: the time limit ended the rounds")
    assert "the time limit ended the search" in capsys.readouterr().err
    # learnwts -g on Ray writes the single-process weights.
    learned = tmp_path / "out.mln"
    assert main(["learnwts", "-i", mln, "-t", db, "-o", str(learned), "-g", "--backend", "ray",
                 "--workers", "2", "-q", "Smokes,Cancer"]) == 0
    one = GenerativeLearner(query_predicates=["Smokes", "Cancer"]).fit(read_mln(mln),
                                                                      [read_db(db, read_mln(mln))])
    def body(text: str) -> list[str]:
        return [ln for ln in text.splitlines() if not ln.startswith("//")]

    assert body(learned.read_text()) == body(one.to_mln())
    # learnwts -d on Ray writes the single-process file too (each database on a worker).
    disc = ["learnwts", "-i", mln, "-t", f"{db},{db}", "-multipleDatabases", "-d", "-ne",
            "Smokes", "-dNumIter", "5"]
    assert main([*disc, "-o", str(tmp_path / "d1.mln")]) == 0
    assert main([*disc, "-o", str(tmp_path / "d2.mln"), "--backend", "ray", "--workers",
                 "2"]) == 0
    assert body((tmp_path / "d2.mln").read_text()) == body((tmp_path / "d1.mln").read_text())


def test_a_time_limit_writes_a_partial_state(local_ray, tmp_path, capsys) -> None:
    from mlnlite.distributed.map import partitioned_map
    from mlnlite.inference.budget import Budget

    net = grid(12, seed=4)
    res = partitioned_map(net, backend="ray", workers=2, max_part_atoms=20,
                          budget=Budget(1e-9))
    assert res.stats["partial"] and res.stats["timed_out"] and not res.optimal
    assert res.cost == net.cost(res.state)


def test_a_round_sends_only_boundary_values_not_the_states(local_ray) -> None:
    """Chains stay on the workers: a round's bytes follow the cut, not the network's size."""
    from mlnlite.distributed.gibbs import partitioned_gibbs

    net = grid(16)
    chains = 2
    res = partitioned_gibbs(net, backend="ray", workers=2, max_part_atoms=64, seed=0,
                            chains=chains, min_rounds=4, max_rounds=4, burn_in_rounds=1,
                            r_hat_target=0.0)
    st = res.stats
    calls = st["parts"]
    # Out: the boundary values (a byte per atom and chain) and a few numbers per call;
    # back: at most as many exported values and one R-hat per call.
    bound = 2 * chains * st["boundary_atoms"] + 200 * calls
    assert st["bytes_per_round"] <= bound
    states = chains * net.n_atoms * 17  # what shipping states and count sums used to cost
    assert st["bytes_per_round"] < states / 4


@pytest.mark.parametrize(("kill_round", "sampler"), [(1, "gibbs"), (5, "gibbs"), (1, "mcsat"),
                                                     (5, "mcsat")])
def test_a_killed_worker_resumes_from_its_checkpoint_with_the_same_chains(
        local_ray, monkeypatch, kill_round: int, sampler: str) -> None:
    """A replacement restarts from the last checkpoint and replays the calls since."""
    import mlnlite.distributed.gibbs as gibbs

    monkeypatch.setattr(gibbs, "CHECKPOINT_ROUNDS", 3)
    net = grid(6, seed=3)
    kw = dict(max_part_atoms=9, seed=5, chains=2, min_rounds=6, max_rounds=6, burn_in_rounds=2,
              r_hat_target=0.0, sampler=sampler)
    ref = gibbs.partitioned_gibbs(net, backend="local", **kw)

    def kill(r: int, executor: object) -> None:
        if r == kill_round:
            local_ray.kill(executor.actors[1], no_restart=True)  # type: ignore[attr-defined]

    res = gibbs.partitioned_gibbs(net, backend="ray", workers=2, on_round=kill, **kw)
    np.testing.assert_array_equal(ref.probabilities, res.probabilities)
    np.testing.assert_array_equal(ref.r_hat, res.r_hat)
    assert not res.stats["partial"] and res.stats["checkpoints"] == 2  # after rounds 3 and 6


def test_parts_are_dealt_by_cost_longest_first_per_colour() -> None:
    from types import SimpleNamespace

    from mlnlite.distributed.workers import deal

    parts = [SimpleNamespace(cost=c, n_inner=1) for c in (5184, 3721, 784, 2401)]
    owner = deal(parts, 2)
    loads = [sum(p.cost for p, o in zip(parts, owner, strict=True) if o == w) for w in (0, 1)]
    assert sorted(loads) == [5968, 6122]  # the round-robin deal gave 4505 / 7585
    # Within each colour the parts are spread: two colours of two equal parts each.
    parts = [SimpleNamespace(cost=c, n_inner=1) for c in (10, 10, 1, 1)]
    owner = deal(parts, 2, colour=np.array([0, 1, 0, 1]))
    assert owner[0] != owner[2] and owner[1] != owner[3]
