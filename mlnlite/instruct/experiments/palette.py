"""One colour per learner in every figure: the palette the plots and the notebooks use.

A learner's colour comes from its family (SMDP-Q, IF, kNN-only, ...: the first
prefix rule its label matches) and, within the family, a shade and a line style
fixed by the label's place among the family's labels in the experiment registry.
So ``"IF z=0.1"`` has the same colour and style in every figure it is in, and two
learners of one figure never look alike. Reference lines are black or grey and
drawn behind the curves (:data:`REFERENCE_ZORDER`).
"""

from __future__ import annotations

import hashlib
from functools import lru_cache

from matplotlib.colors import to_hex, to_rgb

# (label test, family colour): the first rule a label matches gives its family.
# A rule is a prefix, or "*text" for labels containing text.
FAMILIES: tuple[tuple[str, str], ...] = (
    ("*calibrated", "#e377c2"),  # calibrated confidences (pink)
    ("*QThresh", "#8c6d31"),  # Algorithm 1 with the thesis's conf(Q) (ochre)
    ("checked", "#bcbd22"),  # the model checked by Q (olive)
    ("chase", "#8c564b"),  # the Game's CHASE classifier (brown)
    ("SMDP-Q", "#1f77b4"),  # the baseline (blue)
    ("Q+instr", "#d62728"),  # SMDP-Q following instructions (red)
    ("kNN-only", "#2ca02c"),  # green
    ("PolicyShaping", "#9467bd"),  # purple
    ("TAMER+RL", "#7f3b08"),  # dark brown
    ("DOS", "#17becf"),  # cyan
    ("Pi+Q", "#393b79"),  # navy
    ("Phi+Q", "#637939"),  # dark olive
    ("Pi+Phi+Q", "#ff7f0e"),  # the Sorter's IF (orange)
    ("IF", "#ff7f0e"),  # the instruction framework (orange)
)
OTHER = "#7f7f7f"
# The instruction framework at each domain's default setting: one learner, drawn alike
# (the family's first colour and a solid line) in every domain's figures.
ALIASES = {
    "IF (Pi+Phi+Q)": "IF",
    "Pi+Phi+Q": "IF",
    "IF z=0.1": "IF",
    # The same learner (the default IF, zeta 0.1) under the names of other experiments.
    "IF clean": "IF",
    "IF scale-free clean z=0.1": "IF",
    "IF scale-free noisy z=0.1": "IF noisy z=0.1",
}
# Shades (mixed towards black < 0, white > 0) and line styles of a family's members.
SHADES = (0.0, -0.35, 0.4, -0.6)
STYLES = ("-", "--", "-.", ":")
# More dash patterns for a family's members 16-63 (the first 16 keep their looks;
# 24-39 since session 9, when the IF family passed 32 members; 40-63 since session
# 10, when it passed 40).
EXTRA_STYLES = (
    (0, (5, 1)),
    (0, (3, 1, 1, 1, 1, 1)),
    (0, (8, 2)),
    (0, (1, 2)),
    (0, (6, 2, 1, 2)),
    (0, (4, 1, 4, 1, 1, 1)),
    (0, (2, 1)),
    (0, (7, 1, 1, 1)),
    (0, (3, 3)),
    (0, (5, 1, 1, 1, 1, 1, 1, 1)),
    (0, (10, 3)),
    (0, (2, 2, 6, 2)),
)
# Who chose an option (Fig 4.5 and the Transporter's sources), in every figure.
SOURCE_COLORS = {
    "instruction": "#d62728",
    "model": "#ff7f0e",
    "pi-MLN": "#ff7f0e",
    "Phi-MLN": "#9467bd",
    "q": "#1f77b4",
    "Q-learner": "#1f77b4",
    "explore": "#bcbd22",
    "exploration": "#bcbd22",
}
REFERENCE_ZORDER = 1  # optimum lines and bands, behind the curves
CURVE_ZORDER = 3


def family(label: str) -> str:
    """Return the colour of the family ``label`` belongs to (rules of one colour: one family)."""
    for rule, colour in FAMILIES:
        if (rule[1:] in label) if rule.startswith("*") else label.startswith(rule):
            return colour
    return OTHER


@lru_cache(maxsize=1)
def _known_members() -> dict[str, tuple[str, ...]]:
    """Return per family the shipped labels, in registry order (their shade indices)."""
    from mlnlite.instruct.experiments.catalog import EXPERIMENTS

    members: dict[str, list[str]] = {family("IF"): ["IF"]}
    for exp in EXPERIMENTS.values():
        for spec in exp.learners:
            name = ALIASES.get(spec.label, spec.label)
            fam = members.setdefault(family(name), [])
            if name not in fam:
                fam.append(name)
    return {k: tuple(v) for k, v in members.items()}


def _member_index(label: str) -> int:
    label = ALIASES.get(label, label)
    known = _known_members().get(family(label), ())
    if label in known:
        return known.index(label)
    # A label no shipped experiment has: a stable index from its text.
    return len(known) + int(hashlib.sha256(label.encode()).hexdigest(), 16) % 7


def style(label: str) -> dict[str, object]:
    """Return matplotlib keyword arguments (``color``, ``ls``, ``zorder``) of a learner's curve."""
    base = family(label)
    k = _member_index(label)
    shade = SHADES[k % len(SHADES)]
    rgb = to_rgb(base)
    target = 1.0 if shade > 0 else 0.0
    mixed = tuple(c + abs(shade) * (target - c) for c in rgb)
    return {
        "color": to_hex(mixed),
        "ls": _line_style(k),
        "zorder": CURVE_ZORDER,
    }


def _line_style(k: int) -> object:
    """Return member ``k``'s line style: with its shade, distinct for k < 64 in a family."""
    n = len(SHADES) * len(STYLES)
    if k < n:
        return STYLES[(k // len(SHADES) + k) % len(STYLES)]
    return EXTRA_STYLES[((k - n) // len(SHADES)) % len(EXTRA_STYLES)]


def color(label: str) -> str:
    """Return the colour of a learner's curve."""
    return str(style(label)["color"])
