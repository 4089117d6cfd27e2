"""The compiled kernel of the simulator physics (numba, ``cache=True``).

:func:`advance` integrates one control period with RK4 sub-steps; :func:`deriv` is the state
derivative, built from one sub-kernel per part of the physics: the rotors and motors
(:func:`_rotors`), the Hunt–Crossley contacts (:func:`_contacts`), the drag on the relative
airspeed (:func:`_drag`), the applied loads and pushes (:func:`_applied`) and the rigid body,
eqs. (1)-(3) (:func:`_rigid_body`). The equations, the sub-stepping and the tick means are
described in :mod:`wrenchid.sim.physics`, which packs the inputs (:class:`~wrenchid.sim.physics.
Physics`) and names the outputs (:class:`~wrenchid.sim.physics.OUT`).

Inputs (all float64, C-contiguous): ``par`` the packed parameters (indices ``P_*``), ``B`` and
``Br`` (6, N), ``lo``/``hi`` (N,) the command limits, ``motor`` (5, N) k_Q, I_r, the peak torque
of (8), K_q0 and K_q1, ``hull`` (k, 3) the contact points, ``planes`` and ``applied`` the tables of
:func:`wrenchid.sim.contact.plane_table` and :func:`wrenchid.sim.forces.applied_table`, ``wind``
(3,) the wind velocity (m/s, NED).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["OUT_INSTANT", "OUT_LEN", "P_LEN", "STAGE_LEN", "advance", "deriv"]

FloatArray = NDArray[np.float64]
Rotation = tuple[float, float, float, float, float, float, float, float, float]
Vec3 = tuple[float, float, float]

# packed parameter vector
P_MASS, P_G, P_TAU, P_COG, P_I, P_IINV, P_DRAG, P_FIXED, P_COARSE, P_RMAX = (
    0, 1, 2, 3, 6, 15, 24, 27, 28, 29)
P_MINV, P_IMIN_INV, P_COURANT = 30, 31, 32
P_LEN = 33

OUT_INSTANT = 40
"""Length of the block of instantaneous values at the start of the output vector."""
STAGE_LEN = 37
"""Per-evaluation values of fixed length: the 33 wrench/specific-force values in the output
layout, ω (3) and the contact rate bound (1/s); followed in the stage arrays by the N rotor
speeds and the N motor currents of the evaluation (so a stage holds 37 + 2N values)."""
OUT_LEN = OUT_INSTANT + STAGE_LEN - 1
"""Length of the output vector before its three blocks of N rotor values."""


@njit(cache=True, inline="always")
def _rotation(qw: float, qx: float, qy: float, qz: float) -> Rotation:  # pragma: no cover
    """R (body -> world) of the quaternion (w, x, y, z) after normalising it, row-major."""
    qn = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw = qw / qn
    qx = qx / qn
    qy = qy / qn
    qz = qz / qn
    return (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
            2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
            2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))


@njit(cache=True, inline="always")
def _rotor_accel(c: float, w: float, lo: float, hi: float, taum: float, k_q: float, i_r: float,
                 q_peak: float) -> float:  # pragma: no cover - compiled
    """ω̇ of a rotor at speed w commanded c: the first-order lag towards the command clipped
    to [lo, hi] (c <= 0: off), its motor torque k_Q ω² + I_r ω̇ within the peak of (8); zero
    for ideal motors (taum = 0)."""
    if c <= 0.0:
        target = 0.0
    else:
        target = min(max(c, lo), hi)
    wd = 0.0
    if taum > 0.0:
        wd = (target - w) / taum
        if i_r > 0.0 and q_peak < 1e300:
            aero = k_q * w * w
            wd_hi = (q_peak - aero) / i_r
            wd_lo = (-q_peak - aero) / i_r
            if wd > wd_hi:
                wd = wd_hi
            elif wd < wd_lo:
                wd = wd_lo
    return wd


@njit(cache=True, inline="always")
def _motor_current(w: float, wd: float, k_q: float, i_r: float, k0: float,
                   k1: float) -> float:  # pragma: no cover - compiled
    """The current of (8) for the rotor torque Q = k_Q ω² + I_r ω̇, inverted with the root
    nearest zero and odd in Q (braking); at or beyond the peak torque the peak current; zero
    without K_q0 (k0 = 0)."""
    cur = 0.0
    if k0 > 0.0:
        q = k_q * w * w + i_r * wd
        qa = abs(q)
        disc = k0 * k0 + 4.0 * k1 * qa
        if disc > 0.0:
            cur = 2.0 * qa / (k0 + math.sqrt(disc))
        else:
            cur = k0 / (2.0 * abs(k1))
        if q < 0.0:
            cur = -cur
    return cur


@njit(cache=True, inline="always")
def _plane_force(planes: FloatArray, p: int, delta: float, vv0: float, vv1: float,
                 vv2: float) -> tuple[float, float, float, float, float]:  # pragma: no cover
    """The Hunt–Crossley force (world) on a vertex ``delta`` deep in plane p moving at vv:
    (F_n, the force (3), the largest velocity gain of the contact: friction μ F_n / v_ε or
    normal damping λ δⁿ); F_n <= 0 when the plane pulls (no contact force)."""
    nx = planes[p, 0]
    ny = planes[p, 1]
    nz = planes[p, 2]
    vn = nx * vv0 + ny * vv1 + nz * vv2
    ddot = -vn
    dn = delta ** planes[p, 5]
    fn = dn * (planes[p, 4] + planes[p, 6] * ddot)
    if fn <= 0.0:
        return fn, 0.0, 0.0, 0.0, 0.0
    vt0 = vv0 - vn * nx
    vt1 = vv1 - vn * ny
    vt2 = vv2 - vn * nz
    mu = planes[p, 7]
    veps = planes[p, 8]
    den = math.sqrt(vt0 * vt0 + vt1 * vt1 + vt2 * vt2 + veps * veps)
    ft = -mu * fn / den
    gain = mu * fn / veps if veps > 0.0 else 0.0
    gain = max(gain, planes[p, 6] * dn)
    return fn, fn * nx + ft * vt0, fn * ny + ft * vt1, fn * nz + ft * vt2, gain


@njit(cache=True, inline="always")
def _contacts(x: FloatArray, rot: Rotation, m_inv: float, i_min_inv: float, hull: FloatArray,
              planes: FloatArray, out: FloatArray, stage: FloatArray,
              record: bool) -> None:  # pragma: no cover - compiled
    """Hunt–Crossley contacts of the hull vertices with the planes: the wrench (body) to
    ``stage[0:6]``, the contact rate bound to ``stage[36]``; with ``record`` the number of
    touching vertices, the force-weighted point, the plane of the largest force and the deepest
    penetration to ``out``. ``m_inv`` is 1/𝓜, ``i_min_inv`` 1/λmin(𝓘)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
    vx = x[3]
    vy = x[4]
    vz = x[5]
    wx = x[10]
    wy = x[11]
    wz = x[12]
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
            fn, fw0, fw1, fw2, gain = _plane_force(planes, p, -s, vv0, vv1, vv2)
            if fn <= 0.0:
                continue
            # the fastest velocity mode this contact can drive: its largest velocity gain over
            # the smallest effective mass of the vertex, 1/m_eff <= 1/𝓜 + |p|²/λmin(𝓘)
            rate += gain * (m_inv + (px * px + py * py + pz * pz) * i_min_inv)
            delta = -s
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


@njit(cache=True, inline="always")
def _drag(v0: float, v1: float, v2: float, rot: Rotation, wind: FloatArray,
          par: FloatArray) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """Linear drag (body) on the relative airspeed v − v_w, at the body origin."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
    ar0 = v0 - wind[0]
    ar1 = v1 - wind[1]
    ar2 = v2 - wind[2]
    return (-par[P_DRAG] * (r00 * ar0 + r10 * ar1 + r20 * ar2),
            -par[P_DRAG + 1] * (r01 * ar0 + r11 * ar1 + r21 * ar2),
            -par[P_DRAG + 2] * (r02 * ar0 + r12 * ar1 + r22 * ar2))


@njit(cache=True, inline="always")
def _applied(t: float, rot: Rotation, applied: FloatArray, stage: FloatArray,
             side: int) -> None:  # pragma: no cover - compiled
    """Applied loads (to ``stage[12:18]``) and pushes (``stage[18:24]``) acting at t; ``side``
    as for :func:`deriv`."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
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


@njit(cache=True, inline="always")
def _rigid_body(x: FloatArray, rot: Rotation, par: FloatArray, f: Vec3, m: Vec3, m_e: Vec3,
                xdot: FloatArray) -> None:  # pragma: no cover - compiled
    """Eqs. (1)-(3): ṙ, r̈, q̇ and ω̇ to ``xdot[0:13]`` under the body force ``f`` (control
    plus external), the control torque ``m`` and the external torque ``m_e`` (body, about the
    body origin)."""
    ft0, ft1, ft2 = f
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
    mass = par[P_MASS]
    g = par[P_G]
    wx = x[10]
    wy = x[11]
    wz = x[12]
    # eq. (1)
    xdot[0] = x[3]
    xdot[1] = x[4]
    xdot[2] = x[5]
    xdot[3] = (r00 * ft0 + r01 * ft1 + r02 * ft2) / mass
    xdot[4] = (r10 * ft0 + r11 * ft1 + r12 * ft2) / mass
    xdot[5] = (r20 * ft0 + r21 * ft1 + r22 * ft2) / mass + g
    # eq. (2): m_g = M g r_g × (Rᵀ e3), Rᵀ e3 = third row of R
    mg = mass * g
    gx = par[P_COG]
    gy = par[P_COG + 1]
    gz = par[P_COG + 2]
    mg0 = mg * (gy * r22 - gz * r21)
    mg1 = mg * (gz * r20 - gx * r22)
    mg2 = mg * (gx * r21 - gy * r20)
    iw0 = par[6] * wx + par[7] * wy + par[8] * wz
    iw1 = par[9] * wx + par[10] * wy + par[11] * wz
    iw2 = par[12] * wx + par[13] * wy + par[14] * wz
    t0_ = mg0 + (iw1 * wz - iw2 * wy) + m[0] + m_e[0]
    t1_ = mg1 + (iw2 * wx - iw0 * wz) + m[1] + m_e[1]
    t2_ = mg2 + (iw0 * wy - iw1 * wx) + m[2] + m_e[2]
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
def deriv(x: FloatArray, cmd: FloatArray, t: float, par: FloatArray, B: FloatArray,
          Br: FloatArray, lo: FloatArray, hi: FloatArray, motor: FloatArray, hull: FloatArray,
          planes: FloatArray, applied: FloatArray, wind: FloatArray, xdot: FloatArray,
          out: FloatArray, stage: FloatArray, side: int,
          record: bool) -> None:  # pragma: no cover - compiled
    """State derivative ``xdot`` at (x, t); ``stage`` always receives the wrench parts, the
    control wrench, the specific force, ω and the contact rate bound (layout of
    :data:`STAGE_LEN`), then the rotor speeds and the motor currents of (8) (zero for a rotor
    without K_q0); with ``record`` the contact details and ω̇ of the rotors go to ``out``.

    ``side`` says which limit a step load takes at its switching times: +1 the right limit (a
    stage at the start of a sub-step), −1 the left limit (a stage at its end), 0 both ends
    inclusive; so that a load switching at a sub-step boundary acts in exactly the sub-steps
    after it."""
    n = B.shape[1]
    fixed = par[P_FIXED] > 0.5
    rot = _rotation(x[6], x[7], x[8], x[9])
    for j in range(STAGE_LEN):
        stage[j] = 0.0
    # rotors: first-order lag towards the clipped command, then τ = B ω² + B_r ω̇
    tau = np.zeros(6)
    for i in range(n):
        w = x[13 + i]
        wd = _rotor_accel(cmd[i], w, lo[i], hi[i], par[P_TAU], motor[0, i], motor[1, i],
                          motor[2, i])
        xdot[13 + i] = wd
        if record:
            out[OUT_LEN + i] = wd
        stage[STAGE_LEN + i] = w
        stage[STAGE_LEN + n + i] = _motor_current(w, wd, motor[0, i], motor[1, i], motor[3, i],
                                                  motor[4, i])
        w2 = w * w
        for j in range(6):
            tau[j] += B[j, i] * w2 + Br[j, i] * wd
    if record:
        for j in range(OUT_INSTANT):
            out[j] = 0.0
        out[37] = -1.0
    fe0 = fe1 = fe2 = me0 = me1 = me2 = 0.0
    if not fixed:
        _contacts(x, rot, par[P_MINV], par[P_IMIN_INV], hull, planes, out, stage, record)
        stage[6], stage[7], stage[8] = _drag(x[3], x[4], x[5], rot, wind, par)
        _applied(t, rot, applied, stage, side)
        # the external wrench: contact + drag + loads + pushes
        fe0 = stage[0] + stage[6] + stage[12] + stage[18]
        fe1 = stage[1] + stage[7] + stage[13] + stage[19]
        fe2 = stage[2] + stage[8] + stage[14] + stage[20]
        me0 = stage[3] + stage[9] + stage[15] + stage[21]
        me1 = stage[4] + stage[10] + stage[16] + stage[22]
        me2 = stage[5] + stage[11] + stage[17] + stage[23]
    for j in range(6):
        stage[24 + j] = tau[j]
    mass = par[P_MASS]
    stage[30] = (tau[0] + fe0) / mass
    stage[31] = (tau[1] + fe1) / mass
    stage[32] = (tau[2] + fe2) / mass
    stage[33] = x[10]
    stage[34] = x[11]
    stage[35] = x[12]
    if record:
        for j in range(33):
            out[j] = stage[j]
    if fixed:
        for j in range(13):
            xdot[j] = 0.0
        return
    _rigid_body(x, rot, par, (tau[0] + fe0, tau[1] + fe1, tau[2] + fe2),
                (tau[3], tau[4], tau[5]), (me0, me1, me2), xdot)


@njit(cache=True, inline="always")
def _substeps(x: FloatArray, dt: float, par: FloatArray, hull: FloatArray,
              planes: FloatArray) -> int:  # pragma: no cover - compiled
    """RK4 steps of the period: ``coarse_steps``, or where a hull vertex is within reach of a
    plane (twice what the vehicle can travel in the period plus 2 mm) enough for that plane's
    ``substep``."""
    nsub = int(par[P_COARSE])
    if par[P_FIXED] > 0.5 or planes.shape[0] == 0:
        return nsub
    speed = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5]) + par[P_RMAX] * math.sqrt(
        x[10] * x[10] + x[11] * x[11] + x[12] * x[12])
    margin = 2.0 * speed * dt + 2e-3
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(x[6], x[7], x[8], x[9])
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
    return nsub


@njit(cache=True, inline="always")
def _renormalise(x: FloatArray, n: int) -> None:  # pragma: no cover - compiled
    """After a sub-step: the quaternion back to unit length, no rotor turning backwards."""
    qn = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    for j in range(6, 10):
        x[j] /= qn
    for i in range(n):
        if x[13 + i] < 0.0:
            x[13 + i] = 0.0


@njit(cache=True)
def advance(x: FloatArray, cmd: FloatArray, t0: float, dt: float, par: FloatArray,
            B: FloatArray, Br: FloatArray, lo: FloatArray, hi: FloatArray, motor: FloatArray,
            hull: FloatArray, planes: FloatArray, applied: FloatArray, wind: FloatArray,
            out: FloatArray, work: FloatArray) -> None:  # pragma: no cover - compiled
    """Advance ``x`` in place from t0 to t0 + dt holding ``cmd``; ``out`` receives the values
    at the end and the means over the period (the layout of :class:`~wrenchid.sim.physics.OUT`)
    and ``out[39]`` the number of sub-steps; ``work`` is (10, ≥ max(13 + N, 37 + 2N)) scratch."""
    m = x.shape[0]
    n = B.shape[1]
    if par[P_TAU] <= 0.0:
        # ideal motors follow the clipped command at once
        for i in range(n):
            c = cmd[i]
            x[13 + i] = 0.0 if c <= 0.0 else min(max(c, lo[i]), hi[i])
    h_max = dt / _substeps(x, dt, par, hull, planes)
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    s1, s2, s3, s4, acc = work[5], work[6], work[7], work[8], work[9]
    for j in range(STAGE_LEN + 2 * n):
        acc[j] = 0.0
    # sub-steps of at most h_max, shortened while a contact drives a velocity mode faster than
    # courant / h (stiff regularised friction, heavy damping): explicit RK4 stays stable and
    # accurate there instead of chattering; the last one ends exactly at t0 + dt
    done = 0.0
    count = 0
    while True:
        t = t0 + done
        deriv(x, cmd, t, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k1, out, s1, 1,
              False)
        h = h_max
        if s1[36] * h > par[P_COURANT]:
            h = par[P_COURANT] / s1[36]
        rest = dt - done
        last = h >= rest * (1.0 - 1e-9)
        if last:
            h = rest
        for j in range(m):
            xt[j] = x[j] + 0.5 * h * k1[j]
        deriv(xt, cmd, t + 0.5 * h, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k2,
              out, s2, 0, False)
        for j in range(m):
            xt[j] = x[j] + 0.5 * h * k2[j]
        deriv(xt, cmd, t + 0.5 * h, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k3,
              out, s3, 0, False)
        for j in range(m):
            xt[j] = x[j] + h * k3[j]
        deriv(xt, cmd, t + h, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k4, out,
              s4, -1, False)
        for j in range(m):
            x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        # the same quadrature for the tick means: what the state integrated (index 36, the
        # contact rate bound, is not a mean)
        for j in range(STAGE_LEN + 2 * n):
            acc[j] += h / 6.0 * (s1[j] + 2.0 * s2[j] + 2.0 * s3[j] + s4[j])
        _renormalise(x, n)
        count += 1
        if last:
            break
        done += h
    deriv(x, cmd, t0 + dt, par, B, Br, lo, hi, motor, hull, planes, applied, wind, k1, out, s1,
          0, True)
    for j in range(STAGE_LEN - 1):
        out[OUT_INSTANT + j] = acc[j] / dt
    for j in range(2 * n):
        out[OUT_LEN + n + j] = acc[STAGE_LEN + j] / dt
    out[39] = count
