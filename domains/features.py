"""Named state features and projections onto subsets of them (thesis 2.3).

A state of a domain is an integer vector (the Gymnasium observation). A
:class:`FeatureSpace` names groups of its columns: the Game's feature ``agent``
is the pair of columns ``(agent_x, agent_y)``, as the thesis writes
``(x, y)_agent``. A :class:`Projection` is ``rho_D'`` for a subset ``D'`` of
feature names: it maps a state to the tuple of the chosen features' values and to
one integer key (mixed radix), which is what the tabular learners index by.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from mlnlite.errors import MLNValueError

_INT64_MAX = np.iinfo(np.int64).max


@dataclass(frozen=True)
class Feature:
    """One named feature: the observation columns it spans and their sizes.

    Parameters
    ----------
    name : str
        Feature name, unique within its space.
    columns : tuple of int
        Columns of the observation vector that make up the feature.
    sizes : tuple of int
        Number of values of each column (values are ``0 .. size - 1``).
    """

    name: str
    columns: tuple[int, ...]
    sizes: tuple[int, ...]

    @property
    def cardinality(self) -> int:
        """Number of distinct values of the feature."""
        return int(np.prod(self.sizes, dtype=object))


@dataclass(frozen=True)
class FeatureSpace:
    """The named features of one domain's observation vector.

    Parameters
    ----------
    features : tuple of Feature
        The features, in the order in which a state lists them.
    """

    features: tuple[Feature, ...]
    _by_name: dict[str, Feature] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_by_name", {f.name: f for f in self.features})
        if len(self._by_name) != len(self.features):
            raise MLNValueError("Feature names of a FeatureSpace must be unique.")

    @property
    def names(self) -> tuple[str, ...]:
        """Feature names in state order."""
        return tuple(f.name for f in self.features)

    def __getitem__(self, name: str) -> Feature:
        try:
            return self._by_name[name]
        except KeyError:
            raise MLNValueError(
                f"Unknown feature {name!r}; the features are {', '.join(self.names)}."
            ) from None

    def as_dict(self, obs: Sequence[int] | np.ndarray) -> dict[str, int | tuple[int, ...]]:
        """Return the state as ``{feature name: value}`` (tuples for multi-column features)."""
        out: dict[str, int | tuple[int, ...]] = {}
        for f in self.features:
            vals = tuple(int(obs[c]) for c in f.columns)
            out[f.name] = vals[0] if len(vals) == 1 else vals
        return out

    def projection(self, names: Iterable[str] | None = None) -> Projection:
        """Return the projection onto ``names`` (all features when None)."""
        chosen = self.names if names is None else tuple(names)
        return Projection(self, chosen)


class Projection:
    """The coordinate projection ``rho_D'`` onto a subset ``D'`` of features.

    Parameters
    ----------
    space : FeatureSpace
        The space the projected states come from.
    names : sequence of str
        The feature names ``D'``, in the order the projected tuple lists them.

    Notes
    -----
    Two states are in the same block of the partition ``K_D'`` (thesis eq. 2.3)
    exactly when their keys are equal. Keys are mixed-radix integers over the
    chosen columns, so they must fit in a signed 64-bit integer; a projection
    whose space is larger raises :class:`~mlnlite.errors.MLNValueError`.
    """

    def __init__(self, space: FeatureSpace, names: Sequence[str]) -> None:
        if len(names) == 0:
            raise MLNValueError("A projection needs at least one feature name.")
        if len(set(names)) != len(names):
            raise MLNValueError(f"Projection feature names repeat: {list(names)}.")
        self.space = space
        self.names: tuple[str, ...] = tuple(names)
        cols: list[int] = []
        sizes: list[int] = []
        for n in self.names:
            f = space[n]
            cols.extend(f.columns)
            sizes.extend(f.sizes)
        total = int(np.prod(sizes, dtype=object))
        if total > _INT64_MAX:
            raise MLNValueError(
                f"The projection onto {list(self.names)} has {total} states, more than a "
                "64-bit key can index; project onto fewer features."
            )
        self.size = total
        self.columns = np.asarray(cols, dtype=np.int64)
        mult = np.ones(len(sizes), dtype=np.int64)
        for i in range(len(sizes) - 2, -1, -1):
            mult[i] = mult[i + 1] * sizes[i + 1]
        self.multipliers = mult

    def __call__(self, obs: Sequence[int] | np.ndarray) -> tuple[int, ...]:
        """Return the projected state as a tuple of column values."""
        return tuple(int(obs[c]) for c in self.columns)

    def key(self, obs: Sequence[int] | np.ndarray) -> int:
        """Return the integer key of the projected state."""
        return int(np.dot(np.asarray(obs, dtype=np.int64)[self.columns], self.multipliers))

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Projection)
            and other.space == self.space
            and other.names == self.names
        )

    def __hash__(self) -> int:
        return hash((self.space.names, self.names))

    def __repr__(self) -> str:
        return f"Projection({list(self.names)})"


def feature_atoms(space: FeatureSpace, obs: Sequence[int] | np.ndarray) -> list[str]:
    """Return a state as Alchemy evidence lines, one unary atom per feature value.

    The generic evidence form: feature ``weight`` with value 7 becomes
    ``Weight(V7)``; a multi-column feature gives one argument per column
    (``Agent(V2, V3)``). Domains with a relational reading (the Sorter) have
    their own, richer form.
    """
    lines = []
    for f in space.features:
        args = ", ".join(f"V{int(obs[c])}" for c in f.columns)
        pred = f.name[:1].upper() + f.name[1:]
        lines.append(f"{pred}({args})")
    return lines
