"""``flight`` mode: inertia and CoG from free flight, mass or k_T from the thrust balance.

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
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.align import Flight
from wrenchid.errors import ConfigError, DataError
from wrenchid.frames import GRAVITY
from wrenchid.identify.inputs import rotor_inputs
from wrenchid.identify.regression import Design, LinearFit, RankDeficient, fit_linear, quality
from wrenchid.identify.result import (
    DataUsed,
    FitRecord,
    ModeResult,
    ParameterEstimate,
    estimates_from_fit,
    method_record,
    scaled,
)
from wrenchid.identify.signals import (
    best_shift,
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
from wrenchid.vehicle import Vehicle, k_t_to_c_t

__all__ = ["INERTIA_KEYS", "FlightOptions", "identify_flight"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

INERTIA_KEYS = ("inertia.xx", "inertia.yy", "inertia.zz", "inertia.xy", "inertia.xz",
                "inertia.yz")
COG_KEYS = ("cog.x", "cog.y", "cog.z")
_TORQUE = ("mx", "my", "mz")
_ACCEL = ("ax", "ay", "az")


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


@dataclass
class _Log:
    index: int
    flight: Flight
    t: FloatArray
    acc: FloatArray        # (n, 3) filtered specific force
    omdot: FloatArray      # (n, 3) its derivative
    gyro: FloatArray       # (n, 3, q) regressors of ω × (𝓘 ω)
    v: FloatArray          # (n, 3) g Rᵀe3 (or −a), filtered
    w2: FloatArray         # (n, N) filtered ω²
    wdot: FloatArray       # (n, N) rotor accelerations
    speed: FloatArray      # (n, N)
    use: BoolArray
    hold: BoolArray
    sample0: int
    excluded: dict[str, int]
    nv_omdot: FloatArray   # (3,) noise variance of the ω̇ regressors
    tilt_rms_deg: float
    cutoff: float
    speed_source: str
    full: dict[str, FloatArray]  # full-rate filtered rotor signals w, w2, wdot (N columns)
    sel: NDArray[np.intp]   # the grid samples kept
    delay: float = 0.0      # rotor-speed delay applied (s)
    delay_note: str = "estimated"  # how the delay was obtained

    def set_delay(self, delay: float) -> None:
        """Read the filtered rotor signals as if the speeds were stamped ``delay`` s earlier.

        Telemetry logged late by δ shows at time t what happened at t − δ, so the value that
        belongs to t is the logged one at t + δ. An ESC sample that is the mean over its period
        also sits half a period behind its stamp; the delay found includes that. The low-pass
        and the derivative are linear and time-invariant, so shifting the filtered signals is
        filtering the shifted speeds (away from the ends, which are not fitted).
        """
        t = self.flight.t
        ts = t[self.sel] + delay

        def at(x: FloatArray) -> FloatArray:
            if delay == 0.0:
                return x[self.sel]
            out = np.empty((ts.size, x.shape[1]))
            for j in range(x.shape[1]):
                out[:, j] = np.interp(ts, t, x[:, j])
            return out

        self.speed, self.w2, self.wdot = at(self.full["w"]), at(self.full["w2"]), \
            at(self.full["wdot"])
        self.delay = delay


def _check(o: FlightOptions) -> None:
    if not 0.0 <= o.holdout < 0.9:
        raise ConfigError(f"--holdout: expected a fraction in [0, 0.9), got {o.holdout}")
    if o.inertia not in ("diagonal", "full"):
        raise ConfigError(f"--inertia: expected diagonal or full, got {o.inertia!r}")
    if o.hover not in ("auto", "k_t", "mass", "none"):
        raise ConfigError(f"--hover: expected auto, k_t, mass or none, got {o.hover!r}")
    if o.cog_torque not in ("gravity", "accelerometer"):
        raise ConfigError(f"--cog-torque: expected gravity or accelerometer, got "
                          f"{o.cog_torque!r}")
    if not (math.isfinite(o.max_delay_s) and 0.0 <= o.max_delay_s <= 1.0):
        raise ConfigError(f"flight: max_delay_s: expected 0 to 1 s, got {o.max_delay_s}")
    if o.delay_s is not None and not (math.isfinite(o.delay_s) and abs(o.delay_s) <= 1.0):
        raise ConfigError(f"flight: delay_s: expected -1 to 1 s, got {o.delay_s}")


def _prepare(flight: Flight, vehicle: Vehicle, o: FlightOptions, index: int,
             sample0: int) -> _Log:
    where = str(flight.path or "log")
    flight.require(("imu", "attitude"),
                   "flight identification (gyro, accelerometer and attitude)")
    rot = rotor_inputs(flight, vehicle, "flight identification", n_rotors=vehicle.n_rotors)
    n = len(flight)
    rate = flight.rate_hz
    cutoff = chosen_cutoff(o.cutoff_hz, rate, 10.0, where)
    valid = flight.valid_all(["imu", "attitude", rot.stream])
    imu = np.asarray(flight.data["imu"], dtype=float)
    valid &= np.all(np.isfinite(imu), axis=1)
    bad = ~valid | rot.glitch
    excluded: dict[str, int] = {"invalid": int(np.count_nonzero(~valid)),
                                "glitch": int(np.count_nonzero(rot.glitch & valid))}
    speed = fill_invalid(rot.speed, bad)
    imu = fill_invalid(np.where(np.isfinite(imu), imu, 0.0), bad)
    rot_m = flight.rotation
    down = rot_m[:, 2, :]  # Rᵀ e3 in the body frame
    acc = lowpass(imu[:, :3], rate, cutoff)
    om = lowpass(imu[:, 3:6], rate, cutoff)
    omdot = derivative(om, flight.dt)
    if o.cog_torque == "gravity":
        v = lowpass(GRAVITY * down, rate, cutoff)
    else:
        v = -acc
    w_f = lowpass(speed, rate, cutoff)
    w2 = lowpass(speed**2, rate, cutoff)
    wdot = derivative(w_f, flight.dt)
    gyro = np.einsum("nij,njk->nik", _skew_rows(om), _inertia_block(om, o.inertia == "full"))
    # rotor telemetry slower than the IMU is a mean over its period, interpolated between its
    # samples: the gyro and accelerometer sides get the same smoothing (both sides of each
    # equation filtered alike, as everywhere here)
    period = upsampling_factor(speed[~bad]) if rot.source == "measured" and np.any(~bad) else 1
    if period > 1:
        acc, omdot, v, gyro = (telemetry_smoothing(x, period) for x in (acc, omdot, v, gyro))

    # free flight: not idling, not on the ground, not saturated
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
    excluded["ground_or_idle"] = int(np.count_nonzero(ground))
    sat = np.zeros(n, dtype=bool)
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
    sat = dilate(sat, max(round(0.1 * rate), 1))
    excluded["saturated"] = int(np.count_nonzero(sat & ~ground))
    # the filter's edge transients plus the reach of the rotor-speed delay (searched or given)
    reach = max(o.max_delay_s, abs(o.delay_s or 0.0))
    edge = max(math.ceil(2.0 * rate / cutoff), 2) + math.ceil(reach * rate) + 1 + 2 * period
    near = dilate(bad, edge)
    near[:edge] = True
    near[-edge:] = True
    use = ~near & ~ground & ~sat
    hold = contiguous_holdout(flight.t, use, o.holdout)
    # gyro noise → noise in the ω̇ regressors (errors in variables)
    up = upsampling_factor(imu[use, 3:6]) if np.any(use) else 1
    sig = noise_std(imu[:, 3:6], use, up)
    nv_omdot = sig**2 * noise_gain(rate, cutoff, up, differentiate=True)
    tilt = np.degrees(np.arccos(np.clip(down[use, 2], -1.0, 1.0))) if np.any(use) else \
        np.zeros(1)
    step = max(1, int(rate // (5.0 * cutoff)))
    sel = np.arange(0, n, step, dtype=np.intp)
    return _Log(
        index=index, flight=flight, t=flight.t[sel], acc=acc[sel],
        omdot=omdot[sel], gyro=gyro[sel], v=v[sel], w2=w2[sel], wdot=wdot[sel], speed=w_f[sel],
        use=use[sel],
        hold=hold[sel], sample0=sample0, excluded=excluded, nv_omdot=nv_omdot,
        tilt_rms_deg=float(np.sqrt(np.mean(tilt**2))), cutoff=cutoff, speed_source=rot.source,
        full={"w": w_f, "w2": w2, "wdot": wdot}, sel=sel,
    )


def _rotational_regressors(lg: _Log, idx: NDArray[np.intp], full: bool, cog: bool,
                           mass: float) -> FloatArray:
    """(n, 3, q) regressors of eq. (2) at samples ``idx``: 𝓘 ω̇ + ω × (𝓘 ω) [+ 𝓜 S(v) r_g]."""
    # ω × (𝓘 ω) = S(ω) 𝓘 ω, formed at the full rate (and smoothed with the telemetry)
    blk: FloatArray = _inertia_block(lg.omdot[idx], full) + lg.gyro[idx]
    v = lg.v[idx]
    if not cog:
        return blk
    out: FloatArray = np.concatenate([blk, mass * _skew_rows(v)], axis=2)
    return out


def _thrust_regressors(lg: _Log, idx: NDArray[np.intp], vehicle: Vehicle) -> FloatArray:
    """(n, 3, G) regressors of the thrust balance in k_T per group: Σ_{i∈g} ω_i² n_i."""
    return np.stack([lg.w2[idx][:, vehicle.group_index(g)] @ vehicle.axes[vehicle.group_index(g)]
                     for g in vehicle.groups], axis=-1)


def _quick_k_t(lg: _Log, idx: NDArray[np.intp], vehicle: Vehicle) -> FloatArray:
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
    dt = lg.flight.dt
    delay = best_shift(lambda d: fit(d)[0], o.max_delay_s, max(2.0 * dt, o.max_delay_s / 10.0),
                       0.05 * dt)
    return delay, r2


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
            ``actuator_command`` in rad/s with the motor time constant).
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
    if not flights:
        raise ConfigError("flight: expected at least one log, got none")
    logs = []
    sample0 = 0
    for i, fl in enumerate(flights):
        logs.append(_prepare(fl, vehicle, o, i, sample0))
        sample0 += len(fl) + 10_000
    if not any(np.any(lg.use) for lg in logs):
        raise DataError("flight: no free-flight samples (every sample is on the ground, idling, "
                        "saturated or invalid)")
    warnings: list[str] = []
    params: list[ParameterEstimate] = []
    fits: list[FitRecord] = []
    frames: dict[str, pd.DataFrame] = {}
    for lg in logs:
        # the logs come prepared at zero delay; the search leaves its last trial applied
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
        elif abs(delay) >= o.max_delay_s - 0.05 * lg.flight.dt:
            warnings.append(f"{lg.flight.path}: the rotor-speed delay estimate reached the ±"
                            f"{o.max_delay_s * 1e3:g} ms search limit ({delay * 1e3:.1f} ms); "
                            "the rotor speeds and the IMU may not share a clock")
    delays = [round(lg.delay, 6) for lg in logs]
    delay_notes = [lg.delay_note for lg in logs]
    for lg in logs:
        if lg.speed_source == "commanded":
            warnings.append(f"{lg.flight.path}: no measured rotor speeds: commanded speeds "
                            "through the motor lag are used")
    missing_kt = [g for g in vehicle.groups if vehicle.propulsion[g].k_t is None]
    hover = o.hover
    if hover == "auto":
        hover = "k_t" if missing_kt else "none"
    if hover == "mass" and missing_kt:
        raise DataError(f"flight: --hover mass needs k_t of every group; {', '.join(missing_kt)} "
                        "has none")
    if hover == "none" and missing_kt:
        raise DataError(f"flight: the control torque needs k_t of every group; "
                        f"{', '.join(missing_kt)} has none (use --hover k_t to fit it)")
    kt_rotor = np.array([vehicle.propulsion[r.group].k_t or 0.0 for r in vehicle.rotors])
    mass = vehicle.mass
    hover_cov: dict[str, float] = {}
    kt_cov: FloatArray | None = None
    thrust_axes = vehicle.axes
    if hover in ("k_t", "mass"):
        keys = ([f"propulsion.{g}.k_t" for g in vehicle.groups] if hover == "k_t"
                else ["mass_inverse"])
        designs, holds = [], []
        for lg in logs:
            idx = np.flatnonzero(lg.use)
            if idx.size == 0:
                continue
            if hover == "k_t":
                X = _thrust_regressors(lg, idx, vehicle)
                y = mass * lg.acc[idx]
            else:
                X = ((lg.w2[idx] * kt_rotor) @ thrust_axes)[:, :, None]
                y = lg.acc[idx]
            designs.append(Design.from_blocks(X, y, sample=lg.sample0 + idx, time=lg.t[idx],
                                              log=lg.index, channels=_ACCEL, names=keys))
            holds.append(np.repeat(lg.hold[idx], designs[-1].n_rows // idx.size))
        design = Design.stack(designs)
        hold = np.concatenate(holds)
        fit = fit_linear(design.subset(~hold), loss=o.loss,
                         context="flight: thrust balance 𝓜 a = Σ k_T ω² n")
        warnings.extend(fit.warnings)
        name = "flight.thrust"
        if hover == "k_t":
            ests = estimates_from_fit(fit, name, keys, ["N/(rad/s)²"] * len(keys),
                                      [vehicle.propulsion[g].k_t for g in vehicle.groups])
            params.extend(ests)
            for e in ests:
                g = e.key.split(".")[1]
                dia = {vehicle.rotors[i].diameter for i in vehicle.group_index(g)}
                d0 = next(iter(dia)) if len(dia) == 1 else None
                if d0 is not None:
                    conv = k_t_to_c_t(1.0, vehicle.air_density, d0)
                    params.append(scaled(e, conv, f"propulsion.{g}.c_t", "1",
                                         None if e.prior is None else e.prior * conv))
            kt_rotor = np.array([fit.value(f"propulsion.{r.group}.k_t") for r in vehicle.rotors])
            hover_cov = {k: fit.cov[i, j] for i, k in enumerate(keys)
                         for j, _ in enumerate(keys) if i == j}
            kt_cov = fit.cov
            desc = "𝓜 a = Σ_g k_T,g Σ_{i∈g} ω_i² n_i   (eq. 1 in the body frame, f_e ≈ 0)"
        else:
            inv = float(fit.theta[0])
            if inv <= 0:
                raise DataError("flight: the thrust balance gives a non-positive 1/𝓜; check the "
                                "rotor axes and the accelerometer frame")
            lo, hi = fit.interval(0.95)
            se = float(fit.se[0])
            params.append(ParameterEstimate(
                key="mass", value=1.0 / inv, std_error=se / inv**2,
                ci95=(1.0 / float(hi[0]) if hi[0] > 0 else math.inf,
                      1.0 / float(lo[0]) if lo[0] > 0 else math.inf),
                unit="kg", fit=name, std_error_naive=float(fit.se_naive[0]) / inv**2,
                prior=vehicle.mass))
            mass = 1.0 / inv
            desc = "a = (1/𝓜) Σ k_T ω² n   (eq. 1 in the body frame, f_e ≈ 0)"
        fits.append(FitRecord(
            name=name, description=desc,
            parameters=tuple(keys if hover == "k_t" else ("mass",)),
            fit=quality(design.subset(~hold), fit.theta, fit.condition_number),
            holdout=quality(design.subset(hold), fit.theta) if np.any(hold) else None,
            method=method_record(fit, cutoff_hz=logs[0].cutoff,
                                 speed_delay_s=delays, delays=delay_notes),
            frame="fit_thrust"))
        frames["fit_thrust"] = _frame(design, hold, fit, logs)

    # rotational dynamics, eq. (2)
    full = o.inertia == "full"
    ikeys = list(INERTIA_KEYS[: 6 if full else 3])
    keys = ikeys + (list(COG_KEYS) if o.cog else [])
    no_kq = [g for g in vehicle.groups if vehicle.propulsion[g].k_q is None]
    keep = [True, True, not no_kq]
    if no_kq:
        warnings.append(f"flight: group(s) {', '.join(no_kq)} have no k_q, so the yaw torque is "
                        "unknown; the yaw row is left out and I_zz rests on the gyroscopic "
                        "coupling alone")
    # uncertainty of the propulsion coefficients the torques are built from
    up_keys = [f"propulsion.{g}.{k}" for g in vehicle.groups for k in ("k_t", "k_q", "i_r")]
    up_var = np.zeros((len(up_keys), len(up_keys)))
    for j, k in enumerate(up_keys):
        if upstream is not None and k in upstream:
            up_var[j, j] = float(upstream[k]) ** 2
        if k in hover_cov:
            up_var[j, j] = hover_cov[k]
    if kt_cov is not None:
        kt_idx = [up_keys.index(f"propulsion.{g}.k_t") for g in vehicle.groups]
        up_var[np.ix_(kt_idx, kt_idx)] = kt_cov
    designs, holds = [], []
    q = len(ikeys)
    for lg in logs:
        idx = np.flatnonzero(lg.use)
        if idx.size == 0:
            continue
        X = _rotational_regressors(lg, idx, full, o.cog, mass)
        nv = np.zeros_like(X)
        nv[:, :, :q] = _inertia_block(np.tile(lg.nv_omdot, (idx.size, 1)), full)
        y = _control_torque(vehicle, kt_rotor, lg.w2[idx], lg.wdot[idx])
        sens = _sensitivities(vehicle, lg.w2[idx], lg.wdot[idx], up_keys)
        designs.append(Design.from_blocks(X, y, sample=lg.sample0 + idx, time=lg.t[idx],
                                          log=lg.index, channels=_TORQUE, names=keys,
                                          keep_channels=keep, noise=nv, upstream=sens))
        holds.append(np.repeat(lg.hold[idx], designs[-1].n_rows // idx.size))
    design = Design.stack(designs)
    hold = np.concatenate(holds)
    units_all = ["kg·m²"] * q + ["m"] * (3 if o.cog else 0)
    priors_all: list[float] = []
    idx_map = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2),
               "yz": (1, 2)}
    for k in ikeys:
        a, b = idx_map[k.split(".")[1]]
        priors_all.append(float(vehicle.inertia[a, b]))
    if o.cog:
        priors_all += [float(c) for c in vehicle.cog]
    # parameters the flight does not excite keep their vehicle values (and are reported)
    while True:
        try:
            fit = fit_linear(design.subset(~hold), loss=o.loss,
                             context="flight: rotational dynamics (eq. 2)",
                             upstream_cov=up_var if np.any(up_var > 0) else None)
            break
        except RankDeficient as err:
            drop = [n for n in err.parameters if n in design.names]
            if not drop or len(drop) >= len(design.names):
                raise
            worst = drop[0]
            j = design.names.index(worst)
            warnings.append(f"flight: {worst} is not excited by these flights; it keeps the "
                            f"vehicle file's value {priors_all[keys.index(worst)]:.4g}")
            kept_cols = [i for i in range(len(design.names)) if i != j]
            prior_j = priors_all[keys.index(worst)]
            design = replace(design.columns(kept_cols), y=design.y - design.X[:, j] * prior_j)
    warnings.extend(fit.warnings)
    fitted_keys = list(design.names)
    units = [units_all[keys.index(k)] for k in fitted_keys]
    priors: list[float | None] = [priors_all[keys.index(k)] for k in fitted_keys]
    ests = estimates_from_fit(fit, "flight.inertia", fitted_keys, units, priors)
    for e in ests:
        if e.key.startswith("inertia.") and e.key[-2] == e.key[-1]:
            if e.relative_error > 0.1:
                warnings.append(f"flight: {e.key} is poorly excited (relative standard error "
                                f"{e.relative_error:.0%}); fly larger angular accelerations "
                                "about that axis")
        elif e.key.startswith("inertia."):
            if e.std_error > 0.05 * float(np.max(np.diag(vehicle.inertia))):
                warnings.append(f"flight: {e.key} is poorly excited (standard error "
                                f"{e.std_error:.2g} kg·m²)")
        elif e.std_error > 1e-3:
            warnings.append(f"flight: {e.key} is poorly excited (standard error "
                            f"{e.std_error * 1e3:.2g} mm)")
    r2_fit = quality(design.subset(~hold), fit.theta).r2
    poor = {k: v for k, v in r2_fit.items() if not v > 0.5}
    if poor:
        warnings.append(
            "flight: the rotational model explains little of the measured torque ("
            + ", ".join(f"R² {k} {v:.2f}" for k, v in poor.items())
            + "); the inertia and CoG estimates rest on a model that does not fit these logs "
            "(rotor order or spin directions, rotor-speed timing, or k_Q may be wrong)")
    if o.cog and max(lg.tilt_rms_deg for lg in logs) < 2.0:
        warnings.append("flight: the vehicle hardly tilts (RMS tilt below 2°), so cog.z is not "
                        "excited")
    params.extend(ests)
    fits.append(FitRecord(
        name="flight.inertia",
        description="𝓘 ω̇ + ω × (𝓘 ω) + 𝓜 S(v) r_g = Σ k_T ω² r_i×n_i + Σ δ_i (k_Q ω² + I_r ω̇) "
                    "n_i,  v = g Rᵀe3   (eq. 2, m_e ≈ 0)",
        parameters=tuple(fitted_keys),
        fit=quality(design.subset(~hold), fit.theta, fit.condition_number),
        holdout=quality(design.subset(hold), fit.theta) if np.any(hold) else None,
        method=method_record(fit, cutoff_hz=logs[0].cutoff, inertia=o.inertia,
                             cog_torque=o.cog_torque,
                             propagated=[k for j, k in enumerate(up_keys) if up_var[j, j] > 0],
                             errors_in_variables="bias-compensated for the gyro noise in ω̇",
                             speed_delay_s=delays, delays=delay_notes,
                             tilt_rms_deg=round(max(lg.tilt_rms_deg for lg in logs), 2)),
        frame="fit_inertia"))
    frames["fit_inertia"] = _frame(design, hold, fit, logs)
    data = []
    for lg in logs:
        fl = lg.flight
        fitted = lg.use & ~lg.hold
        data.append(DataUsed.of_log(fl, formats[lg.index] if formats is not None else "",
                                    "flight", lg.t, fitted, lg.hold, lg.excluded))
    return ModeResult(mode="flight", parameters=tuple(params), fits=tuple(fits), data=tuple(data),
                      frames=frames, warnings=tuple(dict.fromkeys(warnings)))


def _frame(design: Design, hold: BoolArray, fit: LinearFit, logs: Sequence[_Log]) -> pd.DataFrame:
    """Wide report table: per channel measured, predicted and residual, plus rotor speeds."""
    pred = design.X @ fit.theta
    uniq, first = np.unique(design.sample, return_index=True)
    pos = np.searchsorted(uniq, design.sample)
    table: dict[str, object] = {"t": design.time[first], "log": design.log[first],
                                "held_out": hold[first]}
    for c in np.unique(design.channel):
        name = design.channels[int(c)]
        sel = design.channel == c
        meas = np.full(uniq.size, np.nan)
        prd = np.full(uniq.size, np.nan)
        meas[pos[sel]] = design.y[sel]
        prd[pos[sel]] = pred[sel]
        table[f"{name}_measured"] = meas
        table[f"{name}_predicted"] = prd
        table[f"{name}_residual"] = meas - prd
    speeds = np.vstack([lg.speed[np.flatnonzero(lg.use)] for lg in logs if np.any(lg.use)])
    if speeds.shape[0] == uniq.size:
        for j in range(speeds.shape[1]):
            table[f"w{j}"] = speeds[:, j]
    return pd.DataFrame(table)
