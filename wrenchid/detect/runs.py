"""Runs of booleans: the segmentation primitives the detector is built from."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["extend_runs", "fill_short", "runs", "settle_mask"]

BoolArray = NDArray[np.bool_]


def settle_mask(n: int, valid: BoolArray | None, settle_n: int) -> BoolArray:
    """False at the start, inside invalid runs, and ``settle_n`` samples after each."""
    idx = np.arange(n, dtype=np.int64)
    bad = np.zeros(n, dtype=bool) if valid is None else ~np.asarray(valid, dtype=bool)
    last_bad = np.where(bad, idx, -1)
    np.maximum.accumulate(last_bad, out=last_bad)
    out: BoolArray = (idx - last_bad > settle_n) & ~bad
    return out


def runs(x: BoolArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Start and end (inclusive) indices of the runs of True."""
    d = np.diff(np.concatenate([[False], x, [False]]).astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return starts.astype(np.int64), ends.astype(np.int64)


def fill_short(x: BoolArray, value: bool, min_n: int) -> BoolArray:
    """Flip runs of ``value`` shorter than ``min_n`` samples that lie between other runs."""
    out = x.copy()
    starts, ends = runs(x if value else ~x)
    for s, e in zip(starts, ends, strict=True):
        if e - s + 1 < min_n and s > 0 and e < x.shape[0] - 1:
            out[s:e + 1] = not value
    return out


def extend_runs(core: BoolArray, above: BoolArray) -> BoolArray:
    """The runs of ``above | core`` that contain at least one ``core`` sample."""
    x = above | core
    starts, ends = runs(x)
    count = np.concatenate([[0], np.cumsum(core)])
    out = np.zeros_like(x)
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        if count[b + 1] - count[a] > 0:
            out[a:b + 1] = True
    return out

