"""The simulated worlds nearest to every published number: a calibration's draws ranked.

Reads a finished calibration folder (its plan, its noise model in ``summary.json``) and
stored simulations (``--files``: by default the posterior predictive,
``predictive/p*.json``; or the re-simulated draws of ``scripts/resimulate_predictive.py``
``--out``), and ranks them by their distance to the paper's numbers:

* ``fitted``: the squared Mahalanobis distance of observed minus simulated over the fitted
  statistics, under the calibration's own noise model of that draw's model
  (:meth:`edgecut.calibrate.noise.NoiseModel.covariance` at the simulated values: the
  sampling noise of both sides, the multinomial of one stage's counts, the dataset's
  correlations, the segments of one fruit); about chi-square with as many degrees of
  freedom as statistics, were the draw the truth;
* ``held out``: each held-out count's squared z under a binomial variance on both sides,
  times the closed loop's design effect for a closed-loop count;
* ``all``: their sum;
* ``closed loop``: the closed loop's counts alone (Table II: its successes and its early
  failures, fitted or held out), each squared z under the binomial variance of both sides
  times the closed loop's design effect: how near a draw comes to the paper's controller
  failing as the paper says it did, whatever its Table I.

``--by`` orders the table by one of them (``all`` by default). ``--by closed-loop`` is the
rule that chose the shipped paper-consistent world (``configs/paper-consistent.toml``):
the draw nearest Table II as published; docs/calibration.md says what that choice costs.

A yardstick, not a fit: the nearest draw of 100 is the nearest of 100, and a chi-square
quantile beside each row says whether it is near in absolute terms. Prints a table;
``--json`` writes it; ``--top`` limits it.

Usage:
    python scripts/nearest_draws.py calibrations/mechanisms-sessions --top 10
    python scripts/nearest_draws.py calibrations/mechanisms-sessions
        --files /tmp/recount/p*.json [--by closed-loop]
"""

from __future__ import annotations

import argparse
import glob
import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def noise_models(summary: dict[str, Any]) -> dict[str, Any]:
    """Each model's :class:`~edgecut.calibrate.noise.NoiseModel` from a summary's ``noise``."""
    from edgecut.calibrate.noise import NoiseModel

    out = {}
    for model, raw in summary["noise"].items():
        kw = dict(raw)
        for name in ("split_var", "dataset_var"):
            kw[name] = [math.nan if v is None else float(v) for v in kw[name]]
        out[model] = NoiseModel(**kw)
    return out


def distances(
    stats: dict[str, float], model: Any, observed: dict[str, float], trials: dict[str, int]
) -> dict[str, float]:
    """``fitted``, ``held_out``, ``all`` and ``closed_loop`` distances of one draw's statistics."""
    from scipy import stats as st

    names = list(model.names)
    sim = np.array([[stats[n] for n in names]])
    obs = np.array([observed[n] for n in names])
    cov = model.covariance(sim)[0]
    r = obs - sim[0]
    fitted = float(r @ np.linalg.solve(cov, r))
    design = 1.0
    if "closed_loop.success" in names:
        j = names.index("closed_loop.success")
        design = 0.5 * (model.design("obs", j) + model.design("sim", j))

    def z2(name: str) -> float:
        n = trials[name]
        p = min(max(0.5 * (observed[name] + stats[name]), 0.5 / n), 1.0 - 0.5 / n)
        var = 2.0 * p * (1.0 - p) / n * (design if name.startswith("closed_loop.") else 1.0)
        return (observed[name] - stats[name]) ** 2 / var

    counted = [n for n in observed if n in stats and n in trials]
    held = sum(z2(n) for n in counted if n not in names)
    return {
        "fitted": fitted,
        "fitted_quantile": float(st.chi2.cdf(fitted, len(names))),
        "held_out": held,
        "all": fitted + held,
        "closed_loop": sum(z2(n) for n in counted if n.startswith("closed_loop.")),
    }


_STAGES = {"nominal": "nom", "dataset": "ds", "table1": "T1", "closed_loop": "CL"}
_NAMES = {
    "success": "ok",
    "early_peel_failures": "early",
    "validation_misclassification": "v.mis",
    "validation_sensitivity": "v.sens",
    "validation_specificity": "v.spec",
    "test_misclassification": "t.mis",
    "test_sensitivity": "t.sens",
    "test_specificity": "t.spec",
}


def _short(name: str) -> str:
    """``closed_loop.success`` as ``CL.ok``: a column heading."""
    stage, stat = name.split(".", 1)
    return f"{_STAGES.get(stage, stage)}.{_NAMES.get(stat, stat)}"


def main(argv: list[str] | None = None) -> None:
    """Rank the draws, print the table (and ``--json`` it)."""
    from edgecut.calibrate.targets import STATISTICS, targets_from_dict

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("calibration", type=Path, help="A finished calibration folder.")
    ap.add_argument("--files", default=None, help="Simulations to rank (default: predictive).")
    ap.add_argument("--top", type=int, default=None, help="Only the N nearest.")
    ap.add_argument(
        "--by", choices=("all", "fitted", "closed-loop"), default="all", help="The order."
    )
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    cal = args.calibration
    for name in ("calibration.json", "summary.json"):
        if not (cal / name).is_file():
            raise SystemExit(f"{cal}: no {name}; expected a finished calibration folder")
    plan = json.loads((cal / "calibration.json").read_text())
    summary = json.loads((cal / "summary.json").read_text())
    targets = targets_from_dict(plan["targets"])
    observed = targets.observed()
    trials = {n: targets.trials(n) for n in observed if STATISTICS[n].kind == "count"}
    models = noise_models(summary)
    pattern = args.files if args.files is not None else str(cal / "predictive" / "p*.json")
    paths = sorted(glob.glob(pattern))
    if not paths:
        raise SystemExit(f"no file matches {pattern!r}")
    rows = []
    for path in paths:
        data = json.loads(Path(path).read_text())
        meta, stats = data["meta"], data["result"]["statistics"]
        if meta["model"] not in models:
            raise SystemExit(f"{path}: model {meta['model']!r} is not in {cal}/summary.json")
        d = distances(stats, models[meta["model"]], observed, trials)
        rows.append({"file": path, "model": meta["model"], **d, "statistics": stats})
    rows.sort(key=lambda r: r[args.by.replace("-", "_")])
    rows = rows[: args.top]
    cols = [_short(n) for n in observed]
    head = " ".join(f"{c:>8s}" for c in cols)
    print(
        f"rank  {'model':22s} {'all':>6s} {'fitted':>6s} (chi2 q) {'held':>5s} {'CL':>5s}  {head}"
    )
    print(f"{'paper':57s}  " + " ".join(f"{observed[n]:8.3f}" for n in observed))
    for k, r in enumerate(rows, start=1):
        values = " ".join(f"{r['statistics'].get(n, math.nan):8.3f}" for n in observed)
        print(
            f"{k:4d}  {r['model']:22s} {r['all']:6.1f} {r['fitted']:6.1f} "
            f"({r['fitted_quantile']:.3f}) {r['held_out']:5.1f} {r['closed_loop']:5.1f}  {values}  "
            f"{Path(r['file']).name}"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
