"""One compiled pass that says which clauses a state satisfies (the claims' checks).

Every MAP result is checked on the network before it is reported: its cost,
the hard groundings it breaks, its blocks. Done with numpy
(:meth:`GroundNetwork.satisfied`) each check allocates several arrays as
long as the literals and takes ~0.2 s on 24 M literals on an idle machine
(seconds under load), and a result took a dozen of them; this pass allocates
one byte per clause and reads the literals once.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def satisfies(clause_ptr: np.ndarray, clause_lits: np.ndarray, c: int,
              state: np.ndarray) -> bool:
    """Whether ``state`` (one bool per atom) makes a literal of clause ``c`` true.

    The one "is this clause satisfied" scan of the compiled passes (this
    module's, exact enumeration's, the windowed walk's costly counts); inlined,
    so it costs what the loop written out did.
    """
    for k in range(clause_ptr[c], clause_ptr[c + 1]):
        lit = clause_lits[k]
        if state[abs(lit) - 1] == (lit > 0):
            return True
    return False


@njit(cache=True)
def clause_satisfied(clause_ptr: np.ndarray, clause_lits: np.ndarray,
                     state: np.ndarray) -> np.ndarray:
    """Return per clause whether ``state`` (one bool per atom) makes a literal true."""
    n = len(clause_ptr) - 1
    out = np.zeros(n, dtype=np.bool_)
    for c in range(n):
        out[c] = satisfies(clause_ptr, clause_lits, c, state)
    return out
