"""``wrenchid calibrate``: drag coefficients and detector thresholds from contact-free flights.

Replayed without a drag model, a free flight leaves in f̂_e what the rigid-body model does not
explain: sensor noise, propulsion-model and timing errors, and aerodynamic drag, which grows
with speed. Thresholds taken from that flight alone then either cry wolf in the fast parts or,
set high enough, miss real contacts. :func:`calibrate` takes logs the user knows to be free of
contact and

1. **fits the drag model** of :mod:`wrenchid.estimate.drag` (body drag D_x, D_y, D_z and rotor
   drag k_d; air velocity = ground velocity) to f̂_e by least squares: each regressor is passed
   through the force estimator's low-pass, like the force it explains, and each log has its own
   constant force bias (a nuisance). Standard errors are the batch-means (autocorrelation-robust)
   ones of :func:`wrenchid.identify.regression.fit_linear`, with Student-t 95 % intervals; the
   last ``holdout`` of every log is held out and the model is checked on it. A coefficient the
   data do not determine (its interval contains 0, its standard error exceeds half its value,
   or it comes out negative) is reported, dropped from the model, and the model refitted
   without it; it is not written (a drag axis keeps the vehicle file's previous value, or 0);
2. **sets the detector thresholds** from the same flights with that drag model removed: f_c,i =
   k_σ σ_i and f_k = level + k_σ σ_f from the windowed noise statistics of
   :mod:`wrenchid.detect.noise`, pooled over the logs, but never below ``margin`` times the
   largest |hp_i| and ‖f̂_e‖ the flights themselves reach (they are known to be free of contact:
   anything there is not a collision), nor below the automatic floors;
3. writes both into the vehicle file (``drag``, ``rotor_drag``, the ``detector:`` section with
   the high-pass and K_I,f the thresholds belong to, and a ``calibration:`` section with the
   logs, the fit and the statistics), through :mod:`wrenchid.fileio`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid import __version__
from wrenchid.detect import detect
from wrenchid.detect.noise import LEVEL_QUANTILE, window_values
from wrenchid.detect.signals import highpass_norm
from wrenchid.errors import ConfigError, IdentificationError
from wrenchid.estimate import DRAG_NAMES, WrenchEstimate, drag_regressors, first_order_lowpass
from wrenchid.estimate.drag import flight_rotor_speeds, flight_velocity
from wrenchid.frames import GRAVITY
from wrenchid.identify.regression import Design, LinearFit, RankDeficient, fit_linear, quality
from wrenchid.replay import ReplayOptions, ReplayResult, run_replay
from wrenchid.vehicle import DetectorSection, Vehicle

__all__ = [
    "CalibrateOptions",
    "Calibration",
    "Coefficient",
    "calibrate",
    "write_calibration",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

GROUND_MARGIN_S = 0.5
"""Samples this close to a takeoff or landing are not free flight (s)."""
RELATIVE_SE_LIMIT = 0.5
"""A coefficient whose standard error exceeds this fraction of its value is not determined."""
UNITS = {"drag_x": "N·s/m", "drag_y": "N·s/m", "drag_z": "N·s/m",
         "rotor_drag": "N·s/m per rad/s"}


@dataclass(frozen=True)
class CalibrateOptions:
    """How :func:`calibrate` reads the logs and sets the thresholds.

    Attributes:
        replay: estimator, gains, torque model, topics, frame, latencies and the high-pass of
            the detector (its thresholds are ignored); the drag model is never applied while
            the logs are read.
        k_sigma: multiple of the noise spread for the thresholds.
        margin: thresholds are at least this multiple of the largest excursion in the logs.
        holdout: fraction (the end) of each log's free flight held out for validation.
        rotor_drag: fit the rotor-drag term (needs rotor speeds).
    """

    replay: ReplayOptions = field(default_factory=ReplayOptions)
    k_sigma: float = 6.0
    margin: float = 1.25
    holdout: float = 0.25
    rotor_drag: bool = True

    def __post_init__(self) -> None:
        for name, value, lo in (("k_sigma", self.k_sigma, 0.0), ("margin", self.margin, 1.0)):
            if not (math.isfinite(value) and value > lo):
                raise ConfigError(f"`{name}`: expected a number above {lo:g}, got {value!r}",
                                  param=name)
        if not (math.isfinite(self.holdout) and 0.0 <= self.holdout < 0.9):
            raise ConfigError(f"`holdout`: expected a fraction in [0, 0.9), got "
                              f"{self.holdout!r}", param="holdout")


@dataclass(frozen=True)
class Coefficient:
    """One drag coefficient as the data determine it.

    Attributes:
        name: one of :data:`~wrenchid.estimate.DRAG_NAMES`.
        value: estimate in the last fit it took part in (the final model's, when written).
        se: its standard error.
        ci95: its 95 % interval.
        determined: the interval excludes 0, the standard error is at most half the value, and
            the value is positive.
        written: the value written to the vehicle file (the final model's), or None.
        reason: why it was not written, or "".
    """

    name: str
    value: float
    se: float
    ci95: tuple[float, float]
    determined: bool
    written: float | None
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON/YAML-ready record."""
        return {"value": _r(self.value), "se": _r(self.se),
                "ci95": [_r(self.ci95[0]), _r(self.ci95[1])], "unit": UNITS[self.name],
                "determined": self.determined, "written": _r(self.written)
                if self.written is not None else None, **({"reason": self.reason}
                                                          if self.reason else {})}


@dataclass(frozen=True, eq=False)
class _LogData:
    """One log, replayed: what the fit and the thresholds need."""

    result: ReplayResult
    free: BoolArray
    holdout: BoolArray
    regressors: FloatArray  # (n, 3, 4), through the estimator's low-pass


@dataclass(frozen=True, eq=False)
class Calibration:
    """What :func:`calibrate` found.

    Attributes:
        vehicle: the vehicle with the drag coefficients, ``detector`` and ``calibration``
            sections written.
        coefficients: every drag coefficient of the model, determined or not.
        spread: residual standard deviation per body axis (N): ``{"fit"|"holdout":
            {"before": [x, y, z], "after": [x, y, z]}}``, before and after the drag model (each
            log's mean removed).
        thresholds: the thresholds and the statistics they come from.
        logs: per log: path, sha256, format, free-flight and held-out seconds, and the events a
            replay with the written file finds.
        warnings: remarks (a fit on short data, no rotor speeds, ...).
    """

    vehicle: Vehicle
    coefficients: tuple[Coefficient, ...]
    spread: dict[str, dict[str, list[float]]]
    thresholds: dict[str, Any]
    logs: tuple[dict[str, Any], ...]
    warnings: tuple[str, ...] = ()

    def removed_fraction(self, part: str = "holdout") -> FloatArray:
        """(3,) fraction of the residual variance per axis the drag model removes."""
        s = self.spread[part]
        before = np.asarray(s["before"]) ** 2
        after = np.asarray(s["after"]) ** 2
        with np.errstate(invalid="ignore", divide="ignore"):
            out: FloatArray = np.where(before > 0, 1.0 - after / before, np.nan)
        return out


def _r(x: float | None, digits: int = 6) -> float | None:
    if x is None or not math.isfinite(x) or x == 0.0:
        return None if x is None or not math.isfinite(x) else 0.0
    return float(f"{x:.{digits}g}")


def _free_mask(res: ReplayResult) -> BoolArray:
    """Free flight: flying, usable, away from takeoffs and landings, velocity known."""
    det = res.detection
    free = det.flying & det.usable
    margin = round(GROUND_MARGIN_S / res.flight.dt)
    for ev in det.events:
        if ev.kind in ("takeoff", "landing"):
            free[max(0, ev.i_start - margin):ev.i_start + margin + 1] = False
    return free


def _read(log: Path, vehicle: Vehicle, opts: CalibrateOptions) -> _LogData:
    """Replay one log without drag model and build its (low-passed) drag regressors."""
    ropts = replace(opts.replay, drag=False,
                    detector=replace(opts.replay.detector, f_c=None, f_k=None))
    res = run_replay(log, replace(vehicle, detector=None), ropts)
    fl = res.flight
    got = flight_velocity(fl)
    if got is None:
        raise ConfigError(
            f"{log}: calibrate needs the vehicle's velocity (stream velocity) or position to "
            "fit the drag, which the log does not provide (streams present: "
            f"{', '.join(sorted(fl.data))})", param="logs")
    velocity, valid, _ = got
    speeds = flight_rotor_speeds(fl) if opts.rotor_drag else None
    x = drag_regressors(vehicle, fl.attitude, np.where(valid[:, None], velocity, 0.0), speeds)
    k = res.estimate.gains.k_force
    for c in range(x.shape[2]):
        x[:, :, c] = first_order_lowpass(x[:, :, c], k, fl.dt)
    free = _free_mask(res) & valid
    idx = np.flatnonzero(free)
    holdout = np.zeros_like(free)
    if idx.size and opts.holdout > 0:
        holdout[idx[round((1.0 - opts.holdout) * idx.size):]] = True
    return _LogData(res, free, holdout, x)


def _design(data: Sequence[_LogData], columns: Sequence[int], part: str) -> Design:
    """The stacked equations f̂ = X θ + bias_log over the ``part`` (fit/holdout) samples."""
    n_logs = len(data)
    names = [DRAG_NAMES[c] for c in columns]
    names += [f"bias_{ax}_{i}" for i in range(n_logs) for ax in "xyz"]
    designs, offset = [], 0
    for i, d in enumerate(data):
        rows = d.free & (d.holdout if part == "holdout" else ~d.holdout)
        sel = np.flatnonzero(rows)
        x = np.zeros((sel.size, 3, len(names)))
        x[:, :, :len(columns)] = d.regressors[sel][:, :, list(columns)]
        for ax in range(3):
            x[:, ax, len(columns) + 3 * i + ax] = 1.0
        y = np.asarray(d.result.estimate.force, dtype=float)[sel]
        designs.append(Design.from_blocks(
            x, y, sample=sel + offset, time=d.result.flight.t[sel], log=i,
            channels=("fx", "fy", "fz"), names=names, keep_channels=[True, True, True]))
        offset += len(d.result.flight) + 1
    return Design.stack(designs)


def _judge(fit: LinearFit, n_drag: int) -> list[tuple[int, bool, float]]:
    """(column, determined, relative SE) of the drag columns of a fit."""
    lo, hi = fit.interval(0.95)
    out = []
    for j in range(n_drag):
        v, se = float(fit.theta[j]), float(fit.se[j])
        rel = se / abs(v) if v != 0 else math.inf
        ok = v > 0 and (lo[j] > 0 or hi[j] < 0) and rel <= RELATIVE_SE_LIMIT
        out.append((j, ok, rel))
    return out


def _fit_drag(data: Sequence[_LogData], with_rotor: bool
              ) -> tuple[list[Coefficient], LinearFit | None, list[int], list[str]]:
    """The drag fit with backward elimination of what the data do not determine: each
    coefficient is reported from the last fit it took part in (for the written ones, the final
    model's)."""
    columns = [0, 1, 2] + ([3] if with_rotor else [])
    last: dict[int, tuple[float, float, tuple[float, float], bool]] = {}
    reasons: dict[int, str] = {}
    design = _design(data, columns, "fit")
    bias = [i for i, nm in enumerate(design.names) if nm.startswith("bias")]
    while columns:
        sub = design.columns([design.names.index(DRAG_NAMES[c]) for c in columns] + bias)
        try:
            fit = fit_linear(sub, primary=len(columns), context="calibrate: drag")
        except RankDeficient as err:
            drop = next((c for c in columns if DRAG_NAMES[c] in err.parameters), columns[-1])
            reasons[drop] = "not separable from the others in these flights"
            columns = [c for c in columns if c != drop]
            continue
        lo, hi = fit.interval(0.95)
        verdict = _judge(fit, len(columns))
        for j, ok, _ in verdict:
            last[columns[j]] = (float(fit.theta[j]), float(fit.se[j]),
                                (float(lo[j]), float(hi[j])), ok)
        bad = [(rel, j) for j, ok, rel in verdict if not ok]
        if not bad:
            return _coefficients(last, reasons, fit, columns), fit, columns, list(fit.warnings)
        _, j = max(bad)
        c = columns[j]
        v = float(fit.theta[j])
        reasons[c] = ("negative: not a drag" if v <= 0 else
                      f"not determined (standard error {float(fit.se[j]) / abs(v):.0%} of the "
                      "value" + (", interval contains 0)" if lo[j] <= 0 <= hi[j] else ")"))
        columns = [x for x in columns if x != c]
    return _coefficients(last, reasons, None, []), None, [], []


def _coefficients(last: dict[int, tuple[float, float, tuple[float, float], bool]],
                  reasons: dict[int, str], fit: LinearFit | None, columns: list[int]
                  ) -> list[Coefficient]:
    out = []
    for c in sorted(set(last) | set(reasons)):
        v, se, ci, ok = last.get(c, (math.nan, math.nan, (math.nan, math.nan), False))
        written = None
        if fit is not None and c in columns:
            written = float(fit.theta[columns.index(c)])
        out.append(Coefficient(DRAG_NAMES[c], v, se, ci, ok and written is not None, written,
                               reasons.get(c, "")))
    return out


def _drag_vehicle(vehicle: Vehicle, coefs: Sequence[Coefficient]) -> Vehicle:
    """The vehicle with the written coefficients (undetermined axes keep their value, or 0
    when another axis is written; nothing changes when nothing is)."""
    drag = None if vehicle.drag is None else np.array(vehicle.drag, dtype=float)
    rotor = vehicle.rotor_drag
    for c in coefs:
        if c.written is None:
            continue
        if c.name == "rotor_drag":
            rotor = c.written
        else:
            drag = np.zeros(3) if drag is None else drag
            drag["xyz".index(c.name[-1])] = c.written
    return replace(vehicle, drag=drag, rotor_drag=rotor)


def _spreads(data: Sequence[_LogData], fit: LinearFit | None, columns: list[int]
             ) -> dict[str, dict[str, list[float]]]:
    """Residual std per axis before and after the drag model, each log's mean removed."""
    out: dict[str, dict[str, list[float]]] = {}
    for part in ("fit", "holdout"):
        before, after = [], []
        for d in data:
            rows = d.free & (d.holdout if part == "holdout" else ~d.holdout)
            if not rows.any():
                continue
            y = np.asarray(d.result.estimate.force, dtype=float)[rows]
            model = (d.regressors[rows][:, :, columns] @ fit.theta[:len(columns)]
                     if fit is not None else np.zeros_like(y))
            before.append(y - y.mean(axis=0))
            r = y - model
            after.append(r - r.mean(axis=0))
        if before:
            out[part] = {"before": np.vstack(before).std(axis=0).tolist(),
                         "after": np.vstack(after).std(axis=0).tolist()}
    return out


def _compensated(d: _LogData, vehicle: Vehicle) -> WrenchEstimate:
    """A log's estimate with the vehicle's (written) drag model removed."""
    coef = np.array([*(vehicle.drag if vehicle.drag is not None else np.zeros(3)),
                     vehicle.rotor_drag or 0.0])
    est = d.result.estimate
    return WrenchEstimate(est.t, est.force - d.regressors @ coef, est.torque, est.method,
                          est.gains, est.torque_model, est.t0_ns)


def _median(parts: Sequence[FloatArray]) -> float:
    x = np.concatenate(parts) if parts else np.zeros(0)
    return float(np.median(x)) if x.size else 0.0


def _thresholds(data: Sequence[_LogData], vehicle: Vehicle, opts: CalibrateOptions
                ) -> tuple[DetectorSection, dict[str, Any]]:
    """f_c per axis and f_k from the drag-free estimates of the logs (module docstring)."""
    cfg = opts.replay.detector
    weight = vehicle.mass * GRAVITY
    levels: list[FloatArray] = []
    spreads_hp: list[list[FloatArray]] = [[], [], []]
    spreads_f: list[list[FloatArray]] = [[], [], []]
    max_hp, max_norm = np.zeros(3), 0.0
    for d in data:
        force = np.asarray(_compensated(d, vehicle).force, dtype=float)
        hp, norm = highpass_norm(force, d.result.flight.dt, cfg)
        window_n = max(20, round(cfg.noise_window / d.result.flight.dt))
        for j in range(3):
            spreads_hp[j].append(window_values(hp[:, j], d.free, window_n)[1])
            spreads_f[j].append(window_values(force[:, j], d.free, window_n)[1])
        levels.append(window_values(norm, d.free, window_n)[0])
        if d.free.any():
            max_hp = np.maximum(max_hp, np.abs(hp[d.free]).max(axis=0))
            max_norm = max(max_norm, float(norm[d.free].max()))
    sigma_hp = np.array([_median(s) for s in spreads_hp])
    sigma_f = max(_median(s) for s in spreads_f)
    all_levels = np.concatenate(levels)
    level = float(np.quantile(all_levels, LEVEL_QUANTILE)) if all_levels.size else 0.0
    noise_fc = opts.k_sigma * sigma_hp
    floor_fc = cfg.floor_fraction * weight
    f_c = np.maximum.reduce([noise_fc, opts.margin * max_hp, np.full(3, floor_fc)])
    noise_fk = level + opts.k_sigma * sigma_f
    f_k = max(noise_fk, opts.margin * max_norm, 2.0 * floor_fc)
    stats = {
        "k_sigma": opts.k_sigma, "margin": opts.margin, "noise_window_s": cfg.noise_window,
        "sigma_hp": [_r(x) for x in sigma_hp], "max_hp": [_r(x) for x in max_hp],
        "level_norm": _r(level), "sigma_force": _r(sigma_f), "max_norm": _r(max_norm),
        "f_c_from": [_rule(f, nz, opts.margin * m) for f, nz, m in
                     zip(f_c, noise_fc, max_hp, strict=True)],
        "f_k_from": _rule(f_k, noise_fk, opts.margin * max_norm),
        "windows": int(all_levels.size),
    }
    section = DetectorSection(
        f_c=np.array([float(_r(x) or 0.0) for x in f_c]), f_k=float(_r(f_k) or 0.0),
        k_sigma=opts.k_sigma, highpass=cfg.highpass, order=cfg.order, cutoff_hz=cfg.cutoff_hz,
        k_force=np.asarray(opts.replay.gains.k_force, dtype=float))
    return section, stats


def _rule(value: float, noise: float, excursion: float) -> str:
    if value <= noise:
        return "k_sigma x noise"
    if value <= excursion:
        return "margin x largest excursion in the logs"
    return "floor (fraction of the weight)"


def _check_logs(data: Sequence[_LogData], vehicle: Vehicle, section: DetectorSection,
                opts: CalibrateOptions) -> list[dict[str, Any]]:
    """Per log: what it contributed and what a replay with the written file would find."""
    out = []
    assert section.f_c is not None and section.f_k is not None
    fc = section.f_c
    cfg = replace(opts.replay.detector, f_c=(float(fc[0]), float(fc[1]), float(fc[2])),
                  f_k=section.f_k)
    for d in data:
        res = d.result
        fl = res.flight
        det = detect(_compensated(d, vehicle), cfg, mass=vehicle.mass, attitude=fl.attitude,
                     velocity=fl.data.get("velocity"), position=fl.data.get("position"),
                     valid=res.detection.usable)
        kinds = [e.kind for e in det.events if e.kind not in ("takeoff", "landing")]
        out.append({
            "path": str(res.log), "sha256": res.log_sha256, "format": res.log_format,
            "duration_s": _r(float(fl.t[-1] - fl.t[0])),
            "free_s": _r(float(np.count_nonzero(d.free) * fl.dt)),
            "holdout_s": _r(float(np.count_nonzero(d.holdout) * fl.dt)),
            "events_after": {k: kinds.count(k) for k in sorted(set(kinds))},
        })
    return out


def calibrate(logs: Sequence[str | Path], vehicle: Vehicle,
              options: CalibrateOptions | None = None) -> Calibration:
    """Fit the drag model and set the detector thresholds from contact-free flights.

    Args:
        logs: flight logs known to contain no contact (takeoff and landing are fine: the
            ground phases are left out).
        vehicle: the vehicle (its propulsion model is used; its detector section ignored).
        options: how to read the logs and set the thresholds.

    Raises:
        ConfigError: no logs, or a log without velocity or position. IdentificationError: too
        little free flight to fit. Whatever :func:`wrenchid.replay.run_replay` raises.
    """
    opts = options if options is not None else CalibrateOptions()
    if not logs:
        raise ConfigError("`logs`: expected at least one contact-free flight log, got none",
                          param="logs")
    data = [_read(Path(p), vehicle, opts) for p in logs]
    if sum(int(np.count_nonzero(d.free & ~d.holdout)) for d in data) < 100:
        raise IdentificationError("calibrate: expected at least 100 samples of free flight to "
                                  "fit, got fewer (the logs are mostly on the ground or in gaps)")
    with_rotor = opts.rotor_drag and all(flight_rotor_speeds(d.result.flight) is not None
                                         for d in data)
    notes = [] if with_rotor or not opts.rotor_drag else [
        "rotor_drag: not fitted: a log has no rotor speeds"]
    coefs, fit, columns, fit_notes = _fit_drag(data, with_rotor)
    notes.extend(fit_notes)
    fitted = _drag_vehicle(vehicle, coefs)
    section, stats = _thresholds(data, fitted, opts)
    spread = _spreads(data, fit, columns)
    log_info = _check_logs(data, fitted, section, opts)
    record = _record(coefs, fit, data, columns, spread, stats, log_info)
    out = replace(fitted, detector=section, calibration=record)
    return Calibration(out, tuple(coefs), spread, stats, tuple(log_info), tuple(notes))


def _record(coefs: Sequence[Coefficient], fit: LinearFit | None, data: Sequence[_LogData],
            columns: list[int], spread: dict[str, dict[str, list[float]]],
            stats: dict[str, Any], logs: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``calibration:`` section."""
    drag: dict[str, Any] = {
        "model": "f = -D v_b - k_d sum|w_i| v_par,i (body, through the force estimator's "
                 "low-pass); air velocity = ground velocity; a constant force bias per log",
        "coefficients": {c.name: c.to_dict() for c in coefs},
        "residual_std_n": {part: {k: [_r(x) for x in v] for k, v in s.items()}
                           for part, s in spread.items()},
    }
    if fit is not None:
        for part in ("fit", "holdout"):
            d = _design(data, columns, part)
            if d.n_rows:
                drag[f"quality_{part}"] = quality(d, fit.theta).to_dict()
    return {
        "written": datetime.now(UTC).isoformat(timespec="seconds"),
        "by": f"wrenchid {__version__} calibrate",
        "logs": logs,
        "drag": drag,
        "thresholds": stats,
    }


def write_calibration(result: Calibration, path: str | Path) -> None:
    """Write the calibrated vehicle file (atomically, through :mod:`wrenchid.fileio`).

    Raises:
        OutputError: the file cannot be written; nothing is left behind.
    """
    result.vehicle.save(path)

