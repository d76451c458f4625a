"""Writing an output file all at once: a temporary file in the same folder, then a rename.

Every file mlnlite writes for a user (``infer -r``, ``learnwts -o``,
``learnstruct -o``, ``ground --wcnf/--cnf``) goes through :func:`atomic_output`,
so a kill, a Ctrl-C or a full disk mid-write leaves the earlier file as it was
(never an empty or half-written one), and two processes writing one path give
one whole file or the other, never an interleaving. (A SIGKILL can leave the
hidden temporary file ``.NAME.PID.XXXX.tmp`` beside the target; the target is
intact.) ``os.replace`` is atomic
within one file system, which is why the temporary file sits beside the target.

A target that is not a regular file (``/dev/stdout``, ``/dev/full``, a FIFO)
cannot be renamed over, so it is written in place. A write that fails becomes
an :class:`~mlnlite.errors.MLNFileError` naming the flag and the file.
"""

from __future__ import annotations

import errno
import os
import secrets
import stat
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import TextIO

from mlnlite.errors import MLNFileError

__all__ = ["atomic_output", "write_text_atomic"]


def _write_error(flag: str, path: str | Path, err: OSError, kept: bool = True) -> MLNFileError:
    what = f"{flag} {path}" if flag else str(path)
    reason = err.strerror or str(err)
    hint = None
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        hint = "free some space or write elsewhere" + (
            "; an earlier file of that name is kept" if kept else ""
        )
    elif err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        hint = "write to a folder you can write to"
    return MLNFileError(f"{what}: cannot write: {reason}", suggestion=hint)


def _is_special(path: str) -> bool:
    """Say whether the path is an existing target that is not a regular file (a device, a FIFO)."""
    try:
        return not stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


@contextmanager
def atomic_output(
    path: str | Path, flag: str = "", binary: bool = False
) -> Iterator[TextIO]:
    """Yield a stream whose content replaces ``path`` only when the block ends normally.

    Parameters
    ----------
    path : str or Path
        The file to write. A symbolic link is followed: the file it points to is replaced.
    flag : str, optional
        The command-line flag that named the file (``-r``), for the error message.
    binary : bool, default False
        Yield a binary stream (for writers of binary formats such as Parquet).

    Raises
    ------
    MLNFileError
        When the temporary file cannot be created, written, flushed or renamed
        (the target is left as it was).
    """
    target = os.path.realpath(os.fspath(path))
    if _is_special(target):
        try:
            with open(target, "wb") if binary else open(target, "w", encoding="utf-8") as fh:
                yield fh
        except OSError as err:
            raise _write_error(flag, path, err, kept=False) from None
        return
    folder, name = os.path.split(target)
    tmp = os.path.join(folder, f".{name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    mode = None
    with suppress(OSError):
        mode = stat.S_IMODE(os.stat(target).st_mode)
    try:
        stream = (_open_temporary_binary if binary else _open_temporary)(tmp)
    except OSError as err:
        raise _write_error(flag, path, err) from None
    done = False
    try:
        with stream as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        if mode is not None:
            os.chmod(tmp, mode)  # keep an existing file's permissions
        os.replace(tmp, target)
        done = True
    except OSError as err:
        raise _write_error(flag, path, err) from None
    finally:
        if not done:
            with suppress(OSError):
                os.unlink(tmp)


def _open_temporary(tmp: str) -> TextIO:
    """Create ``tmp`` (it must not exist) for writing text."""
    # Mode 0o666 minus the umask, as a plain open() would create the file.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    return os.fdopen(fd, "w", encoding="utf-8")


def _open_temporary_binary(tmp: str) -> TextIO:
    """Create ``tmp`` (it must not exist) for writing bytes (Parquet, say)."""
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    return os.fdopen(fd, "wb")  # type: ignore[return-value]


def write_text_atomic(path: str | Path, text: str, flag: str = "") -> None:
    """Replace ``path`` with ``text`` through :func:`atomic_output`."""
    with atomic_output(path, flag) as fh:
        fh.write(text)
