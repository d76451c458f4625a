"""The ``lifted=`` option of the front door: whether to take the exact lifted path.

``"auto"``: the lifted path when :func:`~mlnlite.inference.lifted.liftable.lift`
accepts the model and evidence, else the ground path with one line saying
which formula or evidence broke liftability; ``"on"``: that explanation is an
error; ``"off"``: always ground; ``"bp"``: ground, then approximate lifted
belief propagation (marginals only).
"""

from __future__ import annotations

from collections.abc import Iterable

from mlnlite.errors import MLNValueError
from mlnlite.inference.lifted.liftable import LiftedTheory, NotLiftableError, lift

LIFTED_MODES = ("auto", "on", "off", "bp")


def check_mode(mode: str) -> None:
    """Refuse an unknown ``lifted=`` value."""
    if mode not in LIFTED_MODES:
        raise MLNValueError(
            f"lifted must be one of {', '.join(LIFTED_MODES)}. Got {mode!r} instead."
        )


def try_lift(
    mln: object, db: object, query: object, closed_world: Iterable[str],
    open_world: Iterable[str], mode: str, notes: list[str],
) -> LiftedTheory | None:
    """Return the lifted theory for modes ``auto``/``on`` when liftable, else None.

    Appends the one-line explanation to ``notes`` when ``auto`` falls back;
    raises :class:`NotLiftableError` for ``on``.
    """
    check_mode(mode)
    if mode in ("off", "bp"):
        return None
    try:
        theory = lift(mln, db, query, closed_world, open_world)  # type: ignore[arg-type]
    except NotLiftableError as err:
        if mode == "on":
            raise
        notes.append(f"{err.message}; running the ground path")
        return None
    sizes = ", ".join(f"{t} {n:,}" for t, n in theory.domain_sizes.items() if n)
    notes.append(f"lifted: the model and evidence are liftable (FO^2, unary evidence; {sizes}): "
                 "exact inference by cell decomposition, nothing ground")
    return theory


__all__ = ["LIFTED_MODES", "check_mode", "try_lift"]


def _fallback(err: NotLiftableError, mode: str, notes: list[str]) -> tuple[None, list[str]]:
    """``auto``: replace the "liftable" note by the reason and ground; ``on``: raise."""
    if mode == "on":
        raise err
    notes[:] = [f"{err.message}; running the ground path"]
    return None, notes


def _solve_lifted(
    mln: object, db: object, query: object, closed_world: Iterable[str],
    open_world: Iterable[str], mode: str, solve: object,
) -> tuple[object | None, float, float, list[str]]:
    """Lift, then run ``solve(theory)``; ``(None, ..)`` when the ground path must run.

    Returns the solver's answer, the seconds spent lifting and solving, and the
    notes (the "liftable" line, or the reason the ground path runs instead).
    """
    import time

    notes: list[str] = []
    t0 = time.perf_counter()
    theory = try_lift(mln, db, query, closed_world, open_world, mode, notes)
    if theory is None:
        return None, 0.0, 0.0, notes
    t1 = time.perf_counter()
    try:
        answer = solve(theory)  # type: ignore[operator]
    except NotLiftableError as err:
        _fallback(err, mode, notes)
        return None, 0.0, 0.0, notes
    return answer, t1 - t0, time.perf_counter() - t1, notes


def lifted_marginal_answer(
    mln: object, db: object, query: object, closed_world: Iterable[str],
    open_world: Iterable[str], mode: str,
) -> object:
    """Return ``(MarginalAnswer, notes)`` from the lifted path, or ``(None, notes)``.

    None: the ground path must run (``off``, ``bp``, or ``auto`` on a
    non-liftable model, with the reason in ``notes``).
    """
    import numpy as np

    from mlnlite.inference.front import MarginalAnswer
    from mlnlite.inference.results import Marginals

    def solve(theory: LiftedTheory) -> object:
        # SciPy (the decomposition) is imported only once the model lifts: start-up.
        from mlnlite.inference.lifted.marginals import lifted_marginals

        return lifted_marginals(theory)

    lm, t_lift, t_solve, notes = _solve_lifted(mln, db, query, closed_world, open_world,
                                               mode, solve)
    if lm is None:
        return None, notes
    marg = Marginals(np.zeros(0), dict(lm.stats))  # type: ignore[attr-defined]
    return MarginalAnswer(marg, None, t_lift, t_solve,  # type: ignore[arg-type]
                          notes, lifted=lm), notes


def lifted_map_answer(
    mln: object, db: object, query: object, closed_world: Iterable[str],
    open_world: Iterable[str], mode: str,
) -> object:
    """Return ``(MapAnswer, notes)`` from the lifted path, or ``(None, notes)``."""
    import numpy as np

    from mlnlite.inference.front import MapAnswer
    from mlnlite.inference.results import MapResult

    if mode == "bp":
        raise MLNValueError("lifted='bp' (lifted belief propagation) gives marginals, not MAP")

    def solve(theory: LiftedTheory) -> object:
        from mlnlite.inference.lifted.map import lifted_map

        return lifted_map(theory)

    lm, t_lift, t_solve, notes = _solve_lifted(mln, db, query, closed_world, open_world,
                                               mode, solve)
    if lm is None:
        return None, notes
    res = MapResult(np.zeros(0, dtype=bool), lm.cost, lm.cost, 0.0, True,  # type: ignore[attr-defined]
                    dict(lm.stats))  # type: ignore[attr-defined]
    return MapAnswer(res, None, None, False, t_lift, t_solve,  # type: ignore[arg-type]
                     0.0, notes, lifted=lm), notes
