"""The :class:`Vehicle`: geometry, mass properties, propulsion model, drag and sensors."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy  # its submodules load on first use: readers of results never pay for them
import yaml
from numpy.typing import ArrayLike, NDArray

from wrenchid.errors import VehicleError
from wrenchid.fileio import write_text
from wrenchid.frames import GRAVITY
from wrenchid.model import gravity_torque
from wrenchid.vehicle.parts import DetectorSection, FtSensor, Hull, PropulsionGroup, Rotor

__all__ = ["Vehicle"]

FloatArray = NDArray[np.float64]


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
        drag: (3,) linear aerodynamic drag per body axis D (N·s/m), or None: the body drag
            force is −D ⊙ v_b for the air velocity v_b in body axes.
        rotor_drag: rotor drag k_d (N·s/m per rad/s), or None: each rotor adds −k_d ω_i v_∥,i,
            v_∥,i the air velocity in the plane of its disc (induced drag and blade flapping,
            proportional to the rotor speed).
        topics: stream overrides ``{stream: "TOPIC[:field.path[index]]"}``.
        identification: the ``identification`` section written by ``wrenchid identify``.
        detector: the ``detector`` section (thresholds written by ``wrenchid calibrate``).
        calibration: the ``calibration`` section written by ``wrenchid calibrate`` (the logs,
            the drag fit and the noise the thresholds come from), kept as is.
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
    rotor_drag: float | None = None
    topics: Mapping[str, str] = field(default_factory=dict)
    identification: Mapping[str, Any] | None = None
    detector: DetectorSection | None = None
    calibration: Mapping[str, Any] | None = None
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
        """(N,) drag-torque coefficients k_Q (N·m/(rad/s)²), else ``torque_ratio · k_t`` where
        a group gives only the ratio k_Q/k_T; raises VehicleError when neither is known."""
        groups = {k: g if g.k_q is not None or g.torque_ratio is None or g.k_t is None
                  else replace(g, k_q=g.torque_ratio * g.k_t) for k, g in self.propulsion.items()}
        return replace(self, propulsion=groups)._per_rotor("k_q")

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
            u = scipy.optimize.nnls(b, target)[0]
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
                name: {k: getattr(g, k) for k in GROUP_KEYS_OUT if getattr(g, k) is not None}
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
        if self.rotor_drag is not None:
            out["rotor_drag"] = self.rotor_drag
        if self.topics:
            out["topics"] = dict(self.topics)
        if self.identification is not None:
            out["identification"] = dict(self.identification)
        if self.detector is not None:
            out["detector"] = self.detector.to_dict()
        if self.calibration is not None:
            out["calibration"] = dict(self.calibration)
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


GROUP_KEYS_OUT = ("k_t", "k_q", "i_r", "k_q0", "k_q1", "speed_min", "speed_max", "thrust_max",
                   "thrust_expo", "torque_ratio")


def _inertia_out(inertia: FloatArray) -> list[float] | list[list[float]]:
    if np.allclose(inertia, np.diag(np.diag(inertia))):
        return [float(x) for x in np.diag(inertia)]
    return [[float(x) for x in row] for row in inertia]


def _matrix_to_rpy_deg(r: FloatArray) -> list[float]:
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    yaw = math.atan2(r[1, 0], r[0, 0])
    return [round(math.degrees(a), 9) for a in (roll, pitch, yaw)]

