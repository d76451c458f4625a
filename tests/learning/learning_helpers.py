"""Random small training networks for the learning tests (no grounder needed)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mlnlite.grounding.network import GroundNetwork


def random_network(
    rng: np.random.Generator,
    *,
    n_atoms: int = 6,
    n_clauses: int = 10,
    n_origins: int = 3,
    block_sizes: tuple[int, ...] = (),
    n_hard: int = 0,
    n_preds: int = 2,
    truth: np.ndarray | None = None,
) -> tuple[GroundNetwork, int]:
    """Return a labelled random network and its number of origins.

    Blocks take the first atoms; hard clauses are drawn satisfied by the labels.
    """
    blocks, start = [], 0
    for s in block_sizes:
        blocks.append(list(range(start, start + s)))
        start += s
    if truth is None:
        truth = rng.random(n_atoms) < 0.5
        for b in blocks:
            truth[b] = False
            truth[rng.choice(b)] = True
    clauses: list[tuple[list[int], float]] = []
    hard: list[bool] = []
    while len(clauses) < n_clauses + n_hard:
        k = int(rng.integers(1, 4))
        atoms = rng.choice(n_atoms, size=min(k, n_atoms), replace=False)
        lits = [int(a + 1) if rng.random() < 0.5 else -int(a + 1) for a in atoms]
        is_hard = len(clauses) >= n_clauses
        if is_hard and not any(truth[abs(x) - 1] == (x > 0) for x in lits):
            continue
        clauses.append((lits, 1.0))
        hard.append(is_hard)
    net = GroundNetwork.from_clauses(n_atoms, clauses, hard=hard, blocks=blocks)
    origin = rng.integers(0, n_origins, size=net.n_clauses)
    mult = rng.integers(1, 3, size=net.n_clauses).astype(float)
    pred = np.sort(rng.integers(0, n_preds, size=n_atoms))
    # Atoms of one block share a predicate, as a `!` declaration makes them.
    for b in blocks:
        pred[b] = pred[b[0]]
    net = replace(
        net,
        clause_origin=origin,
        multiplicity=mult,
        truth=truth.astype(np.int8),
        atom_predicate=pred,
        predicate_names=tuple(f"P{i}" for i in range(n_preds)),
        origin_text=tuple(f"clause{k}" for k in range(n_origins)),
    )
    return net, n_origins


def flipped(x: np.ndarray, atoms: list[int]) -> np.ndarray:
    y = x.copy()
    y[atoms] = ~y[atoms]
    return y
