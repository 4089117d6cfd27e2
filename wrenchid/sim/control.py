"""The paper's flight controllers for the simulator: eqs. (22), (23), (38), (39) and the DOB limit.

One cascaded controller (Fig. 5) does the work: a position law computes the world-frame control
force f_c, the desired attitude R_d and thrust T follow from ``f_c = −T R_d e3`` (NED, thrust
along −z of the FRD body) and the desired yaw, the attitude law (23) computes the body torque m,
and the wrench [0, 0, −T, m] is allocated to rotor speeds through the pseudo-inverse of the
allocation matrix B of eq. (5). The position laws are

=============  =========================================================================
``Tracking``   the plain cascade of Table III, ``f_c = M r̈_d − M (D1 r̃̇ + K1 r̃) − M g e3``
``Impedance``  eq. (22): ``f_c = M r̈_d + (μ − 1) f̂_e − μ (D_v r̃̇ + K_v r̃) − M g e3``, μ = M/M_v,
               optionally compensated, eq. (38): ``− f̂_d + (μ − 1) f̂_i`` in place of the
               ``(μ − 1) f̂_e`` term, with f̂_e = f̂_d + f̂_i split by a :class:`ForceSplit`
``Dob``        the disturbance-observer controller, the M_v → ∞ limit of (22) with gains
               K_v = M_v K1, D_v = M_v D1: ``f_c = M r̈_d − f̂_e − M (D1 r̃̇ + K1 r̃) − M g e3``
=============  =========================================================================

with r̃ = r − r_d and f̂_e the estimate rotated to the world frame. :class:`AdmittanceController`
adds the virtual system (39) around any of them.

Units of the gains (the consistent reading of (22)-(26)): in (22) μ multiplies D1 and K1, and
the error dynamics (25) ``M_v r̃̈ + D1 r̃̇ + K1 r̃ = f_e + …`` hold exactly when D1 and K1 are a
force per velocity and per metre (N·s/m, N/m). :class:`Impedance` takes them in those units,
as the paper's figures give them (d_v = 0.25 N·s/m, K_v = 2 N/m). Table III gives
K1 = diag(2.25, 2.25, 5.06) s⁻² and D1 = diag(3, 3, 4.5) s⁻¹ per unit mass (critically damped,
ω_n = 1.5 and 2.25 rad/s); they become forces through the mass they belong to: M K1 for the plain
cascade, M_v K1 for :meth:`Impedance.from_tracking`, so that ``μ M_v K1 = M K1`` stays finite as
M_v → ∞ and the DOB limit exists. Likewise the attitude gains c_v = 256 and D2 = 32 of Table III
are per unit inertia (s⁻², s⁻¹): with ẽ = η̃ ε̃ the attitude error dynamics are (26),
``I_v ω̃̇ + I_v D2 ω̃ + I_v c_v ẽ = m_e + (Γ̄ − I) m̃_e``; read as N·m and N·m·s they would put
a pole at −D2/I ≈ −10⁴ rad/s, beyond what any real loop (or a 1 kHz simulation) can run.

Two signs differ from the printed text: the attitude error uses the body-frame error rotation
R̃ = R_dᵀ R (for which −c_v ẽ is restoring; the printed R̃ = R_d Rᵀ is the inverse rotation
expressed in the world frame), and the compensation term of (23) is n = (Iω) × ω + m_g (the
printed n = S(Iω)ω − m_g doubles the CoG torque instead of cancelling it, since m_g enters (2)
with a plus sign).

Everything in :meth:`CascadedController.update` works on plain floats so that a tick costs a
few tens of microseconds: the simulator calls it at 1 kHz and must run 20x faster than real time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from wrenchid.errors import ConfigError
from wrenchid.frames import GRAVITY
from wrenchid.sim.gains import (
    Admittance,
    AttitudeGains,
    Dob,
    ForceSplit,
    Impedance,
    PositionLaw,
    Tracking,
    Vec3,
    positive_number,
)
from wrenchid.sim.interface import ControlInput, ControlOutput
from wrenchid.vehicle import Vehicle

__all__ = [
    "Admittance",
    "AdmittanceController",
    "AttitudeGains",
    "CascadedController",
    "Dob",
    "ForceSplit",
    "Impedance",
    "PositionLaw",
    "Tracking",
    "VirtualSystem",
    "rotate",
]

FloatArray = NDArray[np.float64]
Matrix3 = tuple[float, float, float, float, float, float, float, float, float]
"""A 3x3 matrix as nine floats, row-major (or three columns, flattened)."""


# ---- small float helpers ----------------------------------------------------------------------


def _floats(x: Sequence[float] | FloatArray) -> list[float]:
    """Python floats of a small vector (``tolist`` is the fastest way out of numpy)."""
    if isinstance(x, np.ndarray):
        out: list[float] = x.tolist()
        return out
    return [float(v) for v in x]


def rotate(q: Sequence[float] | FloatArray, v: Sequence[float] | FloatArray) -> Vec3:
    """``R(q) v`` for one unit quaternion (w, x, y, z) and one vector (3,), as floats."""
    w, x, y, z = _floats(q)
    a, b, c = _floats(v)
    # t = 2 q_v × v ; v' = v + w t + q_v × t
    tx = 2.0 * (y * c - z * b)
    ty = 2.0 * (z * a - x * c)
    tz = 2.0 * (x * b - y * a)
    return (
        a + w * tx + (y * tz - z * ty),
        b + w * ty + (z * tx - x * tz),
        c + w * tz + (x * ty - y * tx),
    )


def _desired_axes(b3x: float, b3y: float, b3z: float, yaw: float) -> Matrix3:
    """The columns b1, b2, b3 of R_d (flattened) for the body z axis b3 = −f_c/T (unit) and
    the heading ψ_d."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    # b2 = b3 × (cos ψ, sin ψ, 0)
    b2x = -b3z * sy
    b2y = b3z * cy
    b2z = b3x * sy - b3y * cy
    n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x /= n2
    b2y /= n2
    b2z /= n2
    return (b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x,
            b2x, b2y, b2z, b3x, b3y, b3z)


class VirtualSystem:
    """Per-axis virtual mass-damper-spring ``m ẍ + d ẋ + k x = F``, advanced exactly (ZOH).

    Used for the admittance law (39) and the admittance reflex (43). The force is held constant
    over each step; the discrete transition is the matrix exponential, so the response equals
    the continuous one sampled at the ticks.

    Args:
        mass: (n,) m per axis (kg or kg·m²).
        damping: (n,) d per axis (N·s/m or N·m·s/rad), positive.
        stiffness: (n,) k per axis (N/m or N·m/rad), non-negative.
    """

    def __init__(
        self, mass: Sequence[float], damping: Sequence[float], stiffness: Sequence[float]
    ) -> None:
        self._m = [float(v) for v in mass]
        self._d = [float(v) for v in damping]
        self._k = [float(v) for v in stiffness]
        n = len(self._m)
        if len(self._d) != n or len(self._k) != n:
            raise ConfigError(
                f"VirtualSystem: expected {n} damping and stiffness values, "
                f"got {len(self._d)} and {len(self._k)}"
            )
        self.position = [0.0] * n
        """Virtual positions x (m or rad)."""
        self.velocity = [0.0] * n
        """Virtual velocities ẋ (m/s or rad/s)."""
        self._dt = -1.0
        self._phi: list[tuple[float, float, float, float, float, float]] = []

    def set_state(self, position: Sequence[float], velocity: Sequence[float]) -> None:
        """Set x and ẋ (one value per axis)."""
        self.position = [float(v) for v in position]
        self.velocity = [float(v) for v in velocity]

    def acceleration(self, force: Sequence[float]) -> list[float]:
        """ẍ of the current state under ``force`` (one value per axis)."""
        return [
            (f - d * v - k * x) / m
            for f, m, d, k, x, v in zip(
                force, self._m, self._d, self._k, self.position, self.velocity, strict=False
            )
        ]

    def step(self, force: Sequence[float], dt: float) -> None:
        """Advance by dt (s) with ``force`` held constant."""
        if dt != self._dt:
            self._discretise(dt)
        pos = self.position
        vel = self.velocity
        for i, (a, b, c, d, g0, g1) in enumerate(self._phi):
            x, v, f = pos[i], vel[i], force[i]
            pos[i] = a * x + b * v + g0 * f
            vel[i] = c * x + d * v + g1 * f

    def _discretise(self, dt: float) -> None:
        if not dt > 0.0:
            raise ConfigError(f"control period: expected a positive dt (s), got {dt!r}")
        self._phi = []
        for m, d, k in zip(self._m, self._d, self._k, strict=True):
            aug = np.array([[0.0, 1.0, 0.0], [-k / m, -d / m, 1.0 / m], [0.0, 0.0, 0.0]]) * dt
            e = expm(aug)
            self._phi.append(
                (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]),
                 float(e[0, 2]), float(e[1, 2]))
            )
        self._dt = dt


# ---- the cascade ------------------------------------------------------------------------------


class CascadedController:
    """Cascaded position/attitude controller of Fig. 5 with a selectable position law.

    Args:
        vehicle: the vehicle (mass, inertia, CoG, allocation, rotor speed limits).
        law: :class:`Tracking` (default, Table III), :class:`Impedance` (22)/(38) or :class:`Dob`.
        attitude: attitude gains (23); default Table III.
        max_tilt: largest angle between the commanded thrust and the vertical (rad).
        min_thrust: smallest vertical thrust component commanded (N); default 5 % of the weight.
        rate_feedforward: when True, the desired body rate ω_d and acceleration ω̇_d of (23) are
            obtained by differentiating R_d numerically (low-passed with ``feedforward_tau``);
            when False (default) they are zero, i.e. the attitude loop regulates to R_d.
        feedforward_tau: time constant (s) of the low-pass on ω_d and ω̇_d.

    Raises:
        ConfigError: gains or limits out of range, or a vehicle whose rotors cannot produce the
            thrust and the three torques the cascade commands.
        VehicleError: the vehicle lacks k_t or k_q.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        law: PositionLaw | None = None,
        attitude: AttitudeGains | None = None,
        *,
        max_tilt: float = math.radians(45.0),
        min_thrust: float | None = None,
        rate_feedforward: bool = False,
        feedforward_tau: float = 0.02,
    ) -> None:
        self.vehicle = vehicle
        self.law: PositionLaw = law if law is not None else Tracking()
        self.attitude = attitude if attitude is not None else AttitudeGains()
        if not 0.0 < max_tilt < math.pi / 2:
            raise ConfigError(f"max_tilt: expected an angle in (0, π/2) rad, got {max_tilt!r}")
        self._tan_tilt = math.tan(max_tilt)
        m = float(vehicle.mass)
        self._mass = m
        self._weight = m * GRAVITY
        self._min_thrust = 0.05 * self._weight if min_thrust is None else float(min_thrust)
        if not 0.0 <= self._min_thrust < self._weight:
            raise ConfigError(
                f"min_thrust: expected a value in [0, {self._weight:.4g}) N, got {min_thrust!r}"
            )
        self._set_position_law(self.law)
        self._set_attitude(vehicle, self.attitude)
        self._set_allocation(vehicle)
        self._ff = bool(rate_feedforward)
        self._ff_tau = positive_number("feedforward_tau", feedforward_tau, "s")
        self.reset(0.0, np.zeros(3), 0.0)

    # -- configuration --
    def _set_position_law(self, law: PositionLaw) -> None:
        m = self._mass
        split: ForceSplit | None = None
        if isinstance(law, Tracking):
            kp = [m * k for k in law.stiffness]
            kd = [m * d for d in law.damping]
            g_e = 0.0
        elif isinstance(law, Dob):
            kp = [m * k for k in law.tracking.stiffness]
            kd = [m * d for d in law.tracking.damping]
            g_e = -1.0
        elif isinstance(law, Impedance):
            mu = m / law.virtual_mass
            kp = [mu * k for k in law.stiffness]
            kd = [mu * d for d in law.damping]
            g_e = mu - 1.0
            split = law.compensation
        else:
            raise ConfigError(
                f"law: expected Tracking, Impedance or Dob, got {type(law).__name__}"
            )
        self._kp = kp
        self._kd = kd
        self._g_e = g_e
        # coefficient of the aerodynamic part f̂_d: −1 in (38); same as f̂_i when not split
        self._g_d = -1.0 if split is not None else g_e
        self._split = split
        self._split_drag: Vec3 = (0.0, 0.0, 0.0)
        if split is not None and split.method == "drag":
            if split.drag is not None:
                self._split_drag = split.drag
            elif self.vehicle.drag is not None:
                dv = self.vehicle.drag
                self._split_drag = (float(dv[0]), float(dv[1]), float(dv[2]))
            else:
                where = f"{self.vehicle.source}: " if self.vehicle.source else ""
                raise ConfigError(
                    f"{where}drag: the drag-model force split of eq. (38) needs drag "
                    "coefficients (N·s/m), got none (give ForceSplit.drag or a vehicle drag)"
                )

    def _set_attitude(self, vehicle: Vehicle, att: AttitudeGains) -> None:
        inertia = np.asarray(vehicle.inertia, dtype=float)
        iv = np.diag(att.virtual_inertia) if att.virtual_inertia is not None else inertia
        gamma_m1 = inertia @ np.linalg.inv(iv) - np.eye(3)
        self._I = [float(v) for v in inertia.ravel()]
        self._G1 = [float(v) for v in gamma_m1.ravel()]
        self._gamma_is_one = bool(np.allclose(gamma_m1, 0.0, atol=1e-12))
        self._cv = att.stiffness
        self._d2 = att.damping
        cog = np.asarray(vehicle.cog, dtype=float) * (vehicle.mass * GRAVITY)
        self._mgc = (float(cog[0]), float(cog[1]), float(cog[2]))  # M g r_g

    def _set_allocation(self, vehicle: Vehicle) -> None:
        b = vehicle.allocation()
        sub = b[2:6]  # rows f_z, m_x, m_y, m_z
        if np.linalg.matrix_rank(sub) < 4:
            where = f"{vehicle.source}: " if vehicle.source else ""
            raise ConfigError(
                f"{where}rotors: expected rotors that produce a vertical thrust and three "
                f"torques (rank 4 of B rows f_z, m), got rank {np.linalg.matrix_rank(sub)}"
            )
        pinv = np.linalg.pinv(b)  # (N, 6)
        self._alloc_rows = [
            (float(-pinv[i, 2]), float(pinv[i, 3]), float(pinv[i, 4]), float(pinv[i, 5]))
            for i in range(b.shape[1])
        ]
        self._h_positive = all(r[0] > 0.0 for r in self._alloc_rows)
        lo, hi = [], []
        for rotor in vehicle.rotors:
            g = vehicle.propulsion[rotor.group]
            smin = 0.0 if g.speed_min is None else float(g.speed_min)
            smax = math.inf if g.speed_max is None else float(g.speed_max)
            lo.append(smin * smin)
            hi.append(smax * smax)
        self._u_lo = lo
        self._u_hi = hi
        self.n_rotors = b.shape[1]

    # -- Controller protocol --
    def reset(self, t: float, position: ArrayLike, yaw: float) -> None:
        """Start again at time t (s); clears the rate feed-forward memory."""
        self._prev_rd: tuple[float, ...] | None = None
        self._wd = [0.0, 0.0, 0.0]
        self._wd_dot = [0.0, 0.0, 0.0]
        self._last_force: Vec3 = (0.0, 0.0, 0.0)

    def update(self, inp: ControlInput) -> ControlOutput:
        """One control tick following ``inp.reference``."""
        ref = inp.reference
        return self.track(inp, ref.position, ref.velocity, ref.acceleration, ref.yaw)

    @property
    def last_force(self) -> Vec3:
        """World-frame control force f_c (N) of the last tick, after the tilt limit."""
        return self._last_force

    def track(
        self,
        inp: ControlInput,
        position: Sequence[float] | FloatArray,
        velocity: Sequence[float] | FloatArray,
        acceleration: Sequence[float] | FloatArray,
        yaw: float,
        force: Sequence[float] | None = None,
        reflex: str = "none",
    ) -> ControlOutput:
        """One tick towards the given reference (world NED): r_d (m), ṙ_d (m/s), r̈_d (m/s²), ψ_d.

        Args:
            inp: the measured state and the online estimate.
            position, velocity, acceleration, yaw: the reference to track.
            force: when given, a world-frame force (N) that replaces the estimate f̂_e in the
                position law (the amplified collision force of (44)); no split is applied.
            reflex: reflex state written to the output.
        """
        qw, qx, qy, qz = _floats(inp.attitude)
        # rotation matrix R (body -> world), entries r_ij
        r = (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
             2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
             2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))
        fx, fy, fz, saturated = self._control_force(inp, r, position, velocity, acceleration,
                                                    force)
        thrust = math.sqrt(fx * fx + fy * fy + fz * fz)
        bd = _desired_axes(-fx / thrust, -fy / thrust, -fz / thrust, yaw)
        m1, m2, m3 = self._torque(inp, r, bd)
        u, sat_alloc = self._allocate(thrust, m1, m2, m3)
        return ControlOutput(
            rotor_speed=np.sqrt(np.array(u)),
            wrench=np.array([0.0, 0.0, -thrust, m1, m2, m3]),
            reflex=reflex,
            saturated=saturated or sat_alloc,
        )

    def _control_force(self, inp: ControlInput, r: Matrix3, position: Sequence[float] | FloatArray,
                       velocity: Sequence[float] | FloatArray,
                       acceleration: Sequence[float] | FloatArray,
                       force: Sequence[float] | None) -> tuple[float, float, float, bool]:
        """The world-frame control force f_c of the position law (N) after the tilt and
        minimum-thrust limits, and whether a limit acted; kept as :attr:`last_force`."""
        px, py, pz = _floats(inp.position)
        vx, vy, vz = _floats(inp.velocity)
        rx, ry, rz = _floats(position)
        rvx, rvy, rvz = _floats(velocity)
        rax, ray, raz = _floats(acceleration)
        m = self._mass
        kp = self._kp
        kd = self._kd
        fx = m * rax - (kd[0] * (vx - rvx) + kp[0] * (px - rx))
        fy = m * ray - (kd[1] * (vy - rvy) + kp[1] * (py - ry))
        fz = m * raz - (kd[2] * (vz - rvz) + kp[2] * (pz - rz)) - self._weight
        # estimate terms: g_e f̂_i + g_d f̂_d (world)
        if force is not None:
            ge = self._g_e
            ux, uy, uz = _floats(force)
            fx += ge * ux
            fy += ge * uy
            fz += ge * uz
        elif self._g_e != 0.0 or self._g_d != 0.0:
            ex, ey, ez = self._estimate_force(inp, r, vx, vy, vz)
            fx += ex
            fy += ey
            fz += ez
        # tilt and minimum-thrust limits on f_c
        saturated = False
        if fz > -self._min_thrust:
            fz = -self._min_thrust
            saturated = True
        h = math.hypot(fx, fy)
        hmax = -fz * self._tan_tilt
        if h > hmax:
            s = hmax / h
            fx *= s
            fy *= s
            saturated = True
        self._last_force = (fx, fy, fz)
        return fx, fy, fz, saturated

    def _estimate_force(self, inp: ControlInput, r: Matrix3, vx: float, vy: float,
                        vz: float) -> Vec3:
        """The estimate's term of the position law (world, N): ``(μ − 1) R f̂_e``, or with a
        split (38) ``(μ − 1) f̂_i − f̂_d``; (vx, vy, vz) the measured velocity."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        bx, by, bz = _floats(inp.f_hat)
        wx = r00 * bx + r01 * by + r02 * bz
        wy = r10 * bx + r11 * by + r12 * bz
        wz = r20 * bx + r21 * by + r22 * bz
        split = self._split
        ge = self._g_e
        if split is None:
            return ge * wx, ge * wy, ge * wz
        if split.method == "drag":
            w = split.wind
            ax_, ay_, az_ = vx - w[0], vy - w[1], vz - w[2]
            dr = self._split_drag
            # body airspeed Rᵀ(ṙ − v_w), drag −D ⊙ it, back to the world frame
            ub = -dr[0] * (r00 * ax_ + r10 * ay_ + r20 * az_)
            vb = -dr[1] * (r01 * ax_ + r11 * ay_ + r21 * az_)
            wb = -dr[2] * (r02 * ax_ + r12 * ay_ + r22 * az_)
            dx = r00 * ub + r01 * vb + r02 * wb
            dy = r10 * ub + r11 * vb + r12 * wb
            dz = r20 * ub + r21 * vb + r22 * wb
        else:
            hx, hy, hz = _floats(inp.hp)
            dx = wx - (r00 * hx + r01 * hy + r02 * hz)
            dy = wy - (r10 * hx + r11 * hy + r12 * hz)
            dz = wz - (r20 * hx + r21 * hy + r22 * hz)
        gd = self._g_d
        return ge * (wx - dx) + gd * dx, ge * (wy - dy) + gd * dy, ge * (wz - dz) + gd * dz

    def _torque(self, inp: ControlInput, r: Matrix3, bd: Matrix3) -> Vec3:
        """The body torque m of the attitude law (23) (N·m) towards R_d = [b1 b2 b3] (``bd``
        the columns, flattened)."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        b1x, b1y, b1z, b2x, b2y, b2z, b3x, b3y, b3z = bd
        # ẽ = η̃ ε̃ = ¼ vee(R̃ − R̃ᵀ), R̃ = R_dᵀ R; R̃_ij = b_i · r_j (r_j = column j of R)
        e1 = 0.25 * ((b3x * r01 + b3y * r11 + b3z * r21) - (b2x * r02 + b2y * r12 + b2z * r22))
        e2 = 0.25 * ((b1x * r02 + b1y * r12 + b1z * r22) - (b3x * r00 + b3y * r10 + b3z * r20))
        e3 = 0.25 * ((b2x * r00 + b2y * r10 + b2z * r20) - (b1x * r01 + b1y * r11 + b1z * r21))
        w1, w2, w3 = _floats(inp.gyro)
        if self._ff:
            wd1, wd2, wd3, a1, a2, a3 = self._feedforward(inp.dt, bd, r)
            ew1, ew2, ew3 = w1 - wd1, w2 - wd2, w3 - wd3
        else:
            ew1, ew2, ew3 = w1, w2, w3
            a1 = a2 = a3 = 0.0
        cv = self._cv
        d2 = self._d2
        c1 = a1 - (d2[0] * ew1 + cv * e1)
        c2 = a2 - (d2[1] * ew2 + cv * e2)
        c3 = a3 - (d2[2] * ew3 + cv * e3)
        i = self._I
        iw1 = i[0] * w1 + i[1] * w2 + i[2] * w3
        iw2 = i[3] * w1 + i[4] * w2 + i[5] * w3
        iw3 = i[6] * w1 + i[7] * w2 + i[8] * w3
        # m_g = M g r_g × (Rᵀ e3); Rᵀ e3 = third row of R
        gx, gy, gz = self._mgc
        # m = I(ω̇_d − D2 ω̃ − c_v ẽ) + (Γ − I) m̂_e + ω × (Iω) − m_g
        m1 = i[0] * c1 + i[1] * c2 + i[2] * c3 + (w2 * iw3 - w3 * iw2) - (gy * r22 - gz * r21)
        m2 = i[3] * c1 + i[4] * c2 + i[5] * c3 + (w3 * iw1 - w1 * iw3) - (gz * r20 - gx * r22)
        m3 = i[6] * c1 + i[7] * c2 + i[8] * c3 + (w1 * iw2 - w2 * iw1) - (gx * r21 - gy * r20)
        if not self._gamma_is_one:
            h1, h2, h3 = _floats(inp.m_hat)
            gm = self._G1
            m1 += gm[0] * h1 + gm[1] * h2 + gm[2] * h3
            m2 += gm[3] * h1 + gm[4] * h2 + gm[5] * h3
            m3 += gm[6] * h1 + gm[7] * h2 + gm[8] * h3
        return m1, m2, m3

    def _feedforward(
        self, dt: float, bd: tuple[float, ...], rm: tuple[float, ...]
    ) -> tuple[float, float, float, float, float, float]:
        """ω_d and ω̇_d from successive R_d, expressed in the current body frame.

        Args:
            dt: control period (s).
            bd: columns b1, b2, b3 of R_d, flattened (9,).
            rm: R row-major (9,).
        """
        prev = self._prev_rd
        self._prev_rd = bd
        if prev is None or dt <= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        p1x, p1y, p1z, p2x, p2y, p2z, p3x, p3y, p3z = prev
        b1x, b1y, b1z, b2x, b2y, b2z, b3x, b3y, b3z = bd
        # Ṙ_d = R_d S(ω_d): ω_d ≈ ½ vee(R_d'ᵀ R_d − R_dᵀ R_d') / dt, (R_d'ᵀ R_d)_ij = b'_i · b_j
        h = 0.5 / dt
        raw1 = h * ((p3x * b2x + p3y * b2y + p3z * b2z) - (p2x * b3x + p2y * b3y + p2z * b3z))
        raw2 = h * ((p1x * b3x + p1y * b3y + p1z * b3z) - (p3x * b1x + p3y * b1y + p3z * b1z))
        raw3 = h * ((p2x * b1x + p2y * b1y + p2z * b1z) - (p1x * b2x + p1y * b2y + p1z * b2z))
        alpha = dt / (self._ff_tau + dt)
        wd = self._wd
        wdd = self._wd_dot
        n1 = wd[0] + alpha * (raw1 - wd[0])
        n2 = wd[1] + alpha * (raw2 - wd[1])
        n3 = wd[2] + alpha * (raw3 - wd[2])
        a1 = wdd[0] + alpha * ((n1 - wd[0]) / dt - wdd[0])
        a2 = wdd[1] + alpha * ((n2 - wd[1]) / dt - wdd[1])
        a3 = wdd[2] + alpha * ((n3 - wd[2]) / dt - wdd[2])
        self._wd = [n1, n2, n3]
        self._wd_dot = [a1, a2, a3]
        # into the current body frame with Rᵀ R_d: (Rᵀ R_d)_ij = r_i · b_j, r_i column i of R
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rm
        t00 = r00 * b1x + r10 * b1y + r20 * b1z
        t01 = r00 * b2x + r10 * b2y + r20 * b2z
        t02 = r00 * b3x + r10 * b3y + r20 * b3z
        t10 = r01 * b1x + r11 * b1y + r21 * b1z
        t11 = r01 * b2x + r11 * b2y + r21 * b2z
        t12 = r01 * b3x + r11 * b3y + r21 * b3z
        t20 = r02 * b1x + r12 * b1y + r22 * b1z
        t21 = r02 * b2x + r12 * b2y + r22 * b2z
        t22 = r02 * b3x + r12 * b3y + r22 * b3z
        return (
            t00 * n1 + t01 * n2 + t02 * n3,
            t10 * n1 + t11 * n2 + t12 * n3,
            t20 * n1 + t21 * n2 + t22 * n3,
            t00 * a1 + t01 * a2 + t02 * a3,
            t10 * a1 + t11 * a2 + t12 * a3,
            t20 * a1 + t21 * a2 + t22 * a3,
        )

    def _allocate(self, thrust: float, m1: float, m2: float, m3: float) -> tuple[list[float], bool]:
        """u = ω² = B⁺[0, 0, −T, m], within the speed limits; thrust is given up before torque."""
        rows = self._alloc_rows
        lo = self._u_lo
        hi = self._u_hi
        um = [a * m1 + b * m2 + c * m3 for (_, a, b, c) in rows]
        u = [x + thrust * r[0] for x, r in zip(um, rows, strict=True)]
        ok = True
        for x, a, b in zip(u, lo, hi, strict=True):
            if x < a or x > b:
                ok = False
                break
        if ok:
            return u, False
        if not self._h_positive:
            return [min(max(x, a), b) for x, a, b in zip(u, lo, hi, strict=True)], True
        hs = [r[0] for r in rows]
        # largest torque scale s ∈ [0, 1] for which some thrust keeps every rotor in range
        s = 1.0
        a_ = [x / h for x, h in zip(um, hs, strict=True)]
        lo_ = [x / h for x, h in zip(lo, hs, strict=True)]
        hi_ = [x / h for x, h in zip(hi, hs, strict=True)]
        for i in range(len(hs)):
            for j in range(len(hs)):
                coef = a_[j] - a_[i]
                if coef > 0.0:
                    s = min(s, (hi_[j] - lo_[i]) / coef)
        s = max(s, 0.0)
        t_lo = max(lx - s * ax for lx, ax in zip(lo_, a_, strict=True))
        t_hi = min(hx - s * ax for hx, ax in zip(hi_, a_, strict=True))
        t = min(max(thrust, t_lo), t_hi) if t_lo <= t_hi else 0.5 * (t_lo + t_hi)
        u = [s * x + t * h for x, h in zip(um, hs, strict=True)]
        return [min(max(x, a), b) for x, a, b in zip(u, lo, hi, strict=True)], True


class AdmittanceController:
    """Admittance control (39) around a cascaded position controller (Fig. 8).

    The virtual state x̃_v (per world axis, and yaw when enabled) is driven by the estimate
    τ_v = [R f̂_e, m̂_e,z] and offsets the reference the inner controller tracks:
    ``r_d = r_ref + x̃_v``, ``ṙ_d = ṙ_ref + x̃̇_v``, ``r̈_d = r̈_ref + x̃̈_v``.

    Args:
        vehicle: the vehicle.
        admittance: the virtual system (39).
        inner: position law of the inner loop: :class:`Tracking` (default) or :class:`Dob`
            (the compensated admittance controller of Section V-B).
        attitude: attitude gains of the inner loop.
        compensation: when given, τ_v takes only the interaction part f̂_i of the estimate.
        max_tilt, rate_feedforward: as for :class:`CascadedController`.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        admittance: Admittance,
        inner: Tracking | Dob | None = None,
        attitude: AttitudeGains | None = None,
        compensation: ForceSplit | None = None,
        *,
        max_tilt: float = math.radians(45.0),
        rate_feedforward: bool = False,
    ) -> None:
        if inner is not None and not isinstance(inner, Tracking | Dob):
            raise ConfigError(
                f"inner: expected Tracking or Dob for the admittance inner loop, "
                f"got {type(inner).__name__}"
            )
        self.admittance = admittance
        self.inner = CascadedController(
            vehicle, inner, attitude, max_tilt=max_tilt, rate_feedforward=rate_feedforward
        )
        a = admittance
        axes_m = [a.mass] * 3
        axes_d = list(a.damping)
        axes_k = list(a.stiffness)
        self._yaw = a.yaw_inertia is not None
        if a.yaw_inertia is not None:
            axes_m.append(a.yaw_inertia)
            axes_d.append(a.yaw_damping)
            axes_k.append(a.yaw_stiffness)
        self.virtual = VirtualSystem(axes_m, axes_d, axes_k)
        self._split = compensation
        self._drag: Vec3 = (0.0, 0.0, 0.0)
        if compensation is not None and compensation.method == "drag":
            if compensation.drag is not None:
                self._drag = compensation.drag
            elif vehicle.drag is not None:
                self._drag = (float(vehicle.drag[0]), float(vehicle.drag[1]),
                              float(vehicle.drag[2]))
            else:
                raise ConfigError(
                    "drag: the drag-model force split needs drag coefficients (N·s/m), got none"
                )

    def reset(self, t: float, position: ArrayLike, yaw: float) -> None:
        """Start again at time t (s) with the virtual system at rest."""
        n = 4 if self._yaw else 3
        self.virtual.set_state([0.0] * n, [0.0] * n)
        self.inner.reset(t, position, yaw)

    def update(self, inp: ControlInput) -> ControlOutput:
        """One tick: advance (39) with the estimate and track the shifted reference."""
        tau = list(self.interaction_force(inp))
        if self._yaw:
            tau.append(float(inp.m_hat[2]))
        vs = self.virtual
        acc = vs.acceleration(tau)
        xv, dv = vs.position, vs.velocity
        ref = inp.reference
        rp, rv, ra = ref.position, ref.velocity, ref.acceleration
        pos = (float(rp[0]) + xv[0], float(rp[1]) + xv[1], float(rp[2]) + xv[2])
        vel = (float(rv[0]) + dv[0], float(rv[1]) + dv[1], float(rv[2]) + dv[2])
        accel = (float(ra[0]) + acc[0], float(ra[1]) + acc[1], float(ra[2]) + acc[2])
        yaw = ref.yaw + (xv[3] if self._yaw else 0.0)
        out = self.inner.track(inp, pos, vel, accel, yaw)
        vs.step(tau, inp.dt)
        return out

    def interaction_force(self, inp: ControlInput) -> Vec3:
        """The world-frame force that drives (39): R f̂_e, or R f̂_i when compensated (N)."""
        q = inp.attitude
        f = rotate(q, inp.f_hat)
        split = self._split
        if split is None:
            return f
        if split.method == "highpass":
            return rotate(q, inp.hp)
        qc = np.array([q[0], -q[1], -q[2], -q[3]])
        w = split.wind
        vel = inp.velocity
        air = rotate(qc, [vel[0] - w[0], vel[1] - w[1], vel[2] - w[2]])
        d = self._drag
        fd = rotate(q, [-d[0] * air[0], -d[1] * air[1], -d[2] * air[2]])
        return f[0] - fd[0], f[1] - fd[1], f[2] - fd[2]
