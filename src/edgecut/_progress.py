"""The progress bar of a campaign: :class:`ProgressBar`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from edgecut.trial import TrialRecord

__all__ = ["ProgressBar"]


class ProgressBar:
    """A rich progress bar of a campaign's trials with their outcome counts, or nothing.

    Args:
        enabled: Show it (on stderr); ``False`` makes every method a no-op.
        total: The campaign's trials.
        done: Those already done (resumed).
    """

    def __init__(self, enabled: bool, total: int, done: int) -> None:
        self.enabled = enabled
        self.counts: dict[str, int] = {}
        self._progress: Any = None
        if enabled:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self._progress = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                TextColumn("{task.fields[counts]}"),
                console=Console(stderr=True),
            )
            self._task = self._progress.add_task("trials", total=total, completed=done, counts="")

    def __enter__(self) -> ProgressBar:
        if self._progress is not None:
            self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.stop()

    def advance(self, record: TrialRecord | None) -> None:
        key = "failed" if record is None else record.outcome
        self.counts[key] = self.counts.get(key, 0) + 1
        if self._progress is not None:
            counts = " ".join(f"{k} {v}" for k, v in sorted(self.counts.items()))
            self._progress.update(self._task, advance=1, counts=counts)
