"""The paper's protocol on a ROS 2 arm: the stages that need an arm, each stored as it runs.

:func:`reproduce_on_robot` runs the nominal DMP and the open-loop dataset on the arm,
computes Table I on the dataset once every trial has a label, and runs the closed loop
(:func:`closed_loop_on_robot`): the paper's controller and an improved one on the same
fruits, with McNemar's exact test between them (:func:`closed_loop_summary`). The paired
stage, the ablation and the report stay simulator-only. ``edgecut reproduce --robot`` is
this function behind the command line.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from edgecut.exceptions import EdgecutError
from edgecut.realarm.trials import (
    Label,
    Place,
    arm_store,
    collect_on_robot,
    controller_arm,
    open_robot,
    session_of,
    session_seeds,
    stored_trials,
)
from edgecut.ros2.file import RobotFile
from edgecut.ros2.types import UNKNOWN_OUTCOME
from edgecut.trial import TrialRecord

if TYPE_CHECKING:
    from edgecut.medium import ProtocolResult
    from edgecut.protocol import ProtocolSizes

__all__ = [
    "ArmReproduceResult",
    "UnlabelledTrials",
    "closed_loop_on_robot",
    "closed_loop_summary",
    "reproduce_on_robot",
]


class UnlabelledTrials(EdgecutError, RuntimeError):
    """Dataset trials without a label: Table I cannot be computed until someone labels them."""


@dataclass(frozen=True)
class ArmReproduceResult:
    """What :func:`reproduce_on_robot` ran.

    Attributes:
        table: Table I on the arm's dataset (its ``model`` is written to ``classifier.json``).
        runs: Each closed-loop controller's records, in fruit order.
        summary: :func:`closed_loop_summary` of ``runs``.
    """

    table: ProtocolResult
    runs: dict[str, list[TrialRecord]]
    summary: list[str]


def reproduce_on_robot(
    robot: RobotFile,
    scenario: Any,
    out: Path,
    *,
    sizes: ProtocolSizes | None = None,
    resume: bool = False,
    dmp: dict[str, Any] | None = None,
    label: Label | None = None,
    place: Place | None = None,
    echo: Callable[[str], None] = lambda _line: None,
) -> ArmReproduceResult:
    """The protocol's stages that need an arm, on the arm of ``robot``.

    The nominal DMP (``dmp``, a DMP's JSON dict fitted to a demonstration on this arm;
    default: the scenario's, fitted to the simulated PR2's demonstration, refused for
    another arm) and the open-loop dataset run on the arm, each trial stored in
    ``out/store/<stage>``; Table I is computed on the dataset when every trial has a
    label, and the classifier written to ``out/classifier.json``; the closed-loop stage
    then runs: the paper's controller, and the scenario's ``[control] controller``
    (``robust`` by default) on the same fruits. The arm is opened for each stage and
    closed after it.

    Args:
        robot: The robot file.
        scenario: The scenario (its seed, its sizes' stage seeds, its controller).
        out: The run's folder (created if missing).
        sizes: The stages' trial counts (:data:`edgecut.protocol.PAPER_SIZES` by default).
        resume: Read the trials already stored instead of refusing the stores.
        dmp: The nominal DMP, ``CartesianDMP.to_dict()``; ``None`` for the scenario's.
        label: Asked for each trial a real arm ends ``unknown`` (see
            :func:`~edgecut.realarm.trials.run_robot_trial`).
        place: With the scenario's ``[fruit] segments_per_fruit`` K > 1 (every stage then
            cuts its trials as K segments of each fruit in turn, as the simulator's
            ``reproduce`` does, its counts unchanged): called before each trial, the person
            placing a new fruit or turning the fruit to its next segment
            (:data:`~edgecut.realarm.trials.Place`).
        echo: Called with one line per trial run, Table I (Markdown) and the summary.

    Raises:
        UnlabelledTrials: If dataset trials have no label (a real arm and no ``label``):
            the stages so far are stored; label them and resume.
        ConfigError: See :func:`~edgecut.realarm.trials.open_robot`.
    """
    from edgecut.campaign import TrialSpec
    from edgecut.medium import SnapshotDataset, paper_protocol
    from edgecut.protocol import PAPER_SIZES, stage_seed

    sizes = PAPER_SIZES if sizes is None else sizes
    seed = scenario.seed
    if dmp is None:
        base = TrialSpec.from_scenario(scenario, seed=stage_seed(seed, "nominal"))
    else:
        base = TrialSpec(scenario, dmp, None, seed=stage_seed(seed, "nominal"))
    collect = scenario.model_copy(update={"on_failure": "continue"})
    dataset_spec = TrialSpec(collect, base.dmp_dict, None, seed=stage_seed(seed, "dataset"))
    out.mkdir(parents=True, exist_ok=True)
    given, store = dmp is not None, out / "store"
    recs: list[TrialRecord] = []
    for spec, n, stage in (
        (base, sizes.nominal, "nominal"),
        (dataset_spec, sizes.dataset, "dataset"),
    ):
        arm = open_robot(robot, spec.scenario, dmp_given=given)
        try:
            recs = collect_on_robot(
                arm, spec, n, store / stage, resume=resume, label=label, place=place, echo=echo
            )
        finally:
            arm.close()
    unlabelled = [r.seed for r in recs if r.label not in ("peel", "pulp")]
    if unlabelled:
        raise UnlabelledTrials(
            f"{len(unlabelled)} of {len(recs)} dataset trials in {str(store / 'dataset')!r} "
            "have no label (a real arm has no ground truth): run 'edgecut collect --robot' at a "
            "terminal to be asked (or pass a label function), then 'edgecut reproduce --robot "
            "... --resume'"
        )
    res = paper_protocol(
        SnapshotDataset.from_records(recs), n_test=sizes.n_test, n_folds=sizes.n_folds, seed=seed
    )
    res.model.save(out / "classifier.json")
    echo(res.table_markdown())
    improved = scenario.control.controller
    names = ["paper"] + ([improved] if improved not in ("none", "paper") else [])
    arm = open_robot(robot, scenario)
    try:
        runs = closed_loop_on_robot(
            arm, scenario, base.dmp_dict, res.model.to_dict(), names, sizes.closed_loop, store,
            label=label, place=place, echo=echo,
        )  # fmt: skip
    finally:
        arm.close()
    summary = closed_loop_summary(runs)
    for line in summary:
        echo(line)
    return ArmReproduceResult(res, runs, summary)


def closed_loop_on_robot(
    robot: Any,
    scenario: Any,
    dmp_dict: dict[str, Any],
    classifier: dict[str, Any],
    names: list[str],
    n: int,
    store_root: Path,
    *,
    label: Label | None = None,
    place: Place | None = None,
    echo: Callable[[str], None] = lambda _line: None,
) -> dict[str, list[TrialRecord]]:
    """Each controller of ``names`` on the same ``n`` fruits (Table II's rows), on the arm.

    The paper's controller is stored in ``store_root/closed_loop``, any other in
    ``store_root/improved`` (as ``edgecut reproduce`` stores them); a trial already there is
    read, not run again (resume). ``echo`` is called with one line per trial run. With the
    scenario's ``[fruit] segments_per_fruit`` K > 1 each controller's trials are K segments
    of each fruit in turn, ``place`` called before each, and a controller that remembers
    the fruit (``memory``, ``roboninja``) carries what one segment showed to the next
    (:func:`~edgecut.realarm.trials.stored_trials`).

    Returns:
        Each controller's records, in fruit order.
    """
    from edgecut.campaign import TrialSpec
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
        per_fruit = int(scenario.fruit.segments_per_fruit)
        seeds, segments = session_seeds(seed, per_fruit, n)
        runs[name] = stored_trials(
            robot, dmp, ctl, store, seeds, name, echo, mode=cspec.mode, controller_name=name,
            label=label, **session_of(per_fruit, segments, place),
        )  # fmt: skip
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
