"""A calibration's posterior predictive simulated again in another protocol design.

Reads a calibration folder's stored predictive draws (``predictive/pNNN.json``: each draw's
model, unit-cube point and seed; ``--files`` names others, such as wave 1's design over the
prior, ``sims/*/w1-*.json``, the prior's predictive before any conditioning) and its plan
(``calibration.json``: the priors, the scenario, the targets and the sizes), and simulates
every draw again, the same parameters and the same fruit seeds, in the scenario of
``--config`` instead of the plan's: for example ``configs/calibrated/base-sessions.toml``,
the paper's design of several segments cut from each fruit. Only what ``--config`` changes
of the plan's scenario and is not a calibrated parameter differs. Without ``--config``, the
draws are simulated again in the calibration's own scenario by this version of edgecut:
the same trials, each statistic as this version defines it (for example the early-failure
count, which now counts a failure from the entry that held the blade,
:func:`edgecut.trial.failure_onset`). Prints, per published statistic, the observed value,
the predictive's median and 90 % interval, the draws at or past the observed count with
their exact 95 % interval, and (``--json``) writes them.

Usage:
    python scripts/resimulate_predictive.py calibrations/sourced
        --config configs/calibrated/base-sessions.toml --out /tmp/sourced-k4 [--workers 2]
    python scripts/resimulate_predictive.py calibrations/mechanisms-sessions --out /tmp/recount
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np


def main(argv: list[str] | None = None) -> None:
    """Simulate the draws into ``--out`` (resumable) and print the table."""
    from edgecut.calibrate.priors import Priors
    from edgecut.calibrate.runner import Runner, write_json
    from edgecut.calibrate.simulate import SimulationTask
    from edgecut.calibrate.summary import predictive_values
    from edgecut.calibrate.tail import predictive_tail
    from edgecut.calibrate.targets import STATISTICS, targets_from_dict
    from edgecut.config import load_scenario, scenario_from_dict
    from edgecut.exceptions import InvalidValueError

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("calibration", type=Path, help="A finished calibration folder.")
    ap.add_argument(
        "--config",
        type=Path,
        default=None,
        help="The scenario to simulate in (default: the calibration's own, by this version).",
    )
    ap.add_argument("--out", type=Path, required=True, help="Folder for the simulations.")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--draws", type=int, default=None, help="Only the first N draws.")
    ap.add_argument(
        "--files",
        default="predictive/p*.json",
        help="The stored simulations to run again, a pattern inside the calibration folder "
        "(default: the predictive; 'sims/*/w1-*.json': wave 1, the prior's design).",
    )
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    plan_path = args.calibration / "calibration.json"
    if not plan_path.is_file():
        raise SystemExit(f"{args.calibration}: no calibration.json; expected a calibration folder")
    plan = json.loads(plan_path.read_text())
    draws = sorted(args.calibration.glob(args.files))[: args.draws]
    if not draws:
        raise SystemExit(
            f"{args.calibration}: no file matches {args.files!r}; finish the calibration"
        )
    priors = Priors.model_validate(plan["priors"])
    targets = targets_from_dict(plan["targets"])
    own = scenario_from_dict(plan["scenario"])
    base = own if args.config is None else load_scenario(args.config)
    if args.config is not None and base.to_dict() == own.to_dict():
        raise InvalidValueError(
            f"--config {str(args.config)!r} is the calibration's own scenario; expected "
            "another design to simulate the draws in, or no --config to simulate them again "
            "in their own"
        )
    config = "the calibration's own scenario" if args.config is None else str(args.config)
    stages = targets.stages()
    splits = int(plan["settings"].get("splits", 1))
    jobs: list[tuple[Path, SimulationTask, dict[str, Any]]] = []
    for path in draws:
        meta = json.loads(path.read_text())["meta"]
        model, u = meta["model"], np.asarray(meta["u"], dtype=np.float64)
        sc = priors.scenario(base, model, priors.values(model, u))
        task = SimulationTask(sc.to_dict(), stages, plan["sizes"], int(meta["seed"]), splits)
        name = path.name if args.files == "predictive/p*.json" else f"{meta['model']}-{path.name}"
        jobs.append((args.out / name, task, {**meta, "config": config}))
    args.out.mkdir(parents=True, exist_ok=True)
    runs = Runner(args.workers, None, progress=True).run(jobs, "predictive")
    table: dict[str, Any] = {"calibration": str(args.calibration), "config": config}
    observed = targets.observed()
    for name, obs in observed.items():
        vals = predictive_values(runs, name, targets)
        if not vals:
            continue
        q05, med, q95 = (float(v) for v in np.quantile(vals, [0.05, 0.5, 0.95]))
        row: dict[str, Any] = {"observed": obs, "median": med, "q05": q05, "q95": q95}
        if STATISTICS[name].kind == "count":
            row["tail"] = predictive_tail(vals, obs, targets.trials(name))
        table[name] = row
        tail = row.get("tail")
        reach = (
            f"  at or past it: {tail['reached']} of {tail['draws']} "
            f"({tail['interval95'][0]:.3f}-{tail['interval95'][1]:.3f})"
            if tail
            else ""
        )
        print(f"{name:40s} observed {obs:.3f}  median {med:.3f} (90 %: {q05:.3f}-{q95:.3f}){reach}")
    if args.json is not None:
        write_json(args.json, table)


if __name__ == "__main__":
    main()
