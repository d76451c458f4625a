"""Lifted belief propagation (Singla and Domingos 2008; Kersting et al. 2009): approximate.

First the ground network is compressed by colour passing: atoms start with
one colour, clauses with one per (weight, hard); a clause's new colour is its
colour and the multiset of its literals' (atom colour, sign); an atom's is its
colour and the multiset of its clauses' (clause colour, sign) -- until the
number of colours stops growing. Atoms of one colour send and receive the same
messages under loopy BP, so BP runs on the compressed graph: one message per
*edge class* (clause colour, atom colour, sign), raised to the number of such
edges an atom has (counting BP). Multisets are hashed as sums of random 64-bit
keys (a collision, of probability about ``colours^2 / 2^64``, would merge two
colours). With ``compress=False`` the same code is plain ground loopy BP, the
baseline of ``bench/bench_lifted.py``. The marginals are loopy BP's: approximate,
reported so.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.special import logsumexp

from mlnlite._sorted_sets import unique
from mlnlite.errors import MLNError
from mlnlite.grounding.network import GroundNetwork
from mlnlite.inference.results import Marginals

_MASK = np.uint64(0xFFFFFFFFFFFFFFFF)


def _keys(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.integers(0, 2**63, size=n, dtype=np.int64).astype(np.uint64) * np.uint64(2) + 1


def colour_refinement(
    net: GroundNetwork, max_rounds: int = 100, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, int]:
    """Return ``(atom colours, clause colours, rounds)`` of the coarsest stable colouring."""
    rng = np.random.default_rng(seed)
    n_c = net.n_clauses
    lengths = np.diff(net.clause_ptr)
    clause_of_lit = np.repeat(np.arange(n_c), lengths)
    lit_atom = np.abs(net.clause_lits).astype(np.int64) - 1
    lit_sign = (net.clause_lits > 0).astype(np.int64)
    wkey = np.stack([np.where(net.hard, 0.0, net.weights), net.hard.astype(float)], axis=1)
    _, fcol0 = np.unique(wkey, axis=0, return_inverse=True) if n_c else (None, np.zeros(0))
    fcol0 = np.asarray(fcol0, dtype=np.int64).reshape(-1)
    acol = np.zeros(net.n_atoms, dtype=np.int64)
    fcol = fcol0.copy()
    n_colours = -1
    rounds = 0
    for rounds in range(1, max_rounds + 1):  # noqa: B007 - the count is returned
        # Clauses: own start colour and the multiset of (atom colour, sign) of their literals.
        ka = _keys(2 * (int(acol.max(initial=0)) + 1), rng)
        kf = _keys(int(fcol0.max(initial=0)) + 1, rng)
        with np.errstate(over="ignore"):
            h = kf[fcol0].copy()
            np.add.at(h, clause_of_lit, ka[acol[lit_atom] * 2 + lit_sign])
        _, fcol = np.unique(h, return_inverse=True)
        fcol = np.asarray(fcol, dtype=np.int64).reshape(-1)
        # Atoms: own colour and the multiset of (clause colour, sign) of their edges.
        ke = _keys(2 * (int(fcol.max(initial=0)) + 1), rng)
        ko = _keys(int(acol.max(initial=0)) + 1, rng)
        with np.errstate(over="ignore"):
            g = ko[acol].copy()
            np.add.at(g, lit_atom, ke[fcol[clause_of_lit] * 2 + lit_sign])
        _, new = np.unique(g, return_inverse=True)
        new = np.asarray(new, dtype=np.int64).reshape(-1)
        total = int(new.max(initial=-1)) + 1 + int(fcol.max(initial=-1)) + 1
        acol = new
        if total == n_colours:
            break
        n_colours = total
    return acol, fcol, rounds


def lifted_bp(
    net: GroundNetwork,
    *,
    compress: bool = True,
    max_iterations: int = 1000,
    tolerance: float = 1e-10,
    damping: float = 0.0,
    seed: int = 0,
    budget: object | None = None,
) -> Marginals:
    """Return loopy-BP marginals of ``net``'s atoms, on the colour-compressed graph.

    Hard clauses are factors of value 0 when violated. ``stats`` has
    ``approximate=True``, the colours, the iterations and whether messages
    converged (largest change below ``tolerance``). A ``budget``
    (:class:`~mlnlite.inference.budget.Budget`) ends the iterations when it
    expires or is interrupted (``stop_reason`` says which).
    """
    t0 = time.perf_counter()
    if net.n_blocks:
        raise MLNError(
            "lifted BP does not handle `!` blocks (exactly-one constraints)",
            suggestion="use MC-SAT (the default sampler)",
        )
    n_c = net.n_clauses
    lengths = np.diff(net.clause_ptr).astype(np.int64)
    clause_of_lit = np.repeat(np.arange(n_c), lengths)
    lit_atom = np.abs(net.clause_lits).astype(np.int64) - 1
    lit_sign = (net.clause_lits > 0).astype(np.int64)
    if compress:
        acol, fcol, rounds = colour_refinement(net, seed=seed)
    else:
        acol, fcol, rounds = np.arange(net.n_atoms), np.arange(n_c), 0
    t_compress = time.perf_counter() - t0
    n_acol = int(acol.max(initial=-1)) + 1
    n_fcol = int(fcol.max(initial=-1)) + 1
    # Edge classes (clause colour, atom colour, sign) and each atom colour's count of them.
    edge_key = (fcol[clause_of_lit] * max(n_acol, 1) + acol[lit_atom]) * 2 + lit_sign
    classes, edge_class = np.unique(edge_key, return_inverse=True)
    edge_class = np.asarray(edge_class, dtype=np.int64).reshape(-1)
    class_atom_colour = (classes // 2) % max(n_acol, 1)
    rep_atom = np.zeros(n_acol, dtype=np.int64)
    rep_atom[acol[::-1]] = np.arange(net.n_atoms)[::-1]  # first atom of each colour
    on_rep = rep_atom[acol[lit_atom]] == lit_atom
    cnt = np.bincount(edge_class[on_rep], minlength=len(classes)).astype(float)
    # Representative clause of each clause colour, grouped by length for vectorised sums.
    rep_clause = np.zeros(n_fcol, dtype=np.int64)
    rep_clause[fcol[::-1]] = np.arange(n_c)[::-1]
    groups = []
    for k in unique(lengths[rep_clause]) if n_fcol else []:
        cs = rep_clause[lengths[rep_clause] == k]
        idx = net.clause_ptr[cs][:, None] + np.arange(k)[None, :]
        e = edge_class[idx]
        sign = lit_sign[idx].astype(bool)
        assign = ((np.arange(2**k)[:, None] >> np.arange(k)[None, :]) & 1).astype(bool)
        sat = (assign[None, :, :] == sign[:, None, :]).any(axis=2)  # [n, 2^k]
        w = net.weights[cs]
        hard = net.hard[cs][:, None]
        soft = np.where(sat, np.where(net.hard[cs], 0.0, w)[:, None], 0.0)
        logphi = np.where(hard & ~sat, -np.inf, soft)
        groups.append((k, e, assign, logphi))
    n_e = len(classes)
    lm = np.zeros((n_e, 2))  # log message clause class -> atom colour, per value (0, 1)
    converged, it = False, 0
    for it in range(1, max_iterations + 1):  # noqa: B007
        total = np.zeros((n_acol, 2))
        np.add.at(total, class_atom_colour, cnt[:, None] * lm)
        ln = total[class_atom_colour] - lm  # atom colour -> clause class
        new = lm.copy()
        for k, e, assign, logphi in groups:
            inc = ln[e]  # [n, k, 2]
            vals = inc[:, np.arange(k)[None, :], assign.astype(np.int64)]  # [n, 2^k, k]
            full = logphi + vals.sum(axis=2)  # [n, 2^k]
            for p in range(k):
                rest = full - vals[:, :, p]
                for x in (0, 1):
                    sel = assign[:, p] == x
                    new[e[:, p], x] = logsumexp(rest[:, sel], axis=1)
        with np.errstate(invalid="ignore"):
            new = new - logsumexp(new, axis=1, keepdims=True)
            if damping:
                new = (1 - damping) * new + damping * lm
            change = np.nanmax(np.abs(np.exp(new) - np.exp(lm))) if n_e else 0.0
        lm = new
        if change < tolerance:
            converged = True
            break
        if budget is not None and budget.expired():  # type: ignore[attr-defined]
            break
    total = np.zeros((max(n_acol, 0), 2))
    np.add.at(total, class_atom_colour, cnt[:, None] * lm)
    with np.errstate(invalid="ignore"):
        p_colour = np.exp(total[:, 1] - logsumexp(total, axis=1)) if n_acol else np.zeros(0)
    probs = p_colour[acol] if net.n_atoms else np.zeros(0)
    stats: dict[str, object] = {
        "sampler": "lifted-bp" if compress else "bp",
        "approximate": True,
        "atom_colours": n_acol,
        "clause_colours": n_fcol,
        "colour_rounds": rounds,
        "iterations": it,
        "converged": converged,
        "stop_reason": "converged" if converged else (
            "time limit" if budget is not None and budget.expired()  # type: ignore[attr-defined]
            else "iterations"),
        "compress_seconds": t_compress,
        "seconds": time.perf_counter() - t0,
    }
    return Marginals(probs, stats)


__all__ = ["colour_refinement", "lifted_bp"]
