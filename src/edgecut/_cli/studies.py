"""``edgecut ablation`` and ``edgecut ensemble``: the controllers beyond the paper's protocol.

``ablation`` runs every named controller on the same paired fruits of one scenario
(:func:`edgecut.protocol.run_ablation`); ``ensemble`` runs the paper's and an improved
controller on every world of an ensemble (:func:`edgecut.protocol.run_ensemble`). Their
arguments are checked before any work; the library is imported when they run.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import typer

from edgecut._cli.commands import check_controller, held_stores
from edgecut._cli.errors import CliError, about, quoted, resumable
from edgecut._cli.options import (
    CONFIG,
    CONTROLLER_NAMES,
    SEED,
    SEGMENTS,
    load_scenario_file,
    with_segments,
)
from edgecut._cli.paths import input_file, output_dir, output_file

__all__ = [
    "ablation_command",
    "check_controllers",
    "check_study_out",
    "ensemble_command",
    "ensemble_worlds",
]

_FIGURES = (".png", ".svg", ".pdf")
_WORKERS = typer.Option(2, "--workers", "-j", min=1, help="Local worker processes.")
_RESUME = typer.Option(False, "--resume", help="Reuse the trials already in --out.")


def check_controllers(text: str | None) -> list[str] | None:
    """``--controllers``' comma-separated names (``None``: every named controller), checked.

    Raises:
        CliError: If it names no controller, an unknown one, or one twice.
    """
    if text is None:
        return None
    from edgecut.control import CONTROLLERS

    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise CliError(
            f"--controllers {text!r} names no controller; expected a comma-separated list "
            f"of {', '.join(sorted(CONTROLLERS))}"
        )
    for name in names:
        if name not in CONTROLLERS:
            raise CliError(
                f"--controllers: {name!r} is not a named controller; expected names of "
                f"{', '.join(sorted(CONTROLLERS))}"
            )
        if names.count(name) > 1:
            raise CliError(f"--controllers names {name!r} {names.count(name)} times")
    return names


def check_study_out(out: Path, resume: bool, runs: Sequence[tuple[str, Path]]) -> None:
    """Refuse ``--out`` unless it is a folder (or can be one) holding no trials of ``runs``.

    Args:
        out: ``--out``.
        resume: ``--resume``: trials already there are reused.
        runs: ``(what, folder)``: the folders of trial stores under ``out`` and what
            their trials are (``("an ablation", out / "store")``, say).
    """
    output_dir(out, "--out")
    if resume:
        return
    for what, stores in runs:
        held = held_stores(stores)
        if held:
            where = stores.relative_to(out)
            raise CliError(
                f"--out {quoted(out)} already holds the trials of {what} (in {where}/"
                + f", {where}/".join(held)
                + "); pass --resume to reuse them, or choose a new --out"
            )


def ablation_command(
    config: Path | None = CONFIG,
    seed: int | None = SEED,
    out: Path = typer.Option(Path("out/ablation"), "--out", "-o", help="Output folder."),
    trials: int = typer.Option(
        300, "--trials", "-n", min=1, help="Paired fresh fruits every controller runs on."
    ),
    controllers: str | None = typer.Option(
        None,
        "--controllers",
        help=f"Comma-separated controllers, in the table's order (default: all): "
        f"{CONTROLLER_NAMES}.",
    ),
    residual: bool = typer.Option(
        False, "--residual", help="Add 'servo+residual': the servo on residual features."
    ),
    workers: int = _WORKERS,
    quick: bool = typer.Option(
        False, "--quick", help="Train the classifier on reproduce --quick's small protocol."
    ),
    resume: bool = _RESUME,
    segments: int | None = SEGMENTS,
    bound: bool = typer.Option(
        False, "--bound", help="Also the success bound on the paired fruits, and each share."
    ),
    versus: str | None = typer.Option(
        None, "--versus", help="A controller of --controllers every row is also tested against."
    ),
) -> None:
    """Every named controller on the same paired fruits: the ablation table.

    Trains the classifier by the paper's protocol (into OUT/protocol), then runs open loop
    and each controller on the same --trials fresh fruits (the fruits of 'edgecut reproduce
    --paired N'), and prints one row per controller: successes with a Wilson 95 %
    interval, failures by mode, McNemar's exact test against open loop and against the
    paper's controller. Writes OUT/ablation.json and OUT/ablation.md. With
    --segments-per-fruit K each fruit is cut K segments in turn (--trials N fruits, N K
    trials) and every comparison adds the clustered test over fruits.

    With --bound, the success bound on the same fruits and each row's share of it; with
    --versus NAME, every row's test against that row as well.

    Example:
        edgecut ablation --controllers paper,robust --trials 100 --out out/abl
        edgecut ablation --controllers paper,robust,memory --segments-per-fruit 4
            --trials 100 --bound --versus robust --out out/abl4
    """
    names = check_controllers(controllers)
    if versus is not None:
        from edgecut.control import CONTROLLERS

        allowed = names if names is not None else list(CONTROLLERS)
        if versus not in allowed:
            raise CliError(
                f"--versus {versus!r} is not a row of the table; expected one of "
                f"{', '.join(allowed)}"
            )
    stores = (out / "protocol" / "store", out / "store")
    check_study_out(out, resume, [("an ablation", path) for path in stores])
    scenario = with_segments(load_scenario_file(config), segments)
    from rich.console import Console

    from edgecut.protocol import PAPER_SIZES, QUICK_SIZES, run_ablation

    console = Console(stderr=True)
    with resumable(out):
        result = run_ablation(
            scenario,
            out=out,
            trials=trials,
            controllers=names,
            residual=residual,
            seed=seed,
            workers=workers,
            sizes=QUICK_SIZES if quick else PAPER_SIZES,
            resume=resume,
            log=lambda msg: console.print(f"[bold]edgecut[/bold] {msg}", highlight=False),
            bound=bound,
            versus=versus,
        )
    typer.echo(result.markdown)
    typer.echo(f"wrote {out / 'ablation.json'} and {out / 'ablation.md'}")


def _output_in(path: Path, name: str, suffixes: tuple[str, ...], out: Path) -> None:
    """:func:`output_file`; a file of the ``out`` folder not made yet needs only its suffix."""
    made_later = path.parent.resolve() == out.resolve() and not out.exists()
    if not (made_later and path.suffix.lower() in suffixes):
        output_file(path, name, suffixes)


def ensemble_worlds(
    configs: list[Path], controller: str | None, out: Path, resume: bool
) -> list[tuple[str, Any]]:
    """``ensemble``'s worlds, ``(file stem, scenario)``, every one checked before any work.

    The list is read by :func:`edgecut.calibrate.ensemble.load_worlds` (a folder stands for
    its ``world-NN.toml``; each file must be a valid scenario with a known controller; two
    worlds may not share a name, nor posterior draws come from two calibrations).

    Raises:
        ConfigError: Naming the file, from :func:`~edgecut.calibrate.ensemble.load_worlds`.
        CliError: Naming the file if it names no improved controller (and there is no
            ``--controller``), or ``--out`` if a world's folder holds trials without
            ``--resume``.
    """
    from edgecut.calibrate.ensemble import load_worlds

    worlds = load_worlds(configs, own_controller=controller is None)
    for w in worlds:
        if controller is None and w.scenario.control.controller == "none":
            raise CliError(
                f"CONFIGS {quoted(w.path)} names no improved controller ([control] controller "
                "= 'none'); pass --controller NAME (the table compares one with the paper's)"
            )
    check_study_out(out, resume, [(f"world {w.name!r}", out / w.name / "store") for w in worlds])
    return [(w.name, w.scenario) for w in worlds]


def _from_json(files: list[Path], figure: Path | None) -> None:
    from edgecut.report.ensemble import ensemble_markdown, load_ensemble, plot_ensemble

    rows = []
    for path in files:
        input_file(path, "CONFIGS")
        with about(path, "CONFIGS"):
            rows += load_ensemble(path)
    typer.echo(ensemble_markdown(rows))
    if figure is not None:
        with about(figure, "--figure"):
            plot_ensemble(rows).savefig(figure, dpi=120)


def ensemble_command(
    configs: list[Path] = typer.Argument(
        None,
        help="Scenario TOML files, one world each (named by the file's stem), or folders "
        "of world-NN.toml (a calibration's ensemble/); with --from-json, ensemble JSON files.",
        show_default=False,
    ),
    paired: int = typer.Option(
        100, "--paired", min=1, help="Paired fresh fruits per world (reproduce --paired N)."
    ),
    controller: str | None = typer.Option(
        None,
        "--controller",
        help="The improved controller beside the paper's (default: each scenario's \\[control] "
        f"controller). Names: {CONTROLLER_NAMES}.",
    ),
    out: Path = typer.Option(
        Path("out/ensemble"), "--out", "-o", help="Output folder: a reproduce run per world."
    ),
    json_out: Path | None = typer.Option(
        None,
        "--json",
        help="Write the rows to this JSON file (OUT/ensemble.json of a run's "
        "folder puts them in its report).",
    ),  # fmt: skip
    figure: Path | None = typer.Option(
        None, "--figure", help="Also draw the table: a .png, .svg or .pdf file."
    ),
    from_json: bool = typer.Option(
        False, "--from-json", help="Print the table of earlier --json files; run nothing."
    ),
    workers: int = _WORKERS,
    quick: bool = typer.Option(
        False, "--quick", help="Each world's protocol at reproduce --quick's small sizes."
    ),
    resume: bool = _RESUME,
) -> None:
    """The paper's and an improved controller on every world of an ensemble.

    For each scenario file, runs the paper's protocol and then open loop, the paper's
    controller and the improved controller on the same --paired fruits ('edgecut reproduce
    --paired N' into OUT/<file stem>), prints each world's row as JSON once it is done,
    then the Markdown table: successes with Wilson intervals, McNemar's exact tests, torn
    segments, the success bound and Table I's test misclassification.

    Example:
        edgecut ensemble configs/harder_*.toml --paired 100 --json table.json
    """
    configs = list(configs or [])
    if not configs:
        what = "ensemble JSON file" if from_json else "scenario TOML file"
        raise CliError(f"CONFIGS: expected at least one {what}; got none")
    if from_json:
        if json_out is not None:
            raise CliError(
                "--json writes the rows of a run, and --from-json runs nothing; drop --json"
            )
        if figure is not None:
            output_file(figure, "--figure", _FIGURES)
        return _from_json(configs, figure)
    output_dir(out, "--out")
    for path, flag, suffixes in ((json_out, "--json", (".json",)), (figure, "--figure", _FIGURES)):
        if path is not None:
            _output_in(path, flag, suffixes, out)
    if controller == "none":
        raise CliError(
            "--controller 'none' runs no improved controller, and the ensemble's table "
            "compares one with the paper's; expected a named controller (edgecut ensemble "
            "--help lists them)"
        )
    check_controller(controller)
    worlds = ensemble_worlds(configs, controller, out, resume)
    from edgecut.protocol import PAPER_SIZES, QUICK_SIZES, run_ensemble
    from edgecut.report.ensemble import ensemble_markdown, plot_ensemble, write_ensemble

    with resumable(out):
        rows = run_ensemble(
            worlds,
            out=out,
            paired=paired,
            improved=controller,
            workers=workers,
            sizes=QUICK_SIZES if quick else PAPER_SIZES,
            resume=resume,
            on_row=lambda row: typer.echo(json.dumps(row)),
        )
    typer.echo()
    typer.echo(ensemble_markdown(rows))
    if json_out is not None:  # the rows first: a figure that fails loses nothing
        with about(json_out, "--json"):
            write_ensemble(rows, json_out)
    if figure is not None:
        with about(figure, "--figure"):
            plot_ensemble(rows).savefig(figure, dpi=120)
