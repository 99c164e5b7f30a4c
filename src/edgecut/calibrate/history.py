"""History matching in waves: the not-ruled-out space of each model, refocused wave by wave.

Each wave simulates ``per_wave`` parameter sets per model (a Latin hypercube first, then
points drawn from what every earlier wave left: the waves are nested, so a point is kept
only while every wave's emulator keeps it; Vernon, Goldstein & Bower 2010; Andrianakis et
al. 2015), refits the
model's emulator on all of its simulations, and measures the emulator out of sample twice:
its leave-one-out check on the training points, and, from the second wave, the prediction
of the new wave's simulations by the previous wave's emulator before it saw them.

Each emulator's latent variance is corrected out of sample (:func:`advance`,
:mod:`edgecut.calibrate.inflation`): when fitted, by the factor its cross-validation asks
(the hyperparameters refitted on each fold); once the next wave is simulated, by the
factor those simulations ask, for every later use (the nested waves' truncation, the
posterior). A correction that widens an earlier emulator gives back space its
overconfidence had ruled out. :func:`rebuild_waves` does
the same from stored simulations, without simulating.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from edgecut.calibrate.emulate import CUTOFF, Emulator, not_ruled_out
from edgecut.calibrate.inflation import cv_inflation, holdout_inflation
from edgecut.calibrate.noise import NoiseModel
from edgecut.calibrate.priors import Priors
from edgecut.calibrate.runner import Runner
from edgecut.calibrate.simulate import SimulationTask, vector
from edgecut.config import Scenario
from edgecut.exceptions import ConfigError, EdgecutError

__all__ = [
    "HistoryMatch",
    "advance",
    "history_match",
    "rebuild_waves",
    "valid_points",
    "validator",
]


def validator(priors: Priors, scenario: Scenario, model: str) -> Callable[[np.ndarray], bool]:
    """Whether a unit-cube point of ``model`` makes a valid scenario (merged once)."""
    build = priors.scenario_factory(scenario, model)

    def valid(u: np.ndarray) -> bool:
        try:
            build(priors.values(model, u))
        except ConfigError:
            return False
        return True

    return valid


def valid_points(
    priors: Priors, scenario: Scenario, model: str, cand: Any, n: int
) -> list[np.ndarray]:
    """The first ``n`` points of ``cand`` that make a valid scenario of ``model``."""
    valid = validator(priors, scenario, model)
    points = [u for u in cand if valid(u)][:n]
    if not points:
        raise EdgecutError(
            f"model {model!r}: no candidate parameter set makes a valid scenario "
            "(check the priors' ranges against the scenario's own rules)"
        )
    return points


@dataclass
class HistoryMatch:
    """What the waves left.

    Attributes:
        sims: Per model, every stored simulation (its JSON: ``meta`` and ``result``).
        emulators: Per model, each wave's emulator of the fitted statistics, in order (the
            last emulates; all of them truncate).
        waves: Per wave, per model: simulations, the fraction not ruled out, the checks.
        alive: The models some wave left any space to.
    """

    sims: dict[str, list[dict]]
    emulators: dict[str, list[Emulator]]
    waves: list[dict[str, Any]] = field(default_factory=list)
    alive: list[str] = field(default_factory=list)


def advance(
    emulators: list[Emulator],
    x: np.ndarray,
    y: np.ndarray,
    new: np.ndarray,
    names: list[str],
    *,
    seed: int,
    restarts: int,
    inflate: bool = True,
    folds: int = 4,
) -> dict[str, Any]:
    """One wave's emulator fitted on all ``(x, y)``, appended to ``emulators``; its checks.

    ``new`` (n,) marks the rows of ``x`` this wave simulated. With earlier emulators, the
    last of them predicts those rows before they train anything: ``held_out_check`` (the
    emulator as the waves used it, its variance inflated as it was) and
    ``held_out_check_fitted`` (at its fitted variance). With ``inflate``, that emulator is
    then replaced by itself inflated by the factor these rows ask
    (:func:`~edgecut.calibrate.inflation.holdout_inflation`: ``inflation``), and the new
    emulator, which no simulation has checked yet, by itself inflated by its ``folds``-fold
    cross-validation's factor (:func:`~edgecut.calibrate.inflation.cv_inflation`:
    ``cv_inflation``). Without ``inflate``, every emulator keeps its fitted variance (the
    method before).

    Returns:
        The checks, by name, and ``loo_check``: the new emulator's leave-one-out summary.

    Raises:
        EdgecutError: If ``new`` does not mark at least one of the rows of ``x``.
    """
    new = np.asarray(new, dtype=bool)
    if new.shape != (len(x),) or not new.any():
        raise EdgecutError(
            f"new must mark this wave's rows of x ({len(x)} of them, at least one); got "
            f"shape {new.shape} with {int(new.sum())} marked"
        )
    checks: dict[str, Any] = {}
    if emulators:
        prev = emulators[-1]
        checks["held_out_check"] = prev.holdout_check(x[new], y[new])
        fitted = prev.inflated(np.ones(len(names)))
        checks["held_out_check_fitted"] = fitted.holdout_check(x[new], y[new])
        if inflate:
            factor = holdout_inflation(prev, x[new], y[new])
            emulators[-1] = prev.inflated(factor)
            checks["inflation"] = dict(zip(names, factor.tolist(), strict=True))
    em = Emulator(x, y, names, seed=seed, restarts=restarts)
    checks["loo_check"] = em.loo_check()
    if inflate:
        cv = cv_inflation(x, y, names, folds=folds, seed=seed, restarts=restarts)
        em = em.inflated(cv)
        checks["cv_inflation"] = dict(zip(names, cv.tolist(), strict=True))
    emulators.append(em)
    return checks


def rebuild_waves(
    sims: list[dict],
    names: list[str],
    *,
    seed: int,
    restarts: int,
    inflate: bool = True,
    folds: int = 4,
) -> tuple[list[Emulator], list[dict[str, Any]]]:
    """Each wave's emulator and checks from stored simulations, as :func:`history_match`.

    ``sims`` are one model's stored simulations (``meta["wave"]``, ``meta["u"]``,
    ``result``); wave ``w``'s emulator is fitted on the waves up to ``w`` with the seed
    ``seed + w``, as the calibration fitted it, and checked and corrected by wave ``w +
    1`` (:func:`advance`, with ``inflate`` and ``folds``). Nothing is simulated.

    Returns:
        The emulators, oldest first, and per wave :func:`advance`'s checks.

    Raises:
        EdgecutError: If a simulation has no wave, or ``sims`` is empty.
    """
    if not sims:
        raise EdgecutError("rebuild_waves needs stored simulations; got none")
    try:
        waves = sorted({int(r["meta"]["wave"]) for r in sims})
    except (KeyError, TypeError, ValueError):
        raise EdgecutError("every stored simulation needs meta.wave (an integer)") from None
    emulators: list[Emulator] = []
    rows: list[dict[str, Any]] = []
    for w in waves:
        upto = [r for r in sims if int(r["meta"]["wave"]) <= w]
        x = np.array([r["meta"]["u"] for r in upto], dtype=np.float64)
        y = np.array([vector(r, names) for r in upto], dtype=np.float64)
        new = np.array([int(r["meta"]["wave"]) == w for r in upto])
        rows.append(
            advance(
                emulators,
                x,
                y,
                new,
                names,
                seed=seed + w,
                restarts=restarts,
                inflate=inflate,
                folds=folds,
            )
        )
    return emulators, rows


def _stored_points(folder: Path, wave: int, points: list[np.ndarray]) -> list[np.ndarray]:
    """``points`` with each one a stored file of this wave holds replaced by the stored one.

    A wave's stored simulations are its design: a resume whose emulators changed since
    (and so would draw other points) keeps what was simulated, and draws only the rest.
    """
    out = list(points)
    for i in range(len(out)):
        path = folder / f"w{wave}-{i:04d}.json"
        if path.exists():
            u = json.loads(path.read_text()).get("meta", {}).get("u")
            if u is not None and len(u) == len(out[i]):
                out[i] = np.asarray(u, dtype=np.float64)
    return out


def history_match(
    priors: Priors,
    scenario: Scenario,
    observed: np.ndarray,
    fitted: list[str],
    noise: dict[str, NoiseModel],
    task: Callable[[str, np.ndarray, int], SimulationTask],
    runner: Runner,
    settings: Any,
    rng: np.random.Generator,
    out: Path,
    say: Callable[[str], None],
) -> HistoryMatch:
    """Run the waves of history matching for every model of ``priors``."""
    models = priors.model_names
    dims = {m: len(priors.parameters(m)) for m in models}
    hm = HistoryMatch({m: [] for m in models}, {m: [] for m in models}, alive=list(models))
    for w in range(1, settings.waves + 1):
        row: dict[str, Any] = {"wave": w}
        for m in list(hm.alive):
            if w == 1:
                from scipy.stats import qmc

                lhs = qmc.LatinHypercube(d=dims[m], seed=rng).random(4 * settings.per_wave)
                points = valid_points(priors, scenario, m, lhs, settings.per_wave)
            else:
                cand = rng.random((settings.candidates, dims[m]))
                pool = cand[not_ruled_out(hm.emulators[m], observed, noise[m], cand)]
                if len(pool) == 0:
                    hm.alive.remove(m)
                    row[m] = {"ruled_out": True}
                    say(f"wave {w}: model {m!r} ruled out (no candidate under {CUTOFF})")
                    continue
                pick = rng.permutation(len(pool))[: 4 * settings.per_wave]
                points = valid_points(priors, scenario, m, pool[pick], settings.per_wave)
                points = _stored_points(out / "sims" / m, w, points)
            jobs = [
                (
                    out / "sims" / m / f"w{w}-{i:04d}.json",
                    task(m, u, settings.seed),
                    {"model": m, "wave": w, "u": u, "seed": settings.seed},
                )
                for i, u in enumerate(points)
            ]
            new = runner.run(jobs, f"wave {w} {m}")
            hm.sims[m].extend(new)
            x = np.array([s["meta"]["u"] for s in hm.sims[m]])
            y = np.array([vector(s, fitted) for s in hm.sims[m]])
            fresh = np.arange(len(x)) >= len(x) - len(new)
            checks = advance(
                hm.emulators[m],
                x,
                y,
                fresh,
                fitted,
                seed=settings.seed + w,
                restarts=settings.restarts,
            )
            cand = rng.random((settings.candidates, dims[m]))
            frac = float(np.mean(not_ruled_out(hm.emulators[m], observed, noise[m], cand)))
            row[m] = {
                "simulations": len(jobs),
                "total": len(hm.sims[m]),
                "not_ruled_out": frac,
                **checks,
            }
            say(
                f"wave {w}, {m}: {len(hm.sims[m])} simulations, {frac:.1%} of the prior not "
                "ruled out by any wave"
            )
        hm.waves.append(row)
        if not hm.alive:
            break
    return hm
