"""Reading the JSON objects of ``iss.json`` back into typed values.

A :class:`Record` wraps one JSON object and gives typed getters; every error is a
:class:`~wrenchid.errors.DataError` naming the file and the key path (``out/iss.json:
lmi.point.eig_Q: expected a list of numbers, got 'x'``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import DataError
from wrenchid.iss._linalg import FloatArray

__all__ = ["Record", "json_kind"]


def json_kind(value: object) -> str:
    """A JSON value as a message shows it: ``null``, ``true``, ``3.5``, ``'text'``, ``a list``,
    ``an object``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float | str):
        text = repr(value)
        return text if len(text) <= 40 else text[:37] + "..."
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, Mapping):
        return "an object"
    return type(value).__name__


class Record:
    """One JSON object of a result file, read with typed getters.

    Args:
        data: the object (a mapping with text keys).
        source: the file it was read from (or a name for messages).
        path: the keys that lead from the top of the file to this object.

    Raises:
        DataError: ``data`` is not an object.
    """

    def __init__(self, data: object, source: str, path: tuple[str, ...] = ()) -> None:
        self.source = source
        self.path = path
        if not isinstance(data, Mapping):
            raise DataError(f"{self._where()}: expected a JSON object, got {json_kind(data)}")
        self.data: Mapping[str, Any] = data

    def _where(self, key: str | None = None) -> str:
        keys = self.path if key is None else (*self.path, key)
        return f"{self.source}: {'.'.join(keys)}" if keys else self.source

    def fail(self, key: str, expected: str, got: object) -> DataError:
        """A DataError for ``key``: ``<file>: <path>.<key>: expected <expected>, got <value>``."""
        return DataError(f"{self._where(key)}: expected {expected}, got {json_kind(got)}")

    def value(self, key: str) -> Any:
        """The raw value of ``key``; DataError when the key is missing."""
        if key not in self.data:
            raise DataError(f"{self._where(key)}: missing (not the layout wrenchid writes)")
        return self.data[key]

    def sub(self, key: str) -> Record:
        """The object under ``key``."""
        return Record(self.value(key), self.source, (*self.path, key))

    def optional_sub(self, key: str) -> Record | None:
        """The object under ``key``, or None when it is null."""
        return None if self.value(key) is None else self.sub(key)

    def number(self, key: str, null: float | None = None) -> float:
        """A number; ``null`` (JSON's stand-in for NaN and ±inf) gives ``null`` when given."""
        v = self.value(key)
        if v is None and null is not None:
            return null
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(key, "a number", v)
        return float(v)

    def optional_number(self, key: str) -> float | None:
        """A number or None (null)."""
        return None if self.value(key) is None else self.number(key)

    def integer(self, key: str) -> int:
        """A whole number."""
        v = self.value(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, "a whole number", v)
        return v

    def flag(self, key: str) -> bool:
        """true or false."""
        v = self.value(key)
        if not isinstance(v, bool):
            raise self.fail(key, "true or false", v)
        return v

    def text(self, key: str) -> str:
        """A string."""
        v = self.value(key)
        if not isinstance(v, str):
            raise self.fail(key, "text", v)
        return v

    def optional_text(self, key: str) -> str | None:
        """A string or None (null)."""
        return None if self.value(key) is None else self.text(key)

    def texts(self, key: str) -> tuple[str, ...]:
        """A list of strings."""
        v = self.value(key)
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise self.fail(key, "a list of text", v)
        return tuple(v)

    def array(self, key: str, ndim: int, shape: tuple[int, ...] | None = None) -> FloatArray:
        """A list (``ndim`` 1) or list of rows (``ndim`` 2) of numbers, of ``shape`` when
        given; null entries (JSON's stand-in for NaN and ±inf) are NaN."""
        v = self.value(key)
        what = "a list of numbers" if ndim == 1 else "a matrix (a list of rows of numbers)"
        if not isinstance(v, list):
            raise self.fail(key, what, v)
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(key, what, v) from None
        if arr.size == 0:
            arr = arr.reshape((0,) * ndim)
        if arr.ndim != ndim:
            raise DataError(f"{self._where(key)}: expected {what}, got {arr.ndim} dimension(s)")
        if shape is not None and arr.shape != shape:
            raise DataError(f"{self._where(key)}: expected shape {shape}, got {arr.shape}")
        return np.asarray(arr, dtype=np.float64)

    def optional_array(self, key: str, ndim: int) -> FloatArray | None:
        """:meth:`array` or None (null)."""
        return None if self.value(key) is None else self.array(key, ndim)

    def complex_array(self, key: str) -> NDArray[np.complex128]:
        """A list of ``[re, im]`` pairs as complex numbers."""
        pairs = self.array(key, 2)
        if pairs.shape[1:] != (2,) and pairs.size:
            raise DataError(f"{self._where(key)}: expected [re, im] pairs, got rows of "
                            f"{pairs.shape[1]}")
        out = np.zeros(pairs.shape[0], dtype=np.complex128)
        if pairs.size:
            out.real, out.imag = pairs[:, 0], pairs[:, 1]
        return out

    def number_map(self, key: str) -> dict[str, float]:
        """An object of numbers."""
        sub = self.sub(key)
        return {k: sub.number(k) for k in sub.data}
