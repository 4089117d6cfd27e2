"""Collision reflexes of Section VI-C, wrapped around a flight controller.

A :class:`Reflex` is a controller that passes the normal flight controller through until the
collision detector fires (the CD signal of (40), or CD0 of (41), computed online by the same
estimator and detector code that ``replay`` uses and delivered in
:class:`~wrenchid.sim.interface.ControlInput`). Then it reacts:

=============  ================================================================================
``none``       nothing: the flight controller keeps tracking its reference.
``stop``       trajectory stop: the reference is frozen at the reference position at detection.
``bounce``     equilibrium bounce: ``r_d = r_k + δ_c f̂_e⁰``, r_k the measured position and f̂_e⁰
               the unit estimated force (world frame) at detection.
``admittance`` collision-force amplification (43): ``M_v ẍ_v + D_v ẋ_v = K_r f̂_e`` (damping
               only in x, y) generates the reference from the robot's state at detection.
``impedance``  collision-force amplification (44): the impedance law (22) with K_v = 0 in x, y,
               driven by ``K_r f̂_e`` instead of f̂_e.
=============  ================================================================================

The amplified force ``K_r f̂_e`` is saturated to ``force_limit`` in norm. State machine::

    idle ──first CD──▶ active (reaction name) ──settled or timeout──▶ hold   (resume=False)
                                                                  └──▶ idle   (resume=True,
                                                                      re-armed once CD has been
                                                                      low for rearm_time)

*Settled* means the measured speed, low-passed with a 0.1 s time constant, stayed below
``settle_speed`` (and, for stop and bounce, the position
within ``settle_radius`` of the target) with no detection for ``settle_time``. In ``hold`` the
vehicle holds the settled position (or the stop/bounce target) with the plain cascade and no
longer reacts (a one-shot reflex; ``resume=True`` reacts to every later collision). The state
name ("none" when idle, the reaction while active, "hold") goes to ``ControlOutput.reflex``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from wrenchid.errors import ConfigError
from wrenchid.frames import GRAVITY
from wrenchid.sim.control import (
    Admittance,
    AdmittanceController,
    AttitudeGains,
    CascadedController,
    Impedance,
    Tracking,
    VirtualSystem,
    rotate,
)
from wrenchid.sim.gains import Vec3
from wrenchid.sim.interface import ControlInput, Controller, ControlOutput
from wrenchid.vehicle import Vehicle

__all__ = ["FIG12_MASS", "REACTIONS", "Reflex", "ReflexConfig", "fig12_admittance",
           "fig12_impedance", "reflex_controller"]

REACTIONS = ("none", "stop", "bounce", "admittance", "impedance")
"""The reaction names, as accepted by ``wrenchid simulate wall --reaction``."""

_TABLE_III = Tracking()

SPEED_FILTER = 0.1
"""Time constant (s) of the low-pass on the measured velocity used by the settle test."""


FIG12_MASS = 0.55
"""Mass (kg) of the vehicle the Fig. 12 reflex values are for (the Hummingbird)."""


def fig12_admittance(mass: float = FIG12_MASS) -> Admittance:
    """The Fig. 12 admittance reflex (43) for a vehicle of ``mass`` (kg)."""
    # Fig. 12: m_v = 0.25 kg, d_v,x = 3 N·s/m for 0.55 kg; z keeps a spring so the altitude is
    # held. Other masses scale m_v and d_v alike: M/M_v and M_v/D_v stay those of the figure.
    mv = 0.25 * mass / FIG12_MASS
    dv = 3.0 * mass / FIG12_MASS
    return Admittance(
        mass=mv,
        damping=(dv, dv, dv),
        stiffness=(0.0, 0.0, mv * _TABLE_III.stiffness[2]),
    )


def fig12_impedance(mass: float = FIG12_MASS, damping: float = 0.25) -> Impedance:
    """The Fig. 12 impedance reflex (44) for ``mass`` (kg); ``damping`` d_v (N·s/m) is for
    0.55 kg and scales likewise."""
    # Fig. 12: m_v = 0.25 kg, d_v,x = 0.25 N·s/m for 0.55 kg; z tracks with the Table III
    # gains; other masses scale m_v and d_v alike
    mv = 0.25 * mass / FIG12_MASS
    dv = damping * mass / FIG12_MASS
    return Impedance(
        virtual_mass=mv,
        damping=(dv, dv, mv * _TABLE_III.damping[2]),
        stiffness=(0.0, 0.0, mv * _TABLE_III.stiffness[2]),
    )


@dataclass(frozen=True)
class ReflexConfig:
    """Settings of a collision reflex.

    Attributes:
        reaction: one of :data:`REACTIONS`.
        trigger: ``cd`` (high-pass detector (40), robust under wind) or ``cd0`` (threshold (41)).
        bounce_distance: δ_c (m) of the equilibrium bounce.
        amplification: (3,) K_r (world x, y, z) of (43)/(44).
        force_limit: saturation of ‖K_r f̂_e‖ (N); None is the vehicle's weight 𝓜 g, ``inf``
            no saturation (eqs. (43), (44) as printed; the Fig. 12 scenarios' default).
        admittance: virtual system of the admittance reflex (43); default Fig. 12
            (M_v = 0.25 kg, D_v = 3 N·s/m in x, y; z held by a spring of M_v K1_z).
        impedance: impedance of the impedance reflex (44); default Fig. 12
            (M_v = 0.25 kg, D_v = 0.25 N·s/m, K_v = 0 in x, y; z with M_v D1_z, M_v K1_z).
        settle_speed: speed below which the vehicle counts as settled (m/s).
        settle_radius: distance to the stop/bounce target within which it counts as settled (m).
        settle_time: how long the settle conditions must hold (s).
        timeout: longest time in the active state (s).
        resume: after settling, give control back to the flight controller (True) or hold.
        rearm_time: after resuming, how long the trigger must stay low before re-arming (s).
    """

    reaction: str = "none"
    trigger: Literal["cd", "cd0"] = "cd"
    bounce_distance: float = 0.5
    amplification: Vec3 = (1.0, 1.0, 1.0)
    force_limit: float | None = None
    admittance: Admittance = field(default_factory=fig12_admittance)
    impedance: Impedance = field(default_factory=fig12_impedance)
    settle_speed: float = 0.05
    settle_radius: float = 0.05
    settle_time: float = 1.0
    timeout: float = 10.0
    resume: bool = False
    rearm_time: float = 0.5

    def __post_init__(self) -> None:
        if self.reaction not in REACTIONS:
            raise ConfigError(
                f"reaction: expected one of {', '.join(REACTIONS)}, got {self.reaction!r}"
            )
        if self.trigger not in ("cd", "cd0"):
            raise ConfigError(f"trigger: expected 'cd' or 'cd0', got {self.trigger!r}")
        for name in ("bounce_distance", "settle_speed", "settle_radius", "settle_time",
                     "timeout", "rearm_time"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v < 0.0:
                raise ConfigError(f"{name}: expected a non-negative number, got {v!r}")
        if self.force_limit is not None and not (
            isinstance(self.force_limit, int | float) and self.force_limit > 0.0
        ):
            raise ConfigError(
                f"force_limit: expected a positive force (N), got {self.force_limit!r}"
            )
        try:
            k = [float(v) for v in self.amplification]
        except (TypeError, ValueError):
            raise ConfigError(
                f"amplification: expected 3 numbers, got {self.amplification!r}"
            ) from None
        if len(k) != 3 or not all(math.isfinite(v) and v >= 0.0 for v in k):
            raise ConfigError(
                f"amplification: expected 3 non-negative numbers, got {self.amplification!r}"
            )
        object.__setattr__(self, "amplification", (k[0], k[1], k[2]))
        if not isinstance(self.admittance, Admittance):
            raise ConfigError(
                f"admittance: expected an Admittance, got {type(self.admittance).__name__}"
            )
        if not isinstance(self.impedance, Impedance):
            raise ConfigError(
                f"impedance: expected an Impedance, got {type(self.impedance).__name__}"
            )


class Reflex:
    """A flight controller with a collision reflex (the :class:`Controller` protocol).

    Args:
        vehicle: the vehicle.
        config: the reflex settings.
        base: the normal flight controller; default the Table III cascade.
        attitude: attitude gains of the controllers the reflex builds; default Table III.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        config: ReflexConfig | None = None,
        base: Controller | None = None,
        attitude: AttitudeGains | None = None,
    ) -> None:
        self.config = config if config is not None else ReflexConfig()
        self.base: Controller = base if base is not None else CascadedController(
            vehicle, attitude=attitude
        )
        if isinstance(self.base, CascadedController) and isinstance(self.base.law, Tracking):
            self._tracker = self.base
        elif isinstance(self.base, AdmittanceController):
            self._tracker = self.base.inner
        else:
            self._tracker = CascadedController(vehicle, attitude=attitude)
        cfg = self.config
        self._impedance = (
            CascadedController(vehicle, cfg.impedance, attitude)
            if cfg.reaction == "impedance" else None
        )
        a = cfg.admittance
        self._virtual = VirtualSystem([a.mass] * 3, a.damping, a.stiffness)
        self._force_limit = (
            vehicle.mass * GRAVITY if cfg.force_limit is None else float(cfg.force_limit)
        )
        self.reset(0.0, np.zeros(3), 0.0)

    # -- state, for logs and tests --
    @property
    def state(self) -> str:
        """``idle``, ``active`` or ``hold``."""
        return self._state

    @property
    def triggered_at(self) -> float | None:
        """Time (s) of the last trigger, or None."""
        return self._t_trigger

    @property
    def target(self) -> Vec3:
        """Position the reflex steers to (m, NED): stop/bounce target or hold position."""
        return self._target

    def reset(self, t: float, position: ArrayLike, yaw: float) -> None:
        """Back to idle and armed at time t (s)."""
        p = np.asarray(position, dtype=float)
        self._state = "idle"
        self._armed = True
        self._low_since: float | None = None
        self._t_trigger: float | None = None
        self._settle_since: float | None = None
        self._speed_lp = [0.0, 0.0, 0.0]
        self._target: Vec3 = (float(p[0]), float(p[1]), float(p[2]))
        self._anchor: Vec3 = self._target
        self._yaw = float(yaw)
        self.base.reset(t, p, yaw)
        self._tracker.reset(t, p, yaw)
        if self._impedance is not None:
            self._impedance.reset(t, p, yaw)

    def update(self, inp: ControlInput) -> ControlOutput:
        """One tick of the state machine and the active controller."""
        cfg = self.config
        fired = inp.cd if cfg.trigger == "cd" else inp.cd0
        if self._state == "idle":
            if not self._armed:
                if fired:
                    self._low_since = None
                elif self._low_since is None:
                    self._low_since = inp.t
                elif inp.t - self._low_since >= cfg.rearm_time:
                    self._armed = True
            if not (fired and self._armed and cfg.reaction != "none"):
                return self.base.update(inp)
            self._trigger(inp)
        if self._state == "active":
            out = self._react(inp)
            if self._settled(inp, fired):
                self._finish(inp)
            return out
        zero = (0.0, 0.0, 0.0)
        return self._tracker.track(inp, self._target, zero, zero, self._yaw, reflex="hold")

    # -- transitions --
    def _trigger(self, inp: ControlInput) -> None:
        cfg = self.config
        self._state = "active"
        self._armed = False
        self._t_trigger = inp.t
        self._settle_since = None
        v = inp.velocity
        self._speed_lp = [float(v[0]), float(v[1]), float(v[2])]
        p = inp.position
        rk = (float(p[0]), float(p[1]), float(p[2]))
        self._anchor = rk
        self._yaw = float(inp.reference.yaw)
        if cfg.reaction == "stop":
            rp = inp.reference.position
            self._target = (float(rp[0]), float(rp[1]), float(rp[2]))
        elif cfg.reaction == "bounce":
            d = self._direction(inp)
            dc = cfg.bounce_distance
            self._target = (rk[0] + dc * d[0], rk[1] + dc * d[1], rk[2] + dc * d[2])
        else:
            self._target = rk
        if cfg.reaction == "admittance":
            # the virtual system starts at rest where the robot is: at detection the measured
            # velocity may still point into the obstacle, which would drive the reference there
            self._virtual.set_state([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def _direction(self, inp: ControlInput) -> Vec3:
        """Unit world-frame estimated force at detection (f̂_e⁰); falls back on the high-pass."""
        for vec in (inp.f_hat, inp.hp):
            f = rotate(inp.attitude, vec)
            n = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
            if n > 1e-9:
                return f[0] / n, f[1] / n, f[2] / n
        return 0.0, 0.0, 0.0

    def _settled(self, inp: ControlInput, fired: bool) -> bool:
        cfg = self.config
        assert self._t_trigger is not None
        # the measured velocity is low-passed (time constant SPEED_FILTER) so that sensor noise
        # alone does not keep restarting the settle timer
        v = inp.velocity
        a = inp.dt / (SPEED_FILTER + inp.dt) if inp.dt > 0.0 else 1.0
        fv = self._speed_lp
        fv[0] += a * (float(v[0]) - fv[0])
        fv[1] += a * (float(v[1]) - fv[1])
        fv[2] += a * (float(v[2]) - fv[2])
        if inp.t - self._t_trigger >= cfg.timeout:
            return True
        ok = not fired and math.sqrt(fv[0] ** 2 + fv[1] ** 2 + fv[2] ** 2) < cfg.settle_speed
        if ok and cfg.reaction in ("stop", "bounce"):
            p = inp.position
            ok = math.dist((float(p[0]), float(p[1]), float(p[2])), self._target) \
                < cfg.settle_radius
        if not ok:
            self._settle_since = None
            return False
        if self._settle_since is None:
            self._settle_since = inp.t
        return inp.t - self._settle_since >= cfg.settle_time

    def _finish(self, inp: ControlInput) -> None:
        cfg = self.config
        if cfg.reaction in ("admittance", "impedance"):
            p = inp.position
            self._target = (float(p[0]), float(p[1]), float(p[2]))
        if cfg.resume:
            self._state = "idle"
            self._low_since = None
            self.base.reset(inp.t, inp.position, inp.reference.yaw)
        else:
            self._state = "hold"

    # -- reactions --
    def _amplified(self, inp: ControlInput) -> Vec3:
        k = self.config.amplification
        f = rotate(inp.attitude, inp.f_hat)
        a = (k[0] * f[0], k[1] * f[1], k[2] * f[2])
        n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        lim = self._force_limit
        if n > lim:
            s = lim / n
            return a[0] * s, a[1] * s, a[2] * s
        return a

    def _react(self, inp: ControlInput) -> ControlOutput:
        cfg = self.config
        name = cfg.reaction
        zero = (0.0, 0.0, 0.0)
        if name in ("stop", "bounce"):
            return self._tracker.track(inp, self._target, zero, zero, self._yaw, reflex=name)
        force = self._amplified(inp)
        if name == "impedance":
            assert self._impedance is not None
            return self._impedance.track(
                inp, self._anchor, zero, zero, self._yaw, force=force, reflex=name
            )
        # admittance (43): the virtual state is the offset from the position at detection
        vs = self._virtual
        acc = vs.acceleration(force)
        x, dx = vs.position, vs.velocity
        a = self._anchor
        pos = (a[0] + x[0], a[1] + x[1], a[2] + x[2])
        out = self._tracker.track(inp, pos, tuple(dx), tuple(acc), self._yaw, reflex=name)
        vs.step(force, inp.dt)
        return out


def reflex_controller(
    vehicle: Vehicle, reaction: str, base: Controller | None = None, **settings: object
) -> Reflex:
    """A :class:`Reflex` for ``reaction`` (one of :data:`REACTIONS`) with the Fig. 12 defaults.

    The Fig. 12 virtual systems (M_v = 0.25 kg; D_v = 3 N·s/m admittance, 0.25 N·s/m
    impedance) are the 0.55 kg Hummingbird's; for another vehicle M_v and D_v scale with its
    mass, which keeps M/M_v and the time constant M_v/D_v of the figure.

    Args:
        vehicle: the vehicle.
        reaction: none, stop, bounce, admittance or impedance.
        base: the normal flight controller; default the Table III cascade.
        **settings: any other :class:`ReflexConfig` field.

    Raises:
        ConfigError: an unknown reaction or setting.
    """
    known = set(ReflexConfig.__dataclass_fields__)
    unknown = sorted(set(settings) - known)
    if unknown:
        raise ConfigError(
            f"reflex settings: expected some of {', '.join(sorted(known - {'reaction'}))}, "
            f"got {', '.join(unknown)}"
        )
    # the Fig. 12 virtual systems are for the 0.55 kg Hummingbird: scaled to this vehicle
    settings.setdefault("admittance", fig12_admittance(vehicle.mass))
    settings.setdefault("impedance", fig12_impedance(vehicle.mass))
    config = ReflexConfig(reaction=reaction, **settings)  # type: ignore[arg-type]
    return Reflex(vehicle, config, base=base)
