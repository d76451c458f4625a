"""Inference over a network on disk one window of atoms at a time (Tuffy's partition-aware walk).

A global MaxWalkSAT picks a costly clause anywhere in the network at every
flip, so its working set is its whole state: at 10^9 clauses ~28 GB, far
above an 8 GB budget (it re-faults at ~600 flips/s). Here the atoms are cut
into *windows*: the connected components (from a union-find over the mapped
clauses, :func:`~mlnlite.inference.disk_state.disk_component_labels`),
numbered by their smallest atom, packed greedily into windows of at most
``window_clauses`` clause occurrences; a component larger than that is cut
into runs of its atoms (in id order), unless it holds block atoms (a block is
never split). :func:`window_network` builds one window's network in RAM: the
clauses with an atom in the window (found through the stored incidence,
read in ascending clause order: one sequential pass over the needed pages),
each *conditioned* on the current values of the atoms outside the window (a
clause that a fixed literal satisfies is dropped: its cost no longer depends
on the window; a fixed false literal is removed). Every state of the
window's atoms then costs, on the window's network, the full network's cost
less a constant (``tests/inference/test_disk_windows.py`` checks it), so the
in-memory solvers run on it unchanged, and no state file is written at all:
the disk holds the network only.

:func:`windowed_walksat` runs rounds; each round counts the costly clauses
touching each window (one pass over the clauses in pieces) and gives each
window a share of the round's flips in proportion, then walks the windows
in order with the in-memory :func:`~mlnlite.inference.map.walksat.solve_walksat`
from the current state, the outside held fixed (Gauss-Seidel), and keeps
each window's best state (a window whose cost reaches 0 passes its unused
flips to the next). What is lost against one global walk: where every
window is a union of components, nothing in what the walk can reach (each
component's walk is the same algorithm, its best state kept, as the global
walk keeps the best per component); the flips are shared out at the start
of each round by the costly clauses then, not at every flip by a random
costly clause, and the draws differ. Where a component is cut, a clause
across the cut is walked from one side at a time: a move that needs both
sides at once (two flips across the cut inside one walk) is not made, which
is block coordinate descent, and the global cost never rises from round to
round (each window's best is no worse than its start).

:func:`windowed_gibbs` makes Gibbs sweeps the same way: one sweep of each
window's atoms with the outside fixed samples every atom from its full
conditional, so a round over the windows is one systematic-scan Gibbs sweep
of the whole network (exact, not an approximation; the order of the moves
and the draws are not the global sampler's).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from mlnlite._sorted_sets import unique
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.kernels.evaluate import satisfies

if TYPE_CHECKING:
    from mlnlite.inference.budget import Budget
    from mlnlite.inference.scores import Score

# RAM per clause occurrence of a window (a two-literal clause has two): the window's
# network (~40 bytes a clause), the in-memory walk's occurrence lists and state
# (~133 bytes a clause, issue 20) and the extraction's temporaries, halved.
BYTES_PER_OCCURRENCE = 110
# Clauses per piece of a pass over the whole network (costly counts, final score).
PIECE = 1 << 22


def _plain(a: np.ndarray) -> np.ndarray:
    return a.view(np.ndarray) if isinstance(a, np.memmap) else np.asarray(a)


class PageDropper:
    """Drops the resident pages of a network's memory maps (its ``release``)."""

    def __init__(self, network: object) -> None:
        from mlnlite.grounding.network_file import network_maps

        self.maps = network_maps(network) if hasattr(network, "path") else ()

    def release(self, force: bool = False) -> bool:
        """Unmap the maps' pages from the process (they stay in the page cache)."""
        from mlnlite.grounding.network_file import _drop_pages

        _drop_pages(*self.maps)
        return True


# ----------------------------------------------------------------------- windows
@njit(cache=True)
def _cuts(order: np.ndarray, comp_ptr: np.ndarray, deg: np.ndarray, cap: int,
          whole: np.ndarray, out: np.ndarray) -> int:
    # Greedy packing of components (in label order) into windows of <= cap occurrences;
    # out[0..n] are the windows' starts in `order` and the end; returns n.
    n = 0
    out[0] = 0
    cur = 0
    for k in range(len(comp_ptr) - 1):
        lo, hi = comp_ptr[k], comp_ptr[k + 1]
        size = 0
        for i in range(lo, hi):
            size += deg[order[i]]
        if cur > 0 and cur + size > cap:
            n += 1
            out[n] = lo
            cur = 0
        if size > cap and not whole[k]:
            for i in range(lo, hi):
                d = deg[order[i]]
                if cur > 0 and cur + d > cap:
                    n += 1
                    out[n] = i
                    cur = 0
                cur += d
        else:
            cur += size
    n += 1
    out[n] = len(order)
    return n


@dataclass(frozen=True)
class Windows:
    """Atoms cut into windows: window ``i`` is ``atoms[ptr[i]:ptr[i + 1]]`` (ids ascending)."""

    atoms: np.ndarray  # int32 [n_atoms]
    ptr: np.ndarray  # int64 [n_windows + 1]
    window_of: np.ndarray  # int32 [n_atoms]
    n_components: int
    cut_components: int = 0  # components whose atoms lie in more than one window

    @property
    def n_windows(self) -> int:
        """Number of windows."""
        return len(self.ptr) - 1

    def window(self, i: int) -> np.ndarray:
        """Atom ids of window ``i``, ascending."""
        return self.atoms[self.ptr[i]:self.ptr[i + 1]]


def plan_windows(network: GroundNetwork, window_occurrences: int,
                 labels: tuple[int, np.ndarray] | None = None,
                 between: Callable[[], object] | None = None) -> Windows:
    """Cut the atoms into windows of at most ``window_occurrences`` clause occurrences.

    Components whole where they fit (packed in the order of their smallest
    atom); a larger one cut into runs of its atoms, unless it has block atoms.
    ``labels`` are ``(n, label per atom)`` when the caller has them.
    """
    from mlnlite.inference.arrays import kernel_net
    from mlnlite.inference.disk_state import disk_component_labels

    n_atoms = network.n_atoms
    if labels is None:
        store = None if between is None else _Release(between)
        labels = disk_component_labels(network, store)  # type: ignore[arg-type]
    n_comp, lab = labels  # type: ignore[misc]
    lab = np.asarray(lab, dtype=np.int32)
    occ_ptr = np.asarray(kernel_net(network)[2]) if not hasattr(network, "occurrences") or \
        network.occurrences is None else np.asarray(network.occurrences[0])  # type: ignore[attr-defined]
    deg = np.diff(occ_ptr).astype(np.int64)
    order = np.argsort(lab, kind="stable").astype(np.int32)
    comp_ptr = np.zeros(n_comp + 1, dtype=np.int64)
    np.cumsum(np.bincount(lab, minlength=n_comp), out=comp_ptr[1:])
    whole = np.zeros(n_comp, dtype=np.bool_)
    if len(network.block_atoms):
        whole[lab[np.asarray(network.block_atoms)]] = True
    out = np.zeros(n_atoms + 2, dtype=np.int64)
    n = _cuts(order, comp_ptr, deg, max(int(window_occurrences), 1), whole, out) if n_atoms else 0
    ptr = out[:n + 1].copy() if n_atoms else np.zeros(1, dtype=np.int64)
    window_of = np.zeros(n_atoms, dtype=np.int32)
    for i in range(n):
        seg = order[ptr[i]:ptr[i + 1]]
        seg.sort()  # ids ascending: the incidence is read in file order
        window_of[seg] = i
    # A component is cut where a window starts strictly inside its run of `order`.
    first = np.searchsorted(ptr, comp_ptr[:-1], side="right")
    last = np.searchsorted(ptr, comp_ptr[1:], side="left")
    cut = int(np.count_nonzero(last > first))
    return Windows(order, ptr, window_of, int(n_comp), cut)


class _Release:
    # disk_component_labels's store: only its release() is used
    def __init__(self, between: Callable[[], object]) -> None:
        self.between = between

    def release(self, force: bool = False) -> bool:
        self.between()
        return True


# ------------------------------------------------------------- window networks
@njit(cache=True)
def _gather(occ_ptr: np.ndarray, occ_clause: np.ndarray, atoms: np.ndarray) -> np.ndarray:
    n = 0
    for a in atoms:
        n += occ_ptr[a + 1] - occ_ptr[a]
    out = np.empty(n, dtype=np.int64)
    j = 0
    for a in atoms:
        for k in range(occ_ptr[a], occ_ptr[a + 1]):
            out[j] = occ_clause[k]
            j += 1
    return out


@njit(cache=True)
def _mark(ids: np.ndarray, lo: int, seen: np.ndarray) -> None:
    for c in ids:
        seen[c - lo] = True


def _distinct(ids: np.ndarray) -> np.ndarray:
    """Return the distinct ``ids`` ascending: by marks over their range when narrow, else a sort.

    A window's clauses lie in a narrow range of ids wherever the grounder wrote
    clauses near their atoms (clubs at 10^8: 4.1 M clauses within 9.6 M ids).
    """
    if len(ids) == 0:
        return ids
    lo, hi = int(ids.min()), int(ids.max())
    if hi - lo + 1 > 16 * len(ids):
        return unique(ids)
    seen = np.zeros(hi - lo + 1, dtype=np.bool_)
    _mark(ids, lo, seen)
    return np.flatnonzero(seen) + lo


@njit(cache=True)
def _condition(ptr: np.ndarray, lits: np.ndarray, cand: np.ndarray, local: np.ndarray,
               truth: np.ndarray, keep: np.ndarray, sizes: np.ndarray) -> int:
    # keep[i]: clause cand[i] not satisfied by a fixed (outside) literal; sizes[i]: its
    # literals inside the window; returns their total.
    total = 0
    for i in range(len(cand)):
        c = cand[i]
        ok = True
        k_in = 0
        for k in range(ptr[c], ptr[c + 1]):
            lit = lits[k]
            a = abs(lit) - 1
            if local[a] >= 0:
                k_in += 1
            elif truth[a] == (lit > 0):
                ok = False
                break
        keep[i] = ok
        sizes[i] = k_in if ok else 0
        total += sizes[i]
    return total


@njit(cache=True)
def _fill(ptr: np.ndarray, lits: np.ndarray, cand: np.ndarray, keep: np.ndarray,
          local: np.ndarray, out: np.ndarray) -> None:
    j = 0
    for i in range(len(cand)):
        if not keep[i]:
            continue
        c = cand[i]
        for k in range(ptr[c], ptr[c + 1]):
            lit = lits[k]
            a = abs(lit) - 1
            if local[a] >= 0:
                out[j] = local[a] + 1 if lit > 0 else -(local[a] + 1)
                j += 1


def window_network(network: GroundNetwork, atoms: np.ndarray, truth: np.ndarray,
                   local: np.ndarray | None = None) -> tuple[GroundNetwork, np.ndarray]:
    """Return ``(sub, clauses)``: the window's network conditioned on ``truth`` outside it.

    ``sub``'s atom ``i`` is ``atoms[i]`` (ascending ids); its clauses are the
    network's clauses ``clauses`` (ascending) with an atom in the window and no
    true literal outside it, restricted to their literals inside (signs kept);
    weights, hardness, origins and multiplicities are the network's. For every
    state of the window's atoms, ``sub``'s cost differs from the network's
    (outside at ``truth``) by a constant. Blocks wholly inside the window are
    kept (``plan_windows`` never cuts one). ``local`` (int32, ``-1`` per
    atom) is a work array the caller may reuse; it is left all ``-1``.
    """
    from mlnlite.inference.arrays import kernel_net

    atoms = np.ascontiguousarray(atoms, dtype=np.int32)
    n_atoms = network.n_atoms
    own = local is None
    if own:
        local = np.full(n_atoms, -1, dtype=np.int32)
    local[atoms] = np.arange(len(atoms), dtype=np.int32)
    try:
        stored = getattr(network, "occurrences", None)
        if stored is not None:
            occ_ptr, occ_clause = _plain(stored[0]), _plain(stored[1])
        else:
            occ_ptr, occ_clause = kernel_net(network)[2:4]
        cand = _distinct(_gather(occ_ptr, occ_clause, atoms))
        ptr, lits = _plain(network.clause_ptr), _plain(network.clause_lits)
        truth = np.ascontiguousarray(truth, dtype=np.bool_)
        keep = np.zeros(len(cand), dtype=np.bool_)
        sizes = np.zeros(len(cand), dtype=np.int64)
        total = _condition(ptr, lits, cand, local, truth, keep, sizes)
        sub_lits = np.empty(total, dtype=np.int32)
        _fill(ptr, lits, cand, keep, local, sub_lits)
        clauses = cand[keep]
        sub_ptr = np.zeros(len(clauses) + 1, dtype=np.int64)
        np.cumsum(sizes[keep], out=sub_ptr[1:])
        bptr = np.asarray(network.block_ptr, dtype=np.int64)
        bat = np.asarray(network.block_atoms, dtype=np.int32)
        if len(bat):
            inside = local[bat] >= 0
            per = np.add.reduceat(inside.astype(np.int64), bptr[:-1]) if len(bptr) > 1 else \
                np.zeros(0, np.int64)
            kept_b = np.flatnonzero(per == np.diff(bptr))
            sizes_b = np.diff(bptr)[kept_b]
            new_bptr = np.zeros(len(kept_b) + 1, dtype=np.int64)
            np.cumsum(sizes_b, out=new_bptr[1:])
            members = np.concatenate([bat[bptr[b]:bptr[b + 1]] for b in kept_b]) if len(
                kept_b) else np.zeros(0, np.int32)
            new_bat = local[members].astype(np.int32)
        else:
            new_bptr, new_bat = np.zeros(1, np.int64), np.zeros(0, np.int32)
        sub = GroundNetwork(
            atom_predicate=np.asarray(network.atom_predicate)[atoms],
            atom_args=np.asarray(network.atom_args)[atoms],
            is_query=np.asarray(network.is_query)[atoms],
            clause_ptr=sub_ptr, clause_lits=sub_lits,
            weights=np.asarray(network.weights)[clauses],
            hard=np.asarray(network.hard)[clauses],
            clause_origin=np.asarray(network.clause_origin)[clauses],
            block_ptr=new_bptr, block_atoms=new_bat,
            predicate_names=network.predicate_names, constant_names=network.constant_names,
            origin_text=network.origin_text,
            multiplicity=np.asarray(network.multiplicity)[clauses],
        )
        return sub, clauses
    finally:
        local[atoms] = -1


# ----------------------------------------------------------------- costly counts
@njit(cache=True)
def _costly(ptr: np.ndarray, lits: np.ndarray, lo: int, hi: int, w: np.ndarray,
            hard: np.ndarray, truth: np.ndarray, win: np.ndarray, out: np.ndarray) -> None:
    # out[window] += 1 for each costly clause lo..hi-1 with an atom in the window
    for c in range(lo, hi):
        sat = satisfies(ptr, lits, c, truth)
        positive = hard[c - lo] or w[c - lo] > 0
        if (positive and sat) or (not positive and not (sat and w[c - lo] < 0)):
            continue  # not costly
        for k in range(ptr[c], ptr[c + 1]):
            wa = win[abs(lits[k]) - 1]
            seen = False
            for j in range(ptr[c], k):
                if win[abs(lits[j]) - 1] == wa:
                    seen = True
                    break
            if not seen:
                out[wa] += 1


def costly_per_window(network: GroundNetwork, truth: np.ndarray, windows: Windows,
                      between: Callable[[], object] | None = None) -> np.ndarray:
    """Return per window the clauses touching it that ``truth`` makes cost (one pass in pieces)."""
    out = np.zeros(windows.n_windows, dtype=np.int64)
    ptr, lits = _plain(network.clause_ptr), _plain(network.clause_lits)
    truth = np.ascontiguousarray(truth, dtype=np.bool_)
    for lo in range(0, network.n_clauses, PIECE):
        hi = min(lo + PIECE, network.n_clauses)
        _costly(ptr, lits, lo, hi, np.asarray(network.weights[lo:hi]),
                np.asarray(network.hard[lo:hi]), truth, windows.window_of, out)
        if between is not None:
            between()
    return out


def share_flips(total: int, costly: np.ndarray) -> np.ndarray:
    """Split ``total`` flips in proportion to ``costly`` (largest remainders; sums to ``total``)."""
    costly = np.asarray(costly, dtype=np.float64)
    s = costly.sum()
    if s <= 0 or total <= 0:
        return np.zeros(len(costly), dtype=np.int64)
    exact = total * costly / s
    got = np.floor(exact).astype(np.int64)
    rest = int(total - got.sum())
    if rest > 0:
        got[np.argsort(-(exact - got), kind="stable")[:rest]] += 1
    return got


def soft_total_in_pieces(network: GroundNetwork) -> float:
    """Sum of ``|w|`` over soft clauses, in pieces (no network-sized temporaries)."""
    total = 0.0
    for lo in range(0, network.n_clauses, PIECE):
        hi = min(lo + PIECE, network.n_clauses)
        w = np.asarray(network.weights[lo:hi])
        total += float(np.abs(w[~np.asarray(network.hard[lo:hi])]).sum())
    return total


def window_budget(max_memory: float | None, n_atoms: int) -> int:
    """Clause occurrences a window may hold under ``max_memory`` (default the grounder's budget)."""
    from mlnlite.grounding.memory import memory_limit

    limit = memory_limit(max_memory)[0]
    # per-atom arrays for the whole run (state, best, labels, windows, work array ...)
    # and the interpreter's own ~300 MB, then half of the rest (page headroom)
    free = max(limit - 40.0 * n_atoms - 3e8, 5e7)
    return int(free / 2 / BYTES_PER_OCCURRENCE)


# The global walk's and sampler's working set over a network on disk
# (mlnlite.inference.disk_order's compact state: the clauses in atom order, a
# true-literal count and a weight code per clause, ~28 bytes a two-literal
# clause) plus their per-atom arrays: what must stay resident for them not to
# re-fault pages at every move.
GLOBAL_BYTES_PER_CLAUSE = 20
GLOBAL_BYTES_PER_LITERAL = 4
GLOBAL_BYTES_PER_ATOM = 48


def global_working_set(network: GroundNetwork) -> float:
    """Bytes the global MaxWalkSAT / Gibbs over ``network`` on disk keeps touching."""
    return (GLOBAL_BYTES_PER_CLAUSE * float(network.n_clauses)
            + GLOBAL_BYTES_PER_LITERAL * float(len(network.clause_lits))
            + GLOBAL_BYTES_PER_ATOM * float(network.n_atoms))


def windows_needed(network: GroundNetwork, max_memory: float | None) -> tuple[bool, float, float]:
    """Return ``(needed, working set, budget)`` of windowed inference over ``network``.

    Needed: the network is on disk and its global state does not fit
    ``max_memory`` (default the grounder's budget).
    """
    from mlnlite.grounding.memory import memory_limit

    need = global_working_set(network)
    limit = memory_limit(max_memory)[0]
    return bool(getattr(network, "path", None)) and need > limit, need, limit


# ----------------------------------------------------------------------- solvers
@dataclass(frozen=True)
class WindowedOutcome:
    """A windowed MaxWalkSAT's or Gibbs run: the final state and its counters."""

    state: np.ndarray
    cost: float
    hard_violations: int
    flips: int
    rounds: int
    windows: int
    components: int
    seconds: float
    timed_out: bool
    marginals: np.ndarray | None = None
    sweeps: int = 0
    setup_seconds: float = 0.0
    checked: Score | None = None  # the final state's score (cost, hard rows, blocks)
    cut_components: int = 0


def _seed(seed: int, *more: int) -> int:
    return int(np.random.SeedSequence([int(seed) % 2**32, *more]).generate_state(1)[0])


def _planned(network: GroundNetwork, plan: Windows | None, window_occurrences: int | None,
             max_memory: float | None, drop: PageDropper) -> Windows:
    """Return ``plan``, or the windows of ``window_occurrences`` (default from ``max_memory``)."""
    if plan is None:
        cap = window_occurrences or window_budget(max_memory, network.n_atoms)
        plan = plan_windows(network, cap, between=drop.release)
    drop.release()
    return plan


def windowed_walksat(
    network: GroundNetwork,
    max_flips: int = 1_000_000,
    rounds: int = 1,
    seed: int = 0,
    max_memory: float | None = None,
    window_occurrences: int | None = None,
    init: np.ndarray | None = None,
    noise: float = 0.5,
    tabu_length: int = 10,
    hard_weight: float | None = None,
    descent: bool = False,
    time_limit: float | None = None,
    progress: Callable[[int], None] | None = None,
    budget: Budget | None = None,
    plan: Windows | None = None,
) -> WindowedOutcome:
    """MaxWalkSAT window by window over a network (on disk, or in memory for tests).

    ``max_flips`` in all, split into ``rounds`` equal rounds and each round's
    among the windows by their costly clauses; ``window_occurrences`` (default
    from ``max_memory``) bounds a window's clause occurrences, or ``plan``
    (from :func:`plan_windows`) gives the windows. The state is the default
    start (all false, each block's first atom true) or ``init``.
    ``hard_weight`` defaults, as for the global walk, to the soft ``|w|`` sum
    plus 10 over the whole network. ``budget`` (a shared deadline and Ctrl-C
    stop, instead of ``time_limit``) is checked between windows and inside
    each window's walk. Returns the final state (each window's best, in the
    last round it was walked) and its score.
    """
    from mlnlite.inference.arrays import default_state
    from mlnlite.inference.budget import Budget
    from mlnlite.inference.map.walksat import solve_walksat
    from mlnlite.inference.scores import score

    t0 = time.perf_counter()
    if budget is None:
        budget = Budget(time_limit)
    drop = PageDropper(network)
    windows = _planned(network, plan, window_occurrences, max_memory, drop)
    state = default_state(network) if init is None else np.array(init, dtype=np.bool_)
    if hard_weight is None:
        hard_weight = 10.0 if network.n_hard == 0 else soft_total_in_pieces(network) + 10.0
    local = np.full(network.n_atoms, -1, dtype=np.int32)
    setup = time.perf_counter() - t0
    flips = 0
    done_rounds = 0
    timed_out = False
    per_round = share_flips(max_flips, np.ones(max(rounds, 1)))
    for r in range(max(rounds, 1)):
        if budget.expired():
            timed_out = True
            break
        costly = costly_per_window(network, state, windows, drop.release)
        share = share_flips(int(per_round[r]), costly)
        if not share.any():
            break
        carry = 0  # flips a window left when its cost reached 0, passed to the next one
        for i in np.flatnonzero(share):
            if budget.expired():
                timed_out = True
                break
            atoms = windows.window(int(i))
            sub, _ = window_network(network, atoms, state, local)
            drop.release()
            want = int(share[i]) + carry
            out = solve_walksat(sub, max_flips=want, noise=noise,
                                tabu_length=tabu_length, seed=_seed(seed, r, int(i)),
                                init=state[atoms], hard_weight=hard_weight,
                                descent=descent, budget=budget)
            state[atoms] = out.state
            carry = want - out.flips if not out.timed_out else 0
            flips += out.flips
            if progress is not None:
                progress(out.flips)
            del sub, out
        done_rounds += 1
        if timed_out:
            break
    got = score(network, state, drop.release)
    drop.release()
    return WindowedOutcome(state, got.cost, got.hard_rows, flips, done_rounds,
                           windows.n_windows, windows.n_components,
                           time.perf_counter() - t0, timed_out, setup_seconds=setup,
                           checked=got, cut_components=windows.cut_components)


def windowed_gibbs(
    network: GroundNetwork,
    sweeps: int | None = 1,
    seed: int = 0,
    max_memory: float | None = None,
    window_occurrences: int | None = None,
    init: np.ndarray | None = None,
    options: object | None = None,
    progress: Callable[[int], None] | None = None,
    burn_in: int = 0,
    budget: Budget | None = None,
    plan: Windows | None = None,
) -> WindowedOutcome:
    """Gibbs sweeps window by window; ``marginals`` are the Rao-Blackwellised averages.

    Each sweep samples every window's atoms once from their conditionals with
    the atoms outside the window at their current values: one systematic-scan
    sweep of the whole network. The chain starts at ``init`` (default: all
    false, each block's first atom true); hard clauses weigh ``1000 + 2 * sum
    |soft w|`` of the whole network, as for :func:`~mlnlite.inference.marginal.gibbs.gibbs`.
    ``burn_in`` sweeps come first and are not counted; then ``sweeps`` are
    (None: until ``budget`` ends). ``budget`` (deadline, Ctrl-C) is checked
    between windows: a sweep it cuts short counts for the windows it reached,
    so an atom's marginal averages the sweeps of its own window (``sweeps``
    is the fewest any window got).
    """
    from mlnlite.inference.arrays import default_state
    from mlnlite.inference.kernels.engine import seed as seed_kernels
    from mlnlite.inference.marginal.gibbs import GibbsKernel
    from mlnlite.inference.options import GibbsOptions
    from mlnlite.inference.scores import score

    if sweeps is None and (budget is None or budget.deadline is None):
        raise ValueError("windowed_gibbs: sweeps=None needs a budget with a deadline")
    t0 = time.perf_counter()
    drop = PageDropper(network)
    windows = _planned(network, plan, window_occurrences, max_memory, drop)
    state = default_state(network) if init is None else np.array(init, dtype=np.bool_)
    opts = options if options is not None else GibbsOptions()
    if opts.hard_weight is None:  # type: ignore[attr-defined]
        import dataclasses

        hw = 1000.0 if network.n_hard == 0 else 1000.0 + 2.0 * soft_total_in_pieces(network)
        opts = dataclasses.replace(opts, hard_weight=hw)  # type: ignore[type-var]
    rb = np.zeros(network.n_atoms)
    counted = np.zeros(windows.n_windows, dtype=np.int64)  # recorded sweeps per window
    local = np.full(network.n_atoms, -1, dtype=np.int32)
    setup = time.perf_counter() - t0
    stopped = False
    s = 0
    while sweeps is None or s < burn_in + sweeps:
        for i in range(windows.n_windows):
            if budget is not None and budget.expired():
                stopped = True
                break
            atoms = windows.window(i)
            sub, _ = window_network(network, atoms, state, local)
            drop.release()
            seed_kernels(_seed(seed, s, i))
            kernel = GibbsKernel(sub, opts)  # type: ignore[arg-type]
            chain = kernel.chain(state[atoms])
            kernel.advance(chain, 1, np.zeros(len(atoms)))
            if s >= burn_in:
                rb[atoms] += kernel.rb
                counted[i] += 1
            state[atoms] = chain[0][0]
            del sub, kernel, chain
        if stopped:
            break
        if progress is not None and s >= burn_in:
            progress(1)
        s += 1
    got = score(network, state, drop.release)
    drop.release()
    per_atom = counted[windows.window_of] if network.n_atoms else np.zeros(0, np.int64)
    marg = np.divide(rb, per_atom, out=np.zeros(network.n_atoms), where=per_atom > 0)
    recorded = int(counted.min()) if windows.n_windows else 0
    return WindowedOutcome(state, got.cost, got.hard_rows, 0, 0, windows.n_windows,
                           windows.n_components, time.perf_counter() - t0, stopped,
                           marginals=marg, sweeps=recorded, setup_seconds=setup,
                           checked=got, cut_components=windows.cut_components)
