"""The instruction framework of the thesis: learners, instructions, instructors, controllers.

* :class:`~mlnlite.instruct.qlearning.SMDPQLearner` -- tabular SMDP Q-learning (eq. 2.2),
  with one hook per decision point (``fit(env, n, controller=..., instructor=...)``).
* :mod:`mlnlite.instruct.instructions` -- instructions as values, the dataset ``D_I``.
* :mod:`mlnlite.instruct.instructors` -- who gives instructions (optimal, noisy,
  oblivious, scripted).
* :mod:`mlnlite.instruct.control` -- the controller protocol (who picks each option).
* :mod:`mlnlite.instruct.registry` -- names of controllers and instructors for experiments.
* :mod:`mlnlite.instruct.experiments` -- declarative experiments, backends, curves, plots.
"""

from mlnlite._lazy import lazy_exports

# Imported on first use (PEP 562): the learners and controllers import numba.
_EXPORTS = {
    "EXPLORATION": "mlnlite.instruct.control",
    "INSTRUCTION": "mlnlite.instruct.control",
    "MODEL": "mlnlite.instruct.control",
    "Q_LEARNER": "mlnlite.instruct.control",
    "SOURCES": "mlnlite.instruct.control",
    "Controller": "mlnlite.instruct.control",
    "Decision": "mlnlite.instruct.control",
    "FollowInstructions": "mlnlite.instruct.control",
    "KernelController": "mlnlite.instruct.control",
    "Instruction": "mlnlite.instruct.instructions",
    "InstructionSet": "mlnlite.instruct.instructions",
    "Instructor": "mlnlite.instruct.instructors",
    "NoisyInstructor": "mlnlite.instruct.instructors",
    "ObliviousInstructor": "mlnlite.instruct.instructors",
    "OptimalInstructor": "mlnlite.instruct.instructors",
    "PolicyInstructor": "mlnlite.instruct.instructors",
    "ScriptedInstructor": "mlnlite.instruct.instructors",
    "SMDPQLearner": "mlnlite.instruct.qlearning",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = [
    "EXPLORATION",
    "INSTRUCTION",
    "MODEL",
    "Q_LEARNER",
    "SOURCES",
    "Controller",
    "Decision",
    "FollowInstructions",
    "Instruction",
    "InstructionSet",
    "Instructor",
    "KernelController",
    "NoisyInstructor",
    "ObliviousInstructor",
    "OptimalInstructor",
    "PolicyInstructor",
    "SMDPQLearner",
    "ScriptedInstructor",
]
