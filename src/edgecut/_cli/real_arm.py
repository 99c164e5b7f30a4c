"""``--robot FILE``: ``edgecut run``, ``collect`` and ``reproduce`` on a ROS 2 arm.

The command line's side only: the robot file's path checked and named in every error,
the person at a terminal asked for each unknown outcome, the lines printed. The work is
:mod:`edgecut.realarm` (:func:`~edgecut.realarm.open_robot`,
:func:`~edgecut.realarm.run_robot_trial`, :func:`~edgecut.realarm.collect_on_robot`,
:func:`~edgecut.realarm.reproduce_on_robot`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from edgecut._cli.errors import about
from edgecut.realarm.trials import (
    OUTCOMES,
    arm_store,
    collect_on_robot,
    controller_arm,
    open_robot,
    run_robot_trial,
    trial_line,
)
from edgecut.ros2.robot import Ros2Robot
from edgecut.ros2.types import UNKNOWN_OUTCOME
from edgecut.trial import TrialRecord

__all__ = [
    "collect_command",
    "open_robot_file",
    "reproduce_command",
    "run_command",
    "session_command",
]


def open_robot_file(path: Path, scenario: Any = None, *, dmp_given: bool = True) -> Ros2Robot:
    """:func:`~edgecut.realarm.open_robot` of the robot file at ``path`` (``--robot``)."""
    from edgecut._cli.paths import input_file
    from edgecut.ros2.file import load_robot_file

    input_file(path, "--robot")
    with about(path, "--robot"):
        file = load_robot_file(path)
    with about(path, "--robot"):
        return open_robot(file, scenario, dmp_given=dmp_given)


def terminal_label() -> Callable[[TrialRecord], str] | None:
    """Ask the person at a terminal what happened (``None`` if stdin is not a terminal)."""
    import sys

    if not sys.stdin.isatty():
        return None

    def ask(rec: TrialRecord) -> str:
        return str(
            typer.prompt(
                f"seed {rec.seed}: what happened? ({', '.join(OUTCOMES)})",
                default=UNKNOWN_OUTCOME,
            )
        )

    return ask


def terminal_place(sim: bool) -> Callable[[int, int, int], None]:
    """Tell the person at the arm to place a new fruit or turn to the next segment.

    At a terminal of a real arm (not serve-sim, ``sim``), it waits for Enter before the
    trial runs; otherwise it prints the line and goes on.
    """
    import sys

    wait = sys.stdin.isatty() and not sim

    def place(fruit: int, segment: int, per_fruit: int) -> None:
        what = (
            f"fruit {fruit}: place a new fruit for its segment 1 of {per_fruit}"
            if segment == 0
            else f"fruit {fruit}: turn it to its next segment, {segment + 1} of {per_fruit}"
        )
        if wait:
            typer.prompt(f"{what}; Enter when ready", default="", show_default=False)
        else:
            typer.echo(what)

    return place


def run_command(
    robot_path: Path,
    scenario: Any,
    dmp: Any,
    build: Any,
    seed: int,
    mode: str,
    *,
    dmp_given: bool = True,
) -> None:
    """The body of ``edgecut run --robot FILE``: one trial, its outcome printed.

    ``build(arm)`` makes the controller for the robot's arm (``None``: open loop).
    """
    robot = open_robot_file(robot_path, scenario, dmp_given=dmp_given)
    try:
        ctl = build(controller_arm(robot)) if build is not None else None
        rec = run_robot_trial(robot, dmp, ctl, seed=seed, mode=mode)
    finally:
        robot.close()
    typer.echo(trial_line(rec))


def session_command(
    robot_path: Path | None,
    scenario: Any,
    dmp: Any,
    build: Any,
    seed: int,
    mode: str,
    session: Path,
    new_fruit: bool,
    *,
    controller_name: str,
    dmp_given: bool = True,
) -> TrialRecord:
    """``edgecut run [--robot FILE] --session STORE [--new-fruit]``: one segment of a session.

    On the arm of ``robot_path``, or in the simulator (``None``). See
    :func:`~edgecut.realarm.trials.next_segment`.
    """
    from edgecut.realarm.trials import next_segment
    from edgecut.store import TrialStore

    campaign = {"session": True, "seed": int(seed), "controller": controller_name, "mode": mode}
    if robot_path is not None:
        robot: Any = open_robot_file(robot_path, scenario, dmp_given=dmp_given)
        store = arm_store(robot, session, scenario.config_hash(), campaign)
        label = terminal_label()
    else:
        from edgecut.sim import CuttingEnv

        robot = CuttingEnv(scenario)
        store = TrialStore(session, config_hash=scenario.config_hash(), campaign=campaign)
        label = None
    try:
        ctl = build(controller_arm(robot) if robot_path is not None else None) if build else None
        with about(session, "--session"):
            rec = next_segment(
                robot, dmp, ctl, store, seed, new_fruit=new_fruit,
                segments=scenario.fruit.segments, mode=mode, label=label,
                controller_name=controller_name,
            )  # fmt: skip
    finally:
        if robot_path is not None:
            robot.close()
    assert rec.segment_index is not None
    typer.echo(f"fruit {rec.fruit_index}, segment {rec.segment_index + 1}: {trial_line(rec)}")
    return rec


def collect_command(
    robot_path: Path, spec: Any, n: int, out: Path, resume: bool, *, dmp_given: bool = True
) -> list[TrialRecord]:
    """The body of ``edgecut collect --robot FILE``."""
    robot = open_robot_file(robot_path, spec.scenario, dmp_given=dmp_given)
    try:
        place = terminal_place(robot.has_ground_truth)
        return collect_on_robot(
            robot, spec, n, out, resume=resume, label=terminal_label(), place=place,
            echo=typer.echo,
        )  # fmt: skip
    finally:
        robot.close()


def reproduce_command(
    robot_path: Path,
    scenario: Any,
    out: Path,
    quick: bool,
    resume: bool,
    *,
    dmp: Path | None = None,
) -> None:
    """The body of ``edgecut reproduce --robot FILE [--dmp FILE]``.

    See :func:`~edgecut.realarm.reproduce_on_robot`.
    """
    from edgecut._cli.paths import input_file
    from edgecut.protocol import PAPER_SIZES, QUICK_SIZES
    from edgecut.realarm.reproduce import reproduce_on_robot
    from edgecut.ros2.file import load_robot_file

    input_file(robot_path, "--robot")
    with about(robot_path, "--robot"):
        file = load_robot_file(robot_path)
    dmp_dict = None
    if dmp is not None:
        from edgecut.dmp import CartesianDMP

        with about(dmp, "--dmp"):
            dmp_dict = CartesianDMP.load(dmp).to_dict()
    with about(robot_path, "--robot"):
        reproduce_on_robot(
            file, scenario, out, sizes=QUICK_SIZES if quick else PAPER_SIZES, resume=resume,
            dmp=dmp_dict, label=terminal_label(), place=terminal_place(bool(file.topics.sim)),
            echo=typer.echo,
        )  # fmt: skip
