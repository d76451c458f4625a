"""One BLAS thread around the learners' optimisations (``one_blas_thread``).

Weight learning and structure search run L-BFGS-B on vectors with one entry per
weight, far too short for a second OpenBLAS thread to help; waiting for it made
each iteration several times slower on a busy two-core machine (the structure
search's five Sorter fits: 4.3-7.0 s of CPU against 1.2 s with one thread, the
same results). The limit reaches the BLAS libraries loaded when the controller
is first made (scipy's and numpy's, loaded by the learners' imports); making
the controller scans the process' libraries once (about 9 ms), each limit after
that costs microseconds.
"""

from __future__ import annotations

from contextlib import AbstractContextManager

from threadpoolctl import ThreadpoolController

_CONTROLLER: ThreadpoolController | None = None


def one_blas_thread() -> AbstractContextManager:
    """Return a context manager that runs its block with one BLAS thread."""
    global _CONTROLLER
    if _CONTROLLER is None:
        import scipy.optimize  # noqa: F401  (its BLAS must be loaded to be limited)

        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")
