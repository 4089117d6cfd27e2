"""Signal conditioning for identification: zero-phase smoothing, derivatives, glitches, segments.

The regressions filter *both sides* of every equation with the same zero-phase low-pass L:
for a relation linear in the signals, ``L[y] = L[X] θ`` holds as exactly as ``y = X θ``, while
measurement noise above the cut-off is removed and derivatives become usable. Derivatives are
central differences of the smoothed signal, so ``d/dt L[x] = L[ẋ]`` up to the discretisation
(both operators are linear and time-invariant, hence commute): a non-causal smoothing
derivative with no phase lag.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, signal

from wrenchid.errors import ConfigError

__all__ = [
    "at_native_samples",
    "best_shift",
    "contiguous_holdout",
    "default_cutoff",
    "derivative",
    "dilate",
    "fill_invalid",
    "glitch_mask",
    "lowpass",
    "native_samples",
    "noise_gain",
    "noise_std",
    "runs",
    "telemetry_smoothing",
    "upsampling_factor",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def best_shift(cost: Callable[[float], float], bound: float, step: float,
               tol: float) -> float:
    """The shift in [−bound, bound] that minimises ``cost``: a grid that includes both ends with
    a spacing of at most ``step``, then golden-section search between the best grid point's
    neighbours down to ``tol`` (the telemetry-delay searches of the stand and flight modes).

    Args:
        cost: scalar cost of a shift (s).
        bound: half-width of the search interval (s), > 0.
        step: largest grid spacing (s), > 0.
        tol: width at which the golden section stops (s), > 0.
    """
    n = max(1, math.ceil(bound / step))
    grid = np.linspace(-bound, bound, 2 * n + 1)
    costs = [cost(float(d)) for d in grid]
    k = int(np.argmin(costs))
    lo, hi = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, grid.size - 1)])
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = cost(a), cost(b)
    while hi - lo > tol:
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = cost(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = cost(b)
    best = 0.5 * (lo + hi)
    # a minimum at an end of the interval stays there (the golden section cannot reach it)
    if k in (0, grid.size - 1) and costs[k] <= min(fa, fb):
        best = float(grid[k])
    return best


def default_cutoff(rate_hz: float, preferred_hz: float) -> float:
    """A low-pass cut-off (Hz): ``preferred_hz`` capped at 0.2 of the sample rate."""
    return float(min(preferred_hz, 0.2 * rate_hz))


MAX_CUTOFF_FRACTION = 0.4
"""Largest cut-off a user may ask for, as a fraction of the sample rate (below Nyquist, 0.5)."""


def chosen_cutoff(requested: float | None, rate_hz: float, preferred_hz: float,
                  where: str) -> float:
    """The cut-off to use (Hz): the one ``requested`` (the option ``cutoff_hz``) when given,
    else :func:`default_cutoff`. A requested cut-off at or above :data:`MAX_CUTOFF_FRACTION` of
    the rate cannot low-pass anything: ConfigError naming the log ``where``."""
    if requested is None:
        return default_cutoff(rate_hz, preferred_hz)
    if requested >= MAX_CUTOFF_FRACTION * rate_hz:
        raise ConfigError(f"{where}: `cutoff_hz` {requested:g} Hz: expected a cut-off below "
                          f"{MAX_CUTOFF_FRACTION:g} x the {rate_hz:.4g} Hz sample rate "
                          f"({MAX_CUTOFF_FRACTION * rate_hz:.4g} Hz)", param="cutoff_hz")
    return float(requested)


def lowpass(x: FloatArray, rate_hz: float, cutoff_hz: float | None, order: int = 4) -> FloatArray:
    """Zero-phase Butterworth low-pass along axis 0 (forward-backward, no lag).

    Args:
        x: (n,) or (n, k) uniformly sampled signal, without NaNs.
        rate_hz: sample rate (Hz).
        cutoff_hz: cut-off (Hz); None or at least 0.45 of the rate returns a copy.
        order: filter order (the effective order is doubled by the two passes).
    """
    a = np.asarray(x, dtype=float)
    if cutoff_hz is None or cutoff_hz >= 0.45 * rate_hz or a.shape[0] < 16:
        return a.copy()
    sos = signal.butter(order, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    padlen = min(a.shape[0] - 1, int(3 * rate_hz / cutoff_hz))
    out: FloatArray = signal.sosfiltfilt(sos, a, axis=0, padtype="odd", padlen=padlen)
    return out


def derivative(x: FloatArray, dt: float) -> FloatArray:
    """Derivative along axis 0: five-point central differences, second order at the ends.

    The five-point stencil errs by about (ω dt)⁴/30: 0.004 % at 15 Hz in 500 Hz data, where
    the three-point one, (ω dt)²/6, is 0.6 % low, enough to bias rotor inertias.
    """
    a = np.asarray(x, dtype=float)
    out: FloatArray = np.gradient(a, dt, axis=0, edge_order=2) if a.shape[0] >= 3 else \
        np.zeros_like(a)
    if a.shape[0] >= 5:
        out[2:-2] = (a[:-4] - 8.0 * a[1:-3] + 8.0 * a[3:-1] - a[4:]) / (12.0 * dt)
    return out


def glitch_mask(x: FloatArray, window: int = 11, threshold: float = 8.0) -> BoolArray:
    """Isolated wild samples (Hampel identifier), per row: True where any column is a glitch.

    A sample is a glitch when it differs from the running median of ``window`` samples by more
    than ``threshold`` robust standard deviations (1.4826·MAD of the differences from the running
    median over the whole column) and by more than a quarter of the running median: fast but
    real changes of a rotor speed stay within that, telemetry errors (6e6 eRPM where 1e5 is
    normal) do not.

    Args:
        x: (n,) or (n, k).
        window: odd running-median length (samples).
        threshold: multiple of the robust standard deviation.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    w = max(3, window | 1)
    med = ndimage.median_filter(a, size=(w, 1), mode="nearest")
    dev = np.abs(a - med)
    mad = 1.4826 * np.median(dev, axis=0)
    floor = 0.25 * np.abs(med)
    bad: BoolArray = np.any(dev > np.maximum(threshold * mad, floor), axis=1)
    return bad


def fill_invalid(x: FloatArray, bad: BoolArray) -> FloatArray:
    """Replace rows where ``bad`` is True by linear interpolation from the good rows."""
    a = np.array(x, dtype=float, copy=True)
    if not np.any(bad):
        return a
    good = ~bad
    if not np.any(good):
        return a
    idx = np.arange(a.shape[0])
    if a.ndim == 1:
        a[bad] = np.interp(idx[bad], idx[good], a[good])
        return a
    for j in range(a.shape[1]):
        a[bad, j] = np.interp(idx[bad], idx[good], a[good, j])
    return a


def dilate(mask: BoolArray, n: int) -> BoolArray:
    """Grow the True regions of a 1-D mask by ``n`` samples on each side."""
    if n <= 0 or not np.any(mask):
        return mask.copy()
    out: BoolArray = ndimage.binary_dilation(mask, structure=np.ones(2 * n + 1, dtype=bool))
    return out


def runs(mask: BoolArray) -> list[tuple[int, int]]:
    """The ``[start, stop)`` index ranges where a 1-D mask is True."""
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return []
    d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def contiguous_holdout(t: FloatArray, usable: BoolArray, fraction: float) -> BoolArray:
    """The held-out block: the last ``fraction`` of the usable time of one log.

    A contiguous block at the end (not random samples), so that validation is not flattered by
    samples correlated with fitted neighbours.

    Returns:
        (n,) True for samples in the held-out block (always within ``usable``).
    """
    out = np.zeros(t.shape[0], dtype=bool)
    if fraction <= 0 or not np.any(usable):
        return out
    idx = np.flatnonzero(usable)
    k = round(idx.size * (1.0 - fraction))
    if k >= idx.size:
        return out
    out[idx[k]:] = True
    return out & usable


def telemetry_smoothing(x: FloatArray, period: int) -> FloatArray:
    """What a telemetry stream ``period`` grid samples apart does to a signal, applied to x
    along axis 0: the mean over its sample period, then linear interpolation between the
    samples (a centred boxcar of ``period`` samples convolved with a triangle of half-width
    ``period``; unit gain). Filtering the other side of an equation with it matches the
    smoothing the telemetry carries (its delay is found separately)."""
    if period <= 1:
        return x
    box = np.ones(period) / period
    k = np.arange(-(period - 1), period)
    tri = (period - np.abs(k)) / period**2
    kernel = np.convolve(box, tri)
    if kernel.size % 2 == 0:
        # an even length has no centre sample: split it between the two (symmetric, no shift)
        kernel = 0.5 * (np.append(kernel, 0.0) + np.insert(kernel, 0, 0.0))
    out: FloatArray = ndimage.convolve1d(np.asarray(x, dtype=float), kernel, axis=0,
                                         mode="nearest")
    return out


def upsampling_factor(x: FloatArray) -> int:
    """How many grid samples each native sample spans, for streams interpolated onto the grid.

    Linear interpolation leaves second differences that vanish between native samples; the
    median spacing of the non-vanishing ones is the factor (1 for a stream at the grid rate).
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    d2 = np.abs(np.diff(a, n=2, axis=0))
    factors = []
    for j in range(a.shape[1]):
        col = d2[:, j]
        scale = float(np.percentile(col, 99)) if col.size else 0.0
        if scale == 0.0:
            continue
        idx = np.flatnonzero(col > 1e-6 * scale)
        if idx.size < 3:
            continue
        factors.append(float(np.median(np.diff(idx))))
    if not factors:
        return 1
    return max(1, round(float(np.median(factors))))


def native_samples(x: FloatArray) -> list[NDArray[np.intp]]:
    """Per column, the grid indices that hold native samples of a stream interpolated linearly
    onto the grid: where the second difference does not vanish, plus both ends (every index
    for a stream at the grid rate)."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    n = a.shape[0]
    out: list[NDArray[np.intp]] = []
    if n < 3:
        return [np.arange(n, dtype=np.intp) for _ in range(a.shape[1])]
    d2 = np.abs(np.diff(a, n=2, axis=0))
    for j in range(a.shape[1]):
        col = d2[:, j]
        scale = float(np.max(np.abs(a[:, j]))) if n else 0.0
        if scale == 0.0:
            out.append(np.array([0, n - 1], dtype=np.intp))
            continue
        inner = np.flatnonzero(col > 1e-9 * scale) + 1
        out.append(np.unique(np.concatenate([[0], inner, [n - 1]])).astype(np.intp))
    return out


def at_native_samples(x: FloatArray, func: Callable[[FloatArray], FloatArray]) -> FloatArray:
    """``func`` (elementwise, e.g. ``c |c|``) evaluated at the native samples of a stream that
    was interpolated linearly onto the grid, and interpolated linearly between them.

    For a stream slower than the grid this is what the nonlinear regressor should be: the
    interpolation of its native values, not the nonlinear function of an interpolated ramp.
    Across a jump of the signal between two native samples, ``func`` of the ramp loses
    ``s(1−s)Δ²`` (for a square) at every grid point of the ramp; between smooth samples both
    agree to the interpolation error. At the grid rate (:func:`upsampling_factor` 1) it is
    ``func(x)``.

    Args:
        x: (n,) or (n, k) the stream on the grid.
        func: elementwise function of an array.

    Returns:
        The same shape as x.
    """
    a = np.asarray(x, dtype=np.float64)
    a2 = a[:, None] if a.ndim == 1 else a
    vals = np.asarray(func(a2), dtype=np.float64)
    if upsampling_factor(a2) == 1:
        # at the grid rate every sample is native (a quantised one may lie on the line of its
        # neighbours by chance)
        same: FloatArray = vals[:, 0] if a.ndim == 1 else vals
        return same
    out = np.empty_like(vals)
    idx = np.arange(a2.shape[0], dtype=np.float64)
    for j, knots in enumerate(native_samples(a2)):
        if knots.size >= a2.shape[0]:
            out[:, j] = vals[:, j]
        else:
            out[:, j] = np.interp(idx, knots.astype(np.float64), vals[knots, j])
    result: FloatArray = out[:, 0] if a.ndim == 1 else out
    return result


def noise_std(x: FloatArray, mask: BoolArray | None = None, upsample: int = 1) -> FloatArray:
    """Standard deviation (k,) of white measurement noise on each column of x (n,) or (n, k).

    From the median absolute second difference of the native samples (every ``upsample``-th
    grid sample): for white noise of variance σ², the second difference has variance 6σ²,
    while a smooth signal contributes little and sparse transients are ignored by the median.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if mask is not None:
        # use the longest stretches where the mask holds
        sel = np.zeros(a.shape[0], dtype=bool)
        for lo, hi in runs(mask):
            if hi - lo > 3 * upsample + 3:
                sel[lo:hi] = True
        parts = [a[lo:hi:upsample] for lo, hi in runs(sel)]
    else:
        parts = [a[::upsample]]
    d2 = [np.diff(p, n=2, axis=0) for p in parts if p.shape[0] > 3]
    if not d2:
        return np.zeros(a.shape[1])
    dd = np.vstack(d2)
    out: FloatArray = 1.4826 * np.median(np.abs(dd - np.median(dd, axis=0)), axis=0) / np.sqrt(6)
    return out


def noise_gain(rate_hz: float, cutoff_hz: float | None, upsample: int = 1,
               differentiate: bool = False) -> float:
    """Grid variance of ``L[e]`` (or ``d/dt L[e]``) per unit variance of white native noise e.

    The operator (linear interpolation from the native rate, zero-phase low-pass, optionally
    the derivative) is applied to one native impulse; by stationarity the mean output variance
    is the sum of the squared impulse response divided by the upsampling factor.
    """
    up = max(1, int(upsample))
    span = int(8 * rate_hz / cutoff_hz) if cutoff_hz else 64
    m = max(64, span // up + 8)
    native = np.zeros(2 * m + 1)
    native[m] = 1.0
    grid = np.interp(np.arange((2 * m) * up + 1) / up, np.arange(2 * m + 1), native)
    resp = lowpass(grid, rate_hz, cutoff_hz)
    if differentiate:
        resp = derivative(resp, 1.0 / rate_hz)
    return float(np.sum(resp**2) / up)
