"""The per-sample detector signals: the high-pass H(f̂_e), CD (40), CD0 (41) and contact.

:class:`StreamingDetector` produces them one sample at a time (the simulator's reflexes);
:func:`detector_signals` produces the same values vectorised (:func:`scipy.signal.lfilter`, the
same coefficients and initial state), in cache-sized blocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy  # its submodules load on first use: readers of results never pay for them
from numpy.typing import ArrayLike, NDArray

from wrenchid.detect.config import DetectorConfig
from wrenchid.errors import ConfigError, DataError

__all__ = ["DetectorSample", "StreamingDetector", "detector_signals", "highpass_norm",
           "over", "threshold_flags"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True, eq=False)
class DetectorSample:
    """The detector output at one sample.

    Attributes:
        hp: (3,) high-pass-filtered force H(f̂_e) (N, body FRD).
        cd: CD of (40).
        cd0: CD0 of (41).
        contact: ‖f̂_e‖ ≥ f_k for at least T_k.
    """

    hp: FloatArray
    cd: bool
    cd0: bool
    contact: bool


class StreamingDetector:
    """The detector run one sample at a time; the same signals as :func:`detector_signals`.

    Args:
        config: settings with explicit ``f_c`` and ``f_k`` (see :meth:`DetectorConfig.for_vehicle`).
        dt: sample interval (s).
    """

    def __init__(self, config: DetectorConfig, dt: float) -> None:
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"`dt`: expected a positive sample interval (s), got {dt!r}",
                              param="dt")
        if config.f_c is None or config.f_k is None:
            raise ConfigError(
                "StreamingDetector: expected explicit thresholds f_c and f_k (N), got none; use "
                "DetectorConfig.for_vehicle(vehicle) or give f_c= and f_k="
            )
        self.config = config
        self.dt = float(dt)
        b, a = config.highpass_coefficients(self.dt)
        self._b = b.tolist()
        self._a = a.tolist()
        assert isinstance(config.f_c, tuple)
        self._fc = [float(x) for x in config.f_c]
        self._fk = float(config.f_k)
        self._nk = config.contact_samples(self.dt)
        self.reset()

    def reset(self) -> None:
        """Filter at rest, contact timer cleared."""
        n = len(self._a) - 1
        self._z = [[0.0] * n for _ in range(3)]
        self._count = 0

    def step(self, f_e_hat: ArrayLike) -> DetectorSample:
        """Advance by one sample of the estimated force (3,) (N, body FRD)."""
        f = [float(x) for x in np.asarray(f_e_hat, dtype=float).reshape(-1).tolist()] \
            if not isinstance(f_e_hat, list | tuple) else [float(x) for x in f_e_hat]
        if len(f) != 3:
            raise DataError(f"StreamingDetector.step: expected 3 force components, got {len(f)}")
        b, a = self._b, self._a
        n = len(a) - 1
        hp = [0.0, 0.0, 0.0]
        cd = False
        for i in range(3):
            x = f[i]
            z = self._z[i]
            y = b[0] * x + z[0]
            for j in range(n - 1):
                z[j] = b[j + 1] * x + z[j + 1] - a[j + 1] * y
            z[n - 1] = b[n] * x - a[n] * y
            hp[i] = y
            if abs(y) > self._fc[i]:
                cd = True
        norm = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        cd0 = norm >= self._fk
        self._count = self._count + 1 if cd0 else 0
        return DetectorSample(np.array(hp), cd, cd0, self._count >= self._nk)


def detector_signals(
    force: FloatArray, dt: float, config: DetectorConfig, f_c: FloatArray, f_k: float
) -> tuple[FloatArray, BoolArray, BoolArray, BoolArray, FloatArray]:
    """The per-sample signals of :class:`StreamingDetector`, vectorised.

    Args:
        force: (n, 3) f̂_e (N).
        dt: sample interval (s).
        config: filter settings and T_k.
        f_c: (3,) thresholds (N).
        f_k: threshold (N).

    Returns:
        ``(hp (n, 3), cd, cd0, contact, norm (n,))``.
    """
    hp, norm = highpass_norm(force, dt, config)
    cd, cd0, contact = threshold_flags(hp, norm, f_c, f_k, config.contact_samples(dt))
    return hp, cd, cd0, contact, norm


_BLOCK = 1 << 15  # samples per block: temporaries stay in cache and out of fresh memory


def _columns(x: FloatArray) -> list[FloatArray]:
    """The three columns of an (n, 3) array (contiguous when ``x`` is column-major)."""
    return [x[:, j] for j in range(x.shape[1])]


def highpass_norm(force: FloatArray, dt: float, config: DetectorConfig
                  ) -> tuple[FloatArray, FloatArray]:
    """(n, 3) H(f) from rest (column-major) and (n,) ‖f‖, block by block."""
    b, a = config.highpass_coefficients(dt)
    n = force.shape[0]
    hp = np.empty((3, n))
    norm = np.empty(n)
    zi = [np.zeros(len(a) - 1) for _ in range(3)]
    for lo in range(0, n, _BLOCK):
        hi = min(n, lo + _BLOCK)
        blk = force[lo:hi]
        for j in range(3):
            hp[j, lo:hi], zi[j] = scipy.signal.lfilter(b, a, blk[:, j], zi=zi[j])
        out = norm[lo:hi]
        np.multiply(blk[:, 0], blk[:, 0], out=out)
        out += blk[:, 1] * blk[:, 1]
        out += blk[:, 2] * blk[:, 2]
        np.sqrt(out, out=out)
    return hp.T, norm


def threshold_flags(hp: FloatArray, norm: FloatArray, f_c: FloatArray, f_k: float, k: int
                    ) -> tuple[BoolArray, BoolArray, BoolArray]:
    """CD (some |hp_i| > f_c,i), CD0 (‖f‖ ≥ f_k) and contact (CD0 for the last k samples)."""
    n = norm.shape[0]
    cd = np.empty(n, dtype=bool)
    cd0 = np.empty(n, dtype=bool)
    contact = np.empty(n, dtype=bool)
    last_false = -1  # index of the last sample with CD0 false, carried between blocks
    for lo in range(0, n, _BLOCK):
        hi = min(n, lo + _BLOCK)
        c = cd[lo:hi]
        np.greater(np.abs(hp[lo:hi, 0]), f_c[0], out=c)
        for j in (1, 2):
            c |= np.abs(hp[lo:hi, j]) > f_c[j]
        c0 = cd0[lo:hi]
        np.greater_equal(norm[lo:hi], f_k, out=c0)
        idx = np.arange(lo, hi)
        lf = np.where(c0, -1, idx)
        np.maximum.accumulate(lf, out=lf)
        np.maximum(lf, last_false, out=lf)
        np.greater_equal(idx - lf, k, out=contact[lo:hi])
        last_false = int(lf[-1])
    return cd, cd0, contact


def over(x: FloatArray, limit: FloatArray) -> BoolArray:
    """(n,) whether some column has |x_j| > limit_j."""
    cols = _columns(x)
    out: BoolArray = np.abs(cols[0]) > limit[0]
    for j in range(1, len(cols)):
        out |= np.abs(cols[j]) > limit[j]
    return out

