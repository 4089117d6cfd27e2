"""Units of tabular logs: their spellings, conversion to SI, unit suffixes of column names, and
time columns to integer nanoseconds."""

from __future__ import annotations

import contextlib
import math
import re
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid.errors import LogError

__all__ = [
    "DEFAULT_UNIT",
    "G0",
    "INCH",
    "LBF",
    "OZF",
    "Quantity",
    "convert_unit",
    "display_unit",
    "normalise_unit",
    "snake",
    "split_paren",
    "split_unit",
    "time_to_ns",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

G0 = 9.80665
"""Standard gravity (m/s²), the definition of gram-force and kilogram-force."""
LBF = 4.4482216152605
"""Pound-force (N)."""
OZF = LBF / 16.0
"""Ounce-force (N)."""
INCH = 0.0254
"""Inch (m)."""

# -------------------------------------------------------------------------------------------
# Units

Quantity = Literal[
    "time", "acceleration", "angular_rate", "rotor_speed", "length", "speed", "force", "torque",
    "current", "voltage", "pulse", "command", "unitless",
]

_UNITS: dict[str, dict[str, tuple[float, str]]] = {
    "time": {"s": (1e9, "ns"), "ms": (1e6, "ns"), "us": (1e3, "ns"), "ns": (1.0, "ns")},
    "acceleration": {
        "m/s^2": (1.0, "m/s^2"), "m/s2": (1.0, "m/s^2"), "m/s²": (1.0, "m/s^2"),
        "m*s^-2": (1.0, "m/s^2"), "g": (G0, "m/s^2"), "mg": (G0 * 1e-3, "m/s^2"),
    },
    "angular_rate": {
        "rad/s": (1.0, "rad/s"), "deg/s": (math.pi / 180.0, "rad/s"),
        "dps": (math.pi / 180.0, "rad/s"), "°/s": (math.pi / 180.0, "rad/s"),
    },
    # rotor speeds are converted by finalize_series; the factor here is not applied
    "rotor_speed": {"rad/s": (1.0, "rad/s"), "rpm": (1.0, "rpm"), "erpm": (1.0, "erpm")},
    "length": {"m": (1.0, "m"), "cm": (1e-2, "m"), "mm": (1e-3, "m")},
    "speed": {"m/s": (1.0, "m/s"), "cm/s": (1e-2, "m/s"), "mm/s": (1e-3, "m/s"),
              "km/h": (1.0 / 3.6, "m/s")},
    "force": {
        "n": (1.0, "N"), "mn": (1e-3, "N"), "gf": (G0 * 1e-3, "N"), "g": (G0 * 1e-3, "N"),
        "kgf": (G0, "N"), "kg": (G0, "N"), "lbf": (LBF, "N"), "lb": (LBF, "N"),
        "ozf": (OZF, "N"), "oz": (OZF, "N"),
    },
    "torque": {
        "n*m": (1.0, "N·m"), "nm": (1.0, "N·m"), "n*mm": (1e-3, "N·m"), "nmm": (1e-3, "N·m"),
        "mn*m": (1e-3, "N·m"), "kgf*cm": (G0 * 1e-2, "N·m"), "gf*cm": (G0 * 1e-5, "N·m"),
        "ozf*in": (OZF * INCH, "N·m"), "oz*in": (OZF * INCH, "N·m"),
        "lbf*in": (LBF * INCH, "N·m"), "lbf*ft": (LBF * 0.3048, "N·m"),
    },
    "current": {"a": (1.0, "A"), "ma": (1e-3, "A")},
    "voltage": {"v": (1.0, "V"), "mv": (1e-3, "V")},
    "pulse": {"us": (1.0, "µs"), "ms": (1e3, "µs"), "s": (1e6, "µs")},
    "command": {"1": (1.0, "1"), "%": (1e-2, "1"), "rad/s": (1.0, "rad/s"),
                "rpm": (2.0 * math.pi / 60.0, "rad/s")},
    "unitless": {"1": (1.0, "1")},
}
DEFAULT_UNIT: dict[str, str] = {
    "time": "s", "acceleration": "m/s^2", "angular_rate": "rad/s", "rotor_speed": "rad/s",
    "length": "m", "speed": "m/s", "force": "n", "torque": "n*m", "current": "a",
    "voltage": "v", "pulse": "us", "command": "1", "unitless": "1",
}


def normalise_unit(unit: str) -> str:
    """A unit spelling reduced for lookup: lower case, ``µ`` as ``u``, products as ``*``.

    ``N·m``, ``N.m``, ``N m``, ``N-m`` and ``N*m`` all become ``n*m``; ``µs`` becomes ``us``.
    """
    u = unit.strip().replace("µ", "u").replace("μ", "u")
    u = re.sub(r"\s*[·⋅×*\-]\s*|\s+", "*", u)
    u = re.sub(r"(?<=[A-Za-z])\.(?=[A-Za-z])", "*", u)
    return u.lower()


def convert_unit(
    values: FloatArray, unit: str, quantity: str, where: str
) -> tuple[FloatArray, str]:
    """Convert samples of ``quantity`` given in ``unit`` to the canonical SI unit.

    Args:
        values: samples (any shape).
        unit: the unit as written ('' for the quantity's default unit).
        quantity: one of the keys of the unit table (``force``, ``torque``, ...).
        where: file and column, for the error message.

    Returns:
        ``(values, unit)``: converted values and the canonical unit label (``N``, ``N·m``...);
        rotor speeds are returned unconverted with ``rad/s``, ``rpm`` or ``erpm``.

    Raises:
        LogError: for a unit the quantity does not know.
    """
    table = _UNITS[quantity]
    key = normalise_unit(unit) if unit.strip() else DEFAULT_UNIT[quantity]
    if key not in table:
        known = ", ".join(sorted({display_unit(k) for k in table}))
        raise LogError(f"{where}: unknown unit {unit!r} for {quantity.replace('_', ' ')}; "
                       f"expected one of {known}")
    factor, label = table[key]
    if quantity == "rotor_speed" or factor == 1.0:
        return values, label
    return values * factor, label


def display_unit(key: str) -> str:
    return {"n": "N", "mn": "mN", "n*m": "N*m", "nm": "Nm", "n*mm": "N*mm", "nmm": "Nmm",
            "mn*m": "mN*m", "a": "A", "ma": "mA", "v": "V", "mv": "mV"}.get(key, key)


_UNIT_SUFFIX = re.compile(r"^(?P<name>.*?)\s*\[(?P<unit>[^\[\]]*)\]\s*$")
_PAREN_SUFFIX = re.compile(r"^(?P<name>.*?)\s*\((?P<unit>[^()]*)\)\s*$")


def split_unit(header: str) -> tuple[str, str]:
    """``'rotor_speed.w0[rpm]'`` -> ``('rotor_speed.w0', 'rpm')``; no suffix gives ``''``."""
    m = _UNIT_SUFFIX.match(header)
    if m is None:
        return header.strip(), ""
    return m.group("name").strip(), m.group("unit").strip()


def split_paren(header: str) -> tuple[str, str]:
    """``'Thrust (gf)'`` -> ``('thrust', 'gf')`` (base name lower-cased, spaces collapsed)."""
    h = header.strip()
    m = _PAREN_SUFFIX.match(h)
    base, unit = (m.group("name"), m.group("unit")) if m else split_unit(h)
    return re.sub(r"\s+", " ", base.strip().lower()), unit.strip()


def snake(name: str) -> str:
    """A stream name from a header: ``'Mech. Power'`` -> ``mech_power``."""
    s = re.sub(r"[^0-9A-Za-z]+", "_", name.strip().lower()).strip("_")
    if not s:
        return "column"
    return s if not s[0].isdigit() else f"c_{s}"




_INT64_MAX = int(np.iinfo(np.int64).max)


def time_to_ns(raw: NDArray[Any], unit: str, where: str) -> tuple[IntArray, NDArray[np.bool_]]:
    """Stamps (ns) from a time column, exactly for integer columns.

    Args:
        raw: (n,) integer, float or object (text) values.
        unit: ``s``, ``ms``, ``us`` or ``ns`` (aliases as in :func:`normalise_unit`).
        where: file and column, for messages.

    Returns:
        ``(t_ns, ok)``: stamps and a mask of rows that had a finite time.

    Raises:
        LogError: for an unknown time unit, a column with no usable time, or times that do not
            fit int64 nanoseconds in the stated unit.
    """
    key = normalise_unit(unit) if unit else "s"
    if key not in _UNITS["time"]:
        raise LogError(f"{where}: unknown time unit {unit!r}; expected one of s, ms, us, ns")
    factor = int(_UNITS["time"][key][0])
    limit = _INT64_MAX // factor

    def overflow(biggest: float) -> LogError:
        return LogError(f"{where}: times up to {biggest:.4g} {key} do not fit 64-bit "
                        "nanoseconds (past the year 2262): is the column's unit right? (e.g. "
                        "nanosecond stamps under a seconds header)")

    arr = np.asarray(raw)
    if arr.dtype.kind in "iu":
        if arr.size and int(np.abs(arr.astype(np.float64)).max()) > limit:
            raise overflow(float(np.abs(arr.astype(np.float64)).max()))
        return arr.astype(np.int64) * factor, np.ones(arr.shape[0], dtype=bool)
    if arr.dtype.kind == "O" or arr.dtype.kind in "US":
        ints = np.zeros(arr.shape[0], dtype=np.int64)
        vals = np.full(arr.shape[0], np.nan)
        exact = np.zeros(arr.shape[0], dtype=bool)
        for i, v in enumerate(arr):
            if v is None:
                continue
            if isinstance(v, int | np.integer):
                if abs(int(v)) > limit:
                    raise overflow(float(v))
                ints[i], exact[i] = int(v), True
                continue
            text = str(v).strip()
            if re.fullmatch(r"[+-]?\d+", text):
                if abs(int(text)) > limit:
                    raise overflow(float(text))
                ints[i], exact[i] = int(text), True
            elif text:
                with contextlib.suppress(ValueError):
                    vals[i] = float(text)
        out = np.where(exact, ints * factor, 0)
        fin = np.isfinite(vals) & ~exact
        if fin.any() and float(np.abs(vals[fin]).max()) > limit:
            raise overflow(float(np.abs(vals[fin]).max()))
        out[fin] = np.round(vals[fin] * factor).astype(np.int64)
        ok = exact | fin
        if not ok.any():
            raise LogError(f"{where}: expected numeric times, got none")
        return out.astype(np.int64), ok
    f = np.asarray(arr, dtype=np.float64)
    ok = np.isfinite(f)
    if not ok.any():
        raise LogError(f"{where}: expected numeric times, got none")
    if float(np.abs(f[ok]).max()) > limit:
        raise overflow(float(np.abs(f[ok]).max()))
    out = np.zeros(f.shape[0], dtype=np.int64)
    out[ok] = np.round(f[ok] * factor).astype(np.int64)
    return out, ok
