"""The Sorter's instruction framework: multiple interpretations (thesis chapter 4).

* :mod:`.gestures` -- a pointing gesture's pi reading (an option) and Phi reading
  (a projection relative to the pointed entity); a gesture is the core's
  :class:`mlnlite.instruct.instructions.Instruction` with both readings.
* :mod:`.instructors` -- optimal, noisy and oblivious instructors, and
  :class:`~.instructors.ScheduledPointing`, one in the core protocol with a schedule.
* :mod:`.mln_models` -- the pi- and Phi-models as MLNs learned and queried with
  mlnlite, compiled into lookups.
* :mod:`.confidence` -- eq. 4.1 and the calibrated confidence.
* :mod:`.controller` -- Algorithm 2, the one implementation: a controller of the
  core loop (:mod:`._kernels`, its compiled hooks); :mod:`.learner` -- its
  fit/predict front :class:`SorterIFLearner`.
* :mod:`.experiments` -- ``sorter-main``, ``sorter-if-exp1``, ``sorter-if-exp2`` and
  the beyond-the-thesis experiments; :mod:`.interactive` -- a person instructs.
"""

from mlnlite._lazy import lazy_exports

# Imported on first use (PEP 562): the learner and the MLN models import numba.
_EXPORTS = {
    "DeicticProjection": "mlnlite.instruct.sorter.gestures",
    "gesture_for_option": "mlnlite.instruct.sorter.gestures",
    "phi_reading": "mlnlite.instruct.sorter.gestures",
    "pi_reading": "mlnlite.instruct.sorter.gestures",
    "ObliviousInstructor": "mlnlite.instruct.sorter.instructors",
    "OptimalInstructor": "mlnlite.instruct.sorter.instructors",
    "SorterInstructor": "mlnlite.instruct.sorter.instructors",
    "SorterIFLearner": "mlnlite.instruct.sorter.learner",
    "SorterMLN": "mlnlite.instruct.sorter.mln_models",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

__all__ = [
    "DeicticProjection",
    "ObliviousInstructor",
    "OptimalInstructor",
    "SorterIFLearner",
    "SorterInstructor",
    "SorterMLN",
    "gesture_for_option",
    "phi_reading",
    "pi_reading",
]
