"""A growing column of decoded values, kept in one array as batches arrive."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.logs.wire.cdr import stack_columns

__all__ = ["ColumnStore"]


class ColumnStore:
    """A growing column (``(n,)`` or ``(n, k)``): pieces are copied into one array allocated for
    the expected number of rows, so the per-chunk pieces never coexist with their
    concatenation. Pieces of another dtype or width switch it to a list joined by
    ``stack_columns``. A *block* store holds several fixed-width selectors side by side."""

    __slots__ = ("arr", "expect", "n", "pieces")

    def __init__(self, expect: int) -> None:
        self.expect = expect
        self.arr: NDArray[Any] | None = None
        self.n = 0
        self.pieces: list[NDArray[Any]] | None = None

    def _room(self, m: int, shape: tuple[int, ...], dtype: Any) -> NDArray[Any]:
        if self.arr is None:
            self.arr = np.empty((max(self.expect, m), *shape), dtype=dtype)
        elif self.n + m > self.arr.shape[0]:
            rows = max(self.n + m, int(self.arr.shape[0] * 1.5))
            grown = np.empty((rows, *self.arr.shape[1:]), dtype=self.arr.dtype)
            grown[:self.n] = self.arr[:self.n]
            self.arr = grown
        return self.arr

    def add(self, piece: NDArray[Any]) -> None:
        m = piece.shape[0]
        if self.pieces is not None:
            self.pieces.append(piece)
            return
        if self.arr is not None and (piece.dtype != self.arr.dtype
                                     or piece.shape[1:] != self.arr.shape[1:]):
            self.pieces = [self.arr[:self.n], piece]
            self.arr = None
            return
        arr = self._room(m, piece.shape[1:], piece.dtype)
        arr[self.n:self.n + m] = piece
        self.n += m

    def add_block(self, parts: Sequence[tuple[NDArray[Any], int, int]], width: int) -> None:
        """Add rows of a float64 block: ``(piece, first column, width)`` per selector."""
        m = parts[0][0].shape[0]
        arr = self._room(m, (width,), np.float64)
        for piece, a, w in parts:
            k = min(w, piece.shape[1])
            arr[self.n:self.n + m, a:a + k] = piece[:, :k]
            if k < w:
                arr[self.n:self.n + m, a + k:a + w] = np.nan
        self.n += m

    def result(self, empty: NDArray[Any]) -> NDArray[Any]:
        """The rows added, as one array that owns its memory."""
        if self.pieces is not None:
            return stack_columns(self.pieces)
        if self.arr is None:
            return empty
        arr = self.arr
        self.arr = None
        if self.n != arr.shape[0]:
            if self.n < 0.9 * arr.shape[0]:
                return arr[:self.n].copy()
            arr.resize((self.n, *arr.shape[1:]), refcheck=False)  # shrinks in place
        return arr
