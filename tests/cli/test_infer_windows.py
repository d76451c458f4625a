"""``mlnlite infer --network NET --windows``: windowed inference from the command line
and the front door (mlnlite.inference.disk_windows through inference.front).

Oracles: brute force over every state for MAP (the windowed walk reaches the
optimum where every window is a union of components and the flips cover
each component's states), and exact marginals by summing exp(-cost) over
every state for Gibbs (one windowed sweep is one systematic-scan sweep of
the whole network, exact in the limit; the tolerance is stated below).
"""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from mlnlite.cli import main
from mlnlite.grounding.components import component_labels
from mlnlite.grounding.network import GroundNetwork
from mlnlite.grounding.network_file import write_network

HARD = 1e4
# Windowed Gibbs against exact marginals: 3,000 recorded sweeps of networks of at most
# 10 atoms (Rao-Blackwellised; the standard error is below 0.015 on these), so 0.05
# is more than three standard errors.
MARGINAL_TOLERANCE = 0.05


def random_network(
    rng: np.random.Generator, n_atoms: int, n_clauses: int, groups: int, hard_p: float = 0.0
) -> GroundNetwork:
    """Random clauses of 1-3 literals, each inside one of ``groups`` groups of atoms."""
    bounds = np.linspace(0, n_atoms, groups + 1).astype(int)
    ptr, lits, w, hard = [0], [], [], []
    for _ in range(n_clauses):
        g = rng.integers(groups)
        lo, hi = bounds[g], max(bounds[g + 1], bounds[g] + 1)
        atoms = rng.choice(
            np.arange(lo, hi), size=min(int(rng.integers(1, 4)), hi - lo), replace=False
        )
        sign = rng.choice([-1, 1], size=len(atoms))
        lits.extend((sign * (atoms + 1)).tolist())
        ptr.append(len(lits))
        w.append(float(rng.choice([-1.5, -0.5, 0.25, 1.0, 2.0])))
        hard.append(bool(rng.random() < hard_p))
    n_c = len(w)
    return GroundNetwork(
        atom_predicate=np.zeros(n_atoms, np.int32),
        atom_args=np.arange(n_atoms, dtype=np.int32).reshape(-1, 1),
        is_query=np.ones(n_atoms, bool),
        clause_ptr=np.asarray(ptr, np.int64),
        clause_lits=np.asarray(lits, np.int32),
        weights=np.asarray(w),
        hard=np.asarray(hard),
        clause_origin=np.zeros(n_c, np.int32),
        block_ptr=np.zeros(1, np.int64),
        block_atoms=np.zeros(0, np.int32),
        predicate_names=("P",),
        constant_names=tuple(f"C{i}" for i in range(n_atoms)),
        origin_text=("P(x)",),
    )


def cost(net: GroundNetwork, state: np.ndarray) -> tuple[int, float]:
    """(broken hard clauses, soft cost) by a direct sum over the clauses."""
    broken, total = 0, 0.0
    for c in range(net.n_clauses):
        lits = net.clause_lits[net.clause_ptr[c] : net.clause_ptr[c + 1]]
        sat = bool(np.any(state[np.abs(lits) - 1] == (lits > 0)))
        w = float(net.weights[c])
        if net.hard[c]:
            broken += not sat
        elif w > 0 and not sat:
            total += w
        elif w < 0 and sat:
            total -= w
    return broken, total


def states(n: int):
    for s in itertools.product([False, True], repeat=n):
        yield np.array(s, dtype=bool)


def read_state(path, n_atoms: int) -> np.ndarray:
    state = np.zeros(n_atoms, dtype=bool)
    for line in path.read_text().splitlines():
        if line.startswith("//") or not line.strip():
            continue
        atom, value = line.split()
        state[int(re.match(r"P\(C(\d+)\)", atom).group(1))] = float(value) > 0.5
    return state


def largest_component(net: GroundNetwork) -> int:
    """Clause occurrences of the largest component: a window of that size cuts none."""
    n_comp, lab = component_labels(net)
    deg = np.bincount(np.abs(net.clause_lits) - 1, minlength=net.n_atoms)
    return int(max(np.bincount(lab, weights=deg, minlength=n_comp).max(), 1))


def windows_line(err: str) -> tuple[int, int]:
    m = re.search(
        r"windowed \w+( \w+)?: ([\d,]+) windows? of .*?\((\d+) components(, (\d+) "
        r"cut)?",
        err,
    )
    assert m, err
    return int(m.group(2).replace(",", "")), int(m.group(5) or 0)


@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=st.integers(0, 10**6))
def test_windowed_map_from_the_cli_reaches_the_brute_force_optimum(seed, tmp_path, capsys):
    rng = np.random.default_rng(seed)
    n_atoms = int(rng.integers(5, 11))
    net = random_network(rng, n_atoms, int(rng.integers(4, 18)), groups=3, hard_p=0.1)
    cap = largest_component(net)
    path = write_network(net, tmp_path / f"n{seed}.mlnnet")
    out = tmp_path / f"w{seed}.result"
    capsys.readouterr()
    assert (
        main(
            [
                "infer",
                "--network",
                str(path),
                "-a",
                "-r",
                str(out),
                "--windows",
                "--window-size",
                str(cap),
                "-mwsMaxSteps",
                "20000",
                "-seed",
                str(seed % 100),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    n_windows, cut = windows_line(err)
    assert cut == 0  # every window a union of components: the walk's guarantee holds
    assume(n_windows >= 2)
    best = min(cost(net, s) for s in states(n_atoms))
    got = cost(net, read_state(out, n_atoms))
    assert got[0] == best[0] and got[1] == pytest.approx(best[1], abs=1e-9)
    printed = float(re.search(r"MAP \(windowed walksat\): cost ([\d.,]+)", err).group(1))
    assert printed == pytest.approx(got[1], abs=1e-4)
    if got == (0, 0.0):
        assert "proved optimal (cost 0)" in err
    else:
        assert "not proved optimal (a windowed search gives no lower bound" in err


@pytest.mark.parametrize("seed", [3, 11])
def test_windowed_gibbs_from_the_cli_matches_exact_marginals(seed, tmp_path, capsys):
    rng = np.random.default_rng(seed)
    n_atoms = 9
    net = random_network(rng, n_atoms, 16, groups=2)
    # windows far smaller than a component: components cut, still exact Gibbs sweeps
    path = write_network(net, tmp_path / "n.mlnnet")
    out = tmp_path / "m.result"
    capsys.readouterr()
    assert (
        main(
            [
                "infer",
                "--network",
                str(path),
                "-p",
                "-r",
                str(out),
                "--windows",
                "--window-size",
                "6",
                "-maxSteps",
                "3000",
                "-burnIn",
                "50",
                "-seed",
                str(seed),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    n_windows, cut = windows_line(err)
    assert n_windows >= 3 and cut >= 1
    assert "windowed Gibbs: 3000 sweeps after a burn-in of 50" in err
    z = np.zeros(n_atoms)
    total = 0.0
    for s in states(n_atoms):
        p = np.exp(-cost(net, s)[1])
        total += p
        z += p * s
    exact = z / total
    got = np.zeros(n_atoms)
    for line in out.read_text().splitlines():
        atom, value = line.split()
        got[int(re.match(r"P\(C(\d+)\)", atom).group(1))] = float(value)
    assert np.max(np.abs(got - exact)) < MARGINAL_TOLERANCE


def test_a_network_over_the_budget_is_windowed_by_itself(tmp_path, capsys):
    net = random_network(np.random.default_rng(5), 20, 40, groups=3)
    path = write_network(net, tmp_path / "n.mlnnet")
    out = tmp_path / "a.result"
    capsys.readouterr()
    # 1 kB: the global state (a few kB) does not fit; the window budget has a floor
    assert (
        main(
            [
                "infer",
                "--network",
                str(path),
                "-a",
                "-r",
                str(out),
                "--max-memory",
                "1K",
                "-mwsMaxSteps",
                "5000",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "does not fit the budget" in err and "windowed MaxWalkSAT: 1 window" in err
    # without --max-memory it fits: the global path
    assert main(["infer", "--network", str(path), "-a", "-r", str(out)]) == 0
    assert "windowed" not in capsys.readouterr().err


def test_the_time_limit_ends_a_windowed_walk_and_sampling(tmp_path, capsys):
    net = random_network(np.random.default_rng(2), 10, 30, groups=2)
    path = write_network(net, tmp_path / "n.mlnnet")
    capsys.readouterr()
    assert (
        main(
            [
                "infer",
                "--network",
                str(path),
                "-a",
                "-r",
                str(tmp_path / "a.result"),
                "--windows",
                "--window-size",
                "4",
                "-mwsMaxSteps",
                "2000000000",
                "--time-limit",
                "2",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "the time limit ended the search" in err
    flips = int(re.search(r"([\d,]+) flips:", err).group(1).replace(",", ""))
    assert flips < 2_000_000_000
    assert (
        main(
            [
                "infer",
                "--network",
                str(path),
                "-p",
                "-r",
                str(tmp_path / "m.result"),
                "--windows",
                "--window-size",
                "4",
                "-maxSteps",
                "100000000",
                "-burnIn",
                "0",
                "--time-limit",
                "5",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "stopped by the time limit" in err and "warning: only" in err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--window-size", "0"], "--window-size must be an int in the range [1, inf)"),
        (["--exact"], "windowed inference cannot use sampler 'exact'"),
        (["-a", "--solver", "mip"], "windowed inference cannot use solver 'mip'"),
    ],
)
def test_bad_window_options_are_one_located_line(argv, expected, tmp_path, capsys):
    net = random_network(np.random.default_rng(1), 4, 5, groups=1)
    path = write_network(net, tmp_path / "n.mlnnet")
    capsys.readouterr()
    assert (
        main(
            ["infer", "--network", str(path), "-r", str(tmp_path / "x.result"), "--windows", *argv]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err


def test_windows_without_a_network_is_refused_before_reading(tmp_path, capsys):
    assert (
        main(
            [
                "infer",
                "-i",
                str(tmp_path / "missing.mln"),
                "-q",
                "P",
                "-r",
                str(tmp_path / "x.result"),
                "--windows",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert "--windows is for a network on disk" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as stop:  # argparse: usage and the allowed choices
        main(["infer", "--network", "n.mlnnet", "-r", "x.result", "--windows", "maybe"])
    assert stop.value.code == 2
    assert "invalid choice: 'maybe'" in capsys.readouterr().err


def test_the_front_door_windows_a_given_network(tmp_path):
    from mlnlite.inference import infer_map, infer_marginals
    from mlnlite.inference.options import ChainOptions, WalksatOptions

    net = random_network(np.random.default_rng(9), 8, 14, groups=3)
    cap = largest_component(net)
    ans = infer_map(
        None,
        None,
        (),
        network=write_network(net, tmp_path / "n.mlnnet"),
        windows="on",
        window_size=cap,
        walk_options=WalksatOptions(max_flips=20000),
    )
    best = min(cost(net, s)[1] for s in states(8))
    assert ans.result.cost == pytest.approx(best, abs=1e-9)
    assert ans.result.stats["windows"] >= 1 and ans.result.optimal == (best == 0)
    m = infer_marginals(
        None,
        None,
        (),
        network=net,
        windows="on",
        window_size=4,
        chains=ChainOptions(samples=50, burn_in=5),
    )
    assert m.marginals.stats["sampler"] == "windowed gibbs"
    assert m.marginals.stats["samples"] == 50 and len(m.marginals.probabilities) == 8
    from mlnlite.errors import MLNValueError

    with pytest.raises(MLNValueError, match="expected 'auto', 'on' or 'off'"):
        infer_map(None, None, (), network=net, windows="yes")
    with pytest.raises(MLNValueError, match="over a ground network given"):
        infer_map(None, None, "P", windows="on")


def test_a_windowed_state_breaking_hard_clauses_says_so(tmp_path, capsys):
    # a0 and !a0 both hard: no state keeps both; the windowed walk proves nothing of it
    net = GroundNetwork.from_clauses(
        3, [([1], 1.0), ([-1], 1.0), ([2, 3], 0.5)], hard=[True, True, False]
    )
    path = write_network(net, tmp_path / "n.mlnnet")
    capsys.readouterr()
    assert (
        main(
            [
                "infer",
                "--network",
                str(path),
                "-a",
                "-r",
                str(tmp_path / "a.result"),
                "--windows",
                "-mwsMaxSteps",
                "1000",
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "it breaks 1 hard groundings (a windowed search does not show" in err
    assert "not proved optimal" in err
