"""The physics of the simulator: rigid body, rotors, contacts, drag and applied forces.

One compiled kernel (numba, ``cache=True``, :mod:`wrenchid.sim.kernel`) advances the state over
one control period with fixed-step RK4 sub-steps. It implements the same equations as
:mod:`wrenchid.model` and :meth:`wrenchid.vehicle.Vehicle.control_wrench`, and the tests check it
against them:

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

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wrenchid.errors import ConfigError, VehicleError
from wrenchid.frames import GRAVITY, quat_normalize
from wrenchid.sim.contact import PLANE_COLUMNS, Plane, plane_table
from wrenchid.sim.forces import APPLIED_COLUMNS, AppliedForce, applied_table
from wrenchid.sim.kernel import (
    OUT_INSTANT,
    OUT_LEN,
    P_COARSE,
    P_COG,
    P_COURANT,
    P_DRAG,
    P_FIXED,
    P_G,
    P_I,
    P_IINV,
    P_IMIN_INV,
    P_LEN,
    P_MASS,
    P_MINV,
    P_RMAX,
    P_TAU,
    STAGE_LEN,
    advance,
    deriv,
)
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


def _parameters(vehicle: Vehicle, hull: FloatArray, *, fixed: bool, gravity: float,
                coarse_steps: int, contact_courant: float) -> FloatArray:
    """The packed parameter vector of the kernel (indices ``P_*`` of :mod:`~wrenchid.sim.
    kernel`)."""
    par = np.zeros(P_LEN)
    par[P_MASS] = vehicle.mass
    par[P_G] = gravity
    par[P_TAU] = vehicle.motor_time_constant or 0.0
    par[P_COG:P_COG + 3] = vehicle.cog
    inertia = np.asarray(vehicle.inertia, dtype=float)
    par[P_I:P_I + 9] = inertia.ravel()
    par[P_IINV:P_IINV + 9] = np.linalg.inv(vehicle.inertia).ravel()
    if vehicle.drag is not None:
        par[P_DRAG:P_DRAG + 3] = vehicle.drag
    par[P_FIXED] = 1.0 if fixed else 0.0
    par[P_COARSE] = max(1, int(coarse_steps))
    par[P_RMAX] = float(np.max(np.linalg.norm(hull, axis=1)))
    par[P_MINV] = 1.0 / vehicle.mass
    par[P_IMIN_INV] = 1.0 / float(np.linalg.eigvalsh(0.5 * (inertia + inertia.T)).min())
    par[P_COURANT] = contact_courant
    return par


def _speed_limits(vehicle: Vehicle) -> tuple[FloatArray, FloatArray]:
    """(N,) lower and upper rotor speed command limits (rad/s; 0 and inf where not given)."""
    lo = np.zeros(vehicle.n_rotors)
    hi = np.full(vehicle.n_rotors, np.inf)
    for i, r in enumerate(vehicle.rotors):
        g = vehicle.propulsion[r.group]
        if g.speed_min is not None:
            lo[i] = g.speed_min
        if g.speed_max is not None:
            hi[i] = g.speed_max
    return lo, hi


def _motor_table(vehicle: Vehicle) -> FloatArray:
    """(5, N) k_Q, I_r, the peak torque of (8), K_q0 and K_q1 per rotor (K_q0 = 0: no current
    model)."""
    n = vehicle.n_rotors
    k0 = np.zeros(n)
    k1 = np.zeros(n)
    for i, r in enumerate(vehicle.rotors):
        g = vehicle.propulsion[r.group]
        if g.k_q0 is not None and g.k_q0 > 0:
            k0[i] = g.k_q0
            k1[i] = g.k_q1 or 0.0
    return np.vstack([vehicle.k_q, vehicle.i_r, peak_motor_torque(vehicle), k0, k1])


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
        if not contact_courant > 0.0:
            raise ConfigError(f"`contact_courant`: expected a positive number, got "
                              f"{contact_courant}", param="contact_courant")
        n = vehicle.n_rotors
        hull = np.ascontiguousarray(contact_points(vehicle))
        par = _parameters(vehicle, hull, fixed=fixed, gravity=gravity,
                          coarse_steps=coarse_steps, contact_courant=contact_courant)
        lo, hi = _speed_limits(vehicle)
        try:
            b = np.ascontiguousarray(vehicle.allocation())
        except VehicleError as err:
            raise VehicleError(f"{err} (the simulator needs k_t and k_q of every rotor)") from None
        pt = plane_table(tuple(planes)) if planes else np.zeros((0, PLANE_COLUMNS))
        at = applied_table(tuple(applied)) if applied else np.zeros((0, APPLIED_COLUMNS))
        m = state_size(n)
        return cls(
            vehicle=vehicle, planes=tuple(planes), applied=tuple(applied), fixed=fixed,
            gravity=gravity, par=par, B=b,
            Br=np.ascontiguousarray(vehicle.rotor_accel_matrix()), lo=lo, hi=hi,
            motor=np.ascontiguousarray(_motor_table(vehicle)), hull=hull,
            plane_table=np.ascontiguousarray(pt), applied_table=np.ascontiguousarray(at),
            out=np.zeros(OUT.size(n)), work=np.zeros((10, max(m, STAGE_LEN + 2 * n))),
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
        advance(x, cmd, t, dt, self.par, self.B, self.Br, self.lo, self.hi, self.motor, self.hull,
                 self.plane_table, self.applied_table, wind, self.out, self.work)

    def evaluate(self, x: FloatArray, cmd: FloatArray, t: float,
                 wind: FloatArray) -> FloatArray:
        """The state derivative (13 + N,) at (x, cmd, t), filling :attr:`out` as a side effect
        (the ``MEAN_*`` block with the values at this instant)."""
        xdot = np.zeros_like(x)
        n = self.n_rotors
        stage = np.zeros(STAGE_LEN + 2 * n)
        deriv(x, cmd, t, self.par, self.B, self.Br, self.lo, self.hi, self.motor, self.hull,
               self.plane_table, self.applied_table, wind, xdot, self.out, stage, 0, True)
        # no period has ended here: the means are the values at this instant
        self.out[OUT_INSTANT:OUT_LEN] = stage[:STAGE_LEN - 1]
        self.out[OUT_LEN + n:OUT_LEN + 3 * n] = stage[STAGE_LEN:]
        return xdot
