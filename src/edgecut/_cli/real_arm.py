"""``--robot FILE``: ``edgecut run``, ``collect`` and ``reproduce`` on a ROS 2 arm.

The same loop (:func:`edgecut.trial.run_trial`) drives a :class:`~edgecut.robot.ros2.Ros2Robot`
instead of the simulator, one trial at a time in this process (an arm is one arm: no
workers). The loop records the robot's events (bad ticks, refused messages, the abort)
and gives a trial no simulator judged the outcome ``unknown``; :func:`run_robot_trial`
adds what the person at the arm says it was, never a label guessed from nothing.
:func:`closed_loop_on_robot` runs the paper's controller and the improved one on the same
fruits, as ``edgecut reproduce`` does in the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from edgecut._cli.errors import CliError, about
from edgecut.robot.ros2 import UNKNOWN_OUTCOME, Ros2Robot
from edgecut.trial import Correction, MotionPrimitive, TrialRecord, label_of, run_trial

__all__ = [
    "OUTCOMES",
    "closed_loop_on_robot",
    "closed_loop_summary",
    "collect_on_robot",
    "open_robot",
    "reproduce_on_robot",
    "run_robot_trial",
]

OUTCOMES = ("success", "stuck_in_peel", "segment_torn", "aborted", UNKNOWN_OUTCOME)
"""What a person at the arm may say a trial was."""


def open_robot(path: Path, scenario: Any = None, *, dmp_given: bool = True) -> Ros2Robot:
    """The robot of a robot file, its transport open; ``scenario`` names the trials' config.

    ``dmp_given=False`` (the nominal DMP is the scenario's, fitted to the simulated PR2's
    demonstration) is refused for an arm that is not the PR2: its path is in the PR2's frame.
    """
    from edgecut._cli.paths import input_file
    from edgecut.robot.ros2_file import load_robot_file

    input_file(path, "--robot")
    with about(path, "--robot"):
        file = load_robot_file(path)
    if not dmp_given and file.arm.model != "pr2":
        raise CliError(
            f"{file.where()}: [arm] is not the PR2: give --dmp, a DMP fitted to a demonstration "
            "recorded on this arm ('edgecut fit-dmp demo.csv'); the scenario's demonstration "
            "is the simulated PR2's, in the PR2's frame"
        )
    with about(path, "--robot"):
        robot = Ros2Robot(file)
    if scenario is not None:
        robot.scenario = scenario  # type: ignore[attr-defined]  # run_trial records its hash
        if abs(scenario.physics.control_dt - robot.control_dt) > 1e-12:
            robot.close()
            raise CliError(
                f"{file.where()}: [control] rate {file.control.rate:g} Hz must match the "
                f"scenario's physics.control_dt ({1.0 / scenario.physics.control_dt:g} Hz): "
                "the classifier's snapshots and the DMP's ticks are at the scenario's rate"
            )
    return robot


def run_robot_trial(
    robot: Ros2Robot,
    dmp: MotionPrimitive,
    controller: Correction | None = None,
    *,
    seed: int,
    label: Callable[[TrialRecord], str] | None = None,
    **kwargs: Any,
) -> TrialRecord:
    """:func:`~edgecut.trial.run_trial` on a ROS 2 arm, with the robot's events recorded.

    Args:
        robot: The arm.
        dmp: The nominal DMP.
        controller: The correction law, ``None`` for open loop.
        seed: The trial seed (serve-sim's fruit; recorded for a real arm).
        label: For a trial without ground truth: asked for its outcome (one of
            :data:`OUTCOMES`); ``None`` leaves it ``unknown``.
        **kwargs: Passed to :func:`~edgecut.trial.run_trial`.
    """
    rec = run_trial(robot, dmp, controller, seed=seed, **kwargs)  # records robot.events
    if rec.outcome == UNKNOWN_OUTCOME:
        kind = label(rec) if label is not None else UNKNOWN_OUTCOME
        if kind not in OUTCOMES:
            raise CliError(f"the outcome must be one of {', '.join(OUTCOMES)}; got {kind!r}")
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


def _summary(rec: TrialRecord) -> str:
    bad = sum(1 for e in rec.events if e.get("what") == "bad_tick")
    extra = f" ({bad} bad ticks)" if bad else ""
    return f"seed {rec.seed}: {rec.outcome} at {rec.outcome_time:.2f} s: {rec.reason}{extra}"


def collect_on_robot(
    robot: Ros2Robot,
    spec: Any,
    n: int,
    store_path: Path,
    *,
    resume: bool,
    label: Callable[[TrialRecord], str] | None,
    echo: Callable[[str], None],
) -> list[TrialRecord]:
    """Open-loop trials of ``spec`` on the arm, each stored as soon as it ends."""
    from edgecut.campaign import trial_seed
    from edgecut.dmp import CartesianDMP

    campaign = {**spec.description(), "robot": robot.file.name, "effort": robot.file.control.effort}
    store = arm_store(robot, store_path, spec.scenario.config_hash(), campaign)
    done = set(store.indices())
    if done and not resume:
        raise CliError(
            f"--out {str(store_path)!r} already holds {len(done)} trial(s) of this campaign; "
            "rerun with --resume to run only the missing ones, or use a new --out"
        )
    dmp = CartesianDMP.from_dict(spec.dmp_dict)
    records = []
    for i in range(n):
        if i in done:
            records.append(store.read(i))
            continue
        rec = run_robot_trial(
            robot, dmp, None, seed=trial_seed(spec.campaign_seed, i), mode=spec.mode,
            settle=spec.settle, label=label,
        )  # fmt: skip
        store.write(i, rec)
        echo(f"trial {i}: {_summary(rec)}")
        records.append(rec)
    return records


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
    import typer

    robot = open_robot(robot_path, scenario, dmp_given=dmp_given)
    try:
        ctl = build(controller_arm(robot)) if build is not None else None
        rec = run_robot_trial(robot, dmp, ctl, seed=seed, mode=mode)
    finally:
        robot.close()
    typer.echo(_summary(rec))


def collect_command(
    robot_path: Path, spec: Any, n: int, out: Path, resume: bool, *, dmp_given: bool = True
) -> list[TrialRecord]:
    """The body of ``edgecut collect --robot FILE``."""
    import typer

    robot = open_robot(robot_path, spec.scenario, dmp_given=dmp_given)
    ask = _terminal_label(robot)
    try:
        return collect_on_robot(robot, spec, n, out, resume=resume, label=ask, echo=typer.echo)
    finally:
        robot.close()


def reproduce_on_robot(
    robot_path: Path,
    scenario: Any,
    out: Path,
    quick: bool,
    resume: bool,
    *,
    dmp: Path | None = None,
) -> None:
    """``edgecut reproduce --robot FILE``: the protocol's stages that need an arm.

    The nominal DMP (``dmp``, a DMP JSON fitted to a demonstration on this arm; default: the
    scenario's, fitted to the simulated PR2's demonstration, refused for another arm) and
    the open-loop dataset run on the arm, each trial stored in ``out/store/<stage>``; Table
    I is computed on the dataset when every trial has a label, and the classifier written to
    ``out/classifier.json``; the closed-loop stage then runs on the arm: the paper's
    controller, and the scenario's ``[control] controller`` (``robust`` by default) on the
    same fruits, with McNemar's exact test between them. Without labels (a real arm and
    nobody at a terminal) the run stops after the dataset and says how to label it. The
    paired stage, the ablation and the report stay simulator-only.
    """
    import typer

    from edgecut.campaign import TrialSpec
    from edgecut.medium import SnapshotDataset, paper_protocol
    from edgecut.protocol import PAPER_SIZES, QUICK_SIZES, stage_seed

    sizes = QUICK_SIZES if quick else PAPER_SIZES
    seed = scenario.seed
    if dmp is None:
        base = TrialSpec.from_scenario(scenario, seed=stage_seed(seed, "nominal"))
    else:
        from edgecut.dmp import CartesianDMP

        with about(dmp, "--dmp"):
            dmp_dict = CartesianDMP.load(dmp).to_dict()
        base = TrialSpec(scenario, dmp_dict, None, seed=stage_seed(seed, "nominal"))
    collect = scenario.model_copy(update={"on_failure": "continue"})
    dataset_spec = TrialSpec(collect, base.dmp_dict, None, seed=stage_seed(seed, "dataset"))
    out.mkdir(parents=True, exist_ok=True)
    given = dmp is not None
    store = out / "store"
    collect_command(robot_path, base, sizes.nominal, store / "nominal", resume, dmp_given=given)
    recs = collect_command(
        robot_path, dataset_spec, sizes.dataset, store / "dataset", resume, dmp_given=given
    )
    unlabelled = [r.seed for r in recs if r.label not in ("peel", "pulp")]
    if unlabelled:
        raise CliError(
            f"{len(unlabelled)} of {len(recs)} dataset trials in "
            f"{str(out / 'store' / 'dataset')!r} "
            "have no label (a real arm has no ground truth): run 'edgecut collect --robot' at a "
            "terminal to be asked, then 'edgecut reproduce --robot ... --resume'",
            code=1,
        )
    res = paper_protocol(
        SnapshotDataset.from_records(recs), n_test=sizes.n_test, n_folds=sizes.n_folds, seed=seed
    )
    res.model.save(out / "classifier.json")
    typer.echo(res.table_markdown())
    improved = scenario.control.controller
    names = ["paper"] + ([improved] if improved not in ("none", "paper") else [])
    robot = open_robot(robot_path, scenario)
    try:
        runs = closed_loop_on_robot(
            robot,
            scenario,
            base.dmp_dict,
            res.model.to_dict(),
            names,
            sizes.closed_loop,
            out / "store",
            label=_terminal_label(robot),
            echo=typer.echo,
        )
    finally:
        robot.close()
    for line in closed_loop_summary(runs):
        typer.echo(line)


def _terminal_label(robot: Any) -> Callable[[TrialRecord], str] | None:
    """Ask the person at a terminal what happened, for an arm without ground truth."""
    import sys

    import typer

    if robot.has_ground_truth or not sys.stdin.isatty():
        return None

    def ask(rec: TrialRecord) -> str:
        return str(
            typer.prompt(
                f"seed {rec.seed}: what happened? ({', '.join(OUTCOMES)})",
                default=UNKNOWN_OUTCOME,
            )
        )

    return ask


def closed_loop_on_robot(
    robot: Any,
    scenario: Any,
    dmp_dict: dict[str, Any],
    classifier: dict[str, Any],
    names: list[str],
    n: int,
    store_root: Path,
    *,
    label: Callable[[TrialRecord], str] | None,
    echo: Callable[[str], None],
) -> dict[str, list[TrialRecord]]:
    """Each controller of ``names`` on the same ``n`` fruits (Table II's rows), on the arm.

    The paper's controller is stored in ``store_root/closed_loop``, any other in
    ``store_root/improved`` (as ``edgecut reproduce`` stores them); a trial already there is
    read, not run again (resume). Returns each controller's records, in fruit order.
    """
    from edgecut.campaign import TrialSpec, trial_seed
    from edgecut.control import controller_spec, make_controller, scenario_radial
    from edgecut.dmp import CartesianDMP
    from edgecut.protocol import stage_seed

    dmp = CartesianDMP.from_dict(dmp_dict)
    seed = stage_seed(scenario.seed, "closed_loop")
    runs: dict[str, list[TrialRecord]] = {}
    for name in names:
        cspec = controller_spec(name)
        ctl = make_controller(
            name,
            classifier,
            (-scenario_radial(scenario)).tolist(),
            control_dt=scenario.physics.control_dt,
            center=list(scenario.fruit.center),
            arm=controller_arm(robot),
        )
        spec = TrialSpec(scenario, dmp_dict, None, mode=cspec.mode, seed=seed, controller_name=name)
        stage = "closed_loop" if name == "paper" else "improved"
        store = arm_store(robot, store_root / stage, scenario.config_hash(), spec.description())
        done = set(store.indices())
        records = []
        for i in range(n):
            if i in done:
                records.append(store.read(i))
                continue
            rec = run_robot_trial(
                robot, dmp, ctl, seed=trial_seed(seed, i), mode=cspec.mode,
                controller_name=name, label=label,
            )  # fmt: skip
            store.write(i, rec)
            echo(f"{name} {i}: {_summary(rec)}")
            records.append(rec)
        runs[name] = records
    return runs


def closed_loop_summary(runs: dict[str, list[TrialRecord]]) -> list[str]:
    """One line per controller (successes of all its stored trials), and the paired test."""
    from edgecut.protocol import mcnemar_paired

    lines = []
    for name, recs in runs.items():
        wins = sum(r.outcome == "success" for r in recs)
        unknown = sum(r.outcome == UNKNOWN_OUTCOME for r in recs)
        rate = wins / len(recs) if recs else math.nan
        extra = f"; {unknown} not labelled" if unknown else ""
        lines.append(
            f"closed loop on the arm, {name}: {wins} of {len(recs)} successes ({rate:.0%}){extra}"
        )
    names = list(runs)
    if len(names) == 2 and runs[names[0]] and len(runs[names[0]]) == len(runs[names[1]]):
        m = mcnemar_paired(runs[names[0]], runs[names[1]])
        lines.append(
            f"{names[1]} against {names[0]} on the same fruits: {m['b']} / {m['c']} discordant "
            f"pairs, McNemar exact p = {m['p']:.2g}"
        )
    return lines
