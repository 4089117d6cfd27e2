"""The estimator run one sample at a time with Python floats: the simulator's reflexes, and the
reference the vectorised estimators are tested against."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wrenchid.errors import ConfigError, DataError
from wrenchid.estimate.filters import METHODS, EstimatorGains, first_order_coefficients
from wrenchid.frames import GRAVITY

if TYPE_CHECKING:
    from wrenchid.vehicle import Vehicle


__all__ = [
    "StreamingEstimator",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def _floats(v: Any, n: int, name: str) -> list[float]:
    out = v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]
    if len(out) != n:
        raise DataError(f"StreamingEstimator.step: {name}: expected {n} values, got {len(out)}")
    return [float(x) for x in out]


class StreamingEstimator:
    """The estimator run one sample at a time, for online use (the simulator's reflexes).

    Same recursions and coefficients as :func:`estimate`; the two agree to rounding. A step
    costs a few microseconds (plain Python floats).

    Args:
        vehicle: mass, inertia and CoG.
        gains: K_I,f and K_I,m.
        dt: sample interval (s).
        method: ``hybrid`` (default), ``momentum`` or ``acceleration``.
    """

    def __init__(self, vehicle: Vehicle, gains: EstimatorGains, dt: float,
                 method: str = "hybrid") -> None:
        if method not in METHODS:
            raise ConfigError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt: expected a positive sample interval (s), got {dt!r}")
        self.vehicle = vehicle
        self.gains = gains
        self.dt = float(dt)
        self.method = method
        self._mass = float(vehicle.mass)
        self._inertia = [[float(x) for x in row] for row in np.asarray(vehicle.inertia)]
        mgc = self._mass * GRAVITY * np.asarray(vehicle.cog, dtype=float)
        self._mg_cog = [float(x) for x in mgc]
        af, cf, b1f, b0f = first_order_coefficients(gains.k_force, self.dt)
        am, cm, b1m, b0m = first_order_coefficients(gains.k_torque, self.dt)
        self._cf = [af.tolist(), cf.tolist(), b1f.tolist(), b0f.tolist()]
        self._cm = [am.tolist(), cm.tolist(), b1m.tolist(), b0m.tolist()]
        self.reset()

    def reset(self) -> None:
        """Restart from rest: zero estimate, no previous sample."""
        self._k = 0
        self._xf = [0.0, 0.0, 0.0]
        self._xm = [0.0, 0.0, 0.0]
        self._uf = [0.0, 0.0, 0.0]
        self._um = [0.0, 0.0, 0.0]
        self._pf = [0.0, 0.0, 0.0]
        self._pm = [0.0, 0.0, 0.0]
        self._gyro = [0.0, 0.0, 0.0]

    def _torque_row(self, w: tuple[float, float, float], m: tuple[float, float, float],
                    g: tuple[float, float, float], first: bool) -> None:
        """The torque estimate: momentum observer (10) for ``hybrid`` and ``momentum``, the
        filtered algebraic torque (14) for ``acceleration``."""
        ox, oy, oz = w
        gx, gy, gz = g
        i_ = self._inertia
        px = i_[0][0] * ox + i_[0][1] * oy + i_[0][2] * oz
        py = i_[1][0] * ox + i_[1][1] * oy + i_[1][2] * oz
        pz = i_[2][0] * ox + i_[2][1] * oy + i_[2][2] * oz
        wm = [m[0] + (py * oz - pz * oy), m[1] + (pz * ox - px * oz), m[2] + (px * oy - py * ox)]
        cx, cy, cz = self._mg_cog
        if cx != 0.0 or cy != 0.0 or cz != 0.0:
            wm[0] += cy * gz - cz * gy
            wm[1] += cz * gx - cx * gz
            wm[2] += cx * gy - cy * gx
        a_m, c_m, b1m, b0m = self._cm
        if self.method == "acceleration":
            if first:
                dx = dy = dz = 0.0
            else:
                dx = (ox - self._gyro[0]) / self.dt
                dy = (oy - self._gyro[1]) / self.dt
                dz = (oz - self._gyro[2]) / self.dt
            um = [i_[0][0] * dx + i_[0][1] * dy + i_[0][2] * dz - wm[0],
                  i_[1][0] * dx + i_[1][1] * dy + i_[1][2] * dz - wm[1],
                  i_[2][0] * dx + i_[2][1] * dy + i_[2][2] * dz - wm[2]]
            if not first:
                self._xm = [a_m[j] * self._xm[j] + (b1m[j] * um[j] + b0m[j] * self._um[j])
                            for j in range(3)]
            self._um = um
        else:
            pm = [px, py, pz]
            if not first:
                self._xm = [a_m[j] * self._xm[j] + (c_m[j] * (pm[j] - self._pm[j])
                                                    - (b1m[j] * wm[j] + b0m[j] * self._um[j]))
                            for j in range(3)]
            self._um = wm
            self._pm = pm
        self._gyro = [ox, oy, oz]

    def _momentum_force_row(self, v: list[float], q: tuple[float, float, float, float],
                            g: tuple[float, float, float], w: tuple[float, float, float],
                            f: tuple[float, float, float], first: bool) -> None:
        """The force estimate of the momentum observer (10), momentum taken in the body."""
        vx, vy, vz = v
        qw, sx, sy, sz = q[0], -q[1], -q[2], -q[3]  # Rᵀ v with the conjugate quaternion
        tx = 2.0 * (sy * vz - sz * vy)
        ty = 2.0 * (sz * vx - sx * vz)
        tz = 2.0 * (sx * vy - sy * vx)
        mass = self._mass
        pf = [mass * (vx + qw * tx + (sy * tz - sz * ty)),
              mass * (vy + qw * ty + (sz * tx - sx * tz)),
              mass * (vz + qw * tz + (sx * ty - sy * tx))]
        ox, oy, oz = w
        mg = mass * GRAVITY
        wf = [mg * g[0] + f[0] - (oy * pf[2] - oz * pf[1]),
              mg * g[1] + f[1] - (oz * pf[0] - ox * pf[2]),
              mg * g[2] + f[2] - (ox * pf[1] - oy * pf[0])]
        if not first:
            a_f, c_f, b1f, b0f = self._cf
            self._xf = [a_f[j] * self._xf[j] + (c_f[j] * (pf[j] - self._pf[j])
                                                - (b1f[j] * wf[j] + b0f[j] * self._uf[j]))
                        for j in range(3)]
        self._uf = wf
        self._pf = pf

    @property
    def force(self) -> FloatArray:
        """(3,) the latest f̂_e (N, body FRD)."""
        return np.array(self._xf)

    @property
    def torque(self) -> FloatArray:
        """(3,) the latest m̂_e (N·m, body FRD)."""
        return np.array(self._xm)

    def step(
        self,
        accel: ArrayLike,
        gyro: ArrayLike,
        attitude_q: ArrayLike,
        tau: ArrayLike,
        velocity_world: ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Advance by one sample.

        Args:
            accel: (3,) specific force a (m/s², body FRD).
            gyro: (3,) angular velocity ω (rad/s, body FRD).
            attitude_q: (4,) quaternion (w, x, y, z), body FRD to world NED.
            tau: (6,) control wrench [f; m] (N, N·m, body FRD) from the caller's torque model.
            velocity_world: (3,) ṙ (m/s, world NED); required by ``momentum``.

        Returns:
            ``(f_e_hat (3,), m_e_hat (3,))`` (N, N·m, body FRD).
        """
        ax, ay, az = _floats(accel, 3, "accel")
        ox, oy, oz = _floats(gyro, 3, "gyro")
        qw, qx, qy, qz = _floats(attitude_q, 4, "attitude_q")
        fx, fy, fz, mx, my, mz = _floats(tau, 6, "tau")
        nq = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        q = (qw / nq, qx / nq, qy / nq, qz / nq)
        # Rᵀ e3, the gravity direction in the body
        g = (2.0 * (q[1] * q[3] - q[0] * q[2]), 2.0 * (q[2] * q[3] + q[0] * q[1]),
             1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]))
        first = self._k == 0
        self._torque_row((ox, oy, oz), (mx, my, mz), g, first)
        if self.method == "momentum":
            if velocity_world is None:
                raise ConfigError("StreamingEstimator(method='momentum').step: expected "
                                  "velocity_world (m/s, world NED), got None")
            v = _floats(velocity_world, 3, "velocity_world")
            self._momentum_force_row(v, q, g, (ox, oy, oz), (fx, fy, fz), first)
        else:
            uf = [self._mass * ax - fx, self._mass * ay - fy, self._mass * az - fz]
            if not first:
                a_f, _, b1f, b0f = self._cf
                self._xf = [a_f[j] * self._xf[j] + (b1f[j] * uf[j] + b0f[j] * self._uf[j])
                            for j in range(3)]
            self._uf = uf
        self._k += 1
        return np.array(self._xf), np.array(self._xm)
