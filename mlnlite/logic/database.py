"""Evidence for one possible world: the values of ground atoms and functions.

A :class:`Database` is what :mod:`mlnlite.io.db_reader` reads from ``.db`` text
and what the grounder and the learners consume. It is data-model, not I/O, so it
lives here, below every layer that uses it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Database:
    """Evidence for one possible world.

    ``atoms[pred]`` maps argument tuples (constant names) to a value: ``1.0``
    true, ``0.0`` false, ``None`` unknown, or a probability in (0, 1) for soft
    evidence. ``functions[f]`` maps argument tuples to the function's value.
    A later line about the same atom overrides an earlier one.
    """

    atoms: dict[str, dict[tuple[str, ...], float | None]] = field(default_factory=dict)
    functions: dict[str, dict[tuple[str, ...], str]] = field(default_factory=dict)
    type_constants: dict[str, list[str]] = field(default_factory=dict)
    source: str = "<evidence>"
    warnings: list[str] = field(default_factory=list)

    def set(self, pred: str, args: tuple[str, ...], value: float | None) -> None:
        """Record an atom's value."""
        self.atoms.setdefault(pred, {})[args] = value

    def value(self, pred: str, args: tuple[str, ...]) -> float | None | str:
        """Return the recorded value, or ``"absent"``."""
        return self.atoms.get(pred, {}).get(args, "absent")

    @property
    def n_atoms(self) -> int:
        """Number of atoms the database mentions."""
        return sum(len(v) for v in self.atoms.values())

    # ------------------------------------------------------------ tables
    @classmethod
    def from_frames(
        cls, frames: Mapping[str, Any], mln: Any, source: str = "<tables>"
    ) -> Database:
        """Return the evidence of ``{predicate: table}`` (DataFrames, Arrow tables, dicts).

        See :mod:`mlnlite.logic.tables` for the table form and its checks.
        """
        from mlnlite.logic.tables import database_from_frames

        return database_from_frames(frames, mln, cls, source)

    @classmethod
    def from_duckdb(cls, path_or_connection: Any, mln: Any) -> Database:
        """Return the evidence in a DuckDB file or connection (tables named after predicates)."""
        from mlnlite.logic.tables import database_from_duckdb

        return database_from_duckdb(path_or_connection, mln, cls)

    def to_duckdb(self, path_or_connection: Any, mln: Any | None = None) -> None:
        """Write the evidence to a DuckDB file or connection (read back, numbered the same)."""
        from mlnlite.logic.tables import database_to_duckdb

        database_to_duckdb(self, path_or_connection, mln)

    def to_frames(self, mln: Any | None = None) -> dict[str, Any]:
        """Return ``{predicate: DataFrame}`` with argument columns and a ``truth`` column."""
        from mlnlite.logic.tables import database_to_frames

        return database_to_frames(self, mln)
