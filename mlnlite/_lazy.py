"""Lazy package exports (PEP 562): a name's module is imported when the name is first used.

Why: ``import mlnlite`` and the command line must start in a fraction of a second,
while numba, SciPy's optimisers and the solvers take a second or more to import. A
package lists what it offers with :func:`lazy_exports`; ``package.Name`` imports
the defining module on first access and caches the value in the package.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable


def lazy_exports(
    package: str, exports: dict[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """Return a package's ``__getattr__`` and ``__dir__`` for ``{name: defining module}``.

    Examples
    --------
    In a package's ``__init__.py``::

        __getattr__, __dir__ = lazy_exports(__name__, {"ground": "mlnlite.grounding"})
    """

    def lazy_getattr(name: str) -> object:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        setattr(sys.modules[package], name, value)  # later look-ups skip this function
        return value

    def lazy_dir() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return lazy_getattr, lazy_dir
