"""The one exception tree of mlnlite.

Every error a user can cause derives from :class:`MLNError`. Errors that point
into a file carry a :class:`SourceLocation`, so the command line can print
``file:line:col: message``, the offending source line and a caret under the
column, without a traceback. Library code raises; only the CLI exits.
"""

from __future__ import annotations

from dataclasses import dataclass

# Characters of the source line echoed on each side of an error's column.
ECHO_WINDOW = 60


@dataclass(frozen=True)
class SourceLocation:
    """A position in a source file (line and column are 1-based)."""

    file: str
    line: int
    column: int
    source_line: str = ""

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


class MLNError(Exception):
    """Base class of every error mlnlite raises on bad input or impossible requests."""

    def __init__(
        self,
        message: str,
        location: SourceLocation | None = None,
        suggestion: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.location = location
        self.suggestion = suggestion

    def __str__(self) -> str:
        text = self.message
        if self.location is not None:
            text = f"{self.location}: {text}"
        if self.suggestion:
            text = f"{text} ({self.suggestion})"
        return text

    def render(self) -> str:
        """Return the message a person reads: one located line, the source line and a caret."""
        lines = [f"error: {self}"]
        loc = self.location
        if loc is not None and loc.source_line:
            src = loc.source_line.rstrip("\n")
            col = max(loc.column - 1, 0)
            # A long line (a 1 MB formula) is shown as a window around the column.
            lo = max(0, col - ECHO_WINDOW)
            hi = min(len(src), col + ECHO_WINDOW)
            shown = ("..." if lo else "") + src[lo:hi] + ("..." if hi < len(src) else "")
            col = col - lo + (3 if lo else 0)
            lines.append(f"    {shown}")
            # Tabs are kept so the caret lines up under the same character.
            pad = "".join(c if c == "\t" else " " for c in shown[:col])
            lines.append(f"    {pad}^")
        return "\n".join(lines)


class MLNSyntaxError(MLNError):
    """Unbalanced parentheses, an unexpected token or character."""


class MLNFileError(MLNError):
    """A file that is missing, unreadable, not UTF-8, or an include that cannot be found."""


class MLNDeclarationError(MLNError):
    """Wrong arity, an undeclared predicate or function, a duplicate declaration."""


class MLNTypeError(MLNError):
    """A variable used at two types, or a constant outside its enumerated type."""


class MLNFormulaError(MLNError):
    """A formula that cannot be given a meaning (weighted and hard, free variables in EXIST...)."""


class MLNEvidenceError(MLNError):
    """An evidence atom that does not fit the model (unknown predicate, arity, probability)."""


class MLNGroundingError(MLNError):
    """Grounding would exceed the configured size, or evidence cannot be grounded."""


class MLNTimeLimitError(MLNError):
    """A time limit reached before there was any result to keep."""


class MemoryBudgetError(MLNError):
    """Work whose estimated memory is above the ``--max-memory`` budget, refused before allocating.

    Carries the estimate and the budget in bytes.
    """

    def __init__(self, message: str, estimate: float, limit: float, **kwargs: object) -> None:
        super().__init__(message, **kwargs)  # type: ignore[arg-type]
        self.estimate = float(estimate)
        self.limit = float(limit)


class GroundingTooLargeError(MLNGroundingError):
    """The grounding estimate is above the allowed size; carries the estimate and the limit.

    Callers that can fall back (lazy inference) test for this type instead of
    matching the message.
    """

    def __init__(self, message: str, estimate: float, limit: float, **kwargs: object) -> None:
        super().__init__(message, **kwargs)  # type: ignore[arg-type]
        self.estimate = float(estimate)
        self.limit = float(limit)


class UnsatisfiableError(MLNError):
    """Evidence and hard clauses contradict each other; names one violated clause."""

    def __init__(self, message: str, clause: str | None = None, **kwargs: object) -> None:
        super().__init__(message, **kwargs)  # type: ignore[arg-type]
        self.clause = clause


class MLNValueError(MLNError, ValueError):
    """A parameter outside its allowed range (scikit-learn's message shape)."""


def check_param(name: str, owner: str, value: object, ok: bool, allowed: str) -> None:
    """Raise the one message shape for a bad parameter when ``ok`` is false."""
    if not ok:
        raise MLNValueError(
            f"The '{name}' parameter of {owner} must be {allowed}. Got {value!r} instead."
        )
