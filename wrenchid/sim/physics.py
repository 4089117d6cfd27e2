"""The physics of the simulator: rigid body, rotors, contacts, drag and applied forces.

One compiled kernel (numba, ``cache=True``) advances the state over one control period with
fixed-step RK4 sub-steps. It implements the same equations as :mod:`wrenchid.model` and
:meth:`wrenchid.vehicle.Vehicle.control_wrench`, and the tests check it against them:

* eq. (1) ``𝓜 r̈ = 𝓜 g e3 + R f + R f_e`` (world NED, body-origin position r),
* eq. (2) ``𝓘 ω̇ = m_g + (𝓘 ω) × ω + m + m_e`` with ``m_g = 𝓜 g r_g × Rᵀ e3``,
* eq. (3) ``q̇ = ½ q ⊗ (0, ω)``,
* eqs. (5)-(7) ``τ = B ω² + B_r ω̇`` (rotor-acceleration torque included),
* first-order motors ``ω̇_i = (ω_c,i − ω_i) / T_m`` with the command clipped to the group's
  ``[speed_min, speed_max]``; a command <= 0 switches the motor off (target 0). The motor
  torque ``k_Q ω² + I_r ω̇`` is limited to the peak torque of the current model (8)
  (``K_q0² / (4 |K_q1|)`` when K_q1 < 0), so ω̇ saturates on large steps and the logged current
  always exists. A vehicle without ``motor_time_constant`` has ideal motors (ω = ω_c at once,
  ω̇ = 0).

External wrench f_e, m_e (body frame, about the body origin) is the sum of the Hunt–Crossley
contacts of the hull vertices with the planes (:mod:`wrenchid.sim.contact`), the linear drag on
the relative airspeed (:mod:`wrenchid.sim.wind`) and the applied loads and pushes
(:mod:`wrenchid.sim.forces`).

Sub-stepping: a control period is integrated in ``coarse_steps`` RK4 steps, except when a hull
vertex is within reach of a plane (its distance is below twice what the vehicle can travel in a
period plus 2 mm): then the step is at most the smallest ``substep`` of the planes within reach,
so stiff impacts are resolved (a 1 m/s hit of the polycarbonate wall lasts about 7 ms and is
integrated in steps of 1e-4 s or less). While vertices touch, each sub-step is further
shortened to ``CONTACT_COURANT / λ``, λ a bound on the fastest velocity mode the contacts drive:
the regularised friction ``μ F_n / v_ε`` acting on a hull corner, whose effective mass is a few
per cent of the vehicle's, relaxes in microseconds (4e-6 s in a 1 m/s wall hit, 5e-5 s for the
Hummingbird resting on the floor), and RK4 at a longer step makes the friction chatter between
its two signs from one sub-step to the next, an artefact of the integration that the state
averages out but any sample of the force at an instant does not.

Tick means: besides the values at the end of a period, the kernel integrates each wrench part,
the control wrench, the specific force (body axes) and the body rate over the period with the
RK4 weights of the state update. These means are exactly what moved the state (the mean
specific force is the velocity increment of the period in body axes divided by the period, the
mean contact torque the part of 𝓘 Δω it caused), which is what an IMU with an anti-aliasing
filter or internal averaging reports and what an impulse-based truth should hold. The same
quadrature gives the mean rotor speeds (ESC telemetry times the commutations of an interval)
and the mean motor currents of (8) (a filtered current sense); the mean control wrench carries
exactly ``B_r Δω/Δt``, so that what a stand's F/T sensor integrates and what the logged speeds
say agree (at a tick instant the rotor acceleration jumps with the command).

A *fixed* vehicle (bolted to a force-torque sensor) keeps its pose; only the rotors evolve.

State vector ``x`` (13 + N): ``r (3), v (3), q (4, w x y z), ω (3), rotor speeds (N)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from wrenchid.errors import ConfigError, VehicleError
from wrenchid.frames import GRAVITY, quat_normalize
from wrenchid.sim.contact import PLANE_COLUMNS, Plane, plane_table
from wrenchid.sim.forces import APPLIED_COLUMNS, AppliedForce, applied_table
from wrenchid.vehicle import Vehicle

__all__ = [
    "CONTACT_COURANT",
    "OUT",
    "Physics",
    "contact_points",
    "motor_current",
    "peak_motor_torque",
    "state_size",
]

FloatArray = NDArray[np.float64]

# packed parameter vector
_P_MASS, _P_G, _P_TAU, _P_COG, _P_I, _P_IINV, _P_DRAG, _P_FIXED, _P_COARSE, _P_RMAX = (
    0, 1, 2, 3, 6, 15, 24, 27, 28, 29)
_P_MINV, _P_IMIN_INV, _P_COURANT = 30, 31, 32
_P_LEN = 33

_OUT_INSTANT = 40
"""Length of the block of instantaneous values at the start of the output vector."""
_STAGE_LEN = 37
"""Per-evaluation values of fixed length: the 33 wrench/specific-force values in the output
layout, ω (3) and the contact rate bound (1/s); followed in the stage arrays by the N rotor
speeds and the N motor currents of the evaluation (so a stage holds 37 + 2N values)."""
_OUT_LEN = _OUT_INSTANT + _STAGE_LEN - 1


class OUT:
    """Indices of the kernel's output vector.

    The first block holds the values at the end of the last advance (instantaneous, at the tick);
    the ``MEAN_*`` block the means over the period that ended there (the impulse of each wrench
    part divided by the period, the mean specific force and body rate), integrated with the same
    RK4 quadrature as the state, so that they are exactly what moved the state.
    """

    F_CONTACT = slice(0, 3)
    M_CONTACT = slice(3, 6)
    F_WIND = slice(6, 9)
    M_WIND = slice(9, 12)
    F_LOAD = slice(12, 15)
    M_LOAD = slice(15, 18)
    F_PUSH = slice(18, 21)
    M_PUSH = slice(21, 24)
    CONTROL = slice(24, 30)
    SPECIFIC_FORCE = slice(30, 33)
    N_TOUCH = 33
    CONTACT_POINT = slice(34, 37)
    PLANE = 37
    PENETRATION = 38
    SUBSTEPS = 39
    MEAN_F_CONTACT = slice(40, 43)
    MEAN_M_CONTACT = slice(43, 46)
    MEAN_F_WIND = slice(46, 49)
    MEAN_M_WIND = slice(49, 52)
    MEAN_F_LOAD = slice(52, 55)
    MEAN_M_LOAD = slice(55, 58)
    MEAN_F_PUSH = slice(58, 61)
    MEAN_M_PUSH = slice(61, 64)
    MEAN_CONTROL = slice(64, 70)
    MEAN_SPECIFIC_FORCE = slice(70, 73)
    MEAN_OMEGA = slice(73, 76)
    LEN = 76
    """Followed by three blocks of N values: the rotor accelerations ω̇ (rad/s²) at the tick, the
    mean rotor speeds (rad/s) and the mean motor currents of (8) (A, zero without K_q0) over the
    period that ended there (:meth:`rotor_accel`, :meth:`mean_rotor_speed`,
    :meth:`mean_current`)."""

    @staticmethod
    def rotor_accel(n_rotors: int) -> slice:
        """Columns of the N rotor accelerations at the tick (rad/s²)."""
        return slice(OUT.LEN, OUT.LEN + n_rotors)

    @staticmethod
    def mean_rotor_speed(n_rotors: int) -> slice:
        """Columns of the N rotor speeds averaged over the period ending at the tick (rad/s):
        what ESC telemetry timed from the commutations of an interval reports."""
        return slice(OUT.LEN + n_rotors, OUT.LEN + 2 * n_rotors)

    @staticmethod
    def mean_current(n_rotors: int) -> slice:
        """Columns of the N motor currents of (8) averaged over the period ending at the tick
        (A): what a filtered, averaging ESC current sense reports (zero without K_q0)."""
        return slice(OUT.LEN + 2 * n_rotors, OUT.LEN + 3 * n_rotors)

    @staticmethod
    def size(n_rotors: int) -> int:
        """Length of the output vector for N rotors."""
        return OUT.LEN + 3 * n_rotors


CONTACT_COURANT = 2.0
"""Largest h·λ of an RK4 sub-step in contact, λ the contact rate bound (1/s): the sum over the
touching vertices of their largest velocity gain (regularised friction μ F_n / v_ε, normal
damping λ_HC δⁿ) times the largest inverse effective mass of the vertex, 1/𝓜 + |p|²/λmin(𝓘).
The bound exceeds the fastest mode it stands for (about 1.4 times for a box on four feet), and
RK4 damps decaying modes monotonically up to h·λ = 2.79; at 2 the friction's microsecond
transients die within a few sub-steps and the slow motion is that of a fine integration (the
tests: a resting box's creep under a yaw couple to 3e-7 of the closed form, a friction wall hit
to 1e-5 of a 1e-6 s integration, both unchanged from h·λ = 1)."""


def state_size(n_rotors: int) -> int:
    """Length of the state vector for N rotors."""
    return 13 + n_rotors


@njit(cache=True)
def _deriv(x: FloatArray, cmd: FloatArray, t: float, par: FloatArray, B: FloatArray,
           Br: FloatArray, lo: FloatArray, hi: FloatArray, motor: FloatArray, hull: FloatArray,
           planes: FloatArray, applied: FloatArray, wind: FloatArray, xdot: FloatArray,
           out: FloatArray, stage: FloatArray, side: int,
           record: bool) -> None:  # pragma: no cover - compiled
    """State derivative ``xdot`` at (x, t); ``stage`` always receives the wrench parts, the
    control wrench, the specific force, ω and the contact rate bound (layout of
    :data:`_STAGE_LEN`), then the rotor speeds and the motor currents of (8) (zero for a rotor
    without K_q0); with ``record`` the contact details and ω̇ of the rotors go to ``out``.

    ``side`` says which limit a step load takes at its switching times: +1 the right limit (a
    stage at the start of a sub-step), −1 the left limit (a stage at its end), 0 both ends
    inclusive; so that a load switching at a sub-step boundary acts in exactly the sub-steps
    after it."""
    n = B.shape[1]
    mass = par[0]
    g = par[1]
    taum = par[2]
    fixed = par[27] > 0.5
    qn = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    qw = x[6] / qn
    qx = x[7] / qn
    qy = x[8] / qn
    qz = x[9] / qn
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    wx = x[10]
    wy = x[11]
    wz = x[12]

    for j in range(_STAGE_LEN):
        stage[j] = 0.0
    # rotors: first-order lag towards the clipped command, then τ = B ω² + B_r ω̇
    tau = np.zeros(6)
    for i in range(n):
        c = cmd[i]
        if c <= 0.0:
            target = 0.0
        else:
            target = min(max(c, lo[i]), hi[i])
        w = x[13 + i]
        wd = 0.0
        if taum > 0.0:
            wd = (target - w) / taum
            # the motor torque k_Q ω² + I_r ω̇ cannot exceed the peak of the current model (8)
            qpk = motor[2, i]
            ir = motor[1, i]
            if ir > 0.0 and qpk < 1e300:
                aero = motor[0, i] * w * w
                wd_hi = (qpk - aero) / ir
                wd_lo = (-qpk - aero) / ir
                if wd > wd_hi:
                    wd = wd_hi
                elif wd < wd_lo:
                    wd = wd_lo
        xdot[13 + i] = wd
        if record:
            out[_OUT_LEN + i] = wd
        stage[_STAGE_LEN + i] = w
        # the motor current of (8) for the rotor torque Q = k_Q ω² + I_r ω̇, inverted with the
        # root nearest zero and odd in Q (braking); at or beyond the peak torque the peak current
        k0 = motor[3, i]
        cur = 0.0
        if k0 > 0.0:
            q = motor[0, i] * w * w + motor[1, i] * wd
            qa = abs(q)
            k1 = motor[4, i]
            disc = k0 * k0 + 4.0 * k1 * qa
            if disc > 0.0:
                cur = 2.0 * qa / (k0 + math.sqrt(disc))
            else:
                cur = k0 / (2.0 * abs(k1))
            if q < 0.0:
                cur = -cur
        stage[_STAGE_LEN + n + i] = cur
        w2 = w * w
        for j in range(6):
            tau[j] += B[j, i] * w2 + Br[j, i] * wd

    if record:
        for j in range(_OUT_INSTANT):
            out[j] = 0.0
        out[37] = -1.0
    fe0 = 0.0
    fe1 = 0.0
    fe2 = 0.0
    me0 = 0.0
    me1 = 0.0
    me2 = 0.0
    if not fixed:
        vx = x[3]
        vy = x[4]
        vz = x[5]
        # contacts of the hull vertices with the planes
        fmax = 0.0
        fsum = 0.0
        rate = 0.0
        for a in range(hull.shape[0]):
            px = hull[a, 0]
            py = hull[a, 1]
            pz = hull[a, 2]
            xw0 = x[0] + r00 * px + r01 * py + r02 * pz
            xw1 = x[1] + r10 * px + r11 * py + r12 * pz
            xw2 = x[2] + r20 * px + r21 * py + r22 * pz
            for p in range(planes.shape[0]):
                nx = planes[p, 0]
                ny = planes[p, 1]
                nz = planes[p, 2]
                s = nx * xw0 + ny * xw1 + nz * xw2 + planes[p, 3]
                if s >= 0.0:
                    continue
                # vertex velocity v + R (ω × p)
                cx = wy * pz - wz * py
                cy = wz * px - wx * pz
                cz = wx * py - wy * px
                vv0 = vx + r00 * cx + r01 * cy + r02 * cz
                vv1 = vy + r10 * cx + r11 * cy + r12 * cz
                vv2 = vz + r20 * cx + r21 * cy + r22 * cz
                vn = nx * vv0 + ny * vv1 + nz * vv2
                delta = -s
                ddot = -vn
                dn = delta ** planes[p, 5]
                fn = dn * (planes[p, 4] + planes[p, 6] * ddot)
                if fn <= 0.0:
                    continue
                vt0 = vv0 - vn * nx
                vt1 = vv1 - vn * ny
                vt2 = vv2 - vn * nz
                mu = planes[p, 7]
                veps = planes[p, 8]
                den = math.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2 + veps * veps)
                ft = -mu * fn / den
                # the fastest velocity mode this contact can drive: its largest velocity gain,
                # friction μ F_n / v_ε or normal damping λ δⁿ, over the smallest effective mass
                # of the vertex, 1/m_eff <= 1/𝓜 + |p|²/λmin(𝓘)
                gain = mu * fn / veps if veps > 0.0 else 0.0
                gain = max(gain, planes[p, 6] * dn)
                rate += gain * (par[_P_MINV] + (px * px + py * py + pz * pz) * par[_P_IMIN_INV])
                fw0 = fn * nx + ft * vt0
                fw1 = fn * ny + ft * vt1
                fw2 = fn * nz + ft * vt2
                fb0 = r00 * fw0 + r10 * fw1 + r20 * fw2
                fb1 = r01 * fw0 + r11 * fw1 + r21 * fw2
                fb2 = r02 * fw0 + r12 * fw1 + r22 * fw2
                stage[0] += fb0
                stage[1] += fb1
                stage[2] += fb2
                stage[3] += py * fb2 - pz * fb1
                stage[4] += pz * fb0 - px * fb2
                stage[5] += px * fb1 - py * fb0
                if record:
                    out[33] += 1.0
                    out[34] += fn * px
                    out[35] += fn * py
                    out[36] += fn * pz
                    fsum += fn
                    if fn > fmax:
                        fmax = fn
                        out[37] = p
                    if delta > out[38]:
                        out[38] = delta
        stage[36] = rate
        if record and fsum > 0.0:
            out[34] /= fsum
            out[35] /= fsum
            out[36] /= fsum
        # linear drag on the relative airspeed, at the body origin
        ar0 = vx - wind[0]
        ar1 = vy - wind[1]
        ar2 = vz - wind[2]
        stage[6] = -par[24] * (r00 * ar0 + r10 * ar1 + r20 * ar2)
        stage[7] = -par[25] * (r01 * ar0 + r11 * ar1 + r21 * ar2)
        stage[8] = -par[26] * (r02 * ar0 + r12 * ar1 + r22 * ar2)
        # applied loads and pushes
        for k in range(applied.shape[0]):
            t0 = applied[k, 1]
            t1 = applied[k, 2]
            # switching times are matched within 1 ns: tick times k Δt carry rounding
            if side > 0:
                if t < t0 - 1e-9 or t >= t1 - 1e-9:
                    continue
            elif side < 0:
                if t <= t0 + 1e-9 or t > t1 + 1e-9:
                    continue
            elif t < t0 or t > t1:
                continue
            sc = 1.0
            if applied[k, 0] > 0.5:
                sc = math.sin(math.pi * (t - t0) / (t1 - t0))
            fw0 = sc * applied[k, 3]
            fw1 = sc * applied[k, 4]
            fw2 = sc * applied[k, 5]
            fb0 = r00 * fw0 + r10 * fw1 + r20 * fw2
            fb1 = r01 * fw0 + r11 * fw1 + r21 * fw2
            fb2 = r02 * fw0 + r12 * fw1 + r22 * fw2
            px = applied[k, 6]
            py = applied[k, 7]
            pz = applied[k, 8]
            base = 12 if applied[k, 9] < 0.5 else 18
            stage[base] += fb0
            stage[base + 1] += fb1
            stage[base + 2] += fb2
            stage[base + 3] += py * fb2 - pz * fb1
            stage[base + 4] += pz * fb0 - px * fb2
            stage[base + 5] += px * fb1 - py * fb0
        # the external wrench: contact + drag + loads + pushes
        fe0 = stage[0] + stage[6] + stage[12] + stage[18]
        fe1 = stage[1] + stage[7] + stage[13] + stage[19]
        fe2 = stage[2] + stage[8] + stage[14] + stage[20]
        me0 = stage[3] + stage[9] + stage[15] + stage[21]
        me1 = stage[4] + stage[10] + stage[16] + stage[22]
        me2 = stage[5] + stage[11] + stage[17] + stage[23]

    for j in range(6):
        stage[24 + j] = tau[j]
    stage[30] = (tau[0] + fe0) / mass
    stage[31] = (tau[1] + fe1) / mass
    stage[32] = (tau[2] + fe2) / mass
    stage[33] = wx
    stage[34] = wy
    stage[35] = wz
    if record:
        for j in range(33):
            out[j] = stage[j]

    if fixed:
        for j in range(13):
            xdot[j] = 0.0
        return
    # eq. (1)
    ft0 = tau[0] + fe0
    ft1 = tau[1] + fe1
    ft2 = tau[2] + fe2
    xdot[0] = x[3]
    xdot[1] = x[4]
    xdot[2] = x[5]
    xdot[3] = (r00 * ft0 + r01 * ft1 + r02 * ft2) / mass
    xdot[4] = (r10 * ft0 + r11 * ft1 + r12 * ft2) / mass
    xdot[5] = (r20 * ft0 + r21 * ft1 + r22 * ft2) / mass + g
    # eq. (2): m_g = M g r_g × (Rᵀ e3), Rᵀ e3 = third row of R
    mg = mass * g
    gx = par[3]
    gy = par[4]
    gz = par[5]
    mg0 = mg * (gy * r22 - gz * r21)
    mg1 = mg * (gz * r20 - gx * r22)
    mg2 = mg * (gx * r21 - gy * r20)
    iw0 = par[6] * wx + par[7] * wy + par[8] * wz
    iw1 = par[9] * wx + par[10] * wy + par[11] * wz
    iw2 = par[12] * wx + par[13] * wy + par[14] * wz
    t0_ = mg0 + (iw1 * wz - iw2 * wy) + tau[3] + me0
    t1_ = mg1 + (iw2 * wx - iw0 * wz) + tau[4] + me1
    t2_ = mg2 + (iw0 * wy - iw1 * wx) + tau[5] + me2
    xdot[10] = par[15] * t0_ + par[16] * t1_ + par[17] * t2_
    xdot[11] = par[18] * t0_ + par[19] * t1_ + par[20] * t2_
    xdot[12] = par[21] * t0_ + par[22] * t1_ + par[23] * t2_
    # eq. (3): q̇ = ½ q ⊗ (0, ω) on the stored (unnormalised) quaternion
    aw = x[6]
    ax = x[7]
    ay = x[8]
    az = x[9]
    xdot[6] = 0.5 * (-ax * wx - ay * wy - az * wz)
    xdot[7] = 0.5 * (aw * wx + ay * wz - az * wy)
    xdot[8] = 0.5 * (aw * wy - ax * wz + az * wx)
    xdot[9] = 0.5 * (aw * wz + ax * wy - ay * wx)


@njit(cache=True)
def _advance(x: FloatArray, cmd: FloatArray, t0: float, dt: float, par: FloatArray,
             B: FloatArray, Br: FloatArray, lo: FloatArray, hi: FloatArray, motor: FloatArray,
             hull: FloatArray,
             planes: FloatArray, applied: FloatArray, wind: FloatArray, out: FloatArray,
             work: FloatArray) -> None:  # pragma: no cover - compiled
    m = x.shape[0]
    n = B.shape[1]
    nsub = int(par[28])
    fixed = par[27] > 0.5
    if par[2] <= 0.0:
        # ideal motors follow the clipped command at once
        for i in range(n):
            c = cmd[i]
            x[13 + i] = 0.0 if c <= 0.0 else min(max(c, lo[i]), hi[i])
    if not fixed and planes.shape[0] > 0:
        speed = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5]) + par[29] * math.sqrt(
            x[10] * x[10] + x[11] * x[11] + x[12] * x[12])
        margin = 2.0 * speed * dt + 2e-3
        qn = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        qw = x[6] / qn
        qx = x[7] / qn
        qy = x[8] / qn
        qz = x[9] / qn
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        for p in range(planes.shape[0]):
            near = False
            for a in range(hull.shape[0]):
                px = hull[a, 0]
                py = hull[a, 1]
                pz = hull[a, 2]
                s = (planes[p, 0] * (x[0] + r00 * px + r01 * py + r02 * pz)
                     + planes[p, 1] * (x[1] + r10 * px + r11 * py + r12 * pz)
                     + planes[p, 2] * (x[2] + r20 * px + r21 * py + r22 * pz) + planes[p, 3])
                if s < margin:
                    near = True
                    break
            if near:
                k = math.ceil(dt / planes[p, 9] - 1e-9)
                if k > nsub:
                    nsub = k
    h_max = dt / nsub
    courant = par[_P_COURANT]
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xt = work[4]
    s1 = work[5]
    s2 = work[6]
    s3 = work[7]
    s4 = work[8]
    acc = work[9]
    n_acc = _STAGE_LEN + 2 * n
    for j in range(n_acc):
        acc[j] = 0.0
    # sub-steps of at most h_max, shortened while a contact drives a velocity mode faster than
    # courant / h (stiff regularised friction, heavy damping): explicit RK4 stays stable and
    # accurate there instead of chattering; the last one ends exactly at t0 + dt
    done = 0.0
    count = 0
    while True:
        t = t0 + done
        _deriv(x, cmd, t, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k1, out, s1,
               1, False)
        h = h_max
        if s1[36] * h > courant:
            h = courant / s1[36]
        rest = dt - done
        last = h >= rest * (1.0 - 1e-9)
        if last:
            h = rest
        for j in range(m):
            xt[j] = x[j] + 0.5 * h * k1[j]
        _deriv(xt, cmd, t + 0.5 * h, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k2,
               out, s2, 0, False)
        for j in range(m):
            xt[j] = x[j] + 0.5 * h * k2[j]
        _deriv(xt, cmd, t + 0.5 * h, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k3,
               out, s3, 0, False)
        for j in range(m):
            xt[j] = x[j] + h * k3[j]
        _deriv(xt, cmd, t + h, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k4, out,
               s4, -1, False)
        for j in range(m):
            x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        # the same quadrature for the tick means: what the state integrated (index 36, the
        # contact rate bound, is not a mean)
        for j in range(n_acc):
            acc[j] += h / 6.0 * (s1[j] + 2.0 * s2[j] + 2.0 * s3[j] + s4[j])
        qn = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        for j in range(6, 10):
            x[j] /= qn
        for i in range(n):
            if x[13 + i] < 0.0:
                x[13 + i] = 0.0
        count += 1
        if last:
            break
        done += h
    _deriv(x, cmd, t0 + dt, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k1, out, s1,
           0, True)
    for j in range(_STAGE_LEN - 1):
        out[_OUT_INSTANT + j] = acc[j] / dt
    for j in range(2 * n):
        out[_OUT_LEN + n + j] = acc[_STAGE_LEN + j] / dt
    out[39] = count


def _motor_constants(vehicle: Vehicle, purpose: str) -> tuple[FloatArray, FloatArray]:
    k0 = np.empty(vehicle.n_rotors)
    k1 = np.empty(vehicle.n_rotors)
    for j, rotor in enumerate(vehicle.rotors):
        group = vehicle.propulsion[rotor.group]
        if group.k_q0 is None:
            where = f"{vehicle.source}: " if vehicle.source else ""
            raise VehicleError(
                f"{where}propulsion.{rotor.group}.k_q0: needed for {purpose} of rotor {j}, "
                "got no value"
            )
        k0[j] = group.k_q0
        k1[j] = group.k_q1 or 0.0
    return k0, k1


def contact_points(vehicle: Vehicle) -> FloatArray:
    """(k, 3) the body points that touch planes (m, body FRD): the hull's vertices, or the rotor
    centres and the body origin for a vehicle without a hull."""
    if vehicle.hull is not None:
        return np.asarray(vehicle.hull.vertices, dtype=float)
    return np.vstack([vehicle.positions, np.zeros((1, 3))])


def peak_motor_torque(vehicle: Vehicle) -> FloatArray:
    """(N,) largest |Q| the current model (8) can produce (N·m): ``K_q0² / (4 |K_q1|)`` for
    K_q1 < 0, unlimited (inf) otherwise or without K_q0."""
    out = np.full(vehicle.n_rotors, np.inf)
    for j, rotor in enumerate(vehicle.rotors):
        g = vehicle.propulsion[rotor.group]
        if g.k_q0 is not None and g.k_q1 is not None and g.k_q1 < 0:
            out[j] = g.k_q0**2 / (4.0 * abs(g.k_q1))
    return out


def motor_current(vehicle: Vehicle, rotor_speed: ArrayLike,
                  rotor_accel: ArrayLike) -> tuple[FloatArray, int]:
    """Motor currents that produce the rotor torques ``Q = k_Q ω² + I_r ω̇`` through eq. (8).

    The motor model is (8) for driving currents and its odd extension for braking,
    ``Q = (K_q0 + K_q1 |i|) i``, inverted with the root nearest zero:
    ``i = sign(Q) 2 |Q| / (K_q0 + √(K_q0² + 4 K_q1 |Q|))``. The simulated rotors never ask for
    more than the model's peak torque (the kernel limits ω̇); should a torque still lie beyond it
    (K_q1 < 0), the current is held at the peak current ``K_q0 / (2 |K_q1|)`` and counted.

    Args:
        vehicle: gives k_Q, I_r, K_q0, K_q1 per rotor.
        rotor_speed: (n, N) ω (rad/s).
        rotor_accel: (n, N) ω̇ (rad/s²).

    Returns:
        ``(current (n, N) in A, number of saturated samples)``.

    Raises:
        VehicleError: a group has no K_q0.
    """
    w = np.atleast_2d(np.asarray(rotor_speed, dtype=float))
    wd = np.atleast_2d(np.asarray(rotor_accel, dtype=float))
    q = w * w * vehicle.k_q + wd * vehicle.i_r
    k0, k1 = _motor_constants(vehicle, "the motor currents")
    qa = np.abs(q)
    disc = k0 * k0 + 4.0 * k1 * qa
    # at the peak torque itself the discriminant is zero up to rounding
    bad = disc < -1e-9 * k0 * k0
    root = np.sqrt(np.maximum(disc, 0.0))
    i = np.sign(q) * 2.0 * qa / (k0 + root)
    peak_i = k0 / (2.0 * np.abs(np.where(k1 < 0.0, k1, 1.0)))
    i = np.where(bad, np.sign(q) * np.broadcast_to(peak_i, i.shape), i)
    return i, int(np.count_nonzero(bad))


@dataclass
class Physics:
    """The compiled physics of one vehicle in one environment.

    Build it with :meth:`build`; call :meth:`advance` once per control period. The values of the
    last advance (wrench parts, specific force, contact data, rotor accelerations) are in
    :attr:`out`, indexed by :class:`OUT`.

    Attributes:
        vehicle: the simulated vehicle (the truth).
        planes: contact planes.
        applied: applied loads and pushes.
        fixed: True when the vehicle is bolted down (stand tests).
        gravity: g (m/s²).
        par, B, Br, lo, hi, motor, hull, plane_table, applied_table: the packed kernel inputs
            (``motor`` is (5, N): k_Q, I_r, the peak torque of (8), K_q0 and K_q1 per rotor,
            K_q0 = 0 where the vehicle file has no current model).
        out: (76 + 3N,) output vector of the last advance (:class:`OUT`).
        work: scratch rows of the kernel.
    """

    vehicle: Vehicle
    planes: tuple[Plane, ...]
    applied: tuple[AppliedForce, ...]
    fixed: bool
    gravity: float
    par: FloatArray
    B: FloatArray
    Br: FloatArray
    lo: FloatArray
    hi: FloatArray
    motor: FloatArray
    hull: FloatArray
    plane_table: FloatArray
    applied_table: FloatArray
    out: FloatArray
    work: FloatArray

    @classmethod
    def build(
        cls,
        vehicle: Vehicle,
        planes: tuple[Plane, ...] | list[Plane] = (),
        applied: tuple[AppliedForce, ...] | list[AppliedForce] = (),
        *,
        fixed: bool = False,
        gravity: float = GRAVITY,
        coarse_steps: int = 1,
        contact_courant: float = CONTACT_COURANT,
    ) -> Physics:
        """Pack a vehicle and its environment for the kernel.

        The contact points are the hull vertices (``Vehicle.hull``); a vehicle without a hull
        touches with its rotor centres and body origin.

        Args:
            vehicle: the simulated vehicle.
            planes: contact planes.
            applied: applied loads and pushes.
            fixed: True when the vehicle is bolted down.
            gravity: g (m/s²).
            coarse_steps: RK4 steps per period in free flight.
            contact_courant: largest h × (contact rate bound) of a sub-step in contact, see
                :data:`CONTACT_COURANT`.

        Raises:
            VehicleError: missing k_T/k_Q (needed for B).
        """
        n = vehicle.n_rotors
        par = np.zeros(_P_LEN)
        par[_P_MASS] = vehicle.mass
        par[_P_G] = gravity
        par[_P_TAU] = vehicle.motor_time_constant or 0.0
        par[_P_COG:_P_COG + 3] = vehicle.cog
        par[_P_I:_P_I + 9] = np.asarray(vehicle.inertia, dtype=float).ravel()
        par[_P_IINV:_P_IINV + 9] = np.linalg.inv(vehicle.inertia).ravel()
        if vehicle.drag is not None:
            par[_P_DRAG:_P_DRAG + 3] = vehicle.drag
        par[_P_FIXED] = 1.0 if fixed else 0.0
        par[_P_COARSE] = max(1, int(coarse_steps))
        hull = np.ascontiguousarray(contact_points(vehicle))
        par[_P_RMAX] = float(np.max(np.linalg.norm(hull, axis=1)))
        par[_P_MINV] = 1.0 / vehicle.mass
        par[_P_IMIN_INV] = 1.0 / float(np.linalg.eigvalsh(
            0.5 * (np.asarray(vehicle.inertia, dtype=float)
                   + np.asarray(vehicle.inertia, dtype=float).T)).min())
        if not contact_courant > 0.0:
            raise ConfigError(f"contact_courant: expected a positive number, got {contact_courant}")
        par[_P_COURANT] = contact_courant
        lo = np.zeros(n)
        hi = np.full(n, np.inf)
        for i, r in enumerate(vehicle.rotors):
            g = vehicle.propulsion[r.group]
            if g.speed_min is not None:
                lo[i] = g.speed_min
            if g.speed_max is not None:
                hi[i] = g.speed_max
        try:
            b = np.ascontiguousarray(vehicle.allocation())
        except VehicleError as err:
            raise VehicleError(f"{err} (the simulator needs k_t and k_q of every rotor)") from None
        # k_Q, I_r, the peak torque of (8), K_q0 and K_q1 per rotor (K_q0 = 0: no current model)
        k0 = np.zeros(n)
        k1 = np.zeros(n)
        for i, r in enumerate(vehicle.rotors):
            g = vehicle.propulsion[r.group]
            if g.k_q0 is not None and g.k_q0 > 0:
                k0[i] = g.k_q0
                k1[i] = g.k_q1 or 0.0
        motor = np.vstack([vehicle.k_q, vehicle.i_r, peak_motor_torque(vehicle), k0, k1])
        pt = plane_table(tuple(planes)) if planes else np.zeros((0, PLANE_COLUMNS))
        at = applied_table(tuple(applied)) if applied else np.zeros((0, APPLIED_COLUMNS))
        m = state_size(n)
        return cls(
            vehicle=vehicle, planes=tuple(planes), applied=tuple(applied), fixed=fixed,
            gravity=gravity, par=par, B=b,
            Br=np.ascontiguousarray(vehicle.rotor_accel_matrix()), lo=lo, hi=hi,
            motor=np.ascontiguousarray(motor), hull=hull,
            plane_table=np.ascontiguousarray(pt), applied_table=np.ascontiguousarray(at),
            out=np.zeros(OUT.size(n)), work=np.zeros((10, max(m, _STAGE_LEN + 2 * n))),
        )

    @property
    def n_rotors(self) -> int:
        """N."""
        return self.vehicle.n_rotors

    def initial_state(
        self,
        position: ArrayLike = (0.0, 0.0, 0.0),
        velocity: ArrayLike = (0.0, 0.0, 0.0),
        attitude: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        omega: ArrayLike = (0.0, 0.0, 0.0),
        rotor_speed: ArrayLike | None = None,
    ) -> FloatArray:
        """A state vector (13 + N); rotors at rest unless given."""
        x = np.zeros(state_size(self.n_rotors))
        x[0:3] = np.asarray(position, dtype=float)
        x[3:6] = np.asarray(velocity, dtype=float)
        x[6:10] = quat_normalize(np.asarray(attitude, dtype=float))
        x[10:13] = np.asarray(omega, dtype=float)
        if rotor_speed is not None:
            x[13:] = np.asarray(rotor_speed, dtype=float)
        return x

    def advance(self, x: FloatArray, cmd: FloatArray, t: float, dt: float,
                wind: FloatArray) -> None:
        """Advance ``x`` in place from t to t + dt (s) holding the rotor commands ``cmd`` (rad/s).

        Args:
            x: (13 + N,) state, updated in place.
            cmd: (N,) rotor speed commands (rad/s); <= 0 switches a motor off.
            t: start time (s); the applied forces depend on it.
            dt: period (s).
            wind: (3,) wind velocity (m/s, NED) held over the period.
        """
        _advance(x, cmd, t, dt, self.par, self.B, self.Br, self.lo, self.hi, self.motor, self.hull,
                 self.plane_table, self.applied_table, wind, self.out, self.work)

    def evaluate(self, x: FloatArray, cmd: FloatArray, t: float,
                 wind: FloatArray) -> FloatArray:
        """The state derivative (13 + N,) at (x, cmd, t), filling :attr:`out` as a side effect
        (the ``MEAN_*`` block with the values at this instant)."""
        xdot = np.zeros_like(x)
        n = self.n_rotors
        stage = np.zeros(_STAGE_LEN + 2 * n)
        _deriv(x, cmd, t, self.par, self.B, self.Br, self.lo, self.hi, self.motor, self.hull,
               self.plane_table, self.applied_table, wind, xdot, self.out, stage, 0, True)
        # no period has ended here: the means are the values at this instant
        self.out[_OUT_INSTANT:_OUT_LEN] = stage[:_STAGE_LEN - 1]
        self.out[_OUT_LEN + n:_OUT_LEN + 3 * n] = stage[_STAGE_LEN:]
        return xdot
