"""``rotor-stand`` mode: one motor-propeller on a thrust stand (RCbenchmark/Tyto and plain sweeps).

Per file, three linear fits of eqs. (6)-(8) for one rotor:

* thrust:  ``T = k_T ω²``
* torque:  ``|Q| = k_Q ω² + I_r ω̇`` (the I_r term only for time series whose speed changes fast
  enough to excite it; steady-state sweeps have no meaningful time)
* current: ``|Q| = (K_q0 + K_q1 i) i`` (needs the torque and current columns)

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
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.align import Flight
from wrenchid.errors import ConfigError, DataError, StreamMissing, WrenchidError
from wrenchid.identify.regression import Design, LinearFit, fit_linear, quality
from wrenchid.identify.result import (
    PROPULSION_UNITS,
    DataUsed,
    FitRecord,
    ModeResult,
    ParameterEstimate,
    estimates_from_fit,
    method_record,
    scaled,
)
from wrenchid.identify.signals import (
    chosen_cutoff,
    contiguous_holdout,
    derivative,
    dilate,
    fill_invalid,
    glitch_mask,
    lowpass,
    noise_gain,
    noise_std,
    upsampling_factor,
)
from wrenchid.vehicle import Vehicle, k_q_to_c_q, k_t_to_c_t

__all__ = ["RotorStandOptions", "identify_rotor_stand"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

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


@dataclass
class _FileFit:
    index: int
    flight: Flight
    fits: dict[str, tuple[LinearFit, Design, BoolArray]] = field(default_factory=dict)
    keys: dict[str, list[str]] = field(default_factory=dict)
    speed: FloatArray | None = None
    t: FloatArray | None = None
    use: BoolArray | None = None
    hold: BoolArray | None = None
    flags: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    error: str | None = None
    excluded: dict[str, int] = field(default_factory=dict)
    timed: bool = False
    cutoff: float | None = None
    voltage: float | None = None


def _single(flight: Flight, name: str, where: str) -> FloatArray | None:
    arr = flight.get(name)
    if arr is None:
        return None
    if arr.shape[1] != 1:
        raise DataError(
            f"{where}: {name}: expected one column for a single-rotor stand, got {arr.shape[1]} "
            f"({', '.join(flight.columns.get(name, ()))}); choose one with --topic "
            f"{name}=COLUMN"
        )
    return np.asarray(arr[:, 0], dtype=float)


def _prepare(flight: Flight, o: RotorStandOptions, index: int, sample0: int,
             group: str) -> tuple[_FileFit, dict[str, Design], dict[str, BoolArray]]:
    """Build the per-file designs (thrust, torque, current), before any fitting."""
    where = str(flight.path or "log")
    ff = _FileFit(index=index, flight=flight)
    thrust = _single(flight, "thrust", where)
    if thrust is None:
        have = ", ".join(sorted(flight.data)) or "none"
        raise StreamMissing(
            f"{where}: rotor-stand identification needs the stand's thrust (stream thrust), "
            f"which the log does not provide (streams present: {have}); name the column with "
            "--topic thrust=COLUMN, or use --mode stand for a vehicle on a six-axis F/T sensor"
        )
    speed = _single(flight, "rotor_speed", where)
    if speed is None:
        why = [i.message.replace(f"{where}: ", "") for i in flight.issues
               if "rotor_speed" in i.message or "speed column" in i.message]
        raise StreamMissing(
            f"{where}: rotor-stand identification needs the rotor speed (stream rotor_speed: an "
            "RPM or electrical-RPM column), which the log does not provide"
            + (f" ({why[0]})" if why else "") + "; name it with --topic rotor_speed=COLUMN"
        )
    speed = np.abs(speed)
    torque = _single(flight, "torque", where)
    current = _single(flight, "rotor_current", where)
    volt = _single(flight, "voltage", where)
    n = len(flight)
    valid = flight.valid_all(["thrust", "rotor_speed", "torque", "rotor_current"])
    valid &= np.isfinite(thrust) & np.isfinite(speed)
    if not np.any(speed[valid] > 0):
        raise DataError(
            f"{where}: rotor_speed is zero in every sample (the stand recorded no speed); "
            "k_T and k_Q cannot be fitted without it"
        )
    timed = ("nominal_rate_hz" not in flight.metadata and flight.rate_hz >= 20.0
             and n >= 100)
    ff.timed = timed
    top = float(np.max(speed[valid]))
    median = float(np.median(speed[valid & (speed > 0)]))
    if timed:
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
    # sign conventions of the stand
    s_t = 1.0
    if float(np.median(thrust[use])) < 0:
        s_t = -1.0
        ff.flags.append("thrust logged negative (sign flipped)")
    s_q = 1.0
    if torque is not None and np.any(np.isfinite(torque[use])):
        if float(np.nanmedian(torque[use])) < 0:
            s_q = -1.0
            ff.notes.append("torque logged negative (sign flipped)")
    else:
        torque = None
    if current is not None and not np.any(np.isfinite(current[use])):
        raise DataError(f"{where}: rotor_current: every current sample is NaN; cannot fit "
                        "K_q0/K_q1 of eq. (8)")
    if volt is not None and np.any(np.isfinite(volt[use])):
        ff.voltage = float(np.nanmean(volt[use]))

    rate = flight.rate_hz
    cutoff = None
    if timed:
        cutoff = chosen_cutoff(o.cutoff_hz, rate, 5.0, where)
    ff.cutoff = cutoff

    def smooth(x: FloatArray) -> FloatArray:
        filled = fill_invalid(np.where(np.isfinite(x), x, 0.0), bad | ~np.isfinite(x))
        return lowpass(filled, rate, cutoff) if timed else filled

    w_f = smooth(speed)
    w2 = smooth(speed**2)
    if timed:
        edge = max(math.ceil(2.0 * rate / (cutoff or rate)), 2)
        near = dilate(bad, edge)
        near[:edge] = True
        near[-edge:] = True
        use &= ~near
    hold = contiguous_holdout(flight.t, use, o.holdout)
    ff.speed, ff.t, ff.use, ff.hold = w_f, flight.t, use, hold
    idx = np.flatnonzero(use)
    sample = sample0 + idx
    t = flight.t[idx]
    designs: dict[str, Design] = {}
    holds: dict[str, BoolArray] = {}
    key = f"propulsion.{group}"
    ff.keys["thrust"] = [f"{key}.k_t"]
    designs["thrust"] = Design.from_blocks(
        w2[idx][:, None, None], (s_t * smooth(thrust))[idx][:, None], sample=sample, time=t,
        log=index, channels=("thrust",), names=ff.keys["thrust"])
    holds["thrust"] = hold[idx]
    if torque is not None:
        q = s_q * smooth(torque)
        tq_ok = np.isfinite(torque[idx])
        cols = [w2[idx]]
        names = [f"{key}.k_q"]
        noise_cols = [np.zeros(idx.size)]
        with_ir = o.rotor_inertia == "on" or (o.rotor_inertia == "auto" and timed)
        if with_ir:
            if not timed:
                reason = ("it holds steady-state points without a real time"
                       if "nominal_rate_hz" in flight.metadata else
                       f"it is sampled at {flight.rate_hz:.3g} Hz, below the 20 Hz needed to "
                       "differentiate the rotor speed" if flight.rate_hz < 20.0 else
                       f"it has only {n} samples (at least 100 are needed)")
                raise ConfigError(f"{where}: --rotor-inertia on needs a time series, but {reason}")
            wdot = derivative(w_f, flight.dt)
            excited = float(np.sqrt(np.mean(wdot[idx] ** 2))) > 0.1 * median
            if o.rotor_inertia == "on" or excited:
                cols.append(wdot[idx])
                names.append(f"{key}.i_r")
                up = upsampling_factor(speed[use])
                sig = float(noise_std(speed, use, up)[0])
                noise_cols.append(np.full(idx.size, sig**2 * noise_gain(
                    rate, cutoff, up, differentiate=True)))
            else:
                ff.notes.append("rotor speed changes too slowly to identify I_r")
        ff.keys["torque"] = names
        X = np.stack(cols, axis=1)[tq_ok][:, None, :]
        nv = np.stack(noise_cols, axis=1)[tq_ok][:, None, :]
        designs["torque"] = Design.from_blocks(
            X, q[idx][tq_ok][:, None], sample=sample[tq_ok], time=t[tq_ok], log=index,
            channels=("torque",), names=names, noise=nv if len(cols) > 1 else None)
        holds["torque"] = hold[idx][tq_ok]
        if current is not None:
            c_ok = tq_ok & np.isfinite(current[idx])
            c = smooth(current)
            c2 = smooth(current * np.abs(current))  # (8) and its odd extension for braking
            ff.keys["current"] = [f"{key}.k_q0", f"{key}.k_q1"]
            Xc = np.stack([c[idx], c2[idx]], axis=1)[c_ok][:, None, :]
            designs["current"] = Design.from_blocks(
                Xc, q[idx][c_ok][:, None], sample=sample[c_ok], time=t[c_ok], log=index,
                channels=("torque",), names=ff.keys["current"])
            holds["current"] = hold[idx][c_ok]
    return ff, designs, holds


def _fit_all(ff: _FileFit, designs: dict[str, Design], holds: dict[str, BoolArray],
             loss: str) -> None:
    for name, d in list(designs.items()):
        h = holds[name]
        try:
            fit = fit_linear(d.subset(~h), loss=loss,
                             context=f"{ff.flight.path}: rotor-stand {name} fit")
        except WrenchidError as err:
            if name != "current":
                raise
            # the current model is optional: the thrust and torque fits of the file stand
            ff.notes.append(f"K_q0/K_q1 not fitted ({err})")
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
}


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
    if not 0.0 <= o.holdout < 0.9:
        raise ConfigError(f"--holdout: expected a fraction in [0, 0.9), got {o.holdout}")
    if not flights:
        raise ConfigError("rotor-stand: expected at least one log, got none")
    group = o.group
    if group is None:
        if len(vehicle.groups) != 1:
            raise ConfigError(
                f"rotor-stand: the vehicle has several rotor groups ({', '.join(vehicle.groups)});"
                " name the one the stand measured with --group NAME"
            )
        group = vehicle.groups[0]
    if group not in vehicle.propulsion:
        raise ConfigError(
            f"--group: expected one of {', '.join(vehicle.groups)}, got {group!r}"
        )
    pattern = None
    if o.compare_by:
        try:
            pattern = re.compile(o.compare_by)
        except re.error as err:
            raise ConfigError(f"--compare-by: not a regular expression ({err})") from None
    diameters = {vehicle.rotors[i].diameter for i in vehicle.group_index(group)}
    diameter = next(iter(diameters)) if len(diameters) == 1 else None
    multi = len(flights) > 1
    files: list[_FileFit] = []
    all_designs: list[tuple[_FileFit, dict[str, Design], dict[str, BoolArray]]] = []
    warnings: list[str] = []
    sample0 = 0
    for i, fl in enumerate(flights):
        try:
            ff, designs, holds = _prepare(fl, o, i, sample0, group)
            _fit_all(ff, designs, holds, o.loss)
        except WrenchidError as err:
            if not multi:
                raise
            ff = _FileFit(index=i, flight=fl, error=str(err))
            ff.flags.append("not fitted")
            designs, holds = {}, {}
        files.append(ff)
        all_designs.append((ff, designs, holds))
        sample0 += len(fl) + 10_000
    # outliers: fit quality and distance from the peers
    pattern_keys = {ff.index: _peer_key(_stem(ff.flight), pattern) for ff in files}
    if pattern is not None and multi and all(k.startswith("(no match)")
                                             for k in pattern_keys.values()):
        warnings.append(f"rotor-stand: --compare-by {o.compare_by!r} matches none of the "
                        f"{len(files)} file names, so no file has peers and the outlier test "
                        "against peers is not run")
    logk: dict[int, float] = {}
    for ff in files:
        if "thrust" in ff.fits and ff.fits["thrust"][0].theta[0] > 0:
            logk[ff.index] = math.log(float(ff.fits["thrust"][0].theta[0]))
    zscore: dict[int, float] = {}
    for key in set(pattern_keys.values()):
        members = [i for i, k in pattern_keys.items() if k == key and i in logk]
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

    def is_outlier(ff: _FileFit) -> bool:
        return ff.error is not None or any(not f.startswith("thrust logged negative")
                                           for f in ff.flags)

    good = [(ff, d, h) for ff, d, h in all_designs if not is_outlier(ff)] if multi else \
        list(all_designs)
    if not good:
        reasons = [f"{_stem(ff.flight)}: {ff.error or '; '.join(ff.flags)}" for ff in files]
        more = f" (and {len(reasons) - 3} more)" if len(reasons) > 3 else ""
        raise DataError(f"rotor-stand: every one of the {len(files)} files was flagged as an "
                        f"outlier or failed: {' | '.join(reasons[:3])}{more}")
    if multi:
        n_bad = len(files) - len(good)
        if n_bad:
            warnings.append(f"rotor-stand: {n_bad} of {len(files)} files flagged as outliers and "
                            "left out of the pooled fit (see the file table)")
    params: list[ParameterEstimate] = []
    fit_records: list[FitRecord] = []
    frames: dict[str, pd.DataFrame] = {}
    pooled: dict[str, LinearFit] = {}
    for name in ("thrust", "torque", "current"):
        parts = [(d[name], h[name]) for _, d, h in good if name in d]
        if not parts:
            continue
        keysets = {tuple(d.names) for d, _ in parts}
        if len(keysets) > 1:
            # some files excite I_r and others do not: pool on the common parameters
            common = [k for k in parts[0][0].names if all(k in d.names for d, _ in parts)]
            parts = [(d.columns([d.names.index(k) for k in common]), h) for d, h in parts]
            warnings.append(f"rotor-stand: {name}: only {', '.join(common)} are pooled "
                            "(not every file excites the others)")
        design = Design.stack([d for d, _ in parts])
        hold = np.concatenate([h for _, h in parts])
        if multi:
            fit = fit_linear(design.subset(~hold), loss=o.loss,
                             context=f"rotor-stand: pooled {name} fit")
        else:
            fit = files[0].fits[name][0]
        pooled[name] = fit
        keys = list(design.names)
        units = [PROPULSION_UNITS[k.rsplit(".", 1)[1]] for k in keys]
        priors = [getattr(vehicle.propulsion[group], k.rsplit(".", 1)[1]) for k in keys]
        fit_name = f"rotor.{name}"
        ests = estimates_from_fit(fit, fit_name, keys, units,
                                  [None if p is None else float(p) for p in priors])
        params.extend(ests)
        ff0 = files[0]
        fit_records.append(FitRecord(
            name=fit_name,
            description=_DESCRIPTIONS[name],
            parameters=tuple(keys),
            fit=quality(design.subset(~hold), fit.theta, fit.condition_number),
            holdout=quality(design.subset(hold), fit.theta) if np.any(hold) else None,
            method=method_record(fit, files=len(parts), cutoff_hz=ff0.cutoff,
                                 data="time series" if ff0.timed else "steady-state points"),
            frame=f"fit_{name}",
        ))
        warnings.extend(fit.warnings)
        frames[f"fit_{name}"] = _frame(design, hold, fit, name, [g[0] for g in good])
    if multi and "thrust" in pooled:
        kts = np.array([logk[ff.index] for ff, _, _ in good if ff.index in logk])
        spread = float(np.exp(np.std(kts)) - 1.0) if kts.size > 1 else 0.0
        if spread > 0.1:
            warnings.append(
                f"rotor-stand: the files disagree (k_T varies by {spread:.0%} between them); the "
                f"pooled values written to group {group} average different rotors; use the "
                "per-file table"
            )
    if diameter is not None:
        rho = vehicle.air_density
        for p in list(params):
            k = p.key.rsplit(".", 1)[1]
            if k in ("k_t", "k_q"):
                conv = k_t_to_c_t if k == "k_t" else k_q_to_c_q
                prior_c = None if p.prior is None else conv(p.prior, rho, diameter)
                params.append(scaled(p, conv(1.0, rho, diameter),
                                     f"propulsion.{group}.{'c_t' if k == 'k_t' else 'c_q'}", "1",
                                     prior_c))
    else:
        warnings.append(f"rotor-stand: group {group} has no single propeller diameter in the "
                        "vehicle file; C_T and C_Q are not reported")
    for p in params:
        if p.key.endswith(".i_r") and (p.value <= 0 or p.relative_error > 0.5):
            warnings.append(f"rotor-stand: {p.key} is not resolved by these ramps "
                            f"({p.value:.3g} ± {p.std_error:.2g} kg·m²)")
    for ff in files:
        for note in ff.notes:
            warnings.append(f"{ff.flight.path}: {note}")
        if not multi:
            for flag in ff.flags:
                warnings.append(f"{ff.flight.path}: {flag}")
    table = _table(files, diameter, vehicle.air_density, zscore, pattern_keys, is_outlier) \
        if multi else None
    data = []
    for ff in files:
        fl = ff.flight
        use = ff.use if ff.use is not None else np.zeros(len(fl), dtype=bool)
        hold = ff.hold if ff.hold is not None else np.zeros(len(fl), dtype=bool)
        data.append(DataUsed.of_log(fl, formats[ff.index] if formats is not None else "",
                                    "rotor-stand", fl.t, use & ~hold, hold, ff.excluded))
    return ModeResult(mode="rotor-stand", parameters=tuple(params), fits=tuple(fit_records),
                      data=tuple(data), frames=frames, warnings=tuple(dict.fromkeys(warnings)),
                      table=table)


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
        if ff is None or ff.speed is None or ff.use is None:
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
           zscore: dict[int, float], peers: dict[int, str],
           is_outlier: object) -> pd.DataFrame:
    """One row per file: coefficients with standard errors, fit quality, flags."""
    rows = []
    for ff in files:
        fl = ff.flight
        row: dict[str, object] = {
            "file": fl.path.name if fl.path else "", "path": str(fl.path) if fl.path else "",
            "samples": int(np.count_nonzero(ff.use)) if ff.use is not None else 0,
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
        row["outlier"] = bool(is_outlier(ff))  # type: ignore[operator]
        row["flags"] = "; ".join(ff.flags)
        row["error"] = ff.error or ""
        rows.append(row)
    return pd.DataFrame(rows)
