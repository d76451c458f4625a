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


@st.composite
def block_networks(
    draw: st.DrawFn,
    max_atoms: int = 8,
    max_clauses: int = 4,
    hard: bool = True,
    max_worlds: int = 200,
) -> GroundNetwork:
    """Networks with at least one ``!`` block, blocks anywhere among the atoms, and
    non-uniform (often negative) unit weights on block members, as ``P(x, y!)`` with
    per-value weights grounds to; plus a few random clauses, some hard."""
    n = draw(st.integers(3, max_atoms))
    order = draw(st.permutations(range(n)))
    block_list: list[list[int]] = []
    start = 0
    while start < n - 1 and (not block_list or draw(st.booleans())):
        size = draw(st.integers(2, min(6, n - start)))
        block_list.append(sorted(order[start : start + size]))
        start += size
    n_free = n - start
    worlds = 2**n_free
    for b in block_list:
        worlds *= len(b)
    if worlds > max_worlds:  # keep MC-SAT's mixing (and exact) cheap
        block_list = block_list[:1]
    # Units up to |2| make the per-value distribution far from uniform; the other
    # clauses stay lighter so MC-SAT mixes within a few thousand samples (large
    # summed weights on a two-atom block make it switch only ~1% of the steps).
    unit_weight = st.floats(-2.0, 2.0, allow_nan=False).map(lambda x: round(x, 3))
    weight = st.floats(-1.2, 1.2, allow_nan=False).map(lambda x: round(x, 3))
    clauses: list[tuple[list[int], float]] = []
    hard_flags: list[bool] = []
    for a in range(n):
        if draw(st.integers(0, 4)) > 0:
            clauses.append(([a + 1], draw(unit_weight)))
            hard_flags.append(False)
    for _ in range(draw(st.integers(0, max_clauses))):
        k = draw(st.integers(1, min(3, n)))
        atoms = draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k, unique=True))
        lits = [(a + 1) * (1 if draw(st.booleans()) else -1) for a in atoms]
        clauses.append((lits, draw(weight)))
        hard_flags.append(hard and draw(st.integers(0, 7)) == 0)
    return GroundNetwork.from_clauses(n, clauses, hard=hard_flags, blocks=block_list)


@st.composite
def weighted_dice(draw: st.DrawFn, max_dice: int = 2, max_faces: int = 6) -> GroundNetwork:
    """``Outcome(throw, face!)`` with one weight per face (and possibly per throw):
    one or two blocks of 3-6 atoms, a unit clause of weight in [-2, 2] on each
    member, optionally a clause tying the first faces of two dice. Such networks
    mix fast, so MC-SAT must match exact enumeration closely."""
    sizes = draw(st.lists(st.integers(3, max_faces), min_size=1, max_size=max_dice))
    weight = st.floats(-2.0, 2.0, allow_nan=False).map(lambda x: round(x, 3))
    blocks, clauses, n = [], [], 0
    for size in sizes:
        blocks.append(list(range(n, n + size)))
        clauses.extend(([a + 1], draw(weight)) for a in range(n, n + size))
        n += size
    if len(sizes) == 2 and draw(st.booleans()):
        clauses.append(([-1, sizes[0] + 1], draw(weight)))
    return GroundNetwork.from_clauses(n, clauses, blocks=blocks)
