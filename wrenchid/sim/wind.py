"""Wind: a constant mean wind, seeded turbulence and discrete gusts.

The wind velocity v_w(t) (m/s, world NED) is the sum of

* a constant mean wind,
* turbulence: per world axis a first-order Gauss–Markov process (the Dryden spectrum's
  low-order form) with standard deviation σ_i and correlation time T_i, discretised exactly,
  ``x[k+1] = a x[k] + σ √(1 − a²) w[k]`` with ``a = exp(−Δt / T)``, started in its stationary
  distribution, drawn from a seeded generator,
* discrete gusts with the standard "1 − cos" shape: ``v = A (1 − cos(2π (t − t0) / d)) / 2`` for
  t0 <= t <= t0 + d.

The aerodynamic wrench is the paper's τ_d = D(v_r) v_r on the relative airspeed v_r = v − v_w,
with the vehicle's linear per-body-axis drag D (``Vehicle.drag``), acting at the body origin:
``f_d = −D ⊙ Rᵀ (v − v_w)``. It is evaluated inside the physics kernel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from wrenchid.errors import ConfigError

__all__ = ["Gust", "WindModel"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Gust:
    """A discrete "1 − cos" gust.

    Attributes:
        t_start: start (s).
        duration: length d (s).
        amplitude: (3,) peak wind velocity added (m/s, NED).
    """

    t_start: float
    duration: float
    amplitude: FloatArray

    def velocity(self, t: FloatArray) -> FloatArray:
        """(n, 3) gust velocity at times t (s)."""
        s = (t - self.t_start) / self.duration
        shape = np.where((s >= 0.0) & (s <= 1.0), 0.5 * (1.0 - np.cos(2.0 * math.pi * s)), 0.0)
        out: FloatArray = shape[:, None] * np.asarray(self.amplitude, dtype=float)[None, :]
        return out


@dataclass(frozen=True)
class WindModel:
    """Mean wind, turbulence and gusts.

    Attributes:
        mean: (3,) constant wind velocity (m/s, NED).
        turbulence: (3,) standard deviation σ of the turbulence per world axis (m/s).
        correlation_time: (3,) correlation time T per axis (s).
        gusts: discrete gusts.
    """

    mean: FloatArray = field(default_factory=lambda: np.zeros(3))
    turbulence: FloatArray = field(default_factory=lambda: np.zeros(3))
    correlation_time: FloatArray = field(default_factory=lambda: np.ones(3))
    gusts: tuple[Gust, ...] = ()

    @classmethod
    def make(
        cls,
        mean: ArrayLike = (0.0, 0.0, 0.0),
        turbulence: ArrayLike = (0.0, 0.0, 0.0),
        correlation_time: ArrayLike = (1.0, 1.0, 1.0),
        gusts: Sequence[Gust] = (),
    ) -> WindModel:
        """Validated constructor (arrays of 3, positive correlation times)."""
        m = np.asarray(mean, dtype=float).reshape(3)
        s = np.asarray(turbulence, dtype=float).reshape(3)
        tc = np.asarray(correlation_time, dtype=float).reshape(3)
        if np.any(s < 0):
            raise ConfigError(f"wind turbulence: expected σ >= 0 (m/s), got {s.tolist()}")
        if np.any(tc <= 0):
            raise ConfigError(f"wind correlation time: expected > 0 (s), got {tc.tolist()}")
        return cls(m, s, tc, tuple(gusts))

    @property
    def calm(self) -> bool:
        """True when there is no wind at all."""
        return not (np.any(self.mean) or np.any(self.turbulence) or self.gusts)

    def sample(self, n: int, dt: float, rng: np.random.Generator) -> FloatArray:
        """Wind velocity (n, 3) (m/s, NED) at t = k·dt, k = 0..n−1, drawn from ``rng``."""
        t: FloatArray = np.arange(n, dtype=np.float64) * dt
        out: FloatArray = np.tile(np.asarray(self.mean, dtype=float), (n, 1))
        if np.any(self.turbulence > 0):
            a = np.exp(-dt / np.asarray(self.correlation_time, dtype=float))
            w = rng.standard_normal((n, 3))
            scale = self.turbulence * np.sqrt(1.0 - a * a)
            x = np.empty((n, 3))
            x[0] = self.turbulence * w[0]
            # the recursion is a first-order IIR filter; scipy.signal.lfilter runs it in C
            for i in range(3):
                drive = scale[i] * w[1:, i]
                zi = np.array([a[i] * x[0, i]])
                x[1:, i] = lfilter([1.0], [1.0, -a[i]], drive, zi=zi)[0]
            out += x
        for g in self.gusts:
            out += g.velocity(t)
        return out
