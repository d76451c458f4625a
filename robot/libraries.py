"""pybullet and open3d, imported quietly and with the system library open3d needs.

open3d's wheels link ``libusb-1.0.so.0`` (for depth cameras this robot never
opens); the ``libusb-package`` wheel of the ``robot`` extra carries that library,
so it is loaded from there when the system has none, and no system package is
needed for it. open3d also needs libGL, libEGL and libX11 (Debian: ``libgl1
libegl1``); without them :func:`import_open3d` raises an ImportError that says
so. pybullet writes its build time to standard error when imported and open3d
prints ``[Open3D INFO]`` lines; both are silenced here, so a user's output holds
only what mlnlite says.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from types import ModuleType

OPEN3D_SYSTEM_LIBRARIES = "libGL, libEGL and libX11 (Debian/Ubuntu: apt-get install libgl1 libegl1)"


@contextlib.contextmanager
def _quiet_c_output() -> Iterator[None]:
    """Send what C code writes to file descriptors 1 and 2 to /dev/null meanwhile.

    pybullet writes its build time straight to descriptor 2 when imported; Python's
    own exceptions are unaffected (they are raised, not printed).
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = []
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in (1, 2):
            with contextlib.suppress(OSError):  # a closed descriptor: nothing to silence
                saved.append((fd, os.dup(fd)))
                os.dup2(devnull, fd)
        yield
    finally:
        with contextlib.suppress(OSError, AttributeError):  # C's buffers, before fds return
            ctypes.CDLL("libc.so.6").fflush(None)
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def import_pybullet() -> ModuleType:
    """Return pybullet, imported without its build-time line (on standard error)."""
    if "pybullet" not in sys.modules:
        with _quiet_c_output():
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]


def _load_libusb() -> None:
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL("libusb-1.0.so.0", mode=ctypes.RTLD_GLOBAL)  # the system's, if any
        return
    except OSError:
        pass
    try:
        import libusb_package
    except ImportError:
        return  # open3d's own error names the missing library
    path = libusb_package.get_library_path()
    if path is not None:
        # Loaded globally under its soname, it satisfies open3d's link to libusb-1.0.so.0.
        ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)


def import_open3d() -> ModuleType:
    """Return open3d with its log at errors only.

    Raises
    ------
    ImportError
        open3d is not installed, or a system library it links is missing (the
        message names them).
    """
    if "open3d" not in sys.modules:
        _load_libusb()
        try:
            import open3d
        except ModuleNotFoundError:
            raise
        except (ImportError, OSError) as err:
            raise ImportError(
                f"open3d is installed but cannot load ({err}); it needs {OPEN3D_SYSTEM_LIBRARIES}"
            ) from err
        open3d.utility.set_verbosity_level(open3d.utility.VerbosityLevel.Error)
    return sys.modules["open3d"]
