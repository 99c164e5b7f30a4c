"""The recovery study: can the calibration find parameters it was not told?

For each of ``n`` hidden parameter sets (drawn from a finished calibration's posterior, so
they lie where its emulators were trained), the simulator produces targets on fresh fruits
(another seed, one Table I split, as a paper would report them); the calibration's
emulators, history matching and ABC-SMC then infer the parameters from those targets
alone. A parameter is recovered when its 90 % posterior interval holds the hidden value;
it is *identified* when, besides, the interval is narrower than half its prior range.
This reuses the calibration's simulations (its emulators: each wave's refitted on the
simulations up to it and its variance corrected by the next wave, as the calibration fitted
them: :func:`~edgecut.calibrate.history.rebuild_waves`; all of them truncating the prior),
so it tests what the targets can identify through this calibration's emulators, not a
calibration run from scratch. The hidden targets have the calibration's sizes and one
split, and the noise model says so.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from edgecut.calibrate.emulate import Emulator
from edgecut.calibrate.history import rebuild_waves
from edgecut.calibrate.noise import NoiseModel, noise_model
from edgecut.calibrate.posterior import importance_posterior, weighted_quantiles
from edgecut.calibrate.priors import Priors
from edgecut.calibrate.simulate import SimulationTask
from edgecut.config import Scenario, scenario_from_dict
from edgecut.exceptions import EdgecutError

__all__ = ["recovery_study"]


def _load(out: Path) -> dict[str, Any]:
    path = out / "calibration.json"
    if not (out / "posterior.csv").exists() or not path.exists():
        raise EdgecutError(f"{out}: no finished calibration (calibration.json, posterior.csv)")
    return json.loads(path.read_text())


def recovery_study(
    out: str | Path,
    n: int = 5,
    *,
    seed: int = 0,
    workers: int = 1,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the recovery study on the calibration in ``out``; write ``recovery.json``."""
    from edgecut.calibrate.runner import Runner, write_json
    from edgecut.calibrate.simulate import vector as _vector
    from edgecut.calibrate.targets import targets_from_dict

    say = log or (lambda _msg: None)
    out = Path(out)
    plan = _load(out)
    priors = Priors.model_validate(plan["priors"])
    targets = targets_from_dict(plan["targets"])
    scenario: Scenario = scenario_from_dict(plan["scenario"])
    fitted: list[str] = plan["fitted"]
    sizes: dict[str, int] = plan["sizes"]
    s = plan["settings"]
    settings = SimpleNamespace(**s)
    emulators: dict[str, list[Emulator]] = {}
    noise: dict[str, NoiseModel] = {}
    every_rep = [json.loads(p.read_text()) for p in sorted((out / "noise").glob("*.json"))]
    for m in priors.model_names:
        sims = [json.loads(p.read_text()) for p in sorted((out / "sims" / m).glob("*.json"))]
        sims = [r for r in sims if int(r["meta"].get("wave", 1)) <= s["waves"]]
        reps = [r for r in every_rep if r["meta"].get("model") == m]
        if not sims:
            continue
        emulators[m] = rebuild_waves(sims, fitted, seed=s["seed"], restarts=s["restarts"])[0]
        nm = noise_model(
            reps,
            fitted,
            targets,
            sizes,
            settings,
            pool=every_rep,
            per_fruit=priors.segments_per_fruit(scenario, m),
        )
        # The hidden targets: the calibration's sizes, one Table I split.
        noise[m] = dataclasses.replace(
            nm, obs_trials=list(nm.sim_trials), obs_splits=1, obs_design=list(nm.sim_design)
        )
    rows = list(csv.DictReader((out / "posterior.csv").open()))
    weights = np.array([float(r["weight"]) for r in rows])
    rng = np.random.default_rng(np.random.SeedSequence([seed, 4242]))
    picks = rng.choice(len(rows), size=n, replace=True, p=weights / weights.sum())
    stages = tuple(st for st in targets.stages() if st != "closed_loop")
    hidden = []
    for k, i in enumerate(picks):
        m = rows[i]["model"]
        values = {p.name: float(rows[i][p.name]) for p in priors.parameters(m)}
        sc = priors.scenario(scenario, m, values)
        hidden.append(
            (m, values, SimulationTask(sc.to_dict(), stages, sizes, seed + 30_000 + k, 1))
        )
    runner = Runner(workers, None, progress=False)
    jobs = [
        (
            out / "recovery" / f"targets-{k:02d}.json",
            task,
            {"model": m, "values": v, "seed": task.seed},
        )
        for k, (m, v, task) in enumerate(hidden)
    ]
    done = runner.run(jobs, "recovery targets")
    results = []
    for k, ((m_true, values, _task), res) in enumerate(zip(hidden, done, strict=True)):
        z = np.array(_vector(res, fitted))
        if not np.all(np.isfinite(z)):
            say(f"recovery {k + 1}: hidden set {k + 1} gave an undefined statistic; skipped")
            continue
        from edgecut.calibrate.history import validator as _validator

        post = importance_posterior(
            priors,
            z,
            emulators,
            noise,
            {m: _validator(priors, scenario, m) for m in emulators},
            draws=s.get("draws", 200_000),
            keep=s["population"] * 10,
            seed=seed + k,
        )
        entry: dict[str, Any] = {
            "model": m_true,
            "model_probability": post.model_probability.get(m_true, 0.0),
            "parameters": {},
        }
        if m_true in post.samples:
            for j, p in enumerate(priors.parameters(m_true)):
                vals = np.array([p.from_unit(float(u)) for u in post.samples[m_true][:, j]])
                q05, q95 = weighted_quantiles(vals, post.weights[m_true], [0.05, 0.95])
                width = p.to_unit(float(q95)) - p.to_unit(float(q05))
                entry["parameters"][p.name] = {
                    "true": values[p.name],
                    "q05": float(q05),
                    "q95": float(q95),
                    "contained": bool(q05 <= values[p.name] <= q95),
                    "width_of_prior": float(width),
                }
        results.append(entry)
        say(f"recovery {k + 1}/{n}: model {m_true} at probability {entry['model_probability']:.2f}")
    summary = {"sets": results, "by_parameter": _by_parameter(results)}
    write_json(out / "recovery.json", summary)
    return summary


def _by_parameter(results: list[dict[str, Any]]) -> dict[str, Any]:
    names = sorted({n for r in results for n in r["parameters"]})
    table = {}
    for name in names:
        rows = [r["parameters"][name] for r in results if name in r["parameters"]]
        contained = sum(1 for r in rows if r["contained"])
        width = float(np.mean([r["width_of_prior"] for r in rows]))
        table[name] = {
            "sets": len(rows),
            "contained": contained,
            "mean_width_of_prior": width,
            "identified": bool(rows) and contained == len(rows) and width < 0.5,
        }
    return table
