"""The ``edgecut`` command: a thin wrapper over the library, assembled here.

The commands live in :mod:`edgecut._cli` by subject: ``protocol`` (``reproduce``,
``report``), ``steps`` (``demo``, ``fit-dmp``, ``collect``, ``train``, ``evaluate``,
``run``), ``bags`` (``export``, ``import``), ``studies`` (``ablation``, ``ensemble``),
``learn``, ``calibrate``, ``info`` and ``arm`` (``serve-sim``); each imports the library
when it runs, so that ``edgecut --help`` stays fast.

Every command checks its arguments before any work (:mod:`edgecut._cli`); every
error a user can cause is one line on stderr, ``edgecut: error: ...``, naming the flag or
file, what was expected and what came (``--debug``, before the command, shows the
traceback); warnings are one line each. ``train``, ``evaluate``, ``export``, ``report`` and
``info`` never create or change anything at their input paths. docs/errors.md lists the
bad inputs tried. Exit codes: 0 success; 1 a run that started failed (trials diverged,
the disk filled up); 2 bad input (an argument or file refused, typer's usage errors);
130 interrupted (Ctrl-C: ``collect`` and ``reproduce`` say how to resume).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import typer

from edgecut import _cli as chk
from edgecut._cli import arm, bags, protocol, steps, studies
from edgecut._cli.calibrate import calibrate_command
from edgecut._cli.info import info_command
from edgecut._cli.learn import learn_command
from edgecut._version import __version__

app = typer.Typer(
    name="edgecut",
    help=(
        "Cut along an unseen boundary between two soft media with a robot arm, sensing the "
        "medium from joint efforts (Straižys, Burke, Ramamoorthy). Start with "
        "'edgecut reproduce --quick'."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"edgecut {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Print the version."
    ),
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks instead of one line."),
) -> None:
    """Cut along an unseen boundary between two soft media with a robot arm."""
    chk.STATE["debug"] = debug


COMMANDS: tuple[tuple[str, Callable[..., Any]], ...] = (
    ("reproduce", protocol.reproduce_command),
    ("demo", steps.demo_command),
    ("fit-dmp", steps.fit_dmp_command),
    ("collect", steps.collect_command),
    ("train", steps.train_command),
    ("evaluate", steps.evaluate_command),
    ("run", steps.run_command),
    ("report", protocol.report_command),
    ("export", bags.export_command),
    ("import", bags.import_command),
    ("ablation", studies.ablation_command),
    ("ensemble", studies.ensemble_command),
    ("learn", learn_command),
    ("info", info_command),
    ("calibrate", calibrate_command),
)
"""Every command but ``serve-sim`` (the "Real arm" panel), in ``--help``'s order."""

app.command("serve-sim", rich_help_panel="Real arm")(chk.clean_errors(arm.serve_sim))
for _name, _command in COMMANDS:
    app.command(_name)(chk.clean_errors(_command))


def main() -> None:
    """Entry point of the ``edgecut`` console script."""
    app(prog_name="edgecut")


if __name__ == "__main__":  # pragma: no cover
    main()
