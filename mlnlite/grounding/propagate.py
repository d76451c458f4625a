"""Propagation of hard unit clauses and blocks, then simplification of the network.

A hard clause with one open literal forces that literal; a block with a true
atom forces the rest false, and a block with one open atom forces it true.
Rounds repeat until nothing new is forced. Forced atoms leave the network
(query atoms among them are reported as fixed); satisfied clauses are dropped
and falsified literals removed. A hard clause or a block left with no way to be
satisfied is an :class:`UnsatisfiableError` naming it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mlnlite._sorted_sets import unique
from mlnlite.errors import UnsatisfiableError
from mlnlite.grounding.network import FixedAtoms, GroundNetwork


def propagate_units(net: GroundNetwork) -> GroundNetwork:
    """Return ``net`` with hard units and blocks propagated (itself if nothing is forced)."""
    if not net.hard.any() and net.n_blocks == 0:
        return net  # nothing can be forced: no pass over the clauses
    value = forced_values(net)
    if not (value >= 0).any():
        return net
    return _simplify(net, value)


def forced_values(net: GroundNetwork) -> np.ndarray:
    """Return each atom's value forced by ``net``'s hard clauses and blocks (1, 0; -1 free).

    Only hard clauses and blocks force anything, so ``net`` may hold just those
    (the out-of-core grounder passes its hard clauses alone, then simplifies the
    soft ones as they stream with :func:`simplify_rows`).
    """
    n = net.n_atoms
    value = np.full(n, -1, dtype=np.int8)
    ptr = net.clause_ptr
    nonempty = np.diff(ptr) > 0
    hard_rows = np.flatnonzero(net.hard & nonempty)
    # Only hard clauses force anything: their literals, gathered once (rows in order).
    lens = (ptr[hard_rows + 1] - ptr[hard_rows]).astype(np.int64)
    h_ptr = np.zeros(len(hard_rows) + 1, dtype=np.int64)
    np.cumsum(lens, out=h_ptr[1:])
    lit_at = np.arange(h_ptr[-1], dtype=np.int64) + np.repeat(ptr[hard_rows] - h_ptr[:-1], lens)
    lits = net.clause_lits[lit_at].astype(np.int64)
    atom = np.abs(lits) - 1
    positive = lits > 0
    row_of_lit = np.repeat(np.arange(len(hard_rows)), lens)
    if net.n_blocks:
        bptr = net.block_ptr[:-1]
        owner = np.repeat(np.arange(net.n_blocks), np.diff(net.block_ptr))
    while True:
        v = value[atom]
        lit_true = (v >= 0) & ((v == 1) == positive)
        lit_open = v < 0
        if len(hard_rows):
            sat = np.logical_or.reduceat(lit_true, h_ptr[:-1])
            n_open = np.add.reduceat(lit_open.astype(np.int64), h_ptr[:-1])
        else:
            sat = np.zeros(0, bool)
            n_open = np.zeros(0, np.int64)
        dead = hard_rows[~sat & (n_open == 0)]
        if len(dead):
            _unsat_clause(net, int(dead[0]))
        is_unit = ~sat & (n_open == 1)
        units = hard_rows[is_unit]
        forced_atoms: list[np.ndarray] = []
        forced_vals: list[np.ndarray] = []
        if len(units):
            # The open literal of each unit clause.
            mask = is_unit[row_of_lit] & lit_open
            forced_atoms.append(atom[mask])
            forced_vals.append(positive[mask].astype(np.int8))
        if net.n_blocks:
            bv = value[net.block_atoms]
            n_true = np.add.reduceat((bv == 1).astype(np.int64), bptr)
            n_unk = np.add.reduceat((bv < 0).astype(np.int64), bptr)
            bad = np.flatnonzero((n_true > 1) | ((n_true == 0) & (n_unk == 0)))
            if len(bad):
                _unsat_block(net, int(bad[0]))
            off = (n_true[owner] == 1) & (bv < 0)
            on = (n_true[owner] == 0) & (n_unk[owner] == 1) & (bv < 0)
            forced_atoms += [
                net.block_atoms[off].astype(np.int64),
                net.block_atoms[on].astype(np.int64),
            ]
            forced_vals += [np.zeros(int(off.sum()), np.int8), np.ones(int(on.sum()), np.int8)]
        if not forced_atoms or sum(len(a) for a in forced_atoms) == 0:
            break
        fa = np.concatenate(forced_atoms)
        fv = np.concatenate(forced_vals)
        # Two units forcing one atom both ways contradict each other.
        order = np.lexsort((fv, fa))
        fa, fv = fa[order], fv[order]
        clash = np.flatnonzero((fa[1:] == fa[:-1]) & (fv[1:] != fv[:-1]))
        if len(clash):
            bad_atom = int(fa[clash[0]])
            rows = units[np.isin(units, _rows_with_atom(net, bad_atom))]
            _unsat_clause(net, int(rows[0]) if len(rows) else int(units[0]), bad_atom)
        value[fa] = fv
    return value


def _rows_with_atom(net: GroundNetwork, a: int) -> np.ndarray:
    hit = np.abs(net.clause_lits) - 1 == a
    rows = np.repeat(np.arange(net.n_clauses), np.diff(net.clause_ptr))
    return unique(rows[hit])


def _unsat_clause(net: GroundNetwork, c: int, atom: int | None = None) -> None:
    origin = net.origin_text[net.clause_origin[c]] if net.origin_text else "?"
    extra = f" (atom {net.atom_name(atom)} is forced both ways)" if atom is not None else ""
    raise UnsatisfiableError(
        f"the hard clauses cannot all hold given the evidence: ground clause "
        f"'{net.clause_text(c)}' of '{origin}' is violated{extra}",
        clause=origin,
    )


def _unsat_block(net: GroundNetwork, b: int) -> None:
    names = ", ".join(net.atom_name(int(a)) for a in net.block(b)[:4])
    raise UnsatisfiableError(
        f"the block {{{names}{', ...' if len(net.block(b)) > 4 else ''}}} cannot have exactly "
        "one true atom given the hard clauses and the evidence",
        clause=names,
    )


def simplify_rows(
    value: np.ndarray, new_id: np.ndarray, ptr: np.ndarray, lits: np.ndarray,
    weights: np.ndarray, hard: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Apply forced values to clauses in CSR form (``ptr``, signed 1-based ``lits``).

    Returns ``(keep_clause, new_ptr, new_lits, lost)``: the clauses that stay
    (neither satisfied nor constant), their open literals renumbered by
    ``new_id`` (the free atoms' new 0-based ids), and the positive weight of
    soft clauses the forced values falsify. Rows keep their order, so a
    network simplified in chunks is the network simplified at once.
    """
    lits = lits.astype(np.int64)
    n = len(ptr) - 1
    atom = np.abs(lits) - 1
    v = value[atom]
    lit_true = (v >= 0) & ((v == 1) == (lits > 0))
    lit_open = v < 0
    starts = ptr[:-1]
    nonempty = np.diff(ptr) > 0
    if len(lits):
        # reduceat of an empty row reads the next row's first literal: mask those rows.
        sat = np.logical_or.reduceat(lit_true, np.minimum(starts, len(lits) - 1)) & nonempty
        n_open = np.add.reduceat(lit_open.astype(np.int64),
                                 np.minimum(starts, len(lits) - 1)) * nonempty
    else:
        sat = np.zeros(n, bool)
        n_open = np.zeros(n, np.int64)
    keep_clause = ~sat
    # A soft clause whose literals are all false is a constant: it leaves the network.
    violated_soft = keep_clause & (n_open == 0) & ~hard
    lost = float(np.where(weights[violated_soft] > 0, weights[violated_soft], 0).sum())
    keep_clause &= n_open > 0
    row = np.repeat(np.arange(n), np.diff(ptr))
    keep_lit = keep_clause[row] & lit_open
    new_lits = lits[keep_lit]
    new_lits = np.sign(new_lits) * (new_id[np.abs(new_lits) - 1] + 1)
    counts = np.bincount(row[keep_lit], minlength=n)[keep_clause]
    new_ptr = np.concatenate([[0], np.cumsum(counts)])
    return keep_clause, new_ptr, new_lits, lost


def remaining_blocks(
    block_ptr: np.ndarray, block_atoms: np.ndarray, value: np.ndarray, new_id: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Return the blocks left once atoms are fixed (``value`` 0/1, ``-1`` free), renumbered.

    A block loses its fixed atoms; one with a true atom is decided and goes, as
    does one with no free atom left. All blocks at once: a loop over thousands
    of blocks cost more than the rest of the propagation.
    """
    n_blocks = len(block_ptr) - 1
    members = np.asarray(block_atoms, dtype=np.int64)
    block_of = np.repeat(np.arange(n_blocks), np.diff(block_ptr))
    decided = np.zeros(n_blocks, dtype=bool)
    decided[block_of[value[members] == 1]] = True
    rest = (value[members] < 0) & ~decided[block_of]
    sizes = np.bincount(block_of[rest], minlength=n_blocks)
    bptr = np.concatenate([[0], np.cumsum(sizes[sizes > 0])]).astype(np.int64)
    return bptr, new_id[members[rest]].astype(np.int64)


def _simplify(net: GroundNetwork, value: np.ndarray) -> GroundNetwork:
    free = value < 0
    new_id = np.cumsum(free) - 1
    keep_clause, ptr, new_lits, lost = simplify_rows(
        value, new_id, net.clause_ptr, net.clause_lits, net.weights, net.hard)
    bptr, batoms = remaining_blocks(net.block_ptr, net.block_atoms, value, new_id)
    fixed_q = (value >= 0) & net.is_query
    fixed = _append_fixed(net, np.flatnonzero(fixed_q), value)
    stats = dict(net.stats)
    stats["propagated_atoms"] = float((value >= 0).sum())
    stats["evidence_violated_soft_weight"] = stats.get("evidence_violated_soft_weight", 0.0) + lost
    return replace(
        net,
        atom_predicate=net.atom_predicate[free],
        atom_args=net.atom_args[free],
        is_query=net.is_query[free],
        clause_ptr=ptr,
        clause_lits=new_lits,
        weights=net.weights[keep_clause],
        hard=net.hard[keep_clause],
        clause_origin=net.clause_origin[keep_clause],
        multiplicity=net.multiplicity[keep_clause],
        block_ptr=bptr,
        block_atoms=batoms,
        truth=None if net.truth is None else net.truth[free],
        fixed_query=fixed,
        stats=stats,
    )


def _append_fixed(net: GroundNetwork, atoms: np.ndarray, value: np.ndarray) -> FixedAtoms | None:
    old = net.fixed_query
    if len(atoms) == 0:
        return old
    preds = net.atom_predicate[atoms]
    args = net.atom_args[atoms]
    vals = value[atoms] == 1
    if old is None:
        return FixedAtoms(preds, args, vals)
    width = max(old.args.shape[1], args.shape[1])
    pad = lambda a: np.pad(a, ((0, 0), (0, width - a.shape[1])), constant_values=-1)  # noqa: E731
    return FixedAtoms(
        np.concatenate([old.predicate, preds]),
        np.concatenate([pad(old.args), pad(args)]),
        np.concatenate([old.value, vals]),
    )
