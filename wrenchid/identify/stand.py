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
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.align import Flight
from wrenchid.errors import ConfigError, DataError, StreamMissing
from wrenchid.identify.inputs import rotor_inputs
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
    at_native_samples,
    best_shift,
    chosen_cutoff,
    contiguous_holdout,
    derivative,
    dilate,
    fill_invalid,
    lowpass,
    noise_gain,
    noise_std,
    runs,
    upsampling_factor,
)
from wrenchid.vehicle import Vehicle, k_q_to_c_q, k_t_to_c_t

__all__ = ["StandOptions", "identify_stand"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

CHANNELS = ("fx", "fy", "fz", "mx", "my", "mz")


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


@dataclass
class _Log:
    """One stand log on its decimated grid, ready for the regressions."""

    index: int
    flight: Flight
    t: FloatArray            # (n,) time (s)
    y: FloatArray            # (n, 6) −w_FT, filtered (= τ − bias)
    phi: FloatArray          # (n, K) filtered bias basis (hat functions at the tare knots)
    knots: FloatArray        # (K,) knot times (s)
    w2: FloatArray           # (n, N) filtered ω²
    wdot: FloatArray         # (n, N) derivative of filtered ω
    speed: FloatArray        # (n, N) filtered ω (for reports)
    cur: FloatArray | None   # (n, N) filtered i
    cur2: FloatArray | None  # (n, N) filtered i·|i| (eq. (8) and its odd extension)
    cmd_wrench: FloatArray | None  # (n, 6) commanded control wrench, filtered
    on: BoolArray            # (n,) usable samples with the motors running
    tare: BoolArray          # (n,) usable motors-off samples that fix the bias knots
    hold: BoolArray          # (n,) held-out block (motors running)
    sample0: int
    constant_bias: bool
    excluded: dict[str, int]
    speed_source: str
    cutoff: float
    step: int
    nv_wdot: FloatArray      # (N,) noise variance each ω̇ regressor carries
    nv_w2: FloatArray        # (n, N) noise variance of each ω² regressor
    nv_cur: FloatArray | None   # (N,) noise variance of each i regressor
    nv_cur2: FloatArray | None  # (n, N) noise variance of each i·|i| regressor
    full: dict[str, FloatArray]  # full-rate filtered ESC signals, for the telemetry delay
    sel: NDArray[np.intp]    # decimation indices into the full grid
    sig_w: FloatArray        # (N,) speed noise (rad/s)
    sig_c: FloatArray | None  # (N,) current noise (A)
    gains: tuple[float, float, float]  # noise gains: ω (LP), ω̇ (D∘LP), i (LP)
    delay: float = 0.0       # rotor-speed telemetry delay applied (s)
    current_delay: float = 0.0  # motor-current telemetry delay applied (s)

    def set_delay(self, speed: float, current: float | None = None) -> None:
        """Resample the ESC signals as if stamped ``speed`` (``current``) s earlier.

        Telemetry that is logged late by δ shows at time t what happened at t − δ, so the
        value that belongs to t is the logged one at t + δ. Currents use their own delay
        (default: the speeds').
        """
        t_full = self.flight.t

        def at(x: FloatArray, delay: float) -> FloatArray:
            if delay == 0.0:
                return x[self.sel]
            ts = t_full[self.sel] + delay
            out = np.empty((ts.size, x.shape[1]))
            for j in range(x.shape[1]):
                out[:, j] = np.interp(ts, t_full, x[:, j])
            return out

        cdelay = speed if current is None else current
        self.delay = speed
        self.current_delay = cdelay
        self.w2 = at(self.full["w2"], speed)
        self.wdot = at(self.full["wdot"], speed)
        self.speed = at(self.full["w"], speed)
        g_lp, _, g_c = self.gains
        self.nv_w2 = 4.0 * self.speed**2 * self.sig_w**2 * g_lp
        if "cur" in self.full and self.sig_c is not None:
            self.cur = at(self.full["cur"], cdelay)
            self.cur2 = at(self.full["cur2"], cdelay)
            self.nv_cur2 = 4.0 * self.cur**2 * self.sig_c**2 * g_c

    @property
    def rows(self) -> BoolArray:
        """Samples that enter the regression."""
        return self.on | self.tare


def _check_options(o: StandOptions) -> None:
    if not 0.0 <= o.holdout < 0.9:
        raise ConfigError(f"--holdout: expected a fraction in [0, 0.9), got {o.holdout}")
    if o.rotor_inertia not in ("auto", "on", "off"):
        raise ConfigError(f"rotor_inertia: expected auto, on or off, got {o.rotor_inertia!r}")
    if o.tare not in ("auto", "segments", "fit"):
        raise ConfigError(f"tare: expected auto, segments or fit, got {o.tare!r}")
    if o.cutoff_hz is not None and o.cutoff_hz <= 0:
        raise ConfigError(f"--cutoff: expected a positive frequency (Hz), got {o.cutoff_hz}")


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
             sample0: int) -> _Log:
    where = str(flight.path or "log")
    if not flight.has("ft_wrench"):
        have = ", ".join(sorted(flight.data)) or "none"
        raise StreamMissing(
            f"{where}: stand identification needs the force-torque sensor wrench (stream "
            f"ft_wrench, e.g. geometry_msgs/WrenchStamped), which the log does not provide "
            f"(streams present: {have}); name it with --topic ft_wrench=TOPIC, or use --mode "
            "rotor-stand for a single-rotor thrust stand"
        )
    n_rot = vehicle.n_rotors
    rot = rotor_inputs(flight, vehicle, "stand identification", n_rotors=n_rot)
    ft_raw = np.asarray(flight.ft_wrench, dtype=float)
    if ft_raw.shape[1] != 6:
        raise DataError(f"{where}: ft_wrench: expected 6 columns, got {ft_raw.shape[1]}")
    n = len(flight)
    rate = flight.rate_hz
    dt = flight.dt
    cutoff = chosen_cutoff(o.cutoff_hz, rate, 15.0, where)
    streams = ["ft_wrench", rot.stream]
    cur_raw: FloatArray | None = None
    if flight.has("rotor_current"):
        cur_raw = np.asarray(flight.rotor_current, dtype=float)
        if cur_raw.shape[1] != n_rot:
            raise DataError(
                f"{where}: rotor_current: expected {n_rot} rotors (vehicle file), got "
                f"{cur_raw.shape[1]} columns"
            )
        if not np.any(np.isfinite(cur_raw)):
            raise DataError(
                f"{where}: rotor_current: every current sample is NaN; cannot fit K_q0/K_q1 of "
                "eq. (8) (fix the current topic with --topic rotor_current=TOPIC[:field], or "
                "drop the stream)"
            )
        streams.append("rotor_current")
    valid = flight.valid_all(streams)
    valid &= np.all(np.isfinite(ft_raw), axis=1)
    if cur_raw is not None:
        valid &= np.all(np.isfinite(cur_raw), axis=1)
    glitch = rot.glitch
    bad = ~valid | glitch
    excluded = {"invalid": int(np.count_nonzero(~valid)), "glitch": int(np.count_nonzero(glitch))}

    speed = fill_invalid(rot.speed, bad)
    ft = fill_invalid(np.where(np.isfinite(ft_raw), ft_raw, 0.0), bad)

    # motors off: every rotor well below the typical running speed
    fastest = speed.max(axis=1)
    typical = float(np.percentile(fastest[~bad], 95)) if np.any(~bad) else 0.0
    if typical <= 0:
        raise DataError(f"{where}: {rot.stream}: the rotors never turn; nothing to identify")
    off = fastest < o.off_fraction * typical
    margin = max(round(0.25 * rate), 2)
    if vehicle.motor_time_constant is not None:
        margin = max(margin, round(5 * vehicle.motor_time_constant * rate))
    off_core = off & ~dilate(~off, margin) & ~bad
    off_runs = [(a, b) for a, b in runs(off_core) if b - a >= max(10, int(0.2 * rate))]
    if o.tare == "segments" and not off_runs:
        raise DataError(
            f"{where}: tare: expected a motors-off segment (every rotor below "
            f"{o.off_fraction:.0%} of the running speed for at least 0.2 s) to remove the "
            "sensor bias, got none; use --tare fit to fit a constant bias instead"
        )
    constant_bias = o.tare == "fit" or not off_runs
    tare_mask = np.zeros(n, dtype=bool)
    if constant_bias:
        knots = np.array([float(np.mean(flight.t))])
    else:
        wins = _tare_windows(off_runs, rate)
        knots = np.array([float(np.mean(flight.t[a:b])) for a, b in wins])
        for a, b in wins:
            tare_mask[a:b] = True
    phi = lowpass(_hat_basis(flight.t, knots), rate, cutoff)

    y = lowpass(-ft, rate, cutoff)
    w_f = lowpass(speed, rate, cutoff)
    w2 = lowpass(speed**2, rate, cutoff)
    wdot = derivative(w_f, dt)
    # measurement noise the regressors inherit (errors in variables, see regression.py)
    running = ~off & ~bad
    up_w = upsampling_factor(speed[running]) if rot.source == "measured" else 1
    sig_w = noise_std(speed, running, up_w) if rot.source == "measured" else \
        np.zeros(n_rot)
    g_lp = noise_gain(rate, cutoff, up_w)
    nv_wdot = sig_w**2 * noise_gain(rate, cutoff, up_w, differentiate=True)
    nv_w2 = 4.0 * w_f**2 * sig_w**2 * g_lp
    cur = cur2 = None
    nv_cur = nv_cur2 = None
    sig_c = None
    gc = 0.0
    if cur_raw is not None:
        c = fill_invalid(np.where(np.isfinite(cur_raw), cur_raw, 0.0), bad)
        cur = lowpass(c, rate, cutoff)
        cur2 = lowpass(at_native_samples(c, lambda v: v * np.abs(v)), rate, cutoff)
        up_c = upsampling_factor(c[running])
        sig_c = noise_std(c, running, up_c)
        gc = noise_gain(rate, cutoff, up_c)
        nv_cur = sig_c**2 * gc
        nv_cur2 = 4.0 * cur**2 * sig_c**2 * gc
    cmd = None
    if flight.has("wrench_command") and flight.data["wrench_command"].shape[1] == 6:
        cmd = lowpass(fill_invalid(flight.data["wrench_command"], bad), rate, cutoff)

    # the smoothing spreads every bad sample over about 1/cutoff; keep clear of them and the ends
    edge = max(math.ceil(2.0 * rate / cutoff), 2)
    near_bad = dilate(bad, edge)
    near_bad[:edge] = True
    near_bad[-edge:] = True
    on = ~near_bad & ~off
    # motors-off samples are constant, so the filter's end effects do not matter there
    tare_mask &= ~dilate(bad, edge)
    excluded["motors_off"] = int(np.count_nonzero(off & ~tare_mask))
    hold = contiguous_holdout(flight.t, on, o.holdout)

    step = max(1, int(rate // (5.0 * cutoff)))
    sel = np.arange(0, n, step, dtype=np.intp)
    full = {"w": w_f, "w2": w2, "wdot": wdot}
    if cur is not None and cur2 is not None:
        full["cur"], full["cur2"] = cur, cur2
    return _Log(
        index=index, flight=flight, t=flight.t[sel], y=y[sel], phi=phi[sel], knots=knots,
        w2=w2[sel], wdot=wdot[sel], speed=w_f[sel],
        cur=None if cur is None else cur[sel], cur2=None if cur2 is None else cur2[sel],
        cmd_wrench=None if cmd is None else cmd[sel],
        on=on[sel], tare=tare_mask[sel], hold=hold[sel], sample0=sample0,
        constant_bias=constant_bias, excluded=excluded, speed_source=rot.source,
        cutoff=cutoff, step=step, nv_wdot=nv_wdot, nv_w2=nv_w2[sel], nv_cur=nv_cur,
        nv_cur2=None if nv_cur2 is None else nv_cur2[sel], full=full, sel=sel, sig_w=sig_w,
        sig_c=sig_c, gains=(g_lp, float(noise_gain(rate, cutoff, up_w, differentiate=True)), gc),
    )


def _group_columns(vehicle: Vehicle) -> dict[str, dict[str, FloatArray]]:
    """Per group, the (6, N) maps from per-rotor ω² (thrust) and ω² / ω̇ / i (axis torque)."""
    n = vehicle.axes
    r = vehicle.positions
    spins = vehicle.spins
    out: dict[str, dict[str, FloatArray]] = {}
    for g in vehicle.groups:
        idx = vehicle.group_index(g)
        mask = np.zeros(vehicle.n_rotors)
        mask[idx] = 1.0
        thrust = np.vstack([n.T, np.cross(r, n).T]) * mask  # (6, N)
        axis_torque = np.vstack([np.zeros((3, vehicle.n_rotors)), (spins[:, None] * n).T]) * mask
        out[g] = {"thrust": thrust, "axis": axis_torque}
    return out


@dataclass(frozen=True)
class _Stacked:
    design: Design
    keys: list[str]
    units: list[str]
    hold: BoolArray     # per row
    on: BoolArray       # per row: motors running (False for tare rows)
    model_channels: tuple[int, ...]


def _design(
    logs: Sequence[_Log],
    vehicle: Vehicle,
    groups: Sequence[str],
    kind: Literal["speed", "speed_accel", "current"],
) -> _Stacked:
    """The stacked design of one model over all logs: propulsion columns, then tare knots."""
    cols = _group_columns(vehicle)
    keys: list[str] = []
    for g in groups:
        keys.append(f"propulsion.{g}.k_t")
        if kind == "current":
            keys += [f"propulsion.{g}.k_q0", f"propulsion.{g}.k_q1"]
        else:
            keys.append(f"propulsion.{g}.k_q")
            if kind == "speed_accel":
                keys.append(f"propulsion.{g}.i_r")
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
    designs = []
    holds = []
    ons = []
    for lg in logs:
        sel = lg.rows
        nn = int(np.count_nonzero(sel))
        if nn == 0:
            continue
        w2 = lg.w2[sel]
        X = np.zeros((nn, 6, len(names)))
        nv = np.zeros((nn, 6, len(names)))
        nv_w2 = lg.nv_w2[sel]
        y = lg.y[sel].copy()
        j = 0
        for g in groups:
            th, ax = cols[g]["thrust"], cols[g]["axis"]
            X[:, :, j] = w2 @ th.T
            nv[:, :, j] = nv_w2 @ (th**2).T
            j += 1
            if kind == "current":
                assert lg.cur is not None and lg.cur2 is not None
                assert lg.nv_cur is not None and lg.nv_cur2 is not None
                X[:, :, j] = lg.cur[sel] @ ax.T
                nv[:, :, j] = (ax**2 @ lg.nv_cur)[None, :]
                X[:, :, j + 1] = lg.cur2[sel] @ ax.T
                nv[:, :, j + 1] = lg.nv_cur2[sel] @ (ax**2).T
                j += 2
            else:
                X[:, :, j] = w2 @ ax.T
                nv[:, :, j] = nv_w2 @ (ax**2).T
                j += 1
                if kind == "speed_accel":
                    X[:, :, j] = lg.wdot[sel] @ ax.T
                    nv[:, :, j] = (ax**2 @ lg.nv_wdot)[None, :]
                    j += 1
        # groups kept at their vehicle values are subtracted as known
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
                y -= pg.k_q0 * (lg.cur[sel] @ cols[g]["axis"].T)
                y -= (pg.k_q1 or 0.0) * (lg.cur2[sel] @ cols[g]["axis"].T)
            else:
                assert pg.k_q is not None
                y -= pg.k_q * (w2 @ cols[g]["axis"].T)
                if kind == "speed_accel" and pg.i_r is not None:
                    y -= pg.i_r * (lg.wdot[sel] @ cols[g]["axis"].T)
        k = lg.knots.size
        b0 = offsets[lg.index]
        for c in range(6):
            X[:, c, b0 + c * k: b0 + (c + 1) * k] = lg.phi[sel]
        idx = np.flatnonzero(sel)
        d = Design.from_blocks(
            X, y, sample=lg.sample0 + idx, time=lg.t[sel], log=lg.index, channels=CHANNELS,
            names=names, noise=nv, keep_channels=[True] * 6,
        )
        designs.append(d)
        holds.append(np.repeat(lg.hold[sel], 6))
        ons.append(np.repeat(lg.on[sel], 6))
    if not any(np.any(lg.on) for lg in logs):
        raise DataError("stand: no usable samples with the motors running in any log")
    return _Stacked(Design.stack(designs), keys, units, np.concatenate(holds),
                    np.concatenate(ons), model_channels)


def _model_rows(st: _Stacked, rows: BoolArray) -> Design:
    """Rows with the motors running on the channels the propulsion model explains."""
    in_model = np.isin(st.design.channel, st.model_channels)
    return st.design.subset(rows & st.on & in_model)


def _fit(st: _Stacked, loss: str, context: str) -> tuple[LinearFit, Design, Design]:
    """Fit on everything outside the held-out block; qualities on the model channels."""
    fit = fit_linear(st.design.subset(~st.hold), loss=loss, context=context,
                     primary=len(st.keys))
    return fit, _model_rows(st, ~st.hold), _model_rows(st, st.hold)


def _prop_columns(lg: _Log, rows: BoolArray, cols: dict[str, dict[str, FloatArray]],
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


def _quick_cost(logs: Sequence[_Log], vehicle: Vehicle, groups: Sequence[str],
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


def _estimate_delay(logs: Sequence[_Log], vehicle: Vehicle, groups: Sequence[str],
                    kind: Literal["speed", "speed_accel", "current"], max_delay: float,
                    speed_delay: float | None = None) -> float:
    """The telemetry delay (s) that minimises the residuals of one model: grid, golden section.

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

    dt = min(lg.flight.dt for lg in logs)
    return best_shift(cost, max_delay, max(2.0 * dt, max_delay / 10.0), 0.05 * dt)


def _excited_accel(logs: Sequence[_Log]) -> bool:
    """Whether the rotor accelerations are large enough to identify I_r."""
    vals = [lg.wdot[lg.on & ~lg.hold].ravel() for lg in logs]
    speeds = [lg.speed[lg.on & ~lg.hold].ravel() for lg in logs]
    v = np.concatenate(vals) if vals else np.zeros(0)
    if v.size == 0:
        return False
    # RMS rotor acceleration above a tenth of the running speed per second
    return float(np.sqrt(np.mean(v**2))) > 0.1 * float(np.median(np.abs(np.concatenate(speeds))))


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
    if not flights:
        raise ConfigError("stand: expected at least one log, got none")
    groups = list(o.groups) if o.groups is not None else list(vehicle.groups)
    unknown = [g for g in groups if g not in vehicle.propulsion]
    if unknown:
        raise ConfigError(
            f"--group: expected one of {', '.join(vehicle.groups)}, got {', '.join(unknown)}"
        )
    logs: list[_Log] = []
    sample0 = 0
    for i, fl in enumerate(flights):
        lg = _prepare(fl, vehicle, o, i, sample0)
        logs.append(lg)
        sample0 += len(fl) + 10_000
    warnings: list[str] = []
    for lg in logs:
        if lg.constant_bias:
            warnings.append(
                f"{lg.flight.path}: no motors-off segment: the sensor bias is fitted as a "
                "constant per axis (slow drift cannot be followed)"
            )
        if lg.speed_source == "commanded":
            warnings.append(
                f"{lg.flight.path}: no measured rotor speeds: commanded speeds through the "
                f"motor lag (τ = {vehicle.motor_time_constant} s) are used"
            )
    if o.rotor_inertia == "on":
        with_ir = True
    elif o.rotor_inertia == "off":
        with_ir = False
    else:
        with_ir = _excited_accel(logs)
        if not with_ir:
            warnings.append(
                "stand: the rotor speeds barely change, so I_r is not identified (use "
                "--rotor-inertia on to force it)"
            )
    main_kind: Literal["speed", "speed_accel"] = "speed_accel" if with_ir else "speed"
    measured = logs[0].speed_source == "measured"
    if o.delay_s is not None:
        delay = float(o.delay_s)
    elif measured:
        delay = _estimate_delay(logs, vehicle, groups, main_kind, o.max_delay_s)
    else:
        delay = 0.0
    has_current = all(lg.cur is not None for lg in logs)
    cdelay = delay
    if has_current and o.delay_s is None:
        cdelay = _estimate_delay(logs, vehicle, groups, "current", o.max_delay_s, delay)
    for lg in logs:
        lg.set_delay(delay, cdelay)
    for name, d in (("rotor-speed", delay), ("motor-current", cdelay)):
        if o.delay_s is None and abs(d) >= 0.95 * o.max_delay_s:
            warnings.append(f"stand: the {name} delay estimate ({d * 1e3:.1f} ms) is at the "
                            "edge of the search range; check the time stamps of the streams")
    params: list[ParameterEstimate] = []
    fits: list[FitRecord] = []
    frames: dict[str, pd.DataFrame] = {}

    def prior(key: str) -> float | None:
        _, g, k = key.split(".")
        v = getattr(vehicle.propulsion[g], k, None)
        return None if v is None else float(v)

    tare_text = ("constant bias fitted per axis" if all(lg.constant_bias for lg in logs) else
                 "bias knots at the start and end of every motors-off segment, fitted jointly "
                 "and interpolated linearly")
    results: dict[str, tuple[LinearFit, _Stacked]] = {}
    kinds: tuple[Literal["speed", "speed_accel", "current"], ...] = (
        ("speed_accel", "speed") if with_ir else ("speed",))
    if all(lg.cur is not None for lg in logs):
        kinds = (*kinds, "current")
    elif any(lg.cur is not None for lg in logs):
        warnings.append("stand: only some logs have motor currents; K_q0/K_q1 not identified")
    descriptions = {
        "speed": "−w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + k_Q,g Σ ω_i² [0; δ_i n_i] − bias(t)",
        "speed_accel": "−w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + k_Q,g Σ ω_i² [0; δ_i n_i] "
                       "+ I_r,g Σ ω̇_i [0; δ_i n_i] − bias(t)   (eqs. 5-7)",
        "current": "−w_FT = Σ_g k_T,g Σ ω_i² [n_i; r_i×n_i] + Σ_g Σ_i (K_q0,g + K_q1,g |i_i|) "
                   "i_i [0; δ_i n_i] − bias(t)   (eq. 8, odd in i for braking)",
    }
    contexts = {"speed": "stand: speed model", "speed_accel": "stand: speed+acceleration model",
                "current": "stand: motor-current model (8)"}
    for kind in kinds:
        st = _design(logs, vehicle, groups, kind)
        fit, fit_d, hold_d = _fit(st, o.loss, contexts[kind])
        results[kind] = (fit, st)
        name = f"stand.{kind}"
        shown = [k for k in st.keys if not (kind == "current" and k.endswith(".k_t"))]
        fits.append(FitRecord(
            name=name,
            description=descriptions[kind],
            parameters=tuple(shown),
            fit=quality(fit_d, fit.theta, fit.condition_number),
            holdout=quality(hold_d, fit.theta) if hold_d.n_rows else None,
            method=method_record(
                fit, cutoff_hz=logs[0].cutoff, decimation=logs[0].step,
                speeds=logs[0].speed_source, tare=tare_text,
                errors_in_variables="bias-compensated for the measured-speed/current noise",
                speed_delay_s=round(delay, 6),
                **({"current_delay_s": round(cdelay, 6)} if kind == "current" else {}),
                delays="estimated" if o.delay_s is None else "given",
                tare_parameters=len(fit.names) - len(st.keys),
            ),
            frame=f"fit_{kind}",
        ))
        warnings.extend(fit.warnings)
        frames[f"fit_{kind}"] = _fit_frame(logs, st, fit)
        if kind == main_kind or kind == "current":
            ests = estimates_from_fit(fit, name, st.keys, st.units, [prior(k) for k in st.keys])
            params.extend(e for e in ests if e.key in shown)

    # nondimensional coefficients (rev/s convention) from k_T, k_Q through the group diameter
    derived: list[ParameterEstimate] = []
    for p in params:
        _, g, k = p.key.split(".")
        if k not in ("k_t", "k_q"):
            continue
        dia = _group_diameter(vehicle, g)
        if dia is None:
            continue
        rho = vehicle.air_density
        conv = k_t_to_c_t if k == "k_t" else k_q_to_c_q
        factor = conv(1.0, rho, dia)
        prior_c = None if p.prior is None else conv(p.prior, rho, dia)
        derived.append(scaled(p, factor, f"propulsion.{g}.{'c_t' if k == 'k_t' else 'c_q'}",
                              "1", prior_c))
    params.extend(derived)
    for p in params:
        if p.key.endswith((".k_t", ".k_q")) and p.value <= 0:
            warnings.append(f"stand: {p.key} came out non-positive ({p.value:.3g}); check the "
                            "rotor spins and the F/T sensor pose in the vehicle file")
        if p.key.endswith(".i_r") and p.value <= 0:
            warnings.append(f"stand: {p.key} came out non-positive ({p.value:.3g}): the data do "
                            "not resolve the rotor inertia")
        elif p.key.endswith((".k_t", ".k_q", ".i_r")) and p.relative_error > 0.2:
            warnings.append(f"stand: {p.key} is poorly excited (relative standard error "
                            f"{p.relative_error:.0%})")

    main_fit, main_st = results[main_kind]
    frames["wrench"] = _wrench_frame(logs, vehicle, main_fit, main_st)
    frames["yaw_models"] = _yaw_frame(logs, vehicle, results)
    data = []
    for lg, fl in zip(logs, flights, strict=True):
        fmt = formats[lg.index] if formats is not None else ""
        fitted = lg.on & ~lg.hold
        data.append(DataUsed.of_log(fl, fmt, "stand", lg.t, fitted, lg.hold, lg.excluded))
    return ModeResult(mode="stand", parameters=tuple(params), fits=tuple(fits), data=tuple(data),
                      frames=frames, warnings=tuple(dict.fromkeys(warnings)))


def _group_diameter(vehicle: Vehicle, group: str) -> float | None:
    ds = {vehicle.rotors[i].diameter for i in vehicle.group_index(group)}
    if len(ds) != 1:
        return None
    d = next(iter(ds))
    return None if d is None else float(d)


def _tare_part(st: _Stacked, fit: LinearFit) -> FloatArray:
    """Per row, the fitted bias term of the design (the tare columns times their estimates)."""
    k = len(st.keys)
    out: FloatArray = st.design.X[:, k:] @ fit.theta[k:]
    return out


def _fit_frame(logs: Sequence[_Log], st: _Stacked, fit: LinearFit) -> pd.DataFrame:
    """Per regression sample: tared measurement, model and residual per channel (wide table)."""
    d = st.design
    k = len(st.keys)
    tare = _tare_part(st, fit)
    meas_all = d.y - tare
    pred_all = d.X[:, :k] @ fit.theta[:k]
    uniq, first = np.unique(d.sample, return_index=True)
    pos = np.searchsorted(uniq, d.sample)
    table: dict[str, object] = {
        "t": d.time[first], "log": d.log[first], "held_out": st.hold[first],
        "motors_on": st.on[first],
    }
    for c in range(6):
        sel = d.channel == c
        meas = np.full(uniq.size, np.nan)
        prd = np.full(uniq.size, np.nan)
        meas[pos[sel]] = meas_all[sel]
        prd[pos[sel]] = pred_all[sel]
        name = CHANNELS[c]
        table[f"{name}_measured"] = meas
        table[f"{name}_predicted"] = prd
        table[f"{name}_residual"] = meas - prd
    speeds = [lg.speed[lg.rows] for lg in logs if np.any(lg.rows)]
    sp = np.vstack(speeds)
    for j in range(sp.shape[1]):
        table[f"w{j}"] = sp[:, j]
    return pd.DataFrame(table)


def _coef(fit: LinearFit, key: str, vehicle: Vehicle) -> float:
    if key in fit.names:
        return float(fit.theta[list(fit.names).index(key)])
    _, g, k = key.split(".")
    v = getattr(vehicle.propulsion[g], k, None)
    return 0.0 if v is None else float(v)


def _per_rotor(vehicle: Vehicle, fit: LinearFit, k: str) -> FloatArray:
    return np.array([_coef(fit, f"propulsion.{r.group}.{k}", vehicle) for r in vehicle.rotors])


def _bias_curves(lg: _Log, fit: LinearFit) -> FloatArray:
    """(n, 6) the fitted −bias(t) of one log (the tare term of the regression)."""
    out = np.zeros((lg.t.size, 6))
    for c, ch in enumerate(CHANNELS):
        cols = [i for i, nm in enumerate(fit.names) if nm.startswith(f"tare[{lg.index}].{ch}@")]
        if cols:
            out[:, c] = lg.phi @ fit.theta[cols]
    return out


def _maps(vehicle: Vehicle) -> tuple[FloatArray, FloatArray]:
    n, r, s = vehicle.axes, vehicle.positions, vehicle.spins
    return np.vstack([n.T, np.cross(r, n).T]), np.vstack([np.zeros((3, vehicle.n_rotors)),
                                                         (s[:, None] * n).T])


def _wrench_frame(logs: Sequence[_Log], vehicle: Vehicle, fit: LinearFit,
                  st: _Stacked) -> pd.DataFrame:
    """Fig. 14: the external wrench τ_e from the tared sensor against −τ of the model."""
    kt = _per_rotor(vehicle, fit, "k_t")
    kq = _per_rotor(vehicle, fit, "k_q")
    ir = _per_rotor(vehicle, fit, "i_r") if any(k.endswith(".i_r") for k in st.keys) \
        else np.zeros(vehicle.n_rotors)
    thrust_map, axis_map = _maps(vehicle)
    parts = []
    names = ("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")
    for lg in logs:
        model = (lg.w2 * kt) @ thrust_map.T + (lg.w2 * kq + lg.wdot * ir) @ axis_map.T
        tared = lg.y - _bias_curves(lg, fit)  # = τ measured
        d: dict[str, object] = {"t": lg.t, "log": np.full(lg.t.size, lg.index),
                                "motors_on": lg.on, "held_out": lg.hold}
        for j, nm in enumerate(names):
            d[f"{nm}_sensor"] = -tared[:, j]
            d[f"{nm}_model"] = -model[:, j]
            if lg.cmd_wrench is not None:
                d[f"{nm}_command"] = -lg.cmd_wrench[:, j]
        for j in range(lg.speed.shape[1]):
            d[f"w{j}"] = lg.speed[:, j]
        parts.append(pd.DataFrame(d))
    return pd.concat(parts, ignore_index=True)


def _yaw_frame(logs: Sequence[_Log], vehicle: Vehicle,
               results: dict[str, tuple[LinearFit, _Stacked]]) -> pd.DataFrame:
    """Fig. 15: the external yaw torque from the tared sensor and the three propulsion models."""
    thrust_map, axis_map = _maps(vehicle)
    tz, az = thrust_map[5], axis_map[5]
    ref_fit = results["speed_accel" if "speed_accel" in results else "speed"][0]
    parts = []
    for lg in logs:
        tared = lg.y - _bias_curves(lg, ref_fit)
        d: dict[str, object] = {"t": lg.t, "log": np.full(lg.t.size, lg.index),
                                "motors_on": lg.on, "held_out": lg.hold,
                                "me_z_sensor": -tared[:, 5]}
        fit = results["speed"][0]
        kt, kq = _per_rotor(vehicle, fit, "k_t"), _per_rotor(vehicle, fit, "k_q")
        d["me_z_speed"] = -((lg.w2 * kt) @ tz + (lg.w2 * kq) @ az)
        if "speed_accel" in results:
            fit = results["speed_accel"][0]
            kt, kq = _per_rotor(vehicle, fit, "k_t"), _per_rotor(vehicle, fit, "k_q")
            ir = _per_rotor(vehicle, fit, "i_r")
            d["me_z_speed_accel"] = -((lg.w2 * kt) @ tz + (lg.w2 * kq + lg.wdot * ir) @ az)
        if "current" in results and lg.cur is not None and lg.cur2 is not None:
            fit = results["current"][0]
            kt = _per_rotor(vehicle, fit, "k_t")
            k0, k1 = _per_rotor(vehicle, fit, "k_q0"), _per_rotor(vehicle, fit, "k_q1")
            d["me_z_current"] = -((lg.w2 * kt) @ tz + (lg.cur * k0 + lg.cur2 * k1) @ az)
        parts.append(pd.DataFrame(d))
    return pd.concat(parts, ignore_index=True)
