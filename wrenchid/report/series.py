"""Time series for the interactive figures: which samples go into the page, and how they are
written compactly.

A long log cannot go into a page sample by sample (an hour at 1 kHz is 3.6 million samples per
channel). :func:`display_indices` picks the samples a zoomable chart needs:

* the smallest and the largest sample of every channel in each of ``n_bins`` consecutive bins
  (:func:`wrenchid.report.decimate.envelope`), so that the whole-log view reaches every bin's
  extremes as the raw line does, and a bin where a channel has only NaN keeps one NaN sample, so
  a gap stays a gap;
* every sample within the windows given (the neighbourhood of each event), so that zooming on an
  event shows it at the full rate;
* the first and the last sample.

Every channel is then written at those samples, so each point of every line is a real sample.
Short logs (at most ``full_max`` samples) are written whole.

:func:`encode` writes one channel as JSON-ready text: the values rounded to a step ``q`` (5
significant digits of the channel's largest magnitude, or a given step) as integers, each
written as its difference from the previous non-missing one, ``a*k`` for a difference ``a``
repeated ``k`` times (the time deltas of a uniform grid collapse to one token per window), and an
empty field for a missing value. :func:`decode` is its inverse (the page's script does the same)
and returns every value to within ``q / 2``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wrenchid.errors import DataError
from wrenchid.report.decimate import envelope

__all__ = [
    "decode",
    "display_indices",
    "encode",
    "intervals",
    "thin_intervals",
    "time_step",
    "value_step",
    "window_indices",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

SIGNIFICANT = 5
"""Significant digits kept of a channel's largest magnitude."""


def value_step(y: ArrayLike, digits: int = SIGNIFICANT) -> float:
    """The rounding step of a channel: ``10**(floor(log10(max |y|)) - digits + 1)``; 1 for a
    channel without a non-zero finite value."""
    a = np.asarray(y, dtype=float)
    fin = np.abs(a[np.isfinite(a)])
    top = float(fin.max()) if fin.size else 0.0
    if top == 0.0:
        return 1.0
    return float(10.0 ** (math.floor(math.log10(top)) - digits + 1))


def time_step(t: ArrayLike) -> float:
    """The rounding step of a time axis: a hundredth of its median sample interval, as a power
    of ten (1e-5 s at 1 kHz); 1e-6 s for a single sample or a zero interval."""
    tt = np.asarray(t, dtype=float)
    if tt.size < 2:
        return 1e-6
    dt = float(np.median(np.diff(tt)))
    if not (math.isfinite(dt) and dt > 0):
        return 1e-6
    return float(10.0 ** (math.floor(math.log10(dt)) - 2))


def encode(y: ArrayLike, q: float | None = None) -> dict[str, Any]:
    """``{"q": step, "d": text}``: the channel rounded to multiples of ``q`` and written as
    run-length coded differences (see the module docstring).

    Args:
        y: (n,) values; NaN or infinite values are written as missing.
        q: the step; :func:`value_step` of ``y`` when None.
    """
    a = np.asarray(y, dtype=float).ravel()
    step = value_step(a) if q is None else float(q)
    if not (math.isfinite(step) and step > 0):
        raise DataError(f"series encoding: expected a positive step, got {q!r}")
    ok = np.isfinite(a)
    pos = np.flatnonzero(ok)
    if pos.size == 0:
        return {"q": step, "n": int(a.size), "d": "," * max(a.size - 1, 0)}
    diffs = np.diff(np.rint(a[pos] / step).astype(np.int64), prepend=np.int64(0))
    # runs of one difference over consecutive samples
    new_run = np.ones(pos.size, dtype=bool)
    new_run[1:] = (diffs[1:] != diffs[:-1]) | (pos[1:] != pos[:-1] + 1)
    first = np.flatnonzero(new_run)
    length = np.diff(np.append(first, pos.size))
    tokens: list[str] = list(map(str, diffs[first].tolist()))
    for j in np.flatnonzero(length > 1).tolist():
        tokens[j] = f"{tokens[j]}*{int(length[j])}"
    # missing samples before each run: an empty field each
    prev_end = np.concatenate([[-1], pos[first[1:] - 1]])
    for j in np.flatnonzero(pos[first] - prev_end > 1).tolist():
        tokens[j] = "," * int(pos[first[j]] - prev_end[j] - 1) + tokens[j]
    tokens[-1] += "," * int(a.size - 1 - pos[-1])
    return {"q": step, "n": int(a.size), "d": ",".join(tokens)}


def decode(enc: dict[str, Any]) -> FloatArray:
    """The values of :func:`encode`'s output (missing ones NaN)."""
    q, n, text = float(enc["q"]), int(enc["n"]), str(enc["d"])
    out = np.full(n, np.nan)
    if n == 0:
        return out
    acc, i = 0, 0
    for tok in text.split(","):
        if tok == "":
            i += 1
            continue
        if "*" in tok:
            d, r = tok.split("*")
            for _ in range(int(r)):
                acc += int(d)
                out[i] = acc * q
                i += 1
        else:
            acc += int(tok)
            out[i] = acc * q
            i += 1
    if i != n:
        raise DataError(f"series decoding: expected {n} values, got {i}")
    return out


def window_indices(t: FloatArray, windows: Sequence[tuple[float, float]]) -> IntArray:
    """Indices of the samples of the sorted times ``t`` inside any of the ``windows``."""
    parts = [np.arange(int(np.searchsorted(t, a, "left")), int(np.searchsorted(t, b, "right")),
                       dtype=np.int64) for a, b in windows if b >= a]
    return np.unique(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64)


def display_indices(t: ArrayLike, channels: ArrayLike, n_bins: int,
                    windows: Sequence[tuple[float, float]] = (),
                    full_max: int = 20_000) -> IntArray:
    """The samples an interactive chart of these channels needs (see the module docstring).

    Args:
        t: (n,) sorted sample times (s).
        channels: (n, k) values (NaN: missing).
        n_bins: bins of the whole-log envelope.
        windows: ``(t0, t1)`` ranges kept at the full rate.
        full_max: logs of at most this many samples are kept whole.

    Returns:
        Sorted unique sample indices.
    """
    tt = np.asarray(t, dtype=float)
    n = tt.size
    if n <= full_max:
        return np.arange(n, dtype=np.int64)
    vals = np.asarray(channels, dtype=float).reshape(n, -1)
    env = envelope(tt, vals, n_bins)
    picked = [env.i_lo.ravel(), env.i_hi.ravel(), window_indices(tt, windows),
              np.array([0, n - 1], dtype=np.int64)]
    gap_bins = np.flatnonzero((env.i_lo < 0).any(axis=1))
    picked.append(env.edges[gap_bins])
    idx = np.unique(np.concatenate(picked))
    out: IntArray = idx[idx >= 0]
    return out


def intervals(t: ArrayLike, flag: ArrayLike) -> list[tuple[float, float]]:
    """``(t_first, t_last)`` of every run of true samples of ``flag`` (times of its first and
    last true sample)."""
    tt = np.asarray(t, dtype=float)
    f = np.asarray(flag, dtype=bool)
    if not f.any():
        return []
    x = np.concatenate([[False], f, [False]]).astype(np.int8)
    starts = np.flatnonzero(np.diff(x) == 1)
    ends = np.flatnonzero(np.diff(x) == -1) - 1
    return [(float(tt[a]), float(tt[b])) for a, b in zip(starts, ends, strict=True)]


def thin_intervals(runs: Sequence[tuple[float, float]], limit: int,
                   span: float) -> tuple[list[tuple[float, float]], float]:
    """At most about ``limit`` runs: runs separated by less than a gap are merged, the gap
    doubling from ``span / (4 limit)`` until few enough remain.

    Returns:
        The runs and the largest gap merged (0 when none was).
    """
    out = list(runs)
    gap = 0.0
    step = span / (4.0 * max(limit, 1)) if span > 0 else 0.0
    while len(out) > limit and step > 0:
        gap = step
        merged = [out[0]]
        for a, b in out[1:]:
            if a - merged[-1][1] <= gap:
                merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
            else:
                merged.append((a, b))
        out = merged
        step *= 2.0
    return out, gap
