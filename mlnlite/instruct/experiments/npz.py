"""Loading an experiment's ``.npz`` arrays safely: no pickle, one clear error.

``numpy.load`` with ``allow_pickle=False`` refuses pickled data (running it
would execute whatever the file holds); the refusal, a truncated or non-zip
file and an unreadable one all become an :class:`~mlnlite.errors.MLNFileError`
naming the file, instead of numpy's ValueError or zipfile's BadZipFile.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from mlnlite.errors import MLNFileError

__all__ = ["load_npz"]


def load_npz(path: str | Path) -> dict[str, np.ndarray]:
    """Return every array of an ``.npz`` file, read without pickle.

    Raises
    ------
    FileNotFoundError
        The file is missing (the caller knows what that means).
    MLNFileError
        The file is unreadable, not an ``.npz`` archive, or holds pickled
        (object) arrays.
    """
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as data:
            # Read every array now: an object array only fails when it is accessed.
            return {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise  # the caller says what a missing file means
    except ValueError as err:
        pickled = "pickle" in str(err).lower()
        raise MLNFileError(
            f"{p} holds pickled data, which mlnlite does not load (it could run code)"
            if pickled
            else f"{p} is not an array archive mlnlite wrote ({err})",
            suggestion="re-run the experiment to write it again",
        ) from None
    except (OSError, zipfile.BadZipFile, EOFError) as err:
        raise MLNFileError(
            f"{p} cannot be read as an .npz archive ({err})",
            suggestion="re-run the experiment to write it again",
        ) from None
