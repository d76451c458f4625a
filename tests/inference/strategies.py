"""Random small ground networks for the contract tests (hypothesis strategies)."""

from __future__ import annotations

from hypothesis import strategies as st

from mlnlite.grounding.network import GroundNetwork


@st.composite
def networks(
    draw: st.DrawFn,
    max_atoms: int = 7,
    max_clauses: int = 10,
    hard: bool = True,
    blocks: bool = True,
    negative: bool = True,
) -> GroundNetwork:
    n = draw(st.integers(1, max_atoms))
    block_list: list[list[int]] = []
    if blocks and n >= 2 and draw(st.booleans()):
        start = 0
        while start < n - 1 and draw(st.booleans()):
            size = draw(st.integers(2, min(3, n - start)))
            block_list.append(list(range(start, start + size)))
            start += size
    m = draw(st.integers(1, max_clauses))
    clauses = []
    hard_flags = []
    lo = -2.0 if negative else 0.05
    for _ in range(m):
        k = draw(st.integers(1, min(3, n)))
        atoms = draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k, unique=True))
        lits = [(a + 1) * (1 if draw(st.booleans()) else -1) for a in atoms]
        w = draw(st.floats(lo, 2.0, allow_nan=False).map(lambda x: round(x, 3)))
        clauses.append((lits, w))
        hard_flags.append(hard and draw(st.integers(0, 6)) == 0)
    return GroundNetwork.from_clauses(n, clauses, hard=hard_flags, blocks=block_list)
