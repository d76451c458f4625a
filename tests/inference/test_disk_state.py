"""File-backed kernel state over a network on disk: the in-memory state's results, per seed.

The state's per-clause arrays on disk and the resident pages dropped between
short chunks change where the arrays live and how the walk is cut into kernel
calls, never what it computes: MaxWalkSAT over the disk network with the
smallest budget (pages dropped after every chunk) equals MaxWalkSAT over the
in-memory network, state for state, and Gibbs marginals are bit-identical.
"""

from __future__ import annotations

import numpy as np
import pytest

from mlnlite.grounding import ground
from mlnlite.io import parse_mln
from mlnlite.io.db_reader import parse_db

pytest.importorskip("duckdb")

MODEL = """
person = {A, B, C, D, E, F, G, H}
colour = {Red, Blue, Green}
Friends(person, person)
Smokes(person)
Cancer(person)
Likes(person, colour!)
1.5 Smokes(x) => Cancer(x)
1.1 Friends(x, y) ^ Smokes(x) => Smokes(y)
0.5 Friends(x, y) => Friends(y, x)
-0.3 Smokes(x) ^ Smokes(y) => Friends(x, y)
0.8 Likes(x, c) ^ Friends(x, y) => Likes(y, c)
-0.6 Cancer(x)
Friends(x, y) ^ Smokes(x) ^ Smokes(y) => Cancer(y).
"""
EVIDENCE = "Friends(A, B)\nSmokes(A)\n!Smokes(E)\nLikes(C, Blue)\n"


@pytest.fixture(scope="module")
def nets(tmp_path_factory):
    from mlnlite.grounding.network_file import open_network, write_network

    mln = parse_mln(MODEL)
    net = ground(mln, parse_db(EVIDENCE, mln), "Friends,Smokes,Cancer,Likes")
    path = write_network(net, tmp_path_factory.mktemp("n") / "n.mlnnet")
    return net, open_network(path)


@pytest.mark.parametrize("seed", [0, 5])
def test_walksat_with_state_on_disk_equals_memory(nets, seed, monkeypatch):
    from mlnlite.inference import disk_state
    from mlnlite.inference.map.walksat import solve_walksat

    net, disk = nets
    made = []
    real = disk_state.StateFiles.release

    def always(self, force=False):  # the tightest budget: drop pages after every chunk
        made.append(self.dir)
        return real(self, force=True)

    monkeypatch.setattr(disk_state.StateFiles, "release", always)
    for tries in (1, 3):
        want = solve_walksat(net, max_flips=20_000, tries=tries, seed=seed)
        got = solve_walksat(disk, max_flips=20_000, tries=tries, seed=seed, max_memory=1.0)
        assert np.array_equal(want.state, got.state)
        assert (want.cost, want.flips, want.hard_violations) == (got.cost, got.flips,
                                                                 got.hard_violations)
    assert made and not any(d.exists() for d in made)  # used, and the scratch removed


def test_walksat_without_budget_pressure_is_unchanged_by_the_chunking(nets):
    from mlnlite.inference.map.walksat import solve_walksat

    net, disk = nets
    want = solve_walksat(net, max_flips=30_000, seed=2, chunk=200_000)
    got = solve_walksat(disk, max_flips=30_000, seed=2, chunk=7)
    assert np.array_equal(want.state, got.state) and want.cost == got.cost


def test_state_files_release_pages_and_clean_up(tmp_path):
    from mlnlite.inference.disk_state import StateFiles

    with StateFiles(tmp_path, max_memory=0.0) as store:
        a = store.alloc((1 << 20,), np.float64)
        a[:] = 3.0
        assert store.release()  # above a zero budget: dropped ...
        assert a.sum() == 3.0 * (1 << 20)  # ... and read back from the page cache
        store.renew()
        assert not list(store.dir.glob("a*.bin")) and a[5] == 3.0
        d = store.dir
    assert not d.exists()


@pytest.mark.parametrize("piece", [1 << 18, 3, 1])
def test_gibbs_with_state_on_disk_equals_memory(nets, monkeypatch, piece):
    from mlnlite.inference import ChainOptions, disk_state
    from mlnlite.inference.kernels import engine
    from mlnlite.inference.marginal import marginals
    from mlnlite.inference.marginal.gibbs import GibbsKernel

    net, disk = nets
    # Sweeps cut into pieces of ``piece`` free atoms, set-up passes into pieces of 2-5:
    # the same draws in the same order.
    monkeypatch.setattr(GibbsKernel, "SWEEP_PIECE", piece)
    monkeypatch.setattr(engine, "SETUP_CHUNK", 5)
    monkeypatch.setattr(engine, "OTHER_CHUNK", 2)
    real = disk_state.StateFiles.release
    made = []

    def always(self, force=False):
        made.append(self.dir)
        return real(self, force=True)

    monkeypatch.setattr(disk_state.StateFiles, "release", always)
    plan = ChainOptions(chains=2, samples=300, burn_in=20)
    want = marginals(net, "gibbs", chains=plan, seed=4)
    got = marginals(disk, "gibbs", chains=plan, seed=4)
    assert made  # the disk network's chains ran on file-backed state
    assert np.array_equal(want.probabilities, got.probabilities)


@pytest.mark.parametrize("text", [EVIDENCE, "Friends(A, B)\nFriends(C, D)\n", ""])
@pytest.mark.parametrize("query", ["Friends,Smokes,Cancer,Likes", "Smokes,Cancer", "Likes"])
def test_streamed_components_equal_scipys(tmp_path, text, query):
    from mlnlite.grounding.components import component_labels
    from mlnlite.grounding.network_file import open_network, write_network
    from mlnlite.inference.disk_state import disk_component_labels

    mln = parse_mln(MODEL)
    net = ground(mln, parse_db(text, mln), query)
    disk = open_network(write_network(net, tmp_path / "c.mlnnet"))
    want = component_labels(net)
    for rows in (1, 3, 1 << 20):
        k, labels = disk_component_labels(disk, chunk_rows=rows)
        assert k == want[0] and np.array_equal(labels, want[1])


def test_chunked_satisfied_and_cost_equal_memory(nets):
    net, disk = nets
    rng = np.random.default_rng(0)
    for _ in range(5):
        state = rng.random(net.n_atoms) < 0.5
        for chunk in (1, 5, 1 << 22):
            assert np.array_equal(disk.satisfied(state, chunk=chunk), net.satisfied(state))
        assert disk.cost(state) == net.cost(state)
        assert np.array_equal(disk.hard_violations(state), net.hard_violations(state))


def test_chain_memory_estimate_of_a_disk_network_is_per_atom(nets):
    from mlnlite.inference.marginal.chains import MAX_BATCHES, chain_memory_estimate

    net, disk = nets
    assert chain_memory_estimate(disk, 4, 2) < chain_memory_estimate(net, 4, 2)
    # Gibbs (one state a chain, file-backed): per-atom memory only.
    per_chain = chain_memory_estimate(disk, 1, 1) - chain_memory_estimate(disk, 0, 1)
    assert per_chain == 40 * net.n_atoms + 4 * net.n_atoms * (MAX_BATCHES + 2)
    # MC-SAT (its SampleSAT state stays in RAM): one per-clause state a chain.
    per_chain = chain_memory_estimate(disk, 1, 2) - chain_memory_estimate(disk, 0, 2)
    clause_state = 24 * net.n_clauses + 12 * len(net.clause_lits)
    assert per_chain == 2 * 40 * net.n_atoms + clause_state + 4 * net.n_atoms * (
        MAX_BATCHES + 2)


HOLD_STATE = """
import sys, time
import numpy as np
from mlnlite.inference.disk_state import StateFiles
store = StateFiles(sys.argv[1], 1e9)
store.alloc(1000, np.float64)[:] = 1.0
print(store.dir, flush=True)
time.sleep(60)
"""


def _holding_process(where):
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", HOLD_STATE, str(where)],
                         stdout=subprocess.PIPE, text=True)
    line = p.stdout.readline().strip()
    assert line, "the child did not start"
    from pathlib import Path

    return p, Path(line)


def test_a_killed_process_scratch_is_removed_by_the_next_store(tmp_path):
    import signal

    from mlnlite.inference.disk_state import StateFiles

    p, folder = _holding_process(tmp_path)
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    assert folder.is_dir()  # SIGKILL runs no clean-up: left behind
    # A live owner's folder (this process's) is never taken for stale.
    with StateFiles(tmp_path, 1e9) as mine:
        assert mine.dir.is_dir()
        assert not folder.exists()  # the second run removed the dead owner's
        with StateFiles(tmp_path, 1e9) as other:
            assert mine.dir.is_dir() and other.dir.is_dir()
    assert not mine.dir.exists()
    (tmp_path / "mlnlite-state-old").mkdir()  # no owner file (an older version's): kept
    with StateFiles(tmp_path, 1e9):
        pass
    assert (tmp_path / "mlnlite-state-old").is_dir()


def test_sigterm_removes_the_scratch_and_still_ends_the_process(tmp_path):
    import signal

    p, folder = _holding_process(tmp_path)
    assert folder.is_dir()
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=30) == -signal.SIGTERM  # the process dies of the signal, as before
    assert not folder.exists()


def test_an_exception_removes_the_scratch(tmp_path):
    import subprocess
    import sys

    code = HOLD_STATE.replace("time.sleep(60)", "raise RuntimeError('boom')")
    p = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 1 and "boom" in p.stderr
    assert not list(tmp_path.glob("mlnlite-state-*"))


@pytest.mark.parametrize("piece", [1, 2, 7, 1 << 22])
def test_set_up_in_pieces_makes_the_same_state(piece, monkeypatch):
    """make_state with ``between`` (called after each piece) equals one pass, array for array."""
    from hypothesis import given, settings
    from hypothesis import strategies as hs

    from mlnlite.inference.arrays import kernel_net, search_weights
    from mlnlite.inference.kernels import engine

    monkeypatch.setattr(engine, "SETUP_CHUNK", piece)
    monkeypatch.setattr(engine, "OTHER_CHUNK", piece)
    mln = parse_mln(MODEL)

    @settings(max_examples=15, deadline=None)
    @given(hs.sets(hs.sampled_from(EVIDENCE.splitlines() + ["Friends(B, C)", "!Cancer(A)",
                                                        "Smokes(D)", "Likes(E, Red)"])),
           hs.integers(0, 2**31))
    def check(facts, seed):
        net = ground(mln, parse_db("\n".join(sorted(facts)) + "\n", mln),
                     "Friends,Smokes,Cancer,Likes")
        knet = kernel_net(net)
        w = search_weights(net)
        truth = np.random.default_rng(seed).random(net.n_atoms) < 0.5
        calls = []
        want = engine.make_state(truth, w, knet)
        got = engine.make_state(truth, w, knet, alloc=np.zeros,
                                between=lambda: calls.append(1))
        assert calls or net.n_clauses == 0
        for x, y in zip(want, got):
            assert np.array_equal(np.asarray(x), np.asarray(y))

    check()


def test_atom_pieces_cover_the_atoms_in_order():
    from mlnlite.inference.kernels.engine import _atom_pieces

    ptr = np.array([0, 0, 5, 5, 6, 20, 21, 21], dtype=np.int64)
    for per in (1, 2, 4, 100):
        pieces = _atom_pieces(ptr, per)
        assert pieces[0][0] == 0 and pieces[-1][1] == len(ptr) - 1
        assert all(a[1] == b[0] for a, b in zip(pieces, pieces[1:]))
        assert all(hi > lo for lo, hi in pieces)
    assert _atom_pieces(np.zeros(1, np.int64), 4) == []


def test_score_in_pieces_equals_one_pass(nets):
    """The walk's final score over a disk network, in pieces with ``between``: the same counts."""
    from hypothesis import given, settings
    from hypothesis import strategies as hs

    from mlnlite.inference.scores import score

    net, disk = nets

    @settings(max_examples=30, deadline=None)
    @given(hs.integers(0, 2**31), hs.integers(1, 50))
    def check(seed, chunk):
        state = np.random.default_rng(seed).random(net.n_atoms) < 0.5
        calls = []
        want = score(net, state)
        got = score(disk, state, between=lambda: calls.append(1), chunk=chunk)
        assert calls or net.n_clauses <= chunk
        assert (got.hard_rows, got.hard_groundings, got.blocks_respected) == (
            want.hard_rows, want.hard_groundings, want.blocks_respected)
        assert got.cost == pytest.approx(want.cost, rel=1e-12, abs=1e-9)

    check()
