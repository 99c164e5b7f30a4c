"""``edgecut calibrate``: history matching, then the posterior, then the predictive.

:func:`calibrate` runs, into one folder, resumable and crash-safe (every simulation is a
file written atomically as soon as it finishes; a rerun with ``resume`` skips those):

1. the noise study: ``replicates`` protocols with fresh fruits at each model's prior
   centre, for the variance of Table I over datasets (its split variance comes with it)
   and the correlations between the statistics (:mod:`edgecut.calibrate.noise`);
2. history matching in nested ``waves`` (:mod:`edgecut.calibrate.history`): ``per_wave``
   simulations per model, GP emulators refitted on all of a model's simulations after each
   wave, a point kept only while every wave's implausibility is under 3;
3. the posterior on the emulated synthetic likelihood, with the models compared:
   importance sampling from the truncated prior (default) or ABC-SMC (pyABC);
4. the closed loop's statistics (simulated in every wave, fitted or held out) emulated
   over the whole prior: the prior's and the posterior's probability of the published
   count (:mod:`edgecut.calibrate.tail`);
5. the posterior predictive, simulated: ``predictive`` draws from the posterior (the first
   ``ensemble`` of them written as scenario files), each a whole protocol on fresh fruits
   including the held-out stages, Table I's rates taken over as many splits as observed;
6. ``summary.json`` (:mod:`edgecut.calibrate.summary`), a figure per statistic and
   ``report.html``.

Every parameter set meets the same fruits (the protocol seed ``seed``: common random
numbers); the noise study and the predictive use other seeds. The same seed gives the same
files whatever the number of workers.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from edgecut.calibrate.clustering import count_designs, design_check
from edgecut.calibrate.emulate import CUTOFF
from edgecut.calibrate.history import history_match, valid_points, validator
from edgecut.calibrate.noise import NoiseModel, noise_model
from edgecut.calibrate.priors import Priors
from edgecut.calibrate.runner import Runner, clean, write_json
from edgecut.calibrate.simulate import SimulationTask
from edgecut.calibrate.summary import summarise, write_posterior
from edgecut.calibrate.targets import STATISTICS, Targets
from edgecut.config import Scenario
from edgecut.exceptions import EdgecutError, InvalidValueError

__all__ = ["FULL", "QUICK", "CalibrationResult", "CalibrationSettings", "calibrate"]


@dataclass(frozen=True)
class CalibrationSettings:
    """How much a calibration simulates (docs/calibration.md)."""

    waves: int = 3
    per_wave: int = 64
    splits: int = 5
    replicates: int = 8
    candidates: int = 20_000
    population: int = 400
    max_populations: int = 12
    predictive: int = 100
    ensemble: int = 8
    restarts: int = 1
    sampler: str = "importance"
    draws: int = 200_000
    tail_draws: int = 20_000
    seed: int = 0
    quick_sizes: bool = False

    def __post_init__(self) -> None:
        for name in (
            "waves",
            "per_wave",
            "splits",
            "replicates",
            "candidates",
            "population",
            "tail_draws",
        ):
            if getattr(self, name) < 1:
                raise InvalidValueError(f"{name} must be >= 1; got {getattr(self, name)}")
        if self.sampler not in ("importance", "abc-smc"):
            raise InvalidValueError(
                f"sampler must be 'importance' or 'abc-smc'; got {self.sampler!r}"
            )
        if self.replicates < 2:
            raise InvalidValueError(f"replicates must be >= 2; got {self.replicates}")
        if self.predictive < self.ensemble:
            raise InvalidValueError(
                f"predictive ({self.predictive}) must be >= ensemble ({self.ensemble})"
            )


FULL = CalibrationSettings()
QUICK = CalibrationSettings(
    waves=2,
    per_wave=4,
    splits=2,
    replicates=2,
    candidates=2000,
    population=50,
    max_populations=3,
    predictive=2,
    ensemble=2,
    restarts=0,
    draws=20_000,
    tail_draws=500,
    quick_sizes=True,
)
"""A first look in about a minute: the protocol's quick sizes, few simulations."""

_QUICK_PROTOCOL = {"nominal": 2, "dataset": 14, "n_test": 4, "n_folds": 2, "closed_loop": 3}


@dataclass
class CalibrationResult:
    """What :func:`calibrate` produced (also in ``summary.json``)."""

    out: Path
    summary: dict[str, Any]
    ensemble: list[Path] = field(default_factory=list)


def calibrate(
    scenario: Scenario,
    targets: Targets,
    priors: Priors,
    out: str | Path,
    settings: CalibrationSettings = FULL,
    *,
    workers: int = 1,
    scheduler: Any = None,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
) -> CalibrationResult:
    """Calibrate ``priors``' parameters of ``scenario`` to ``targets``; write into ``out``.

    Raises:
        InputFileError: If the targets or priors do not fit ``scenario``
            (:func:`edgecut.calibrate.inputs.check_calibration`), before anything is written.
        EdgecutError: If ``out`` holds another calibration, or without ``resume`` any.
    """
    from edgecut.calibrate.inputs import check_calibration

    say = log or (lambda _msg: None)
    out = Path(out)
    # The same checks as the command's, before anything is written (a library caller's
    # priors naming no scenario value get the error that names the key).
    check_calibration(scenario, targets, priors, targets_file=targets.name, priors_file=priors.name)
    sizes = dict(_QUICK_PROTOCOL) if settings.quick_sizes else targets.sizes.model_dump()
    fitted = targets.fitted()
    observed_all = targets.observed()
    z = np.array([observed_all[n] for n in fitted])
    plan = {
        "targets": targets.to_dict(),
        "priors": priors.to_dict(),
        "scenario": scenario.to_dict(),
        "settings": dataclasses.asdict(settings),
        "sizes": sizes,
        "fitted": fitted,
    }
    _open_folder(out, plan, resume)
    runner = Runner(workers, scheduler, progress)
    # Every simulation runs every stage the targets name, held-out ones included: they are
    # not fitted, but their emulator covers the whole prior (the probability of Table II).
    stages = targets.stages()

    def task(model: str, u: np.ndarray, seed: int) -> SimulationTask:
        values = priors.values(model, u)
        sc = priors.scenario(scenario, model, values)
        return SimulationTask(sc.to_dict(), stages, sizes, seed, settings.splits)

    rng = np.random.default_rng(np.random.SeedSequence([settings.seed, 7]))
    models = priors.model_names

    # 1. The noise study: each model's replicates give its variances; all models'
    # replicates together (each centred on its own mean) give the correlations.
    replicates: dict[str, list[dict]] = {}
    for m in models:
        d = len(priors.parameters(m))
        first = [np.full(d, 0.5), *rng.random((256, d))]
        centre = valid_points(priors, scenario, m, first, 1)[0]
        jobs = [
            (
                out / "noise" / f"{m}-{k:02d}.json",
                task(m, centre, settings.seed + 10_000 + k),
                {"model": m, "u": centre, "seed": settings.seed + 10_000 + k},
            )
            for k in range(settings.replicates)
        ]
        replicates[m] = runner.run(jobs, f"noise {m}")
        say(f"noise study ({m}): {settings.replicates} replicate protocols at the prior centre")
    pool = [r for m in models for r in replicates[m]]
    per_fruit = {m: priors.segments_per_fruit(scenario, m) for m in models}
    noise: dict[str, NoiseModel] = {
        m: noise_model(
            replicates[m], fitted, targets, sizes, settings, pool=pool, per_fruit=per_fruit[m]
        )
        for m in models
    }

    # Each count's intraclass correlation and design effects, fitted or held out: the
    # held-out counts' tails and the design check read them.
    counts_all = [n for n in observed_all if STATISTICS[n].kind == "count"]
    designs = {
        m: count_designs(replicates[m], counts_all, targets, sizes, per_fruit[m]) for m in models
    }

    # 2. History matching, in nested waves.
    hm = history_match(priors, scenario, z, fitted, noise, task, runner, settings, rng, out, say)
    write_json(out / "waves.json", hm.waves)
    if not hm.alive:
        raise EdgecutError(
            "history matching ruled out every model: no parameter set inside the priors "
            f"reproduces the targets within the cut-off {CUTOFF} (see {out / 'waves.json'})"
        )
    alive = hm.alive
    emulators = {m: hm.emulators[m][-1] for m in alive}
    valid = {m: validator(priors, scenario, m) for m in alive}

    # 3. The posterior, truncated to what every wave left.
    from edgecut.calibrate.posterior import abc_posterior, importance_posterior

    if settings.sampler == "importance":
        post = importance_posterior(
            priors,
            z,
            {m: hm.emulators[m] for m in alive},
            {m: noise[m] for m in alive},
            valid,
            draws=settings.draws,
            keep=settings.population * 10,
            seed=settings.seed,
        )
    else:
        post = abc_posterior(
            priors,
            z,
            {m: hm.emulators[m] for m in alive},
            {m: noise[m] for m in alive},
            valid,
            db=out / "abc.db",
            population=settings.population,
            max_populations=settings.max_populations,
            seed=settings.seed,
        )
    write_posterior(out, priors, post)
    say(
        "posterior: "
        + ", ".join(f"{m} {p:.2f}" for m, p in post.model_probability.items())
        + f" (model probabilities); ESS {', '.join(f'{m} {e:.0f}' for m, e in post.ess.items())}"
    )

    # 4. Table II over the prior and the posterior, through its statistics' emulators.
    tails: dict[str, Any] = {}
    held_checks: dict[str, Any] = {}
    # Table II's counts, fitted or held out: how probable the published ones are.
    counts = [n for n in observed_all if STATISTICS[n].stage == "closed_loop"]
    if counts:
        from edgecut.calibrate.tail import held_out_emulators, tail_probabilities

        held_em = held_out_emulators(
            {m: hm.sims[m] for m in alive}, counts, settings.seed, settings.restarts
        )
        held_checks = {m: em.loo_check() for m, em in held_em.items()}
        if held_em:
            stage = STATISTICS[counts[0]].stage
            tails = tail_probabilities(
                held_em,
                priors,
                valid,
                post,
                observed_all,
                n_obs=int(getattr(targets.sizes, stage)),
                n_sim=int(sizes[stage]),
                draws=settings.tail_draws,
                seed=settings.seed,
                designs={m: {n: designs[m][n][1:] for n in counts} for m in alive},
            )
            for name, t in tails.items():
                say(
                    f"{name}: P(at least {t['observed_count']} of {t['trials']}) = "
                    f"{t['prior']:.3g} over the prior, {t['posterior']:.3g} over the posterior"
                )

    # 5. The posterior predictive, simulated, held-out stages included: each draw on its own
    # fresh fruits, so its spread holds the fruits' sampling noise as well as the posterior's.
    draws = post.draw(settings.predictive, settings.seed + 1)
    jobs = [
        (
            out / "predictive" / f"p{k:03d}.json",
            task(m, u, settings.seed + 20_000 + k),
            {"model": m, "u": u, "seed": settings.seed + 20_000 + k},
        )
        for k, (m, u) in enumerate(draws)
    ]
    predictive = runner.run(jobs, "predictive", replace_stale=True)
    from edgecut.calibrate.ensemble import conditioning, write_ensemble, write_representative

    given = conditioning(targets, fitted, priors, scenario)
    ensemble = write_ensemble(out / "ensemble", priors, scenario, draws[: settings.ensemble], given)
    write_representative(out / "representative.toml", priors, scenario, post, given)
    summary = summarise(
        targets, fitted, hm, post, predictive, noise, tails, held_checks, runner.count, settings
    )
    summary["design_check"] = {  # the design effects' own check on the noise study
        m: design_check(replicates[m], counts_all, sizes, designs[m]) for m in models
    }
    write_json(out / "summary.json", summary)
    from edgecut.calibrate.report import write_report

    write_report(out, summary, priors, post, targets, emulators, noise, fitted)
    say(f"wrote {out / 'report.html'}, {len(ensemble)} ensemble worlds in {out / 'ensemble'}")
    return CalibrationResult(out, summary, ensemble)


def _open_folder(out: Path, plan: dict[str, Any], resume: bool) -> None:
    path = out / "calibration.json"
    if path.exists():
        stored = json.loads(path.read_text())
        if not resume:
            raise EdgecutError(
                f"--out {str(out)!r} holds a calibration; pass --resume to finish it, or "
                "choose a new --out"
            )
        new = clean(plan)
        stored = _current_schema(stored)
        if _without_waves(stored) != _without_waves(new):
            differ = sorted(
                k for k in plan if _without_waves(stored).get(k) != _without_waves(new)[k]
            )
            raise EdgecutError(
                f"--out {str(out)!r} holds a calibration with other {', '.join(differ)}; "
                "resume it with the same files and options (only --waves and --sampler may "
                "change), "
                "or choose a new --out"
            )
        if stored != new:  # more or fewer waves: the stored simulations are all reused
            write_json(path, plan)
        return
    if out.exists() and any(out.iterdir()) and not resume:
        raise EdgecutError(f"--out {str(out)!r} is not empty and holds no calibration")
    write_json(path, plan)


def _current_schema(stored: dict[str, Any]) -> dict[str, Any]:
    """A stored plan read through today's schemas.

    A key added since with its default (a scenario, priors, targets or settings field that
    changes nothing unless set) then does not make a resume refuse the stored simulations;
    a plan the schemas refuse is compared as stored (and so differs).
    """
    from edgecut.calibrate.targets import targets_from_dict
    from edgecut.config import scenario_from_dict

    out = dict(stored)
    readers: dict[str, Callable[[Any], Any]] = {
        "scenario": lambda d: scenario_from_dict(d).to_dict(),
        "priors": lambda d: Priors.model_validate(d).to_dict(),
        "targets": lambda d: targets_from_dict(d).to_dict(),
        "settings": lambda d: dataclasses.asdict(CalibrationSettings(**d)),
    }
    for key, read in readers.items():
        if key in out:
            try:
                out[key] = clean(read(out[key]))
            except (EdgecutError, TypeError, ValueError):
                pass
    return out


_RESUMABLE = ("waves", "sampler", "draws")
"""Settings a resume may change: how many waves, and how the posterior is sampled."""


def _without_waves(plan: dict[str, Any]) -> dict[str, Any]:
    """The plan without what a resume may change or what changes nothing.

    The settings of :data:`_RESUMABLE`; and the targets' ``fruits`` when no model cuts
    more than one segment a fruit (the observed fruits then enter no design effect).
    """
    out = dict(plan)
    out["settings"] = {k: v for k, v in plan.get("settings", {}).items() if k not in _RESUMABLE}
    if "fruits" in out.get("targets", {}) and not _in_sessions(plan):
        out["targets"] = {k: v for k, v in out["targets"].items() if k != "fruits"}
    return out


def _in_sessions(plan: dict[str, Any]) -> bool:
    """Whether a plan's scenario, or a model's overrides, cut more than one segment a fruit."""
    per_fruit = [plan.get("scenario", {}).get("fruit", {}).get("segments_per_fruit", 1)]
    for model in plan.get("priors", {}).get("models", {}).values():
        fruit = model.get("scenario", {}).get("fruit", {})
        per_fruit.append(fruit.get("segments_per_fruit", per_fruit[0]))
    return any(int(k) > 1 for k in per_fruit)
