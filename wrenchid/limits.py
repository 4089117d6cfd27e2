"""How much memory a file may make wrenchid allocate, in one place.

Logs come from strangers, and a few bytes of a file can claim gigabytes: a chunk's
decompressed size, a record's length, a message count, a column count. Every reader checks a
size a file claims before allocating for it:

* anything stored as it is (a record, a chunk's compressed bytes, an index, a line of text)
  must fit in the file itself;
* anything decompressed may be at most :attr:`Limits.ratio` times its compressed size (a
  compression bomb expands far more; :attr:`Limits.ratio_floor` bytes are always allowed) and
  never more than the memory budget; decompression is streamed and stops at the claim;
* the decoded columns of one read, and any one claimed allocation, stay within the budget.

A claim beyond a limit is one error naming the file, the place and the claim, or, when the
rest of the file is usable (a chunk of an indexed log), a skipped chunk and a warning.

The budget is :envvar:`WRENCHID_MEMORY_BUDGET` (bytes, or with a suffix: ``512M``, ``4G``;
default 1 GiB); the expansion ratio is :envvar:`WRENCHID_MAX_RATIO` (default 200). Both are read
when a file is read, so a command's environment sets them. :class:`Limits` holds the values,
:class:`MemoryBudget` counts what one read holds.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from wrenchid.errors import ConfigError, LogError

__all__ = [
    "BUDGET_ENV",
    "DEFAULT_BUDGET",
    "DEFAULT_RATIO",
    "RATIO_ENV",
    "Limits",
    "MemoryBudget",
    "format_size",
    "parse_size",
]

BUDGET_ENV = "WRENCHID_MEMORY_BUDGET"
"""Environment variable: the memory budget of one read (bytes; suffixes k, M, G, T)."""
RATIO_ENV = "WRENCHID_MAX_RATIO"
"""Environment variable: the most a compressed block may expand (a number)."""
DEFAULT_BUDGET = 1 << 30
"""1 GiB."""
DEFAULT_RATIO = 200.0
"""Real logs compress 2-20 times (zstd on sensor data); a block of zeros, over 1000 times."""

_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?)\s*([kmgt]?)i?b?\s*$", re.IGNORECASE)
_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


def parse_size(text: str, what: str = BUDGET_ENV) -> int:
    """Bytes from ``4096``, ``512M``, ``1.5G`` or ``2GiB`` (binary units).

    Raises:
        ConfigError: not such a size, or not above zero.
    """
    m = _SIZE.match(text)
    value = int(float(m.group(1)) * _UNITS[m.group(2).lower()]) if m else 0
    if value <= 0:
        raise ConfigError(f"{what}: expected a size in bytes such as 1073741824, 512M or 4G, "
                          f"got {text!r}")
    return value


def format_size(n: int | float) -> str:
    """``1.0 GiB``, ``98.3 KiB``, ``512 B``: a size for messages."""
    v = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(v) < 1024 or unit == "PiB":
            return f"{int(v)} B" if unit == "B" else f"{v:.1f} {unit}"
        v /= 1024
    raise AssertionError("unreachable")


@dataclass(frozen=True)
class Limits:
    """The limits on what one read may allocate.

    Attributes:
        budget: bytes one read may hold in decompressed and decoded data, and the most any one
            claimed allocation may take.
        ratio: the most a compressed block may expand (decompressed / compressed bytes).
        ratio_floor: bytes any compressed block may decompress to, whatever its ratio.
        max_line: bytes of the longest line of a text log (a CSV row or header).
        max_columns: columns of a table (CSV, Parquet).
        json_bytes: bytes of a JSON result file (``run.json``...).
        json_depth: nesting levels of a JSON result file.
    """

    budget: int = DEFAULT_BUDGET
    ratio: float = DEFAULT_RATIO
    ratio_floor: int = 16 << 20
    max_line: int = 16 << 20
    max_columns: int = 10_000
    json_bytes: int = 256 << 20
    json_depth: int = 100

    @classmethod
    def current(cls) -> Limits:
        """The limits set by the environment (:data:`BUDGET_ENV`, :data:`RATIO_ENV`).

        Raises:
            ConfigError: a variable that is not a size or a ratio above 1.
        """
        budget = os.environ.get(BUDGET_ENV, "").strip()
        ratio_text = os.environ.get(RATIO_ENV, "").strip()
        ratio = DEFAULT_RATIO
        if ratio_text:
            try:
                ratio = float(ratio_text)
            except ValueError:
                ratio = 0.0
            if not ratio > 1 or ratio != ratio or ratio == float("inf"):
                raise ConfigError(f"{RATIO_ENV}: expected a number above 1 such as 200, got "
                                  f"{ratio_text!r}")
        b = parse_size(budget) if budget else DEFAULT_BUDGET
        return cls(budget=b, ratio=ratio, json_bytes=max(1 << 20, b // 4))

    def hint(self) -> str:
        """How to raise the limits, for the end of a message."""
        return f"set {BUDGET_ENV} above {format_size(self.budget)} to allow more"

    def decompressed_cap(self, compressed: int) -> int:
        """The most ``compressed`` bytes may decompress to."""
        return int(min(self.budget, max(self.ratio_floor, self.ratio * max(compressed, 0))))

    def cap_reason(self, compressed: int) -> str:
        """What bounds the decompressed size of ``compressed`` bytes, for a message: ``more
        than ...``."""
        cap = self.decompressed_cap(compressed)
        if cap >= self.budget:
            return f"more than the memory budget of {format_size(self.budget)} ({self.hint()})"
        return (f"more than {self.ratio:g} times its {format_size(compressed)} (a compression "
                f"bomb?; {RATIO_ENV} raises the ratio)")

    def check_decompressed(self, claim: int, compressed: int) -> str | None:
        """Why a claim of ``claim`` decompressed bytes from ``compressed`` bytes is refused, or
        None when it is within the limits."""
        if 0 <= claim <= self.decompressed_cap(compressed):
            return None
        return f"claims {format_size(claim)} decompressed, {self.cap_reason(compressed)}"

    def check_file(self, size: int, factor: float) -> str | None:
        """Why a file of ``size`` bytes that is read whole, needing about ``factor`` times its
        size in memory, is refused, or None when it fits in the budget."""
        if size * factor <= self.budget:
            return None
        return (f"{format_size(size)}; reading it needs about {factor:g} times that, more than "
                f"the memory budget of {format_size(self.budget)} ({self.hint()})")

    def check_stored(self, claim: int, room: int) -> str | None:
        """Why a claim of ``claim`` bytes stored in a file with ``room`` bytes left is refused
        (it cannot be there), or None when it fits."""
        if 0 <= claim <= room:
            return None
        return f"claims {format_size(claim)}, but only {format_size(max(room, 0))} of the " \
               "file remain"


class MemoryBudget:
    """What one read holds of decompressed and decoded data, against :attr:`Limits.budget`.

    Args:
        where: the file, for messages.
        limits: the limits (default :meth:`Limits.current`).
    """

    def __init__(self, where: object, limits: Limits | None = None) -> None:
        self.where = where
        self.limits = limits or Limits.current()
        self.used = 0

    @property
    def available(self) -> int:
        """Bytes left."""
        return max(0, self.limits.budget - self.used)

    def charge(self, nbytes: int, what: str) -> None:
        """Count ``nbytes`` more.

        Raises:
            LogError: the read would hold more than the budget; the message names the file
                and ``what`` needed the memory.
        """
        if nbytes > self.available:
            raise LogError(f"{self.where}: {what} would need {format_size(self.used + nbytes)} "
                           f"in all, more than the memory budget of "
                           f"{format_size(self.limits.budget)} ({self.limits.hint()}; a file "
                           "that decompresses to this much may be a compression bomb)")
        self.used += max(0, nbytes)

    def release(self, nbytes: int) -> None:
        """Count ``nbytes`` less (memory given back)."""
        self.used = max(0, self.used - nbytes)
