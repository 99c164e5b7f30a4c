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
   36 of 50), against the dataset's open-loop rate; and on the same fruits the improved
   controller.
6. **Paired** (``paired=N``): open loop and closed loop on the same ``N`` fruits, with an
   exact McNemar test on the paired outcomes and the fruits' success bound.

Every stage's trials are seeded from ``(seed, stage)``, and every trial from its stage
seed and its index (:func:`edgecut.campaign.trial_seed`), so the results do not depend on
the number of workers. The protocol returns its results and writes ``results.json`` and
the classifier; the report (:func:`edgecut.report.write_report`) is its caller's to write.
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from edgecut._numerics import blas_info
from edgecut._version import __version__
from edgecut._workers import start_local_workers
from edgecut.campaign import TrialSpec, run_campaign
from edgecut.config import Scenario
from edgecut.control import (
    CONTROLLERS,
    ControllerSpec,
    check_scenario_controller,
    controller_spec,
    make_controller,
    scenario_radial,
)
from edgecut.dmp import CartesianDMP
from edgecut.exceptions import InvalidValueError
from edgecut.medium import MediumClassifier, ProtocolResult, SnapshotDataset, paper_protocol
from edgecut.protocol.bound import SessionEnv, shares, simulator_search
from edgecut.protocol.kernel_cache import compile_notice
from edgecut.protocol.summary import (
    clustered_rate,
    clustered_records,
    jsonable,
    mcnemar_paired,
    outcome_summary,
    segment_rates,
    summary_line,
)
from edgecut.seeding import trial_session
from edgecut.sim import CuttingEnv
from edgecut.sim.bound import success_bound
from edgecut.trial import TrialRecord

__all__ = [
    "PAPER_SIZES",
    "QUICK_SIZES",
    "STAGES",
    "NamedControllers",
    "ProtocolSizes",
    "ReproduceResult",
    "reproduce",
    "stage_seed",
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
    log: Callable[[str], None] | None = None,
) -> ReproduceResult:
    """Run the paper's protocol in the simulator; write ``results.json`` and the classifier.

    Args:
        scenario: The scenario; ``None`` for ``configs/paper.toml``.
        out: Output folder: ``results.json``, ``classifier.json`` and the trial stores
            (``store/<stage>``).
        seed: Campaign seed; ``None`` takes the scenario's.
        workers: Local worker processes.
        scheduler: A Dask scheduler address or client (overrides ``workers``).
        sizes: Trial counts (:data:`PAPER_SIZES`, or :data:`QUICK_SIZES` for a first look).
        paired: Fruits on which open and closed loop both run (0: none).
        improved: A controller of :data:`~edgecut.control.CONTROLLERS` run beside the
            paper's on the same fresh fruits (a third row of Table II, compared by
            McNemar's exact test); ``"none"`` runs the paper's only; ``None`` takes the
            scenario's ``[control] controller``.
        ablation: With ``paired``, run every named controller on the paired fruits.
        resume: Reuse trials already in the stores (same configuration only).
        progress: Show progress bars.
        log: Called with one line per stage (``None``: silent).

    Returns:
        The results, records, classifier and dataset.
    """
    scenario = Scenario.default() if scenario is None else scenario
    seed = scenario.seed if seed is None else int(seed)
    check_scenario_controller(scenario, repr(scenario.name))
    if paired < 0:
        raise InvalidValueError(f"paired must be >= 0; got {paired}")
    improved = scenario.control.controller if improved is None else improved
    improved_spec = None if improved == "none" else controller_spec(improved)
    if ablation and not paired:
        raise InvalidValueError("ablation needs paired > 0 (the fruits every controller runs on)")
    run = _Stages(Path(out), workers, scheduler, resume, progress, log or (lambda _msg: None))
    # The paper's stages keep their trial counts whatever the fruit session: "50 trials ...
    # in a total of 12 different grapefruits" (at K segments a fruit, trial i is segment
    # i % K of fruit i // K, as the calibration simulates them); --paired counts fruits.
    trials = sizes
    if scheduler is None:
        start_local_workers(workers)  # their imports overlap the demonstration's fit
    run.out.mkdir(parents=True, exist_ok=True)
    notice = None if scheduler is not None else compile_notice()
    if notice is not None:  # said before the first trial compiles the kernels
        run.say(notice)

    # 1. Demonstration and nominal DMP.
    base = run.timed("fit_dmp", TrialSpec.from_scenario, scenario, seed=stage_seed(seed, "nominal"))
    run.say(f"fitted the nominal DMP to the demonstration ({run.seconds['fit_dmp']:.2f} s)")

    # 2. The nominal DMP on fresh fruits.
    run.campaign("nominal", base, trials.nominal, "nominal DMP")

    # 3. The open-loop dataset: every path run to its end for 24 snapshots.
    collect = scenario.model_copy(update={"on_failure": "continue"})
    dataset_spec = TrialSpec(collect, base.dmp_dict, None, seed=stage_seed(seed, "dataset"))
    run.campaign("dataset", dataset_spec, trials.dataset, "open-loop dataset")

    # 4. The classifier: Table I.
    dataset, table1 = run.timed("classifier", _table_one, run.records["dataset"], trials, seed)
    run.say(
        f"classifier: validation misclassification {table1.validation.misclassification:.0%}, "
        f"test {table1.test.misclassification:.0%}"
    )

    # 5. Closed loop on fresh fruits: the paper's controller, then the improved one on the
    # same fruits (same stage seed: paired).
    named = NamedControllers(scenario, base, table1.model)
    cl_seed = stage_seed(seed, "closed_loop")
    run.campaign(
        "closed_loop",
        named.spec("paper", cl_seed),
        trials.closed_loop,
        "closed loop (paper's controller)",
    )
    if improved_spec is not None:
        run.campaign(
            "improved",
            named.spec(improved_spec.name, cl_seed),
            trials.closed_loop,
            f"closed loop ({improved_spec.name})",
        )

    # 6. Open loop and closed loop on the same fruits.
    paired_results = None
    if paired:
        extra = [] if improved_spec is None else [improved_spec.name]
        if ablation:
            extra = [n for n in CONTROLLERS if n != "paper"]
        paired_results = _paired_stage(run, named, stage_seed(seed, "paired"), paired, extra)

    results = _results(scenario, seed, sizes, run, table1, improved_spec, paired_results)
    (run.out / "results.json").write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    table1.model.save(run.out / "classifier.json")
    return ReproduceResult(results, run.records, table1.model, dataset, scenario, run.out)


@dataclass
class _Stages:
    """The protocol's campaigns into one output folder, each stored, timed and logged."""

    out: Path
    workers: int
    scheduler: Any
    resume: bool
    progress: bool
    say: Callable[[str], None]
    records: dict[str, list[TrialRecord]] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    started: float = field(default_factory=time.perf_counter)

    def campaign(self, name: str, spec: TrialSpec, n: int, label: str) -> list[TrialRecord]:
        """Run (or resume) the stage ``name``: ``n`` trials of ``spec`` in ``store/<name>``."""
        t0 = time.perf_counter()
        self.records[name] = run_campaign(
            spec,
            n,
            store=self.out / "store" / name,
            workers=self.workers,
            scheduler=self.scheduler,
            resume=self.resume,
            progress=self.progress,
        )
        self.seconds[name] = time.perf_counter() - t0
        self.say(summary_line(label, self.records[name]))
        return self.records[name]

    def timed(self, name: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """``fn(*args, **kwargs)``, its wall time kept as the stage ``name``'s."""
        t0 = time.perf_counter()
        value = fn(*args, **kwargs)
        self.seconds[name] = time.perf_counter() - t0
        return value


def _table_one(
    records: list[TrialRecord], sizes: ProtocolSizes, seed: int
) -> tuple[SnapshotDataset, ProtocolResult]:
    """The open-loop dataset's snapshots and the paper's Table I protocol on them."""
    dataset = SnapshotDataset.from_records(records)
    return dataset, paper_protocol(dataset, n_test=sizes.n_test, n_folds=sizes.n_folds, seed=seed)


class NamedControllers:
    """Campaigns of the named controllers on the trained classifier, on one nominal DMP."""

    def __init__(self, scenario: Scenario, base: TrialSpec, classifier: MediumClassifier):
        self.scenario = scenario
        self.base = base
        self.toward_center = (-np.asarray(scenario_radial(scenario))).tolist()
        self.model_json = classifier.to_dict()

    def spec(self, name: str, campaign_seed: int) -> TrialSpec:
        """A campaign of the named controller (in its own trial mode) on ``campaign_seed``."""
        factory = functools.partial(
            make_controller,
            name,
            self.model_json,
            self.toward_center,
            control_dt=self.scenario.physics.control_dt,
            center=list(self.scenario.fruit.center),
        )
        return TrialSpec(
            self.scenario,
            self.base.dmp_dict,
            factory,
            mode=controller_spec(name).mode,
            seed=campaign_seed,
            controller_name=name,
        )

    def open_loop(self, campaign_seed: int) -> TrialSpec:
        """A campaign of the nominal DMP alone on ``campaign_seed``."""
        return TrialSpec(self.scenario, self.base.dmp_dict, None, seed=campaign_seed)


def _paired_stage(
    run: _Stages, named: NamedControllers, p_seed: int, fruits: int, extra: list[str]
) -> dict[str, Any]:
    """Open loop, the paper's controller and ``extra`` controllers on the same ``fruits``.

    In a fruit session (K segments per fruit) they run on the fruits' ``fruits K``
    segments, and each comparison also gets the clustered test and intervals
    (:func:`~edgecut.protocol.summary.clustered_records`) beside the plain McNemar test.
    """
    per_fruit = named.scenario.fruit.segments_per_fruit
    n = fruits * per_fruit
    run.campaign("paired_open", named.open_loop(p_seed), n, "paired open loop")
    run.campaign("paired_paper", named.spec("paper", p_seed), n, "paired closed loop")
    opened, paper = run.records["paired_open"], run.records["paired_paper"]
    rows = {"open_loop": outcome_summary(opened), "paper": outcome_summary(paper)}
    pairs = {"paper_vs_open_loop": (opened, paper)}
    for name in extra:
        recs = run.campaign(
            f"paired_{name}", named.spec(name, p_seed), n, f"paired closed loop ({name})"
        )
        rows[name] = outcome_summary(recs)
        pairs[f"{name}_vs_open_loop"] = (opened, recs)
        pairs[f"{name}_vs_paper"] = (paper, recs)
    tests = {k: mcnemar_paired(a, b) for k, (a, b) in pairs.items()}
    session: dict[str, Any] = {}
    if per_fruit > 1:
        session = {
            "fruits": fruits,
            "segments_per_fruit": per_fruit,
            "clustered": {k: clustered_records(a, b, seed=p_seed) for k, (a, b) in pairs.items()},
            "clustered_rates": {
                k: clustered_rate(
                    run.records["paired_open" if k == "open_loop" else f"paired_{k}"], seed=p_seed
                )
                for k in rows
            },
            "by_segment": {
                k: segment_rates(run.records["paired_open" if k == "open_loop" else f"paired_{k}"])
                for k in rows
            },
        }
    bound = paired_bound(named.open_loop(p_seed), n)
    names = ["open_loop", "paper", *extra]
    campaigns = {
        k: run.records["paired_open" if k == "open_loop" else f"paired_{k}"] for k in names
    }
    bound["shares"] = shares(bound, campaigns)
    bound.pop("lost_seeds")
    bound.pop("saved_seeds")
    return {"n": n, "rows": rows, "mcnemar": tests, "success_bound": bound, **session}


def paired_bound(spec: TrialSpec, n: int) -> dict[str, Any]:
    """:func:`edgecut.sim.bound.success_bound` on the paired trials, at the paper's gain.

    With the simulator's search (:func:`edgecut.protocol.bound.simulator_search`); in a
    fruit session, per segment (:class:`~edgecut.protocol.bound.SessionEnv`).
    """
    per_fruit = spec.scenario.fruit.segments_per_fruit
    sessions = [trial_session(spec.campaign_seed, per_fruit, i) for i in range(n)]
    seeds = [seed for seed, _ in sessions]
    env: Any = CuttingEnv(spec.scenario)
    if per_fruit > 1:
        env = SessionEnv(env, {seed: seg for seed, seg in sessions if seg is not None})
    dmp = CartesianDMP.from_dict(spec.dmp_dict)
    return success_bound(env, dmp, seeds, gain=0.01, search=simulator_search(env, dmp, 0.01))


def _results(
    scenario: Scenario,
    seed: int,
    sizes: ProtocolSizes,
    run: _Stages,
    table1: ProtocolResult,
    improved_spec: ControllerSpec | None,
    paired: dict[str, Any] | None,
) -> dict[str, Any]:
    """The content of ``results.json``."""
    records = run.records
    classifier = table1.model
    dataset_summary = outcome_summary(records["dataset"])
    results: dict[str, Any] = {
        "edgecut_version": __version__,
        "blas": blas_info(),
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
    if paired is not None:
        results["paired"] = paired
    if scenario.fruit.segments_per_fruit > 1:  # the stages' trials cut K to a fruit
        results["segments_per_fruit"] = scenario.fruit.segments_per_fruit
    results["stages_s"] = run.seconds
    results["wall_s"] = time.perf_counter() - run.started
    return jsonable(results)
