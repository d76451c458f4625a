"""The instruction framework of the thesis: learners, and the experiments that compare them.

* :class:`~mlnlite.instruct.qlearning.SMDPQLearner` -- tabular SMDP Q-learning (eq. 2.2).
* :mod:`mlnlite.instruct.experiments` -- declarative experiments, backends, curves, plots.
"""

from mlnlite.instruct.qlearning import SMDPQLearner

__all__ = ["SMDPQLearner"]
