"""The gains file of section V-A: the impedance-controller and estimator gains.

:func:`load_gains` reads a YAML gains file (keys in :data:`GAIN_KEYS`, units in
:data:`GAIN_UNITS`) into :class:`Gains`; :func:`gains_from_dict` validates an already parsed
mapping. A matrix gain may be a number (isotropic), 3 diagonal values or a symmetric 3×3 matrix.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from wrenchid.errors import ConfigError
from wrenchid.iss._linalg import FloatArray, sym_eigvals
from wrenchid.iss._record import Record
from wrenchid.vehicle import Vehicle, load_vehicle
from wrenchid.yamlfile import read_yaml

__all__ = ["GAIN_KEYS", "GAIN_UNITS", "Gains", "gains_from_dict", "load_gains"]

GAIN_KEYS: Mapping[str, str] = {
    "vehicle": "optional path of a vehicle file (relative to the gains file) giving mass, "
    "inertia and, from its rotors' k_t and speed_max, T_max",
    "mass": "𝓜, vehicle mass (kg); required unless a vehicle is given",
    "virtual_mass": "𝓜_v, desired apparent mass (kg); default: mass (no inertia shaping)",
    "K1": "translational stiffness (N/m): a number, 3 diagonal values or a 3×3 matrix, ⪰ 0",
    "D1": "translational damping (N·s/m): number, 3 values or 3×3, ≻ 0",
    "inertia": "𝓘, vehicle inertia (kg·m²): number, 3 values or 3×3, ≻ 0; required unless a "
    "vehicle is given",
    "virtual_inertia": "𝓘_v, desired apparent inertia (kg·m²); default: inertia",
    "c_v": "rotational stiffness on ẽ = η̃ε̃ (N·m), > 0",
    "D2": "rotational damping (N·m·s/rad): number, 3 values or 3×3, ≻ 0",
    "K_I_f": "force-estimator gain K_I,f (1/s): number, 3 values or 3×3, ≻ 0",
    "K_I_m": "torque-estimator gain K_I,m (1/s): number, 3 values or 3×3, ≻ 0",
    "T_max": "largest collective thrust (N), > 0; default from the vehicle's rotors",
    "c1": "optional hand-picked c1 of (28) (kg/s), > 0",
    "c2": "optional hand-picked c2 of (28) (kg·m²/s), > 0",
}
"""Keys of a gains file and what they mean (units in parentheses)."""

_MATRIX_KEYS = ("K1", "D1", "inertia", "virtual_inertia", "D2", "K_I_f", "K_I_m")
GAIN_UNITS: Mapping[str, str] = {
    "mass": "kg",
    "virtual_mass": "kg",
    "K1": "N/m",
    "D1": "N·s/m",
    "inertia": "kg·m²",
    "virtual_inertia": "kg·m²",
    "c_v": "N·m",
    "D2": "N·m·s/rad",
    "K_I_f": "1/s",
    "K_I_m": "1/s",
    "T_max": "N",
    "c1": "kg/s",
    "c2": "kg·m²/s",
}
"""The unit of each gain (the keys of :data:`GAIN_KEYS` that are numbers or matrices)."""


@dataclass(frozen=True)
class Gains:
    """The impedance-controller and estimator gains of section V-A, in SI units.

    Attributes:
        mass: 𝓜 (kg).
        virtual_mass: 𝓜_v (kg).
        K1: (3, 3) translational stiffness, symmetric ⪰ 0 (N/m).
        D1: (3, 3) translational damping, symmetric ≻ 0 (N·s/m).
        inertia: (3, 3) 𝓘, symmetric ≻ 0 (kg·m²).
        virtual_inertia: (3, 3) 𝓘_v, symmetric ≻ 0 (kg·m²).
        c_v: rotational stiffness on ẽ = η̃ε̃ (N·m).
        D2: (3, 3) rotational damping ≻ 0 (N·m·s/rad).
        K_I_f: (3, 3) force-estimator gain ≻ 0 (1/s).
        K_I_m: (3, 3) torque-estimator gain ≻ 0 (1/s).
        T_max: thrust limit (N).
        c1: hand-picked c1 (kg/s) or None.
        c2: hand-picked c2 (kg·m²/s) or None.
        source: the gains file, when read from one.
    """

    mass: float
    virtual_mass: float
    K1: FloatArray
    D1: FloatArray
    inertia: FloatArray
    virtual_inertia: FloatArray
    c_v: float
    D2: FloatArray
    K_I_f: FloatArray
    K_I_m: FloatArray
    T_max: float
    c1: float | None = None
    c2: float | None = None
    source: str | None = None

    @property
    def mu_bar(self) -> float:
        """μ̄ = 𝓜_v / 𝓜 (eq. (25))."""
        return self.virtual_mass / self.mass

    @property
    def gamma_bar_min(self) -> float:
        """λmin{Γ̄} with Γ̄ = 𝓘_v 𝓘⁻¹ (eq. (26)); real, as Γ̄ is similar to 𝓘^-½ 𝓘_v 𝓘^-½."""
        w, v = np.linalg.eigh(self.inertia)
        s = v @ np.diag(1.0 / np.sqrt(w)) @ v.T
        return float(sym_eigvals(s @ self.virtual_inertia @ s)[0])

    def stiff_axes(self, rel_tol: float = 1e-9) -> tuple[FloatArray, FloatArray]:
        """The stiff position subspace of K1: (3, p) orthonormal basis V_s and (p,) stiffnesses.

        Axes whose stiffness is below ``rel_tol`` times the largest are free (damping mode);
        for a diagonal K1 the basis columns are unit vectors, in x, y, z order.
        """
        w, v = np.linalg.eigh(0.5 * (self.K1 + self.K1.T))
        scale = max(float(np.max(np.abs(w))), 0.0)
        keep = w > rel_tol * scale if scale > 0 else np.zeros(3, dtype=bool)
        basis = v[:, keep]
        stiff = w[keep]
        # tidy signs and order so that a diagonal K1 gives unit vectors in axis order
        order = np.argsort([int(np.argmax(np.abs(basis[:, i]))) for i in range(basis.shape[1])],
                           kind="stable")
        basis = basis[:, order]
        stiff = stiff[order]
        for i in range(basis.shape[1]):
            if basis[int(np.argmax(np.abs(basis[:, i]))), i] < 0:
                basis[:, i] = -basis[:, i]
        return np.asarray(basis, dtype=float), np.asarray(stiff, dtype=float)

    def scaled(self, name: str, factor: float) -> Gains:
        """A copy with one gain multiplied by ``factor`` (a key of :data:`GAIN_KEYS`)."""
        if name not in GAIN_UNITS or name in ("c1", "c2"):
            raise ConfigError(f"`name`: cannot scale gain {name!r}", param="name")
        value = getattr(self, name)
        return replace(self, **{name: value * factor})

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (matrices as nested lists, SI units)."""
        out: dict[str, Any] = {}
        for key in GAIN_UNITS:
            v = getattr(self, key)
            out[key] = v.tolist() if isinstance(v, np.ndarray) else v
        out["mu_bar"] = self.mu_bar
        out["gamma_bar_min"] = self.gamma_bar_min
        out["source"] = self.source
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<gains>") -> Gains:
        """The gains of :meth:`to_dict`'s values, e.g. as read back from ``iss.json``.

        The derived ``mu_bar`` and ``gamma_bar_min`` are recomputed, not read. Nothing is
        validated beyond types and shapes: the values were validated when first read.

        Raises:
            DataError: a key is missing or has the wrong type (the message names ``source``
                and the key).
        """
        return cls._from_record(Record(data, source))

    @classmethod
    def _from_record(cls, rec: Record) -> Gains:
        mats = {k: rec.array(k, 2, shape=(3, 3)) for k in _MATRIX_KEYS}
        return cls(
            mass=rec.number("mass"),
            virtual_mass=rec.number("virtual_mass"),
            c_v=rec.number("c_v"),
            T_max=rec.number("T_max"),
            c1=rec.optional_number("c1"),
            c2=rec.optional_number("c2"),
            source=rec.optional_text("source"),
            **mats,
        )


class _GainsReader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, expected: str, got: object) -> ConfigError:
        return ConfigError(f"{self.source}: {key}: expected {expected}, got {got!r}")

    def number(self, data: Mapping[str, Any], key: str, *, positive: bool = True) -> float:
        v = data[key]
        unit = GAIN_UNITS.get(key, "")
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(key, f"a number ({unit})", v)
        x = float(v)
        if not math.isfinite(x):
            raise self.fail(key, f"a finite number ({unit})", v)
        if positive and x <= 0:
            raise self.fail(key, f"a positive number ({unit})", v)
        return x

    def matrix(
        self, data: Mapping[str, Any], key: str, *, semidefinite: bool = False
    ) -> FloatArray:
        v = data[key]
        unit = GAIN_UNITS[key]
        shape_msg = f"a number, 3 diagonal values or a 3×3 matrix ({unit})"
        try:
            if isinstance(v, bool):
                raise TypeError
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(key, shape_msg, v) from None
        if arr.ndim == 0:
            m = float(arr) * np.eye(3)
        elif arr.shape == (3,):
            m = np.diag(arr)
        elif arr.shape == (3, 3):
            m = arr
        else:
            raise ConfigError(
                f"{self.source}: {key}: expected {shape_msg}, got shape {arr.shape}"
            )
        if not np.all(np.isfinite(m)):
            raise self.fail(key, f"finite values ({unit})", v)
        if not np.allclose(m, m.T, rtol=1e-9, atol=1e-12 * max(1.0, float(np.max(np.abs(m))))):
            raise self.fail(key, "a symmetric matrix", v)
        m = 0.5 * (m + m.T)
        eig = sym_eigvals(m)
        what = "positive semidefinite" if semidefinite else "positive definite"
        bad = eig[0] < 0 if semidefinite else eig[0] <= 0
        if bad:
            values = ", ".join(f"{e:.6g}" for e in eig)
            raise ConfigError(
                f"{self.source}: {key}: expected a {what} gain ({unit}), "
                f"got eigenvalues [{values}]"
            )
        return np.asarray(m, dtype=float)


def gains_from_dict(
    data: object, source: str = "<gains>", base_dir: str | Path | None = None
) -> Gains:
    """Validate a mapping in the gains-file schema (:data:`GAIN_KEYS`) and build :class:`Gains`.

    Args:
        data: the parsed YAML document.
        source: a name for messages (usually the file path).
        base_dir: directory against which a relative ``vehicle`` path is resolved.

    Raises:
        ConfigError: missing or unknown key, wrong shape, non-positive or indefinite gain.
        VehicleError: the referenced vehicle file is unusable.
    """
    rd = _GainsReader(source)
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping of gains, got {type(data).__name__}")
    d: dict[str, Any] = {str(k): v for k, v in data.items()}
    unknown = sorted(set(d) - set(GAIN_KEYS))
    if unknown:
        raise ConfigError(
            f"{source}: {unknown[0]}: unknown key (expected one of {', '.join(GAIN_KEYS)})"
        )
    vehicle = None
    if d.get("vehicle") is not None:
        ref = d["vehicle"]
        if not isinstance(ref, str):
            raise rd.fail("vehicle", "a path to a vehicle file", ref)
        p = Path(ref)
        if not p.is_absolute() and base_dir is not None:
            p = Path(base_dir) / p
        vehicle = load_vehicle(p)
        if "mass" not in d or d["mass"] is None:
            d["mass"] = vehicle.mass
        if "inertia" not in d or d["inertia"] is None:
            d["inertia"] = vehicle.inertia.tolist()
        if "T_max" not in d or d["T_max"] is None:
            t_max = _vehicle_thrust_max(vehicle)
            if t_max is not None:
                d["T_max"] = t_max
    for key in ("mass", "K1", "D1", "inertia", "c_v", "D2", "K_I_f", "K_I_m", "T_max"):
        if key not in d or d[key] is None:
            hint = ""
            if key in ("mass", "inertia"):
                hint = " (give it, or a vehicle: file)"
            elif key == "T_max":
                hint = " (give it, or a vehicle whose rotors have k_t and speed_max)"
            raise ConfigError(f"{source}: {key}: missing required key, {GAIN_KEYS[key]}{hint}")
    if d.get("virtual_mass") is None:
        d["virtual_mass"] = d["mass"]
    if d.get("virtual_inertia") is None:
        d["virtual_inertia"] = d["inertia"]
    mats = {k: rd.matrix(d, k, semidefinite=(k == "K1")) for k in _MATRIX_KEYS}
    c1 = rd.number(d, "c1") if d.get("c1") is not None else None
    c2 = rd.number(d, "c2") if d.get("c2") is not None else None
    return Gains(
        mass=rd.number(d, "mass"),
        virtual_mass=rd.number(d, "virtual_mass"),
        c_v=rd.number(d, "c_v"),
        T_max=rd.number(d, "T_max"),
        c1=c1,
        c2=c2,
        source=source,
        **mats,
    )


def _vehicle_thrust_max(vehicle: Vehicle) -> float | None:
    """Collective thrust along body −z at every rotor's speed_max (N), or None when unknown."""
    total = 0.0
    for rotor in vehicle.rotors:
        group = vehicle.propulsion[rotor.group]
        if group.k_t is None or group.speed_max is None:
            return None
        total += group.k_t * group.speed_max**2 * max(0.0, -float(rotor.axis[2]))
    return total if total > 0 else None


def load_gains(path: str | Path) -> Gains:
    """Read and validate a gains file (YAML, keys in :data:`GAIN_KEYS`).

    Raises:
        ConfigError: unreadable file, invalid YAML or any invalid gain (file, key, expected, got).
    """
    p = Path(path)
    data = read_yaml(p, ConfigError, "the gains file")
    if data is None:
        raise ConfigError(f"{p}: expected a mapping of gains, got an empty file")
    return gains_from_dict(data, source=str(p), base_dir=p.parent)
