"""``rotor-stand`` mode: one motor-propeller on a thrust stand (RCbenchmark/Tyto and plain sweeps).

Per file, three linear fits of eqs. (6)-(8) for one rotor:

* thrust:  ``T = k_T ω²``
* torque:  ``|Q| = k_Q ω² + I_r ω̇`` (the I_r term only for time series whose speed changes fast
  enough to excite it; steady-state sweeps have no meaningful time)
* current: ``|Q| = (K_q0 + K_q1 i) i`` (needs the torque and current columns)

A whole vehicle on a one-axis load cell (N speed columns, e.g. the Bitcraze system-id deck) is
fitted per rotor: ``T/N = k_T ω̄²`` with ω̄² the mean of the N rotors' ω_i² (exact when the
rotors are alike: T = Σ k_T ω_i²). When the log also has normalised motor commands r_i, the
command curve of :mod:`wrenchid.estimate.propulsion` is fitted on the same samples,
``T/N = T_max ((1 − e) mean r_i + e mean r_i²)``, linear in α = (1 − e) T_max and β = e T_max.

Stands that log thrust or torque negative are flipped (and the file flagged). With many files a
table gives one row per file; files whose thrust coefficient is far from their peers' (robust
z-score of log k_T above 3.5, peers chosen with ``compare_by``), whose thrust fit explains less
than 99 % of the variance, or which cannot be fitted at all, are flagged as outliers, and the
pooled fit over the other files is what goes into the vehicle's group. A poor torque or current
fit is noted but does not make a file an outlier, and a current fit that cannot be made (too few
samples with a current) leaves the file's thrust and torque fits standing.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.align import Flight
from wrenchid.errors import ConfigError, DataError, StreamMissing, WrenchidError
from wrenchid.identify.commands import EXPO_UNDETERMINED, curve_estimates
from wrenchid.identify.prepare import (
    check_holdout,
    check_logs,
    check_pattern,
    clear_of,
    edge_samples,
    sample_offsets,
)
from wrenchid.identify.provenance import data_used
from wrenchid.identify.regression import Design, LinearFit, fit_linear, quality
from wrenchid.identify.result import (
    PROPULSION_UNITS,
    FitRecord,
    ModeResult,
    ParameterEstimate,
    estimates_from_fit,
    group_diameter,
    nondimensional,
)
from wrenchid.identify.signals import (
    chosen_cutoff,
    contiguous_holdout,
    derivative,
    fill_invalid,
    glitch_mask,
    lowpass,
    noise_gain,
    noise_std,
    upsampling_factor,
)
from wrenchid.identify.validate import fit_record, fit_validated, validated
from wrenchid.vehicle import Vehicle, k_q_to_c_q, k_t_to_c_t

__all__ = ["RotorStandOptions", "identify_rotor_stand"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IndexArray = NDArray[np.intp]

_OUTLIER_Z = 3.5
_MIN_R2 = 0.99


@dataclass(frozen=True)
class RotorStandOptions:
    """Options of the rotor-stand identification.

    Attributes:
        holdout: fraction of each file's running samples, at its end, kept for validation.
        loss: ``linear``, ``huber``, ``cauchy`` or ``tukey``.
        rotor_inertia: ``auto`` (fit I_r for time series that excite it), ``on`` or ``off``.
        cutoff_hz: zero-phase low-pass for time series (default ``min(5 Hz, 0.2 × rate)``);
            steady-state sweeps are never filtered.
        group: the propulsion group that receives the coefficients (default: the vehicle's
            only group).
        compare_by: a regular expression on the file name; files with the same match (the
            joined groups, or the whole match) are peers for the outlier test. Default: all
            files are peers.
        min_speed_fraction: samples slower than this fraction of the file's top speed are
            "stopped" and left out.
    """

    holdout: float = 0.3
    loss: str = "linear"
    rotor_inertia: Literal["auto", "on", "off"] = "auto"
    cutoff_hz: float | None = None
    group: str | None = None
    compare_by: str | None = None
    min_speed_fraction: float = 0.05


Fitted = tuple[LinearFit, Design, BoolArray]
"""A per-file fit, its design and the held-out flag of each row."""


@dataclass
class _FileFit:
    """One stand file: its fits (or why it has none) and what the table reports of it."""

    index: int
    flight: Flight
    fits: dict[str, Fitted] = field(default_factory=dict)
    keys: dict[str, list[str]] = field(default_factory=dict)
    speed: FloatArray | None = None
    use: BoolArray = field(init=False)
    hold: BoolArray = field(init=False)
    flags: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    error: str | None = None
    excluded: dict[str, int] = field(default_factory=dict)
    rotors: int = 1
    timed: bool = False
    cutoff: float | None = None
    voltage: float | None = None

    def __post_init__(self) -> None:
        self.use = np.zeros(len(self.flight), dtype=bool)
        self.hold = np.zeros(len(self.flight), dtype=bool)

    @property
    def t(self) -> FloatArray:
        """(n,) the file's time (s)."""
        return self.flight.t

    @property
    def outlier(self) -> bool:
        """Failed, or flagged for anything but a flipped sign."""
        return self.error is not None or any(not f.startswith("thrust logged negative")
                                             for f in self.flags)


@dataclass(frozen=True)
class _Streams:
    """The single-column streams of a thrust stand."""

    thrust: FloatArray            # per rotor (N)
    speed: FloatArray             # |ω| (rad/s); a whole vehicle: the RMS over its rotors
    torque: FloatArray | None
    current: FloatArray | None
    voltage: FloatArray | None
    rotors: int = 1               # rotors under the load cell
    drive: FloatArray | None = None  # (n, 2) mean r_i and mean r_i² of normalised commands


@dataclass(frozen=True)
class _Rows:
    """The usable samples of one file and what its designs are built from."""

    idx: IndexArray               # the usable samples
    sample: NDArray[np.int64]     # their global indices
    t: FloatArray                 # their times (s)
    hold: BoolArray               # per usable sample: held out
    w_f: FloatArray               # (n,) smoothed ω
    w2: FloatArray                # (n,) smoothed ω²
    median: float                 # median running speed (rad/s)
    smooth: Callable[[FloatArray], FloatArray]


def _single(flight: Flight, name: str, where: str) -> FloatArray | None:
    arr = flight.get(name)
    if arr is None:
        return None
    if arr.shape[1] != 1:
        raise DataError(
            f"{where}: {name}: expected one column for a single-rotor stand, got {arr.shape[1]} "
            f"({', '.join(flight.columns.get(name, ()))}); choose one with `topics` "
            f"{name}=COLUMN", param="topics"
        )
    return np.asarray(arr[:, 0], dtype=float)


def _whole_vehicle(flight: Flight, where: str, thrust: FloatArray, speed: FloatArray,
                   n_vehicle: int) -> _Streams:
    """A whole vehicle on a one-axis load cell: thrust per rotor against the mean ω_i²."""
    k = speed.shape[1]
    if k != n_vehicle:
        raise DataError(
            f"{where}: rotor_speed has {k} columns, so the load cell carries a whole vehicle of "
            f"{k} rotors, but the vehicle file's group has {n_vehicle}; give the vehicle file of "
            "the vehicle on the stand, or one speed column with `topics` rotor_speed=COLUMN",
            param="topics")
    if flight.has("torque"):
        raise DataError(f"{where}: a torque column with {k} rotor speeds: the yaw torques of a "
                        "whole vehicle's rotors cancel, so k_Q cannot be fitted from it; use "
                        "`mode` stand with the six-axis wrench, or one rotor per file")
    drive = None
    src = flight.sources.get("actuator_command")
    if src is not None and src.unit == "1":
        r = np.asarray(flight.data["actuator_command"], dtype=float)
        if r.shape[1] == k:
            drive = np.column_stack([r.mean(axis=1), (r * r).mean(axis=1)])
    return _Streams(thrust=thrust / k, speed=np.sqrt(np.mean(speed**2, axis=1)), torque=None,
                    current=None, voltage=_single(flight, "voltage", where), rotors=k,
                    drive=drive)


def _streams(flight: Flight, where: str, n_vehicle: int = 1) -> _Streams:
    thrust = _single(flight, "thrust", where)
    if thrust is None:
        have = ", ".join(sorted(flight.data)) or "none"
        raise StreamMissing(
            f"{where}: rotor-stand identification needs the stand's thrust (stream thrust), "
            f"which the log does not provide (streams present: {have}); name the column with "
            "`topics` thrust=COLUMN, or use `mode` stand for a vehicle on a six-axis F/T "
            "sensor", param="topics"
        )
    speeds = flight.get("rotor_speed")
    if speeds is not None and speeds.shape[1] > 1 and n_vehicle > 1:
        return _whole_vehicle(flight, where, thrust, np.abs(np.asarray(speeds, dtype=float)),
                              n_vehicle)
    speed = _single(flight, "rotor_speed", where)
    if speed is None:
        why = [i.message.replace(f"{where}: ", "") for i in flight.issues
               if "rotor_speed" in i.message or "speed column" in i.message]
        raise StreamMissing(
            f"{where}: rotor-stand identification needs the rotor speed (stream rotor_speed: an "
            "RPM or electrical-RPM column), which the log does not provide"
            + (f" ({why[0]})" if why else "") + "; name it with `topics` rotor_speed=COLUMN",
            param="topics"
        )
    return _Streams(thrust=thrust, speed=np.abs(speed), torque=_single(flight, "torque", where),
                    current=_single(flight, "rotor_current", where),
                    voltage=_single(flight, "voltage", where))


def _screen(ff: _FileFit, s: _Streams, o: RotorStandOptions,
            where: str) -> tuple[BoolArray, BoolArray, float]:
    """The usable samples (turning, not glitched or invalid) and the bad ones of a file, and
    its median running speed; sets whether it is a time series and its exclusion counts."""
    flight, speed = ff.flight, s.speed
    n = len(flight)
    valid = flight.valid_all(["thrust", "rotor_speed", "torque", "rotor_current"])
    valid &= np.isfinite(s.thrust) & np.isfinite(speed)
    if not np.any(speed[valid] > 0):
        raise DataError(
            f"{where}: rotor_speed is zero in every sample (the stand recorded no speed); "
            "k_T and k_Q cannot be fitted without it"
        )
    ff.timed = ("nominal_rate_hz" not in flight.metadata and flight.rate_hz >= 20.0
                and n >= 100)
    top = float(np.max(speed[valid]))
    median = float(np.median(speed[valid & (speed > 0)]))
    if ff.timed:
        bad = ~valid | glitch_mask(np.where(valid, speed, 0.0))
    else:
        # steady-state points: only physically impossible speeds are glitches
        bad = ~valid | (speed > 10.0 * median)
        top = float(np.max(speed[~bad]))
    ff.excluded["glitch_or_invalid"] = int(np.count_nonzero(bad))
    stopped = speed < o.min_speed_fraction * top
    ff.excluded["stopped"] = int(np.count_nonzero(stopped & ~bad))
    use = ~bad & ~stopped
    if int(np.count_nonzero(use)) < 4:
        raise DataError(f"{where}: expected at least 4 samples with the rotor turning, got "
                        f"{int(np.count_nonzero(use))}")
    return use, bad, median


def _signs(ff: _FileFit, s: _Streams, use: BoolArray, where: str) -> tuple[float, float, _Streams]:
    """The sign conventions of the stand (thrust and torque logged negative are flipped), and
    the streams without a torque that is NaN throughout."""
    s_t = 1.0
    if float(np.median(s.thrust[use])) < 0:
        s_t = -1.0
        ff.flags.append("thrust logged negative (sign flipped)")
    s_q = 1.0
    torque = s.torque
    if torque is not None and np.any(np.isfinite(torque[use])):
        if float(np.nanmedian(torque[use])) < 0:
            s_q = -1.0
            ff.notes.append("torque logged negative (sign flipped)")
    else:
        torque = None
    if s.current is not None and not np.any(np.isfinite(s.current[use])):
        raise DataError(f"{where}: rotor_current: every current sample is NaN; cannot fit "
                        "K_q0/K_q1 of eq. (8)")
    if s.voltage is not None and np.any(np.isfinite(s.voltage[use])):
        ff.voltage = float(np.nanmean(s.voltage[use]))
    return s_t, s_q, replace(s, torque=torque)


def _prepare(flight: Flight, o: RotorStandOptions, index: int, sample0: int,
             group: str, n_vehicle: int = 1
             ) -> tuple[_FileFit, dict[str, Design], dict[str, BoolArray]]:
    """Build the per-file designs (thrust, torque, current, command), before any fitting."""
    where = str(flight.path or "log")
    ff = _FileFit(index=index, flight=flight)
    s = _streams(flight, where, n_vehicle)
    ff.rotors = s.rotors
    use, bad, median = _screen(ff, s, o, where)
    s_t, s_q, s = _signs(ff, s, use, where)
    rate = flight.rate_hz
    cutoff = chosen_cutoff(o.cutoff_hz, rate, 5.0, where) if ff.timed else None
    ff.cutoff = cutoff

    def smooth(x: FloatArray) -> FloatArray:
        filled = fill_invalid(np.where(np.isfinite(x), x, 0.0), bad | ~np.isfinite(x))
        return lowpass(filled, rate, cutoff) if ff.timed else filled

    w_f = smooth(s.speed)
    if ff.timed:
        use &= ~clear_of(bad, edge_samples(rate, cutoff or rate))
    hold = contiguous_holdout(flight.t, use, o.holdout)
    ff.speed, ff.use, ff.hold = w_f, use, hold
    idx = np.flatnonzero(use)
    rows = _Rows(idx=idx, sample=sample0 + idx, t=flight.t[idx], hold=hold[idx], w_f=w_f,
                 w2=smooth(s.speed**2), median=median, smooth=smooth)
    key = f"propulsion.{group}"
    ff.keys["thrust"] = [f"{key}.k_t"]
    designs = {"thrust": Design.from_blocks(
        rows.w2[idx][:, None, None], (s_t * smooth(s.thrust))[idx][:, None], sample=rows.sample,
        time=rows.t, log=index, channels=("thrust",), names=ff.keys["thrust"])}
    holds = {"thrust": rows.hold}
    if s.torque is not None:
        _torque_designs(ff, s, s_q, rows, o, key, designs, holds)
    if s.drive is not None:
        ff.keys["command"] = [f"alpha[{group}]", f"beta[{group}]"]
        X = np.column_stack([smooth(s.drive[:, 0]), smooth(s.drive[:, 1])])[idx][:, None, :]
        designs["command"] = Design.from_blocks(
            X, (s_t * smooth(s.thrust))[idx][:, None], sample=rows.sample, time=rows.t,
            log=index, channels=("thrust",), names=ff.keys["command"])
        holds["command"] = rows.hold
    return ff, designs, holds


def _torque_designs(ff: _FileFit, s: _Streams, s_q: float, rows: _Rows, o: RotorStandOptions,
                    key: str, designs: dict[str, Design], holds: dict[str, BoolArray]) -> None:
    """Add the torque design ``|Q| = k_Q ω² [+ I_r ω̇]`` and, with currents, the motor model
    ``|Q| = (K_q0 + K_q1 |i|) i`` of eq. (8) to ``designs``."""
    assert s.torque is not None
    idx = rows.idx
    q = s_q * rows.smooth(s.torque)
    tq_ok = np.isfinite(s.torque[idx])
    cols = [rows.w2[idx]]
    names = [f"{key}.k_q"]
    noise_cols = [np.zeros(idx.size)]
    if _with_rotor_inertia(ff, o):
        flight = ff.flight
        wdot = derivative(rows.w_f, flight.dt)
        excited = float(np.sqrt(np.mean(wdot[idx] ** 2))) > 0.1 * rows.median
        if o.rotor_inertia == "on" or excited:
            cols.append(wdot[idx])
            names.append(f"{key}.i_r")
            up = upsampling_factor(s.speed[ff.use])
            sig = float(noise_std(s.speed, ff.use, up)[0])
            noise_cols.append(np.full(idx.size, sig**2 * noise_gain(
                flight.rate_hz, ff.cutoff, up, differentiate=True)))
        else:
            ff.notes.append("rotor speed changes too slowly to identify I_r")
    ff.keys["torque"] = names
    X = np.stack(cols, axis=1)[tq_ok][:, None, :]
    nv = np.stack(noise_cols, axis=1)[tq_ok][:, None, :]
    designs["torque"] = Design.from_blocks(
        X, q[idx][tq_ok][:, None], sample=rows.sample[tq_ok], time=rows.t[tq_ok],
        log=ff.index, channels=("torque",), names=names, noise=nv if len(cols) > 1 else None)
    holds["torque"] = rows.hold[tq_ok]
    if s.current is not None:
        c_ok = tq_ok & np.isfinite(s.current[idx])
        c = rows.smooth(s.current)
        c2 = rows.smooth(s.current * np.abs(s.current))  # (8) and its odd extension (braking)
        ff.keys["current"] = [f"{key}.k_q0", f"{key}.k_q1"]
        Xc = np.stack([c[idx], c2[idx]], axis=1)[c_ok][:, None, :]
        designs["current"] = Design.from_blocks(
            Xc, q[idx][c_ok][:, None], sample=rows.sample[c_ok], time=rows.t[c_ok],
            log=ff.index, channels=("torque",), names=ff.keys["current"])
        holds["current"] = rows.hold[c_ok]


def _with_rotor_inertia(ff: _FileFit, o: RotorStandOptions) -> bool:
    """Whether to try I_r on this file (``rotor_inertia`` on, or auto for a time series);
    ConfigError when it is on for a file that is not a time series."""
    if not (o.rotor_inertia == "on" or (o.rotor_inertia == "auto" and ff.timed)):
        return False
    if not ff.timed:
        flight = ff.flight
        reason = ("it holds steady-state points without a real time"
                  if "nominal_rate_hz" in flight.metadata else
                  f"it is sampled at {flight.rate_hz:.3g} Hz, below the 20 Hz needed to "
                  "differentiate the rotor speed" if flight.rate_hz < 20.0 else
                  f"it has only {len(flight)} samples (at least 100 are needed)")
        raise ConfigError(f"{flight.path or 'log'}: `rotor_inertia` on needs a time series, "
                          f"but {reason}", param="rotor_inertia")
    return True


def _fit_all(ff: _FileFit, designs: dict[str, Design], holds: dict[str, BoolArray],
             loss: str) -> None:
    for name, d in list(designs.items()):
        h = holds[name]
        try:
            fit = fit_linear(d.subset(~h), loss=loss,
                             context=f"{ff.flight.path}: rotor-stand {name} fit")
        except WrenchidError as err:
            if name not in ("current", "command"):
                raise
            # the current model and the command curve are optional: the thrust and torque
            # fits of the file stand
            what = "K_q0/K_q1" if name == "current" else "the command curve"
            ff.notes.append(f"{what} not fitted ({err})")
            del designs[name], holds[name]
            continue
        ff.fits[name] = (fit, d, h)


def _peer_key(stem: str, pattern: re.Pattern[str] | None) -> str:
    if pattern is None:
        return "all"
    m = pattern.search(stem)
    if m is None:
        return f"(no match) {stem}"
    return "|".join(g for g in m.groups() if g is not None) if m.groups() else m.group(0)


_DESCRIPTIONS = {
    "thrust": "T = k_T ω²   (eq. 6)",
    "torque": "|Q| = k_Q ω² + I_r ω̇   (eq. 7)",
    "current": "|Q| = (K_q0 + K_q1 |i|) i   (eq. 8, odd in i for braking)",
    "command": "T = T_max ((1 − e) r + e r²)   (r the normalised motor command)",
}
_WHOLE = {
    "thrust": "T/N = k_T mean_i ω_i²   (eq. 6; a whole vehicle of N rotors on a one-axis "
              "load cell)",
    "command": "T/N = T_max ((1 − e) mean_i r_i + e mean_i r_i²)   (r_i the normalised motor "
               "commands; a whole vehicle of N rotors on a one-axis load cell)",
}

Prepared = tuple[_FileFit, dict[str, Design], dict[str, BoolArray]]
"""A file with its designs and the held-out flags of their rows (empty when it failed)."""


def identify_rotor_stand(
    flights: Sequence[Flight],
    vehicle: Vehicle,
    options: RotorStandOptions | None = None,
    formats: Sequence[str] | None = None,
) -> ModeResult:
    """Identify k_T, k_Q, I_r (→ C_T, C_Q) and K_q0, K_q1 of one rotor from thrust-stand logs.

    Args:
        flights: one aligned log per stand run (streams ``thrust``, ``rotor_speed``, optionally
            ``torque``, ``rotor_current``, ``voltage``).
        vehicle: gives the propeller diameter (for C_T, C_Q) and the group to fill.
        options: see :class:`RotorStandOptions`.
        formats: reader format of each log, for the provenance record.

    Returns:
        The ModeResult; with several files its ``table`` has one row per file.

    Raises:
        StreamMissing, DataError, IdentificationError: for a single file that cannot be fitted
        (with several files the failure is recorded in the table instead).
    """
    o = options or RotorStandOptions()
    check_holdout(o.holdout)
    check_logs(flights, "rotor-stand")
    group = _group(vehicle, o.group)
    pattern = check_pattern("compare_by", o.compare_by)
    multi = len(flights) > 1
    prepared = [_fit_file(fl, o, i, s0, group, multi, len(vehicle.group_index(group)))
                for i, (fl, s0) in enumerate(zip(flights, sample_offsets(flights), strict=True))]
    files = [ff for ff, _, _ in prepared]
    warnings: list[str] = []
    peers = _peers(files, pattern, o.compare_by, multi, warnings)
    logk, zscore = _flag_outliers(files, peers)
    good = [p for p in prepared if not p[0].outlier] if multi else prepared
    if not good:
        reasons = [f"{_stem(ff.flight)}: {ff.error or '; '.join(ff.flags)}" for ff in files]
        more = f" (and {len(reasons) - 3} more)" if len(reasons) > 3 else ""
        raise DataError(f"rotor-stand: every one of the {len(files)} files was flagged as an "
                        f"outlier or failed: {' | '.join(reasons[:3])}{more}")
    if multi and len(files) > len(good):
        warnings.append(f"rotor-stand: {len(files) - len(good)} of {len(files)} files flagged "
                        "as outliers and left out of the pooled fit (see the file table)")
    params, fit_records, frames = _pooled(good, files, vehicle, group, o, warnings)
    if multi and any(f.name == "rotor.thrust" for f in fit_records):
        warnings += _spread_warning(good, logk, group)
    if group_diameter(vehicle, group) is not None:
        params += nondimensional(params, vehicle)
    else:
        warnings.append(f"rotor-stand: group {group} has no single propeller diameter in the "
                        "vehicle file; C_T and C_Q are not reported")
    warnings += _file_warnings(params, files, multi)
    diameter = group_diameter(vehicle, group)
    table = _table(files, diameter, vehicle.air_density, zscore, peers) if multi else None
    return ModeResult(mode="rotor-stand", parameters=tuple(params), fits=tuple(fit_records),
                      data=data_used(files, formats, "rotor-stand"), frames=frames,
                      warnings=tuple(dict.fromkeys(warnings)), table=table)


def _group(vehicle: Vehicle, group: str | None) -> str:
    """The propulsion group the stand measured (default: the vehicle's only group)."""
    if group is None:
        if len(vehicle.groups) != 1:
            raise ConfigError(
                f"rotor-stand: the vehicle has several rotor groups ({', '.join(vehicle.groups)});"
                " name the one the stand measured with `group`", param="group"
            )
        group = vehicle.groups[0]
    if group not in vehicle.propulsion:
        raise ConfigError(f"`group`: expected one of {', '.join(vehicle.groups)}, got {group!r}",
                          param="group")
    return group


def _fit_file(flight: Flight, o: RotorStandOptions, index: int, sample0: int, group: str,
              multi: bool, n_vehicle: int = 1) -> Prepared:
    """One file prepared and fitted; with several files a failure is recorded, not raised."""
    try:
        ff, designs, holds = _prepare(flight, o, index, sample0, group, n_vehicle)
        _fit_all(ff, designs, holds, o.loss)
    except WrenchidError as err:
        if not multi:
            raise
        ff = _FileFit(index=index, flight=flight, error=str(err))
        ff.flags.append("not fitted")
        designs, holds = {}, {}
    return ff, designs, holds


def _peers(files: Sequence[_FileFit], pattern: re.Pattern[str] | None, compare_by: str | None,
           multi: bool, warnings: list[str]) -> dict[int, str]:
    """The peer group of each file (its ``compare_by`` match)."""
    keys = {ff.index: _peer_key(_stem(ff.flight), pattern) for ff in files}
    if pattern is not None and multi and all(k.startswith("(no match)") for k in keys.values()):
        warnings.append(f"rotor-stand: `compare_by` {compare_by!r} matches none of the "
                        f"{len(files)} file names, so no file has peers and the outlier test "
                        "against peers is not run")
    return keys


def _flag_outliers(files: Sequence[_FileFit], peers: dict[int, str]
                   ) -> tuple[dict[int, float], dict[int, float]]:
    """Flag poor thrust fits and thrust coefficients far from their peers' (a note for poor
    torque or current fits); returns log k_T and its robust z-score per file."""
    logk: dict[int, float] = {}
    for ff in files:
        if "thrust" in ff.fits and ff.fits["thrust"][0].theta[0] > 0:
            logk[ff.index] = math.log(float(ff.fits["thrust"][0].theta[0]))
    zscore: dict[int, float] = {}
    for key in set(peers.values()):
        members = [i for i, k in peers.items() if k == key and i in logk]
        if len(members) < 4:
            continue
        vals = np.array([logk[i] for i in members])
        med = float(np.median(vals))
        mad = max(1.4826 * float(np.median(np.abs(vals - med))), 0.02)
        for i in members:
            zscore[i] = (logk[i] - med) / mad
    for ff in files:
        for name, (fit, d, h) in ff.fits.items():
            r2 = quality(d.subset(~h), fit.theta).r2_mean
            if math.isfinite(r2) and r2 < _MIN_R2:
                # a poor thrust fit makes the file an outlier; load cells for torque are far
                # noisier than for thrust, so a poor torque or current fit is only noted
                (ff.flags if name == "thrust" else ff.notes).append(
                    f"{name} fit R² {r2:.4f} < {_MIN_R2}")
        z = zscore.get(ff.index)
        if z is not None and abs(z) > _OUTLIER_Z:
            ff.flags.append(f"k_T {'above' if z > 0 else 'below'} its peers (robust z {z:+.1f})")
    return logk, zscore


def _pooled(good: Sequence[Prepared], files: Sequence[_FileFit], vehicle: Vehicle, group: str,
            o: RotorStandOptions, warnings: list[str]
            ) -> tuple[list[ParameterEstimate], list[FitRecord], dict[str, pd.DataFrame]]:
    """The thrust, torque and current fits over the good files (one file: its own fits)."""
    multi = len(files) > 1
    params: list[ParameterEstimate] = []
    records: list[FitRecord] = []
    frames: dict[str, pd.DataFrame] = {}
    for name in ("thrust", "torque", "current", "command"):
        parts = [(d[name], h[name]) for _, d, h in good if name in d]
        if not parts:
            continue
        if len({tuple(d.names) for d, _ in parts}) > 1:
            # some files excite I_r and others do not: pool on the common parameters
            common = [k for k in parts[0][0].names if all(k in d.names for d, _ in parts)]
            parts = [(d.columns([d.names.index(k) for k in common]), h) for d, h in parts]
            warnings.append(f"rotor-stand: {name}: only {', '.join(common)} are pooled "
                            "(not every file excites the others)")
        design = Design.stack([d for d, _ in parts])
        hold = np.concatenate([h for _, h in parts])
        if multi:
            v = fit_validated(design, hold, loss=o.loss, context=f"rotor-stand: pooled {name} fit")
        else:
            v = validated(files[0].fits[name][0], design.subset(~hold), design.subset(hold))
        fit_name = f"rotor.{name}"
        if name == "command":
            ests = _curve(v.fit, vehicle, group, fit_name)
            keys = [p.key for p in ests]
        else:
            keys = list(design.names)
            units = [PROPULSION_UNITS[k.rsplit(".", 1)[1]] for k in keys]
            priors = [getattr(vehicle.propulsion[group], k.rsplit(".", 1)[1]) for k in keys]
            ests = estimates_from_fit(v.fit, fit_name, keys, units,
                                      [None if p is None else float(p) for p in priors])
        params.extend(ests)
        rotors = files[0].rotors
        desc = _WHOLE.get(name, _DESCRIPTIONS[name]) if rotors > 1 else _DESCRIPTIONS[name]
        records.append(fit_record(fit_name, desc, keys, v, f"fit_{name}",
                                  files=len(parts), cutoff_hz=files[0].cutoff, rotors=rotors,
                                  data="time series" if files[0].timed else "steady-state points"))
        warnings.extend(v.fit.warnings)
        frames[f"fit_{name}"] = _frame(design, hold, v.fit, "thrust" if name == "command"
                                       else name, [g[0] for g in good])
    return params, records, frames


def _curve(fit: LinearFit, vehicle: Vehicle, group: str, name: str) -> list[ParameterEstimate]:
    """thrust_max and thrust_expo from the command fit (α, β); not written when the ramp does
    not determine e (standard error above :data:`EXPO_UNDETERMINED`)."""
    ests, _ = curve_estimates(fit, vehicle, name, [group])
    expo = next(p for p in ests if p.key.endswith("thrust_expo"))
    if expo.std_error <= EXPO_UNDETERMINED and all(p.value > 0 for p in ests
                                                   if p.key.endswith("thrust_max")):
        return ests
    note = (f"not determined by these commands (e = {expo.value:.3g} ± {expo.std_error:.2g}): "
            "the command range is too narrow")
    return [replace(p, applied=False, note=note) for p in ests]


def _spread_warning(good: Sequence[Prepared], logk: dict[int, float], group: str) -> list[str]:
    """A warning when the pooled files disagree on k_T by more than 10 %."""
    kts = np.array([logk[ff.index] for ff, _, _ in good if ff.index in logk])
    spread = float(np.exp(np.std(kts)) - 1.0) if kts.size > 1 else 0.0
    if spread <= 0.1:
        return []
    return [f"rotor-stand: the files disagree (k_T varies by {spread:.0%} between them); the "
            f"pooled values written to group {group} average different rotors; use the "
            "per-file table"]


def _file_warnings(params: Sequence[ParameterEstimate], files: Sequence[_FileFit],
                   multi: bool) -> list[str]:
    """An unresolved I_r, and the notes (one file: also the flags) of every file."""
    out = []
    for p in params:
        if p.key.endswith(".i_r") and (p.value <= 0 or p.relative_error > 0.5):
            out.append(f"rotor-stand: {p.key} is not resolved by these ramps "
                       f"({p.value:.3g} ± {p.std_error:.2g} kg·m²)")
    for ff in files:
        for note in ff.notes:
            out.append(f"{ff.flight.path}: {note}")
        if not multi:
            for flag in ff.flags:
                out.append(f"{ff.flight.path}: {flag}")
    return out


def _stem(flight: Flight) -> str:
    return flight.path.name if flight.path is not None else f"log{id(flight)}"


def _frame(design: Design, hold: BoolArray, fit: LinearFit, channel: str,
           files: Sequence[_FileFit]) -> pd.DataFrame:
    """The report table of one pooled fit: measured, predicted, residual, speed."""
    pred = design.X @ fit.theta
    speed = np.full(design.n_rows, np.nan)
    by_index = {ff.index: ff for ff in files}
    for i in np.unique(design.log):
        ff = by_index.get(int(i))
        if ff is None or ff.speed is None:
            continue
        rows = design.log == i
        # rows of a file are its usable samples in order, possibly thinned by NaN torques
        t_all = ff.flight.t
        pos = np.searchsorted(t_all, design.time[rows])
        speed[rows] = ff.speed[np.clip(pos, 0, t_all.size - 1)]
    return pd.DataFrame({
        "t": design.time, "log": design.log, "held_out": hold,
        f"{channel if channel != 'current' else 'torque'}_measured": design.y,
        f"{channel if channel != 'current' else 'torque'}_predicted": pred,
        f"{channel if channel != 'current' else 'torque'}_residual": design.y - pred,
        "w0": speed,
    })


def _table(files: Sequence[_FileFit], diameter: float | None, rho: float,
           zscore: dict[int, float], peers: dict[int, str]) -> pd.DataFrame:
    """One row per file: coefficients with standard errors, fit quality, flags."""
    rows = []
    for ff in files:
        fl = ff.flight
        row: dict[str, object] = {
            "file": fl.path.name if fl.path else "", "path": str(fl.path) if fl.path else "",
            "samples": int(np.count_nonzero(ff.use)),
            "voltage_v": ff.voltage, "peer_group": peers.get(ff.index),
        }
        for name, coef in (("thrust", ("k_t",)), ("torque", ("k_q", "i_r")),
                           ("current", ("k_q0", "k_q1"))):
            fitted = ff.fits.get(name)
            for c in coef:
                row[c] = row[f"{c}_se"] = None
                if fitted is not None:
                    fit = fitted[0]
                    full = [n for n in fit.names if n.endswith(f".{c}")]
                    if full:
                        j = list(fit.names).index(full[0])
                        row[c] = float(fit.theta[j])
                        row[f"{c}_se"] = float(fit.se[j])
            if fitted is not None:
                fit, d, h = fitted
                q_fit = quality(d.subset(~h), fit.theta)
                q_hold = quality(d.subset(h), fit.theta) if np.any(h) else None
                ch = "thrust" if name == "thrust" else "torque"
                key = name if name != "current" else "current_model"
                row[f"r2_{key}"] = q_fit.r2.get(ch)
                row[f"r2_{key}_holdout"] = q_hold.r2.get(ch) if q_hold else None
                row[f"rms_{key}"] = q_fit.rms.get(ch)
        if diameter is not None:
            for c, conv in (("k_t", k_t_to_c_t), ("k_q", k_q_to_c_q)):
                v = row.get(c)
                se = row.get(f"{c}_se")
                nd = "c_t" if c == "k_t" else "c_q"
                row[nd] = conv(float(v), rho, diameter) if isinstance(v, float) else None
                row[f"{nd}_se"] = conv(float(se), rho, diameter) if isinstance(se, float) \
                    else None
        row["kt_robust_z"] = zscore.get(ff.index)
        row["outlier"] = ff.outlier
        row["flags"] = "; ".join(ff.flags)
        row["error"] = ff.error or ""
        rows.append(row)
    return pd.DataFrame(rows)
