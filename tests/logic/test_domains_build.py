"""``Domains.build`` numbers constants as one ``Domains.add`` per typed constant does.

The oracle is the plain loop over :func:`mlnlite.logic.model.typed_constants`
(every argument of every atom, then the database's typed constants, then its
functions' arguments and values), one ``add`` each; random models and
databases (hypothesis) with enumerated and open types, repeated types in one
declaration, constants shared between types and declared constants.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from mlnlite.io import parse_mln
from mlnlite.logic.database import Database
from mlnlite.logic.model import Domains, typed_constants

MODEL = """\
t = {A, B}
u
v
P(u)
R(u, t)
S(v, u, u)
T(v, v)
Q
"""
ARITY = {"P": ("u",), "R": ("u", "t"), "S": ("v", "u", "u"), "T": ("v", "v"), "Q": ()}
NAMES = ["A", "B", "C", "D", "E", "F", "G"]


@st.composite
def databases(draw):
    db = Database()
    for _ in range(draw(st.integers(0, 40))):
        pred = draw(st.sampled_from(sorted(ARITY)))
        args = tuple(draw(st.sampled_from(NAMES)) for _ in ARITY[pred])
        db.set(pred, args, draw(st.sampled_from([1.0, 0.0, None, 0.5])))
    for ty in draw(st.lists(st.sampled_from(["u", "v", "t"]), unique=True, max_size=2)):
        db.type_constants[ty] = draw(st.lists(st.sampled_from(NAMES), max_size=3))
    return db


def _reference(mln, dbs) -> Domains:
    d = Domains()
    for t, enum in mln.types.items():
        d.of_type.setdefault(t, [])
        for c in enum or ():
            d.add(t, c)
    for t, consts in mln.type_constants.items():
        for c in consts:
            d.add(t, c)
    for db in dbs:
        for t, c in typed_constants(mln, db):
            d.add(t, c)
    return d


@settings(max_examples=150, deadline=None)
@given(st.lists(databases(), max_size=3), st.booleans())
def test_build_numbers_constants_as_one_add_each(dbs, with_constants):
    text = MODEL + ("1.0 P(C) v S(x, D, y)\n" if with_constants else "")
    mln = parse_mln(text)
    got, want = Domains.build(mln, dbs), _reference(mln, dbs)
    assert got.constant_names == want.constant_names
    assert got.constant_ids == want.constant_ids
    assert got.of_type == want.of_type
    # Still a working Domains: adding more numbers as the reference does.
    for d in (got, want):
        d.add("v", "Z")
        d.add("u", "A")
    assert got.of_type == want.of_type and got.constant_names == want.constant_names
