"""The command line's one line per error, and its exit codes.

:func:`one_line` turns an error a user can cause (an edgecut error, an ``OSError``, a
``ValueError``, a ``KeyError``) into the line a command prints and its exit code;
:func:`clean_errors` wraps each command with it; :func:`about` names the file an error
came from; :func:`on_interrupt` turns Ctrl-C into one line saying how to go on.
"""

from __future__ import annotations

import contextlib
import errno
import warnings
from collections.abc import Callable, Iterator
from functools import wraps
from pathlib import Path
from typing import Any, TypeVar

import typer

from edgecut.exceptions import EdgecutError

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_RUN_FAILED",
    "STATE",
    "CliError",
    "about",
    "clean_errors",
    "on_interrupt",
    "one_line",
    "one_line_warnings",
    "quoted",
    "resumable",
]

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
_RUN_FAILED_ERRNOS = {getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EIO") if hasattr(errno, n)}
STATE = {"debug": False}
"""``--debug`` (set by the root command): re-raise instead of one line."""
F = TypeVar("F", bound=Callable[..., Any])


class CliError(EdgecutError):
    """An argument or input file the command refuses; the message names it.

    Args:
        message: The line to print (after ``edgecut: error:``).
        code: The exit code (:data:`EXIT_BAD_INPUT` unless given).
    """

    def __init__(self, message: str, code: int = EXIT_BAD_INPUT) -> None:
        super().__init__(message)
        self.code = code


def _flat(text: str) -> str:
    return " ".join(part.strip() for part in text.splitlines() if part.strip())


def quoted(path: Path) -> str:
    """``path`` as messages show it: ``'out/store'``."""
    return repr(str(path))


def one_line(exc: BaseException) -> tuple[str, int]:
    """The message (one line) and the exit code of an error a user can cause.

    Args:
        exc: An edgecut error, ``OSError``, ``ValueError`` or ``KeyError``.

    Returns:
        The message, with the library's ``resume=True`` spelt as the command's ``--resume``,
        and :data:`EXIT_RUN_FAILED` for a failed run (a trial diverged, a campaign's trials
        failed, the disk is full) or :data:`EXIT_BAD_INPUT` otherwise.
    """
    from edgecut.store import TrialExistsError

    code = EXIT_BAD_INPUT
    if isinstance(exc, CliError):
        code = exc.code
        text = str(exc)
    elif isinstance(exc, EdgecutError):
        text = str(exc)
        if isinstance(exc, RuntimeError):  # CampaignError, SimulationDiverged, StateError
            code = EXIT_RUN_FAILED
        if isinstance(exc, TrialExistsError):
            text = text.replace("pass resume=True", "pass --resume")
    elif isinstance(exc, OSError):
        if exc.strerror and exc.filename is not None:
            text = f"{exc.strerror}: {str(exc.filename)!r}"
            if exc.filename2 is not None:
                text += f" -> {str(exc.filename2)!r}"
        else:
            text = exc.strerror or str(exc)
    elif isinstance(exc, KeyError):
        text = f"missing key {exc.args[0]!r}" if exc.args else "missing key"
    else:
        text = str(exc)
    if isinstance(exc, OSError) and exc.errno in _RUN_FAILED_ERRNOS:
        code = EXIT_RUN_FAILED
    return _flat(text) or type(exc).__name__, code


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    typer.echo(f"edgecut: warning: {_flat(str(message))}", err=True)


@contextlib.contextmanager
def one_line_warnings() -> Iterator[None]:
    """Print each warning shown inside the block as one line ``edgecut: warning: ...``."""
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        yield


def clean_errors(fn: F) -> F:
    """Wrap a command so that an error a user can cause is one line on stderr.

    The line is ``edgecut: error: ...`` and the exit code :func:`one_line`'s; Ctrl-C is
    ``edgecut: interrupted``, exit 130; warnings are one line each. Genuine bugs (any other
    exception) keep their traceback; with ``--debug`` every error does.
    """

    @wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            with one_line_warnings():
                return fn(*args, **kwargs)
        except (EdgecutError, OSError, ValueError, KeyError) as exc:
            if STATE["debug"]:
                raise
            text, code = one_line(exc)
            typer.echo(f"edgecut: error: {text}", err=True)
            raise typer.Exit(code) from None
        except KeyboardInterrupt:
            if STATE["debug"]:
                raise
            typer.echo("edgecut: interrupted", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None

    return wrapper  # type: ignore[return-value]


@contextlib.contextmanager
def on_interrupt(what: str) -> Iterator[None]:
    """Turn Ctrl-C inside the block into one line ``edgecut: interrupted; <what>``, exit 130.

    Args:
        what: What was kept and how to go on.

    With ``--debug`` the ``KeyboardInterrupt`` propagates.
    """
    try:
        with warnings.catch_warnings():  # joblib's note on the trials Ctrl-C cancelled
            warnings.filterwarnings("ignore", message=r"\d+ tasks which were still being")
            yield
    except KeyboardInterrupt:
        if STATE["debug"]:
            raise
        typer.echo(f"edgecut: interrupted; {what}", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None


def resumable(where: Path) -> contextlib.AbstractContextManager[None]:
    """:func:`on_interrupt` saying where the finished trials are and how to run the rest."""
    return on_interrupt(
        f"the trials finished so far are in {quoted(where)}; rerun the same command with "
        "--resume to run only the missing ones"
    )


_READ_ERRORS: tuple[type[Exception], ...] = (EdgecutError, OSError, ValueError, KeyError, TypeError)


@contextlib.contextmanager
def about(
    path: Path, name: str, errors: tuple[type[Exception], ...] = _READ_ERRORS
) -> Iterator[None]:
    """Name ``path`` (given as ``name``) in any error raised while reading or writing it.

    A ``KeyError`` becomes "lacks the key"; an error whose message already names the path
    passes unchanged; errors not of the classes ``errors`` pass unchanged.
    """
    try:
        yield
    except errors as exc:
        if isinstance(exc, KeyError) and not isinstance(exc, EdgecutError):
            key = exc.args[0] if exc.args else "?"
            raise CliError(f"{name} {quoted(path)} lacks the key {key!r}") from exc
        text, code = one_line(exc)
        if str(path) in text and not isinstance(exc, TypeError):
            raise
        raise CliError(f"{name} {quoted(path)}: {text}", code) from exc
