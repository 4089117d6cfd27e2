""":func:`identify`: read logs, pick the mode of each, run the modes in order, update the vehicle.

Modes run in the order rotor-stand → stand → flight, each on the vehicle as updated by the one
before (the paper identifies inertia and CoG "using data from an identification flight and
identified propulsion parameters").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from wrenchid.align import Flight, align
from wrenchid.errors import ConfigError, LogError
from wrenchid.identify.flight import FlightOptions, identify_flight
from wrenchid.identify.prepare import (
    check_choice,
    check_cutoff,
    check_holdout,
    check_pattern,
)
from wrenchid.identify.provenance import identification_section
from wrenchid.identify.regression import LOSSES
from wrenchid.identify.result import IdentificationResult, ModeResult, ParameterEstimate
from wrenchid.identify.rotor_stand import RotorStandOptions, identify_rotor_stand
from wrenchid.identify.stand import StandOptions, identify_stand
from wrenchid.logs import open_log
from wrenchid.recording import ReadOptions, Recording
from wrenchid.vehicle import Vehicle

__all__ = ["MODES", "PLAUSIBLE", "IdentifyOptions", "apply_parameters", "detect_mode", "identify",
           "identify_recordings", "plausibility_warnings"]

MODES = ("auto", "stand", "rotor-stand", "flight")
_ORDER = ("rotor-stand", "stand", "flight")
_BASE = {"stand": "ft_wrench", "rotor-stand": "thrust", "flight": "imu"}


@dataclass(frozen=True)
class IdentifyOptions:
    """Every option of ``wrenchid identify`` (see docs/identify.md).

    Attributes:
        mode: ``auto`` (per log, from its streams), ``stand``, ``rotor-stand`` or ``flight``.
        holdout: fraction of each log's usable time, at its end, kept for validation.
        loss: ``linear`` (least squares), ``huber``, ``cauchy`` or ``tukey``.
        cutoff_hz: zero-phase low-pass cut-off for time series (mode default when None).
        group: rotor-stand: the propulsion group to fill; stand: fit only this group.
        rotor_inertia: ``auto``, ``on`` or ``off``: whether to fit I_r.
        tare: stand: ``auto``, ``segments`` or ``fit``.
        inertia: flight: ``diagonal`` or ``full``.
        cog: flight: fit the CoG offset.
        hover: flight: ``auto``, ``k_t``, ``mass`` or ``none``.
        cog_torque: flight: ``gravity`` (eq. 2) or ``accelerometer``.
        compare_by: rotor-stand: regular expression choosing the peers of each file.
        topics: ``STREAM=TOPIC[:field]`` overrides.
        frame: ``auto``, ``ros`` or ``ned``.
        strict: reader issues become errors.
        sample_rate_hz: the row rate (Hz) of tabular logs without a time column.
    """

    mode: str = "auto"
    holdout: float = 0.3
    loss: str = "linear"
    cutoff_hz: float | None = None
    group: str | None = None
    rotor_inertia: Literal["auto", "on", "off"] = "auto"
    tare: Literal["auto", "segments", "fit"] = "auto"
    inertia: Literal["diagonal", "full"] = "diagonal"
    cog: bool = True
    hover: Literal["auto", "k_t", "mass", "none"] = "auto"
    cog_torque: Literal["gravity", "accelerometer"] = "gravity"
    compare_by: str | None = None
    topics: tuple[str, ...] = ()
    frame: Literal["auto", "ros", "ned"] = "auto"
    strict: bool = False
    sample_rate_hz: float | None = None

    def check(self) -> None:
        """Raise ConfigError for a bad option value (the message names the attribute)."""
        check_choice("mode", self.mode, MODES)
        check_choice("loss", self.loss, LOSSES)
        check_holdout(self.holdout)
        check_cutoff(self.cutoff_hz)
        check_pattern("compare_by", self.compare_by)
        check_choice("rotor_inertia", self.rotor_inertia, ("auto", "on", "off"))
        check_choice("tare", self.tare, ("auto", "segments", "fit"))
        check_choice("inertia", self.inertia, ("diagonal", "full"))
        check_choice("hover", self.hover, ("auto", "k_t", "mass", "none"))
        check_choice("cog_torque", self.cog_torque, ("gravity", "accelerometer"))


def detect_mode(rec: Recording) -> str:
    """The identification mode a log supports: F/T wrench → stand, thrust → rotor-stand,
    IMU → flight.

    Raises:
        LogError: when the log has none of those streams.
    """
    if rec.has("ft_wrench"):
        return "stand"
    if rec.has("thrust"):
        return "rotor-stand"
    if rec.has("imu"):
        return "flight"
    have = ", ".join(sorted(rec.streams)) or "none"
    raise LogError(
        f"{rec.path}: cannot tell what to identify from this log: expected an F/T wrench "
        f"(stand), a thrust column (rotor-stand) or an IMU (flight), got streams {have}; "
        "choose with `mode` and `topics`", param="mode"
    )


def _align(rec: Recording, mode: str) -> Flight:
    base = _BASE[mode]
    if not rec.has(base):
        # let the mode report what is missing, on whatever grid the log has
        return align(rec)
    return align(rec, base=base)


FloatArray = NDArray[np.float64]

_APPLY_KEYS = {"k_t", "k_q", "i_r", "k_q0", "k_q1", "thrust_max", "thrust_expo"}
_INERTIA_INDEX = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2),
                  "yz": (1, 2)}


UNDETERMINED_INERTIA = 0.5
"""A principal moment whose standard error exceeds this fraction of its value is not written."""
UNDETERMINED_COG = 5e-3
"""A CoG component whose standard error exceeds this (m) is not written."""


def apply_parameters(vehicle: Vehicle, result: ModeResult) -> tuple[Vehicle, ModeResult]:
    """The vehicle with a mode's estimates written in, and the result with ``applied`` flags.

    An estimate the mode already marked not applied (e.g. the inertia and CoG of a flight
    whose rotational model explains too little of the torque) is not written. C_T / C_Q are
    derived (their k_T / k_Q are written). An inertia that is not positive definite or violates
    the triangle inequality is not applied (the vehicle file would be invalid), nor is the CoG
    of the same fit (its model is wrong), nor a principal moment with a relative standard
    error above :data:`UNDETERMINED_INERTIA` or a CoG component with a standard error above
    :data:`UNDETERMINED_COG`: the logs do not determine them. Such estimates stay in the
    identification section with a note, and the vehicle file keeps its prior.
    """
    v = vehicle
    params = list(result.parameters)
    inertia = np.array(v.inertia, dtype=float)
    touched_inertia = False
    cog = np.array(v.cog, dtype=float)
    warnings = list(result.warnings)

    def undetermined(i: int, what: str) -> None:
        note = f"not determined by these logs ({what}); the prior is kept"
        params[i] = replace(params[i], applied=False, note=note)
        warnings.append(f"{result.mode}: {params[i].key} not written: {note}")

    for i, p in enumerate(params):
        parts = p.key.split(".")
        if not p.applied:
            continue  # the mode found the data do not determine it (its note says why)
        if parts[0] == "propulsion" and len(parts) == 3:
            if parts[2] in _APPLY_KEYS:
                v = v.with_propulsion(parts[1], **{parts[2]: float(p.value)})
            else:
                params[i] = replace(p, applied=False)
        elif parts[0] == "inertia":
            if parts[1][0] == parts[1][1] and p.relative_error > UNDETERMINED_INERTIA:
                undetermined(i, f"relative standard error {p.relative_error:.0%}")
                continue
            a, b = _INERTIA_INDEX[parts[1]]
            inertia[a, b] = inertia[b, a] = p.value
            touched_inertia = True
        elif parts[0] == "cog":
            if p.std_error > UNDETERMINED_COG:
                undetermined(i, f"standard error {p.std_error * 1e3:.3g} mm")
                continue
            cog["xyz".index(parts[1])] = p.value
        elif parts[0] == "drag" or p.key == "rotor_drag":
            v = _with_drag(v, p)
        elif p.key == "mass":
            if p.value > 0:
                v = replace(v, mass=float(p.value))
            else:
                params[i] = replace(p, applied=False, note="non-positive mass")
    if touched_inertia:
        params, rejected = _unless_unphysical(params, inertia)
        if rejected:
            warnings[len(result.warnings):len(result.warnings)] = rejected
        else:
            v = replace(v, inertia=inertia)
    if any(p.key.startswith("cog.") and p.applied for p in params):
        v = replace(v, cog=cog)
    return v, replace(result, parameters=tuple(params), warnings=tuple(warnings))


def _with_drag(vehicle: Vehicle, p: ParameterEstimate) -> Vehicle:
    """The vehicle with one drag estimate written (``drag.<x|y|z>`` or ``rotor_drag``); the
    other body-drag axes keep their value, or 0 when the file had no drag."""
    if p.key == "rotor_drag":
        return replace(vehicle, rotor_drag=float(p.value))
    d = np.zeros(3) if vehicle.drag is None else np.array(vehicle.drag, dtype=float)
    d["xyz".index(p.key.split(".")[1])] = p.value
    return replace(vehicle, drag=d)


def _unless_unphysical(params: list[ParameterEstimate], inertia: FloatArray
                       ) -> tuple[list[ParameterEstimate], list[str]]:
    """The estimates with the inertia, and the CoG of the same fit, marked not applied when
    ``inertia`` is not positive definite or violates the triangle inequality; and the warnings
    (none for a physical inertia)."""
    eig = np.linalg.eigvalsh(inertia)
    a, b, c = sorted(eig)
    if not (eig.min() <= 0 or c > a + b):
        return params, []
    note = ("not a physical inertia (eigenvalues "
            f"{', '.join(f'{e:.4g}' for e in eig)}); the prior is kept")
    fits = {p.fit for p in params if p.key.startswith("inertia.")}
    # the CoG of the fit that gave it rests on the same wrong model (spins, rotor order)
    cog_note = ("not determined by these logs (the inertia of the same fit is not physical); "
                "the prior is kept")
    out = [replace(p, applied=False, note=note) if p.key.startswith("inertia.")
           else replace(p, applied=False, note=cog_note)
           if p.key.startswith("cog.") and p.applied and p.fit in fits else p
           for p in params]
    warnings = [f"flight: identified inertia {note}"]
    if any(p.note == cog_note for p in out):
        warnings.append("flight: the CoG of the same fit is not written either")
    return out, warnings


# Ranges that real propellers fall in (rev/s convention, T = C_T ρ n² D⁴, Q = C_Q ρ n² D⁵):
# static thrust coefficients of hobby and research propellers lie around 0.05-0.2 and torque
# coefficients around 0.002-0.02; the bounds leave a wide margin on either side.
PLAUSIBLE = {"c_t": (0.01, 0.4), "c_q": (3e-4, 0.06)}


def plausibility_warnings(result: ModeResult) -> list[str]:
    """Warnings for coefficients outside the range of real propellers (:data:`PLAUSIBLE`),
    which almost always means a unit or set-up mistake rather than an unusual rotor."""
    out = []
    for p in result.parameters:
        lo_hi = PLAUSIBLE.get(p.key.rsplit(".", 1)[-1])
        if lo_hi is None or lo_hi[0] <= p.value <= lo_hi[1]:
            continue
        out.append(
            f"{result.mode}: {p.key} = {p.value:.4g} is outside the range of real propellers "
            f"({lo_hi[0]:g}-{lo_hi[1]:g}); check the rotor-speed unit (RPM or electrical RPM: "
            "pole_pairs), the propeller diameter and the thrust and torque units")
    return out


def identify_recordings(
    recordings: Sequence[Recording],
    vehicle: Vehicle,
    options: IdentifyOptions | None = None,
) -> IdentificationResult:
    """Identify from Recordings already read (see :func:`identify`)."""
    o = options or IdentifyOptions()
    o.check()
    if not recordings:
        raise ConfigError("identify: expected at least one log, got none")
    by_mode: dict[str, list[Recording]] = {m: [] for m in _ORDER}
    for rec in recordings:
        mode = detect_mode(rec) if o.mode == "auto" else o.mode
        by_mode[mode].append(rec)
    results: list[ModeResult] = []
    v = vehicle
    for mode in _ORDER:
        recs = by_mode[mode]
        if not recs:
            continue
        flights = [_align(r, mode) for r in recs]
        formats = [r.format for r in recs]
        if mode == "stand":
            res = identify_stand(flights, v, StandOptions(
                holdout=o.holdout, cutoff_hz=o.cutoff_hz, loss=o.loss,
                rotor_inertia=o.rotor_inertia, tare=o.tare,
                groups=(o.group,) if o.group else None), formats)
        elif mode == "rotor-stand":
            res = identify_rotor_stand(flights, v, RotorStandOptions(
                holdout=o.holdout, loss=o.loss, rotor_inertia=o.rotor_inertia,
                cutoff_hz=o.cutoff_hz, group=o.group, compare_by=o.compare_by), formats)
        else:
            earlier = {p.key: p.std_error for r in results for p in r.parameters if p.applied}
            res = identify_flight(flights, v, FlightOptions(
                holdout=o.holdout, cutoff_hz=o.cutoff_hz, loss=o.loss, inertia=o.inertia,
                cog=o.cog, hover=o.hover, cog_torque=o.cog_torque), formats, upstream=earlier)
        notes = [i.message if str(r.path) in i.message else f"{r.path}: {i.message}"
                 for r in recs for i in r.issues]
        res = replace(res, warnings=tuple(dict.fromkeys(
            notes + list(res.warnings) + plausibility_warnings(res))))
        v, res = apply_parameters(v, res)
        results.append(res)
    section = identification_section(results, o)
    v = replace(v, identification=section)
    return IdentificationResult(vehicle=v, results=tuple(results))


def identify(
    logs: Sequence[str | Path],
    vehicle: Vehicle,
    options: IdentifyOptions | None = None,
) -> IdentificationResult:
    """Identify propulsion and rigid-body parameters from log files.

    Args:
        logs: stand, rotor-stand and flight logs (any format wrenchid reads).
        vehicle: the vehicle description to start from (geometry, priors).
        options: see :class:`IdentifyOptions`.

    Returns:
        The IdentificationResult; ``result.vehicle`` is the complete vehicle with the
        identified values and an ``identification`` section (``result.save(path)``).

    Raises:
        WrenchidError: unreadable logs, missing streams, data that cannot support a fit.
    """
    o = options or IdentifyOptions()
    o.check()
    base = ReadOptions.build(vehicle, o.topics, frame=o.frame, strict=o.strict,
                             sample_rate_hz=o.sample_rate_hz)
    # a single-rotor stand has one speed column whatever the vehicle has
    read = replace(base, n_rotors=None)
    seen: dict[Path, str | Path] = {}
    for p in logs:
        key = Path(p).resolve()
        if key in seen:
            # the same samples twice would halve every standard error
            raise ConfigError(f"identify: {p} is given twice (also as {seen[key]})")
        seen[key] = p
    recs = [open_log(p, read) for p in logs]
    return identify_recordings(recs, vehicle, o)
