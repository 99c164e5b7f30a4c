"""A calibration's representative world and posterior ensemble, shipped as labelled configs.

A calibration writes ``representative.toml`` and ``ensemble/world-NN.toml`` into its own
folder, named after the scenario it started from (``paper``, ``paper-posterior-NN``). This
script copies them to where users load them from, under a name of their own and with a
label saying what the world is (``--label``, one or more lines), in front of what the
calibration's headers already say (what they are conditioned on, the draw's parameters):

* ``--config``: the representative world, named ``NAME``;
* ``--ensemble``: the ensemble's worlds, named ``NAME-posterior-NN``, so that a table over
  two ensembles (``scripts/ensemble_table.py``) never sees two worlds of one name;
* ``--draw pNNN`` (optional): ``--config`` is that draw of the posterior predictive
  (``predictive/pNNN.json``: its model and parameters, built as the calibration built it)
  instead of the representative world, which then goes to ``--representative``. For a
  world chosen among the predictive's draws by what it did: the label must say so.

Every file is read back and checked as a scenario (:func:`edgecut.config.load_scenario`)
before anything is written; the worlds' physics are the calibration's, unchanged
(``tests/test_scripts.py`` compares them).

Usage:
    python scripts/ship_world.py calibrations/mechanisms-sessions --name paper-consistent
        --label "The paper-consistent world: ..." --config configs/paper-consistent.toml
        --ensemble configs/paper-consistent [--draw p095
        --representative configs/paper-consistent/representative.toml]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any


def _header(path: Path) -> list[str]:
    """The leading comment lines of a TOML file, without their ``#``."""
    lines = []
    for line in path.read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line[1:].removeprefix(" "))
    return lines


def _relabel(
    path: Path, name: str, label: list[str], source: str, what: str
) -> tuple[dict[str, Any], str]:
    """The scenario of ``path`` renamed, and its header with the label in front."""
    from edgecut.config import load_scenario

    data = load_scenario(path).to_dict()
    old = str(data.get("description") or "")
    data["name"] = name
    data["description"] = f"{' '.join(label)} ({what}; {old})"
    header = [*label, f"Shipped from {source} by scripts/ship_world.py.", *_header(path)]
    return data, "\n".join(header)


def _draw(cal: Path, args: Any, label: list[str]) -> tuple[dict[str, Any], str]:
    """The scenario of predictive draw ``args.draw`` and its header."""
    import json

    import numpy as np

    from edgecut.calibrate.priors import Priors
    from edgecut.config import scenario_from_dict
    from edgecut.exceptions import InvalidValueError

    path = cal / "predictive" / f"{args.draw}.json"
    if not path.is_file():
        raise InvalidValueError(f"--draw {args.draw!r}: {path} does not exist")
    plan = json.loads((cal / "calibration.json").read_text())
    priors = Priors.model_validate(plan["priors"])
    meta = json.loads(path.read_text())["meta"]
    values = priors.values(meta["model"], np.asarray(meta["u"], dtype=np.float64))
    data = priors.scenario(scenario_from_dict(plan["scenario"]), meta["model"], values).to_dict()
    data["name"] = args.name
    data["description"] = f"{' '.join(label)} (predictive draw {args.draw}, model {meta['model']})"
    conditioned = [
        line
        for line in _header(cal / "representative.toml")
        if line.startswith(("Conditioned", "  "))
    ]
    header = [
        *label,
        f"Shipped from {path} (model {meta['model']!r}, protocol seed {meta['seed']}) by "
        "scripts/ship_world.py.",
        *conditioned,
        *(f"{n} = {v:.6g}" for n, v in values.items()),
    ]
    return data, "\n".join(header)


def main(argv: list[str] | None = None) -> None:
    """Check every file, then write the representative world and the ensemble."""
    from edgecut.calibrate.ensemble import to_toml
    from edgecut.config import load_scenario
    from edgecut.exceptions import InvalidValueError
    from edgecut.store.atomic import atomic_write

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("calibration", type=Path, help="A finished calibration folder.")
    ap.add_argument("--name", required=True, help="The shipped world's scenario name.")
    ap.add_argument(
        "--label", required=True, action="append", help="What the world is (repeatable)."
    )
    ap.add_argument("--config", type=Path, required=True, help="The representative's file.")
    ap.add_argument("--ensemble", type=Path, required=True, help="The ensemble's folder.")
    ap.add_argument("--draw", default=None, help="A predictive draw (pNNN) as --config.")
    ap.add_argument(
        "--representative", type=Path, default=None, help="With --draw: the representative's."
    )
    args = ap.parse_args(argv)
    if (args.draw is None) != (args.representative is None):
        raise InvalidValueError("--draw and --representative go together")

    cal = args.calibration
    rep = cal / "representative.toml"
    worlds = sorted((cal / "ensemble").glob("world-*.toml"))
    if not rep.is_file() or not worlds:
        raise InvalidValueError(
            f"{cal}: expected a finished calibration folder with representative.toml and "
            f"ensemble/world-NN.toml; found {'no' if not rep.is_file() else 'a'} "
            f"representative.toml and {len(worlds)} worlds"
        )
    if not args.name or any(c.isspace() for c in args.name):
        raise InvalidValueError(f"--name: expected a name without spaces, got {args.name!r}")
    label = [line for text in args.label for line in text.splitlines() if line.strip()]
    data, header = _relabel(rep, args.name, label, str(rep), "the representative world")
    jobs = [(args.config, data, header)]
    if args.draw is not None:
        data["name"] = f"{args.name}-representative"
        jobs = [(args.representative, data, header), (args.config, *_draw(cal, args, label))]
    for k, path in enumerate(worlds, start=1):
        name = f"{args.name}-posterior-{k:02d}"
        data, header = _relabel(path, name, label, str(path), f"posterior draw {k}")
        jobs.append((args.ensemble / f"world-{k:02d}.toml", data, header))
    texts = [(out, to_toml(data, header)) for out, data, header in jobs]
    with tempfile.TemporaryDirectory() as tmp:  # every file loads before any is written
        for k, (_, text) in enumerate(texts):
            check = Path(tmp) / f"{k}.toml"
            check.write_text(text)
            load_scenario(check)
    args.ensemble.mkdir(parents=True, exist_ok=True)
    args.config.parent.mkdir(parents=True, exist_ok=True)
    for out, text in texts:
        atomic_write(out, text.encode())
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
