"""Gains and virtual systems of the simulator's controllers (:mod:`wrenchid.sim.control`).

The position laws of the cascade (:class:`Tracking`, the impedance (22)/(38), the DOB limit),
the force split of the compensated laws (38), the attitude gains of (23) and the admittance
(39), each checked on construction. Units as in :mod:`wrenchid.sim.control`: the Table III
gains K1, D1, c_v, D2 are per unit mass or inertia, the impedance and admittance gains forces
and torques.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

from wrenchid.errors import ConfigError

__all__ = [
    "Admittance",
    "AttitudeGains",
    "Dob",
    "ForceSplit",
    "Impedance",
    "PositionLaw",
    "Tracking",
    "Vec3",
]

Vec3 = tuple[float, float, float]


def _vec3(where: str, value: float | Sequence[float], unit: str, *, positive: bool = False) -> Vec3:
    """Three finite numbers (a scalar is repeated); raises ConfigError naming ``where``."""
    if isinstance(value, bool):
        raise ConfigError(f"{where}: expected 3 numbers ({unit}), got {value!r}")
    if isinstance(value, int | float):
        items: list[float] = [float(value)] * 3
    else:
        try:
            items = [float(v) for v in value]
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: expected 3 numbers ({unit}), got {value!r}") from None
        if len(items) != 3:
            raise ConfigError(f"{where}: expected 3 numbers ({unit}), got {len(items)}")
    if not all(math.isfinite(v) for v in items):
        raise ConfigError(f"{where}: expected finite numbers ({unit}), got {items}")
    if positive and min(items) <= 0.0:
        raise ConfigError(f"{where}: expected positive numbers ({unit}), got {items}")
    if not positive and min(items) < 0.0:
        raise ConfigError(f"{where}: expected non-negative numbers ({unit}), got {items}")
    return items[0], items[1], items[2]


def positive_number(where: str, value: float, unit: str) -> float:
    """``value`` as a positive finite float; raises ConfigError naming ``where``."""
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise ConfigError(f"{where}: expected a positive number ({unit}), got {value!r}")
    return v



@dataclass(frozen=True)
class Tracking:
    """Per-unit-mass position gains of the plain cascade (Table III).

    The closed loop without external force is ``r̃̈ + D1 r̃̇ + K1 r̃ = 0`` per axis.

    Attributes:
        stiffness: (3,) K1 (s⁻²), world x, y, z.
        damping: (3,) D1 (s⁻¹).
    """

    stiffness: Vec3 = (2.25, 2.25, 5.06)
    damping: Vec3 = (3.0, 3.0, 4.5)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", _vec3("Tracking.stiffness", self.stiffness, "s⁻²"))
        object.__setattr__(
            self, "damping", _vec3("Tracking.damping", self.damping, "s⁻¹", positive=True)
        )


@dataclass(frozen=True)
class ForceSplit:
    """How the compensated laws (38) split f̂_e into an aerodynamic part f̂_d and the rest f̂_i.

    Attributes:
        method: ``drag``: f̂_d is the linear drag model ``−D ⊙ Rᵀ(ṙ − v_w)`` (body axes) and
            f̂_i = f̂_e − f̂_d; ``highpass``: f̂_i is the collision detector's high-pass force and
            f̂_d = f̂_e − f̂_i (slow forces are treated as aerodynamic).
        wind: (3,) wind velocity v_w (m/s, world NED) assumed by the drag model.
        drag: (3,) drag coefficients per body axis (N·s/m); None takes the vehicle's.
    """

    method: Literal["drag", "highpass"] = "drag"
    wind: Vec3 = (0.0, 0.0, 0.0)
    drag: Vec3 | None = None

    def __post_init__(self) -> None:
        if self.method not in ("drag", "highpass"):
            raise ConfigError(
                f"ForceSplit.method: expected 'drag' or 'highpass', got {self.method!r}"
            )
        wind = self.wind
        try:
            w = [float(v) for v in wind]
        except (TypeError, ValueError):
            raise ConfigError(f"ForceSplit.wind: expected 3 numbers (m/s), got {wind!r}") from None
        if len(w) != 3 or not all(math.isfinite(v) for v in w):
            raise ConfigError(f"ForceSplit.wind: expected 3 finite numbers (m/s), got {wind!r}")
        object.__setattr__(self, "wind", (w[0], w[1], w[2]))
        if self.drag is not None:
            object.__setattr__(self, "drag", _vec3("ForceSplit.drag", self.drag, "N·s/m"))


@dataclass(frozen=True)
class Impedance:
    """Target impedance of eq. (22)/(25): ``M_v r̃̈ + D_v r̃̇ + K_v r̃ = f_e``.

    Attributes:
        virtual_mass: M_v (kg).
        damping: (3,) D_v (N·s/m), world x, y, z.
        stiffness: (3,) K_v (N/m); zero on an axis is the damping mode of Figs. 6 and 12.
        compensation: when given, the compensated law (38): the aerodynamic part of the estimate
            is rejected and only the rest sees the impedance.
    """

    virtual_mass: float
    damping: Vec3
    stiffness: Vec3 = (0.0, 0.0, 0.0)
    compensation: ForceSplit | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "virtual_mass", positive_number("Impedance.virtual_mass", self.virtual_mass, "kg")
        )
        object.__setattr__(
            self, "damping", _vec3("Impedance.damping", self.damping, "N·s/m", positive=True)
        )
        object.__setattr__(self, "stiffness", _vec3("Impedance.stiffness", self.stiffness, "N/m"))

    @classmethod
    def from_tracking(
        cls,
        virtual_mass: float,
        tracking: Tracking | None = None,
        compensation: ForceSplit | None = None,
    ) -> Impedance:
        """The impedance whose error dynamics are ``r̃̈ + D1 r̃̇ + K1 r̃ = f_e / M_v``.

        K_v = M_v K1 and D_v = M_v D1: free motion tracks exactly like the plain cascade with
        the same per-unit-mass gains, only the response to external force scales with 1/M_v.
        """
        t = tracking or Tracking()
        mv = positive_number("Impedance.virtual_mass", virtual_mass, "kg")
        return cls(
            virtual_mass=mv,
            damping=(mv * t.damping[0], mv * t.damping[1], mv * t.damping[2]),
            stiffness=(mv * t.stiffness[0], mv * t.stiffness[1], mv * t.stiffness[2]),
            compensation=compensation,
        )


@dataclass(frozen=True)
class Dob:
    """Disturbance-observer-based tracking: the M_v → ∞ limit of (22), rejects f̂_e.

    The error dynamics are ``M (r̃̈ + D1 r̃̇ + K1 r̃) = f_e − f̂_e``: no steady-state error under
    a constant force once the estimate has converged.
    """

    tracking: Tracking = field(default_factory=Tracking)


PositionLaw = Tracking | Impedance | Dob
"""A position law of :class:`CascadedController`."""


@dataclass(frozen=True)
class AttitudeGains:
    """Attitude impedance (23) with the per-unit-inertia gains of Table III.

    Attributes:
        stiffness: c_v (s⁻²) on ẽ = η̃ ε̃ (about half the angle for small errors).
        damping: (3,) D2 (s⁻¹) on ω̃, body x, y, z.
        virtual_inertia: (3,) diagonal I_v (kg·m²); None keeps the vehicle's inertia (Γ = I).
    """

    stiffness: float = 256.0
    damping: Vec3 = (32.0, 32.0, 32.0)
    virtual_inertia: Vec3 | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "stiffness", positive_number("AttitudeGains.stiffness", self.stiffness, "s⁻²")
        )
        object.__setattr__(
            self, "damping", _vec3("AttitudeGains.damping", self.damping, "s⁻¹", positive=True)
        )
        if self.virtual_inertia is not None:
            object.__setattr__(
                self,
                "virtual_inertia",
                _vec3("AttitudeGains.virtual_inertia", self.virtual_inertia, "kg·m²",
                      positive=True),
            )


@dataclass(frozen=True)
class Admittance:
    """Virtual system (39): ``M_a x̃̈_v + D_a x̃̇_v + K_a x̃_v = τ_v`` with τ_v = [f̂_e, m̂_e,z].

    Attributes:
        mass: M_a (kg).
        damping: (3,) D_a (N·s/m), world x, y, z.
        stiffness: (3,) K_a (N/m); zero is the damping mode of Fig. 9, where the steady-state
            velocity under a constant force is ``D_a⁻¹ τ_v``.
        yaw_inertia: I_a,z (kg·m²); None leaves the yaw reference alone.
        yaw_damping: D_a,ψ (N·m·s/rad).
        yaw_stiffness: K_a,ψ (N·m/rad).
    """

    mass: float
    damping: Vec3
    stiffness: Vec3 = (0.0, 0.0, 0.0)
    yaw_inertia: float | None = None
    yaw_damping: float = 0.0
    yaw_stiffness: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive_number("Admittance.mass", self.mass, "kg"))
        object.__setattr__(
            self, "damping", _vec3("Admittance.damping", self.damping, "N·s/m", positive=True)
        )
        object.__setattr__(self, "stiffness", _vec3("Admittance.stiffness", self.stiffness, "N/m"))
        if self.yaw_inertia is not None:
            object.__setattr__(
                self, "yaw_inertia",
                positive_number("Admittance.yaw_inertia", self.yaw_inertia, "kg·m²"),
            )
            object.__setattr__(
                self, "yaw_damping",
                positive_number("Admittance.yaw_damping", self.yaw_damping, "N·m·s/rad"),
            )
            ks = float(self.yaw_stiffness)
            if not math.isfinite(ks) or ks < 0.0:
                raise ConfigError(
                    f"Admittance.yaw_stiffness: expected a non-negative number (N·m/rad), "
                    f"got {self.yaw_stiffness!r}"
                )
