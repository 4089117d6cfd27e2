"""The parts of a vehicle description: rotors, propulsion groups, hull, force-torque sensor,
detector thresholds, and the C_T/k_T conversions."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import ConvexHull, QhullError

__all__ = [
    "DetectorSection",
    "FtSensor",
    "Hull",
    "PropulsionGroup",
    "Rotor",
    "c_q_to_k_q",
    "c_t_to_k_t",
    "k_q_to_c_q",
    "k_t_to_c_t",
]

FloatArray = NDArray[np.float64]

TWO_PI_SQ = (2.0 * math.pi) ** 2


def c_t_to_k_t(c_t: float, rho: float, diameter: float) -> float:
    """k_T (N/(rad/s)²) from C_T in the rev/s convention: ``k_T = ρ C_T D⁴ / (2π)²``."""
    return rho * c_t * diameter**4 / TWO_PI_SQ


def c_q_to_k_q(c_q: float, rho: float, diameter: float) -> float:
    """k_Q (N·m/(rad/s)²) from C_Q in the rev/s convention: ``k_Q = ρ C_Q D⁵ / (2π)²``."""
    return rho * c_q * diameter**5 / TWO_PI_SQ


def k_t_to_c_t(k_t: float, rho: float, diameter: float) -> float:
    """C_T (rev/s convention) from k_T (N/(rad/s)²); inverse of :func:`c_t_to_k_t`."""
    return k_t * TWO_PI_SQ / (rho * diameter**4)


def k_q_to_c_q(k_q: float, rho: float, diameter: float) -> float:
    """C_Q (rev/s convention) from k_Q (N·m/(rad/s)²); inverse of :func:`c_q_to_k_q`."""
    return k_q * TWO_PI_SQ / (rho * diameter**5)


@dataclass(frozen=True)
class Rotor:
    """One rotor (motor and propeller).

    Attributes:
        position: (3,) rotor centre r_i in the body FRD frame (m).
        axis: (3,) unit thrust direction n_i in the body frame; [0, 0, -1] for an upward thrust.
        spin: δ_i of eq. (5): the rotor's drag torque on the body is ``spin * Q * axis``.
            With ``axis = [0, 0, -1]``, ``spin = +1`` is a rotor turning clockwise seen from above.
        diameter: propeller diameter D (m), or None when unknown.
        group: name of the propulsion group whose coefficients apply.
    """

    position: FloatArray
    axis: FloatArray
    spin: int
    diameter: float | None
    group: str


@dataclass(frozen=True)
class PropulsionGroup:
    """Propulsion coefficients shared by the rotors of one group (e.g. upper or lower props).

    Attributes:
        k_t: thrust coefficient T/ω² (N/(rad/s)²), or None when not yet identified.
        k_q: drag-torque coefficient |Q|/ω² (N·m/(rad/s)²), or None.
        i_r: rotor + propeller inertia about the spin axis I_r (kg·m²), or None.
        k_q0: motor torque constant K_q,0 of eq. (8) (N·m/A), or None.
        k_q1: motor torque coefficient K_q,1 of eq. (8) (N·m/A²), or None.
        speed_min: lowest rotor speed the motor holds (rad/s), or None.
        speed_max: highest rotor speed (rad/s), or None.
        thrust_max: thrust of one rotor at full command (N); thrust_expo: e of the command
            curve T/T_max = (1 − e) r + e r² (None: the log's); torque_ratio: k_Q/k_T (m).
    """

    k_t: float | None = None
    k_q: float | None = None
    i_r: float | None = None
    k_q0: float | None = None
    k_q1: float | None = None
    speed_min: float | None = None
    speed_max: float | None = None
    thrust_max: float | None = None
    thrust_expo: float | None = None
    torque_ratio: float | None = None


@dataclass(frozen=True)
class Hull:
    """Convex hull of the vehicle in the body frame, for collision isolation and contacts.

    Attributes:
        vertices: (k, 3) hull vertices in the body FRD frame (m).
        equations: (f, 4) outward facets ``[n, d]`` with ``n·x + d <= 0`` inside (scipy convention).
        box: (3,) full extents when the hull was given as a centred box, else None.
    """

    vertices: FloatArray
    equations: FloatArray
    box: FloatArray | None = None

    @classmethod
    def from_box(cls, extents: ArrayLike) -> Hull:
        """A box of full extents (3,) (m) centred on the body origin."""
        e = np.asarray(extents, dtype=float).reshape(3) / 2.0
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return cls.from_vertices(signs * e, box=2.0 * e)

    @classmethod
    def from_vertices(cls, vertices: ArrayLike, box: FloatArray | None = None) -> Hull:
        """The convex hull of points (k, 3) (m); raises ValueError when they span no volume."""
        v = np.asarray(vertices, dtype=float)
        try:
            hull = ConvexHull(v)
        except QhullError as err:
            raise ValueError("the points span no volume") from err
        eq = np.asarray(hull.equations, dtype=float)
        # merge coplanar triangles so each face appears once
        eq = np.unique(np.round(eq, 12), axis=0)
        return cls(vertices=v[hull.vertices], equations=eq, box=box)

    def contains(self, points: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether points (..., 3) lie inside or on the hull."""
        p = np.asarray(points, dtype=float)
        inside: NDArray[np.bool_] = np.all(
            p @ self.equations[:, :3].T + self.equations[:, 3] <= tol, axis=-1
        )
        return inside


@dataclass(frozen=True)
class FtSensor:
    """Pose of a six-axis force-torque sensor in the body frame.

    Attributes:
        position: (3,) sensor origin in the body FRD frame (m).
        rotation: (3, 3) rotation from the sensor axes to the body FRD axes.
        measures: ``on_vehicle`` when the logged wrench is the one the sensor applies to the
            vehicle, ``by_vehicle`` when it is the one the vehicle applies to the sensor.
    """

    position: FloatArray
    rotation: FloatArray
    measures: Literal["on_vehicle", "by_vehicle"] = "on_vehicle"



@dataclass(frozen=True)
class DetectorSection:
    """Detector thresholds for this vehicle (the ``detector:`` section, written by
    ``wrenchid calibrate`` from contact-free flights); replay uses them unless told otherwise.

    A high-pass threshold is a statement about the noise *after* a particular filter and
    estimator gain: the section records the high-pass and K_I,f the thresholds were measured
    with, and replay uses them only with the same.

    Attributes:
        f_c: (3,) CD thresholds f_c,i of (40) per body axis (N), or None.
        f_k: CD0/contact threshold of (41) (N), or None.
        k_sigma: the multiple of the noise spread the thresholds were set with, or None.
        highpass: the high-pass type (``butter`` or ``bessel``) they were measured with.
        order: its order.
        cutoff_hz: its cutoff (Hz).
        k_force: (3,) the force-estimator gains K_I,f (1/s) they were measured with.
    """

    f_c: FloatArray | None = None
    f_k: float | None = None
    k_sigma: float | None = None
    highpass: str | None = None
    order: int | None = None
    cutoff_hz: float | None = None
    k_force: FloatArray | None = None

    def to_dict(self) -> dict[str, Any]:
        """The section in the vehicle-file schema (keys that are set)."""
        out: dict[str, Any] = {}
        if self.f_c is not None:
            out["f_c"] = [float(x) for x in self.f_c]
        for key in ("f_k", "k_sigma", "highpass", "order", "cutoff_hz"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        if self.k_force is not None:
            out["k_force"] = [float(x) for x in self.k_force]
        return out
