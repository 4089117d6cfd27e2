"""Noise statistics that what is to be detected cannot corrupt, and the automatic thresholds.

A spread pooled over the whole flight counts a load carried for half of it, a long contact or
the drag of a fast leg as noise: a 1 N load attached at hover raises a pooled f_k fivefold and
then hides itself under it. The statistics here are *local*: the signal is cut into windows of
``noise_window`` seconds; in each, the level is the window's median (a piecewise-constant
level) and the spread is 1.4826 × the median absolute deviation about it; the noise spread of
the flight is the **median of the window spreads**, and the free-flight level of ‖f̂_e‖ is
the **25 % quantile of the window levels**. A step, an impact or a gust affects the few windows
it falls in, and a load held for most of the flight only raises levels above the quantile; a
level that is constant within each window (a load, a steady wind) adds nothing to a spread.

Only windows with at least half their samples in free flight (``mask``) count, and of those only
the free samples. A long log is not read whole: at most :data:`STAT_SAMPLES` samples, in whole
windows evenly spread over the flight. With fewer than :data:`MIN_WINDOWS` usable windows (a
very short flight) the pooled robust spread of the free samples is used instead.

Thresholds left unset (:func:`thresholds`): f_c,i = k_σ σ_i with σ_i the windowed spread of
the high-pass force hp_i, and f_k = level + k_σ σ_f with the level that of ‖f̂_e‖ and σ_f the
largest windowed spread of the components f̂_e,i (noise along the bias raises ‖f̂_e‖ by as much;
the spread of the norm itself changes with the force it sits on, a load's for instance). Each
is at least ``floor_fraction`` (f_c) or twice that (f_k) of the weight when the mass is known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.detect.config import THRESHOLD_AUTOMATIC, THRESHOLD_GIVEN, DetectorConfig

__all__ = [
    "LEVEL_QUANTILE",
    "MAD_TO_SIGMA",
    "MIN_WINDOWS",
    "STAT_SAMPLES",
    "Thresholds",
    "WindowStats",
    "robust_sigma",
    "thresholds",
    "window_stats",
    "window_values",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MAD_TO_SIGMA = 1.482602218505602
"""σ of a normal distribution per median absolute deviation."""
STAT_SAMPLES = 200_000
"""Most samples the statistics of one signal read (neighbours are correlated through the
estimator anyway): 200 whole 1-s windows at 1 kHz."""
MIN_WINDOWS = 3
"""Fewest usable windows for the windowed statistics; below it the pooled spread is used."""
LEVEL_QUANTILE = 0.25
"""Quantile of the window levels taken as the free-flight level."""


@dataclass(frozen=True)
class WindowStats:
    """Local statistics of one signal.

    Attributes:
        sigma: noise spread (units of the signal): the median of the window spreads.
        level: free-flight level: the :data:`LEVEL_QUANTILE` quantile of the window medians.
        windows: number of windows used (0: pooled statistics of the free samples instead).
    """

    sigma: float
    level: float
    windows: int


def robust_sigma(x: FloatArray) -> float:
    """1.4826 × the median absolute deviation of ``x`` (0 for no samples)."""
    if x.size == 0:
        return 0.0
    return float(MAD_TO_SIGMA * np.median(np.abs(x - np.median(x))))


def window_values(x: FloatArray, mask: BoolArray | None, window_n: int
                  ) -> tuple[FloatArray, FloatArray]:
    """``(levels, spreads)`` of the usable windows of ``x`` (see the module docstring): each
    window's median and 1.4826 × its median absolute deviation about it.

    Args:
        x: (n,) signal.
        mask: (n,) samples that may be used (free flight), or None for all.
        window_n: window length (samples), at least 2.
    """
    n = x.shape[0]
    w = max(2, int(window_n))
    ok = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    k = n // w
    if not k:
        return np.zeros(0), np.zeros(0)
    good = ok[: k * w].reshape(k, w)
    usable = np.flatnonzero(good.sum(axis=1) >= (w + 1) // 2)
    usable = usable[:: max(1, math.ceil(usable.size * w / STAT_SAMPLES))]
    spreads = np.empty(usable.size)
    levels = np.empty(usable.size)
    for i, j in enumerate(usable.tolist()):
        seg = x[j * w:(j + 1) * w][ok[j * w:(j + 1) * w]]
        med = float(np.median(seg))
        levels[i] = med
        spreads[i] = MAD_TO_SIGMA * float(np.median(np.abs(seg - med)))
    return levels, spreads


def window_stats(x: FloatArray, mask: BoolArray | None, window_n: int) -> WindowStats:
    """:class:`WindowStats` of ``x`` (n,) over the samples where ``mask`` is True.

    Args:
        x: (n,) signal.
        mask: (n,) samples that may be used (free flight), or None for all.
        window_n: window length (samples), at least 2.
    """
    levels, spreads = window_values(x, mask, window_n)
    if levels.size < MIN_WINDOWS:
        return _pooled(x, np.ones(x.shape[0], dtype=bool) if mask is None
                       else np.asarray(mask, dtype=bool))
    return WindowStats(float(np.median(spreads)), float(np.quantile(levels, LEVEL_QUANTILE)),
                       int(levels.size))


def _pooled(x: FloatArray, ok: BoolArray) -> WindowStats:
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return WindowStats(0.0, 0.0, 0)
    y = x[idx[:: max(1, -(-idx.size // STAT_SAMPLES))]]
    return WindowStats(robust_sigma(y), float(np.median(y)), 0)


@dataclass(frozen=True)
class Thresholds:
    """The thresholds a detection uses and the flight's noise statistics.

    Attributes:
        f_c: (3,) CD thresholds (N).
        f_k: CD0 threshold (N).
        sigma_hp: (3,) windowed noise spread of hp per axis (N).
        level_norm: free-flight level of ‖f̂_e‖ (N).
        sigma_norm: the largest windowed noise spread of the components of f̂_e (N).
        windows: windows the statistics came from (0: pooled, a short flight).
        sources: ``{"f_c": ..., "f_k": ...}``: given, or automatic from this flight.
    """

    f_c: FloatArray
    f_k: float
    sigma_hp: FloatArray
    level_norm: float
    sigma_norm: float
    windows: int
    sources: dict[str, str]

    def noise(self) -> dict[str, Any]:
        """The statistics as a JSON-ready mapping."""
        return {"sigma_hp": self.sigma_hp.tolist(), "level_norm": self.level_norm,
                "sigma_norm": self.sigma_norm, "windows": self.windows}


def thresholds(cfg: DetectorConfig, force: FloatArray, hp: FloatArray, norm: FloatArray,
               quiet: BoolArray, dt: float, weight: float | None) -> Thresholds:
    """The thresholds of ``cfg``, the unset ones from the windowed noise of the quiet samples.

    Args:
        cfg: the settings (explicit f_c, f_k are kept).
        force: (n, 3) f̂_e (N).
        hp: (n, 3) high-pass force (N).
        norm: (n,) ‖f̂_e‖ (N).
        quiet: (n,) free-flight samples the statistics may use.
        dt: sample interval (s).
        weight: 𝓜g (N) for the floors, or None.
    """
    window_n = max(20, round(cfg.noise_window / dt))
    stats_hp = [window_stats(hp[:, j], quiet, window_n) for j in range(3)]
    sigma = np.array([s.sigma for s in stats_hp])
    stats_norm = window_stats(norm, quiet, window_n)
    stats_f = [window_stats(force[:, j], quiet, window_n) for j in range(3)]
    sigma_f = max(st.sigma for st in stats_f)
    sources = {}
    if cfg.f_c is not None:
        f_c = np.array(cfg.f_c, dtype=float)
        sources["f_c"] = THRESHOLD_GIVEN
    else:
        f_c = cfg.k_sigma * sigma
        if weight is not None:
            f_c = np.maximum(f_c, cfg.floor_fraction * weight)
        f_c = np.maximum(f_c, 1e-6)
        sources["f_c"] = THRESHOLD_AUTOMATIC
    if cfg.f_k is not None:
        f_k = float(cfg.f_k)
        sources["f_k"] = THRESHOLD_GIVEN
    else:
        f_k = stats_norm.level + cfg.k_sigma * sigma_f
        if weight is not None:
            f_k = max(f_k, 2.0 * cfg.floor_fraction * weight)
        f_k = max(f_k, 1e-6)
        sources["f_k"] = THRESHOLD_AUTOMATIC
    return Thresholds(f_c, f_k, sigma, stats_norm.level, sigma_f,
                      min(s.windows for s in (*stats_hp, stats_norm)), sources)
