"""One trial: the loop shared by the simulator and a real arm.

Per control tick: the DMP advances one step (with the controller's correction as its
additive offset, the paper's equation (5)), inverse kinematics turns the pose into joint
targets (warm-started from the last target, joint and velocity limits enforced), the
robot steps, and everything is recorded in a :class:`TrialRecord`.

Two modes:

* ``"paper"``: the path is executed as :data:`N_SNAPSHOTS` (24) equal segments; at the end
  of each, one effort snapshot is taken and one correction computed, held through the next
  segment, as in the paper;
* ``"continuous"``: a correction at every control tick (100 Hz to 1 kHz).

Both record the 24-snapshot trace the classifier trains on: the efforts at the ends of the
24 segments, with time index 0..23 (a snapshot is taken the first time the path reaches a
segment's end).

A controller with a ``path_rate`` attribute may run the path backwards: the loop replays the
nominal poses it came along in reverse, then forwards again, and steps the DMP once it is
back where it stopped; ``max_extra_time`` bounds the time this may add to a trial. Such a
controller's ``advance(t)`` (if it has one) is called every tick, in both modes, so a
retreat's clock runs between the corrections of paper mode too. A trial whose time runs out
before the path reaches its end is ``aborted`` (the cut was not completed), never judged
against a pose the path had not reached.

The loop is a generator, :func:`trial_steps`: it yields a :class:`Decision` wherever a
controller corrects the path and takes the ``(offset, belief)`` sent back.
:func:`run_trial` answers each with ``controller.correct``; the Gymnasium environment
(:mod:`edgecut.gym`) answers with its agent's action. Both run the same loop.

Modules: ``loop`` (the loop), ``controller`` (:class:`Correction`, what the loop needs of a
controller, and its optional capabilities, resolved once per trial), ``record``
(:class:`TrialRecord`, :func:`label_of`, the per-tick recorder). A robot's optional
capabilities are :mod:`edgecut.robot.capabilities`'.
"""

from edgecut.trial.controller import Remembering, as_remembering, begin_segment, end_segment
from edgecut.trial.loop import (
    N_SNAPSHOTS,
    Correction,
    Decision,
    Mode,
    MotionPrimitive,
    TrialSteps,
    run_trial,
    trial_steps,
)
from edgecut.trial.record import (
    EARLY_FAILURE_S,
    TrialRecord,
    failure_onset,
    is_early_failure,
    label_of,
)

__all__ = [
    "EARLY_FAILURE_S",
    "N_SNAPSHOTS",
    "Correction",
    "Decision",
    "Mode",
    "MotionPrimitive",
    "Remembering",
    "TrialRecord",
    "TrialSteps",
    "as_remembering",
    "begin_segment",
    "end_segment",
    "failure_onset",
    "is_early_failure",
    "label_of",
    "run_trial",
    "trial_steps",
]
