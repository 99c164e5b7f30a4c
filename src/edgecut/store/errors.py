"""The exceptions and warning of the trial store and of the importers of recordings."""

from __future__ import annotations

from edgecut.exceptions import EdgecutError

__all__ = [
    "CorruptTrialError",
    "CorruptTrialWarning",
    "ImportFormatError",
    "StoreError",
    "StoreMismatchError",
    "StoreWriteError",
    "TrialExistsError",
    "TrialNotFoundError",
]


class StoreError(EdgecutError):
    """A problem with a :class:`TrialStore`; the message names the file."""


class StoreMismatchError(StoreError, ValueError):
    """The store holds trials of another configuration or campaign than the caller's."""


class StoreWriteError(StoreError, OSError):
    """A file of the store could not be written; what was stored before is untouched."""


class CorruptTrialError(StoreError, ValueError):
    """A trial's Parquet file is truncated, corrupted or not a trial file."""


class TrialExistsError(StoreError, FileExistsError):
    """A trial index is already stored and overwriting was not asked for."""


class TrialNotFoundError(StoreError, KeyError):
    """No trial of that index is stored."""

    def __str__(self) -> str:  # KeyError would otherwise quote the whole message
        return str(self.args[0])


class ImportFormatError(EdgecutError, ValueError):
    """A recording (rosbag2, MCAP, CSV) lacks what a trial needs; file and fields named."""


class CorruptTrialWarning(UserWarning):
    """A trial file was skipped because it is corrupt (see :attr:`TrialStore.corrupt`)."""
