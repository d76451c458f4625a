"""Random clauses in search form over a small smokers vocabulary, for the structure tests.

Shared by ``test_flat.py`` and ``test_fast_paths.py`` (imported by name: this folder's
``conftest.py`` puts it on ``sys.path``, as for ``planted.py``).
"""

from __future__ import annotations

from hypothesis import strategies as st

from mlnlite.learning.structure.clauses import Lit

DECL = "Smokes(person)\nCancer(person)\nFriends(person, person)\nLikes(person, food)\nSunny()\n"
PREDS = ["Smokes", "Cancer", "Friends", "Likes", "Sunny"]
TYPES = {
    "Smokes": ("person",),
    "Cancer": ("person",),
    "Friends": ("person", "person"),
    "Likes": ("person", "food"),
    "Sunny": (),
}
CONSTANTS = {"person": ["A", "C"], "food": ["F2"]}  # C is absent from test_flat's second database


@st.composite
def clauses(draw, max_literals: int = 4):
    """A clause in search form: variables numbered by first use, any literal allowed."""
    types: dict[int, str] = {}
    out: list[Lit] = []
    for _ in range(draw(st.integers(1, max_literals))):
        if out and draw(st.integers(0, 3)) == 0:  # a literal's atom again, of either sign
            lit = draw(st.sampled_from(out))
            out.append(Lit(lit.pred, draw(st.booleans()), lit.args))
            continue
        # Predicates used already come up more often: repeats of a predicate (of both
        # signs) are where the tautology and duplicate rules apply.
        pred = draw(st.sampled_from(PREDS + [lit.pred for lit in out] * 2))
        args: list[object] = []
        for ty in TYPES[pred]:
            same = [v for v, t in types.items() if t == ty]
            kind = draw(st.sampled_from(["old", "new", "const"] if same else ["new", "const"]))
            if kind == "old":
                args.append(draw(st.sampled_from(same)))
            elif kind == "new":
                v = len(types)
                types[v] = ty
                args.append(v)
            else:
                args.append(draw(st.sampled_from(CONSTANTS[ty])))
        out.append(Lit(pred, draw(st.booleans()), tuple(args)))
    return tuple(out)
