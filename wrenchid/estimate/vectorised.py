"""The vectorised estimators (momentum, acceleration, hybrid) over a whole flight, with
:func:`scipy.signal.lfilter`, and their result :class:`WrenchEstimate`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy  # its submodules load on first use: readers of results never pay for them
from numpy.typing import NDArray

from wrenchid.errors import ConfigError, StreamMissing
from wrenchid.estimate.filters import _CHUNK, METHODS, EstimatorGains, first_order_coefficients
from wrenchid.estimate.inputs import EstimatorInput, _grid_dt, estimator_input
from wrenchid.frames import GRAVITY

if TYPE_CHECKING:
    from wrenchid.align import Flight
    from wrenchid.vehicle import Vehicle


__all__ = [
    "ChunkedEstimator",
    "WrenchEstimate",
    "estimate",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class WrenchEstimate:
    """The estimated external wrench on the flight's grid.

    Attributes:
        t: (n,) time (s) from the start of the log.
        force: (n, 3) f̂_e (N, body FRD).
        torque: (n, 3) m̂_e (N·m, body FRD, about the body origin).
        method: ``hybrid``, ``momentum`` or ``acceleration``.
        gains: the gains used.
        torque_model: how the control torque was obtained (``speed``, ``speed-accel``,
            ``current``, or ``given`` when τ was supplied directly).
        t0_ns: absolute stamp (ns) of t = 0.
    """

    t: FloatArray
    force: FloatArray
    torque: FloatArray
    method: str
    gains: EstimatorGains
    torque_model: str = "given"
    t0_ns: int = 0

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def dt(self) -> float:
        """Grid interval (s)."""
        return _grid_dt(self.t)

    @property
    def t_ns(self) -> NDArray[np.int64]:
        """(n,) absolute stamps (ns)."""
        return self.t0_ns + np.round(self.t * 1e9).astype(np.int64)

    def to_pandas(self) -> Any:
        """A DataFrame with columns ``t, t_ns, fe_x, fe_y, fe_z, me_x, me_y, me_z``."""
        import pandas as pd

        cols: dict[str, Any] = {"t": self.t, "t_ns": self.t_ns}
        for j, ax in enumerate("xyz"):
            cols[f"fe_{ax}"] = self.force[:, j]
        for j, ax in enumerate("xyz"):
            cols[f"me_{ax}"] = self.torque[:, j]
        return pd.DataFrame(cols)


def estimate(
    data: Flight | EstimatorInput,
    vehicle: Vehicle,
    gains: EstimatorGains | None = None,
    method: str = "hybrid",
    torque_model: str = "speed",
) -> WrenchEstimate:
    """Estimate the external wrench over a whole flight, vectorised over time.

    Args:
        data: a Flight (τ is computed from it with ``torque_model``) or an
            :class:`EstimatorInput` with τ already computed (``torque_model`` is then ignored).
        vehicle: mass 𝓜, inertia 𝓘, CoG r_g and the propulsion model.
        gains: K_I,f and K_I,m (default 50 and 30 1/s).
        method: ``hybrid`` (default), ``momentum`` or ``acceleration``.
        torque_model: ``speed``, ``speed-accel`` or ``current`` (Flight input only).

    Returns:
        The estimate; equal to what :class:`StreamingEstimator` returns sample by sample.
    """
    g = gains if gains is not None else EstimatorGains()
    if method not in METHODS:
        raise ConfigError(f"`method`: expected one of {', '.join(METHODS)}, got {method!r}",
                          param="method")
    if isinstance(data, EstimatorInput):
        inp, tm = data, "given"
    else:
        inp, _ = estimator_input(data, vehicle, method, torque_model)
        tm = torque_model
    est = ChunkedEstimator(vehicle, inp.dt, g, method).add(inp)
    return WrenchEstimate(est.t, est.force, est.torque, method, g, tm, inp.t0_ns)


class ChunkedEstimator:
    """:func:`estimate` of a flight given in consecutive time chunks: the filter states (and
    the previous gyro sample of ``acceleration``) are carried from one chunk to the next, so
    the chunks' estimates joined are the whole-flight estimate, sample for sample, for a
    whole-flight run with the same ``dt``.

    Args:
        vehicle: mass 𝓜, inertia 𝓘, CoG r_g.
        dt: the grid interval (s), the same for every chunk (a chunk may hold one sample).
        gains: K_I,f and K_I,m (default 50 and 30 1/s).
        method: ``hybrid`` (default), ``momentum`` or ``acceleration``.

    Raises:
        ConfigError: an unknown ``method``.
    """

    def __init__(self, vehicle: Vehicle, dt: float, gains: EstimatorGains | None = None,
                 method: str = "hybrid") -> None:
        if method not in METHODS:
            raise ConfigError(f"`method`: expected one of {', '.join(METHODS)}, got "
                              f"{method!r}", param="method")
        self.gains = gains if gains is not None else EstimatorGains()
        self.method = method
        self._core = _Core(vehicle, self.gains, float(dt), method)

    def add(self, inp: EstimatorInput) -> WrenchEstimate:
        """The estimate over the next chunk (its ``t`` continues the previous chunk's grid).

        Raises:
            StreamMissing: ``momentum`` without the velocity.
        """
        if self.method == "momentum" and inp.velocity is None:
            raise StreamMissing("estimator input: `method` momentum needs the velocity (m/s, "
                                "world NED), got none")
        n = inp.t.shape[0]
        force = np.empty((3, n))
        torque = np.empty((3, n))
        for lo in range(0, n, _CHUNK):
            hi = min(n, lo + _CHUNK)
            vel = inp.velocity[lo:hi] if inp.velocity is not None else None
            self._core.block(inp.accel[lo:hi], inp.gyro[lo:hi], inp.attitude[lo:hi],
                             inp.tau[lo:hi], vel, force[:, lo:hi], torque[:, lo:hi])
        return WrenchEstimate(inp.t, force.T, torque.T, self.method, self.gains, "given",
                              inp.t0_ns)


class _Core:
    """The block-wise vectorised recursions, in (k, 3) layout; states are carried between blocks.

    Each row is one :func:`scipy.signal.lfilter` call with the first-order-hold taps folded into
    the numerator, so a sample costs one pass per column; the DF2T state ``z`` of a column is
    ``b0 u_{k−1} + a x_{k−1}`` (low-pass rows) or the equivalent for the momentum rows.
    """

    def __init__(self, vehicle: Vehicle, gains: EstimatorGains, dt: float, method: str) -> None:
        self.mass = float(vehicle.mass)
        self.inertia_t = np.ascontiguousarray(np.asarray(vehicle.inertia, dtype=float).T)
        self.mg_cog = self.mass * GRAVITY * np.asarray(vehicle.cog, dtype=float)
        self.has_cog = bool(np.any(self.mg_cog != 0.0))
        self.dt = dt
        self.method = method
        self.force_coef = first_order_coefficients(gains.k_force, dt)
        self.torque_coef = first_order_coefficients(gains.k_torque, dt)
        self.first = True
        self.zf = np.zeros(3)  # DF2T states of the force and torque rows
        self.zm = np.zeros(3)
        self.gyro_prev = np.zeros(3)

    def block(
        self,
        accel: FloatArray,
        gyro: FloatArray,
        attitude: FloatArray,
        tau: FloatArray,
        velocity: FloatArray | None,
        force: FloatArray,
        torque: FloatArray,
    ) -> None:
        """Fill ``force`` and ``torque`` (3, k) for one block of (k, ·) samples."""
        need_q = self.has_cog or self.method == "momentum"
        if need_q:
            norm = np.sqrt(np.einsum("ij,ij->i", attitude, attitude))
            qw, qx, qy, qz = (attitude[:, i] / norm for i in range(4))
        f_ctrl = tau[:, :3]
        # torque row: p = 𝓘ω, w = m + m_g + (𝓘ω) × ω
        p_m = _times(gyro, self.inertia_t)
        w_m = _cross(p_m, gyro)
        w_m += tau[:, 3:]
        if self.has_cog:
            e3b = _gravity_in_body(qw, qx, qy, qz)
            w_m += _cross(np.broadcast_to(self.mg_cog, e3b.shape), e3b)
        if self.method == "acceleration":
            d = np.empty_like(gyro)
            d[1:] = gyro[1:] - gyro[:-1]
            d[0] = 0.0 if self.first else gyro[0] - self.gyro_prev
            u_m = _times(d, self.inertia_t) / self.dt
            u_m -= w_m
            self.zm = self._lowpass(u_m, self.torque_coef, self.zm, torque)
        else:
            self.zm = self._momentum(p_m, w_m, self.torque_coef, self.zm, torque)
        self.gyro_prev = gyro[-1].copy()
        # force row
        if self.method == "momentum":
            assert velocity is not None
            p_f = _to_body(qw, qx, qy, qz, velocity)
            p_f *= self.mass
            w_f = _gravity_in_body(qw, qx, qy, qz)
            w_f *= self.mass * GRAVITY
            w_f += f_ctrl
            w_f -= _cross(gyro, p_f)
            self.zf = self._momentum(p_f, w_f, self.force_coef, self.zf, force)
        else:
            u_f = accel * self.mass
            u_f -= f_ctrl
            self.zf = self._lowpass(u_f, self.force_coef, self.zf, force)
        self.first = False

    def _lowpass(self, u: FloatArray, coef: tuple[FloatArray, ...], z: FloatArray,
                 out: FloatArray) -> FloatArray:
        """x_k = a x_{k−1} + b1 u_k + b0 u_{k−1}; x_0 = 0 on the first block."""
        a, _, b1, b0 = coef
        zf = np.empty(3)
        for j in range(3):
            zi = -b1[j] * u[0, j] if self.first else z[j]
            out[j], zo = scipy.signal.lfilter([b1[j], b0[j]], [1.0, -a[j]], u[:, j], zi=[zi])
            zf[j] = zo[0]
        return zf

    def _momentum(self, p: FloatArray, w: FloatArray, coef: tuple[FloatArray, ...],
                  z: FloatArray, out: FloatArray) -> FloatArray:
        """x_k = a x_{k−1} + c (p_k − p_{k−1}) − b1 w_k − b0 w_{k−1}; x_0 = 0 on the first block.

        With s = c p − b1 w and r = −c p − b0 w the input is s_k + r_{k−1}: the DF2T state
        carries r_{k−1} + a x_{k−1}, and the filter runs on s with the delayed r added once.
        """
        a, c, b1, b0 = coef
        zf = np.empty(3)
        for j in range(3):
            s = c[j] * p[:, j] - b1[j] * w[:, j]
            r = -c[j] * p[:, j] - b0[j] * w[:, j]
            v = s.copy()
            v[1:] += r[:-1]
            if self.first:
                v[0] = 0.0
            else:
                v[0] += z[j]
            out[j], zo = scipy.signal.lfilter([1.0], [1.0, -a[j]], v, zi=[0.0])
            zf[j] = r[-1] + zo[0]
        return zf


def _times(x: FloatArray, m_t: FloatArray) -> FloatArray:
    """x @ m_t for (k, 3) rows and a 3x3 matrix, as column sums (skipping zeros)."""
    out = np.zeros((x.shape[0], 3))
    for j in range(3):
        for i in range(3):
            c = m_t[i, j]
            if c != 0.0:
                out[:, j] += c * x[:, i]
    return out


def _gravity_in_body(w: FloatArray, x: FloatArray, y: FloatArray, z: FloatArray) -> FloatArray:
    """(k, 3) Rᵀe3, the third row of R, from unit quaternion components (k,)."""
    out = np.empty((w.shape[0], 3))
    out[:, 0] = 2.0 * (x * z - w * y)
    out[:, 1] = 2.0 * (y * z + w * x)
    out[:, 2] = 1.0 - 2.0 * (x * x + y * y)
    return out


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (k, 3) arrays."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _to_body(w: FloatArray, x: FloatArray, y: FloatArray, z: FloatArray,
             v: FloatArray) -> FloatArray:
    """(k, 3) Rᵀ v for world vectors v (k, 3) and unit quaternion components (k,)."""
    # rotate by the conjugate quaternion: t = 2 q̄v × v, v' = v + w t + q̄v × t
    qx, qy, qz = -x, -y, -z
    v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
    tx = 2.0 * (qy * v2 - qz * v1)
    ty = 2.0 * (qz * v0 - qx * v2)
    tz = 2.0 * (qx * v1 - qy * v0)
    out = np.empty((w.shape[0], 3))
    out[:, 0] = v0 + w * tx + (qy * tz - qz * ty)
    out[:, 1] = v1 + w * ty + (qz * tx - qx * tz)
    out[:, 2] = v2 + w * tz + (qx * ty - qy * tx)
    return out
