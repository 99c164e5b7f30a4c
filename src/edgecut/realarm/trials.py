"""Trials on a ROS 2 arm: open the arm of a robot file, run one trial, collect a dataset.

The same loop (:func:`edgecut.trial.run_trial`) drives a :class:`~edgecut.ros2.Ros2Robot`
instead of the simulator, one trial at a time in this process (an arm is one arm: no
workers). The loop records the robot's events (bad ticks, refused messages, the abort)
and gives a trial no simulator judged the outcome ``unknown``; :func:`run_robot_trial`
adds what the person at the arm says it was (``label``), never a label guessed from
nothing. :func:`collect_on_robot` runs an open-loop dataset, each trial stored as soon as
it ends (resumable). ``edgecut run --robot`` and ``edgecut collect --robot`` are these
functions behind the command line; :mod:`edgecut.realarm.reproduce` runs the protocol.

Example (with ``edgecut serve-sim --robot configs/robots/sim.toml`` running)::

    from edgecut.config import Scenario
    from edgecut.realarm import open_robot, run_robot_trial
    from edgecut.ros2 import load_robot_file

    scenario = Scenario.default()
    robot = open_robot(load_robot_file("configs/robots/sim.toml"), scenario)
    try:
        rec = run_robot_trial(robot, dmp, None, seed=3)  # dmp: the nominal CartesianDMP
    finally:
        robot.close()
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from edgecut.exceptions import ConfigError, InvalidValueError
from edgecut.ros2.file import RobotFile
from edgecut.ros2.robot import Ros2Robot
from edgecut.ros2.types import UNKNOWN_OUTCOME
from edgecut.trial import Correction, MotionPrimitive, TrialRecord, label_of, run_trial

__all__ = [
    "OUTCOMES",
    "Label",
    "Place",
    "arm_store",
    "collect_on_robot",
    "controller_arm",
    "next_segment",
    "open_robot",
    "run_robot_trial",
    "session_of",
    "session_seeds",
    "stored_trials",
    "trial_line",
]

OUTCOMES = ("success", "stuck_in_peel", "segment_torn", "aborted", UNKNOWN_OUTCOME)
"""What a person at the arm may say a trial was."""

Label = Callable[[TrialRecord], str]
"""Asked for the outcome of a trial without ground truth: returns one of :data:`OUTCOMES`."""

Place = Callable[[int, int, int], None]
"""Called before a fruit session's trial runs on the arm, with ``(fruit, segment, K)``: the
person places a new fruit (``segment == 0``) or turns the fruit to its next segment, and
says so (:func:`edgecut._cli.real_arm` asks at a terminal)."""


def open_robot(robot: RobotFile, scenario: Any = None, *, dmp_given: bool = True) -> Ros2Robot:
    """The arm of a robot file, its transport open.

    Args:
        robot: The robot file (:func:`edgecut.ros2.load_robot_file`).
        scenario: The trials' scenario (its configuration hash is recorded with every
            trial); its control period must be the robot file's.
        dmp_given: Whether the caller brings a nominal DMP fitted on this arm. ``False``
            (the scenario's DMP, fitted to the simulated PR2's demonstration) is refused
            for an arm that is not the PR2: that path is in the PR2's frame.

    Raises:
        ConfigError: An arm that is not the PR2 without its own DMP (before the transport
            opens), or a control rate that is not the scenario's (the transport is closed).
        TransportError: If the Zenoh session cannot be opened.
    """
    if not dmp_given and robot.arm.model != "pr2":
        raise ConfigError(
            f"{robot.where()}: [arm] is not the PR2: give --dmp, a DMP fitted to a demonstration "
            "recorded on this arm ('edgecut fit-dmp demo.csv'); the scenario's demonstration "
            "is the simulated PR2's, in the PR2's frame"
        )
    arm = Ros2Robot(robot)
    if scenario is not None:
        arm.scenario = scenario  # type: ignore[attr-defined]  # run_trial records its hash
        if abs(scenario.physics.control_dt - arm.control_dt) > 1e-12:
            arm.close()
            raise ConfigError(
                f"{robot.where()}: [control] rate {robot.control.rate:g} Hz must match the "
                f"scenario's physics.control_dt ({1.0 / scenario.physics.control_dt:g} Hz): "
                "the classifier's snapshots and the DMP's ticks are at the scenario's rate"
            )
    return arm


def run_robot_trial(
    robot: Any,
    dmp: MotionPrimitive,
    controller: Correction | None = None,
    *,
    seed: int,
    label: Label | None = None,
    **kwargs: Any,
) -> TrialRecord:
    """:func:`~edgecut.trial.run_trial` on a ROS 2 arm, with the robot's events recorded.

    Args:
        robot: The arm (a :class:`~edgecut.ros2.Ros2Robot`, or any ``Robot``).
        dmp: The nominal DMP.
        controller: The correction law, ``None`` for open loop.
        seed: The trial seed (serve-sim's fruit; recorded for a real arm).
        label: Asked for the outcome of a trial that ended ``unknown`` on an arm without
            ground truth (``robot.has_ground_truth`` false: a real arm, not serve-sim); its
            answer must be one of :data:`OUTCOMES`. ``None`` leaves it ``unknown``.
        **kwargs: Passed to :func:`~edgecut.trial.run_trial`.

    Raises:
        InvalidValueError: If ``label`` answers something not in :data:`OUTCOMES`.
    """
    rec = run_trial(robot, dmp, controller, seed=seed, **kwargs)  # records robot.events
    if rec.outcome == UNKNOWN_OUTCOME:
        ask = None if getattr(robot, "has_ground_truth", False) else label
        kind = ask(rec) if ask is not None else UNKNOWN_OUTCOME
        if kind not in OUTCOMES:
            raise InvalidValueError(
                f"the outcome must be one of {', '.join(OUTCOMES)}; got {kind!r}"
            )
        if kind != UNKNOWN_OUTCOME:
            rec.events.append({"t": float(rec.t[-1]), "what": "labelled", "outcome": kind})
            rec.reason = f"labelled {kind} by the operator"
        rec.outcome = kind
        rec.label = label_of(kind)
    return rec


def controller_arm(robot: Any) -> Any:
    """The arm model a controller is built for: ``None`` (the packaged PR2's) on a PR2."""
    from edgecut.robot import PR2_JOINT_NAMES

    return None if tuple(robot.arm.joint_names) == tuple(PR2_JOINT_NAMES) else robot.arm


def arm_store(robot: Any, path: Path, config_hash: str, campaign: dict[str, Any]) -> Any:
    """The trial store of ``robot``'s trials: its joints' names, its robot file's name."""
    from edgecut.store import TrialStore

    file = getattr(robot, "file", None)
    return TrialStore(
        path,
        config_hash=config_hash,
        campaign=campaign,
        robot_type=file.name if file is not None else "pr2",
        joint_names=robot.arm.joint_names,
    )


def trial_line(rec: TrialRecord) -> str:
    """``seed 3: success at 4.20 s: <reason> (2 bad ticks)``: one trial, as the CLI prints it."""
    bad = sum(1 for e in rec.events if e.get("what") == "bad_tick")
    extra = f" ({bad} bad ticks)" if bad else ""
    return f"seed {rec.seed}: {rec.outcome} at {rec.outcome_time:.2f} s: {rec.reason}{extra}"


def collect_on_robot(
    robot: Any,
    spec: Any,
    n: int,
    store_path: Path,
    *,
    resume: bool = False,
    label: Label | None = None,
    place: Place | None = None,
    echo: Callable[[str], None] = lambda _line: None,
) -> list[TrialRecord]:
    """Open-loop trials of ``spec`` on the arm, each stored as soon as it ends.

    Args:
        robot: The arm (:func:`open_robot`).
        spec: The campaign (a :class:`~edgecut.campaign.TrialSpec`): its DMP, mode and seed,
            and its scenario's ``[fruit] segments_per_fruit`` K: with K > 1 a fruit session,
            trial ``i`` segment ``i % K`` of fruit ``i // K`` (:func:`session_seeds`).
        n: The number of trials; trial ``i`` has seed ``trial_seed(spec.campaign_seed, i)``
            (in a fruit session, :func:`session_seeds`'s).
        store_path: The trial store (created if missing).
        resume: Read the trials the store already holds instead of refusing it.
        label: See :func:`run_robot_trial`.
        place: In a fruit session, called before each trial (:data:`Place`).
        echo: Called with :func:`trial_line` of each trial run.

    Returns:
        The ``n`` records, in index order (those read from the store included).

    Raises:
        TrialExistsError: If the store holds trials of this campaign and not ``resume``.
    """
    from edgecut.dmp import CartesianDMP
    from edgecut.store import TrialExistsError

    campaign = {**spec.description(), "robot": robot.file.name, "effort": robot.file.control.effort}
    store = arm_store(robot, store_path, spec.scenario.config_hash(), campaign)
    done = set(store.indices())
    if done and not resume:
        raise TrialExistsError(
            f"store {str(store_path)!r} already holds {len(done)} trial(s) of this campaign; "
            "pass resume=True to run only the missing ones, or use a new store"
        )
    dmp = CartesianDMP.from_dict(spec.dmp_dict)
    per_fruit = int(spec.scenario.fruit.segments_per_fruit)
    seeds, segments = session_seeds(spec.campaign_seed, per_fruit, n)
    return stored_trials(
        robot, dmp, None, store, seeds, "trial", echo, mode=spec.mode, settle=spec.settle,
        label=label, **session_of(per_fruit, segments, place),
    )  # fmt: skip


def session_seeds(
    campaign_seed: int, per_fruit: int, n: int
) -> tuple[list[int], list[tuple[int, int] | None]]:
    """Trial ``i``'s seed and, in a fruit session, ``(fruit_seed, segment)``, for ``i < n``.

    As the simulator's campaigns (:func:`edgecut.seeding.trial_session`): with K =
    ``per_fruit`` > 1 trial ``i`` is segment ``i % K`` of fruit ``i // K``.
    """
    from edgecut.seeding import trial_session

    pairs = [trial_session(campaign_seed, per_fruit, i) for i in range(n)]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def next_segment(
    robot: Any,
    dmp: MotionPrimitive,
    controller: Correction | None,
    store: Any,
    campaign_seed: int,
    *,
    new_fruit: bool = False,
    segments: int = 12,
    **kwargs: Any,
) -> TrialRecord:
    """One trial of a fruit session run one command at a time (``edgecut run --session``).

    The person at the arm says what it is: the next segment of the fruit the store's last
    trial cut, or (``new_fruit``, or an empty store) the first segment of a new one. Fruit
    ``f`` (0 first) is drawn from ``trial_seed(campaign_seed, f)`` and its segment ``k``
    from :func:`~edgecut.seeding.segment_seed`, as in the simulator's sessions, so on
    serve-sim the trial is that segment of that fruit. A controller that remembers the
    fruit starts a new fruit from an empty memory and a next segment from the memory the
    store's last trial left, is told the outcome (the person's, on a real arm), and its
    memory is stored with the trial.

    Args:
        robot: The arm (any ``Robot``: the simulator too).
        dmp: The nominal DMP.
        controller: The correction law, ``None`` for open loop.
        store: The session's trial store; the trial is written as its next index.
        campaign_seed: The session's seed.
        new_fruit: Start a new fruit instead of the last one's next segment.
        segments: The fruit's segments (``[fruit] segments``): no fruit has more.
        **kwargs: Passed to :func:`run_robot_trial` (``mode``, ``label``, ...).

    Raises:
        InvalidValueError: A next segment past the fruit's last, or after a trial that is
            not a fruit session's.
    """
    from edgecut.seeding import segment_seed, trial_seed
    from edgecut.trial import as_remembering, begin_segment, end_segment

    done = sorted(store.indices())
    last = store.read(done[-1]) if done else None
    if last is not None and (last.fruit_index is None or last.segment_index is None):
        raise InvalidValueError(
            f"store {str(store.root)!r}: its trial {done[-1]} is not a fruit session's "
            "segment; use a new store for the session"
        )
    if new_fruit or last is None:
        assert last is None or last.fruit_index is not None
        fruit, k = (0 if last is None else last.fruit_index + 1), 0
    else:
        assert last.fruit_index is not None and last.segment_index is not None
        fruit, k = last.fruit_index, last.segment_index + 1
        if k >= segments:
            raise InvalidValueError(
                f"fruit {fruit} has {segments} segments, all cut; say new fruit (--new-fruit)"
            )
    fruit_seed = trial_seed(campaign_seed, fruit)
    remembering = as_remembering(controller) if controller is not None else None
    index = done[-1] + 1 if done else 0
    if remembering is not None:
        begin_segment(remembering, k, last.memory if last is not None and k > 0 else None, index)
    rec = run_robot_trial(
        robot, dmp, controller, seed=segment_seed(fruit_seed, k), segment=(fruit_seed, k),
        **kwargs,
    )  # fmt: skip
    rec.fruit_index = fruit
    if remembering is not None:
        end_segment(remembering, rec)
    store.write(index, rec)
    return rec


def session_of(
    per_fruit: int, segments: list[tuple[int, int] | None], place: Place | None
) -> dict[str, Any]:
    """:func:`stored_trials`' session keywords: none for one fruit a trial."""
    if per_fruit == 1:
        return {}
    return {"per_fruit": per_fruit, "segments": segments, "place": place}


def stored_trials(
    robot: Any,
    dmp: MotionPrimitive,
    controller: Correction | None,
    store: Any,
    seeds: list[int],
    what: str,
    echo: Callable[[str], None],
    *,
    per_fruit: int = 1,
    segments: list[tuple[int, int] | None] | None = None,
    place: Place | None = None,
    **kwargs: Any,
) -> list[TrialRecord]:
    """Trial ``i`` of ``seeds`` on the arm for each index the store lacks, stored as it ends.

    The trials the store holds are read back, not run again (a resumed campaign); each new
    one is written before the next starts and echoed as ``"<what> <i>: <outcome line>"``.

    In a fruit session (``per_fruit`` K > 1 and ``segments``, :func:`session_seeds`: K
    segments of each fruit in turn) each trial is its fruit's segment, recorded as such
    (``fruit_index``, ``segment_index``, ``fruit_seed``), and ``place`` is called before it
    runs. A
    controller that remembers the fruit (:class:`~edgecut.trial.Remembering`) starts each
    fruit from an empty memory, each later segment from the memory the one before left
    (its stored record's ``memory``, so a resumed session goes on mid-fruit), and is told
    each outcome after its trial: the one the person reported on a real arm
    (:func:`run_robot_trial`'s ``label``), never a guess. ``kwargs`` go to
    :func:`run_robot_trial` (``mode``, ``settle``, ``label``, ...).

    Raises:
        InvalidValueError: ``segments`` not one per seed, or given without K > 1, or a
            segment after the first whose stored predecessor has no memory for a
            remembering controller.
    """
    from edgecut.trial import as_remembering, begin_segment, end_segment

    if (segments is not None) != (per_fruit > 1) or (
        segments is not None and len(segments) != len(seeds)
    ):
        raise InvalidValueError(
            f"segments: expected one per seed ({len(seeds)}) with per_fruit > 1, and none "
            f"with per_fruit 1; got {'none' if segments is None else len(segments)} with "
            f"per_fruit {per_fruit}"
        )
    remembering = as_remembering(controller) if per_fruit > 1 else None
    done = set(store.indices())
    records: list[TrialRecord] = []
    for i, seed in enumerate(seeds):
        if i in done:
            records.append(store.read(i))
            continue
        segment = None if segments is None else segments[i]
        session: dict[str, Any] = {} if segment is None else {"segment": segment}
        if segment is not None:
            if place is not None:
                place(i // per_fruit, segment[1], per_fruit)
            if remembering is not None:
                before = records[-1].memory if records and segment[1] > 0 else None
                begin_segment(remembering, segment[1], before, i)
        rec = run_robot_trial(robot, dmp, controller, seed=seed, **session, **kwargs)
        if segment is not None:
            rec.fruit_index = i // per_fruit
        if remembering is not None:
            end_segment(remembering, rec)
        store.write(i, rec)
        echo(f"{what} {i}: {trial_line(rec)}")
        records.append(rec)
    return records
