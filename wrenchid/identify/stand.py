"""``stand`` mode: the whole vehicle fixed on a six-axis force-torque sensor (paper Fig. 13).

On the fixture the vehicle does not move, so the wrench the sensor applies to it balances the
propulsion wrench and gravity. After the sensor bias of a motors-off segment is removed (it holds
gravity and the sensor offset), ``τ_e = −τ`` (paper §VII-B): every F/T sample gives six
equations linear in the per-group propulsion coefficients through B of eq. (5) and the
rotor-acceleration matrix of eq. (7):

    −(w_FT − w_bias) = Σ_g k_T,g Σ_{i∈g} ω_i² [n_i; r_i × n_i]
                     + k_Q,g Σ_{i∈g} ω_i² [0; δ_i n_i] + I_r,g Σ_{i∈g} ω̇_i [0; δ_i n_i]

The motor-current model (8) replaces the rotor drag torque by ``(K_q0 + K_q1 i_a) i_a``:

    −(w_FT − w_bias) = Σ_g k_T,g Σ ω_i² [n_i; r_i × n_i]
                     + K_q0,g Σ i_i [0; δ_i n_i] + K_q1,g Σ i_i² [0; δ_i n_i]

Coaxial upper/lower groups get separate coefficients (Table IV). Sensor bias: the median of each
motors-off segment (its early part and its late part separately), interpolated linearly in
time across the motors-on intervals, which follows slow drift and re-taring between steps; with
no motors-off segment a constant bias per axis is fitted instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.align import Flight
from wrenchid.errors import ConfigError, DataError, StreamMissing
from wrenchid.identify.inputs import rotor_inputs
from wrenchid.identify.prepare import (
    Telemetry,
    at_search_limit,
    check_choice,
    check_cutoff,
    check_holdout,
    check_logs,
    clear_of,
    decimation,
    edge_samples,
    sample_offsets,
    screen,
    search_delay,
    smoothed_speeds,
)
from wrenchid.identify.provenance import data_used
from wrenchid.identify.regression import Design, LinearFit
from wrenchid.identify.result import (
    PROPULSION_UNITS,
    FitRecord,
    ModeResult,
    ParameterEstimate,
    estimates_from_fit,
    nondimensional,
)
from wrenchid.identify.signals import (
    at_native_samples,
    chosen_cutoff,
    contiguous_holdout,
    dilate,
    fill_invalid,
    lowpass,
    noise_gain,
    noise_std,
    runs,
    upsampling_factor,
)
from wrenchid.identify.stand_tables import (
    CHANNELS,
    fit_table,
    wrench_maps,
    wrench_table,
    yaw_table,
)
from wrenchid.identify.validate import fit_record, fit_validated, stack_logs
from wrenchid.vehicle import Vehicle

__all__ = ["StandOptions", "identify_stand"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

Kind = Literal["speed", "speed_accel", "current"]
"""The three propulsion models: speeds (eqs. 5-6), speeds and rotor accelerations (eq. 7),
motor currents (eq. 8)."""


@dataclass(frozen=True)
class StandOptions:
    """Options of the stand identification.

    Attributes:
        holdout: fraction of each log's usable time, at its end, kept out of the fit for
            validation (0 disables).
        cutoff_hz: zero-phase low-pass cut-off applied to both sides of the equations; default
            ``min(15 Hz, 0.2 × rate)``.
        loss: ``linear``, ``huber``, ``cauchy`` or ``tukey``.
        rotor_inertia: ``auto`` fits I_r when the speeds change enough to excite it, ``on``
            always, ``off`` never.
        tare: ``auto`` (motors-off segments when present, else a fitted constant bias),
            ``segments`` (require motors-off segments) or ``fit``.
        off_fraction: a sample is motors-off when every rotor turns slower than this fraction
            of the typical running speed (95th percentile of the fastest rotor).
        groups: restrict the identification to these groups (others are kept at their vehicle
            values and subtracted as known); None fits every group.
        delay_s: latency of the ESC telemetry (speeds, currents) behind the F/T sensor (s);
            None estimates it (the shift within ±``max_delay_s`` that best fits the data).
        max_delay_s: search range of the delay estimate (s).
    """

    holdout: float = 0.3
    cutoff_hz: float | None = None
    loss: str = "linear"
    rotor_inertia: Literal["auto", "on", "off"] = "auto"
    tare: Literal["auto", "segments", "fit"] = "auto"
    off_fraction: float = 0.08
    groups: tuple[str, ...] | None = None
    delay_s: float | None = None
    max_delay_s: float = 0.04


@dataclass(frozen=True)
class _Tare:
    """How the sensor bias of one log is removed."""

    off: BoolArray           # (n,) motors off
    windows: BoolArray       # (n,) the motors-off samples that fix the bias knots
    knots: FloatArray        # (K,) knot times (s)
    constant: bool           # no motors-off segment: one constant bias per axis


@dataclass(frozen=True)
class _Currents:
    """Motor currents at the full grid rate, filtered, with their noise."""

    cur: FloatArray          # (n, N) filtered i
    cur2: FloatArray         # (n, N) filtered i·|i| (eq. (8) and its odd extension)
    sig: FloatArray          # (N,) current noise (A)
    gain: float              # noise gain of the low-pass
    nv: FloatArray           # (N,) noise variance of each i regressor


@dataclass
class StandLog:
    """One stand log on its decimated grid, ready for the regressions."""

    index: int
    flight: Flight
    t: FloatArray            # (n,) time (s)
    y: FloatArray            # (n, 6) −w_FT, filtered (= τ − bias)
    phi: FloatArray          # (n, K) filtered bias basis (hat functions at the tare knots)
    knots: FloatArray        # (K,) knot times (s)
    cmd_wrench: FloatArray | None  # (n, 6) commanded control wrench, filtered
    use: BoolArray           # (n,) usable samples with the motors running
    tare: BoolArray          # (n,) usable motors-off samples that fix the bias knots
    hold: BoolArray          # (n,) held-out block (motors running)
    sample0: int
    constant_bias: bool
    excluded: dict[str, int]
    speed_source: str
    cutoff: float
    step: int
    telemetry: Telemetry     # full-rate filtered ESC signals w, w2, wdot[, cur, cur2]
    nv_wdot: FloatArray      # (N,) noise variance each ω̇ regressor carries
    sig_w: FloatArray        # (N,) speed noise (rad/s)
    g_lp: float              # noise gain of the low-pass on ω
    currents: _Currents | None
    delay: float = 0.0       # rotor-speed telemetry delay applied (s)
    current_delay: float = 0.0  # motor-current telemetry delay applied (s)
    # the ESC signals at the delays applied (set by set_delay)
    w2: FloatArray = field(init=False)      # (n, N) filtered ω²
    wdot: FloatArray = field(init=False)    # (n, N) derivative of filtered ω
    speed: FloatArray = field(init=False)   # (n, N) filtered ω
    nv_w2: FloatArray = field(init=False)   # (n, N) noise variance of each ω² regressor
    cur: FloatArray | None = field(init=False, default=None)   # (n, N) filtered i
    cur2: FloatArray | None = field(init=False, default=None)  # (n, N) filtered i·|i|
    nv_cur2: FloatArray | None = field(init=False, default=None)  # (n, N) its noise variance

    def __post_init__(self) -> None:
        self.set_delay(0.0)

    @property
    def nv_cur(self) -> FloatArray | None:
        """(N,) noise variance of each i regressor."""
        return None if self.currents is None else self.currents.nv

    def set_delay(self, speed: float, current: float | None = None) -> None:
        """Read the ESC signals as if stamped ``speed`` (``current``) s earlier
        (:meth:`Telemetry.at`); currents use their own delay (default: the speeds')."""
        cdelay = speed if current is None else current
        self.delay = speed
        self.current_delay = cdelay
        tel = self.telemetry
        self.w2, self.wdot, self.speed = (tel.at(k, speed) for k in ("w2", "wdot", "w"))
        self.nv_w2 = 4.0 * self.speed**2 * self.sig_w**2 * self.g_lp
        c = self.currents
        if c is not None:
            self.cur, self.cur2 = tel.at("cur", cdelay), tel.at("cur2", cdelay)
            self.nv_cur2 = 4.0 * self.cur**2 * c.sig**2 * c.gain

    @property
    def rows(self) -> BoolArray:
        """Samples that enter the regression."""
        return self.use | self.tare


def _check_options(o: StandOptions) -> None:
    check_holdout(o.holdout)
    check_choice("rotor_inertia", o.rotor_inertia, ("auto", "on", "off"))
    check_choice("tare", o.tare, ("auto", "segments", "fit"))
    check_cutoff(o.cutoff_hz)


def _tare_windows(off_runs: Sequence[tuple[int, int]], rate: float) -> list[tuple[int, int]]:
    """Windows whose bias becomes a knot: the first and the last second of every motors-off
    segment (at most 40 % each), or the whole segment when it lasts less than 3 s."""
    out = []
    for a, b in off_runs:
        if b - a < 3.0 * rate:
            out.append((a, b))
            continue
        k = max(1, min(int(0.4 * (b - a)), round(rate)))
        out.append((a, a + k))
        out.append((b - k, b))
    return out


def _hat_basis(t: FloatArray, knots: FloatArray) -> FloatArray:
    """(n, K) piecewise-linear interpolation weights at the knots, constant beyond the ends."""
    k = knots.size
    if k == 1:
        return np.ones((t.size, 1))
    out = np.empty((t.size, k))
    eye = np.eye(k)
    for j in range(k):
        out[:, j] = np.interp(t, knots, eye[j])
    return out


def _prepare(flight: Flight, vehicle: Vehicle, o: StandOptions, index: int,
             sample0: int) -> StandLog:
    where = str(flight.path or "log")
    ft_raw = _sensor_wrench(flight, where)
    rot = rotor_inputs(flight, vehicle, "stand identification", n_rotors=vehicle.n_rotors)
    n = len(flight)
    rate = flight.rate_hz
    cutoff = chosen_cutoff(o.cutoff_hz, rate, 15.0, where)
    cur_raw = _motor_currents(flight, vehicle.n_rotors, where)
    streams = ["ft_wrench", rot.stream] + (["rotor_current"] if cur_raw is not None else [])
    scr = screen(flight, streams, rot.glitch, [ft_raw] if cur_raw is None else [ft_raw, cur_raw])
    bad = scr.bad
    excluded = dict(scr.excluded)
    speed = fill_invalid(rot.speed, bad)
    ft = fill_invalid(np.where(np.isfinite(ft_raw), ft_raw, 0.0), bad)
    tare = _tare(flight, vehicle, o, speed, bad, rot.stream, where)
    phi = lowpass(_hat_basis(flight.t, tare.knots), rate, cutoff)
    y = lowpass(-ft, rate, cutoff)
    rotor = smoothed_speeds(speed, rate, cutoff, flight.dt)
    # measurement noise the regressors inherit (errors in variables, see regression.py)
    running = ~tare.off & ~bad
    measured = rot.source == "measured"
    up_w = upsampling_factor(speed[running]) if measured else 1
    sig_w = noise_std(speed, running, up_w) if measured else np.zeros(vehicle.n_rotors)
    currents = None
    if cur_raw is not None:
        currents = _current_signals(fill_invalid(np.where(np.isfinite(cur_raw), cur_raw, 0.0),
                                                 bad), running, rate, cutoff)
        rotor |= {"cur": currents.cur, "cur2": currents.cur2}
    cmd = None
    if flight.has("wrench_command") and flight.data["wrench_command"].shape[1] == 6:
        cmd = lowpass(fill_invalid(flight.data["wrench_command"], bad), rate, cutoff)
    # the smoothing spreads every bad sample over about 1/cutoff; keep clear of them and the ends
    edge = edge_samples(rate, cutoff)
    use = ~clear_of(bad, edge) & ~tare.off
    # motors-off samples are constant, so the filter's end effects do not matter there
    windows = tare.windows & ~dilate(bad, edge)
    excluded["motors_off"] = int(np.count_nonzero(tare.off & ~windows))
    hold = contiguous_holdout(flight.t, use, o.holdout)
    step, sel = decimation(n, rate, cutoff)
    return StandLog(
        index=index, flight=flight, t=flight.t[sel], y=y[sel], phi=phi[sel], knots=tare.knots,
        cmd_wrench=None if cmd is None else cmd[sel], use=use[sel], tare=windows[sel],
        hold=hold[sel], sample0=sample0, constant_bias=tare.constant, excluded=excluded,
        speed_source=rot.source, cutoff=cutoff, step=step,
        telemetry=Telemetry(flight.t, sel, rotor),
        nv_wdot=sig_w**2 * noise_gain(rate, cutoff, up_w, differentiate=True), sig_w=sig_w,
        g_lp=noise_gain(rate, cutoff, up_w), currents=currents,
    )


def _sensor_wrench(flight: Flight, where: str) -> FloatArray:
    """(n, 6) the F/T sensor's wrench on the vehicle (StreamMissing or DataError)."""
    if not flight.has("ft_wrench"):
        have = ", ".join(sorted(flight.data)) or "none"
        raise StreamMissing(
            f"{where}: stand identification needs the force-torque sensor wrench (stream "
            f"ft_wrench, e.g. geometry_msgs/WrenchStamped), which the log does not provide "
            f"(streams present: {have}); name it with `topics` ft_wrench=TOPIC, or use `mode` "
            "rotor-stand for a single-rotor thrust stand", param="topics"
        )
    ft_raw = np.asarray(flight.ft_wrench, dtype=float)
    if ft_raw.shape[1] != 6:
        raise DataError(f"{where}: ft_wrench: expected 6 columns, got {ft_raw.shape[1]}")
    return ft_raw


def _motor_currents(flight: Flight, n_rot: int, where: str) -> FloatArray | None:
    """(n, N) the logged motor currents, or None without them."""
    if not flight.has("rotor_current"):
        return None
    cur_raw = np.asarray(flight.rotor_current, dtype=float)
    if cur_raw.shape[1] != n_rot:
        raise DataError(
            f"{where}: rotor_current: expected {n_rot} rotors (vehicle file), got "
            f"{cur_raw.shape[1]} columns"
        )
    if not np.any(np.isfinite(cur_raw)):
        raise DataError(
            f"{where}: rotor_current: every current sample is NaN; cannot fit K_q0/K_q1 of "
            "eq. (8) (fix the current topic with `topics` rotor_current=TOPIC[:field], or "
            "drop the stream)", param="topics"
        )
    return cur_raw


def _current_signals(c: FloatArray, running: BoolArray, rate: float,
                     cutoff: float) -> _Currents:
    """The filtered regressors i and i·|i| of eq. (8) from the (bridged) currents ``c``."""
    cur = lowpass(c, rate, cutoff)
    # i·|i| at the ESC's own samples, interpolated (not the square of the interpolated ramp)
    cur2 = lowpass(at_native_samples(c, lambda v: v * np.abs(v)), rate, cutoff)
    up_c = upsampling_factor(c[running])
    sig_c = noise_std(c, running, up_c)
    gc = noise_gain(rate, cutoff, up_c)
    return _Currents(cur=cur, cur2=cur2, sig=sig_c, gain=gc, nv=sig_c**2 * gc)


def _tare(flight: Flight, vehicle: Vehicle, o: StandOptions, speed: FloatArray,
          bad: BoolArray, stream: str, where: str) -> _Tare:
    """Motors-off samples, and the knots of the sensor bias at the motors-off segments."""
    rate = flight.rate_hz
    # motors off: every rotor well below the typical running speed
    fastest = speed.max(axis=1)
    typical = float(np.percentile(fastest[~bad], 95)) if np.any(~bad) else 0.0
    if typical <= 0:
        raise DataError(f"{where}: {stream}: the rotors never turn; nothing to identify")
    off = fastest < o.off_fraction * typical
    margin = max(round(0.25 * rate), 2)
    if vehicle.motor_time_constant is not None:
        margin = max(margin, round(5 * vehicle.motor_time_constant * rate))
    off_core = off & ~dilate(~off, margin) & ~bad
    off_runs = [(a, b) for a, b in runs(off_core) if b - a >= max(10, int(0.2 * rate))]
    if o.tare == "segments" and not off_runs:
        raise DataError(
            f"{where}: `tare`: expected a motors-off segment (every rotor below "
            f"{o.off_fraction:.0%} of the running speed for at least 0.2 s) to remove the "
            "sensor bias, got none; set `tare` fit to fit a constant bias instead", param="tare"
        )
    constant_bias = o.tare == "fit" or not off_runs
    windows = np.zeros(len(flight), dtype=bool)
    if constant_bias:
        knots = np.array([float(np.mean(flight.t))])
    else:
        wins = _tare_windows(off_runs, rate)
        knots = np.array([float(np.mean(flight.t[a:b])) for a, b in wins])
        for a, b in wins:
            windows[a:b] = True
    return _Tare(off=off, windows=windows, knots=knots, constant=constant_bias)


def _group_columns(vehicle: Vehicle) -> dict[str, dict[str, FloatArray]]:
    """Per group, the (6, N) maps of :func:`wrench_maps` restricted to its rotors."""
    thrust, axis_torque = wrench_maps(vehicle)
    out: dict[str, dict[str, FloatArray]] = {}
    for g in vehicle.groups:
        mask = np.zeros(vehicle.n_rotors)
        mask[vehicle.group_index(g)] = 1.0
        out[g] = {"thrust": thrust * mask, "axis": axis_torque * mask}
    return out


@dataclass(frozen=True)
class StandDesign:
    design: Design
    keys: list[str]
    units: list[str]
    hold: BoolArray     # per row
    on: BoolArray       # per row: motors running (False for tare rows)
    model_channels: tuple[int, ...]


def _keys(groups: Sequence[str], kind: Kind) -> list[str]:
    """The propulsion parameters of a model, group by group."""
    per_group = {"speed": ("k_t", "k_q"), "speed_accel": ("k_t", "k_q", "i_r"),
                 "current": ("k_t", "k_q0", "k_q1")}[kind]
    return [f"propulsion.{g}.{k}" for g in groups for k in per_group]


def _design(logs: Sequence[StandLog], vehicle: Vehicle, groups: Sequence[str],
            kind: Kind) -> StandDesign:
    """The stacked design of one model over all logs: propulsion columns, then tare knots."""
    cols = _group_columns(vehicle)
    keys = _keys(groups, kind)
    units = [PROPULSION_UNITS[k.rsplit(".", 1)[1]] for k in keys]
    fixed = [g for g in vehicle.groups if g not in groups]
    model_channels = tuple(
        c for c in range(6)
        if any(np.any(cols[g]["thrust"][c] != 0) or np.any(cols[g]["axis"][c] != 0)
               for g in groups)
    )
    names = list(keys)
    offsets = {}
    for lg in logs:
        offsets[lg.index] = len(names)
        names += [f"tare[{lg.index}].{ch}@{kt:.3f}s" for ch in CHANNELS for kt in lg.knots]
    parts = []
    ons = []
    for lg in logs:
        sel = lg.rows
        nn = int(np.count_nonzero(sel))
        if nn == 0:
            continue
        X = np.zeros((nn, 6, len(names)))
        nv = np.zeros((nn, 6, len(names)))
        X[:, :, :len(keys)] = _prop_columns(lg, sel, cols, groups, kind)
        nv[:, :, :len(keys)] = _prop_noise(lg, sel, cols, groups, kind)
        y = _less_fixed(lg, sel, cols, vehicle, fixed, kind)
        k = lg.knots.size
        b0 = offsets[lg.index]
        for c in range(6):
            X[:, c, b0 + c * k: b0 + (c + 1) * k] = lg.phi[sel]
        idx = np.flatnonzero(sel)
        parts.append((Design.from_blocks(
            X, y, sample=lg.sample0 + idx, time=lg.t[sel], log=lg.index, channels=CHANNELS,
            names=names, noise=nv, keep_channels=[True] * 6), lg.hold[sel]))
        ons.append(np.repeat(lg.use[sel], 6))
    if not any(np.any(lg.use) for lg in logs):
        raise DataError("stand: no usable samples with the motors running in any log")
    design, hold = stack_logs(parts)
    return StandDesign(design, keys, units, hold, np.concatenate(ons), model_channels)


def _prop_columns(lg: StandLog, rows: BoolArray, cols: dict[str, dict[str, FloatArray]],
                  groups: Sequence[str], kind: str) -> FloatArray:
    """(n, 6, p) propulsion regressors of one log (no tare columns)."""
    out = []
    w2 = lg.w2[rows]
    for g in groups:
        th, ax = cols[g]["thrust"], cols[g]["axis"]
        out.append(w2 @ th.T)
        if kind == "current":
            assert lg.cur is not None and lg.cur2 is not None
            out += [lg.cur[rows] @ ax.T, lg.cur2[rows] @ ax.T]
        else:
            out.append(w2 @ ax.T)
            if kind == "speed_accel":
                out.append(lg.wdot[rows] @ ax.T)
    return np.stack(out, axis=2)


def _prop_noise(lg: StandLog, rows: BoolArray, cols: dict[str, dict[str, FloatArray]],
                groups: Sequence[str], kind: str) -> FloatArray:
    """(n, 6, p) noise variances the regressors of :func:`_prop_columns` carry."""
    n = int(np.count_nonzero(rows))
    out = []
    nv_w2 = lg.nv_w2[rows]
    for g in groups:
        th, ax = cols[g]["thrust"], cols[g]["axis"]
        out.append(nv_w2 @ (th**2).T)
        if kind == "current":
            assert lg.nv_cur is not None and lg.nv_cur2 is not None
            out += [np.broadcast_to(ax**2 @ lg.nv_cur, (n, 6)), lg.nv_cur2[rows] @ (ax**2).T]
        else:
            out.append(nv_w2 @ (ax**2).T)
            if kind == "speed_accel":
                out.append(np.broadcast_to(ax**2 @ lg.nv_wdot, (n, 6)))
    return np.stack(out, axis=2)


def _less_fixed(lg: StandLog, rows: BoolArray, cols: dict[str, dict[str, FloatArray]],
               vehicle: Vehicle, fixed: Sequence[str], kind: str) -> FloatArray:
    """(n, 6) the measurement less the propulsion wrench of the groups kept at their vehicle
    values (subtracted as known)."""
    y = lg.y[rows].copy()
    w2 = lg.w2[rows]
    for g in fixed:
        pg = vehicle.propulsion[g]
        if pg.k_t is None or (kind != "current" and pg.k_q is None):
            raise DataError(
                f"stand: group {g} is excluded from the fit but has no k_t/k_q in the "
                "vehicle file to subtract its wrench"
            )
        y -= pg.k_t * (w2 @ cols[g]["thrust"].T)
        if kind == "current":
            if pg.k_q0 is None:
                raise DataError(f"stand: group {g} is excluded but has no k_q0")
            assert lg.cur is not None and lg.cur2 is not None
            y -= pg.k_q0 * (lg.cur[rows] @ cols[g]["axis"].T)
            y -= (pg.k_q1 or 0.0) * (lg.cur2[rows] @ cols[g]["axis"].T)
        else:
            assert pg.k_q is not None
            y -= pg.k_q * (w2 @ cols[g]["axis"].T)
            if kind == "speed_accel" and pg.i_r is not None:
                y -= pg.i_r * (lg.wdot[rows] @ cols[g]["axis"].T)
    return y


def _quick_cost(logs: Sequence[StandLog], vehicle: Vehicle, groups: Sequence[str],
                kind: str) -> float:
    """Weighted residual sum of squares of a plain least-squares fit (for the delay search).

    The tare columns act on one channel of one log each, so they are projected out
    (Frisch–Waugh–Lovell) instead of being solved for.
    """
    cols = _group_columns(vehicle)
    a = b = None
    yy = 0.0
    for lg in logs:
        rows = lg.rows & ~lg.hold
        if not np.any(rows):
            continue
        q, _ = np.linalg.qr(lg.phi[rows])
        X = _prop_columns(lg, rows, cols, groups, kind)
        y = lg.y[rows]
        for c in range(6):
            xc = X[:, c, :]
            if not np.any(xc != 0):
                continue
            yc = y[:, c] - q @ (q.T @ y[:, c])
            xc = xc - q @ (q.T @ xc)
            var = float(np.var(yc))
            w = 1.0 / var if var > 0 else 1.0
            a = w * (xc.T @ xc) + (0.0 if a is None else a)
            b = w * (xc.T @ yc) + (0.0 if b is None else b)
            yy += w * float(yc @ yc)
    if a is None or b is None:
        return math.inf
    scale = np.sqrt(np.clip(np.diag(a), 1e-300, None))
    coef = np.linalg.lstsq(a / np.outer(scale, scale), b / scale, rcond=1e-12)[0]
    return float(yy - (b / scale) @ coef)


def _estimate_delay(logs: Sequence[StandLog], vehicle: Vehicle, groups: Sequence[str],
                    kind: Kind, max_delay: float, speed_delay: float | None = None) -> float:
    """The telemetry delay (s) that minimises the residuals of one model (:func:`search_delay`).

    For the speed models it is the delay of the rotor speeds; for the current model, with the
    speed delay held at ``speed_delay``, that of the motor currents.
    """
    def cost(delay: float) -> float:
        for lg in logs:
            if kind == "current":
                lg.set_delay(speed_delay or 0.0, delay)
            else:
                lg.set_delay(delay)
        return _quick_cost(logs, vehicle, groups, kind)

    return search_delay(cost, max_delay, min(lg.flight.dt for lg in logs))


def _apply_delays(logs: Sequence[StandLog], vehicle: Vehicle, groups: Sequence[str], kind: Kind,
                  o: StandOptions) -> list[str]:
    """Give every log the speed and current delays (given, or estimated on the main model and
    the current model); returns the warnings."""
    estimate_speed = o.delay_s is None and logs[0].speed_source == "measured"
    estimate_current = o.delay_s is None and all(lg.cur is not None for lg in logs)
    if o.delay_s is not None:
        delay = float(o.delay_s)
    elif estimate_speed:
        delay = _estimate_delay(logs, vehicle, groups, kind, o.max_delay_s)
    else:
        delay = 0.0
    cdelay = delay
    if estimate_current:
        cdelay = _estimate_delay(logs, vehicle, groups, "current", o.max_delay_s, delay)
    for lg in logs:
        lg.set_delay(delay, cdelay)
    dt = min(lg.flight.dt for lg in logs)
    warnings = []
    for name, d, searched in (("rotor-speed", delay, estimate_speed),
                              ("motor-current", cdelay, estimate_current)):
        if searched and o.max_delay_s > 0 and at_search_limit(d, o.max_delay_s, dt):
            warnings.append(f"stand: the {name} delay estimate ({d * 1e3:.1f} ms) is at the "
                            "edge of the search range; check the time stamps of the streams")
    return warnings


_DESCRIPTIONS = {
    "speed": "−w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + k_Q,g Σ ω_i² [0; δ_i n_i] − bias(t)",
    "speed_accel": "−w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + k_Q,g Σ ω_i² [0; δ_i n_i] "
                   "+ I_r,g Σ ω̇_i [0; δ_i n_i] − bias(t)   (eqs. 5-7)",
    "current": "−w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + Σ_g Σ_i (K_q0,g + K_q1,g |i_i|) "
               "i_i [0; δ_i n_i] − bias(t)   (eq. 8, odd in i for braking)",
}
_CONTEXTS = {"speed": "stand: speed model", "speed_accel": "stand: speed+acceleration model",
             "current": "stand: motor-current model (8)"}


def identify_stand(
    flights: Sequence[Flight],
    vehicle: Vehicle,
    options: StandOptions | None = None,
    formats: Sequence[str] | None = None,
) -> ModeResult:
    """Identify k_T, k_Q, I_r (→ C_T, C_Q) and K_q0, K_q1 per rotor group from F/T-stand logs.

    Args:
        flights: aligned stand logs (streams ``ft_wrench`` and ``rotor_speed`` or
            ``actuator_command``; ``rotor_current`` for the motor model).
        vehicle: the geometry (rotor positions, axes, spins, groups, diameters) and the
            F/T sensor pose (already applied by the reader to ``ft_wrench``).
        options: see :class:`StandOptions`.
        formats: reader format of each log, for the provenance record.

    Returns:
        The ModeResult (parameters, fits, report tables ``wrench``, ``yaw_models`` and one
        per fit).

    Raises:
        StreamMissing: a log without F/T data or rotor speeds.
        DataError: all-NaN currents, no usable samples.
        IdentificationError: a rank-deficient design.
    """
    o = options or StandOptions()
    _check_options(o)
    check_logs(flights, "stand")
    groups = _fit_groups(vehicle, o.groups)
    logs = [_prepare(fl, vehicle, o, i, s0)
            for i, (fl, s0) in enumerate(zip(flights, sample_offsets(flights), strict=True))]
    warnings = _log_warnings(logs, vehicle)
    with_ir = _with_rotor_inertia(o, logs, warnings)
    main_kind: Kind = "speed_accel" if with_ir else "speed"
    warnings += _apply_delays(logs, vehicle, groups, main_kind, o)
    kinds: list[Kind] = ["speed_accel", "speed"] if with_ir else ["speed"]
    if all(lg.cur is not None for lg in logs):
        kinds.append("current")
    elif any(lg.cur is not None for lg in logs):
        warnings.append("stand: only some logs have motor currents; K_q0/K_q1 not identified")
    params: list[ParameterEstimate] = []
    fits: list[FitRecord] = []
    frames: dict[str, pd.DataFrame] = {}
    results: dict[str, tuple[LinearFit, StandDesign]] = {}
    for kind in kinds:
        fit, st, record, ests = _fit_model(logs, vehicle, groups, kind, o)
        results[kind] = (fit, st)
        fits.append(record)
        warnings.extend(fit.warnings)
        frames[f"fit_{kind}"] = fit_table(logs, st, fit)
        if kind in (main_kind, "current"):
            params.extend(ests)
    params.extend(nondimensional(params, vehicle))
    warnings += _estimate_warnings(params)
    main_fit, main_st = results[main_kind]
    frames["wrench"] = wrench_table(logs, vehicle, main_fit, main_st)
    frames["yaw_models"] = yaw_table(logs, vehicle, results)
    return ModeResult(mode="stand", parameters=tuple(params), fits=tuple(fits),
                      data=data_used(logs, formats, "stand"), frames=frames,
                      warnings=tuple(dict.fromkeys(warnings)))


def _fit_groups(vehicle: Vehicle, groups: tuple[str, ...] | None) -> list[str]:
    """The groups to fit (default every group); ConfigError naming an unknown one."""
    out = list(groups) if groups is not None else list(vehicle.groups)
    unknown = [g for g in out if g not in vehicle.propulsion]
    if unknown:
        raise ConfigError(f"`group`: expected one of {', '.join(vehicle.groups)}, got "
                          f"{', '.join(unknown)}", param="group")
    return out


def _log_warnings(logs: Sequence[StandLog], vehicle: Vehicle) -> list[str]:
    """What each log lacks: a motors-off segment, measured rotor speeds."""
    out = []
    for lg in logs:
        if lg.constant_bias:
            out.append(f"{lg.flight.path}: no motors-off segment: the sensor bias is fitted as "
                       "a constant per axis (slow drift cannot be followed)")
        if lg.speed_source == "commanded":
            out.append(f"{lg.flight.path}: no measured rotor speeds: commanded speeds through "
                       f"the motor lag (τ = {vehicle.motor_time_constant} s) are used")
    return out


def _with_rotor_inertia(o: StandOptions, logs: Sequence[StandLog], warnings: list[str]) -> bool:
    """Whether I_r is fitted (``rotor_inertia``; ``auto``: when the logs excite it)."""
    if o.rotor_inertia != "auto":
        return o.rotor_inertia == "on"
    if _excited_accel(logs):
        return True
    warnings.append("stand: the rotor speeds barely change, so I_r is not identified (set "
                    "`rotor_inertia` on to force it)")
    return False


def _excited_accel(logs: Sequence[StandLog]) -> bool:
    """Whether the rotor accelerations are large enough to identify I_r."""
    vals = [lg.wdot[lg.use & ~lg.hold].ravel() for lg in logs]
    speeds = [lg.speed[lg.use & ~lg.hold].ravel() for lg in logs]
    v = np.concatenate(vals) if vals else np.zeros(0)
    if v.size == 0:
        return False
    # RMS rotor acceleration above a tenth of the running speed per second
    return float(np.sqrt(np.mean(v**2))) > 0.1 * float(np.median(np.abs(np.concatenate(speeds))))


def _fit_model(logs: Sequence[StandLog], vehicle: Vehicle, groups: Sequence[str], kind: Kind,
               o: StandOptions) -> tuple[LinearFit, StandDesign, FitRecord,
                                         list[ParameterEstimate]]:
    """Fit one propulsion model with the sensor bias; its record and estimates (the current
    model's k_T, a nuisance there, is not reported)."""
    st = _design(logs, vehicle, groups, kind)
    in_model = np.isin(st.design.channel, st.model_channels)
    # qualities on the channels the propulsion model explains, with the motors running
    v = fit_validated(st.design, st.hold, loss=o.loss, context=_CONTEXTS[kind],
                      primary=len(st.keys), scored=st.on & in_model)
    name = f"stand.{kind}"
    shown = [k for k in st.keys if not (kind == "current" and k.endswith(".k_t"))]
    lg0 = logs[0]
    tare = ("constant bias fitted per axis" if all(lg.constant_bias for lg in logs) else
            "bias knots at the start and end of every motors-off segment, fitted jointly "
            "and interpolated linearly")
    record = fit_record(
        name, _DESCRIPTIONS[kind], shown, v, f"fit_{kind}", cutoff_hz=lg0.cutoff,
        decimation=lg0.step, speeds=lg0.speed_source, tare=tare,
        errors_in_variables="bias-compensated for the measured-speed/current noise",
        speed_delay_s=round(lg0.delay, 6),
        **({"current_delay_s": round(lg0.current_delay, 6)} if kind == "current" else {}),
        delays="estimated" if o.delay_s is None else "given",
        tare_parameters=len(v.fit.names) - len(st.keys))
    priors = [getattr(vehicle.propulsion[k.split(".")[1]], k.split(".")[2], None)
              for k in st.keys]
    ests = estimates_from_fit(v.fit, name, st.keys, st.units,
                              [None if p is None else float(p) for p in priors])
    return v.fit, st, record, [e for e in ests if e.key in shown]


def _estimate_warnings(params: Sequence[ParameterEstimate]) -> list[str]:
    """Non-physical and poorly excited coefficients."""
    out = []
    for p in params:
        if p.key.endswith((".k_t", ".k_q")) and p.value <= 0:
            out.append(f"stand: {p.key} came out non-positive ({p.value:.3g}); check the "
                       "rotor spins and the F/T sensor pose in the vehicle file")
        if p.key.endswith(".i_r") and p.value <= 0:
            out.append(f"stand: {p.key} came out non-positive ({p.value:.3g}): the data do "
                       "not resolve the rotor inertia")
        elif p.key.endswith((".k_t", ".k_q", ".i_r")) and p.relative_error > 0.2:
            out.append(f"stand: {p.key} is poorly excited (relative standard error "
                       f"{p.relative_error:.0%})")
    return out
