"""The vehicle description: geometry, mass properties and propulsion model.

A vehicle file is YAML with the keys documented in README.md ("Vehicle file"). It is read by
:func:`load_vehicle` into an immutable :class:`Vehicle`. Every mistake in a file produces one
:class:`~wrenchid.errors.VehicleError` naming the file, the key path, what was expected and what
was found, e.g. ``v.yaml: rotors[2].position: expected 3 numbers (m), got 2``.

Propulsion coefficients are stored as ``k_t = T / ω²`` (N/(rad/s)²) and ``k_q = |Q| / ω²``
(N·m/(rad/s)²). A file may give the nondimensional ``c_t``, ``c_q`` instead, in the standard
rev/s convention ``T = ρ C_T n² D⁴``, ``Q = ρ C_Q n² D⁵`` (n = ω / 2π), which is the convention
of the paper's Table IV.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import nnls
from scipy.spatial import ConvexHull, QhullError

from wrenchid.errors import VehicleError
from wrenchid.fileio import write_text
from wrenchid.frames import FLU_TO_FRD, GRAVITY, rpy_to_matrix
from wrenchid.model import gravity_torque
from wrenchid.yamlfile import read_yaml

__all__ = [
    "FtSensor",
    "Hull",
    "PropulsionGroup",
    "Rotor",
    "Vehicle",
    "c_q_to_k_q",
    "c_t_to_k_t",
    "k_q_to_c_q",
    "k_t_to_c_t",
    "load_vehicle",
    "vehicle_from_dict",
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
class Vehicle:
    """A multirotor: mass properties, rotors, propulsion model, hull and sensors.

    Attributes:
        name: a label for reports.
        mass: 𝓜 (kg).
        inertia: (3, 3) symmetric positive-definite 𝓘 about the body origin (kg·m²).
        cog: (3,) centre of gravity r_g in the body frame (m).
        air_density: ρ (kg/m³).
        rotors: the rotors, in the order of the rotor streams in the logs.
        propulsion: coefficients per rotor group.
        motor_time_constant: first-order motor lag (s), or None.
        pole_pairs: motor pole pairs (electrical RPM / pole_pairs = mechanical RPM), or None.
        hull: convex hull for contact isolation, or None.
        ft_sensor: pose of a force-torque sensor, or None.
        drag: (3,) linear aerodynamic drag per body axis D (N·s/m), or None.
        topics: stream overrides ``{stream: "TOPIC[:field.path[index]]"}``.
        identification: the ``identification`` section written by ``wrenchid identify``.
        source: the file the vehicle was read from, when there is one.
    """

    name: str
    mass: float
    inertia: FloatArray
    cog: FloatArray
    air_density: float
    rotors: tuple[Rotor, ...]
    propulsion: Mapping[str, PropulsionGroup]
    motor_time_constant: float | None = None
    pole_pairs: int | None = None
    hull: Hull | None = None
    ft_sensor: FtSensor | None = None
    drag: FloatArray | None = None
    topics: Mapping[str, str] = field(default_factory=dict)
    identification: Mapping[str, Any] | None = None
    source: Path | None = None

    # ---- per-rotor views -------------------------------------------------------------------
    @property
    def n_rotors(self) -> int:
        """Number of rotors N."""
        return len(self.rotors)

    @property
    def positions(self) -> FloatArray:
        """(N, 3) rotor positions r_i (m, body FRD)."""
        return np.array([r.position for r in self.rotors])

    @property
    def axes(self) -> FloatArray:
        """(N, 3) unit thrust axes n_i (body FRD)."""
        return np.array([r.axis for r in self.rotors])

    @property
    def spins(self) -> FloatArray:
        """(N,) rotational senses δ_i ∈ {−1, +1}."""
        return np.array([float(r.spin) for r in self.rotors])

    def _per_rotor(self, key: str, *, required: bool = True) -> FloatArray:
        values = []
        for i, rotor in enumerate(self.rotors):
            v = getattr(self.propulsion[rotor.group], key)
            if v is None:
                if required:
                    raise VehicleError(
                        f"{self._where()}propulsion.{rotor.group}.{key}: needed for rotor {i}, "
                        "got no value (run `wrenchid identify` or give it in the vehicle file)"
                    )
                v = math.nan
            values.append(float(v))
        return np.array(values)

    def _where(self) -> str:
        return f"{self.source}: " if self.source else ""

    @property
    def k_t(self) -> FloatArray:
        """(N,) thrust coefficients k_T (N/(rad/s)²); raises VehicleError when missing."""
        return self._per_rotor("k_t")

    @property
    def k_q(self) -> FloatArray:
        """(N,) drag-torque coefficients k_Q (N·m/(rad/s)²); raises VehicleError when missing."""
        return self._per_rotor("k_q")

    @property
    def i_r(self) -> FloatArray:
        """(N,) rotor inertias I_r (kg·m²); zero where not given."""
        v = self._per_rotor("i_r", required=False)
        return np.nan_to_num(v, nan=0.0)

    @property
    def groups(self) -> tuple[str, ...]:
        """Group names in order of first appearance among the rotors."""
        return tuple(dict.fromkeys(r.group for r in self.rotors))

    def group_index(self, group: str) -> NDArray[np.intp]:
        """Indices of the rotors that belong to ``group``."""
        return np.array([i for i, r in enumerate(self.rotors) if r.group == group], dtype=np.intp)

    # ---- propulsion model, eqs. (5)-(8) ----------------------------------------------------
    def allocation(self) -> FloatArray:
        """Control allocation matrix B (6, N) of eq. (5): ``[f; m] = B u`` with u = ω² (rad/s)².

        Column i is ``[k_T,i n_i ; k_T,i r_i × n_i + δ_i k_Q,i n_i]``.
        """
        n = self.axes
        kt = self.k_t
        kq = self.k_q
        force = kt[:, None] * n
        torque = kt[:, None] * np.cross(self.positions, n) + (self.spins * kq)[:, None] * n
        return np.vstack([force.T, torque.T])

    def rotor_accel_matrix(self) -> FloatArray:
        """B_r (6, N): the rotor-acceleration torque of eq. (7), ``[0; δ_i I_r,i n_i]``.

        The control wrench with rotor acceleration is ``B ω² + B_r ω̇``.
        """
        b = np.zeros((6, self.n_rotors))
        b[3:] = ((self.spins * self.i_r)[:, None] * self.axes).T
        return b

    def control_wrench(
        self,
        rotor_speed: ArrayLike,
        rotor_accel: ArrayLike | None = None,
        rotor_current: ArrayLike | None = None,
    ) -> FloatArray:
        """Body-frame control wrench τ = [f; m] from rotor speeds, eqs. (5)-(8).

        Args:
            rotor_speed: (n, N) or (N,) rotor speeds ω (rad/s). The sign is ignored: thrust
                and drag torque scale with ω².
            rotor_accel: optional (n, N) rotor accelerations ω̇ (rad/s²): adds I_r ω̇ of (7).
            rotor_current: optional (n, N) motor currents i_a (A): the drag torque about each
                rotor axis is then ``(K_q0 + K_q1 i_a) i_a`` of (8) instead of k_Q ω² (+ I_r ω̇);
                thrust still comes from k_T ω².

        Returns:
            (n, 6) or (6,) wrench: force (N) then torque (N·m), body FRD, about the body origin.
        """
        w = np.asarray(rotor_speed, dtype=float)
        single = w.ndim == 1
        w2 = np.atleast_2d(w) ** 2
        n = self.axes
        kt = self.k_t
        thrust = w2 * kt  # (n, N)
        force = thrust @ n
        torque = thrust @ np.cross(self.positions, n)
        if rotor_current is not None:
            q = self.motor_torque(rotor_current)
        else:
            q = w2 * self.k_q
            if rotor_accel is not None:
                q = q + np.atleast_2d(np.asarray(rotor_accel, dtype=float)) * self.i_r
        torque = torque + (q * self.spins) @ n
        out = np.hstack([force, torque])
        return out[0] if single else out

    def motor_torque(self, rotor_current: ArrayLike) -> FloatArray:
        """Rotor torque magnitudes Q_i = (K_q0 + K_q1 i_a) i_a of eq. (8), shape like the input.

        Raises:
            VehicleError: when a group has no K_q0 (K_q1 defaults to zero).
        """
        i = np.atleast_2d(np.asarray(rotor_current, dtype=float))
        k0 = self._per_rotor("k_q0")
        k1 = np.nan_to_num(self._per_rotor("k_q1", required=False), nan=0.0)
        q: FloatArray = (k0 + k1 * i) * i
        return q

    def gravity_torque(self, rotation: ArrayLike) -> FloatArray:
        """m_g = 𝓜 g r_g × (Rᵀ e3) of eq. (2)/(15), shape (n, 3) for rotations (n, 3, 3)."""
        return gravity_torque(self.mass, self.cog, rotation)

    def hover_speeds(self) -> FloatArray:
        """Rotor speeds (N,) (rad/s) that hold the vehicle level against gravity.

        Solves ``B u = [0, 0, −𝓜 g, −m_g]`` for u = ω² >= 0 (non-negative least squares,
        minimum norm among exact solutions for symmetric vehicles).
        """
        b = self.allocation()
        target = np.concatenate([[0.0, 0.0, -self.mass * GRAVITY], -self.gravity_torque(np.eye(3))])
        u_ls = np.linalg.lstsq(b, target, rcond=None)[0]
        if np.all(u_ls >= 0.0):
            u = u_ls
        else:
            u = nnls(b, target)[0]
        speeds: FloatArray = np.sqrt(u)
        return speeds

    def with_propulsion(self, group: str, **values: float | None) -> Vehicle:
        """A copy with some coefficients of one group replaced."""
        groups = dict(self.propulsion)
        groups[group] = replace(groups[group], **values)
        return replace(self, propulsion=groups)

    # ---- serialisation ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain mapping in the vehicle-file schema (k_t/k_q form), for YAML output."""
        out: dict[str, Any] = {
            "name": self.name,
            "mass": self.mass,
            "inertia": _inertia_out(self.inertia),
            "cog": [float(x) for x in self.cog],
            "air_density": self.air_density,
            "rotors": [{"position": [float(x) for x in r.position],
                        "axis": [float(x) for x in r.axis], "spin": r.spin,
                        "diameter": r.diameter, "group": r.group} for r in self.rotors],
            "propulsion": {
                name: {k: getattr(g, k) for k in _GROUP_KEYS_OUT if getattr(g, k) is not None}
                for name, g in self.propulsion.items()
            },
        }
        if self.motor_time_constant is not None:
            out["motor_time_constant"] = self.motor_time_constant
        if self.pole_pairs is not None:
            out["pole_pairs"] = self.pole_pairs
        if self.hull is not None:
            out["hull"] = (
                {"box": [float(x) for x in self.hull.box]}
                if self.hull.box is not None
                else {"vertices": [[float(x) for x in v] for v in self.hull.vertices]}
            )
        if self.ft_sensor is not None:
            rpy = _matrix_to_rpy_deg(self.ft_sensor.rotation)
            out["ft_sensor"] = {
                "position": [float(x) for x in self.ft_sensor.position],
                "rpy_deg": rpy,
                "frame": "FRD",
                "measures": self.ft_sensor.measures,
            }
        if self.drag is not None:
            out["drag"] = [float(x) for x in self.drag]
        if self.topics:
            out["topics"] = dict(self.topics)
        if self.identification is not None:
            out["identification"] = dict(self.identification)
        return out

    def to_yaml(self) -> str:
        """The vehicle as YAML text in the vehicle-file schema."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None,
                              allow_unicode=True)

    def save(self, path: str | Path) -> None:
        """Write the vehicle file atomically (:func:`wrenchid.fileio.write_text`).

        Raises:
            OutputError: the file cannot be written; nothing is left behind.
        """
        write_text(path, self.to_yaml())


_GROUP_KEYS_OUT = ("k_t", "k_q", "i_r", "k_q0", "k_q1", "speed_min", "speed_max", "thrust_max",
                   "thrust_expo", "torque_ratio")
_TOP_KEYS = {
    "name", "mass", "inertia", "cog", "air_density", "rotors", "propulsion",
    "motor_time_constant", "pole_pairs", "hull", "ft_sensor", "drag", "topics", "identification",
}
_REQUIRED = ("mass", "inertia", "rotors")
_ROTOR_KEYS = {"position", "axis", "spin", "diameter", "group"}
_GROUP_KEYS = {"k_t", "k_q", "c_t", "c_q", *_GROUP_KEYS_OUT}
_FT_KEYS = {"position", "rpy_deg", "frame", "measures"}


def _inertia_out(inertia: FloatArray) -> list[float] | list[list[float]]:
    if np.allclose(inertia, np.diag(np.diag(inertia))):
        return [float(x) for x in np.diag(inertia)]
    return [[float(x) for x in row] for row in inertia]


def _matrix_to_rpy_deg(r: FloatArray) -> list[float]:
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    yaw = math.atan2(r[1, 0], r[0, 0])
    return [round(math.degrees(a), 9) for a in (roll, pitch, yaw)]


MAX_MAGNITUDE = 1e9
"""Largest magnitude of any number in a vehicle file, in its unit: far above every physical
value (a 10⁹ kg vehicle, 10⁹ rad/s), far below what overflows the arithmetic (squares, sums of
squares) in float64."""
MAX_ROTORS = 64
"""Most rotors in a vehicle file (the largest multirotors flown have 18-32)."""
MAX_HULL_VERTICES = 10_000
"""Most hull vertices (a convex hull of a scanned airframe needs a few hundred)."""


class _Reader:
    """Validating accessors that know the file name for messages."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, expected: str, got: object) -> VehicleError:
        shown = "nothing" if got is _MISSING else repr(got)
        if len(shown) > 80:
            shown = shown[:77] + "..."
        where = f"{path}: " if path else "the top level: "
        return VehicleError(f"{self.source}: {where}expected {expected}, got {shown}")

    def number(
        self,
        d: Mapping[str, Any],
        key: str,
        path: str,
        unit: str,
        *,
        positive: bool = False,
        nonneg: bool = False,
        optional: bool = False,
    ) -> float | None:
        v = d.get(key, _MISSING)
        if v is _MISSING or v is None:
            if optional:
                return None
            raise self.fail(path, f"a number ({unit})", v)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(path, f"a number ({unit})", v)
        x = float(v)
        if not math.isfinite(x) or abs(x) > MAX_MAGNITUDE:
            raise self.fail(path, f"a finite number of at most {MAX_MAGNITUDE:g} in magnitude "
                            f"({unit})", v)
        if positive and x <= 0:
            raise self.fail(path, f"a positive number ({unit})", v)
        if nonneg and x < 0:
            raise self.fail(path, f"a non-negative number ({unit})", v)
        return x

    def vector(self, v: object, path: str, n: int, unit: str) -> FloatArray:
        if not isinstance(v, Sequence) or isinstance(v, str):
            raise self.fail(path, f"a list of {n} numbers ({unit})", v)
        if len(v) != n:
            raise VehicleError(
                f"{self.source}: {path}: expected {n} numbers ({unit}), got {len(v)}"
            )
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x) \
                    or abs(x) > MAX_MAGNITUDE:
                raise self.fail(f"{path}[{i}]", f"a finite number of at most {MAX_MAGNITUDE:g} "
                                f"in magnitude ({unit})", x)
            out.append(float(x))
        return np.array(out)

    def mapping(self, v: object, path: str, allowed: set[str] | None) -> Mapping[str, Any]:
        if not isinstance(v, Mapping):
            raise self.fail(path, "a mapping", v)
        if allowed is not None:
            unknown = sorted(str(k) for k in v if k not in allowed)
            if unknown:
                raise VehicleError(
                    f"{self.source}: {path}{'.' if path else ''}{unknown[0]}: unknown key "
                    f"(expected one of {', '.join(sorted(allowed))})"
                )
        return v


_MISSING: Any = object()


def load_vehicle(path: str | Path) -> Vehicle:
    """Read and validate a vehicle file (YAML).

    Raises:
        VehicleError: for any mistake, naming the file, key path, expected and got.
    """
    p = Path(path)
    data = read_yaml(p, VehicleError, "the vehicle file")
    vehicle = vehicle_from_dict(data, source=str(p))
    return replace(vehicle, source=p)


def vehicle_from_dict(data: object, source: str = "<vehicle>") -> Vehicle:
    """Validate a mapping in the vehicle-file schema and build a :class:`Vehicle`.

    Args:
        data: the parsed YAML document.
        source: a name for messages (usually the file path).
    """
    rd = _Reader(source)
    if data is None:
        raise VehicleError(f"{source}: expected a vehicle description, got an empty file")
    d = rd.mapping(data, "", _TOP_KEYS)
    for key in _REQUIRED:
        if key not in d:
            raise VehicleError(f"{source}: {key}: required key is missing")

    name = d.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise rd.fail("name", "a string", name)
    mass = rd.number(d, "mass", "mass", "kg", positive=True)
    assert mass is not None
    inertia = _parse_inertia(rd, d["inertia"])
    cog = rd.vector(d.get("cog", [0.0, 0.0, 0.0]), "cog", 3, "m")
    rho = rd.number(d, "air_density", "air_density", "kg/m³", positive=True, optional=True)
    rho = 1.225 if rho is None else rho

    raw_groups = d.get("propulsion", {})
    groups_map = rd.mapping(raw_groups if raw_groups is not None else {}, "propulsion", None)
    rotors = _parse_rotors(rd, d["rotors"], groups_map)
    propulsion = {str(gname): _parse_group(rd, str(gname), graw, rotors, rho)
                  for gname, graw in groups_map.items()}

    tau = rd.number(d, "motor_time_constant", "motor_time_constant", "s",
                    positive=True, optional=True)
    drag = None
    if d.get("drag") is not None:
        drag = rd.vector(d["drag"], "drag", 3, "N·s/m")
        if np.any(drag < 0):
            raise rd.fail("drag", "non-negative drag coefficients (N·s/m)", d["drag"])
    ident = d.get("identification")
    if ident is not None and not isinstance(ident, Mapping):
        raise rd.fail("identification", "a mapping", ident)

    return Vehicle(
        name=name,
        mass=mass,
        inertia=inertia,
        cog=cog,
        air_density=rho,
        rotors=rotors,
        propulsion=propulsion,
        motor_time_constant=tau,
        pole_pairs=_parse_pole_pairs(rd, d.get("pole_pairs")),
        hull=_parse_hull(rd, d.get("hull")),
        ft_sensor=_parse_ft(rd, d.get("ft_sensor")),
        drag=drag,
        topics=_parse_topics(rd, d.get("topics") or {}),
        identification=ident,
    )


def _parse_rotors(rd: _Reader, rotors_raw: object, groups_map: Mapping[Any, Any]
                  ) -> tuple[Rotor, ...]:
    """``rotors:``, each in a group defined under ``propulsion:``."""
    source = rd.source
    if not isinstance(rotors_raw, Sequence) or isinstance(rotors_raw, str) or not rotors_raw:
        raise rd.fail("rotors", "a non-empty list of rotors", rotors_raw)
    if len(rotors_raw) > MAX_ROTORS:
        raise VehicleError(f"{source}: rotors: expected at most {MAX_ROTORS} rotors, got "
                           f"{len(rotors_raw)}")
    rotors: list[Rotor] = []
    for i, rr in enumerate(rotors_raw):
        path = f"rotors[{i}]"
        r = rd.mapping(rr, path, _ROTOR_KEYS)
        if "position" not in r:
            raise VehicleError(f"{source}: {path}.position: required key is missing")
        pos = rd.vector(r["position"], f"{path}.position", 3, "m")
        axis = rd.vector(r.get("axis", [0.0, 0.0, -1.0]), f"{path}.axis", 3, "unit vector")
        norm = float(np.linalg.norm(axis))
        if abs(norm - 1.0) > 1e-3:
            raise VehicleError(
                f"{source}: {path}.axis: expected a unit vector, got length {norm:.4g}"
            )
        spin = r.get("spin", _MISSING)
        if spin not in (1, -1) or isinstance(spin, bool):
            raise rd.fail(f"{path}.spin", "1 or -1", spin)
        diameter = rd.number(r, "diameter", f"{path}.diameter", "m", positive=True, optional=True)
        group = r.get("group", "main")
        if not isinstance(group, str):
            raise rd.fail(f"{path}.group", "a group name (string)", group)
        if group not in groups_map:
            known = ", ".join(sorted(map(str, groups_map))) or "none"
            raise VehicleError(
                f"{source}: {path}.group: expected a group defined under propulsion "
                f"({known}), got {group!r}"
            )
        rotors.append(Rotor(pos, axis / norm, int(spin), diameter, group))
    return tuple(rotors)


def _parse_group(rd: _Reader, gname: str, graw: object, rotors: Sequence[Rotor],
                 rho: float) -> PropulsionGroup:
    """One ``propulsion.<group>``: k_t, k_q (or c_t, c_q with the rotors' diameter), i_r,
    k_q0, k_q1, speed limits."""
    source = rd.source
    path = f"propulsion.{gname}"
    g = rd.mapping(graw if graw is not None else {}, path, _GROUP_KEYS)
    members = [r for r in rotors if r.group == gname]
    diameters = {r.diameter for r in members}
    vals: dict[str, float | None] = {}
    for key in _GROUP_KEYS_OUT:
        vals[key] = rd.number(g, key, f"{path}.{key}", _UNITS[key], optional=True,
                              positive=key in ("k_t", "k_q", "thrust_max", "torque_ratio"),
                              nonneg=key in ("i_r", "speed_min", "speed_max"))
    expo = vals["thrust_expo"]
    if expo is not None and not -1.0 <= expo <= 1.0:
        raise rd.fail(f"{path}.thrust_expo", "a curve exponent from -1 to 1", expo)
    for nd, dim in (("c_t", "k_t"), ("c_q", "k_q")):
        c = rd.number(g, nd, f"{path}.{nd}", "nondimensional", positive=True, optional=True)
        if c is None:
            continue
        if vals[dim] is not None:
            raise VehicleError(f"{source}: {path}: expected one of {dim} or {nd}, got both")
        if not members or None in diameters or len(diameters) != 1:
            raise VehicleError(
                f"{source}: {path}.{nd}: expected every rotor of group {gname!r} to give "
                f"the same diameter (m) to convert {nd}, "
                f"got {sorted(map(str, diameters)) or 'none'}"
            )
        dia = float(next(iter(diameters)))  # type: ignore[arg-type]
        vals[dim] = (c_t_to_k_t if nd == "c_t" else c_q_to_k_q)(c, rho, dia)
    lo, hi = vals["speed_min"], vals["speed_max"]
    if lo is not None and hi is not None and lo >= hi:
        raise VehicleError(
            f"{source}: {path}.speed_max: expected more than speed_min ({lo}), got {hi}"
        )
    return PropulsionGroup(**vals)


def _parse_pole_pairs(rd: _Reader, raw: object) -> int | None:
    if raw is None:
        return None
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < 1:
        raise rd.fail("pole_pairs", "a positive integer", raw)
    return raw


def _parse_topics(rd: _Reader, raw: object) -> dict[str, str]:
    topics: dict[str, str] = {}
    for k, v in rd.mapping(raw, "topics", None).items():
        if not isinstance(v, str) or not v:
            raise rd.fail(f"topics.{k}", "a topic name or TOPIC:field.path", v)
        topics[str(k)] = v
    return topics


_UNITS = {
    "k_t": "N/(rad/s)²",
    "k_q": "N·m/(rad/s)²",
    "i_r": "kg·m²",
    "k_q0": "N·m/A",
    "k_q1": "N·m/A²",
    "speed_min": "rad/s",
    "speed_max": "rad/s",
    "thrust_max": "N",
    "thrust_expo": "1",
    "torque_ratio": "m",
}


def _parse_inertia(rd: _Reader, v: object) -> FloatArray:
    expected = "3 diagonal values or a 3x3 matrix (kg·m²)"
    if not isinstance(v, Sequence) or isinstance(v, str):
        raise rd.fail("inertia", expected, v)
    if len(v) == 3 and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v):
        m = np.diag(rd.vector(v, "inertia", 3, "kg·m²"))
    elif len(v) == 3 and all(isinstance(x, Sequence) and not isinstance(x, str) for x in v):
        m = np.array([rd.vector(row, f"inertia[{i}]", 3, "kg·m²") for i, row in enumerate(v)])
    else:
        raise VehicleError(
            f"{rd.source}: inertia: expected {expected}, got {len(v)} entries"
        )
    if not np.allclose(m, m.T, rtol=1e-9, atol=1e-15):
        raise VehicleError(f"{rd.source}: inertia: expected a symmetric matrix, got {m.tolist()}")
    eig = np.linalg.eigvalsh(m)
    if eig.min() <= 1e-12 * max(1.0, float(abs(eig).max())) or eig.min() <= 0:
        raise VehicleError(
            f"{rd.source}: inertia: expected a positive-definite matrix, "
            f"got eigenvalues {[float(f'{e:.4g}') for e in eig]}"
        )
    # principal moments must satisfy the triangle inequality of a physical body
    a, b, c = sorted(eig)
    if c > a + b + 1e-9 * c:
        raise VehicleError(
            f"{rd.source}: inertia: expected principal moments obeying the triangle inequality "
            f"of a rigid body, got {[float(f'{e:.4g}') for e in eig]}"
        )
    return m


def _parse_hull(rd: _Reader, v: object) -> Hull | None:
    if v is None:
        return None
    h = rd.mapping(v, "hull", {"box", "vertices"})
    if ("box" in h) == ("vertices" in h):
        raise rd.fail("hull", "exactly one of box or vertices", dict(h))
    if "box" in h:
        e = rd.vector(h["box"], "hull.box", 3, "m")
        if np.any(e <= 0):
            raise rd.fail("hull.box", "three positive extents (m)", h["box"])
        return Hull.from_box(e)
    raw = h["vertices"]
    if not isinstance(raw, Sequence) or isinstance(raw, str) or len(raw) < 4:
        raise rd.fail("hull.vertices", "at least 4 points [x, y, z] (m)", raw)
    if len(raw) > MAX_HULL_VERTICES:
        raise VehicleError(f"{rd.source}: hull.vertices: expected at most {MAX_HULL_VERTICES} "
                           f"points, got {len(raw)}")
    pts = np.array([rd.vector(p, f"hull.vertices[{i}]", 3, "m") for i, p in enumerate(raw)])
    try:
        return Hull.from_vertices(pts)
    except ValueError:
        raise VehicleError(
            f"{rd.source}: hull.vertices: expected points spanning a volume, got "
            f"{len(pts)} coplanar or degenerate points"
        ) from None


def _parse_ft(rd: _Reader, v: object) -> FtSensor | None:
    if v is None:
        return None
    f = rd.mapping(v, "ft_sensor", _FT_KEYS)
    pos = rd.vector(f.get("position", [0.0, 0.0, 0.0]), "ft_sensor.position", 3, "m")
    rpy = rd.vector(f.get("rpy_deg", [0.0, 0.0, 0.0]), "ft_sensor.rpy_deg", 3, "deg")
    frame = f.get("frame", "FRD")
    if frame not in ("FRD", "FLU"):
        raise rd.fail("ft_sensor.frame", "FRD or FLU", frame)
    measures = f.get("measures", "on_vehicle")
    if measures not in ("on_vehicle", "by_vehicle"):
        raise rd.fail("ft_sensor.measures", "on_vehicle or by_vehicle", measures)
    r = rpy_to_matrix(np.radians(rpy))
    if frame == "FLU":
        # rpy_deg is the sensor orientation relative to body FLU axes
        r = FLU_TO_FRD @ r
    return FtSensor(position=pos, rotation=r, measures=measures)
