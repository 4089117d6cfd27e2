"""Aerodynamic drag: the part of the external force a free flight makes by moving through air.

The estimate f̂_e holds every force the rigid-body model does not, and in fast free flight that
is mostly drag, which grows with speed. Two lumped models, both linear in the air velocity v_b
(body axes), are subtracted from f̂_e before detection:

* body drag, the vehicle file's ``drag`` D (N·s/m per body axis): f = −D ⊙ v_b;
* rotor drag, the vehicle file's ``rotor_drag`` k_d (N·s/m per rad/s): each rotor adds
  −k_d ω_i v_∥,i, with v_∥,i = v_b − (n_iᵀ v_b) n_i the air velocity in the plane of its disc
  (n_i its axis); for rotors whose axes are all the body z axis this is −k_d (Σ ω_i) [v_x, v_y,
  0]. It is the induced drag and blade flapping of a rotor in translation, proportional to the
  rotor speed (not its square) and to the in-plane velocity, as in the rotor-drag models of
  the quadrotor literature (the "H force" −ω_i K_d v_∥ of RotorPy, the linear rotor drag of
  Faessler et al., RA-L 2018, and of Martin and Salaün, ICRA 2010, whose coefficient there is
  proportional to the thrust, i.e. constant near hover).

There is no air-speed sensor: the air velocity is taken equal to the ground velocity (from the
log's velocity stream, or the derivative of its position). Wind therefore remains in the
residual, as a force the detector can classify as ``wind``. Both models act at the body origin
(no torque). The modelled force is passed through the force estimator's own low-pass (K_I,f)
before it is subtracted, so that what is removed is what the estimator shows of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wrenchid.align import Flight
from wrenchid.estimate.filters import first_order_lowpass
from wrenchid.estimate.vectorised import WrenchEstimate
from wrenchid.frames import quat_rotate
from wrenchid.vehicle import Vehicle

__all__ = [
    "DRAG_NAMES",
    "DragCompensation",
    "body_velocity",
    "compensate_drag",
    "drag_force",
    "drag_rate",
    "drag_regressors",
    "flight_rotor_speeds",
    "flight_velocity",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

DRAG_NAMES: tuple[str, ...] = ("drag_x", "drag_y", "drag_z", "rotor_drag")
"""The drag coefficients, in the column order of :func:`drag_regressors`."""


def body_velocity(attitude: FloatArray, velocity: FloatArray) -> FloatArray:
    """(n, 3) Rᵀ v: the world velocity (m/s, NED) in body FRD axes."""
    q = np.asarray(attitude, dtype=float)
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return quat_rotate(conj, np.asarray(velocity, dtype=float))


def _in_plane(vehicle: Vehicle, v_b: FloatArray, rotor_speed: FloatArray) -> FloatArray:
    """(n, 3) Σ_i |ω_i| (I − n_i n_iᵀ) v_b."""
    w = np.abs(np.asarray(rotor_speed, dtype=float))
    axes = vehicle.axes
    total = w.sum(axis=1)[:, None] * v_b
    # Σ_i |ω_i| n_i (n_iᵀ v): the components along each rotor's axis, removed
    along = np.einsum("ni,ij,nj->ni", w, axes, v_b)  # (n, N): |ω_i| n_iᵀ v
    out: FloatArray = total - along @ axes
    return out


def drag_regressors(vehicle: Vehicle, attitude: FloatArray, velocity: FloatArray,
                    rotor_speed: FloatArray | None) -> FloatArray:
    """(n, 3, 4) the drag force per unit coefficient, columns :data:`DRAG_NAMES`.

    ``X[:, j, j] = −v_b,j`` (body drag along axis j) and ``X[:, :, 3] = −Σ_i |ω_i| v_∥,i``
    (rotor drag; zero without rotor speeds), so that the body force is ``X @ [D_x, D_y, D_z,
    k_d]`` (N).

    Args:
        vehicle: the rotor axes.
        attitude: (n, 4) quaternions (w, x, y, z), body to world NED.
        velocity: (n, 3) air velocity (m/s, world NED).
        rotor_speed: (n, N) rotor speeds (rad/s), or None.
    """
    v_b = body_velocity(attitude, velocity)
    n = v_b.shape[0]
    out = np.zeros((n, 3, 4))
    for j in range(3):
        out[:, j, j] = -v_b[:, j]
    if rotor_speed is not None:
        out[:, :, 3] = -_in_plane(vehicle, v_b, rotor_speed)
    return out


def _coefficients(vehicle: Vehicle) -> FloatArray:
    d = np.zeros(3) if vehicle.drag is None else np.asarray(vehicle.drag, dtype=float)
    return np.array([*d, 0.0 if vehicle.rotor_drag is None else float(vehicle.rotor_drag)])


_BLOCK = 1 << 16
"""Samples per block: the rotations' temporaries stay small on hour-long logs."""


def drag_force(vehicle: Vehicle, attitude: FloatArray, velocity: FloatArray,
               rotor_speed: FloatArray | None) -> FloatArray:
    """(n, 3) the modelled drag (N, body FRD) of the vehicle's ``drag`` and ``rotor_drag``:
    ``drag_regressors(...) @ [D_x, D_y, D_z, k_d]``, computed block by block without building
    the regressors."""
    c = _coefficients(vehicle)
    q = np.asarray(attitude, dtype=float)
    v = np.asarray(velocity, dtype=float)
    n = v.shape[0]
    out = np.empty((n, 3))
    for lo in range(0, n, _BLOCK):
        hi = min(n, lo + _BLOCK)
        v_b = body_velocity(q[lo:hi], v[lo:hi])
        blk = -c[:3] * v_b
        if rotor_speed is not None and c[3] != 0.0:
            blk -= c[3] * _in_plane(vehicle, v_b, np.asarray(rotor_speed[lo:hi], dtype=float))
        out[lo:hi] = blk
    return out


def drag_rate(vehicle: Vehicle, rotor_speed: FloatArray | None, n: int) -> FloatArray:
    """(n, 3) drag per unit air speed along each body axis (N·s/m): D_j + k_d Σ_i |ω_i| (1 −
    n_i,j²); a read-only broadcast of D when there is no rotor drag."""
    c = _coefficients(vehicle)
    if rotor_speed is None or c[3] == 0.0:
        const: FloatArray = np.broadcast_to(c[:3], (n, 3))
        return const
    w = np.abs(np.asarray(rotor_speed, dtype=float))
    out: FloatArray = c[:3] + c[3] * (w @ (1.0 - vehicle.axes ** 2))
    return out


def flight_velocity(flight: Flight) -> tuple[FloatArray, BoolArray, str] | None:
    """``(velocity (n, 3) m/s world NED, valid (n,), source)`` from the velocity stream, or the
    central difference of the position stream; None with neither."""
    if flight.has("velocity"):
        return (np.asarray(flight.data["velocity"], dtype=float),
                np.asarray(flight.valid["velocity"], dtype=bool), "the velocity stream")
    if flight.has("position") and len(flight) > 2:
        vel = np.gradient(np.asarray(flight.data["position"], dtype=float), flight.dt, axis=0,
                          edge_order=2)
        ok = np.asarray(flight.valid["position"], dtype=bool)
        ok = ok & np.roll(ok, 1) & np.roll(ok, -1)
        return vel, ok, "the derivative of the position stream"
    return None


def flight_rotor_speeds(flight: Flight) -> FloatArray | None:
    """(n, N) measured rotor speeds (rad/s), or commanded ones in rad/s or RPM; None else."""
    if flight.has("rotor_speed"):
        return np.asarray(flight.data["rotor_speed"], dtype=float)
    if flight.has("actuator_command"):
        unit = flight.sources["actuator_command"].unit
        if unit == "rad/s":
            return np.asarray(flight.data["actuator_command"], dtype=float)
        if unit == "rpm":
            rpm: FloatArray = np.asarray(flight.data["actuator_command"], dtype=float)
            return rpm * (np.pi / 30.0)
    return None


@dataclass(frozen=True, eq=False)
class DragCompensation:
    """The drag removed from an estimate.

    Attributes:
        estimate: the estimate with the drag (through the estimator's low-pass) removed.
        force: (n, 3) what was removed (N, body FRD).
        rate: (n, 3) drag per unit air speed along each body axis (N·s/m).
        valid: (n,) where the velocity it was computed from is valid.
        coefficients: (4,) D_x, D_y, D_z (N·s/m), k_d (N·s/m per rad/s) used.
        velocity_source: where the air velocity came from (the ground velocity).
        rotor_speeds: whether rotor speeds were available for the rotor drag.
    """

    estimate: WrenchEstimate
    force: FloatArray
    rate: FloatArray
    valid: BoolArray
    coefficients: FloatArray
    velocity_source: str
    rotor_speeds: bool

    def describe(self) -> str:
        """One line: the model and where its inputs came from."""
        c = self.coefficients
        parts = [f"body drag [{c[0]:.4g}, {c[1]:.4g}, {c[2]:.4g}] N·s/m"]
        if c[3] > 0:
            parts.append(f"rotor drag {c[3]:.4g} N·s/m per rad/s" +
                         ("" if self.rotor_speeds else " (no rotor speeds: not applied)"))
        peak = float(np.max(np.linalg.norm(self.force, axis=1))) if len(self.force) else 0.0
        return (f"{', '.join(parts)}; air velocity = ground velocity from "
                f"{self.velocity_source} (no air-speed sensor); up to {peak:.3g} N removed")


def compensate_drag(est: WrenchEstimate, vehicle: Vehicle, flight: Flight,
                    attitude: FloatArray) -> DragCompensation | None:
    """The estimate with the vehicle's drag model removed, or None when the vehicle file has no
    drag coefficients or the log no velocity (nor position).

    Args:
        est: the estimate (on the flight's grid).
        vehicle: ``drag`` and ``rotor_drag``.
        flight: the velocity (or position) and rotor speeds.
        attitude: (n, 4) quaternions, body to world NED.
    """
    coef = _coefficients(vehicle)
    if not np.any(coef > 0):
        return None
    got = flight_velocity(flight)
    if got is None:
        return None
    velocity, valid, source = got
    speeds = flight_rotor_speeds(flight) if coef[3] > 0 else None
    raw = drag_force(vehicle, attitude, velocity, speeds)
    raw[~valid] = 0.0  # no velocity, no drag model: those samples are out of detection anyway
    lp = first_order_lowpass(raw, est.gains.k_force, est.dt)
    del raw
    comp = WrenchEstimate(est.t, est.force - lp, est.torque, est.method, est.gains,
                          est.torque_model, est.t0_ns)
    return DragCompensation(comp, lp, drag_rate(vehicle, speeds, len(est)), valid, coef, source,
                            speeds is not None)
