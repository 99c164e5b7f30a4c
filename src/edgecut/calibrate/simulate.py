"""One simulation of the protocol at one parameter set: the statistics the targets name.

:func:`simulate` runs the stages a targets file needs (the nominal DMP, the open-loop
dataset, Table I, the paper's closed loop) in this process, with the protocol's own stage
seeds, so every parameter set meets the same fruits (common random numbers): a change in
a statistic between two parameter sets is the parameters', not the fruits'. Table I is a
statistic of the whole dataset and its random split: it is computed over ``splits`` split
seeds, whose mean and variance are kept (its sampling distribution, not one draw).
:func:`statistics_of` computes the same statistics from any records, real or simulated;
:func:`targets_from_store` makes targets of a store of real recordings with it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from edgecut.calibrate.targets import Sizes, Targets
from edgecut.exceptions import InvalidValueError

__all__ = [
    "ProtocolStatistics",
    "SimulationTask",
    "one_split",
    "simulate",
    "split_seed",
    "statistics_of",
    "targets_from_store",
    "vector",
]


def split_seed(seed: int, k: int) -> int:
    """The seed of Table I's ``k``-th random split (``k = 0``: ``seed``, as reproduce)."""
    if k == 0:
        return int(seed)
    return int(np.random.SeedSequence([seed, 1000 + k]).generate_state(1)[0])


@dataclass(frozen=True)
class SimulationTask:
    """What a worker needs for one simulation (picklable; no model objects).

    Attributes:
        scenario: The scenario, as :meth:`edgecut.config.Scenario.to_dict` gives it.
        stages: The stages to run (:meth:`Targets.stages`).
        sizes: The protocol's sizes.
        seed: The protocol seed (the same for every parameter set: common random numbers).
        splits: Table I's random splits.
    """

    scenario: dict[str, Any]
    stages: tuple[str, ...]
    sizes: dict[str, int]
    seed: int
    splits: int = 1


class ProtocolStatistics(NamedTuple):
    """What :func:`statistics_of` computes from a protocol's records.

    Attributes:
        values: The statistics by name, each in [0, 1] (Table I's: the mean over the splits).
        split_var: Table I's variance over the splits, by name (NaN with one split).
        model: The classifier of the first split (``None`` without Table I).
        split_values: Table I's value in each split, by name, in split order (split 0 is
            the split ``edgecut reproduce`` makes with the same seed).
    """

    values: dict[str, float]
    split_var: dict[str, float]
    model: Any
    split_values: dict[str, list[float]]


def one_split(result: dict[str, Any], name: str, splits: int = 1) -> float | None:
    """A stored simulation's statistic ``name`` as an observation of ``splits`` splits.

    Table I's rates are simulated over several random splits, and their mean is what the
    emulators learn; a paper reports one split, so its predictive must be of one split too
    (the mean over the first ``splits`` splits, finite ones only). A statistic that is not
    a Table I rate, or a simulation stored without its splits, gives its stored value.
    """
    per = result.get("split_values", {}).get(name)
    if per is not None:
        vals = [float(v) for v in per[: max(1, int(splits))] if v is not None and np.isfinite(v)]
        return float(np.mean(vals)) if vals else None
    value = result.get("statistics", {}).get(name)
    return None if value is None or not np.isfinite(value) else float(value)


def vector(result: dict[str, Any], names: Sequence[str]) -> list[float]:
    """A stored simulation's statistics ``names``, in order (NaN where undefined).

    ``result`` is the stored file's content: ``{"meta": ..., "result": simulate(task)}``.
    """
    stats = result["result"]["statistics"]
    return [float("nan") if stats.get(n) is None else float(stats[n]) for n in names]


def simulate(task: SimulationTask) -> dict[str, Any]:
    """Run ``task``'s stages; return the statistics, their splits, outcomes and seconds.

    The keys: ``statistics`` maps statistic names to numbers in [0, 1] (Table I's: the mean
    over the splits), ``split_var`` Table I's variance over the splits (NaN with one
    split), ``split_values`` Table I's value per split, ``outcomes`` each stage's trial
    outcomes, ``seconds`` the wall time.
    """
    from edgecut.campaign import TrialSpec, run_campaign
    from edgecut.config import scenario_from_dict
    from edgecut.protocol import NamedControllers, stage_seed

    t0 = time.perf_counter()
    scenario = scenario_from_dict(task.scenario)
    sizes = Sizes(**task.sizes)
    seed = task.seed
    records: dict[str, list[Any]] = {}
    base = TrialSpec.from_scenario(scenario, seed=stage_seed(seed, "nominal"))
    if "nominal" in task.stages:
        records["nominal"] = run_campaign(base, sizes.nominal, workers=1, progress=False)
    if "dataset" in task.stages:
        collect = scenario.model_copy(update={"on_failure": "continue"})
        spec = TrialSpec(collect, base.dmp_dict, None, seed=stage_seed(seed, "dataset"))
        records["dataset"] = run_campaign(spec, sizes.dataset, workers=1, progress=False)
    stats, split_var, model, split_values = statistics_of(
        records, sizes, seed, task.splits, "table1" in task.stages
    )
    if "closed_loop" in task.stages and model is None:  # no classifier: nothing to close on
        stats.update({"closed_loop.success": np.nan, "closed_loop.early_peel_failures": np.nan})
    elif "closed_loop" in task.stages:
        spec = NamedControllers(scenario, base, model).spec(
            "paper", stage_seed(seed, "closed_loop")
        )
        records["closed_loop"] = run_campaign(spec, sizes.closed_loop, workers=1, progress=False)
        stats.update(_closed_loop(records["closed_loop"]))
    outcomes = {k: [r.outcome for r in v] for k, v in records.items()}
    return {
        "statistics": stats,
        "split_var": split_var,
        "split_values": split_values,
        "outcomes": outcomes,
        "seconds": time.perf_counter() - t0,
    }


def _closed_loop(records: Sequence[Any]) -> dict[str, float]:
    from edgecut.trial import is_early_failure

    n = len(records)
    # Stuck in the peel by an entry that began before EARLY_FAILURE_S (failure_onset: the
    # entry, not the time the hold was declared, which a hold that builds or lets go puts
    # seconds later), as the report counts them.
    early = sum(1 for r in records if r.outcome == "stuck_in_peel" and is_early_failure(r))
    return {
        "closed_loop.success": sum(1 for r in records if r.success) / n,
        "closed_loop.early_peel_failures": early / n,
    }


def statistics_of(
    records: dict[str, list[Any]], sizes: Sizes, seed: int, splits: int, table1: bool = True
) -> ProtocolStatistics:
    """The statistics of stage records; Table I over ``splits`` splits of the dataset."""
    from edgecut.medium import SnapshotDataset, paper_protocol

    stats: dict[str, float] = {}
    split_var: dict[str, float] = {}
    split_values: dict[str, list[float]] = {}
    if "nominal" in records:
        nominal = records["nominal"]
        n = len(nominal)
        for key, outcome in (
            ("success", "success"),
            ("stuck", "stuck_in_peel"),
            ("torn", "segment_torn"),
        ):
            stats[f"nominal.{key}"] = sum(1 for r in nominal if r.outcome == outcome) / n
    model = None
    if "dataset" in records:
        data = records["dataset"]
        stats["dataset.success"] = sum(1 for r in data if r.success) / len(data)
        if table1:
            ds = SnapshotDataset.from_records(data)
            rows = []
            for k in range(splits):
                try:
                    res = paper_protocol(
                        ds, n_test=sizes.n_test, n_folds=sizes.n_folds, seed=split_seed(seed, k)
                    )
                except InvalidValueError:
                    # One class only (every trial succeeded, or none did): no classifier,
                    # so no Table I; the statistics are undefined, not an error.
                    rows.append((np.nan,) * 6)
                    continue
                if model is None:
                    model = res.model
                rows.append(
                    (
                        res.validation.misclassification,
                        res.validation.sensitivity,
                        res.validation.specificity,
                        res.test.sensitivity,
                        res.test.specificity,
                        res.test.misclassification,
                    )
                )
            arr = np.array(rows, dtype=np.float64)
            names = (
                "table1.validation_misclassification",
                "table1.validation_sensitivity",
                "table1.validation_specificity",
                "table1.test_sensitivity",
                "table1.test_specificity",
                "table1.test_misclassification",
            )
            for j, name in enumerate(names):
                col = arr[:, j]
                ok = col[np.isfinite(col)]
                stats[name] = float(ok.mean()) if len(ok) else float("nan")
                split_var[name] = float(ok.var(ddof=1)) if len(ok) > 1 else float("nan")
                split_values[name] = [float(v) for v in col]
    return ProtocolStatistics(stats, split_var, model, split_values)


def targets_from_store(
    store: str | Path,
    *,
    n_test: int | None = None,
    n_folds: int = 10,
    seed: int = 0,
    splits: int = 20,
) -> Targets:
    """Targets from a store of real recordings (``edgecut import``): dataset and Table I.

    The store's trials are the open-loop dataset (their labels: success or not); Table I
    is the paper's protocol on them, averaged over ``splits`` random splits (the targets
    file then says ``splits``, and a calibration compares like with like).
    """
    from edgecut.store import TrialStore

    ts = TrialStore(store, mode="r")
    recs = list(ts.records())
    if len(recs) < 4:
        raise InvalidValueError(
            f"--targets-from {str(store)!r} holds {len(recs)} trial(s); Table I needs at least 4"
        )
    n = len(recs)
    n_test = max(1, round(n * 21 / 111)) if n_test is None else n_test
    sizes = Sizes(dataset=n, n_test=n_test, n_folds=min(n_folds, n - n_test))
    stats = statistics_of({"dataset": recs}, sizes, seed, splits).values
    succ = sum(1 for r in recs if r.success)
    return Targets(
        name=f"store {Path(store).name}",
        source=f"edgecut calibrate --targets-from {store} ({n} recordings, {splits} splits)",
        sizes=sizes,
        dataset={"success": succ},
        table1={
            "splits": splits,
            "validation_misclassification": stats["table1.validation_misclassification"],
            "test_misclassification": stats["table1.test_misclassification"],
            "test_sensitivity": stats["table1.test_sensitivity"],
            "test_specificity": stats["table1.test_specificity"],
        },
    )
