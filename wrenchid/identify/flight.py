"""``flight`` mode: inertia and CoG from free flight, mass or k_T from the thrust balance,
body and rotor drag (:mod:`wrenchid.identify.flight_drag`).

Rotational dynamics, eq. (2) with ``m_e ≈ 0`` in free flight, is linear in the inertia 𝓘 and the
CoG offset r_g once the control torque m is known from the rotor speeds through the identified
propulsion model (eqs. (5)-(7)):

    𝓘 ω̇ + ω × (𝓘 ω) + 𝓜 S(v) r_g = m(ω_rotors, ω̇_rotors),     v = g Rᵀ e3

(``m_g = 𝓜 g r_g × Rᵀe3 = −𝓜 S(v) r_g``). 𝓘 is diagonal (3 unknowns) or full symmetric (6);
ω̇ comes from the zero-phase smoothing derivative of the gyro. With ``cog_torque=
"accelerometer"`` the vector v is the measured specific force with its sign reversed, the
exact rigid-body torque of the CoG offset under any acceleration (the paper's ``g Rᵀe3`` holds
in quasi-static flight); in that form the CoG height is not observable in free flight, because
the specific force stays along the thrust axis.

The translational balance in the body frame, ``𝓜 a = Σ k_T ω² n`` with the accelerometer's
specific force a, gives k_T when the mass is known (or the mass when k_T is known).

Ground contact (rotors idling, or height within 10 cm of the ground level seen while idling)
and rotor saturation (within 2 % of ``speed_max``/``speed_min``, or normalised commands at 0
or 1) are excluded, with margins.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.align import Flight
from wrenchid.errors import ConfigError, DataError
from wrenchid.estimate.propulsion import has_commands_only
from wrenchid.frames import GRAVITY
from wrenchid.identify.commands import identify_command_flight
from wrenchid.identify.flight_drag import fit_drag
from wrenchid.identify.inputs import rotor_inputs
from wrenchid.identify.prepare import (
    Telemetry,
    at_search_limit,
    check_choice,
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
from wrenchid.identify.regression import Design, LinearFit, RankDeficient
from wrenchid.identify.result import (
    FitRecord,
    ModeResult,
    ParameterEstimate,
    estimates_from_fit,
    nondimensional,
)
from wrenchid.identify.signals import (
    chosen_cutoff,
    contiguous_holdout,
    derivative,
    dilate,
    fill_invalid,
    lowpass,
    noise_gain,
    noise_std,
    telemetry_smoothing,
    upsampling_factor,
)
from wrenchid.identify.validate import (
    Validated,
    channel_table,
    fit_record,
    fit_validated,
    stack_logs,
)
from wrenchid.vehicle import Vehicle

__all__ = ["COG_KEYS", "INERTIA_KEYS", "FlightOptions", "identify_flight"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IndexArray = NDArray[np.intp]

INERTIA_KEYS = ("inertia.xx", "inertia.yy", "inertia.zz", "inertia.xy", "inertia.xz",
                "inertia.yz")
COG_KEYS = ("cog.x", "cog.y", "cog.z")
_TORQUE = ("mx", "my", "mz")
_ACCEL = ("ax", "ay", "az")
_INERTIA_INDEX = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2),
                  "yz": (1, 2)}


@dataclass(frozen=True)
class FlightOptions:
    """Options of the flight identification.

    Attributes:
        holdout: fraction of each log's free-flight time, at its end, kept for validation.
        cutoff_hz: zero-phase low-pass applied to both sides (default ``min(10 Hz, 0.2 ×
            rate)``).
        loss: ``linear``, ``huber``, ``cauchy`` or ``tukey``.
        inertia: ``diagonal`` or ``full`` (symmetric, 6 unknowns).
        cog: whether to fit the CoG offset r_g.
        hover: ``auto`` (fit k_T of groups without one), ``k_t`` (always refit k_T), ``mass``
            (fit the mass with the vehicle's k_T) or ``none``.
        cog_torque: ``gravity`` (eq. (2): 𝓜 g r_g × Rᵀe3) or ``accelerometer`` (−𝓜 r_g × a).
        delay_s: delay of the rotor-speed telemetry behind the IMU (s), for every log; None
            estimates it per log (the shift within ±``max_delay_s`` that best fits eq. (2)).
        max_delay_s: search range of the delay estimate (s).
        drag: whether to fit the body drag D and the rotor drag k_d from the translational
            balance (logs with a velocity or position; :mod:`wrenchid.identify.flight_drag`).
    """

    holdout: float = 0.3
    cutoff_hz: float | None = None
    loss: str = "linear"
    inertia: Literal["diagonal", "full"] = "diagonal"
    cog: bool = True
    hover: Literal["auto", "k_t", "mass", "none"] = "auto"
    cog_torque: Literal["gravity", "accelerometer"] = "gravity"
    delay_s: float | None = None
    max_delay_s: float = 0.04
    drag: bool = True


@dataclass
class _Log:
    """One flight log on its decimated grid, ready for the regressions."""

    index: int
    flight: Flight
    t: FloatArray
    acc: FloatArray        # (n, 3) filtered specific force
    omdot: FloatArray      # (n, 3) the derivative of the filtered gyro
    gyro: FloatArray       # (n, 3, q) regressors of ω × (𝓘 ω)
    v: FloatArray          # (n, 3) g Rᵀe3 (or −a), filtered
    use: BoolArray
    hold: BoolArray
    sample0: int
    excluded: dict[str, int]
    nv_omdot: FloatArray   # (3,) noise variance of the ω̇ regressors
    tilt_rms_deg: float
    cutoff: float
    speed_source: str
    telemetry: Telemetry   # the filtered rotor signals w, w2, wdot (N columns)
    speed: FloatArray = field(init=False)   # (n, N) at the delay applied
    w2: FloatArray = field(init=False)      # (n, N) filtered ω²
    wdot: FloatArray = field(init=False)    # (n, N) rotor accelerations
    delay: float = 0.0      # rotor-speed delay applied (s)
    delay_note: str = "estimated"  # how the delay was obtained

    def __post_init__(self) -> None:
        self.set_delay(0.0)

    def set_delay(self, delay: float) -> None:
        """Read the filtered rotor signals as if the speeds were stamped ``delay`` s earlier
        (:meth:`Telemetry.at`). An ESC sample that is the mean over its period also sits half a
        period behind its stamp; the delay found includes that."""
        tel = self.telemetry
        self.speed, self.w2, self.wdot = (tel.at(k, delay) for k in ("w", "w2", "wdot"))
        self.delay = delay


def _check(o: FlightOptions) -> None:
    check_holdout(o.holdout)
    check_choice("inertia", o.inertia, ("diagonal", "full"))
    check_choice("hover", o.hover, ("auto", "k_t", "mass", "none"))
    check_choice("cog_torque", o.cog_torque, ("gravity", "accelerometer"))
    if not (math.isfinite(o.max_delay_s) and 0.0 <= o.max_delay_s <= 1.0):
        raise ConfigError(f"flight: `max_delay_s`: expected 0 to 1 s, got {o.max_delay_s}",
                          param="max_delay_s")
    if o.delay_s is not None and not (math.isfinite(o.delay_s) and abs(o.delay_s) <= 1.0):
        raise ConfigError(f"flight: `delay_s`: expected -1 to 1 s, got {o.delay_s}",
                          param="delay_s")


def _prepare(flight: Flight, vehicle: Vehicle, o: FlightOptions, index: int,
             sample0: int) -> _Log:
    where = str(flight.path or "log")
    flight.require(("imu", "attitude"),
                   "flight identification (gyro, accelerometer and attitude)")
    rot = rotor_inputs(flight, vehicle, "flight identification", n_rotors=vehicle.n_rotors)
    n = len(flight)
    rate = flight.rate_hz
    cutoff = chosen_cutoff(o.cutoff_hz, rate, 10.0, where)
    imu = np.asarray(flight.data["imu"], dtype=float)
    scr = screen(flight, ["imu", "attitude", rot.stream], rot.glitch, (imu,))
    bad = scr.bad
    excluded = dict(scr.excluded)
    speed = fill_invalid(rot.speed, bad)
    imu = fill_invalid(np.where(np.isfinite(imu), imu, 0.0), bad)
    down = flight.rotation[:, 2, :]  # Rᵀ e3 in the body frame
    acc, omdot, v, gyro = _imu_side(imu, down, o, rate, cutoff, flight.dt)
    rotor = smoothed_speeds(speed, rate, cutoff, flight.dt)
    # rotor telemetry slower than the IMU is a mean over its period, interpolated between its
    # samples: the gyro and accelerometer sides get the same smoothing (both sides of each
    # equation filtered alike, as everywhere here)
    period = upsampling_factor(speed[~bad]) if rot.source == "measured" and np.any(~bad) else 1
    if period > 1:
        acc, omdot, v, gyro = (telemetry_smoothing(x, period) for x in (acc, omdot, v, gyro))
    ground, sat = _not_free(flight, vehicle, speed, bad)
    excluded["ground_or_idle"] = int(np.count_nonzero(ground))
    excluded["saturated"] = int(np.count_nonzero(sat & ~ground))
    # the filter's edge transients plus the reach of the rotor-speed delay (searched or given)
    reach = max(o.max_delay_s, abs(o.delay_s or 0.0))
    edge = edge_samples(rate, cutoff) + math.ceil(reach * rate) + 1 + 2 * period
    use = ~clear_of(bad, edge) & ~ground & ~sat
    hold = contiguous_holdout(flight.t, use, o.holdout)
    # gyro noise → noise in the ω̇ regressors (errors in variables)
    up = upsampling_factor(imu[use, 3:6]) if np.any(use) else 1
    sig = noise_std(imu[:, 3:6], use, up)
    nv_omdot = sig**2 * noise_gain(rate, cutoff, up, differentiate=True)
    tilt = np.degrees(np.arccos(np.clip(down[use, 2], -1.0, 1.0))) if np.any(use) else \
        np.zeros(1)
    _, sel = decimation(n, rate, cutoff)
    return _Log(
        index=index, flight=flight, t=flight.t[sel], acc=acc[sel], omdot=omdot[sel],
        gyro=gyro[sel], v=v[sel], use=use[sel], hold=hold[sel], sample0=sample0,
        excluded=excluded, nv_omdot=nv_omdot, tilt_rms_deg=float(np.sqrt(np.mean(tilt**2))),
        cutoff=cutoff, speed_source=rot.source, telemetry=Telemetry(flight.t, sel, rotor),
    )


def _imu_side(imu: FloatArray, down: FloatArray, o: FlightOptions, rate: float, cutoff: float,
              dt: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The filtered specific force a, ω̇, the CoG-torque vector v (g Rᵀe3, or −a) and the
    gyroscopic regressors of ω × (𝓘 ω), formed at the full rate."""
    acc = lowpass(imu[:, :3], rate, cutoff)
    om = lowpass(imu[:, 3:6], rate, cutoff)
    omdot = derivative(om, dt)
    v = lowpass(GRAVITY * down, rate, cutoff) if o.cog_torque == "gravity" else -acc
    gyro = np.einsum("nij,njk->nik", _skew_rows(om), _inertia_block(om, o.inertia == "full"))
    return acc, omdot, v, gyro


def _not_free(flight: Flight, vehicle: Vehicle, speed: FloatArray,
              bad: BoolArray) -> tuple[BoolArray, BoolArray]:
    """(ground or idling, saturated) samples, each with its margin."""
    rate = flight.rate_hz
    kts = [vehicle.propulsion[r.group].k_t for r in vehicle.rotors]
    if all(k is not None for k in kts):
        thrust = (speed**2 * np.array(kts, dtype=float)) @ (-vehicle.axes[:, 2])
        ratio = thrust / (vehicle.mass * GRAVITY)
    else:
        s2 = np.sum(speed**2, axis=1)
        ratio = s2 / max(float(np.median(s2[~bad])) if np.any(~bad) else 1.0, 1e-12)
    idle = ratio < 0.3
    ground = idle.copy()
    if flight.has("position"):
        h = -np.asarray(flight.data["position"][:, 2], dtype=float)
        idle_ok = idle & ~bad & np.isfinite(h)
        if np.count_nonzero(idle_ok) >= int(0.5 * rate):
            level = float(np.median(h[idle_ok]))
            ground |= np.isfinite(h) & (h < level + 0.10)
    ground = dilate(ground, round(0.5 * rate))
    sat = np.zeros(len(flight), dtype=bool)
    for i, r in enumerate(vehicle.rotors):
        g = vehicle.propulsion[r.group]
        if g.speed_max is not None:
            sat |= speed[:, i] >= 0.98 * g.speed_max
        if g.speed_min is not None:
            sat |= (speed[:, i] <= 1.02 * g.speed_min) & ~idle
    if flight.has("actuator_command"):
        src = flight.sources.get("actuator_command")
        if src is not None and src.unit in ("1", ""):
            u = np.asarray(flight.data["actuator_command"], dtype=float)
            sat |= np.any((u >= 0.995) | (u <= 0.005), axis=1) & ~idle
    return ground, dilate(sat, max(round(0.1 * rate), 1))


def _rotational_regressors(lg: _Log, idx: IndexArray, full: bool, cog: bool,
                           mass: float) -> FloatArray:
    """(n, 3, q) regressors of eq. (2) at samples ``idx``: 𝓘 ω̇ + ω × (𝓘 ω) [+ 𝓜 S(v) r_g]."""
    # ω × (𝓘 ω) = S(ω) 𝓘 ω, formed at the full rate (and smoothed with the telemetry)
    blk: FloatArray = _inertia_block(lg.omdot[idx], full) + lg.gyro[idx]
    v = lg.v[idx]
    if not cog:
        return blk
    out: FloatArray = np.concatenate([blk, mass * _skew_rows(v)], axis=2)
    return out


def _thrust_regressors(lg: _Log, idx: IndexArray, vehicle: Vehicle) -> FloatArray:
    """(n, 3, G) regressors of the thrust balance in k_T per group: Σ_{i∈g} ω_i² n_i."""
    return np.stack([lg.w2[idx][:, vehicle.group_index(g)] @ vehicle.axes[vehicle.group_index(g)]
                     for g in vehicle.groups], axis=-1)


def _quick_k_t(lg: _Log, idx: IndexArray, vehicle: Vehicle) -> FloatArray:
    """(N,) per-rotor k_T of the thrust balance 𝓜 a = Σ k_T ω² n at the stamps as logged, for a
    vehicle file without k_T (a plain fit on the channels the thrust reaches)."""
    X = _thrust_regressors(lg, idx, vehicle)
    y = vehicle.mass * lg.acc[idx]
    rows = [c for c in range(3) if np.any(X[:, c, :] != 0)]
    coef = np.linalg.lstsq(X[:, rows, :].reshape(-1, X.shape[2]), y[:, rows].reshape(-1),
                           rcond=None)[0]
    by_group = dict(zip(vehicle.groups, coef, strict=True))
    return np.array([by_group[r.group] for r in vehicle.rotors])


def _estimate_delay(lg: _Log, vehicle: Vehicle, o: FlightOptions
                    ) -> tuple[float | None, dict[str, float]]:
    """The rotor-speed telemetry delay (s) of one log that best explains its fitted samples.

    The cost is the weighted residual of a plain least-squares fit of eq. (2) (each torque
    channel weighted by the inverse variance of its measured torque, as the reported fit and
    the stand mode weight theirs), with the vehicle's k_T or, without one, the thrust balance's
    at the logged stamps. Returns ``(delay, r2)`` with ``r2`` the per-channel R² of that fit at
    zero delay; where some channel's is below 0.5 (or there is no fitted sample) the model
    explains too little for its residual to tell the timing, and the delay is None.
    """
    idx = np.flatnonzero(lg.use & ~lg.hold)
    lg.set_delay(0.0)
    kts = [vehicle.propulsion[r.group].k_t for r in vehicle.rotors]
    kt = (np.array(kts, dtype=float) if all(k is not None for k in kts)
          else _quick_k_t(lg, idx, vehicle))
    channels = [c for c in range(3)
                if c < 2 or all(vehicle.propulsion[g].k_q is not None for g in vehicle.groups)]
    X = _rotational_regressors(lg, idx, o.inertia == "full", o.cog, vehicle.mass)

    def fit(delay: float) -> tuple[float, dict[str, float]]:
        lg.set_delay(delay)
        y = _control_torque(vehicle, kt, lg.w2[idx], lg.wdot[idx])
        used = [c for c in channels if np.any(X[:, c, :] != 0) and float(np.var(y[:, c])) > 0]
        w = np.array([1.0 / np.sqrt(float(np.var(y[:, c]))) for c in used])
        A = (X[:, used, :] * w[None, :, None]).reshape(-1, X.shape[2])
        b = (y[:, used] * w[None, :]).reshape(-1)
        scale = np.linalg.norm(A, axis=0)
        coef = np.linalg.lstsq(A / np.where(scale > 0, scale, 1.0), b, rcond=None)[0]
        coef = coef / np.where(scale > 0, scale, 1.0)
        res = y[:, used] - np.einsum("ncq,q->nc", X[:, used, :], coef)
        ss = np.sum((y[:, used] - y[:, used].mean(axis=0)) ** 2, axis=0)
        r2 = {_TORQUE[c]: float(1.0 - np.sum(res[:, j] ** 2) / ss[j])
              for j, c in enumerate(used)}
        return float(np.sum((res * w[None, :]) ** 2)), r2

    if idx.size == 0:
        return None, {}
    _, r2 = fit(0.0)
    if not r2 or min(r2.values()) < 0.5:
        return None, r2
    return search_delay(lambda d: fit(d)[0], o.max_delay_s, lg.flight.dt), r2


def _apply_delays(logs: Sequence[_Log], vehicle: Vehicle, o: FlightOptions) -> list[str]:
    """Give every log its rotor-speed delay (given, estimated, or none for commanded speeds);
    returns the warnings. The logs come prepared at zero delay; the search leaves its last
    trial applied, so every log gets its delay set here."""
    warnings = []
    for lg in logs:
        if o.delay_s is not None:
            lg.set_delay(float(o.delay_s))
            lg.delay_note = "given"
            continue
        if lg.speed_source != "measured":
            lg.delay_note = "not estimated (commanded speeds)"
            continue
        if o.max_delay_s == 0.0:
            lg.delay_note = "not estimated (max_delay_s = 0)"
            continue
        delay, r2 = _estimate_delay(lg, vehicle, o)
        lg.set_delay(delay or 0.0)
        if delay is None:
            lg.delay_note = "not estimated (eq. 2 explains too little of the torque)"
            shown = ", ".join(f"{k} {v:.2f}" for k, v in r2.items()) or "no fitted samples"
            warnings.append(f"{lg.flight.path}: the rotor-speed delay is not estimated: eq. (2) "
                            f"explains too little of the torque at zero delay (R² {shown}); the "
                            "stamps are taken as they are")
        elif at_search_limit(delay, o.max_delay_s, lg.flight.dt):
            warnings.append(f"{lg.flight.path}: the rotor-speed delay estimate reached the ±"
                            f"{o.max_delay_s * 1e3:g} ms search limit ({delay * 1e3:.1f} ms); "
                            "the rotor speeds and the IMU may not share a clock")
    for lg in logs:
        if lg.speed_source == "commanded":
            warnings.append(f"{lg.flight.path}: no measured rotor speeds: commanded speeds "
                            "through the motor lag are used")
    return warnings


def _inertia_block(x: FloatArray, full: bool) -> FloatArray:
    """(n, 3, q) with ``𝓘 x = block @ θ_I`` (θ_I = xx, yy, zz[, xy, xz, yz])."""
    n = x.shape[0]
    q = 6 if full else 3
    out = np.zeros((n, 3, q))
    out[:, 0, 0] = x[:, 0]
    out[:, 1, 1] = x[:, 1]
    out[:, 2, 2] = x[:, 2]
    if full:
        out[:, 0, 3] = x[:, 1]
        out[:, 1, 3] = x[:, 0]
        out[:, 0, 4] = x[:, 2]
        out[:, 2, 4] = x[:, 0]
        out[:, 1, 5] = x[:, 2]
        out[:, 2, 5] = x[:, 1]
    return out


def _skew_rows(v: FloatArray) -> FloatArray:
    """(n, 3, 3) skew matrices S(v) with S(v) b = v × b."""
    s = np.zeros((v.shape[0], 3, 3))
    s[:, 0, 1] = -v[:, 2]
    s[:, 0, 2] = v[:, 1]
    s[:, 1, 0] = v[:, 2]
    s[:, 1, 2] = -v[:, 0]
    s[:, 2, 0] = -v[:, 1]
    s[:, 2, 1] = v[:, 0]
    return s


def _control_torque(vehicle: Vehicle, kt: FloatArray, w2: FloatArray,
                    wdot: FloatArray) -> FloatArray:
    """(n, 3) m = Σ k_T ω² r×n + Σ δ (k_Q ω² + I_r ω̇) n about the body origin, eqs. (5)-(7)."""
    n, r, s = vehicle.axes, vehicle.positions, vehicle.spins
    kq = np.array([vehicle.propulsion[rr.group].k_q or 0.0 for rr in vehicle.rotors])
    ir = vehicle.i_r
    out: FloatArray = (w2 * kt) @ np.cross(r, n) + ((w2 * kq + wdot * ir) * s) @ n
    return out


def _sensitivities(vehicle: Vehicle, w2: FloatArray, wdot: FloatArray,
                   keys: Sequence[str]) -> FloatArray:
    """(n, 3, q) derivatives of the control torque with respect to k_T, k_Q, I_r per group."""
    n_ax, r, s = vehicle.axes, vehicle.positions, vehicle.spins
    arm = np.cross(r, n_ax)
    spin_axis = s[:, None] * n_ax
    out = np.zeros((w2.shape[0], 3, len(keys)))
    for j, key in enumerate(keys):
        _, g, k = key.split(".")
        gi = vehicle.group_index(g)
        if k == "k_t":
            out[:, :, j] = w2[:, gi] @ arm[gi]
        elif k == "k_q":
            out[:, :, j] = w2[:, gi] @ spin_axis[gi]
        else:
            out[:, :, j] = wdot[:, gi] @ spin_axis[gi]
    return out


def identify_flight(
    flights: Sequence[Flight],
    vehicle: Vehicle,
    options: FlightOptions | None = None,
    formats: Sequence[str] | None = None,
    upstream: Mapping[str, float] | None = None,
) -> ModeResult:
    """Identify inertia and CoG (and k_T or the mass) from free-flight logs.

    Args:
        flights: aligned flight logs with ``imu``, ``attitude`` and ``rotor_speed`` (or
            ``actuator_command`` in rad/s with the motor time constant). Logs with normalised
            or PWM motor commands only go to
            :func:`~wrenchid.identify.commands.identify_command_flight` (thrust_max, the
            thrust curve, the rotor effectiveness).
        vehicle: mass, geometry and the propulsion model (k_T, k_Q, I_r; k_T may be missing,
            it is then identified from the thrust balance).
        options: see :class:`FlightOptions`.
        formats: reader format of each log, for the provenance record.
        upstream: standard errors of propulsion coefficients identified earlier (keys
            ``propulsion.<group>.<k_t|k_q|i_r>``); their uncertainty is propagated into the
            inertia and CoG (taken as independent).

    Raises:
        StreamMissing: no IMU, attitude or rotor speeds.
        DataError, IdentificationError: no free-flight samples, a rank-deficient design.
    """
    o = options or FlightOptions()
    _check(o)
    check_logs(flights, "flight")
    if any(has_commands_only(fl) for fl in flights):
        # no rotor speeds: thrust_max, the thrust curve and the rotor effectiveness instead
        return identify_command_flight(flights, vehicle, holdout=o.holdout,
                                       cutoff_hz=o.cutoff_hz, loss=o.loss, formats=formats)
    logs = [_prepare(fl, vehicle, o, i, s0)
            for i, (fl, s0) in enumerate(zip(flights, sample_offsets(flights), strict=True))]
    if not any(np.any(lg.use) for lg in logs):
        raise DataError("flight: no free-flight samples (every sample is on the ground, idling, "
                        "saturated or invalid)")
    warnings = _apply_delays(logs, vehicle, o)
    thrust = _thrust_balance(logs, vehicle, o, _hover_fit(vehicle, o))
    rot = _rotational(logs, vehicle, o, thrust, upstream)
    drag, drag_fit, drag_warnings = (fit_drag(logs, vehicle, thrust.kt_rotor, thrust.mass, o.loss,
                                              logs[0].cutoff) if o.drag else ([], None, []))
    fits = [f for f in (thrust.record, drag_fit, rot.record) if f is not None]
    frames = {f.frame: fr for f, fr in ((thrust.record, thrust.frame), (rot.record, rot.frame))
              if f is not None and f.frame is not None and fr is not None}
    return ModeResult(mode="flight", parameters=tuple(thrust.params + rot.params + drag),
                      fits=tuple(fits), data=data_used(logs, formats, "flight"), frames=frames,
                      warnings=tuple(dict.fromkeys(warnings + thrust.warnings + rot.warnings
                                                   + drag_warnings)))


def _delay_method(logs: Sequence[_Log]) -> dict[str, object]:
    """The method entries of the rotor-speed delays: the delay of each log and how it came."""
    return {"speed_delay_s": [round(lg.delay, 6) for lg in logs],
            "delays": [lg.delay_note for lg in logs]}


def _hover_fit(vehicle: Vehicle, o: FlightOptions) -> str:
    """What the thrust balance identifies: ``k_t``, ``mass`` or ``none``."""
    missing_kt = [g for g in vehicle.groups if vehicle.propulsion[g].k_t is None]
    hover = o.hover
    if hover == "auto":
        hover = "k_t" if missing_kt else "none"
    if hover == "mass" and missing_kt:
        raise DataError(f"flight: `hover` mass needs k_t of every group; "
                        f"{', '.join(missing_kt)} has none", param="hover")
    if hover == "none" and missing_kt:
        raise DataError(f"flight: the control torque needs k_t of every group; "
                        f"{', '.join(missing_kt)} has none (set `hover` k_t to fit it)",
                        param="hover")
    return hover


@dataclass
class _Stage:
    """What one regression of the flight mode gives."""

    params: list[ParameterEstimate]
    record: FitRecord | None
    frame: pd.DataFrame | None
    warnings: list[str]


@dataclass
class _Thrust(_Stage):
    """The thrust balance, and the propulsion the rotational fit builds its torques from."""

    kt_rotor: FloatArray = field(default_factory=lambda: np.zeros(0))
    mass: float = 0.0
    kt_cov: FloatArray | None = None  # covariance of the groups' k_T when fitted here


def _thrust_balance(logs: Sequence[_Log], vehicle: Vehicle, o: FlightOptions,
                    hover: str) -> _Thrust:
    """Fit ``𝓜 a = Σ k_T ω² n`` for the groups' k_T (``hover`` k_t) or 1/𝓜 (mass)."""
    kt_rotor = np.array([vehicle.propulsion[r.group].k_t or 0.0 for r in vehicle.rotors])
    if hover not in ("k_t", "mass"):
        return _Thrust([], None, None, [], kt_rotor=kt_rotor, mass=vehicle.mass)
    keys = ([f"propulsion.{g}.k_t" for g in vehicle.groups] if hover == "k_t"
            else ["mass_inverse"])
    parts = []
    for lg in logs:
        idx = np.flatnonzero(lg.use)
        if idx.size == 0:
            continue
        if hover == "k_t":
            X = _thrust_regressors(lg, idx, vehicle)
            y = vehicle.mass * lg.acc[idx]
        else:
            X = ((lg.w2[idx] * kt_rotor) @ vehicle.axes)[:, :, None]
            y = lg.acc[idx]
        parts.append((Design.from_blocks(X, y, sample=lg.sample0 + idx, time=lg.t[idx],
                                         log=lg.index, channels=_ACCEL, names=keys),
                      lg.hold[idx]))
    design, hold = stack_logs(parts)
    v = fit_validated(design, hold, loss=o.loss,
                      context="flight: thrust balance 𝓜 a = Σ k_T ω² n")
    name = "flight.thrust"
    out = _Thrust([], None, _frame(design, hold, v.fit, logs), list(v.fit.warnings),
                  kt_rotor=kt_rotor, mass=vehicle.mass)
    if hover == "k_t":
        ests = estimates_from_fit(v.fit, name, keys, ["N/(rad/s)²"] * len(keys),
                                  [vehicle.propulsion[g].k_t for g in vehicle.groups])
        out.params = ests + nondimensional(ests, vehicle)
        out.kt_rotor = np.array([v.fit.value(f"propulsion.{r.group}.k_t")
                                 for r in vehicle.rotors])
        out.kt_cov = v.fit.cov
        desc = "𝓜 a = Σ_g k_T,g Σ_{i∈g} ω_i² n_i   (eq. 1 in the body frame, f_e ≈ 0)"
    else:
        out.params = [_mass_estimate(v.fit, name, vehicle.mass)]
        out.mass = out.params[0].value
        desc = "a = (1/𝓜) Σ k_T ω² n   (eq. 1 in the body frame, f_e ≈ 0)"
    out.record = fit_record(name, desc, keys if hover == "k_t" else ("mass",), v, "fit_thrust",
                            cutoff_hz=logs[0].cutoff, **_delay_method(logs))
    return out


def _mass_estimate(fit: LinearFit, name: str, prior: float) -> ParameterEstimate:
    """The mass from the fitted 1/𝓜 (its interval the image of 1/𝓜's)."""
    inv = float(fit.theta[0])
    if inv <= 0:
        raise DataError("flight: the thrust balance gives a non-positive 1/𝓜; check the "
                        "rotor axes and the accelerometer frame")
    lo, hi = fit.interval(0.95)
    se = float(fit.se[0])
    return ParameterEstimate(
        key="mass", value=1.0 / inv, std_error=se / inv**2,
        ci95=(1.0 / float(hi[0]) if hi[0] > 0 else math.inf,
              1.0 / float(lo[0]) if lo[0] > 0 else math.inf),
        unit="kg", fit=name, std_error_naive=float(fit.se_naive[0]) / inv**2, prior=prior)


def _upstream_variance(vehicle: Vehicle, thrust: _Thrust,
                       upstream: Mapping[str, float] | None) -> tuple[list[str], FloatArray]:
    """The propulsion coefficients the torques are built from (k_T, k_Q, I_r per group) and
    the covariance of their estimates: the earlier modes' variances, the thrust balance's
    covariance of the k_T it fitted."""
    keys = [f"propulsion.{g}.{k}" for g in vehicle.groups for k in ("k_t", "k_q", "i_r")]
    var = np.zeros((len(keys), len(keys)))
    for j, k in enumerate(keys):
        if upstream is not None and k in upstream:
            var[j, j] = float(upstream[k]) ** 2
    if thrust.kt_cov is not None:
        kt_idx = [keys.index(f"propulsion.{g}.k_t") for g in vehicle.groups]
        var[np.ix_(kt_idx, kt_idx)] = thrust.kt_cov
    return keys, var


_ROTATIONAL = ("𝓘 ω̇ + ω × (𝓘 ω) + 𝓜 S(v) r_g = Σ k_T ω² r_i×n_i + Σ δ_i (k_Q ω² + I_r ω̇) "
               "n_i,  v = g Rᵀe3   (eq. 2, m_e ≈ 0)")


def _rotational(logs: Sequence[_Log], vehicle: Vehicle, o: FlightOptions, thrust: _Thrust,
                upstream: Mapping[str, float] | None) -> _Stage:
    """Fit eq. (2) for the inertia (and the CoG) with the propulsion of ``thrust``."""
    full = o.inertia == "full"
    q = 6 if full else 3
    keys = list(INERTIA_KEYS[:q]) + (list(COG_KEYS) if o.cog else [])
    warnings: list[str] = []
    no_kq = [g for g in vehicle.groups if vehicle.propulsion[g].k_q is None]
    if no_kq:
        warnings.append(f"flight: group(s) {', '.join(no_kq)} have no k_q, so the yaw torque is "
                        "unknown; the yaw row is left out and I_zz rests on the gyroscopic "
                        "coupling alone")
    up_keys, up_var = _upstream_variance(vehicle, thrust, upstream)
    parts = []
    for lg in logs:
        idx = np.flatnonzero(lg.use)
        if idx.size == 0:
            continue
        X = _rotational_regressors(lg, idx, full, o.cog, thrust.mass)
        nv = np.zeros_like(X)
        nv[:, :, :q] = _inertia_block(np.tile(lg.nv_omdot, (idx.size, 1)), full)
        y = _control_torque(vehicle, thrust.kt_rotor, lg.w2[idx], lg.wdot[idx])
        sens = _sensitivities(vehicle, lg.w2[idx], lg.wdot[idx], up_keys)
        parts.append((Design.from_blocks(X, y, sample=lg.sample0 + idx, time=lg.t[idx],
                                         log=lg.index, channels=_TORQUE, names=keys,
                                         keep_channels=[True, True, not no_kq], noise=nv,
                                         upstream=sens), lg.hold[idx]))
    design, hold = stack_logs(parts)
    priors = {k: float(vehicle.inertia[_INERTIA_INDEX[k.split(".")[1]]]) for k in keys[:q]}
    priors.update({k: float(c) for k, c in zip(COG_KEYS, vehicle.cog, strict=True)}
                  if o.cog else {})
    v, design = _fit_excited(design, hold, priors, o.loss, up_var, warnings)
    warnings.extend(v.fit.warnings)
    fitted = list(design.names)
    units = ["kg·m²" if k.startswith("inertia.") else "m" for k in fitted]
    ests = estimates_from_fit(v.fit, "flight.inertia", fitted, units,
                              [priors[k] for k in fitted])
    warnings += _excitation_warnings(ests, vehicle, v, o, logs)
    ests = _unless_unexplained(ests, v)
    record = fit_record(
        "flight.inertia", _ROTATIONAL, fitted, v, "fit_inertia", cutoff_hz=logs[0].cutoff,
        inertia=o.inertia, cog_torque=o.cog_torque,
        propagated=[k for j, k in enumerate(up_keys) if up_var[j, j] > 0],
        errors_in_variables="bias-compensated for the gyro noise in ω̇", **_delay_method(logs),
        tilt_rms_deg=round(max(lg.tilt_rms_deg for lg in logs), 2))
    return _Stage(ests, record, _frame(design, hold, v.fit, logs), warnings)


def _fit_excited(design: Design, hold: BoolArray, priors: Mapping[str, float], loss: str,
                 up_var: FloatArray, warnings: list[str]) -> tuple[Validated, Design]:
    """Fit eq. (2); a parameter the flights do not excite (rank-deficient design) is dropped
    and keeps its vehicle value (its prior's torque moved to the measured side), with a
    warning, until the rest can be fitted. Returns the validated fit and its design."""
    while True:
        try:
            return fit_validated(design, hold, loss=loss,
                                 context="flight: rotational dynamics (eq. 2)",
                                 upstream_cov=up_var if np.any(up_var > 0) else None), design
        except RankDeficient as err:
            drop = [n for n in err.parameters if n in design.names]
            if not drop or len(drop) >= len(design.names):
                raise
            worst = drop[0]
            j = design.names.index(worst)
            warnings.append(f"flight: {worst} is not excited by these flights; it keeps the "
                            f"vehicle file's value {priors[worst]:.4g}")
            kept_cols = [i for i in range(len(design.names)) if i != j]
            design = replace(design.columns(kept_cols),
                             y=design.y - design.X[:, j] * priors[worst])


def _excitation_warnings(ests: Sequence[ParameterEstimate], vehicle: Vehicle, v: Validated,
                         o: FlightOptions, logs: Sequence[_Log]) -> list[str]:
    """Warnings for weakly excited estimates and for a rotational model that explains little
    of the measured torque."""
    out = []
    for e in ests:
        if e.key.startswith("inertia.") and e.key[-2] == e.key[-1]:
            if e.relative_error > 0.1:
                out.append(f"flight: {e.key} is poorly excited (relative standard error "
                           f"{e.relative_error:.0%}); fly larger angular accelerations "
                           "about that axis")
        elif e.key.startswith("inertia."):
            if e.std_error > 0.05 * float(np.max(np.diag(vehicle.inertia))):
                out.append(f"flight: {e.key} is poorly excited (standard error "
                           f"{e.std_error:.2g} kg·m²)")
        elif e.std_error > 1e-3:
            out.append(f"flight: {e.key} is poorly excited (standard error "
                       f"{e.std_error * 1e3:.2g} mm)")
    poor = _unexplained(v)
    if poor:
        out.append(
            "flight: the rotational model explains little of the measured torque ("
            + ", ".join(f"R² {k} {r:.2f}" for k, r in poor.items())
            + "); the inertia and CoG estimates rest on a model that does not fit these logs "
            "(rotor order or spin directions, rotor-speed timing, or k_Q may be wrong), so "
            "they are not written: the vehicle file keeps its prior")
    if o.cog and max(lg.tilt_rms_deg for lg in logs) < 2.0:
        out.append("flight: the vehicle hardly tilts (RMS tilt below 2°), so cog.z is not "
                   "excited")
    return out




def _frame(design: Design, hold: BoolArray, fit: LinearFit, logs: Sequence[_Log]) -> pd.DataFrame:
    """Wide report table: per channel measured, predicted and residual, plus rotor speeds."""
    table, n = channel_table(design, design.y, design.X @ fit.theta, {"held_out": hold})
    speeds = np.vstack([lg.speed[np.flatnonzero(lg.use)] for lg in logs if np.any(lg.use)])
    if speeds.shape[0] == n:
        for j in range(speeds.shape[1]):
            table[f"w{j}"] = speeds[:, j]
    return pd.DataFrame(table)


UNEXPLAINED_R2 = 0.5
"""Below this R² of the rotational fit on some torque channel eq. (2) does not describe the
logs: its inertia and CoG are reported, not written."""


def _unexplained(v: Validated) -> dict[str, float]:
    """The torque channels whose fitted R² is not above :data:`UNEXPLAINED_R2`."""
    return {k: r for k, r in v.fitted.r2.items() if not r > UNEXPLAINED_R2}


def _unless_unexplained(ests: list[ParameterEstimate], v: Validated) -> list[ParameterEstimate]:
    """The estimates of eq. (2), marked not to be written (with the reason) when the model
    explains less than :data:`UNEXPLAINED_R2` of the torque on some channel: the data do not
    determine what a model that does not fit them says."""
    poor = _unexplained(v)
    if not poor:
        return ests
    shown = ", ".join(f"{k} {r:.2f}" for k, r in poor.items())
    note = (f"not determined by these logs (the rotational model does not fit them: R² "
            f"{shown}); the prior is kept")
    return [replace(e, applied=False, note=note) for e in ests]
