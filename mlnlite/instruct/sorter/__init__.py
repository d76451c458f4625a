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

from mlnlite.instruct.sorter.gestures import (
    DeicticProjection,
    gesture_for_option,
    phi_reading,
    pi_reading,
)
from mlnlite.instruct.sorter.instructors import (
    ObliviousInstructor,
    OptimalInstructor,
    SorterInstructor,
)
from mlnlite.instruct.sorter.learner import SorterIFLearner
from mlnlite.instruct.sorter.mln_models import SorterMLN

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
