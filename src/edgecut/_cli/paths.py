"""The command line's checks of the paths it is given, before any work starts.

Each check raises :class:`~edgecut._cli.errors.CliError` naming the flag or argument and
the path, what was expected and what came. Input stores are opened read-only.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from edgecut._cli.errors import CliError, one_line, quoted

if TYPE_CHECKING:
    from edgecut.store import TrialStore
    from edgecut.trial import TrialRecord

__all__ = [
    "RESUME_ADVICE",
    "existing_dir",
    "input_file",
    "input_store",
    "new_path",
    "output_dir",
    "output_file",
    "read_trials",
]

RESUME_ADVICE = (
    "move it out of the store, or rerun the command that wrote the store with --resume to "
    "run that trial again"
)
"""What to do about a corrupt trial file."""


def _nearest_existing(path: Path) -> Path:
    here = path
    while not os.path.lexists(here) and here != here.parent:
        here = here.parent
    return here


def _check_parent(path: Path, name: str) -> None:
    parent = path.parent
    if parent.is_dir():
        if not os.access(parent, os.W_OK | os.X_OK):
            raise CliError(f"{name} {quoted(path)}: folder {quoted(parent)} is not writable")
        return
    anc = _nearest_existing(parent)
    if os.path.lexists(anc) and not anc.is_dir():
        raise CliError(f"{name} {quoted(path)}: {quoted(anc)} is a file; expected a folder")
    raise CliError(
        f"{name} {quoted(path)}: folder {quoted(parent)} does not exist (create it first)"
    )


def input_file(path: Path, name: str) -> Path:
    """Refuse ``path`` unless it is a readable file."""
    if path.is_dir():
        raise CliError(f"{name} {quoted(path)} is a folder; expected a file")
    if not path.exists():
        anc = _nearest_existing(path.parent)
        if path.parent != anc and os.path.lexists(anc) and not anc.is_dir():
            raise CliError(f"{name} {quoted(path)}: {quoted(anc)} is a file; expected a folder")
        raise CliError(f"{name} {quoted(path)} does not exist; expected a file")
    if not os.access(path, os.R_OK):
        raise CliError(f"{name} {quoted(path)} is not readable")
    return path


def output_file(path: Path, name: str, suffixes: Sequence[str] = ()) -> Path:
    """Refuse ``path`` unless a file can be written there (ending in one of ``suffixes``)."""
    if suffixes and path.suffix.lower() not in suffixes:
        expected = ", ".join(suffixes[:-1]) + " or " + suffixes[-1] if suffixes[1:] else suffixes[0]
        raise CliError(
            f"{name} {quoted(path)}: expected a file name ending in {expected}; "
            f"got {path.suffix or 'no suffix'!r}"
        )
    if path.is_dir():
        raise CliError(f"{name} {quoted(path)} is a folder; expected a file name")
    _check_parent(path, name)
    if path.exists() and not os.access(path, os.W_OK):
        raise CliError(f"{name} {quoted(path)} exists and is not writable")
    return path


def new_path(path: Path, name: str) -> Path:
    """Refuse ``path`` unless it does not exist and its folder is writable."""
    if os.path.lexists(path):
        kind = "folder" if path.is_dir() else "file"
        raise CliError(f"{name} {quoted(path)} exists (a {kind}); expected a new name")
    _check_parent(path, name)
    return path


def output_dir(path: Path, name: str) -> Path:
    """Refuse ``path`` unless it is a folder, or can be made one, that can be written."""
    if os.path.lexists(path) and not path.is_dir():
        raise CliError(f"{name} {quoted(path)} is a file; expected a folder")
    anc = _nearest_existing(path)
    if os.path.lexists(anc) and not anc.is_dir():
        raise CliError(f"{name} {quoted(path)}: {quoted(anc)} is a file; expected a folder")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise CliError(f"{name} {quoted(path)}: folder {quoted(anc)} is not writable")
    return path


def existing_dir(path: Path, name: str, what: str, *, writable: bool = False) -> Path:
    """Refuse ``path`` unless it is an existing folder (``what`` says what it should hold)."""
    if not path.exists():
        raise CliError(f"{name} {quoted(path)} does not exist; expected {what}")
    if not path.is_dir():
        raise CliError(f"{name} {quoted(path)} is a file; expected {what}")
    if writable and not os.access(path, os.W_OK | os.X_OK):
        raise CliError(f"{name} {quoted(path)} is not writable")
    return path


def _reemit(caught: Sequence[warnings.WarningMessage], skip: type[Warning]) -> None:
    for w in caught:
        if not issubclass(w.category, skip):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def input_store(path: Path, name: str, *, strict: bool = True) -> TrialStore:
    """Open the trial store at ``path`` read-only (it never creates or changes a file).

    Args:
        path: The store's folder.
        name: The flag or argument that gave it.
        strict: Refuse a store with a corrupt trial file (else skip it silently: whoever
            opens the store next reports it).

    Raises:
        CliError: ``path`` is a file, not a store, or (``strict``) holds a corrupt trial file.
    """
    from edgecut.store import CorruptTrialWarning, StoreError, TrialStore

    if os.path.lexists(path) and not path.is_dir():
        raise CliError(f"{name} {quoted(path)} is a file; expected a trial store folder")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CorruptTrialWarning)
        try:
            ts = TrialStore(path, mode="r")
        except (StoreError, OSError) as exc:
            text = one_line(exc)[0]
            named = (
                f"{name} {text}"
                if text.startswith(quoted(path))
                else f"{name} {quoted(path)}: {text}"
            )
            raise CliError(named) from exc
    _reemit(caught, CorruptTrialWarning)
    if strict and ts.corrupt:
        first = ts.corrupt[0]
        more = f" (and {len(ts.corrupt) - 1} more)" if len(ts.corrupt) > 1 else ""
        raise CliError(
            f"{name} {quoted(path)}: trial file {quoted(first)}{more} is truncated or corrupt; "
            + RESUME_ADVICE
        )
    return ts


def read_trials(ts: TrialStore, name: str, *, allow_empty: bool = False) -> list[TrialRecord]:
    """Every trial of ``ts``; a corrupt one (or, unless ``allow_empty``, none) is refused."""
    from edgecut.store import CorruptTrialError

    records = []
    for index in ts.indices():
        try:
            records.append(ts.read(index))
        except CorruptTrialError as exc:
            raise CliError(
                f"{name} {quoted(ts.root)}: {one_line(exc)[0]}; {RESUME_ADVICE}"
            ) from exc
    if not records and not allow_empty:
        raise CliError(
            f"{name} {quoted(ts.root)} holds no trials; expected a store with trials "
            "(from 'edgecut collect' or 'edgecut import')"
        )
    return records
