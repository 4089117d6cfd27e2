"""Reading and validating a vehicle file: :func:`load_vehicle`, :func:`vehicle_from_dict`."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import VehicleError
from wrenchid.frames import FLU_TO_FRD, rpy_to_matrix
from wrenchid.vehicle.core import GROUP_KEYS_OUT, Vehicle
from wrenchid.vehicle.parts import (
    DetectorSection,
    FtSensor,
    Hull,
    PropulsionGroup,
    Rotor,
    c_q_to_k_q,
    c_t_to_k_t,
)
from wrenchid.yamlfile import read_yaml

__all__ = ["MAX_HULL_VERTICES", "MAX_MAGNITUDE", "MAX_ROTORS", "load_vehicle",
           "vehicle_from_dict"]

FloatArray = NDArray[np.float64]

_TOP_KEYS = {
    "name", "mass", "inertia", "cog", "air_density", "rotors", "propulsion",
    "motor_time_constant", "pole_pairs", "hull", "ft_sensor", "drag", "rotor_drag", "topics",
    "identification", "detector", "calibration",
}
_DETECTOR_KEYS = {"f_c", "f_k", "k_sigma", "highpass", "order", "cutoff_hz", "k_force"}
_REQUIRED = ("mass", "inertia", "rotors")
_ROTOR_KEYS = {"position", "axis", "spin", "diameter", "group"}
_GROUP_KEYS = {"k_t", "k_q", "c_t", "c_q", *GROUP_KEYS_OUT}
_FT_KEYS = {"position", "rpy_deg", "frame", "measures"}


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
    rotor_drag = rd.number(d, "rotor_drag", "rotor_drag", "N·s/m per rad/s", nonneg=True,
                           optional=True)
    ident = d.get("identification")
    if ident is not None and not isinstance(ident, Mapping):
        raise rd.fail("identification", "a mapping", ident)
    calib = d.get("calibration")
    if calib is not None and not isinstance(calib, Mapping):
        raise rd.fail("calibration", "a mapping", calib)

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
        rotor_drag=rotor_drag,
        topics=_parse_topics(rd, d.get("topics") or {}),
        identification=ident,
        detector=_parse_detector(rd, d.get("detector")),
        calibration=calib,
    )


def _parse_detector(rd: _Reader, raw: object) -> DetectorSection | None:
    """``detector:``: thresholds and the filter and gain they were measured with."""
    if raw is None:
        return None
    d = rd.mapping(raw, "detector", _DETECTOR_KEYS)
    f_c = None
    if d.get("f_c") is not None:
        f_c = rd.vector(d["f_c"], "detector.f_c", 3, "N")
        if np.any(f_c <= 0):
            raise rd.fail("detector.f_c", "three positive thresholds (N)", d["f_c"])
    highpass = d.get("highpass")
    if highpass is not None and highpass not in ("butter", "bessel"):
        raise rd.fail("detector.highpass", "butter or bessel", highpass)
    order = d.get("order")
    if order is not None and (isinstance(order, bool) or not isinstance(order, int)
                              or not 1 <= order <= 8):
        raise rd.fail("detector.order", "an integer from 1 to 8", order)
    k_force = None
    if d.get("k_force") is not None:
        k_force = rd.vector(d["k_force"], "detector.k_force", 3, "1/s")
        if np.any(k_force <= 0):
            raise rd.fail("detector.k_force", "three positive gains (1/s)", d["k_force"])
    return DetectorSection(
        f_c=f_c,
        f_k=rd.number(d, "f_k", "detector.f_k", "N", positive=True, optional=True),
        k_sigma=rd.number(d, "k_sigma", "detector.k_sigma", "multiples of the noise spread",
                          positive=True, optional=True),
        highpass=highpass, order=order,
        cutoff_hz=rd.number(d, "cutoff_hz", "detector.cutoff_hz", "Hz", positive=True,
                            optional=True),
        k_force=k_force,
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
    for key in GROUP_KEYS_OUT:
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
