"""Estimator gains and the exact first-order discretisation every estimator row uses."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np
import scipy  # its submodules load on first use: readers of results never pay for them
from numpy.typing import ArrayLike, NDArray

from wrenchid.errors import ConfigError

if TYPE_CHECKING:
    pass


__all__ = [
    "METHODS",
    "TORQUE_MODELS",
    "EstimatorGains",
    "Method",
    "TorqueModel",
    "first_order_coefficients",
    "first_order_lowpass",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


Method = Literal["hybrid", "momentum", "acceleration"]
TorqueModel = Literal["speed", "speed-accel", "current"]
METHODS: tuple[str, ...] = get_args(Method)
TORQUE_MODELS: tuple[str, ...] = get_args(TorqueModel)
_CHUNK = 1 << 13  # samples per block: keeps the working set in cache


def _gain_vector(value: ArrayLike, name: str) -> FloatArray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"gains: {name}: expected 1 or 3 positive numbers (1/s), got {value!r}"
                          ) from None
    if v.ndim == 0:
        v = np.repeat(v, 3)
    if v.shape != (3,):
        raise ConfigError(
            f"gains: {name}: expected 1 or 3 positive numbers (1/s), got {v.size} values"
        )
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        shown = ", ".join(f"{x:g}" for x in v)
        raise ConfigError(f"gains: {name}: expected positive finite gains (1/s), got {shown}")
    v = v.copy()
    v.setflags(write=False)
    return v


@dataclass(frozen=True, init=False, eq=False)
class EstimatorGains:
    """Per-axis estimator gains, the diagonals of K_I,f and K_I,m.

    Attributes:
        k_force: (3,) K_I,f (1/s): the bandwidth of the force estimate per body axis.
        k_torque: (3,) K_I,m (1/s): the bandwidth of the torque estimate per body axis.

    A scalar is accepted for either and applies to all three axes. Raises ConfigError for
    gains that are not positive and finite.
    """

    k_force: FloatArray
    k_torque: FloatArray

    def __init__(self, k_force: ArrayLike = 50.0, k_torque: ArrayLike = 30.0) -> None:
        object.__setattr__(self, "k_force", _gain_vector(k_force, "k_force"))
        object.__setattr__(self, "k_torque", _gain_vector(k_torque, "k_torque"))

    @property
    def k(self) -> FloatArray:
        """(6,) all gains, force then torque (1/s)."""
        return np.concatenate([self.k_force, self.k_torque])

    def __repr__(self) -> str:
        return (f"EstimatorGains(k_force={self.k_force.tolist()}, "
                f"k_torque={self.k_torque.tolist()})")

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-ready gains."""
        return {"k_force": self.k_force.tolist(), "k_torque": self.k_torque.tolist()}


def first_order_coefficients(k: ArrayLike, dt: float) -> tuple[FloatArray, FloatArray,
                                                                  FloatArray, FloatArray]:
    """Exact discretisation of ẋ = K(u − x) under a first-order hold of u.

    Args:
        k: gains K (1/s), any shape.
        dt: sample interval h (s), positive.

    Returns:
        ``(a, c, b1, b0)`` shaped like ``k``: ``a = e^{−Kh}``, ``c = (1 − a)/h`` (the weight of
        a momentum increment), ``b1``, ``b0`` the weights of u_k and u_{k−1}.
    """
    kk = np.asarray(k, dtype=float)
    x = kk * dt
    one_minus_a = -np.expm1(-x)
    a = 1.0 - one_minus_a
    g = one_minus_a / x
    b1 = 1.0 - g
    b0 = g - a
    return a, one_minus_a / dt, b1, b0


def first_order_lowpass(u: ArrayLike, k: ArrayLike, dt: float) -> FloatArray:
    """The first-order low-pass x of eq. (11)/(13) of samples u, x_0 = 0.

    This is the reference the estimators are compared with: fed the *true* external wrench it
    gives what a perfect estimator with the same gains returns.

    Args:
        u: (n, k) samples on a uniform grid.
        k: (k,) or scalar gains (1/s).
        dt: sample interval (s).

    Returns:
        (n, k) filtered samples.
    """
    uu = np.asarray(u, dtype=float)
    single = uu.ndim == 1
    u2 = uu[:, None] if single else uu
    kk = np.broadcast_to(np.asarray(k, dtype=float), (u2.shape[1],))
    a, _, b1, b0 = first_order_coefficients(kk, dt)
    out = np.empty_like(u2)
    for j in range(u2.shape[1]):
        v = np.empty(u2.shape[0])
        v[0] = 0.0
        v[1:] = b1[j] * u2[1:, j] + b0[j] * u2[:-1, j]
        out[:, j] = scipy.signal.lfilter([1.0], [1.0, -a[j]], v)
    return out[:, 0] if single else out
