"""The options several commands share, and the scenario a ``--config`` names.

Light to import (typer only): the library is imported when a command runs, so that
``edgecut --help`` stays fast.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from edgecut._cli.errors import about
from edgecut._cli.paths import input_file, input_store, read_trials

__all__ = [
    "CONFIG",
    "CONTROLLER_NAMES",
    "SEED",
    "SEGMENTS",
    "WORKERS",
    "config_scenario",
    "load_scenario_file",
    "store_dataset",
    "trial_spec",
    "with_segments",
]

CONFIG = typer.Option(None, "--config", "-c", help="Scenario TOML (default: configs/paper.toml).")
CONTROLLER_NAMES = (
    "paper, paper-continuous, paper-filtered, servo, servo-half, servo-raw, servo-recover, "
    "servo-side-normal, paper-contact, paper-contact-recover, paper-radial, paper-contact-radial, "
    "paper-contact-radial-recover, robust, memory, probe, roboninja, paper-continuous-contact, "
    "servo-contact, "
    "robust-no-contact, robust-paper-axes, robust-no-integral, robust-no-entry, robust-uncapped, "
    "ars"
)
"""The names of edgecut.control.CONTROLLERS for --help, without importing the registry at
startup (tests/test_protocol.py checks the two agree)."""

SEED = typer.Option(None, "--seed", min=0, help="Campaign seed (default: the scenario's).")
SEGMENTS = typer.Option(
    None,
    "--segments-per-fruit",
    help="Cut K segments of each fruit in turn (a fruit session; default: the scenario's "
    "\\[fruit] segments_per_fruit, 1): --trials and --paired count fruits of K trials; the "
    "paper's stages keep their trial counts.",
)
WORKERS = typer.Option(1, "--workers", "-j", min=1, help="Local worker processes.")


def load_scenario_file(path: Path | None, name: str = "--config", seed: int | None = None) -> Any:
    """The scenario of ``path`` (given as ``name``; ``None``: configs/paper.toml), checked.

    Its ``[control] controller`` must name a controller; ``seed`` (if given) replaces the
    scenario's seed.

    Raises:
        CliError: Naming ``name`` and the file if it is missing, unreadable or invalid.
    """
    from edgecut.config import default_config_path, load_scenario
    from edgecut.control import check_scenario_controller

    path = default_config_path() if path is None else input_file(path, name)
    with about(path, name):
        scenario = load_scenario(path)
    check_scenario_controller(scenario, repr(str(path)))
    if seed is not None:
        scenario = scenario.model_copy(update={"seed": seed})
    return scenario


def with_segments(scenario: Any, k: int | None) -> Any:
    """``scenario`` with ``--segments-per-fruit K`` (``None``: the scenario's own), checked.

    Raises:
        CliError: If ``K`` is below 1 or above the fruit's ``[fruit] segments``.
    """
    if k is None:
        return scenario
    from edgecut._cli.errors import CliError
    from edgecut.config import with_segments_per_fruit
    from edgecut.exceptions import ConfigError

    segments = scenario.fruit.segments
    if not 1 <= k <= segments:
        raise CliError(
            f"--segments-per-fruit must be in 1..{segments} (the scenario's fruit has "
            f"{segments} segments); got {k}"
        )
    try:
        return with_segments_per_fruit(scenario, k)
    except ConfigError as exc:  # pragma: no cover - the range is checked above
        raise CliError(f"--segments-per-fruit {k}: {exc}") from None


def config_scenario(config: Path | None, seed: int | None = None) -> Any:
    """``--config``'s scenario (:func:`load_scenario_file`), its seed ``--seed`` if given."""
    return load_scenario_file(config, "--config", seed)


def trial_spec(config: Path | None, dmp: Path | None, seed: int | None, **kw: Any) -> Any:
    """The ``TrialSpec`` of ``--config``, ``--dmp`` (``None``: fit the demonstration), ``--seed``.

    ``continue_after_failure=True`` runs every path to its end (``on_failure="continue"``);
    ``segments_per_fruit=K`` is ``--segments-per-fruit`` (:func:`with_segments`); the other
    keywords go to ``TrialSpec``.
    """
    from edgecut.campaign import TrialSpec
    from edgecut.dmp import CartesianDMP

    scenario = with_segments(config_scenario(config, seed), kw.pop("segments_per_fruit", None))
    if kw.pop("continue_after_failure", False):
        scenario = scenario.model_copy(update={"on_failure": "continue"})
    if dmp is None:
        return TrialSpec.from_scenario(scenario, **kw)
    with about(dmp, "--dmp"):
        return TrialSpec(scenario, CartesianDMP.load(dmp).to_dict(), **kw)


def store_dataset(store: Path) -> Any:
    """The ``SnapshotDataset`` of the trial store ``STORE``, opened read-only."""
    from edgecut.medium import SnapshotDataset

    ts = input_store(store, "STORE")  # read-only: never creates or changes a file
    with about(store, "STORE"):
        return SnapshotDataset.from_records(read_trials(ts, "STORE"))
