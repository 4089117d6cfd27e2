"""An independent truth for the estimator, detector and isolation tests.

A rigid body integrated with scipy's ``solve_ivp`` (tight tolerances, restarted at every
discontinuity of the applied wrench) from eqs. (1)-(3) as implemented in ``wrenchid.model``,
with first-order motors whose speed derivatives are ODE states (so the rotor-acceleration torque
I_r ω̇ of (7) is known exactly), and a smooth continuous-time hover controller (attitude and
altitude PD, allocation by the pseudo-inverse of B). The external wrench is any function of
time given by the test. The sensors are sampled from the true state: specific force (the model's
accelerometer), gyro, attitude, velocity, position, rotor speeds and, through eq. (8), motor
currents.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from wrenchid.align import Flight
from wrenchid.frames import GRAVITY, quat_normalize, quat_to_matrix, rpy_to_matrix
from wrenchid.model import (
    angular_acceleration,
    gravity_torque,
    linear_acceleration,
    quat_derivative,
    specific_force,
)
from wrenchid.recording import Source
from wrenchid.vehicle import Vehicle

FloatArray = NDArray[np.float64]
WrenchFn = Callable[[float], FloatArray]
StateWrenchFn = Callable[[float, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
                         FloatArray]
"""``(t, r, v, q, ω, rotor speeds) -> [f_e; m_e]`` (body FRD): a wrench that depends on the
state (drag, a payload whose weight stays vertical)."""


def zero_wrench(_: float) -> FloatArray:
    return np.zeros(6)


@dataclass
class Truth:
    """Sampled truth and sensors on a uniform grid (t_k = k dt)."""

    t: FloatArray
    dt: float
    position: FloatArray
    velocity: FloatArray
    attitude: FloatArray
    gyro: FloatArray
    accel: FloatArray
    rotor_speed: FloatArray
    rotor_accel: FloatArray
    rotor_current: FloatArray
    tau: FloatArray  # control wrench with the rotor-acceleration term, (n, 6)
    wrench: FloatArray  # true external wrench [f_e; m_e], body FRD, (n, 6)


def _hover_controller(vehicle: Vehicle, target_z: float, yaw_rate_cmd: Callable[[float], float],
                      velocity_ref: Callable[[float], Sequence[float]] | None = None):
    b = vehicle.allocation()
    b_pinv = np.linalg.pinv(b)
    mass = vehicle.mass
    inertia = vehicle.inertia
    speed_max = 2.0 * float(np.max(vehicle.hover_speeds()))

    def command(t: float, r: FloatArray, v: FloatArray, q: FloatArray, om: FloatArray
                ) -> FloatArray:
        rot = quat_to_matrix(q)
        # attitude PD toward level (or the tilt that tracks the horizontal velocity reference),
        # yaw rate tracking
        rot_d = np.eye(3)
        if velocity_ref is not None:
            vr = np.asarray(velocity_ref(t), dtype=float)
            ax, ay = 2.0 * (vr[0] - v[0]), 2.0 * (vr[1] - v[1])
            pitch = -math.atan(ax / GRAVITY)
            roll = math.atan(ay * math.cos(pitch) / GRAVITY)
            rot_d = rpy_to_matrix(np.array([roll, pitch, 0.0]))
        err = rot_d.T @ rot - rot.T @ rot_d
        e_att = 0.5 * np.array([err[2, 1], err[0, 2], 0.0])
        om_ref = np.array([0.0, 0.0, yaw_rate_cmd(t)])
        m_cmd = inertia @ (-36.0 * e_att - 12.0 * (om - om_ref))
        # altitude PD in NED, thrust along −z body
        acc_z = -4.0 * (r[2] - target_z) - 4.0 * v[2]
        thrust = mass * (GRAVITY - acc_z) / max(rot[2, 2], 0.5)
        wrench = np.array([0.0, 0.0, -thrust, *m_cmd])
        u = np.clip(b_pinv @ wrench, 1.0, speed_max**2)
        return np.sqrt(u)

    return command


def simulate(
    vehicle: Vehicle,
    duration: float,
    dt: float,
    external: WrenchFn = zero_wrench,
    breaks: Sequence[float] = (),
    *,
    q0: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    motor_tau: float = 0.02,
    yaw_rate: Callable[[float], float] = lambda _t: 0.0,
    rtol: float = 1e-10,
    atol: float = 1e-11,
    state_wrench: StateWrenchFn | None = None,
    velocity_ref: Callable[[float], Sequence[float]] | None = None,
    max_step: float = 0.01,
) -> Truth:
    """Integrate the closed-loop vehicle under ``external(t) -> [f_e; m_e]`` (body FRD), plus
    ``state_wrench`` of the state when given.

    ``breaks`` are the times at which ``external`` is discontinuous (the integration restarts
    there, so a step is exact); they should lie on the sample grid. ``velocity_ref(t)`` is a
    horizontal velocity (m/s, world NED, its x and y used) the vehicle tilts to follow, at a
    constant height.
    """
    n_rot = vehicle.n_rotors
    ctrl = _hover_controller(vehicle, target_z=-1.0, yaw_rate_cmd=yaw_rate,
                             velocity_ref=velocity_ref)

    def applied(t: float, r: FloatArray, v: FloatArray, q: FloatArray, om: FloatArray,
                w: FloatArray) -> FloatArray:
        ext = np.asarray(external(t), dtype=float)
        if state_wrench is not None:
            ext = ext + np.asarray(state_wrench(t, r, v, q, om, w), dtype=float)
        return ext
    hover = vehicle.hover_speeds()

    def rhs(t: float, s: FloatArray) -> FloatArray:
        r, v, q, om, w = s[:3], s[3:6], s[6:10], s[10:13], s[13:13 + n_rot]
        qn = q / np.linalg.norm(q)
        cmd = ctrl(t, r, v, qn, om)
        w_dot = (cmd - w) / motor_tau
        tau = vehicle.control_wrench(w, rotor_accel=w_dot)
        ext = applied(t, r, v, qn, om, w)
        rot = quat_to_matrix(qn)
        acc = linear_acceleration(vehicle.mass, rot, tau[:3], ext[:3])
        mg = gravity_torque(vehicle.mass, vehicle.cog, rot)
        om_dot = angular_acceleration(vehicle.inertia, om, tau[3:], ext[3:], mg)
        q_dot = quat_derivative(qn, om)
        return np.concatenate([v, acc, q_dot, om_dot, w_dot])

    n = round(duration / dt) + 1
    t_grid = np.arange(n) * dt
    s0 = np.concatenate([[0.0, 0.0, -1.0], np.zeros(3), quat_normalize(np.asarray(q0, float)),
                         np.zeros(3), hover])
    # a break is taken at the grid sample nearest to it, so that every segment starts on one
    snapped = [float(t_grid[round(b / dt)]) for b in breaks if 0.0 < b < t_grid[-1]]
    edges = sorted({0.0, *[b for b in snapped if 0.0 < b < t_grid[-1]], float(t_grid[-1])})
    states = np.empty((n, s0.size))
    state = s0
    for lo, hi in itertools.pairwise(edges):
        sel = (t_grid >= lo - 1e-12) & (t_grid <= hi + 1e-12)
        tt = t_grid[sel]
        sol = solve_ivp(rhs, (lo, hi), state, method="DOP853", t_eval=tt, rtol=rtol, atol=atol,
                        max_step=max_step)
        if not sol.success:
            raise RuntimeError(sol.message)
        states[sel] = sol.y.T
        state = sol.y[:, -1]
    pos, vel = states[:, :3], states[:, 3:6]
    q = quat_normalize(states[:, 6:10])
    om = states[:, 10:13]
    w = states[:, 13:13 + n_rot]
    # right-continuous sampling: the wrench at t_k is the one acting just after t_k
    wrench = np.array([applied(float(tk) + 1e-12, pos[k], vel[k], q[k], om[k], w[k])
                       for k, tk in enumerate(t_grid)])
    cmd = np.array([ctrl(float(tk), pos[k], vel[k], q[k], om[k]) for k, tk in enumerate(t_grid)])
    w_dot = (cmd - w) / motor_tau
    tau = vehicle.control_wrench(w, rotor_accel=w_dot)
    accel = specific_force(vehicle.mass, tau[:, :3], wrench[:, :3])
    current = motor_current(vehicle, vehicle.k_q * w**2 + vehicle.i_r * w_dot)
    return Truth(t_grid, dt, pos, vel, q, om, accel, w, w_dot, current, tau, wrench)


def motor_current(vehicle: Vehicle, torque: FloatArray) -> FloatArray:
    """Invert eq. (8), Q = (K_q0 + K_q1 i) i, for the root nearest Q/K_q0."""
    k0 = vehicle._per_rotor("k_q0")
    k1 = np.nan_to_num(vehicle._per_rotor("k_q1", required=False), nan=0.0)
    out = np.empty_like(torque)
    for j in range(torque.shape[1]):
        if k1[j] == 0.0:
            out[:, j] = torque[:, j] / k0[j]
        else:
            disc = k0[j] ** 2 + 4.0 * k1[j] * torque[:, j]
            out[:, j] = (-k0[j] + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * k1[j])
    return out


def to_flight(truth: Truth, streams: Sequence[str] = ("imu", "attitude", "rotor_speed",
                                                       "velocity", "position", "rotor_current"),
              overrides: dict[str, FloatArray] | None = None, t0_ns: int = 1_000_000_000
              ) -> Flight:
    """A Flight holding the truth's sensors (or ``overrides``) under the canonical names."""
    arrays = {
        "imu": np.hstack([truth.accel, truth.gyro]),
        "attitude": truth.attitude,
        "rotor_speed": truth.rotor_speed,
        "velocity": truth.velocity,
        "position": truth.position,
        "rotor_current": truth.rotor_current,
    }
    arrays.update(overrides or {})
    cols = {
        "imu": ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z"),
        "attitude": ("qw", "qx", "qy", "qz"),
        "velocity": ("vx", "vy", "vz"),
        "position": ("x", "y", "z"),
    }
    data = {s: np.asarray(arrays[s], dtype=float) for s in streams}
    n = truth.t.shape[0]
    return Flight(
        t=truth.t.copy(),
        t0_ns=t0_ns,
        rate_hz=1.0 / truth.dt,
        data=data,
        valid={s: np.ones(n, dtype=bool) for s in streams},
        columns={s: cols.get(s, tuple(f"c{i}" for i in range(data[s].shape[1])))
                 for s in streams},
        sources={s: Source(topic=f"/truth/{s}", msgtype="truth",
                           unit="rad/s" if s == "rotor_speed" else "") for s in streams},
    )


def lowpass_truth(external: WrenchFn, t: FloatArray, k_force: float | Sequence[float],
                  k_torque: float | Sequence[float], sub: int = 50) -> FloatArray:
    """The continuous first-order low-pass ẋ = K(τ_e(t) − x), x(0) = 0, sampled at ``t``.

    Independent of wrenchid's discretisation: ``external`` is evaluated at the midpoints of a
    ``sub`` times finer grid and each fine step uses the exact exponential for a constant input
    (second-order accurate for a smooth wrench, exact for steps on the fine grid).

    Returns:
        (n, 6) low-passed [f_e; m_e].
    """
    from scipy.signal import lfilter

    kf = np.broadcast_to(np.asarray(k_force, dtype=float), (3,))
    km = np.broadcast_to(np.asarray(k_torque, dtype=float), (3,))
    k = np.concatenate([kf, km])
    dt = float(t[1] - t[0])
    h = dt / sub
    n_fine = (t.shape[0] - 1) * sub
    mid = (np.arange(n_fine) + 0.5) * h + float(t[0])
    u = np.array([external(float(x)) for x in mid])
    out = np.zeros((t.shape[0], 6))
    for j in range(6):
        a = math.exp(-k[j] * h)
        y = lfilter([1.0 - a], [1.0, -a], u[:, j])
        out[1:, j] = y[sub - 1::sub]
    return out


def payload_wrench(weight: float, t_on: float, t_off: float, point: Sequence[float]
                   ) -> StateWrenchFn:
    """A payload of ``weight`` (N) hung at ``point`` (m, body FRD) from ``t_on`` to ``t_off``:
    its force stays vertical in the world (down, +z NED) whatever the vehicle's attitude."""
    r = np.asarray(point, dtype=float)

    def wrench(t: float, _r: FloatArray, _v: FloatArray, q: FloatArray, _om: FloatArray,
               _w: FloatArray) -> FloatArray:
        if not t_on <= t < t_off:
            return np.zeros(6)
        f = quat_to_matrix(q).T @ np.array([0.0, 0.0, weight])
        return np.concatenate([f, np.cross(r, f)])

    return wrench


def drag_wrench(vehicle: Vehicle, drag: Sequence[float], rotor_drag: float) -> StateWrenchFn:
    """Body drag −D ⊙ Rᵀv plus, rotor by rotor, −k_d |ω_i| (v_b − (n_iᵀv_b) n_i), at the body
    origin: the aerodynamic model written out term by term (still air)."""
    d = np.asarray(drag, dtype=float)
    axes = [np.asarray(r.axis, dtype=float) for r in vehicle.rotors]

    def wrench(_t: float, _r: FloatArray, v: FloatArray, q: FloatArray, _om: FloatArray,
               w: FloatArray) -> FloatArray:
        v_b = quat_to_matrix(q).T @ v
        f = -d * v_b
        for i, n_i in enumerate(axes):
            f = f - rotor_drag * abs(float(w[i])) * (v_b - float(n_i @ v_b) * n_i)
        return np.concatenate([f, np.zeros(3)])

    return wrench


def write_parquet_log(truth: Truth, path: Path, rng: np.random.Generator,
                      accel_noise: float = 0.05, t0_ns: int = 1_700_000_000_000_000_000) -> Path:
    """The truth's sensors as a log in the wrenchid Parquet layout (``t_ns``, ``imu.accel_x``,
    ...), with white accelerometer noise of ``accel_noise`` (m/s²)."""
    cols: dict[str, FloatArray] = {}
    accel = truth.accel + rng.normal(scale=accel_noise, size=truth.accel.shape)
    for j, ax in enumerate("xyz"):
        cols[f"imu.accel_{ax}"] = accel[:, j]
    for j, ax in enumerate("xyz"):
        cols[f"imu.gyro_{ax}"] = truth.gyro[:, j]
    for j, c in enumerate(("qw", "qx", "qy", "qz")):
        cols[f"attitude.{c}"] = truth.attitude[:, j]
    for j in range(truth.rotor_speed.shape[1]):
        cols[f"rotor_speed.w{j}"] = truth.rotor_speed[:, j]
    for j, c in enumerate(("vx", "vy", "vz")):
        cols[f"velocity.{c}"] = truth.velocity[:, j]
    for j, c in enumerate(("x", "y", "z")):
        cols[f"position.{c}"] = truth.position[:, j]
    frame = pd.DataFrame({"t_ns": t0_ns + np.round(truth.t * 1e9).astype(np.int64), **cols})
    frame.to_parquet(path, index=False)
    return path


DRAG = (0.1, 0.12, 0.15)
"""Body drag (N·s/m) of the fast test flights."""
ROTOR_DRAG = 2e-5
"""Rotor drag (N·s/m per rad/s) of the fast test flights: 0.04 N·s/m in the rotor plane at the
Hummingbird's hover speeds."""


def dash_reference(speed_1: float, speed_2: float, first: str = "x"
                   ) -> Callable[[float], tuple[float, float, float]]:
    """Hover 1.5 s, a dash at ``speed_1`` along ``first`` (x: north, y: east) and back to rest,
    then one at ``speed_2`` along the other axis (m/s, world NED; smooth ramps)."""
    def bump(t: float, t0: float, t1: float, t2: float, t3: float) -> float:
        up = min(max((t - t0) / (t1 - t0), 0.0), 1.0)
        down = min(max((t - t2) / (t3 - t2), 0.0), 1.0)
        return 3 * up**2 - 2 * up**3 - (3 * down**2 - 2 * down**3)

    def ref(t: float) -> tuple[float, float, float]:
        a = speed_1 * bump(t, 1.5, 3.0, 4.5, 6.0)
        b = speed_2 * bump(t, 7.0, 8.0, 9.5, 10.5)
        return (a, b, 0.0) if first == "x" else (b, a, 0.0)

    return ref


def drag_flights(vehicle: Vehicle) -> dict[str, Truth]:
    """Two 12 s fast flights at 500 Hz under :data:`DRAG` and :data:`ROTOR_DRAG` (``A``: 4 m/s
    north then 3 m/s east; ``B``: 3.5 m/s east then 2.5 m/s north), and a 6 s hover."""
    wrench = drag_wrench(vehicle, DRAG, ROTOR_DRAG)
    kw = {"rtol": 1e-7, "atol": 1e-8, "max_step": 0.02, "state_wrench": wrench}
    return {
        "A": simulate(vehicle, 12.0, 2e-3, velocity_ref=dash_reference(4.0, 3.0, "x"), **kw),
        "B": simulate(vehicle, 12.0, 2e-3, velocity_ref=dash_reference(3.5, 2.5, "y"), **kw),
        "hover": simulate(vehicle, 6.0, 2e-3, **kw),
    }
