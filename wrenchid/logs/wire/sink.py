"""What the wire readers hand their results to.

The record readers of :mod:`wrenchid.logs.wire` know bytes, records and channels, not streams:
for every channel (MCAP) or connection (ROS 1 bag) they ask their caller for a
:class:`MessageSink` and feed it the messages' log times and payload locations; damage they
worked around goes to a :data:`Report` callback, which may raise (strict mode).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from numpy.typing import NDArray

__all__ = ["MessageSink", "Report"]


class MessageSink(Protocol):
    """Receives the messages of one channel."""

    @property
    def active(self) -> bool:
        """Whether the payloads are wanted; when not, only log times are given."""
        ...

    def expect(self, n: int) -> None:
        """The number of messages the file's index announces."""
        ...

    def add_log_times(self, log_ns: NDArray[Any]) -> None:
        """(n,) log times (ns) of messages whose payloads are not wanted."""
        ...

    def add_messages(self, buf: Any, starts: NDArray[Any], sizes: NDArray[Any],
                     log_ns: NDArray[Any]) -> None:
        """Messages ``buf[starts[i]:starts[i] + sizes[i]]`` (payloads as stored: CDR with its
        encapsulation header) logged at ``log_ns`` (ns); ``buf`` is valid during the call only."""
        ...


Report = Callable[[str, str], None]
"""``report(kind, message)``: damage worked around (``kind`` is an Issue kind: ``truncated``,
``corrupt``, ``other``); the message names the file. It raises to make the damage fatal."""
