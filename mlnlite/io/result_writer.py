"""Writing inference results in Alchemy's ``.result`` format, and reading them back.

One atom a line: ``Smokes(Anna) 0.7312`` for marginals (four decimals; mlnlite
does *not* apply Alchemy's smoothing ``(p * 10000 + 0.5) / 10001``, so atoms
decided by evidence print as exactly 0 or 1), ``Smokes(Anna) 1`` for MAP with
every query atom (``-a``), and only the names of the true atoms for MAP ``-m``.
A result that is not complete (Ctrl-C) starts with one comment line,
``// partial: ...``; :func:`read_result` skips ``//`` lines, as the ``.mln``
and ``.db`` readers do. A complete result has no comment, as Alchemy writes it.
The rows come from :func:`mlnlite.grounding.network.query_values`; this module
knows only text, so the I/O layer does not depend on the grounding layer.
Files are replaced whole (:func:`mlnlite.io.atomic.atomic_output`).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

from mlnlite.errors import MLNFileError, MLNSyntaxError, SourceLocation
from mlnlite.io.atomic import write_text_atomic


def format_rows(rows: Iterable[tuple[str, float]], mode: str) -> list[str]:
    """Return the lines of a result file; ``mode`` is ``marginal``, ``all`` or ``true``."""
    if mode == "marginal":
        return [f"{name} {value:.4f}" for name, value in rows]
    if mode == "all":
        return [f"{name} {int(round(value))}" for name, value in rows]
    if mode == "true":
        return [name for name, value in rows if value >= 0.5]
    raise ValueError(f"unknown result mode {mode!r}")


def write_result(
    target: str | Path | TextIO,
    rows: Iterable[tuple[str, float]],
    mode: str = "marginal",
    header: str | None = None,
    flag: str = "",
) -> int:
    """Write rows in ``.result`` format to a path or an open text stream; return atoms written.

    ``header``, when given, becomes a first ``// header`` comment line (used for
    ``partial: ...``). A path is replaced atomically; ``flag`` names it in errors.
    """
    lines = format_rows(rows, mode)
    head = f"// {header}\n" if header else ""
    text = head + "".join(line + "\n" for line in lines)
    if isinstance(target, (str, Path)):
        write_text_atomic(target, text, flag)
    else:
        target.write(text)
    return len(lines)


def read_result(path: str | Path) -> tuple[list[tuple[str, float]], list[str]]:
    """Read a ``.result`` file: ``(rows, comments)``.

    A line is ``Atom value`` or a bare ``Atom`` (MAP ``-m``: value 1); ``//``
    lines are comments (returned without the ``//``) and blank lines are skipped.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise MLNFileError(f"cannot read result file {p}: {err}") from None
    rows: list[tuple[str, float]] = []
    comments: list[str] = []
    for n, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("//"):
            comments.append(s[2:].strip())
            continue
        parts = s.rsplit(None, 1)
        if len(parts) == 2 and not parts[1].endswith(")"):
            try:
                rows.append((parts[0], float(parts[1])))
            except ValueError:
                raise MLNSyntaxError(
                    f"bad probability {parts[1]!r}",
                    location=SourceLocation(str(p), n, len(parts[0]) + 2, line),
                ) from None
        else:
            rows.append((s, 1.0))
    return rows, comments
