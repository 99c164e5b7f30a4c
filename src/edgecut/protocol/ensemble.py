"""The paper's and an improved controller on every world of an ensemble: ``edgecut ensemble``.

:func:`run_ensemble` runs, for each world (a scenario: a draw of the calibration's
posterior, a harder variant, any scenario file), the paper's protocol (its classifier
trained as the paper trains it) and then open loop, the paper's controller and the
improved controller on the same fresh fruits (:func:`~edgecut.protocol.paper.reproduce`
with ``paired``), and makes one row per world of the results (:func:`ensemble_row`):
successes of each, McNemar's exact tests of the paper's against open loop and of the
improved against the paper's, torn segments, the success bound and Table I's test
misclassification. :mod:`edgecut.report.ensemble` reads the rows back (checked), and makes
their table and figure.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from edgecut.config import Scenario
from edgecut.exceptions import EdgecutError, InvalidValueError
from edgecut.protocol.paper import PAPER_SIZES, ProtocolSizes, reproduce

__all__ = ["ensemble_row", "run_ensemble"]


def ensemble_row(world: str, results: Mapping[str, Any]) -> dict[str, Any]:
    """One world's row of the ensemble table, from its ``results.json``.

    Args:
        world: The world's name (the table's first column).
        results: A reproduce run's results with its paired stage and an improved controller
            (``reproduce(..., paired=N)`` with ``improved`` not ``"none"``).

    Returns:
        ``world``, ``n`` (paired fruits), the successes of ``open_loop``, ``paper`` and
        ``improved`` (named ``improved_name``), ``paper_vs_open`` and ``improved_vs_paper``
        (McNemar ``b``, ``c``, ``p``), ``torn`` per row, ``early_paper`` (the paper's
        failures in the first second), ``bound`` (the paired fruits' success bound),
        ``table1_test``, ``dataset`` (the dataset's successes, or ``None``) and
        ``world_hash`` (:func:`world_hash`).

    Raises:
        InvalidValueError: If the results have no paired stage or no improved controller.
    """
    p = results.get("paired")
    if not isinstance(p, Mapping):
        raise InvalidValueError(f"world {world!r}: the results have no paired stage ('paired')")
    rows, tests = p["rows"], p["mcnemar"]
    improved = next((k for k in rows if k not in ("open_loop", "paper")), None)
    if improved is None:
        raise InvalidValueError(
            f"world {world!r}: the paired stage ran no improved controller beside the paper's"
        )
    return {
        "world": world,
        "n": p["n"],
        "open_loop": rows["open_loop"]["success"],
        "paper": rows["paper"]["success"],
        "improved_name": improved,
        "improved": rows[improved]["success"],
        "paper_vs_open": tests["paper_vs_open_loop"],
        "improved_vs_paper": tests[f"{improved}_vs_paper"],
        "torn": {k: rows[k]["failures"]["segment_torn"] for k in rows},
        "early_paper": rows["paper"]["early_failures"],
        "bound": p["success_bound"],
        "table1_test": results["classifier"]["test"]["misclassification"],
        "dataset": results["dataset"]["success"] if "dataset" in results else None,
        "world_hash": world_hash(results.get("config")),
    }


def world_hash(config: Any) -> str | None:
    """The configuration hash of a run's world at one segment a fruit (``None``: unknown).

    What identifies a world whatever its file is called and however its fruits were cut:
    :func:`edgecut.report.ensemble.world_label` marks a row in-sample by it.
    """
    from edgecut.config import scenario_from_dict, with_segments_per_fruit

    if not isinstance(config, Mapping):
        return None
    try:
        return with_segments_per_fruit(scenario_from_dict(dict(config)), 1).config_hash()
    except EdgecutError:
        return None


def run_ensemble(
    worlds: Sequence[tuple[str, Scenario]],
    *,
    out: str | Path = "out/ensemble",
    paired: int = 100,
    improved: str | None = None,
    workers: int = 2,
    sizes: ProtocolSizes = PAPER_SIZES,
    resume: bool = False,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """The protocol and the paired fruits on every world; one row per world.

    Args:
        worlds: ``(name, scenario)`` pairs; each runs into ``out/<name>`` (a reproduce
            run's folder), so the names must differ.
        out: Output folder.
        paired: Fruits on which open loop and both controllers run (each world's own).
        improved: The improved controller; ``None`` takes each scenario's
            ``[control] controller``.
        workers: Local worker processes.
        sizes: The protocol's trial counts.
        resume: Reuse the trials already under ``out`` (the same seeds give the same
            trials, so a second controller on the same worlds runs only its own).
        on_row: Called with each world's row once its run is done.

    Returns:
        The rows (:func:`ensemble_row`), each with ``seconds``, the world's wall time.

    Raises:
        InvalidValueError: If ``worlds`` is empty or names a world twice, ``paired`` is
            not an int >= 1, or a world would run no improved controller (``"none"``).
    """
    names = [name for name, _ in worlds]
    if not names:
        raise InvalidValueError("worlds must hold at least one (name, scenario); got none")
    for name in names:
        if names.count(name) > 1:
            raise InvalidValueError(
                f"worlds name {name!r} {names.count(name)} times; each runs into out/<name>"
            )
    if isinstance(paired, bool) or not isinstance(paired, int) or paired < 1:
        raise InvalidValueError(f"paired must be an int >= 1; got {paired!r}")
    for name, scenario in worlds:
        if (scenario.control.controller if improved is None else improved) == "none":
            raise InvalidValueError(
                f"world {name!r} names no improved controller ('none'); the table compares "
                "one with the paper's: pass improved"
            )
    table = []
    for name, scenario in worlds:
        t0 = time.perf_counter()
        result = reproduce(
            scenario,
            out=Path(out) / name,
            workers=workers,
            sizes=sizes,
            paired=paired,
            improved=improved,
            resume=resume,
            progress=False,
        )
        row = ensemble_row(name, result.results)
        row["seconds"] = time.perf_counter() - t0
        table.append(row)
        if on_row is not None:
            on_row(row)
    return table
