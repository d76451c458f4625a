"""Cell decomposition of an FO^2 theory: weighted model counting in the domain sizes.

Every constant of type ``t`` takes one *cell* (1-type): a value of each of its
unary atoms ``P(a)`` and reflexive binary atoms ``R(a, a)``. Given the cells of
two constants ``a != b``, the binary atoms between them (``R(a, b)``,
``R(b, a)``) appear in no other grounding, so they sum out into a pairwise
factor ``r[i, j]`` of the two cells alone; a clause's groundings at ``x = y``
and its one-variable clauses give the cell's own weight ``u[i]``. Hence
(Van den Broeck et al. 2011; Beame et al. 2015)::

    Z = sum over cell counts n of  prod_groups multinomial(n_g)
        * prod_i u_i^n_i * prod_{i<j} r_ij^(n_i n_j) * prod_i r_ii^C(n_i, 2)

with one count vector per group of constants that share their unary evidence
(cells the evidence contradicts removed). Cells with the same row of ``r``
are interchangeable: they merge into one *effective* cell whose weight is the
sum of theirs, so smokers-friends has two effective cells and ``n + 1`` terms.
The same decomposition with ``max`` in place of ``sum`` gives the most
probable world (:mod:`mlnlite.inference.lifted.map`). All of it is in log space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import gammaln, logsumexp

from mlnlite.inference.lifted.liftable import LiftedClause, LiftedTheory, NotLiftableError

# Beyond these, the tables or the sum over count vectors would not fit in memory.
MAX_CELL_ATOMS = 12
MAX_PAIR_ATOMS = 12
MAX_TABLE = 2**24
MAX_TERMS = 20_000_000  # entries of the terms x cells count matrix (160 MB)


def _bits(m: int) -> np.ndarray:
    """Every assignment of ``m`` atoms, one row each (bool ``[2^m, m]``)."""
    return ((np.arange(2**m)[:, None] >> np.arange(m)[None, :]) & 1).astype(bool)


@dataclass
class CellSpace:
    """The cells of one type: their atoms, values and log weights ``log_u``."""

    type_name: str
    atoms: list[str]  # unary predicates, then reflexive binary predicates
    bits: np.ndarray  # bool [C, m]
    log_u: np.ndarray  # float [C]: log |weight|
    sign: np.ndarray  # float [C]: -1 for a cell with an odd number of false Skolem atoms

    def column(self, pred: str) -> int:
        """Index of ``pred``'s atom in ``bits``."""
        return self.atoms.index(pred)


@dataclass
class PairTable:
    """The factor between a constant of ``type_a`` (slot 0) and one of ``type_b`` (slot 1).

    ``pair_atoms[k] = (pred, first_slot)``: ``pred(s0, s1)`` when ``first_slot``
    is 0, ``pred(s1, s0)`` when it is 1. ``log_f[i, j, a]`` is the log weight of
    the groundings over both constants when slot 0 has cell ``i``, slot 1 cell
    ``j`` and the pair atoms assignment ``a``.
    """

    type_a: str
    type_b: str
    pair_atoms: list[tuple[str, int]]
    bits: np.ndarray  # bool [A, len(pair_atoms)]
    log_f: np.ndarray  # float [C_a, C_b, A]


def _clause_log_factor(
    clause: LiftedClause, slots: tuple[int, ...], value: object, shape: tuple[int, ...]
) -> np.ndarray:
    """Log factor ``w * [clause true]`` (hard: 0 / -inf) of one grounding.

    ``slots[v]`` is the slot of clause variable ``v``; ``value(pred, slot_args)``
    returns the truth of an atom over slots, broadcastable to ``shape``.
    """
    sat = np.zeros(shape, dtype=bool)
    for lit in clause.literals:
        if lit.predicate == "=":
            truth = np.full(shape, slots[lit.variables[0]] == slots[lit.variables[1]])
        else:
            truth = value(lit.predicate, tuple(slots[v] for v in lit.variables))
        sat = sat | (truth if lit.positive else ~truth)
    if clause.hard:
        return np.where(sat, 0.0, -np.inf)
    return clause.weight * sat


def cell_space(theory: LiftedTheory, type_name: str) -> CellSpace:
    """Return the cells of ``type_name`` with their weights from the one-constant groundings."""
    refl = [p for p, (a, b) in theory.binary.items() if a == b == type_name]
    atoms = list(theory.unary.get(type_name, [])) + refl
    if len(atoms) > MAX_CELL_ATOMS:
        raise NotLiftableError(
            f"not liftable here: type {type_name} has {len(atoms)} unary and reflexive atoms "
            f"per constant (at most {MAX_CELL_ATOMS}: 2^{len(atoms)} cells)"
        )
    bits = _bits(len(atoms))
    log_u = np.zeros(len(bits))

    def value(pred: str, args: tuple[int, ...]) -> np.ndarray:
        return bits[:, atoms.index(pred)]

    for c in theory.clauses:
        if all(t == type_name for t in c.var_types) and c.var_types:
            # One variable: its grounding at the constant; two of this type: the x = y one.
            log_u = log_u + _clause_log_factor(c, (0,) * len(c.var_types), value, log_u.shape)
    sign = np.ones(len(bits))
    for k, pred in enumerate(atoms):
        if pred in theory.negative_predicates:
            sign = np.where(bits[:, k], sign, -sign)
    return CellSpace(type_name, atoms, bits, log_u, sign)


def pair_table(theory: LiftedTheory, a: CellSpace, b: CellSpace) -> PairTable:
    """Return the pairwise factor table between a constant of ``a`` and a distinct one of ``b``."""
    ta, tb = a.type_name, b.type_name
    pair_atoms: list[tuple[str, int]] = []
    for p, (x, y) in theory.binary.items():
        if (x, y) == (ta, tb):
            pair_atoms.append((p, 0))  # p(s0, s1)
        if (x, y) == (tb, ta):
            pair_atoms.append((p, 1))  # p(s1, s0); both orientations when ta == tb
    if len(pair_atoms) > MAX_PAIR_ATOMS:
        raise NotLiftableError(
            f"not liftable here: {len(pair_atoms)} binary atoms between two constants of types "
            f"{ta}, {tb} (at most {MAX_PAIR_ATOMS})"
        )
    bits = _bits(len(pair_atoms))
    shape = (len(a.bits), len(b.bits), len(bits))
    if math.prod(shape) > MAX_TABLE:
        raise NotLiftableError(
            f"not liftable here: the pairwise table of types {ta}, {tb} has "
            f"{math.prod(shape):,} entries (at most {MAX_TABLE:,})"
        )
    index = {atom: k for k, atom in enumerate(pair_atoms)}
    space = (a, b)

    def value(pred: str, args: tuple[int, ...]) -> np.ndarray:
        if len(args) == 1 or args[0] == args[1]:
            s = args[0]
            col = space[s].bits[:, space[s].column(pred)]
            return col[:, None, None] if s == 0 else col[None, :, None]
        first = args[0]
        return bits[:, index[(pred, first)]][None, None, :]

    log_f = np.zeros(shape)
    for c in theory.clauses:
        if len(c.var_types) != 2:
            continue
        t0, t1 = c.var_types
        if (t0, t1) == (ta, tb):
            log_f = log_f + _clause_log_factor(c, (0, 1), value, shape)
        if (t0, t1) == (tb, ta):
            log_f = log_f + _clause_log_factor(c, (1, 0), value, shape)
    return PairTable(ta, tb, pair_atoms, bits, log_f)


@dataclass
class Decomposition:
    """Cells of every type pooled, merged into effective cells, and their count vectors.

    ``eff_members[k]`` are the pooled cells of effective cell ``k``,
    ``eff_weights[k]`` their normalised weights within it (sum semiring), or a
    one-hot of the best one (max semiring). ``eff_group[k] = (type, group)``.
    ``counts[t, k]`` is term ``t``'s count of constants in effective cell ``k``,
    ``log_terms[t]`` its log weight.
    """

    spaces: dict[str, CellSpace]
    tables: dict[tuple[str, str], PairTable]
    offsets: dict[str, int]
    log_r: np.ndarray  # pooled [C, C] (sum or max over the pair atoms)
    eff_members: list[np.ndarray]
    eff_weights: list[np.ndarray]
    eff_group: list[tuple[str, int]]
    log_weight_eff: np.ndarray
    L: np.ndarray  # effective [K, K]
    counts: np.ndarray  # float [T, K]
    log_terms: np.ndarray  # float [T]: log |term|
    semiring: str = "sum"
    term_signs: np.ndarray | None = None  # float [T]: +-1 (Skolem predicates' -1 weights)

    @property
    def log_z(self) -> float:
        """``log`` of the sum (or the max) of the terms; -inf when it is not positive."""
        if not len(self.log_terms):
            return -np.inf
        if self.semiring == "max":
            return float(np.max(self.log_terms))
        value, sign = logsumexp(self.log_terms, b=self.signs, return_sign=True)
        return float(value) if sign > 0 else -np.inf

    @property
    def signs(self) -> np.ndarray:
        """Each term's sign."""
        return np.ones(len(self.log_terms)) if self.term_signs is None else self.term_signs


def _compositions(n: int, k: int) -> np.ndarray:
    """Every vector of ``k`` non-negative integers summing to ``n`` (int64 ``[T, k]``)."""
    if k == 0:
        return np.zeros((1 if n == 0 else 0, 0), dtype=np.int64)
    if k == 1:
        return np.array([[n]], dtype=np.int64)
    if k == 2:
        first = np.arange(n, -1, -1, dtype=np.int64)
        return np.stack([first, n - first], axis=1)
    parts = []
    for first in range(n, -1, -1):
        rest = _compositions(n - first, k - 1)
        parts.append(np.concatenate([np.full((len(rest), 1), first), rest], axis=1))
    return np.concatenate(parts)


def _n_compositions(n: int, k: int) -> int:
    return math.comb(n + k - 1, k - 1) if k else (1 if n == 0 else 0)


def decompose(theory: LiftedTheory, semiring: str = "sum") -> Decomposition:
    """Return the cell decomposition of ``theory`` (``semiring``: ``"sum"`` or ``"max"``)."""
    spaces = {t: cell_space(theory, t) for t in theory.types}
    offsets, total = {}, 0
    for t in theory.types:
        offsets[t] = total
        total += len(spaces[t].bits)
    log_r = np.zeros((total, total))
    tables: dict[tuple[str, str], PairTable] = {}
    reduce = (lambda x: logsumexp(x, axis=2)) if semiring == "sum" else (
        lambda x: np.max(x, axis=2))
    for i, ta in enumerate(theory.types):
        for tb in theory.types[i:]:
            if not theory.groups[ta].constants or not theory.groups[tb].constants:
                continue
            tab = pair_table(theory, spaces[ta], spaces[tb])
            tables[(ta, tb)] = tab
            with np.errstate(invalid="ignore"):
                block = reduce(tab.log_f) if tab.log_f.shape[2] else np.zeros(tab.log_f.shape[:2])
            oa, ob = offsets[ta], offsets[tb]
            log_r[oa:oa + block.shape[0], ob:ob + block.shape[1]] = block
            log_r[ob:ob + block.shape[1], oa:oa + block.shape[0]] = block.T
    if semiring == "max" and theory.negative_predicates:
        raise NotLiftableError(
            "not liftable here: MAP with EXIST (Skolem predicates weigh -1, which the "
            "(max, +) decomposition cannot use)"
        )
    pooled_u = np.concatenate([spaces[t].log_u for t in theory.types]) if total else np.zeros(0)
    pooled_sign = (np.concatenate([spaces[t].sign for t in theory.types]) if total
                   else np.zeros(0))
    eff_members, eff_weights, eff_group, log_weight_eff, eff_sign = [], [], [], [], []
    group_sizes: list[tuple[int, int]] = []  # (n_g, K_g) in order
    for t in theory.types:
        space, tg = spaces[t], theory.groups[t]
        sizes = tg.sizes
        for g, fixed in enumerate(tg.fixed):
            ok = np.isfinite(space.log_u)
            for pred, val in fixed.items():
                ok &= space.bits[:, space.column(pred)] == val
            cells = np.flatnonzero(ok) + offsets[t]
            # Interchangeable cells: identical rows of r (computed by the same operations,
            # so equal rows are bitwise equal) and the same sign. Cells of opposite signs
            # (Skolem predicates, EXIST) are never pooled: a pool whose signed weights
            # cancel has no weight to normalise by, yet its members' atoms still count
            # in the marginals' numerators (pooling them lost those terms).
            rows = np.column_stack([log_r[cells], pooled_sign[cells]])
            k_before = len(eff_members)
            if len(cells):
                _, inverse = np.unique(rows, axis=0, return_inverse=True)
                inverse = np.asarray(inverse).reshape(-1)
                for cls in range(int(inverse.max()) + 1):
                    members = cells[inverse == cls]
                    lu = pooled_u[members]
                    sgn = 1.0
                    if semiring == "sum":
                        total_u, sgn = logsumexp(lu, b=pooled_sign[members], return_sign=True)
                        total_u = float(total_u)
                        if sgn == 0:
                            continue  # the cells' signed weights cancel: none can be used
                        weights = pooled_sign[members] * sgn * np.exp(lu - total_u)
                    else:
                        total_u = float(np.max(lu))
                        weights = (np.arange(len(lu)) == int(np.argmax(lu))).astype(float)
                    eff_members.append(members)
                    eff_weights.append(weights)
                    eff_group.append((t, g))
                    log_weight_eff.append(total_u)
                    eff_sign.append(float(sgn))
            group_sizes.append((int(sizes[g]), len(eff_members) - k_before))
    K = len(eff_members)
    rep = np.array([m[0] for m in eff_members], dtype=np.int64)
    L = log_r[np.ix_(rep, rep)] if K else np.zeros((0, 0))
    n_terms = 1
    for n, k in group_sizes:
        n_terms *= _n_compositions(n, k)
        # The count matrix is terms x cells floats, with a few temporaries of its size.
        if n_terms * max(K, 1) > MAX_TERMS:
            raise NotLiftableError(
                f"not liftable here: {n_terms:,} cell-count vectors over {K} effective cells "
                f"(at most {MAX_TERMS:,} entries; unary evidence splits the constants into "
                "groups with several cells each)"
            )
    counts = np.zeros((1, 0), dtype=np.float64)
    log_mult = np.zeros(1)
    for n, k in group_sizes:
        comp = _compositions(n, k).astype(np.float64)
        lm = gammaln(n + 1) - gammaln(comp + 1).sum(axis=1) if semiring == "sum" else (
            np.zeros(len(comp)))
        t_old = len(counts)
        counts = np.concatenate(
            [np.repeat(counts, len(comp), axis=0), np.tile(comp, (t_old, 1))], axis=1)
        log_mult = (log_mult[:, None] + lm[None, :]).reshape(-1)
    log_terms = log_mult + _log_weight(counts, np.asarray(log_weight_eff, dtype=float), L)
    negative = np.asarray(eff_sign, dtype=float) < 0
    signs = None
    if negative.any():
        signs = np.where(counts[:, negative].sum(axis=1) % 2 == 1, -1.0, 1.0)
    return Decomposition(
        spaces, tables, offsets, log_r, eff_members, eff_weights, eff_group,
        np.asarray(log_weight_eff, dtype=float), L, counts, log_terms, semiring, signs,
    )


def _log_weight(N: np.ndarray, log_u: np.ndarray, L: np.ndarray) -> np.ndarray:
    """``N @ log_u + sum_{k<l} N_k N_l L_kl + sum_k C(N_k, 2) L_kk`` per row, -inf-safe."""
    if N.shape[1] == 0:
        return np.zeros(len(N))
    finite = np.isfinite(L)
    Lf = np.where(finite, L, 0.0)
    out = N @ log_u + 0.5 * np.einsum("tk,kl,tl->t", N, Lf, N) - 0.5 * N @ np.diag(Lf)
    if not finite.all():
        bad = np.zeros(len(N), dtype=bool)
        for k, m in zip(*np.nonzero(~finite), strict=True):
            bad |= (N[:, k] * (N[:, m] - (1 if k == m else 0))) > 0
        out[bad] = -np.inf
    return out


__all__ = ["CellSpace", "Decomposition", "PairTable", "cell_space", "decompose", "pair_table"]


def unsatisfiable_error(theory: LiftedTheory, what: str) -> Exception:
    """Return the error for a theory without any world.

    It names the first hard clause that, with the hard clauses before it and
    the evidence, leaves no world.
    """
    from dataclasses import replace

    from mlnlite.errors import UnsatisfiableError

    hard = [c for c in theory.clauses if c.hard] if not theory.negative_predicates else []
    for k in range(len(hard)):
        dec = decompose(replace(theory, clauses=hard[: k + 1]), "max")
        if not len(dec.log_terms) or not np.isfinite(np.max(dec.log_terms)):
            return UnsatisfiableError(
                f"the hard formulas and the evidence have no world in common ({what}): "
                f"`{hard[k].text}` cannot hold together with the evidence and the hard "
                "clauses before it", clause=hard[k].text,
            )
    return UnsatisfiableError(
        f"the hard formulas and the evidence have no world in common ({what})")
