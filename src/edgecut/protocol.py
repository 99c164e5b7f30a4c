"""The paper's whole protocol, end to end: what ``edgecut reproduce`` runs.

1. **Demonstrate and fit**: the scripted kinesthetic demonstration on the nominal fruit,
   and the nominal :class:`~edgecut.dmp.CartesianDMP` fitted to it.
2. **Nominal**: the nominal DMP on 10 fresh fruits, open loop (the paper: 2 of 10).
3. **Dataset**: 111 open-loop trials; every trial runs its path to the end
   (``on_failure="continue"``) so that each gives the 24 effort snapshots the classifier
   trains on, labelled by the trial's outcome (the paper: 55 of 111 successes).
4. **Classifier**: the paper's Table I protocol on the dataset (90 / 21 trial split,
   10-fold cross-validation grouped by trial); the model trained on the 90 is the one the
   controller uses.
5. **Closed loop**: 50 trials on fresh fruits with the paper's controller (the paper:
   36 of 50), against the dataset's open-loop rate.
6. **Paired** (``paired=N``): open loop and closed loop on the same ``N`` fruits, with an
   exact McNemar test on the paired outcomes.

Every stage's trials are seeded from ``(seed, stage)``, and every trial from its stage
seed and its index (:func:`edgecut.campaign.trial_seed`), so the results do not depend on
the number of workers.
"""

from __future__ import annotations

import functools
import json
import math
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from edgecut._version import __version__
from edgecut.campaign import TrialSpec, run_campaign, trial_seed
from edgecut.config import Scenario
from edgecut.control import (
    GainSchedule,
    PathRecovery,
    RadialSchedule,
    SideNormalSchedule,
    TwoPhaseSchedule,
    UncertaintyFeedback,
    jacobian_force_estimate,
)
from edgecut.exceptions import InvalidValueError, UnknownNameError
from edgecut.medium import MediumClassifier, SnapshotDataset, paper_protocol
from edgecut.medium.filters import LogOddsFilter
from edgecut.robot.knife import PARING_KNIFE
from edgecut.stats import mcnemar_exact, wilson_interval
from edgecut.trial import Mode, TrialRecord

if TYPE_CHECKING:
    from edgecut.robot import ArmModel

__all__ = [
    "ProtocolSizes",
    "PAPER_SIZES",
    "QUICK_SIZES",
    "ReproduceResult",
    "paper_controller",
    "make_controller",
    "controller_spec",
    "CONTROLLERS",
    "ControllerSpec",
    "stage_seed",
    "outcome_summary",
    "wilson_interval",
    "mcnemar_exact",
    "mcnemar_paired",
    "reproduce",
]

STAGES = ("nominal", "dataset", "closed_loop", "paired")


@dataclass(frozen=True)
class ProtocolSizes:
    """Trial counts of the protocol's stages.

    Attributes:
        nominal: Trials of the nominal DMP (the paper: 10).
        dataset: Open-loop trials of the dataset (111).
        n_test: Held-out dataset trials (21).
        n_folds: Cross-validation folds (10).
        closed_loop: Closed-loop trials on fresh fruits (50).
    """

    nominal: int = 10
    dataset: int = 111
    n_test: int = 21
    n_folds: int = 10
    closed_loop: int = 50


PAPER_SIZES = ProtocolSizes()
QUICK_SIZES = ProtocolSizes(nominal=3, dataset=24, n_test=6, n_folds=3, closed_loop=6)


def stage_seed(seed: int, stage: str) -> int:
    """The campaign seed of one stage: ``SeedSequence([seed, stage number])``."""
    number = STAGES.index(stage) + 1
    return int(
        np.random.SeedSequence([seed, number]).generate_state(1, np.uint64)[0] >> np.uint64(1)
    )


@dataclass(frozen=True)
class ControllerSpec:
    """A named controller: the correction law, its belief, its direction and its loop.

    Attributes:
        name: The name (``--controller``).
        description: One line for ``--help`` and the report.
        mode: Trial mode, ``"paper"`` (24 segments) or ``"continuous"`` (every tick).
        law: ``"proportional"`` (the paper's) or ``"integral"`` (boundary servo).
        rate: Integral law's speed ``r`` (m/s) at ``p = 1``.
        filter_time_constant: Log-odds filter time constant (s); ``None`` for the raw belief.
        direction: ``"paper"`` (toward the centre, then up), ``"side_normal"`` or
            ``"radial"`` (from the knife's edge toward the fruit's centre,
            :class:`~edgecut.control.RadialSchedule`).
        recovery: Wrap it in :class:`~edgecut.control.PathRecovery` (back the path off when
            the belief stays 0.35 above the set point for 0.2 s; two tries, 1 mm each).
        setpoint: The belief that gives no correction: ``"half"`` (0.5, the paper's premise)
            or ``"pulp_belief"`` (the classifier's median belief on successful training
            trials, :attr:`~edgecut.medium.MediumClassifier.pulp_belief_`).
        contact_gain: Log-odds per newton of estimated external force along the correction's
            direction (the contact-aware belief of :class:`~edgecut.control.UncertaintyFeedback`);
            0 leaves it off.
    """

    name: str
    description: str
    mode: Mode = "paper"
    law: Literal["proportional", "integral"] = "proportional"
    rate: float | None = None
    filter_time_constant: float | None = None
    direction: Literal["paper", "side_normal", "radial"] = "paper"
    setpoint: Literal["half", "pulp_belief"] = "half"
    recovery: bool = False
    contact_gain: float = 0.0


CONTROLLERS: dict[str, ControllerSpec] = {
    c.name: c
    for c in (
        ControllerSpec("paper", "the paper's: one correction per segment, proportional"),
        ControllerSpec(
            "paper-continuous", "the paper's law at every 10 ms tick", mode="continuous"
        ),
        ControllerSpec(
            "paper-filtered",
            "the paper's law at every tick on a log-odds filtered belief (0.2 s)",
            mode="continuous",
            filter_time_constant=0.2,
        ),
        ControllerSpec(
            "servo-half",
            "the servo steering to Pr(peel) = 0.5 (the paper's premise) instead",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            setpoint="half",
        ),
        ControllerSpec(
            "servo-raw",
            "integral boundary servo (5 mm/s) at every tick, raw belief",
            mode="continuous",
            law="integral",
            rate=0.005,
            setpoint="pulp_belief",
        ),
        ControllerSpec(
            "servo",
            "integral boundary servo (5 mm/s) at every tick, filtered belief (0.2 s)",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            setpoint="pulp_belief",
        ),
        ControllerSpec(
            "servo-recover",
            "the servo, backing the path off and re-entering 1 mm further in when caught",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            recovery=True,
            setpoint="pulp_belief",
        ),
        ControllerSpec(
            "servo-side-normal",
            "the servo along the knife's side normal instead of the paper's two axes",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            direction="side_normal",
            setpoint="pulp_belief",
        ),
        ControllerSpec(
            "paper-contact",
            "the paper's law, one correction per segment, on the contact-aware belief "
            "(0.5 log-odds per newton of estimated force along the correction)",
            contact_gain=0.5,
        ),
        ControllerSpec(
            "paper-contact-recover",
            "paper-contact, backing the path off and re-entering 1 mm further in when caught",
            contact_gain=0.5,
            recovery=True,
        ),
        ControllerSpec(
            "paper-radial",
            "the paper's law along the boundary normal (from the knife's edge toward the "
            "fruit's centre) instead of its two axes, raw belief",
            direction="radial",
        ),
        ControllerSpec(
            "paper-contact-radial",
            "paper-contact along the boundary normal: from the knife's edge toward the "
            "fruit's centre, instead of the paper's two axes",
            contact_gain=0.5,
            direction="radial",
        ),
        ControllerSpec(
            "paper-contact-radial-recover",
            "paper-contact-radial, backing the path off and re-entering 1 mm further in "
            "when caught",
            contact_gain=0.5,
            direction="radial",
            recovery=True,
        ),
        ControllerSpec(
            "paper-continuous-contact",
            "the paper's law at every tick on the contact-aware belief",
            mode="continuous",
            contact_gain=0.5,
        ),
        ControllerSpec(
            "servo-contact",
            "the servo on the contact-aware belief",
            mode="continuous",
            law="integral",
            rate=0.005,
            filter_time_constant=0.2,
            setpoint="pulp_belief",
            contact_gain=0.5,
        ),
    )
}
"""The controllers :func:`make_controller` builds, by name."""


_ARMS = threading.local()


def _pr2_arm() -> ArmModel:
    """The PR2 right arm's model (the default robot's arm), built once per thread.

    Per thread, not per process: an :class:`~edgecut.robot.ArmModel` computes its Jacobian in
    its own ``MjData``, which two threads' controllers must not share (Dask workers run
    trials in threads).
    """
    arm = getattr(_ARMS, "pr2", None)
    if arm is None:
        from edgecut.robot.pr2 import pr2_right_arm

        arm = _ARMS.pr2 = pr2_right_arm()
    return arm


def controller_spec(name: str) -> ControllerSpec:
    """The :class:`ControllerSpec` called ``name``.

    Raises:
        UnknownNameError: With the list of the names there are.
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UnknownNameError("controller", name, CONTROLLERS) from None


def make_controller(
    name: str,
    classifier: dict[str, Any],
    toward_center: Sequence[float],
    gain: float = 0.01,
    switch: float = 0.5,
    control_dt: float = 0.01,
    arm: ArmModel | None = None,
    center: Sequence[float] | None = None,
    tool_point: Sequence[float] | None = None,
) -> UncertaintyFeedback | PathRecovery:
    """Build the controller called ``name`` (see :data:`CONTROLLERS`).

    A module-level factory (picklable through :func:`functools.partial`) so every worker
    of a campaign builds its own controller from the classifier's JSON.

    Args:
        name: A key of :data:`CONTROLLERS`.
        classifier: :meth:`MediumClassifier.to_dict` of the trained classifier.
        toward_center: Horizontal direction (3,) from the segment's rim to the fruit's axis.
        gain: Gain ``g`` (m).
        switch: Path phase of the switch from the first to the second direction.
        control_dt: Control period (s), the filter's step in continuous mode.
        arm: The arm whose Jacobian turns efforts into a force estimate, for controllers
            with a contact-aware belief; ``None`` for the PR2 right arm.
        center: (3,) centre of the fruit's cut face (root frame, m), for the controllers
            that correct along the boundary normal (``direction="radial"``).
        tool_point: (3,) the blade's point (tool frame, m) those controllers move away from
            the peel; ``None`` for the middle of the paring knife's edge.

    Raises:
        UnknownNameError: If ``name`` is not a controller; the message lists those there are.
        InvalidValueError: If a radial controller is asked for without ``center``.
    """
    spec = controller_spec(name)
    model = MediumClassifier.from_dict(classifier)
    schedule: GainSchedule
    if spec.direction == "side_normal":
        schedule = SideNormalSchedule(gain=gain)
    elif spec.direction == "radial":
        if center is None:
            raise InvalidValueError(
                f"controller {name!r} corrects toward the fruit's centre: pass center=(x, y, z) "
                "(the scenario's fruit.center); got None"
            )
        schedule = RadialSchedule(
            center,
            gain=gain,
            tool_point=PARING_KNIFE.edge_mid_in_tool if tool_point is None else tool_point,
        )
    else:
        schedule = TwoPhaseSchedule.paper(toward_center, gain=gain, switch=switch)
    belief_filter = None
    if spec.filter_time_constant is not None:
        step = control_dt if spec.mode == "continuous" else 1.0
        belief_filter = LogOddsFilter(spec.filter_time_constant / step)
    setpoint = 0.5
    if spec.setpoint == "pulp_belief":
        if model.pulp_belief_ is None:
            raise InvalidValueError(
                f"controller {name!r} steers to the classifier's pulp_belief, which this "
                "model file does not hold (written by an older edgecut); retrain it"
            )
        setpoint = float(model.pulp_belief_)
    ctl = UncertaintyFeedback(
        model,
        schedule,
        belief_filter=belief_filter,
        name=spec.name,
        law=spec.law,
        rate=spec.rate,
        setpoint=setpoint,
        contact_gain=spec.contact_gain,
        force_estimate=(
            jacobian_force_estimate(arm if arm is not None else _pr2_arm())
            if spec.contact_gain > 0.0
            else None
        ),
    )
    if spec.recovery:
        return PathRecovery(ctl, trigger=min(setpoint + 0.35, 0.95), trigger_time=0.2, bias=0.001)
    return ctl


def paper_controller(
    classifier: dict[str, Any],
    toward_center: Sequence[float],
    gain: float = 0.01,
    switch: float = 0.5,
) -> UncertaintyFeedback:
    """The paper's controller: toward the fruit's centre, then upward, gain 0.01 m.

    ``make_controller("paper", ...)``; see :func:`make_controller` for the arguments.
    """
    ctl = make_controller("paper", classifier, toward_center, gain=gain, switch=switch)
    assert isinstance(ctl, UncertaintyFeedback)
    return ctl


def outcome_summary(records: Sequence[TrialRecord]) -> dict[str, Any]:
    """Trials, successes, rate, Wilson 95 % interval and failures by mode."""
    n = len(records)
    counts = Counter(r.outcome for r in records)
    k = counts.get("success", 0)
    lo, hi = wilson_interval(k, n)
    failures = {m: counts.get(m, 0) for m in ("stuck_in_peel", "segment_torn", "aborted")}
    early = sum(1 for r in records if not r.success and r.outcome_time < 1.0)
    return {
        "trials": n,
        "success": k,
        "success_rate": k / n if n else math.nan,
        "ci95": [lo, hi],
        "failures": failures,
        "early_failures": early,
    }


@dataclass
class ReproduceResult:
    """What :func:`reproduce` produced.

    Attributes:
        results: The ``results.json`` content.
        records: Trial records by stage (``nominal``, ``dataset``, ``closed_loop``, and
            ``paired_open`` / ``paired_<controller>`` when paired).
        classifier: The classifier the controller used.
        dataset: The dataset it was trained and evaluated on.
        scenario: The scenario.
        out: The output folder.
    """

    results: dict[str, Any]
    records: dict[str, list[TrialRecord]]
    classifier: MediumClassifier
    dataset: SnapshotDataset
    scenario: Scenario
    out: Path
    files: Any = field(default=None)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return value


def reproduce(
    scenario: Scenario | None = None,
    *,
    out: str | Path = "out",
    seed: int | None = None,
    workers: int = 1,
    scheduler: Any = None,
    sizes: ProtocolSizes = PAPER_SIZES,
    paired: int = 0,
    improved: str | None = None,
    ablation: bool = False,
    resume: bool = False,
    progress: bool = True,
    report: bool = True,
    render: bool = True,
    log: Callable[[str], None] | None = None,
) -> ReproduceResult:
    """Run the paper's protocol in the simulator and write its results under ``out``.

    Args:
        scenario: The scenario; ``None`` for ``configs/paper.toml``.
        out: Output folder: ``results.json``, ``tables.md``, figures, ``report.html`` and
            the trial stores (``store/<stage>``).
        seed: Campaign seed; ``None`` takes the scenario's.
        workers: Local worker processes.
        scheduler: A Dask scheduler address or client (overrides ``workers``).
        sizes: Trial counts (:data:`PAPER_SIZES`, or :data:`QUICK_SIZES` for a first look).
        paired: Fruits on which open and closed loop both run (0: none).
        improved: A controller of :data:`CONTROLLERS` run beside the paper's on the same
            fresh fruits (a third row of Table II, compared by McNemar's exact test);
            ``"none"`` runs the paper's only; ``None`` takes the scenario's
            ``[control] controller`` (``"paper-contact-radial"`` unless the file says
            otherwise).
        ablation: With ``paired``, run every controller of :data:`CONTROLLERS` on the
            paired fruits (the report's paired table becomes the ablation table).
        resume: Reuse trials already in the stores (same configuration only).
        progress: Show progress bars.
        report: Write tables, figures and ``report.html``.
        render: Render a still and a GIF of one trial (needs offscreen OpenGL).
        log: Called with one line per stage (``None``: silent).

    Returns:
        The results, records, classifier and dataset.
    """
    scenario = Scenario.default() if scenario is None else scenario
    seed = scenario.seed if seed is None else int(seed)
    if paired < 0:
        raise InvalidValueError(f"paired must be >= 0; got {paired}")
    if improved is None:
        improved = scenario.control.controller
    improved_spec = None if improved == "none" else controller_spec(improved)
    if ablation and not paired:
        raise InvalidValueError("ablation needs paired > 0 (the fruits every controller runs on)")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = log or (lambda _msg: None)
    t_start = time.perf_counter()
    stages_s: dict[str, float] = {}
    records: dict[str, list[TrialRecord]] = {}

    def campaign(name: str, spec: TrialSpec, n: int) -> list[TrialRecord]:
        t0 = time.perf_counter()
        recs = run_campaign(
            spec,
            n,
            store=out / "store" / name,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            progress=progress,
        )
        stages_s[name] = time.perf_counter() - t0
        return recs

    # 1. Demonstration and nominal DMP.
    t0 = time.perf_counter()
    base = TrialSpec.from_scenario(scenario, seed=stage_seed(seed, "nominal"))
    stages_s["fit_dmp"] = time.perf_counter() - t0
    say(f"fitted the nominal DMP to the demonstration ({stages_s['fit_dmp']:.2f} s)")

    # 2. Nominal DMP on fresh fruits.
    records["nominal"] = campaign("nominal", base, sizes.nominal)
    say(_line("nominal DMP", records["nominal"]))

    # 3. The open-loop dataset: every path run to its end for 24 snapshots.
    collect = scenario.model_copy(update={"on_failure": "continue"})
    ds_spec = TrialSpec(collect, base.dmp_dict, None, seed=stage_seed(seed, "dataset"))
    records["dataset"] = campaign("dataset", ds_spec, sizes.dataset)
    say(_line("open-loop dataset", records["dataset"]))

    # 4. Classifier: Table I.
    t0 = time.perf_counter()
    dataset = SnapshotDataset.from_records(records["dataset"])
    table1 = paper_protocol(dataset, n_test=sizes.n_test, n_folds=sizes.n_folds, seed=seed)
    classifier = table1.model
    stages_s["classifier"] = time.perf_counter() - t0
    say(
        f"classifier: validation misclassification {table1.validation.misclassification:.0%}, "
        f"test {table1.test.misclassification:.0%}"
    )

    # 5. Closed loop on fresh fruits.
    toward_center = (-np.asarray(scenario_radial(scenario))).tolist()
    model_json = classifier.to_dict()

    def named_spec(name: str, campaign_seed: int) -> TrialSpec:
        """A campaign of the named controller (its own trial mode) on the given seed."""
        factory = functools.partial(
            make_controller,
            name,
            model_json,
            toward_center,
            control_dt=scenario.physics.control_dt,
            center=list(scenario.fruit.center),
        )
        mode = controller_spec(name).mode
        return TrialSpec(
            scenario, base.dmp_dict, factory, mode=mode, seed=campaign_seed, controller_name=name
        )

    cl_spec = named_spec("paper", stage_seed(seed, "closed_loop"))
    records["closed_loop"] = campaign("closed_loop", cl_spec, sizes.closed_loop)
    say(_line("closed loop (paper's controller)", records["closed_loop"]))
    if improved_spec is not None:
        # The same fresh fruits as the paper's controller (same stage seed): paired.
        im_spec = named_spec(improved_spec.name, stage_seed(seed, "closed_loop"))
        records["improved"] = campaign("improved", im_spec, sizes.closed_loop)
        say(_line(f"closed loop ({improved_spec.name})", records["improved"]))

    dataset_summary = outcome_summary(records["dataset"])
    results: dict[str, Any] = {
        "edgecut_version": __version__,
        "seed": seed,
        "scenario": scenario.name,
        "config": scenario.to_dict(),
        "config_hash": scenario.config_hash(),
        "sizes": sizes.__dict__,
        "nominal": outcome_summary(records["nominal"]),
        "dataset": dataset_summary,
        "open_loop": dataset_summary,
        "closed_loop": outcome_summary(records["closed_loop"]),
        "classifier": {
            "validation": table1.validation.to_dict(),
            "test": table1.test.to_dict(),
            "validation_truth": None
            if table1.validation_truth is None
            else table1.validation_truth.to_dict(),
            "test_truth": None if table1.test_truth is None else table1.test_truth.to_dict(),
            "C": float(classifier.C),
            "feature_map": str(classifier.feature_map),
            "n_train": int(len(table1.train_ids)),
            "n_test": int(len(table1.test_ids)),
        },
    }
    if improved_spec is not None:
        results["improved"] = {
            "controller": improved_spec.name,
            "description": improved_spec.description,
            **outcome_summary(records["improved"]),
            "vs_paper": mcnemar_paired(records["closed_loop"], records["improved"]),
        }

    # 6. Paired comparison on the same fruits.
    if paired:
        p_seed = stage_seed(seed, "paired")
        open_spec = TrialSpec(scenario, base.dmp_dict, None, seed=p_seed)
        closed_spec = named_spec("paper", p_seed)
        records["paired_open"] = campaign("paired_open", open_spec, paired)
        records["paired_paper"] = campaign("paired_paper", closed_spec, paired)
        rows = {
            "open_loop": outcome_summary(records["paired_open"]),
            "paper": outcome_summary(records["paired_paper"]),
        }
        tests = {
            "paper_vs_open_loop": mcnemar_paired(records["paired_open"], records["paired_paper"])
        }
        say(_line("paired open loop", records["paired_open"]))
        say(_line("paired closed loop", records["paired_paper"]))
        extra = [] if improved_spec is None else [improved_spec.name]
        if ablation:
            extra = [n for n in CONTROLLERS if n != "paper"]
        for name in extra:
            records[f"paired_{name}"] = campaign(f"paired_{name}", named_spec(name, p_seed), paired)
            rows[name] = outcome_summary(records[f"paired_{name}"])
            tests[f"{name}_vs_open_loop"] = mcnemar_paired(
                records["paired_open"], records[f"paired_{name}"]
            )
            tests[f"{name}_vs_paper"] = mcnemar_paired(
                records["paired_paper"], records[f"paired_{name}"]
            )
            say(_line(f"paired closed loop ({name})", records[f"paired_{name}"]))
        results["paired"] = {
            "n": paired,
            "rows": rows,
            "mcnemar": tests,
            "success_bound": _paired_bound(scenario, base.dmp_dict, p_seed, paired),
        }

    results["stages_s"] = stages_s
    results["wall_s"] = time.perf_counter() - t_start
    results = _jsonable(results)
    (out / "results.json").write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    classifier.save(out / "classifier.json")
    result = ReproduceResult(results, records, classifier, dataset, scenario, out)
    if report:
        from edgecut.report import write_report

        t0 = time.perf_counter()
        result.files = write_report(
            results,
            records,
            out,
            classifier=classifier,
            dataset=dataset,
            scenario=scenario,
            render=render,
        )
        say(f"report written to {out / 'report.html'} ({time.perf_counter() - t0:.1f} s)")
    return result


def _paired_bound(
    scenario: Scenario, dmp_dict: dict[str, Any], campaign_seed: int, n: int
) -> dict[str, Any]:
    """:func:`edgecut.sim.bound.success_bound` on the paired fruits, at the paper's gain."""
    from edgecut.dmp import CartesianDMP
    from edgecut.sim import CuttingEnv
    from edgecut.sim.bound import success_bound

    env = CuttingEnv(scenario)
    dmp = CartesianDMP.from_dict(dmp_dict)
    seeds = [trial_seed(campaign_seed, i) for i in range(n)]
    bound = success_bound(env, dmp, seeds, gain=0.01)
    bound.pop("lost_seeds")
    return bound


def scenario_radial(scenario: Scenario) -> np.ndarray:
    """Unit horizontal vector from the fruit's axis toward the scooped segment's rim."""
    az = scenario.fruit.azimuth
    return np.array([math.cos(az), math.sin(az), 0.0])


def mcnemar_paired(first: Sequence[TrialRecord], second: Sequence[TrialRecord]) -> dict[str, Any]:
    """McNemar's exact test on trials paired by position (same seeds).

    ``b``: the first failed and the second succeeded; ``c``: the reverse.
    """
    a = [r.success for r in first]
    b = [r.success for r in second]
    gained = sum(1 for x, y in zip(a, b, strict=True) if y and not x)
    lost = sum(1 for x, y in zip(a, b, strict=True) if x and not y)
    return {"b": gained, "c": lost, "p": mcnemar_exact(gained, lost)}


def _line(name: str, records: Sequence[TrialRecord]) -> str:
    s = outcome_summary(records)
    lo, hi = s["ci95"]
    f = s["failures"]
    return (
        f"{name}: {s['success']} / {s['trials']} succeeded ({s['success_rate']:.0%}, "
        f"95 % CI {lo:.0%}-{hi:.0%}); stuck in peel {f['stuck_in_peel']}, "
        f"segment torn {f['segment_torn']}, aborted {f['aborted']}"
    )
