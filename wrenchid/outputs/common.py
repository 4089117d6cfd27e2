"""What every result format shares: the version check, typed access to a JSON document that
names the file and the key of whatever is wrong, and reading a JSON object from a file.

Each format (``run.json``, ``events.csv``, ``estimate.parquet``, ``fleet.parquet``,
``failures.csv``, ``batch.json``) has a ``format_version``: files written before the key existed
are version 1; a file of a newer version than this wrenchid reads is refused by name, as is a
file whose content does not match its format.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import DataError

__all__ = ["Node", "as_floats", "check_version", "describe", "read_json"]

FloatArray = NDArray[np.float64]


def describe(value: Any) -> str:
    """A short text of a found value, for messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, Mapping):
        return "an object"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check_version(found: Any, supported: int, where: str, key: str = "format_version") -> int:
    """The format version of a file: ``found``, or 1 when the file has none (written before
    versions were recorded).

    Raises:
        DataError: a version that is not a positive integer, or newer than ``supported``.
    """
    if found is None:
        return 1
    if isinstance(found, bool) or not isinstance(found, int) or found < 1:
        raise DataError(f"{where}: {key}: expected a positive integer, got {describe(found)}")
    if found > supported:
        raise DataError(f"{where}: {key}: the file is of version {found}, newer than the "
                        f"version {supported} this wrenchid reads; read it with a newer "
                        "wrenchid")
    return found


def read_json(path: Path) -> dict[str, Any]:
    """A JSON object from ``path``; DataError naming the file and the place when it is bad."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise DataError(f"{path}: cannot read ({err.strerror or err})") from err
    except UnicodeDecodeError as err:
        raise DataError(f"{path}: not UTF-8 text (byte {err.start})") from err
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise DataError(f"{path}: line {err.lineno}, column {err.colno}: invalid JSON "
                        f"({err.msg})") from err
    if not isinstance(data, dict):
        raise DataError(f"{path}: expected a JSON object at the top, got "
                        f"{type(data).__name__}")
    return data


_MISSING = object()


@dataclass(frozen=True)
class Node:
    """One value of a JSON document with where it is, for typed reading.

    Every accessor raises :class:`~wrenchid.errors.DataError` with the message
    ``<file>: <key.path>: expected <what>, got <found>`` when the value is not what the format
    says.

    Attributes:
        value: the value (``_MISSING`` inside when the key is absent).
        where: the file (or another name of the document) for messages.
        key: the dotted key path of the value (``events[2].onset.position``).
    """

    value: Any
    where: str
    key: str = ""

    # -- navigation ---------------------------------------------------------------------
    @property
    def present(self) -> bool:
        """Whether the key exists (a JSON null is present)."""
        return self.value is not _MISSING

    @property
    def is_null(self) -> bool:
        """Whether the key is absent or null."""
        return self.value is _MISSING or self.value is None

    def _child_key(self, name: str) -> str:
        return f"{self.key}.{name}" if self.key else name

    def fail(self, expected: str) -> NoReturn:
        """Raise the DataError for this value."""
        got = "nothing (the key is missing)" if self.value is _MISSING else describe(self.value)
        raise DataError(f"{self.where}: {self.key or 'the document'}: expected {expected}, "
                        f"got {got}")

    def mapping(self) -> Mapping[str, Any]:
        """The value as a JSON object."""
        if not isinstance(self.value, Mapping):
            self.fail("an object")
        return self.value

    def __getitem__(self, name: str) -> Node:
        """The member ``name`` of an object (absent members are reported when read)."""
        return Node(self.mapping().get(name, _MISSING), self.where, self._child_key(name))

    def items(self) -> Iterator[tuple[str, Node]]:
        """``(name, node)`` of every member of an object, in file order."""
        for k, v in self.mapping().items():
            yield str(k), Node(v, self.where, self._child_key(str(k)))

    def elements(self) -> list[Node]:
        """The value as a JSON array of nodes."""
        if not isinstance(self.value, list):
            self.fail("a list")
        return [Node(v, self.where, f"{self.key}[{i}]") for i, v in enumerate(self.value)]

    def optional(self) -> Node | None:
        """None when the value is absent or null, else the node."""
        return None if self.is_null else self

    # -- scalars ------------------------------------------------------------------------
    def text(self) -> str:
        """A text."""
        if not isinstance(self.value, str):
            self.fail("a text")
        return self.value

    def opt_text(self) -> str | None:
        """A text or null (absent: null)."""
        return None if self.is_null else self.text()

    def boolean(self) -> bool:
        """true or false."""
        if not isinstance(self.value, bool):
            self.fail("true or false")
        return self.value

    def integer(self) -> int:
        """An integer."""
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int | float) or (
                isinstance(v, float) and not v.is_integer()):
            self.fail("an integer")
        return int(v)

    def number(self) -> float:
        """A number; null (how non-finite numbers are written) is NaN."""
        v = self.value
        if v is None:
            return math.nan
        if isinstance(v, bool) or not isinstance(v, int | float):
            self.fail("a number")
        return float(v)

    def opt_number(self) -> float | None:
        """A number, or None when absent or null."""
        return None if self.is_null else self.number()

    def numbers(self, size: int | None = None, *, scalar_ok: bool = False) -> FloatArray:
        """A list of numbers (nulls as NaN) of ``size`` entries when given; with ``scalar_ok``
        a single number stands for ``size`` equal ones."""
        v = self.value
        if scalar_ok and size is not None and isinstance(v, int | float) \
                and not isinstance(v, bool):
            return np.full(size, float(v))
        what = f"a list of {size} numbers" if size is not None else "a list of numbers"
        if not isinstance(v, list) or (size is not None and len(v) != size):
            self.fail(what)
        out = np.empty(len(v))
        for i, x in enumerate(v):
            if x is None:
                out[i] = math.nan
            elif isinstance(x, bool) or not isinstance(x, int | float):
                self.fail(what)
            else:
                out[i] = float(x)
        return out

    def opt_numbers(self, size: int | None = None) -> FloatArray | None:
        """:meth:`numbers`, or None when absent or null."""
        return None if self.is_null else self.numbers(size)

    def texts(self) -> tuple[str, ...]:
        """A list of texts."""
        v = self.value
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            self.fail("a list of texts")
        return tuple(v)

    def settings(self) -> dict[str, Any]:
        """An object of numbers, texts, booleans, nulls or lists of them (settings)."""
        out: dict[str, Any] = {}
        for k, node in self.items():
            x = node.value
            ok = x is None or isinstance(x, bool | int | float | str) or (
                isinstance(x, list) and all(
                    y is None or isinstance(y, bool | int | float | str) for y in x))
            if not ok:
                node.fail("a number, a text, true/false, null or a list of them")
            out[k] = x
        return out


def as_floats(values: Sequence[float | None]) -> FloatArray:
    """Numbers with None as NaN."""
    return np.array([math.nan if v is None else float(v) for v in values], dtype=float)
