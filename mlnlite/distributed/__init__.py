"""Partitioned inference and learning on Ray (issue 21): the engine's work spread over workers.

* :mod:`~mlnlite.distributed.partition`: components, then METIS, into parts of
  bounded size; cut clauses and boundary atoms per part; a colouring of the
  part graph.
* :mod:`~mlnlite.distributed.parts`: a part's clauses with the other parts'
  atoms fixed (conditioning), the unit of work a worker receives.
* :mod:`~mlnlite.distributed.workers`: where parts run: in this process or on
  Ray actors (local Ray or a cluster's address), with retries.
* :mod:`~mlnlite.distributed.map`: Tuffy-style partitioned MaxWalkSAT in
  Gauss-Seidel rounds over the colours.
* :mod:`~mlnlite.distributed.gibbs`: partitioned Gibbs marginals in chromatic rounds.
* :mod:`~mlnlite.distributed.learning`: pseudo-likelihood learning with the
  objective's shards on workers, L-BFGS-B on the driver.
"""

from mlnlite.distributed.front import RayBackend

__all__ = ["RayBackend"]
