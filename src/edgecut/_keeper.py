"""A campaign's bookkeeping: each finished trial stored at once, and what is stored if it stops.

:class:`Keeper` takes every :class:`TrialResult` as it comes back from a worker, writes its
trial into the store (the trial's own file at once, the store's derived metadata now and
then), keeps the failures, and says, when a campaign stops, how many trials are stored and
how to run the others. :func:`edgecut.campaign.run_campaign` drives it.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from edgecut.store import StoreWriteError, TrialStore
from edgecut.trial import TrialRecord

__all__ = ["Keeper", "TrialResult", "read_stored"]

_SYNC_INTERVAL = 1.0  # s between updates of a store's derived metadata (O(n) each)


@dataclass(frozen=True)
class TrialResult:
    """What a worker sends back for one index: its record, or why it has none."""

    index: int
    record: TrialRecord | None
    error: str | None


class Keeper:
    """Stores each finished trial at once; says, if the campaign stops, what is stored."""

    def __init__(self, store: TrialStore | None, n_trials: int, stored: int, keep: bool) -> None:
        self.store, self.n_trials, self.stored, self.keep = store, n_trials, stored, keep
        self.results: dict[int, TrialRecord] = {}
        self.failures: dict[int, str] = {}
        self.last_sync = time.monotonic()

    def take(self, res: TrialResult) -> None:
        if res.record is None:
            self.failures[res.index] = str(res.error)
            return
        if self.store is not None:  # the trial's file now, the derived metadata now and then
            self._writing(self.store.write, res.index, res.record, sync=False)
            self.stored += 1
            if time.monotonic() - self.last_sync >= _SYNC_INTERVAL:
                self.sync()
        if self.keep:
            self.results[res.index] = res.record

    def memories(self, batch: list[int], per_fruit: int) -> tuple[dict[int, Any], list[int]]:
        """Each index's starting memory (its fruit's record before it), and those that can run.

        A fruit's first segment starts with none; any other segment with the ``memory`` of
        the segment before it, taken from this campaign's results or read from the store (a
        resumed campaign). A segment whose fruit's segment before it failed cannot run: it
        is counted a failure, and so are the fruit's later segments, round after round.
        """
        memories: dict[int, Any] = {}
        ready = []
        for i in batch:
            if i % per_fruit == 0:
                memories[i] = None
                ready.append(i)
            elif i - 1 in self.failures:
                self.failures[i] = f"segment {(i - 1) % per_fruit} of its fruit failed first"
            else:
                before = self.results.get(i - 1) or read_stored(self.store, i - 1)
                memories[i] = before.memory
                ready.append(i)
        return memories, ready

    def sync(self) -> None:
        if self.store is not None:
            self._writing(self.store.sync)
            self.last_sync = time.monotonic()

    def _writing(self, write: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        try:
            write(*args, **kwargs)
        except OSError as exc:  # StoreWriteError, or an OSError from below it
            assert self.store is not None
            if isinstance(exc, StoreWriteError) or not exc.filename:
                what = str(exc)
            else:
                what = f"cannot write {str(exc.filename)!r}: [Errno {exc.errno}] {exc.strerror}"
            error = StoreWriteError(f"{what}; {self.where()}")
            error.errno = exc.errno  # ENOSPC stays ENOSPC (a filename would change the text)
            raise error from None

    def where(self) -> str:
        """How many trials are stored, and how to run the others."""
        if self.store is None:
            return "no store was given, so the trials that finished are lost"
        if self.stored == self.n_trials:  # only the derived metadata is behind
            return (
                f"all {self.n_trials} trials are stored in {str(self.store.root)!r}; run the "
                "campaign again with resume=True to write its metadata"
            )
        return (
            f"{self.stored} of {self.n_trials} trials are stored in {str(self.store.root)!r}; "
            f"run the campaign again with resume=True to run the other "
            f"{self.n_trials - self.stored}"
        )

    def stopped(self, why: object) -> str:
        """Sync what can be synced; the message of a campaign stopped by ``why``."""
        if self.store is not None:
            with contextlib.suppress(OSError):  # the trials' own files are stored already
                self.store.sync()
        return f"the campaign stopped: {why}; {self.where()}"


def read_stored(store: TrialStore | None, index: int) -> TrialRecord:
    assert store is not None
    return store.read(index)
