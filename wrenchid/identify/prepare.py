"""Stage 1 of every identification mode: the options checked and each log made ready.

An identification runs the same stages whatever the mode::

    prepare (this module)  →  design (the mode's regressors)  →  fit (regression)
        →  validate (held-out quality)  →  provenance (what data, which options)

Preparing a log means: screening its samples (invalid stream samples, isolated telemetry
glitches), bridging the screened samples by interpolation, the zero-phase low-pass of both
sides of every equation (:mod:`wrenchid.identify.signals`), keeping clear of the filter's end
effects and of every screened sample, the held-out block at the end of the usable time, the
decimated grid the regressions use, and the rotor telemetry read with a delay
(:class:`Telemetry`), with the search for that delay (:func:`search_delay`). The modes add what
only they need: the sensor bias of the stand, the free-flight samples of a flight, the sign
conventions of a thrust stand.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wrenchid.align import Flight
from wrenchid.errors import ConfigError
from wrenchid.identify.signals import best_shift, derivative, dilate, lowpass

__all__ = [
    "LOG_GAP",
    "Screen",
    "Telemetry",
    "at_search_limit",
    "check_choice",
    "check_cutoff",
    "check_holdout",
    "check_logs",
    "check_pattern",
    "clear_of",
    "decimation",
    "edge_samples",
    "sample_offsets",
    "screen",
    "search_delay",
    "smoothed_speeds",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IndexArray = NDArray[np.intp]

LOG_GAP = 10_000
"""Gap (samples) between the global sample indices of consecutive logs, so that no time block
of the batch-means standard errors joins the end of one log to the start of the next."""


# -- options --------------------------------------------------------------------------------

def check_holdout(holdout: float) -> None:
    """ConfigError unless ``holdout`` is a fraction in [0, 0.9)."""
    if not (0.0 <= holdout < 0.9) or not math.isfinite(holdout):
        raise ConfigError(f"`holdout`: expected a fraction in [0, 0.9), got {holdout}",
                          param="holdout")


def check_cutoff(cutoff_hz: float | None) -> None:
    """ConfigError unless ``cutoff_hz`` is None or a positive finite frequency (Hz)."""
    if cutoff_hz is not None and not (0 < cutoff_hz < math.inf):
        raise ConfigError(f"`cutoff_hz`: expected a positive frequency (Hz), got {cutoff_hz}",
                          param="cutoff_hz")


def check_choice(param: str, value: object, allowed: Sequence[str]) -> None:
    """ConfigError naming ``param`` unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ConfigError(f"`{param}`: expected one of {', '.join(allowed)}, got {value!r}",
                          param=param)


def check_pattern(param: str, pattern: str | None) -> re.Pattern[str] | None:
    """The compiled regular expression ``pattern`` (None for none); ConfigError naming
    ``param`` when it does not compile."""
    if not pattern:
        return None
    try:
        return re.compile(pattern)
    except re.error as err:
        raise ConfigError(f"`{param}`: not a regular expression ({err})", param=param) from None


def check_logs(flights: Sequence[Flight], mode: str) -> None:
    """ConfigError when a mode is given no log."""
    if not flights:
        raise ConfigError(f"{mode}: expected at least one log, got none")


def sample_offsets(flights: Sequence[Flight]) -> list[int]:
    """The global index of each log's first sample (consecutive logs :data:`LOG_GAP` apart)."""
    out = []
    sample0 = 0
    for fl in flights:
        out.append(sample0)
        sample0 += len(fl) + LOG_GAP
    return out


# -- samples --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Screen:
    """Which samples of a log may be used at all.

    Attributes:
        valid: (n,) every needed stream has a finite sample.
        bad: (n,) invalid, or a telemetry glitch: bridged by interpolation and kept out of
            the fits with a margin.
        excluded: counts by reason: ``invalid``, and ``glitch`` among the valid samples.
    """

    valid: BoolArray
    bad: BoolArray
    excluded: dict[str, int]


def screen(flight: Flight, streams: Sequence[str], glitch: BoolArray,
           finite: Sequence[FloatArray] = ()) -> Screen:
    """The valid samples of ``streams`` (and of the arrays ``finite``, (n, k) each), and the bad
    ones: invalid or ``glitch``."""
    valid = flight.valid_all(list(streams))
    for a in finite:
        valid &= np.all(np.isfinite(a), axis=1)
    bad = ~valid | glitch
    return Screen(valid=valid, bad=bad, excluded={
        "invalid": int(np.count_nonzero(~valid)),
        "glitch": int(np.count_nonzero(glitch & valid))})


def edge_samples(rate_hz: float, cutoff_hz: float) -> int:
    """How far (samples) the zero-phase low-pass spreads a sample: about two periods of the
    cut-off, at least 2."""
    return max(math.ceil(2.0 * rate_hz / cutoff_hz), 2)


def clear_of(bad: BoolArray, edge: int) -> BoolArray:
    """(n,) True within ``edge`` samples of a bad sample or of either end of the log: the
    samples the smoothing has contaminated."""
    near = dilate(bad, edge)
    near[:edge] = True
    near[-edge:] = True
    return near


def decimation(n: int, rate_hz: float, cutoff_hz: float) -> tuple[int, IndexArray]:
    """The step and the grid samples the regressions keep: about five per period of the
    cut-off (every sample when the grid is slower)."""
    step = max(1, int(rate_hz // (5.0 * cutoff_hz)))
    return step, np.arange(0, n, step, dtype=np.intp)


def smoothed_speeds(speed: FloatArray, rate_hz: float, cutoff_hz: float,
                    dt: float) -> dict[str, FloatArray]:
    """The rotor regressors at the full grid rate: ``w`` the low-passed speeds ω, ``w2`` the
    low-passed ω² (the filter of the squares, as both sides are filtered alike) and ``wdot``
    the derivative of ``w`` (each (n, N))."""
    w = lowpass(speed, rate_hz, cutoff_hz)
    return {"w": w, "w2": lowpass(speed**2, rate_hz, cutoff_hz), "wdot": derivative(w, dt)}


# -- telemetry delay ------------------------------------------------------------------------

@dataclass(frozen=True)
class Telemetry:
    """Telemetry signals smoothed at the full grid rate, read at the regression samples.

    Attributes:
        t: (n,) the full grid (s).
        sel: the grid samples the regressions keep.
        full: (n, k) signals by name.
    """

    t: FloatArray
    sel: IndexArray
    full: dict[str, FloatArray]

    def at(self, name: str, delay: float) -> FloatArray:
        """Signal ``name`` at the kept samples as if stamped ``delay`` s earlier.

        Telemetry logged late by δ shows at time t what happened at t − δ, so the value that
        belongs to t is the logged one at t + δ. The low-pass and the derivative are linear and
        time-invariant, so shifting the filtered signals is filtering the shifted telemetry
        (away from the ends, which are not fitted).
        """
        x = self.full[name]
        if delay == 0.0:
            return x[self.sel]
        ts = self.t[self.sel] + delay
        out = np.empty((ts.size, x.shape[1]))
        for j in range(x.shape[1]):
            out[:, j] = np.interp(ts, self.t, x[:, j])
        return out


def search_delay(cost: Callable[[float], float], max_delay: float, dt: float) -> float:
    """The delay in [−max_delay, max_delay] (s) that minimises ``cost``: a grid at most two
    samples (``dt``) or a tenth of the range apart, refined to a twentieth of a sample."""
    return best_shift(cost, max_delay, max(2.0 * dt, max_delay / 10.0), 0.05 * dt)


def at_search_limit(delay: float, max_delay: float, dt: float) -> bool:
    """Whether a :func:`search_delay` result lies at an end of its range (within the
    refinement's tolerance): the true delay may lie beyond."""
    return abs(delay) >= max_delay - 0.05 * dt
