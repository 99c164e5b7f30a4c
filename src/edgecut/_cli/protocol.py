"""``edgecut reproduce`` and ``edgecut report``: the paper's whole protocol, and its report.

The library is imported when a command runs, so that ``edgecut --help`` stays fast.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from edgecut._cli import arm
from edgecut._cli import view as live
from edgecut._cli.commands import check_controller, check_reproduce, report_inputs, scheduler_client
from edgecut._cli.errors import about, on_interrupt, resumable
from edgecut._cli.options import (
    CONFIG,
    CONTROLLER_NAMES,
    SEED,
    SEGMENTS,
    config_scenario,
    with_segments,
)

__all__ = ["report_command", "reproduce_command"]


def reproduce_command(
    config: Path | None = CONFIG,
    seed: int | None = SEED,
    out: Path = typer.Option(Path("out"), "--out", "-o", help="Output folder."),
    workers: int = typer.Option(2, "--workers", "-j", min=1, help="Local worker processes."),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Dask scheduler address, e.g. tcp://host:8786."
    ),
    quick: bool = typer.Option(False, "--quick", help="A small version, for a first look."),
    paired: int = typer.Option(
        0, "--paired", min=0, help="Also run open and closed loop on N same fruits."
    ),
    resume: bool = typer.Option(False, "--resume", help="Reuse the trials already in --out."),
    render: bool = typer.Option(True, "--render/--no-render", help="Render a still and a GIF."),
    ablation: bool = typer.Option(
        False, "--ablation", help="With --paired N: every named controller on the N fruits."
    ),
    controller: str | None = typer.Option(
        None,
        "--controller",
        help="Controller run beside the paper's on the same fruits (Table II's third row); "
        "'none' to skip; default: the scenario's \\[control] controller "
        "(robust). "
        f"Names: {CONTROLLER_NAMES}.",
    ),
    robot: Path | None = arm.ROBOT,
    dmp: Path | None = arm.DMP,
    view: bool = live.VIEW,
    view_to: str | None = live.VIEW_TO,
    segments: int | None = SEGMENTS,
) -> None:
    """Run the paper's whole protocol in the simulator; write tables, figures and a report.

    Demonstrate and fit the DMP, the nominal DMP on 10 fruits, 111 open-loop trials, the
    classifier's Table I (90 / 21 split, 10-fold grouped CV), 50 closed-loop trials with the
    paper's controller and, on the same fruits, with --controller; with --paired N, open
    loop and both controllers on the same N fruits (with --ablation, every named controller:
    the report's ablation table). With --segments-per-fruit K every count is of fruits,
    each cut K segments in turn, and the paired comparisons add the clustered test.

    Example:
        edgecut reproduce --out out --workers 2 --paired 300
    """
    from edgecut._workers import start_local_workers

    check_reproduce(out, resume, config, ablation, paired)
    live.check(view, view_to, robot)
    scenario = with_segments(config_scenario(config, seed), segments)
    if robot is not None or dmp is not None:
        return arm.reproduce(robot, scenario, out, quick, resume, dmp)
    if scheduler is None:  # the workers import while this process does
        start_local_workers(workers)
    from rich.console import Console

    from edgecut.protocol import PAPER_SIZES, QUICK_SIZES
    from edgecut.protocol import reproduce as run

    check_controller(controller, allow_none=True)
    console = Console(stderr=True)
    with (
        scheduler_client(scheduler) as client,
        resumable(out / "store"),
        live.campaigns(view, view_to),
    ):
        result = run(
            scenario,
            out=out,
            workers=workers,
            scheduler=client,
            sizes=QUICK_SIZES if quick else PAPER_SIZES,
            paired=paired,
            improved=controller,
            ablation=ablation,
            resume=resume,
            progress=True,
            log=lambda msg: console.print(f"[bold]edgecut[/bold] {msg}"),
        )
    from edgecut.report import print_tables, write_reproduce_report

    t0 = time.perf_counter()
    with on_interrupt(f"'edgecut report {out}' writes the report"):
        write_reproduce_report(result, render=render, workers=1 if scheduler else workers)
    console.print(
        f"[bold]edgecut[/bold] report written to {out / 'report.html'} "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    print_tables(result.results)
    typer.echo(f"results: {out / 'results.json'}; report: {out / 'report.html'}")


def report_command(
    out: Path = typer.Argument(Path("out"), help="The folder of a reproduce run."),
    render: bool = typer.Option(True, "--render/--no-render", help="Render a still and a GIF."),
) -> None:
    """Rebuild tables, figures and report.html from a reproduce run's stores.

    Example:
        edgecut report out
    """
    from edgecut.medium import SnapshotDataset
    from edgecut.report import write_report

    # Reads results.json, classifier.json and store/* (read-only); writes only report.html,
    # tables.md, figures/ and render/ into OUT, which must exist.
    results, scenario, clf, records = report_inputs(out)
    ds = SnapshotDataset.from_records(records["dataset"]) if records.get("dataset") else None
    with about(out / "results.json", "OUT", (KeyError, TypeError)):
        files = write_report(
            results, records, out, classifier=clf, dataset=ds, scenario=scenario, render=render
        )
    typer.echo(f"wrote {files.html}")
