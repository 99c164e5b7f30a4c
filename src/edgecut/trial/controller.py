"""What the trial loop needs of a controller (:class:`Correction`) and what it may use.

:class:`Correction` is what every controller must have (``reset``, ``correct``). Each
optional capability is a small protocol here, had structurally (by defining the name);
:func:`controller_capabilities` checks a controller once, when a trial starts (after its
``reset``: some set their attributes there), and returns :class:`ControllerCapabilities`,
the bound methods and typed views the loop then uses. Something present but malformed is
refused there with the controller's type and the name in the message.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, cast

import numpy as np

from edgecut.exceptions import InvalidValueError
from edgecut.robot.base import RobotState
from edgecut.robot.capabilities import bound_method, has_value

__all__ = [
    "Advancing",
    "Aborting",
    "ControllerCapabilities",
    "Correction",
    "Entering",
    "Recording",
    "Remembering",
    "Reversing",
    "as_correction",
    "as_remembering",
    "begin_segment",
    "controller_capabilities",
    "end_segment",
]


class Correction(Protocol):
    """What the loop needs of a controller (:class:`edgecut.control.UncertaintyFeedback`).

    Its optional capabilities: :class:`Reversing` (``path_rate``) with :class:`Advancing`
    (``advance``), :class:`Entering` (``entry_offset``), :class:`Aborting`
    (``abort_reason``), :class:`Recording` (``events``) and, across the segments of a
    fruit, :class:`Remembering` (``begin_fruit``, ``end_segment``, ``memory_state``,
    ``load_memory``).
    """

    def reset(self) -> None:
        """Forget the last trial."""
        ...

    def correct(
        self, time_index: int, phase: float, state: RobotState, nominal: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """Return the (3,) position offset (m) and the belief Pr(peel) used for it."""
        ...


class Reversing(Protocol):
    """``path_rate``: a number read every tick (the loop then plans one tick at a time).

    ``1`` runs the path forwards, a negative value backwards over the poses it came along,
    ``0`` holds it (:class:`edgecut.control.PathRecovery`); the trial may then take
    ``max_extra_time`` longer. Without it the path only runs forwards.
    """

    path_rate: float


class Advancing(Protocol):
    """``advance(t)``: called every tick with the robot's time, before ``path_rate`` is read.

    Only with :class:`Reversing` (it runs a retreat's clock between corrections).
    """

    def advance(self, t: float) -> None:
        """Run the controller's clock to ``t`` (s)."""
        ...


class Entering(Protocol):
    """``entry_offset(state, start)``: a (3,) offset (m) over the first segment, or ``None``.

    Asked once in paper mode, before the first correction (the robust controller's entry
    bias). Without it (or with ``None``) the first segment has no offset.
    """

    def entry_offset(self, state: RobotState, start: np.ndarray) -> np.ndarray | None:
        """The offset the first segment ramps to."""
        ...


class Aborting(Protocol):
    """``abort_reason``: ``None``, or a string that ends the trial; read after every run of ticks.

    Without it a controller never ends a trial.
    """

    @property
    def abort_reason(self) -> str | None:
        """Why to stop now, or ``None``."""
        ...


class Recording(Protocol):
    """``events``: the controller's interventions (dicts with a ``t``), put in the record."""

    @property
    def events(self) -> list[dict[str, Any]]:
        """This trial's events."""
        ...


class Remembering(Protocol):
    """A controller that carries what one segment taught it to the fruit's next segment.

    In a fruit session (``[fruit] segments_per_fruit`` K > 1) the segments of one fruit
    are cut in turn. :func:`edgecut.campaign.run_campaign` then runs a remembering
    controller's segments in order, fruit by fruit in parallel, and around each trial
    (``reset`` still starts each trial; it must keep the memory):

    * ``begin_fruit()`` before a fruit's first segment: forget the last fruit;
    * ``load_memory(state)`` before any other segment: ``state`` is what
      ``memory_state()`` returned after the segment before it, read back from the store
      when a campaign resumes mid-fruit;
    * ``end_segment(outcome)`` after each segment, with its outcome (what a person reports
      on a real arm: ``"success"``, ``"stuck_in_peel"``, ``"segment_torn"``, ``"aborted"``
      or ``"unknown"``), never the simulator's ground truth; what the arm sensed the
      controller saw in its ``correct`` calls;
    * ``memory_state()``: a JSON object, stored with the segment's trial.
    """

    def begin_fruit(self) -> None:
        """Forget the last fruit: a new one is on the board."""
        ...

    def end_segment(self, outcome: str) -> None:
        """Fold the segment just cut, and the outcome reported for it, into the memory."""
        ...

    def memory_state(self) -> dict[str, Any]:
        """The memory as a JSON object (finite numbers, strings, lists, objects)."""
        ...

    def load_memory(self, state: dict[str, Any]) -> None:
        """Take up the memory ``memory_state()`` gave (a resumed fruit session)."""
        ...


_REMEMBERING = ("begin_fruit", "end_segment", "memory_state", "load_memory")


def as_remembering(controller: object | None) -> Remembering | None:
    """``controller`` as a :class:`Remembering`, or ``None`` if it has none of its methods.

    Raises:
        InvalidValueError: If it has some of the four methods but not all, or one is not
            callable: a half memory would be silently dropped.
    """
    if controller is None:
        return None
    present = [n for n in _REMEMBERING if hasattr(controller, n)]
    if not present:
        return None
    missing = [n for n in _REMEMBERING if n not in present]
    if missing:
        raise InvalidValueError(
            f"controller {type(controller).__name__} has {', '.join(present)} but not "
            f"{', '.join(missing)}: a controller with memory needs all of "
            f"{', '.join(_REMEMBERING)}"
        )
    for n in _REMEMBERING:
        bound_method(controller, "controller", n, required=True)
    return cast(Remembering, controller)


def begin_segment(
    remembering: Remembering, segment: int, memory: dict[str, Any] | None, index: int
) -> None:
    """Start segment ``segment`` of a fruit: a new fruit's memory, or the one left before.

    The first segment (0) starts from :meth:`Remembering.begin_fruit` and takes no
    ``memory``; any later one from ``memory``, what the segment before it left (its
    record's ``memory``). ``index`` is the trial's, for the error.

    Raises:
        InvalidValueError: A memory for a first segment, or none for a later one.
    """
    if segment == 0:
        if memory is not None:
            raise InvalidValueError(
                f"trial {index} is its fruit's first segment: it starts with no memory; got one"
            )
        remembering.begin_fruit()
        return
    if memory is None:
        raise InvalidValueError(
            f"trial {index} is segment {segment} of its fruit: it needs the memory "
            f"trial {index - 1} left; got None"
        )
    remembering.load_memory(dict(memory))


def end_segment(remembering: Remembering, record: Any) -> None:
    """Tell the controller the segment's outcome and store its memory with the record."""
    remembering.end_segment(record.outcome)
    record.memory = remembering.memory_state()


@dataclass(frozen=True, eq=False)
class ControllerCapabilities:
    """A controller's optional capabilities, resolved once (``None``: it has not got it).

    Attributes:
        reversing: The controller as a :class:`Reversing`.
        advance: The bound ``advance`` (:class:`Advancing`).
        entry_offset: The bound ``entry_offset`` (:class:`Entering`).
        aborting: The controller as an :class:`Aborting`.
        recording: The controller as a :class:`Recording`.
    """

    reversing: Reversing | None = None
    advance: Callable[[float], None] | None = None
    entry_offset: Callable[[RobotState, np.ndarray], np.ndarray | None] | None = None
    aborting: Aborting | None = None
    recording: Recording | None = None


def as_correction(controller: object) -> Correction:
    """``controller`` as a :class:`Correction`, checked: ``reset`` and ``correct`` callable.

    Raises:
        InvalidValueError: If either is missing or not callable.
    """
    for name in ("reset", "correct"):
        bound_method(controller, "controller", name, required=True)
    return cast(Correction, controller)


def controller_capabilities(controller: object | None) -> ControllerCapabilities:
    """Resolve ``controller``'s optional capabilities; none for ``None`` (open loop).

    Raises:
        InvalidValueError: If one is present but malformed: a ``path_rate`` that is not a
            number, an ``advance`` without ``path_rate``, a method where a value belongs.
    """
    if controller is None:
        return ControllerCapabilities()
    name = type(controller).__name__
    c = cast(Any, controller)
    reversing = None
    if has_value(controller, "controller", "path_rate"):
        rate = controller.path_rate  # type: ignore[attr-defined]
        if isinstance(rate, bool) or not isinstance(rate, numbers.Real) or math.isnan(rate):
            raise InvalidValueError(
                f"controller {name} has path_rate but it is not a number; got {rate!r}"
            )
        reversing = c
    advance = bound_method(controller, "controller", "advance")
    if advance is not None and reversing is None:
        raise InvalidValueError(
            f"controller {name} has advance() but no path_rate: the loop calls advance only "
            f"for a controller that may reverse the path"
        )
    return ControllerCapabilities(
        reversing=reversing,
        advance=advance,
        entry_offset=bound_method(controller, "controller", "entry_offset"),
        aborting=c if has_value(controller, "controller", "abort_reason") else None,
        recording=c if has_value(controller, "controller", "events") else None,
    )
