"""The core episode loop specialised per set of hooks, as generated source that numba caches.

:func:`mlnlite.instruct._qkernels.run_controlled` takes the domain's, the
controller's and the instructor's kernels as arguments, and numba cannot cache
a function that does (each worker of a pool would compile it again, 5-10 s).
So for each set of hooks that can be imported by name (module-level numba
functions), :func:`specialised` writes a small module whose one function is
``run_controlled``'s own body with the hooks named as module globals, and
compiles it with ``cache=True``: a later process with the same hooks loads it
from numba's cache. The loop's source stays in one place (this module copies
it from ``run_controlled`` through :mod:`ast`, it is never written by hand).

Where the files go: ``$NUMBA_CACHE_DIR/mlnlite-loops`` when numba's cache
folder is set, else ``$XDG_CACHE_HOME/mlnlite/loops`` (``~/.cache/...``). A file
is rewritten only when its text changes, since numba keys its cache on the
source file's time stamp. The text carries a fingerprint of the files the hooks
come from and of every project module they reach (numba functions' modules and
imported modules, transitively), so editing a hook or any of its callees
recompiles the loop: numba alone would not see a callee change.
Hooks that cannot be imported by name (a function made inside another), or a
cache folder that cannot be written, fall back to the uncached loop.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
import sysconfig
import types
from pathlib import Path
from typing import Any

from numba.core.registry import CPUDispatcher

from mlnlite.instruct import _qkernels as qk

_LOOPS: dict[tuple[int, ...], Any] = {}
_FILES: dict[str, str] = {}  # path -> sha256 of its bytes, once per process
_OWN: dict[str, bool] = {}  # module name -> project code (not an installed library)
# Installed libraries and the standard library: not followed by the fingerprint.
_LIBRARY_DIRS = tuple(
    str(Path(p).resolve())
    for p in {sysconfig.get_paths()[k] for k in ("stdlib", "platstdlib", "purelib", "platlib")}
)


def loop_dir() -> Path:
    """Return the folder of the generated loops (see the module docstring)."""
    numba_dir = os.environ.get("NUMBA_CACHE_DIR")
    if numba_dir:
        return Path(numba_dir) / "mlnlite-loops"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mlnlite" / "loops"


def _name_of(fn: Any) -> tuple[str, str] | None:
    """Return ``(module, name)`` under which ``fn`` can be imported, or None."""
    if not isinstance(fn, CPUDispatcher):
        return None
    py = fn.py_func
    mod, name = py.__module__, py.__qualname__
    if "." in name or "<" in name:
        return None
    try:
        found = getattr(importlib.import_module(mod), name, None)
    except ImportError:
        return None
    return (mod, name) if found is fn else None


def _file_hash(path: str) -> str:
    if path not in _FILES:
        _FILES[path] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return _FILES[path]


def _own_module(mod: types.ModuleType) -> bool:
    """Return whether ``mod`` is project code (a source file outside the installed libraries)."""
    own = _OWN.get(mod.__name__)
    if own is None:
        f = getattr(mod, "__file__", None)
        own = bool(f) and not os.path.realpath(f).startswith(_LIBRARY_DIRS)
        _OWN[mod.__name__] = own
    return own


def _fingerprint(modules: set[str]) -> str:
    """Hash the files of ``modules`` and of every project module they reach, transitively.

    From each module: its numba functions' modules and the project modules it
    imports, and so on (numba's ``cache=True`` would not see a callee's change in
    another file, at any depth). Installed libraries (numba, numpy, ...) are
    left out: their files do not change under a worker.
    """
    seen: set[str] = set()
    todo = [sys.modules[n] for n in modules]
    files: set[str] = set()
    while todo:
        mod = todo.pop()
        if mod.__name__ in seen:
            continue
        seen.add(mod.__name__)
        files.add(inspect.getfile(mod))
        for value in list(vars(mod).values()):
            if isinstance(value, CPUDispatcher):
                value = sys.modules.get(value.py_func.__module__)
            is_new = isinstance(value, types.ModuleType) and value.__name__ not in seen
            if is_new and _own_module(value):
                todo.append(value)
    h = hashlib.sha256()
    for f in sorted(files):
        h.update(f.encode())
        h.update(_file_hash(f).encode())
    return h.hexdigest()


def _loop_body() -> tuple[list[str], str]:
    """Return the hook parameters and the body of ``run_controlled`` as a function ``run``."""
    tree = ast.parse(inspect.getsource(qk.run_controlled.py_func))
    fn = tree.body[0]
    assert isinstance(fn, ast.FunctionDef)
    n_hooks = len(qk.LoopHooks._fields)
    hooks = [a.arg for a in fn.args.args[:n_hooks]]
    fn.args.args = fn.args.args[n_hooks:]
    for a in fn.args.args:
        a.annotation = None
    fn.decorator_list = []
    fn.returns = None
    fn.name = "run"
    return hooks, ast.unparse(fn)


def _header(names: list[tuple[str, str]]) -> str:
    """Return the generated module's text above the loop: fingerprint and imports.

    The fingerprint covers this module and ``run_controlled``'s, so two headers
    that agree belong to the same body: a worker that finds its header in the
    file need not rebuild the body (``inspect`` and ``ast`` cost 0.1-0.2 s).
    """
    n_hooks = len(qk.LoopHooks._fields)
    params = qk.run_controlled.py_func.__code__.co_varnames[:n_hooks]
    lines = [
        f"# Generated by {__name__} from {qk.__name__}.run_controlled; do not edit.",
        "# fingerprint: " + _fingerprint({qk.__name__, __name__, *(n[0] for n in names)}),
        "import numba",
    ]
    used = set(qk.run_controlled.py_func.__code__.co_names)
    for g in sorted(used):
        value = vars(qk).get(g)
        if isinstance(value, types.ModuleType):
            lines.append(f"import {value.__name__} as {g}")
        elif value is not None:
            lines.append(f"from {qk.__name__} import {g}")
    for param, n in zip(params, names, strict=True):
        lines.append(f"from {n[0]} import {n[1]} as {param}")
    return "\n".join([*lines, "", "", "@numba.njit(cache=True)", ""])


def _import_names(hooks: qk.LoopHooks) -> list[tuple[str, str]] | None:
    names = [_name_of(h) for h in hooks]
    return None if any(n is None for n in names) else names  # type: ignore[return-value]


def source(hooks: qk.LoopHooks) -> str | None:
    """Return the text of the generated module for ``hooks`` (None: a hook has no import name)."""
    names = _import_names(hooks)
    if names is None:
        return None
    params, body = _loop_body()
    assert tuple(params) == qk.run_controlled.py_func.__code__.co_varnames[: len(params)]
    return _header(names) + body + "\n"


def _write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` unless it holds it already (atomically: workers race)."""
    try:
        if path.read_text() == text:
            return
    except OSError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _holds(path: Path, header: str) -> bool:
    """Return whether the file at ``path`` is a complete generated module with this header."""
    try:
        text = path.read_text()
    except OSError:
        return False
    return text.startswith(header + "def run(") and text.endswith("\n")


def specialised(hooks: qk.LoopHooks) -> Any:
    """Return the cached loop for ``hooks`` (its arguments: ``run_controlled``'s after the hooks).

    None when a hook cannot be imported by name or the folder cannot be written:
    the caller then runs the uncached ``run_controlled``.
    """
    key = tuple(id(h) for h in hooks)
    if key in _LOOPS:
        return _LOOPS[key]
    names = _import_names(hooks)
    loop = None
    if names is not None:
        ident = hashlib.sha256(
            "|".join(f"{h.py_func.__module__}.{h.py_func.__qualname__}" for h in hooks).encode()
        ).hexdigest()[:16]
        mod_name = f"mlnlite_loop_{ident}"
        path = loop_dir() / f"{mod_name}.py"
        try:
            if not _holds(path, _header(names)):
                _write(path, source(hooks))  # type: ignore[arg-type]
        except OSError:
            path = None  # type: ignore[assignment]
        if path is not None:
            spec = importlib.util.spec_from_file_location(mod_name, path)
            assert spec is not None and spec.loader is not None
            mod = importlib.util.module_from_spec(spec)
            sys.modules[mod_name] = mod
            spec.loader.exec_module(mod)
            loop = mod.run
    _LOOPS[key] = loop
    return loop
