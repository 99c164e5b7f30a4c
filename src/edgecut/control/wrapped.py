"""What every law wrapped around :class:`UncertaintyFeedback` shares: :class:`WrappedFeedback`."""

from __future__ import annotations

from typing import Any

from edgecut.control.feedback import UncertaintyFeedback
from edgecut.exceptions import InvalidValueError

__all__ = ["WrappedFeedback"]


class WrappedFeedback:
    """A controller around an :class:`UncertaintyFeedback` (``inner``).

    The retreat (:class:`~edgecut.control.PathRecovery`), the fruit's memory
    (:class:`~edgecut.control.FruitMemory`) and the deliberate probe
    (:class:`~edgecut.control.FlatProbe`) each run ``inner`` and change what it commands;
    the trial's events and abort request stay ``inner``'s (a wrapper records its own events
    through ``inner.record_event``).

    Args:
        inner: The law wrapped.

    Raises:
        InvalidValueError: If ``inner`` is not an :class:`UncertaintyFeedback`.
    """

    def __init__(self, inner: UncertaintyFeedback) -> None:
        if not isinstance(inner, UncertaintyFeedback):
            raise InvalidValueError(
                f"inner must be an UncertaintyFeedback; got {type(inner).__name__}"
            )
        self.inner = inner

    @property
    def abort_reason(self) -> str | None:
        """The wrapped law's abort request."""
        return self.inner.abort_reason

    @property
    def events(self) -> list[dict[str, Any]]:
        """The wrapped law's events (the wrapper's own among them)."""
        return self.inner.events
