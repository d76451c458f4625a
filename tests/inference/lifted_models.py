"""Random liftable (FO^2, unary evidence) models as .mln/.db text, for the lifted tests."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from mlnlite.io import parse_db, parse_mln
from mlnlite.logic.cnf import model_clauses
from mlnlite.logic.model import Domains
from mlnlite.logic.syntax import Var


@dataclass
class RandomModel:
    """A model's text, its evidence text, the query and the constants of each type."""

    mln_text: str
    db_text: str
    query: list[str]
    constants: dict[str, list[str]]

    def parse(self) -> tuple[object, object]:
        mln = parse_mln(self.mln_text)
        return mln, parse_db(self.db_text, mln)

    def renamed(self, perm_seed: int) -> tuple[RandomModel, dict[str, str]]:
        """The same model with every constant renamed and the enumeration order shuffled."""
        rng = np.random.default_rng(perm_seed)
        mapping: dict[str, str] = {}
        new_consts: dict[str, list[str]] = {}
        for t, names in self.constants.items():
            order = rng.permutation(len(names))
            new_consts[t] = [f"Q{t}x{int(i)}" for i in order]
            for old, i in zip(names, order, strict=True):
                mapping[old] = f"Q{t}x{int(i)}"
        text = self.mln_text
        db = self.db_text
        # Longest names first so that A1 does not rewrite part of A10.
        for old in sorted(mapping, key=len, reverse=True):
            db = db.replace(f"({old})", f"({mapping[old]})")
        head, _, rest = text.partition("\n\n")
        decl = "\n".join(
            f"{t} = {{{', '.join(sorted(new_consts[t]))}}}" for t in self.constants
        )
        return RandomModel(decl + "\n\n" + rest, db, self.query, new_consts), mapping


@st.composite
def random_models(draw: st.DrawFn, max_atoms: int = 14) -> RandomModel:
    n_types = 1 if draw(st.integers(0, 4)) else 2
    types = [f"T{i}" for i in range(n_types)]
    unary = [(f"U{i}", draw(st.sampled_from(types))) for i in range(draw(st.integers(1, 3)))]
    binary = [
        (f"B{i}", draw(st.sampled_from(types)), draw(st.sampled_from(types)))
        for i in range(draw(st.integers(0, 2)))
    ]
    sizes = {t: draw(st.integers(1, 6)) for t in types}

    def n_atoms() -> int:
        return sum(sizes[t] for _, t in unary) + sum(sizes[a] * sizes[b] for _, a, b in binary)

    while n_atoms() > max_atoms:
        t = max(types, key=lambda t: sizes[t])
        if sizes[t] == 1:
            binary.pop()
        else:
            sizes[t] -= 1
    constants = {t: [f"{t}c{i}" for i in range(sizes[t])] for t in types}
    # Non-query predicates are closed-world: a unary one carries evidence, a binary one
    # without evidence is false everywhere.
    closed = {p for p, _ in unary[1:] if draw(st.integers(0, 4)) == 0}
    closed |= {p for p, _, _ in binary if draw(st.integers(0, 5)) == 0}
    formulas = []
    for _ in range(draw(st.integers(1, 4))):
        var_types = {"x": draw(st.sampled_from(types))}
        if draw(st.booleans()):
            var_types["y"] = draw(st.sampled_from(types))
        options = [f"{p}({v})" for p, t in unary for v, vt in var_types.items() if vt == t]
        for p, a, b in binary:
            for v, w in itertools.product(var_types, repeat=2):
                if var_types[v] == a and var_types[w] == b:
                    options.append(f"{p}({v},{w})")
        if not options:
            continue
        k = draw(st.integers(1, min(3, len(options))))
        atoms = draw(st.lists(st.sampled_from(options), min_size=k, max_size=k, unique=True))
        used = {v for a in atoms for v in var_types if f"({v}" in a or f",{v})" in a}
        if "y" in used and "x" in used and var_types["x"] == var_types["y"] and draw(
                st.integers(0, 3)) == 0:
            atoms.append("x = y")
        lits = [a if draw(st.booleans()) else (f"!({a})" if "=" in a else f"!{a}")
                for a in atoms]
        if draw(st.integers(0, 7)) == 0:
            formulas.append(" v ".join(lits) + ".")
            continue
        w = draw(st.floats(-2.0, 2.0, allow_nan=False).map(lambda x: round(x, 2)))
        joiner = " ^ " if len(lits) > 1 and draw(st.booleans()) else " v "
        formulas.append(f"{w} {joiner.join(lits)}")
    if binary and draw(st.integers(0, 2)) == 0:
        formulas.append(_existential(draw, unary, binary))
    decl = "\n".join(f"{t} = {{{', '.join(constants[t])}}}" for t in types)
    preds = [f"{p}({t})" for p, t in unary] + [f"{p}({a}, {b})" for p, a, b in binary]
    text = decl + "\n\n" + "\n".join(preds) + "\n" + "\n".join(formulas) + "\n"
    ev = []
    for p, t in unary:
        for c in constants[t]:
            v = draw(st.integers(0, 3 if p not in closed else 1))
            if v == 1:
                ev.append(f"{p}({c})")
            elif v == 2:
                ev.append(f"!{p}({c})")
    query = [p for p, _ in unary if p not in closed] + [
        p for p, _, _ in binary if p not in closed]
    if not query:
        query = [unary[0][0]]
    return RandomModel(text, "\n".join(ev) + "\n", query, constants)


def _existential(draw: st.DrawFn, unary: list, binary: list) -> str:
    """A formula with EXIST y over one free x: hard of any shape, or a one-clause soft one."""
    p, a, b = draw(st.sampled_from(binary))
    flipped = draw(st.booleans())
    x_type, y_type = (b, a) if flipped else (a, b)
    atom = f"{p}(y,x)" if flipped else f"{p}(x,y)"
    if draw(st.booleans()):
        atom = "!" + atom
    ys = [q for q, t in unary if t == y_type]
    xs = [q for q, t in unary if t == x_type]
    if draw(st.booleans()):  # hard
        body = atom
        if ys and draw(st.booleans()):
            body = f"({atom} ^ {'!' if draw(st.booleans()) else ''}{draw(st.sampled_from(ys))}(y))"
        head = f"{draw(st.sampled_from(xs))}(x) => " if xs and draw(st.booleans()) else ""
        return f"{head}EXIST y {body}."
    w = draw(st.floats(-2.0, 2.0, allow_nan=False).map(lambda v: round(v, 2)))
    body = atom
    if ys and draw(st.booleans()):
        body = f"({atom} v {draw(st.sampled_from(ys))}(y))"
    return f"{w} EXIST y {body}"


def brute_force_log_z(mln: object, db: object, closed: set[str]) -> float:
    """log Z over every unknown atom by enumerating worlds, from the first-order clauses."""
    domains = Domains.build(mln, [db])
    atoms: dict[tuple[str, tuple[str, ...]], int] = {}
    fixed: dict[tuple[str, tuple[str, ...]], bool] = {}
    for name, decl in mln.predicates.items():
        doms = [domains.constants(t) for t in decl.arg_types]
        for args in itertools.product(*doms):
            v = db.value(name, args)
            if v == "absent":
                if name in closed:
                    fixed[(name, args)] = False
                else:
                    atoms[(name, args)] = len(atoms)
            else:
                fixed[(name, args)] = bool(v)
    m = len(atoms)
    worlds = ((np.arange(2**m)[:, None] >> np.arange(m)[None, :]) & 1).astype(bool)
    total = np.zeros(2**m)
    for c in model_clauses(mln, domains):
        names = c.variables
        types = c.types
        for combo in itertools.product(*[domains.constants(types[v]) for v in names]):
            env = dict(zip(names, combo, strict=True))
            sat = np.zeros(2**m, dtype=bool)
            for lit in c.literals:
                args = tuple(env[t.name] if isinstance(t, Var) else t.name for t in lit.atom.args)
                if lit.atom.predicate == "=":
                    truth = np.full(2**m, args[0] == args[1])
                elif (lit.atom.predicate, args) in fixed:
                    truth = np.full(2**m, fixed[(lit.atom.predicate, args)])
                else:
                    truth = worlds[:, atoms[(lit.atom.predicate, args)]]
                sat |= truth if lit.positive else ~truth
            total += np.where(sat, 0.0, -np.inf) if c.hard else c.weight * sat
    from scipy.special import logsumexp

    return float(logsumexp(total))
