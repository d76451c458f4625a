"""The garbage collector's older objects set aside during a structure search (``gc_frozen``).

A search allocates tens of thousands of clauses, literals and groundings that live
for its length, so Python's collector promotes them and, once they outnumber a
quarter of the old generation, runs a full collection over every object of the
process: with numba, scipy and an experiment's caches loaded, about 200,000 of
them, 0.1-0.3 s each time (the Sorter's experiment 2: one full collection per run,
about a fifth of it). ``gc.freeze()`` moves the objects that exist when the search
starts out of the collector's reach (they were alive then, so nothing is lost) and
``gc.unfreeze()`` gives them back at its end: the collections during the search
traverse only what it made. A process that froze objects itself (``gc.freeze``
before) or disabled the collector keeps its own policy: nothing is done then.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def gc_frozen() -> Iterator[None]:
    """Run the block with the objects existing at its start frozen (see the module docstring)."""
    if not gc.isenabled() or gc.get_freeze_count():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
