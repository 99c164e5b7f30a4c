"""Scenario files of posterior draws: the posterior ensemble, and a small TOML writer.

Each world is a whole scenario file (no ``extends``), loadable by ``--config`` anywhere:
the base scenario with the draw's model overrides and parameter values, its name
``<base>-posterior-NN`` and a header naming the calibration's draw. :func:`load_worlds`
reads a list of them back (``scripts/ensemble_table.py``), every one checked first.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from edgecut.calibrate.files import InputFileError
from edgecut.calibrate.priors import Priors
from edgecut.config import Scenario, load_scenario
from edgecut.exceptions import ConfigError, InvalidValueError

__all__ = [
    "World",
    "conditioning",
    "load_worlds",
    "representative",
    "to_toml",
    "write_ensemble",
    "write_representative",
]


def _scalar(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise InvalidValueError(f"{where}: TOML has no {v}")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_scalar(x, where) for x in v) + "]"
    raise InvalidValueError(f"{where}: cannot write {type(v).__name__} as TOML")


def to_toml(data: dict[str, Any], header: str = "") -> str:
    """``data`` (nested dicts of numbers, strings, booleans and lists) as TOML text.

    ``None`` values are left out (absent keys take their defaults).
    """
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []

    def table(d: dict[str, Any], prefix: str) -> None:
        scalars = [(k, v) for k, v in d.items() if v is not None and not isinstance(v, dict)]
        tables = [(k, v) for k, v in d.items() if isinstance(v, dict)]
        if prefix and scalars:
            lines.append(f"\n[{prefix}]")
        for k, v in scalars:
            lines.append(f"{k} = {_scalar(v, prefix + '.' + k if prefix else k)}")
        for k, v in tables:
            table(v, f"{prefix}.{k}" if prefix else k)

    table(data, "")
    return "\n".join(lines).strip("\n") + "\n"


def conditioning(targets: Any, fitted: Sequence[str], priors: Priors, base: Scenario) -> str:
    """What a calibration's worlds are conditioned on, for their files' headers.

    The targets file (its name and source), the statistics fitted and those held out, the
    priors file and the scenario it started from (with its segments per fruit).
    """
    held = [n for n in targets.observed() if n not in fitted]
    per_fruit = base.fruit.segments_per_fruit
    cut = "one fruit a trial" if per_fruit == 1 else f"{per_fruit} segments of each fruit in turn"
    lines = [
        f"Conditioned on: targets {targets.name!r} ({targets.source or 'no source given'}),",
        f"  fitted: {', '.join(fitted)};",
        f"  held out, predicted only: {', '.join(held) if held else 'none'};",
        f"  priors {priors.name!r}; scenario {base.name!r}, {cut}.",
    ]
    return "\n".join(lines)


def write_ensemble(
    folder: Path,
    priors: Priors,
    base: Scenario,
    draws: Sequence[tuple[str, np.ndarray]],
    conditioned: str = "",
) -> list[Path]:
    """Write one scenario file per posterior draw into ``folder``; return their paths.

    ``conditioned`` (:func:`conditioning`) goes into each file's header.
    """
    from edgecut.store.atomic import atomic_write

    paths = []
    for k, (model, u) in enumerate(draws, start=1):
        values = priors.values(model, np.asarray(u))
        sc = priors.scenario(base, model, values)
        data = sc.to_dict()
        data["name"] = f"{base.name}-posterior-{k:02d}"
        data["description"] = (
            f"Posterior draw {k} of the calibration of {base.name!r} (model {model})."
        )
        header = "\n".join(
            [
                f"Posterior ensemble world {k}: model {model!r}, drawn by edgecut calibrate.",
                *([conditioned] if conditioned else []),
                *(f"{n} = {v:.6g}" for n, v in values.items()),
            ]
        )
        path = folder / f"world-{k:02d}.toml"
        atomic_write(path, to_toml(data, header).encode())
        paths.append(path)
    return paths


def representative(priors: Priors, post: Any) -> tuple[str, dict[str, float]]:
    """The representative world: the most probable model, each parameter's posterior median.

    The componentwise weighted median (in the parameter's own units) of that model's
    posterior: robust to the tails, and inside every marginal's bulk (a highest-density
    point of an ABC population is a single particle, noisier).
    """
    from edgecut.calibrate.posterior import weighted_quantiles

    model = max(post.model_probability, key=lambda m: post.model_probability[m])
    samples, w = post.samples[model], post.weights[model]
    values = {}
    for j, p in enumerate(priors.parameters(model)):
        vals = np.array([p.from_unit(float(u)) for u in samples[:, j]])
        values[p.name] = float(weighted_quantiles(vals, w, [0.5])[0])
    return model, values


def write_representative(
    path: Path, priors: Priors, base: Scenario, post: Any, conditioned: str = ""
) -> Path:
    """Write the representative world (:func:`representative`) as a scenario file.

    ``conditioned`` (:func:`conditioning`) goes into its header.
    """
    from edgecut.store.atomic import atomic_write

    model, values = representative(priors, post)
    data = priors.scenario(base, model, values).to_dict()
    data["description"] = (
        f"The posterior's representative world of the calibration of {base.name!r}: model "
        f"{model}, every calibrated parameter at its posterior median."
    )
    header = "\n".join(
        [
            f"Representative world: model {model!r}, posterior medians (edgecut calibrate).",
            *([conditioned] if conditioned else []),
            *(f"{n} = {v:.6g}" for n, v in values.items()),
        ]
    )
    atomic_write(path, to_toml(data, header).encode())
    return path


_DRAW = re.compile(r"(?P<base>.+)-posterior-\d+")
"""The name :func:`write_ensemble` gives a posterior draw: ``<base>-posterior-NN``."""


@dataclass(frozen=True)
class World:
    """One world of an ensemble list: its name (the file's stem), file and scenario."""

    name: str
    path: Path
    scenario: Scenario


def load_worlds(paths: Sequence[str | Path], *, own_controller: bool = True) -> list[World]:
    """The worlds of an ensemble list, every one read and checked before any is run.

    Args:
        paths: Scenario files, or folders of ``world-NN.toml`` (a calibration's
            ``ensemble/``, ``configs/calibrated/``), in order.
        own_controller: Check each world's ``[control] controller`` too (it is run when
            no controller is given instead).

    Returns:
        The worlds, in order (a folder's sorted by name).

    Raises:
        ConfigError: Naming the file: none given, a folder without worlds, a file missing
            or not a valid scenario (:func:`~edgecut.config.load_scenario`), an unknown
            controller, two worlds of one name (their output folders would be one), or
            posterior draws of different bases (an ensemble is one calibration's).
    """
    files: list[Path] = []
    for given in map(Path, paths):
        if given.is_dir():
            inside = sorted(given.glob("world-*.toml"))
            if not inside:
                raise ConfigError(
                    f"ensemble folder {str(given)!r} holds no world-NN.toml; expected the "
                    "ensemble/ folder of a calibration (or give the scenario files)"
                )
            files.extend(inside)
        else:
            files.append(given)
    if not files:
        raise ConfigError("the ensemble list names no world; expected scenario files or folders")
    worlds: list[World] = []
    for path in files:
        scenario = load_scenario(path)
        if own_controller:
            from edgecut.control import check_scenario_controller

            check_scenario_controller(scenario, repr(str(path)))
        worlds.append(World(path.stem, path, scenario))
    _check_names(worlds)
    return worlds


def _check_names(worlds: Sequence[World]) -> None:
    seen: dict[str, World] = {}
    base: tuple[str, World] | None = None
    for w in worlds:
        other = seen.setdefault(w.name, w)
        if other is not w:
            raise InputFileError(
                "world",
                str(w.path),
                f"its name {w.name!r} is world file {str(other.path)!r}'s too; expected "
                "one name per world (each world's output folder is named after its file)",
            )
        draw = _DRAW.fullmatch(w.scenario.name)
        if draw is None:
            continue
        if base is None:
            base = (draw["base"], w)
        elif draw["base"] != base[0]:
            raise InputFileError(
                "world",
                str(w.path),
                f"field 'name': a posterior draw of {draw['base']!r} ({w.scenario.name!r}); "
                f"expected one of {base[0]!r}, as world file {str(base[1].path)!r} is (the "
                "draws of an ensemble come from one calibration)",
            )
