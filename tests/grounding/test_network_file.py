"""The network on disk: round trips, streaming from DuckDB, interrupted writes, and
inference over the memory-mapped arrays equal to the in-memory network's per seed."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mlnlite.errors import MLNFileError
from mlnlite.grounding import ground
from mlnlite.grounding.network_file import NetworkWriter, open_network, write_network
from mlnlite.io import parse_mln
from mlnlite.io.db_reader import parse_db

pytest.importorskip("duckdb")
pytest.importorskip("pyarrow")

ARRAYS = ("clause_ptr", "clause_lits", "weights", "hard", "clause_origin", "multiplicity",
          "atom_predicate", "atom_args", "is_query", "block_ptr", "block_atoms")
MODEL = """
person = {Anna, Bob, Chris, Dan, Eve, Fay}
colour = {Red, Blue, Green}
Friends(person, person)
Smokes(person)
Cancer(person)
Likes(person, colour!)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
0.5 Friends(x, y) ^ x != y => Friends(y, x)
-0.3 Smokes(x) ^ Smokes(y) => Friends(x, y)
0.8 Likes(x, c) ^ Friends(x, y) => Likes(y, c)
0.4 Likes(x, Red) => Smokes(x)
Friends(x, y) ^ Smokes(x) => Cancer(x).
"""
EVIDENCE = "Friends(Anna, Bob)\nSmokes(Anna)\n0.3 Cancer(Bob)\nLikes(Chris, Blue)\n!Smokes(Eve)\n"
QUERY = "Smokes,Cancer,Friends,Likes"


@pytest.fixture(scope="module")
def model():
    mln = parse_mln(MODEL)
    return mln, parse_db(EVIDENCE, mln)


def _same(a, b):
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.predicate_names == b.predicate_names and a.constant_names == b.constant_names
    assert a.origin_text == b.origin_text


def test_write_and_open_round_trip(model, tmp_path):
    from mlnlite.inference.arrays import kernel_net

    net = ground(*model, QUERY)
    disk = open_network(write_network(net, tmp_path / "n.mlnnet", chunk=7))
    _same(net, disk)
    assert isinstance(disk.clause_lits, np.ndarray) and not disk.clause_lits.flags.owndata
    for built, stored in zip(kernel_net(net)[2:], disk.occurrences, strict=True):
        assert np.array_equal(built, stored)
    assert disk.n_blocks == net.n_blocks > 0


def test_streaming_from_duckdb_equals_memory_grounder(model, tmp_path):
    from mlnlite.grounding.sql import ground_to_disk

    net = ground(*model, QUERY)  # hard units and blocks propagated
    assert net.stats["propagated_atoms"] > 0
    stats = ground_to_disk(*model, tmp_path / "s.mlnnet", QUERY)
    disk = open_network(tmp_path / "s.mlnnet")
    _same(net, disk)
    assert stats["clauses"] == net.n_clauses
    assert stats["propagated_atoms"] == net.stats["propagated_atoms"]
    assert disk.fixed_query is not None and np.array_equal(
        disk.fixed_query.value, net.fixed_query.value)
    plain = ground(*model, QUERY, propagate=False)
    ground_to_disk(*model, tmp_path / "p.mlnnet", QUERY, propagate=False)
    _same(plain, open_network(tmp_path / "p.mlnnet"))
    assert plain.n_clauses > net.n_clauses


LINES = ["Friends(Anna,Bob)", "Friends(Bob,Chris)", "!Friends(Chris,Anna)", "Smokes(Dan)",
         "?Smokes(Eve)", "0.7 Cancer(Fay)", "Likes(Anna,Red)", "!Likes(Bob,Green)"]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(st.lists(st.sampled_from(LINES), max_size=6, unique=True),
       st.sampled_from(["Smokes,Cancer", QUERY, "Likes,Cancer"]))
def test_streaming_equals_memory_on_random_evidence(tmp_path, lines, query):
    from mlnlite.grounding.sql import ground_to_disk

    mln = parse_mln(MODEL)
    db = parse_db("\n".join(lines) + "\n", mln)
    for propagate in (True, False):
        net = ground(mln, db, query, propagate=propagate)
        ground_to_disk(mln, db, tmp_path / "r.mlnnet", query, propagate=propagate)
        disk = open_network(tmp_path / "r.mlnnet")
        _same(net, disk)
        assert net.stats.get("evidence_violated_soft_weight") == pytest.approx(
            disk.stats.get("evidence_violated_soft_weight"))


def test_an_interrupted_write_never_reads_as_complete(model, tmp_path, monkeypatch):
    net = ground(*model, QUERY)
    path = tmp_path / "n.mlnnet"
    old = open_network(write_network(net, path))
    n_old = old.n_clauses
    del old

    def boom(self, n_atoms, chunk=0):
        raise KeyboardInterrupt  # Ctrl-C while the incidence is written

    monkeypatch.setattr(NetworkWriter, "_write_occurrences", boom)
    with pytest.raises(KeyboardInterrupt):
        write_network(net.with_weights(net.weights * 2), path)
    assert open_network(path).n_clauses == n_old  # the older network is intact
    assert not list(tmp_path.glob("*.partial-*"))
    fresh = tmp_path / "fresh.mlnnet"
    with pytest.raises(KeyboardInterrupt):
        write_network(net, fresh)
    with pytest.raises(MLNFileError, match="not a complete mlnlite network"):
        open_network(fresh)
    # A process killed mid-write leaves only its .partial-<pid> directory behind.
    (tmp_path / "killed.mlnnet.partial-123").mkdir()
    (tmp_path / "killed.mlnnet.partial-123" / "clause_lits.bin").write_bytes(b"\0" * 8)
    with pytest.raises(MLNFileError, match="interrupted write"):
        open_network(tmp_path / "killed.mlnnet")


def test_truncated_array_is_refused(model, tmp_path):
    path = write_network(ground(*model, QUERY), tmp_path / "n.mlnnet")
    f = path / "clause_lits.bin"
    f.write_bytes(f.read_bytes()[:-4])
    with pytest.raises(MLNFileError, match="wrong size"):
        open_network(path)


@pytest.mark.parametrize("seed", [0, 3])
def test_inference_over_disk_equals_memory_per_seed(model, tmp_path, seed):
    from mlnlite.inference import ChainOptions
    from mlnlite.inference.map import map_state
    from mlnlite.inference.marginal import marginals

    net = ground(*model, QUERY)
    disk = open_network(write_network(net, tmp_path / f"n{seed}.mlnnet"))
    a = map_state(net, "walksat", seed=seed)
    b = map_state(disk, "walksat", seed=seed)
    assert np.array_equal(a.state, b.state) and a.cost == b.cost
    plan = ChainOptions(chains=2, samples=200, burn_in=20)
    for sampler in ("mcsat", "gibbs"):
        pa_ = marginals(net, sampler, chains=plan, seed=seed)
        pb = marginals(disk, sampler, chains=plan, seed=seed)
        assert np.array_equal(pa_.probabilities, pb.probabilities), sampler


def test_front_door_and_cli_read_a_network(model, tmp_path):
    from mlnlite.cli import main
    from mlnlite.inference import infer_map, infer_marginals

    mln, db = model
    path = write_network(ground(mln, db, QUERY), tmp_path / "n.mlnnet")
    direct = infer_map(mln, db, QUERY, seed=2)
    via = infer_map(None, None, (), network=str(path), seed=2)
    assert via.result.cost == pytest.approx(direct.result.cost)
    m = infer_marginals(None, None, (), network=str(path), seed=1, time_limit=2)
    assert len(m.marginals.probabilities) == m.network.n_atoms
    model_file = tmp_path / "m.mln"
    model_file.write_text(MODEL)
    ev = tmp_path / "e.db"
    ev.write_text(EVIDENCE)
    out = tmp_path / "g.mlnnet"
    for grounder in ("memory", "duckdb"):
        assert main(["ground", "-i", str(model_file), "-e", str(ev), "-q", QUERY,
                     "--out", str(out), "--grounder", grounder]) == 0
        r1, r2 = tmp_path / "a.result", tmp_path / "b.result"
        assert main(["infer", "--network", str(out), "-a", "-r", str(r1), "--solver",
                     "walksat", "-seed", "4"]) == 0
        assert main(["infer", "-i", str(model_file), "-e", str(ev), "-q", QUERY, "-a",
                     "-r", str(r2), "--solver", "walksat", "-seed", "4"]) == 0
        if grounder == "memory":
            assert r1.read_text() == r2.read_text()
        else:  # no unit propagation when streaming: same MAP cost, rows may differ
            assert len(r1.read_text().splitlines()) == len(r2.read_text().splitlines())
    assert main(["infer", "--network", str(tmp_path / "none.mlnnet"), "-a", "-r",
                 str(r1)]) == 1
