"""``flight`` mode on logs with motor commands only: thrust_max, the thrust curve, and the
relative effectiveness of every rotor.

Without rotor speeds the thrust of rotor i is ``T_i = T_max,g ((1 − e) r_i + e r_i²)`` of its
normalised drive r_i (:mod:`wrenchid.estimate.propulsion`), through the motor lag. The
translational balance along the rotor axes, eq. (1) in the body frame with f_e ≈ 0 in free
flight and the accelerometer's specific force a,

    𝓜 a = Σ_g Σ_{i∈g} [α_g L[r_i] + β_g L[r_i²]] n_i,   α = (1 − e) T_max,  β = e T_max,

is linear in (α_g, β_g): T_max = α + β and e = β/(α + β), their intervals by the delta method.
A flight that holds the throttle in a narrow band (a hover) cannot separate r from r²; e is then
fixed (the vehicle file's ``thrust_expo``, else the log's THR_MDL_FAC / MOT_THST_EXPO) and only
T_max fitted. The data determine T_max/𝓜 and e; T_max in newtons is as good as the mass.

The effectiveness η_i (mean 1) of each rotor comes from both balances at once, with one thrust
scale θ_i per rotor and e as fitted:

    [𝓜 a; 𝓘 ω̇ + ω × 𝓘 ω + 𝓜 S(v) r_g] = Σ_i θ_i g_i [n_i; r_i × n_i + δ_i κ_i n_i],

g_i = L[(1 − e) r_i + e r_i²], κ_i the torque ratio k_Q/k_T, η_i = θ_i / mean θ. It assumes the
CoG (the vehicle file's, zero by default), the rotor positions and axes, and the inertia are
known: the roll and pitch pattern of η is exactly what a CoG offset gives in hover, and the yaw
pattern what slightly tilted motors give, so neither is told apart from unequal rotors by the
flight; the equivalent CoG offset is reported alongside. A rotor weaker than the others by more
than :data:`FAULT_WEAKNESS` (with an interval clear of half of it) is flagged as a likely
propulsion fault.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.optimize import brentq

from wrenchid.align import Flight
from wrenchid.errors import DataError, StreamMissing, VehicleError
from wrenchid.estimate.propulsion import (
    CommandDrive,
    command_drive,
    first_order_lag,
    has_commands_only,
    thrust_curve,
    torque_ratios,
)
from wrenchid.frames import GRAVITY
from wrenchid.identify.prepare import (
    check_logs,
    clear_of,
    decimation,
    edge_samples,
    sample_offsets,
    screen,
)
from wrenchid.identify.provenance import data_used
from wrenchid.identify.regression import Design, LinearFit, RankDeficient
from wrenchid.identify.result import (
    FitRecord,
    HoverCheck,
    ModeResult,
    ParameterEstimate,
    RotorEffectiveness,
)
from wrenchid.identify.signals import (
    at_native_samples,
    chosen_cutoff,
    contiguous_holdout,
    derivative,
    dilate,
    fill_invalid,
    lowpass,
    upsampling_factor,
)
from wrenchid.identify.validate import (
    channel_table,
    fit_record,
    fit_validated,
    stack_logs,
    validated,
)
from wrenchid.vehicle import Vehicle

__all__ = ["EXPO_UNDETERMINED", "FAULT_WEAKNESS", "curve_estimates", "identify_command_flight"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

FAULT_WEAKNESS = 0.05
"""A rotor this much weaker than the mean of the others is a likely propulsion fault."""
EXPO_UNDETERMINED = 0.1
"""Above this standard error of e the flight does not determine the thrust curve: e is fixed."""
_CHANNELS = ("fx", "fy", "fz", "mx", "my", "mz")


@dataclass
class _Log:
    """One command-only flight on its decimated grid."""

    index: int
    flight: Flight
    t: FloatArray
    force: FloatArray        # (n, 3) 𝓜 a, filtered
    torque: FloatArray       # (n, 3) 𝓘 ω̇ + ω × 𝓘 ω + 𝓜 S(v) r_g, filtered
    g1: FloatArray           # (n, N) L[r], filtered
    g2: FloatArray           # (n, N) L[r²], filtered
    drive: CommandDrive
    use: BoolArray
    hold: BoolArray
    excluded: dict[str, int]
    cutoff: float
    sample0: int


def _skew(v: FloatArray) -> FloatArray:
    s = np.zeros((v.shape[0], 3, 3))
    s[:, 0, 1], s[:, 0, 2], s[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    s[:, 1, 0], s[:, 2, 0], s[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return s


def _not_free(flight: Flight, r: FloatArray, bad: BoolArray) -> tuple[BoolArray, BoolArray]:
    """(ground or idling, saturated) samples with their margins: mean drive under 30 % of
    its median, the landed flags, heights within 10 cm of the idle level; a rotor at 0 or 1."""
    rate = flight.rate_hz
    mean = np.nanmean(r, axis=1)
    ok = ~bad & np.isfinite(mean)
    idle = ~np.isfinite(mean) | (mean < 0.3 * (float(np.median(mean[ok])) if ok.any() else 1.0))
    ground = idle.copy()
    if flight.has("landed"):
        ground |= np.nan_to_num(np.asarray(flight.data["landed"], dtype=float)).max(axis=1) > 0.5
    if flight.has("position"):
        h = -np.asarray(flight.data["position"][:, 2], dtype=float)
        idle_ok = idle & ~bad & np.isfinite(h)
        if np.count_nonzero(idle_ok) >= int(0.5 * rate):
            ground |= np.isfinite(h) & (h < float(np.median(h[idle_ok])) + 0.10)
    ground |= _takeoff_and_landing(mean, ground | bad)
    sat = np.any((r >= 0.995) | (r <= 0.005), axis=1) & ~idle
    return dilate(ground, round(0.5 * rate)), dilate(sat, max(round(0.1 * rate), 1))


TAKEOFF_FRACTION = 0.9
"""An airborne run counts from when its mean drive first reaches this fraction of the run's
median, and ends when it last does: before, the ground or its effect carries part of the
weight (the accelerometer reads 1 g at a command well below the hover command)."""


def _takeoff_and_landing(mean: FloatArray, ground: BoolArray) -> BoolArray:
    """(n,) the takeoff and landing phases of every airborne run."""
    out = np.zeros(mean.shape[0], dtype=bool)
    idx = np.flatnonzero(~ground)
    if idx.size == 0:
        return out
    for run in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
        level = TAKEOFF_FRACTION * float(np.median(mean[run]))
        above = np.flatnonzero(mean[run] >= level)
        if above.size == 0:
            out[run] = True
            continue
        out[run[:above[0]]] = True
        out[run[above[-1] + 1:]] = True
    return out


def _prepare(flight: Flight, vehicle: Vehicle, cutoff_hz: float | None, holdout: float,
             index: int, sample0: int) -> _Log:
    """Screen, low-pass, exclude ground and saturation, hold out and decimate one log."""
    where = str(flight.path or "log")
    flight.require(("imu", "attitude"), "flight identification (accelerometer, gyro, attitude)")
    drive = command_drive(flight, vehicle.n_rotors)
    rate = flight.rate_hz
    period = upsampling_factor(np.nan_to_num(drive.drive))
    cutoff = chosen_cutoff(cutoff_hz, rate, min(10.0, rate / (4.0 * period)), where)
    imu = np.asarray(flight.data["imu"], dtype=float)
    scr = screen(flight, ["imu", "attitude", drive.stream], np.zeros(len(flight), dtype=bool),
                 (imu,))
    bad = scr.bad | ~np.all(np.isfinite(drive.drive), axis=1)
    r = fill_invalid(np.nan_to_num(drive.drive), bad)
    r2 = at_native_samples(r, lambda c: c * c)
    tau = vehicle.motor_time_constant
    if tau is not None:
        r, r2 = first_order_lag(r, flight.dt, tau), first_order_lag(r2, flight.dt, tau)
    imu = fill_invalid(np.where(np.isfinite(imu), imu, 0.0), bad)
    acc = lowpass(imu[:, :3], rate, cutoff)
    om = lowpass(imu[:, 3:6], rate, cutoff)
    down = lowpass(GRAVITY * flight.rotation[:, 2, :], rate, cutoff)
    inertia = np.asarray(vehicle.inertia, dtype=float)
    torque = (derivative(om, flight.dt) @ inertia.T + np.cross(om, om @ inertia.T)
              + vehicle.mass * np.einsum("nij,j->ni", _skew(down), vehicle.cog))
    ground, sat = _not_free(flight, drive.drive, bad)
    excluded = {**scr.excluded, "ground_or_idle": int(np.count_nonzero(ground)),
                "saturated": int(np.count_nonzero(sat & ~ground))}
    use = ~clear_of(bad, edge_samples(rate, cutoff) + 2 * period) & ~ground & ~sat
    hold = contiguous_holdout(flight.t, use, holdout)
    _, sel = decimation(len(flight), rate, cutoff)
    return _Log(index, flight, flight.t[sel], vehicle.mass * acc[sel], torque[sel],
                lowpass(r, rate, cutoff)[sel], lowpass(r2, rate, cutoff)[sel], drive,
                use[sel], hold[sel], excluded, cutoff, sample0)


def _fixed_expo(vehicle: Vehicle, group: str, logs: Sequence[_Log]) -> tuple[float, str]:
    """e of a group when the flight does not determine it, and where it comes from."""
    g = vehicle.propulsion[group]
    if g.thrust_expo is not None:
        return float(g.thrust_expo), f"propulsion.{group}.thrust_expo of the vehicle file"
    logged = [lg.drive.expo for lg in logs if lg.drive.expo is not None]
    if logged:
        name = next((k for k in ("MOT_THST_EXPO", "THR_MDL_FAC") if k in logs[0].drive.parameters),
                    "the log's thrust-curve parameter")
        return float(logged[0]), f"{name} of the log"
    return 0.0, "linear (no thrust-curve parameter in the log or the vehicle file)"


def _thrust_design(logs: Sequence[_Log], vehicle: Vehicle, expo: Mapping[str, float] | None
                   ) -> tuple[Design, BoolArray]:
    """The translational balance: columns (α_g, β_g) per group, or T_max,g with e fixed."""
    groups = vehicle.groups
    names = ([f"{k}[{g}]" for g in groups for k in ("alpha", "beta")] if expo is None
             else [f"propulsion.{g}.thrust_max" for g in groups])
    parts = []
    for lg in logs:
        idx = np.flatnonzero(lg.use)
        if idx.size == 0:
            continue
        cols = []
        for g in groups:
            gi = vehicle.group_index(g)
            a1, a2 = lg.g1[idx][:, gi] @ vehicle.axes[gi], lg.g2[idx][:, gi] @ vehicle.axes[gi]
            cols += [a1, a2] if expo is None else [(1 - expo[g]) * a1 + expo[g] * a2]
        X = np.stack(cols, axis=-1)
        keep = [bool(np.any(X[:, c, :] != 0)) for c in range(3)]
        parts.append((Design.from_blocks(X, lg.force[idx], sample=lg.sample0 + idx,
                                         time=lg.t[idx], log=lg.index, channels=_CHANNELS[:3],
                                         names=names, keep_channels=keep), lg.hold[idx]))
    if not parts:
        raise DataError("flight: no free-flight samples (every sample is on the ground, idling, "
                        "saturated or invalid)")
    return stack_logs(parts)


def curve_estimates(fit: LinearFit, vehicle: Vehicle, name: str,
                    groups: Sequence[str] | None = None
                    ) -> tuple[list[ParameterEstimate], dict[str, float]]:
    """T_max = α + β and e = β / (α + β) per group from a fit whose parameters are (α_g, β_g)
    in the order of ``groups`` (default the vehicle's), with delta-method intervals."""
    out: list[ParameterEstimate] = []
    expo: dict[str, float] = {}
    tq = fit.t_quantile(0.95)
    for j, g in enumerate(groups if groups is not None else vehicle.groups):
        a, b = float(fit.theta[2 * j]), float(fit.theta[2 * j + 1])
        cov = fit.cov[2 * j:2 * j + 2, 2 * j:2 * j + 2]
        tmax = a + b if a + b != 0 else math.nan
        grad_t, grad_e = np.array([1.0, 1.0]), np.array([-b, a]) / tmax**2
        for key, val, grad, unit in ((f"propulsion.{g}.thrust_max", tmax, grad_t, "N"),
                                     (f"propulsion.{g}.thrust_expo", b / tmax, grad_e, "1")):
            se = math.sqrt(max(float(grad @ cov @ grad), 0.0))
            prior = getattr(vehicle.propulsion[g], key.rsplit(".", 1)[1])
            out.append(ParameterEstimate(key, val, se, (val - tq * se, val + tq * se), unit, name,
                                         prior=prior))
        expo[g] = b / tmax
    return out, expo


def _per_mass(est: ParameterEstimate, mass: float) -> ParameterEstimate:
    """thrust_max / 𝓜: what the flight determines whatever the mass."""
    key = est.key.replace("thrust_max", "thrust_max_per_kg")
    return replace(est, key=key, value=est.value / mass, std_error=est.std_error / mass,
                   ci95=(est.ci95[0] / mass, est.ci95[1] / mass), unit="N/kg", prior=None,
                   derived_from=est.key, applied=False,
                   note="thrust_max over the vehicle file's mass: independent of the mass")


@dataclass
class _Curve:
    """The thrust-curve stage: estimates, e per group, record, table, warnings."""

    params: list[ParameterEstimate]
    expo: dict[str, float]
    tmax: dict[str, float]
    record: FitRecord
    frame: pd.DataFrame
    warnings: list[str]


_THRUST = ("𝓜 a = Σ_i T_max ((1 − e) L[r_i] + e L[r_i²]) n_i   (eq. 1 in the body frame, "
           "f_e ≈ 0; r_i the normalised drive, L the motor lag)")


def _thrust_curve(logs: Sequence[_Log], vehicle: Vehicle, loss: str) -> _Curve:
    """Fit T_max and e per group, or T_max with e fixed where the throttle range is narrow."""
    name = "flight.command_thrust"
    warnings: list[str] = []
    fixed: dict[str, float] | None = None
    try:
        design, hold = _thrust_design(logs, vehicle, None)
        v = fit_validated(design, hold, loss=loss, context="flight: thrust curve")
        params, expo = curve_estimates(v.fit, vehicle, name)
        loose = [p for p in params if (p.key.endswith("thrust_expo")
                                       and not p.std_error <= EXPO_UNDETERMINED)
                 or (p.key.endswith("thrust_max") and not p.value > 0)]
    except RankDeficient:
        loose, params = [], []
        fixed = {}
    if loose or fixed is not None:
        fixed = {}
        for g in vehicle.groups:
            fixed[g], why = _fixed_expo(vehicle, g, logs)
            warnings.append(f"flight: the throttle range of these flights does not determine the "
                            f"thrust curve of group {g} (drive "
                            f"{_drive_range(logs, vehicle, g)}); e = {fixed[g]:.4g} from {why}")
        design, hold = _thrust_design(logs, vehicle, fixed)
        v = fit_validated(design, hold, loss=loss, context="flight: thrust balance")
        params = [ParameterEstimate(k, float(v.fit.theta[j]), float(v.fit.se[j]),
                                    (float(v.fit.interval()[0][j]), float(v.fit.interval()[1][j])),
                                    "N", name, float(v.fit.se_naive[j]),
                                    prior=vehicle.propulsion[k.split(".")[1]].thrust_max)
                  for j, k in enumerate(design.names)]
        expo = fixed
    tmax = {p.key.split(".")[1]: p.value for p in params if p.key.endswith("thrust_max")}
    if not all(t > 0 for t in tmax.values()):
        raise DataError("flight: the thrust balance gives a non-positive thrust_max; check the "
                        "rotor axes, the accelerometer frame and the command stream")
    params += [_per_mass(p, vehicle.mass) for p in params if p.key.endswith("thrust_max")]
    record = fit_record(name, _THRUST, [p.key for p in params if p.derived_from is None], v,
                        "fit_command_thrust", cutoff_hz=logs[0].cutoff,
                        curve="fitted" if fixed is None else "fixed",
                        thrust_expo={g: round(e, 6) for g, e in expo.items()},
                        command_models=sorted({lg.drive.model for lg in logs}))
    table, _ = channel_table(design, design.y, design.X @ v.fit.theta, {"held_out": hold})
    return _Curve(params, expo, tmax, record, pd.DataFrame(table),
                  warnings + list(v.fit.warnings))


def _drive_range(logs: Sequence[_Log], vehicle: Vehicle, group: str) -> str:
    """The 2nd-98th percentile of a group's drive over the fitted samples, as text."""
    vals = np.concatenate([lg.g1[lg.use][:, vehicle.group_index(group)].ravel() for lg in logs])
    if vals.size == 0:
        return "none"
    lo, hi = np.percentile(vals, [2, 98])
    return f"{lo:.3f} to {hi:.3f}"


_EFFECTIVENESS = ("𝓘 ω̇ + ω × 𝓘 ω + 𝓜 S(v) r_g = Σ_i η_i T_max g_i (r_i × n_i + δ_i κ n_i),  "
                  "g_i = L[(1 − e) r_i + e r_i²],  mean η = 1, both sides averaged over 2 s "
                  "blocks   (eq. 2, m_e ≈ 0 on average)")


BALANCE_BLOCK_S = 2.0
"""Length (s) of the blocks over which the balances of the effectiveness fit are averaged."""


def _block_means(idx: NDArray[np.intp], t: FloatArray, hold: BoolArray
                 ) -> list[NDArray[np.intp]]:
    """Contiguous blocks of about :data:`BALANCE_BLOCK_S` within the runs of ``idx``, split at
    the start of the held-out block."""
    blocks: list[NDArray[np.intp]] = []
    if idx.size == 0:
        return blocks
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    size = max(1, round(BALANCE_BLOCK_S / dt))
    cuts = np.flatnonzero((np.diff(idx) > 1) | (np.diff(hold[idx].astype(int)) != 0)) + 1
    for run in np.split(idx, cuts):
        k = max(1, run.size // size)
        blocks.extend(b for b in np.array_split(run, k) if b.size)
    return blocks


def _effectiveness_design(logs: Sequence[_Log], vehicle: Vehicle, expo: Mapping[str, float],
                          tmax: Mapping[str, float], kappa: FloatArray | None
                          ) -> tuple[Design, BoolArray]:
    """The torque balance in η_0..η_{N−2} (η_{N−1} = N − Σ the others, so that mean η = 1;
    the scale comes from the thrust fit), the yaw row only with κ known, averaged over blocks
    of :data:`BALANCE_BLOCK_S`: within a block the fast differential commands that answer
    unlogged disturbance torques average out, and what remains is the mean balance that the
    rotors' effectiveness sets."""
    n = vehicle.n_rotors
    e = np.array([expo[r.group] for r in vehicle.rotors])
    scale = np.array([tmax[r.group] for r in vehicle.rotors])
    axes, arms = vehicle.axes, np.cross(vehicle.positions, vehicle.axes)
    yaw = np.zeros_like(axes) if kappa is None else (vehicle.spins * kappa)[:, None] * axes
    per_unit = (arms + yaw) * scale[:, None]                         # (N, 3) torque per g_i
    names = [f"eta[{i}]" for i in range(n - 1)]
    parts = []
    for lg in logs:
        blocks = _block_means(np.flatnonzero(lg.use), lg.t, lg.hold)
        if not blocks:
            continue
        g = (1.0 - e) * lg.g1 + e * lg.g2                          # (n, N)
        gb = np.array([g[b].mean(axis=0) for b in blocks])         # (k, N)
        full = gb[:, None, :] * per_unit.T[None, :, :]              # (k, 3, N)
        X = full[:, :, :-1] - full[:, :, -1:]
        y = np.array([lg.torque[b].mean(axis=0) for b in blocks]) - n * full[:, :, -1]
        keep = [bool(np.any(X[:, c, :] != 0)) for c in range(3)]
        keep[2] = keep[2] and kappa is not None
        first = np.array([b[0] for b in blocks])
        parts.append((Design.from_blocks(X, y, sample=lg.sample0 + first,
                                         time=np.array([lg.t[b].mean() for b in blocks]),
                                         log=lg.index, channels=_CHANNELS[3:], names=names,
                                         keep_channels=keep), lg.hold[first]))
    return stack_logs(parts)


def _mean_balance(design: Design, hold: BoolArray) -> LinearFit:
    """θ from the balance of the means, ``mean X θ = mean y`` over the fitted blocks (a method
    of moments: the differential commands that answer disturbance torques are correlated with
    those torques, which biases a least-squares fit to the block-to-block changes, while the
    disturbances average out of the mean). Its covariance is that of the mean residual over
    up to ten contiguous batches of blocks (batch means), with Student t on batches − 1.

    Raises:
        RankDeficient: the mean balance does not determine every θ (e.g. more than four
            rotors with three torque rows).
    """
    fit = design.subset(~hold)
    chans = np.unique(fit.channel)
    A = np.array([fit.X[fit.channel == c].mean(axis=0) for c in chans])
    b = np.array([fit.y[fit.channel == c].mean() for c in chans])
    sv = np.linalg.svd(A, compute_uv=False)
    if A.shape[0] < A.shape[1] or sv[-1] <= 1e-9 * sv[0]:
        raise RankDeficient("the mean torque balance gives fewer equations than rotor "
                            "effectiveness unknowns", list(design.names))
    theta = np.linalg.lstsq(A, b, rcond=None)[0]
    samples = np.unique(fit.sample)
    resid = np.array([[float(np.mean(fit.y[(fit.sample == s) & (fit.channel == c)]
                                      - fit.X[(fit.sample == s) & (fit.channel == c)] @ theta))
                       for c in chans] for s in samples])
    batches = np.array_split(np.arange(samples.size), min(10, samples.size))
    means = np.array([resid[i].mean(axis=0) for i in batches if i.size])
    k = means.shape[0]
    omega = np.cov(means.T, ddof=1).reshape(len(chans), len(chans)) / k if k > 1 \
        else np.full((len(chans), len(chans)), np.inf)
    pinv = np.linalg.pinv(A)
    cov = pinv @ omega @ pinv.T
    return LinearFit(names=design.names, theta=theta, cov=cov, cov_naive=cov, dof=max(k - 1, 1),
                     n_blocks=k, block_samples=float(samples.size / max(k, 1)),
                     correlation_samples=math.nan, sigma={}, weights=np.ones(fit.n_rows),
                     loss="linear", condition_number=float(sv[0] / sv[-1]))


def _rotors(fit: LinearFit) -> tuple[list[RotorEffectiveness], FloatArray]:
    """η of every rotor (the last from mean η = 1) with its covariance, and its weakness."""
    free = np.asarray(fit.theta, dtype=float)
    n = free.size + 1
    jac = np.vstack([np.eye(n - 1), -np.ones((1, n - 1))])      # η = c + J η_free
    eta = np.concatenate([free, [n - free.sum()]])
    se = np.sqrt(np.clip(np.diag(jac @ fit.cov @ jac.T), 0.0, None))
    tq = fit.t_quantile(0.95)
    out = []
    for i in range(n):
        weak = 1.0 - (n - 1) * eta[i] / (n - eta[i])
        se_w = (n - 1) * n / (n - eta[i]) ** 2 * se[i]
        lo, hi = weak - tq * se_w, weak + tq * se_w
        out.append(RotorEffectiveness(
            rotor=i, eta=float(eta[i]), std_error=float(se[i]),
            ci95=(float(eta[i] - tq * se[i]), float(eta[i] + tq * se[i])),
            weakness=float(weak), weakness_ci95=(float(lo), float(hi)),
            flagged=bool(weak > FAULT_WEAKNESS and lo > FAULT_WEAKNESS / 2)))
    return out, eta


def _yaw_consistent(rotors: list[RotorEffectiveness], eta: FloatArray, vehicle: Vehicle,
                    kappa: FloatArray | None
                    ) -> tuple[list[RotorEffectiveness], list[RotorEffectiveness]]:
    """Keep the flag of a weak rotor only where the yaw balance shows it too.

    A rotor that gives less thrust also gives less drag torque, so a real fault shifts the
    yaw balance Y = Σ δ_i κ_i (η_i − 1) with the sign of δ_k (η_k − 1), by about 4/3 of that
    rotor's own share on a quad; a CoG offset shifts only roll and pitch. A flagged rotor
    whose Y has the other sign, or less than half its share, is moved to the second list
    (balance only). Without κ (no yaw row) every flag stands.
    """
    if kappa is None:
        return rotors, []
    yaw = float(np.sum(vehicle.spins * kappa * (eta - 1.0)))
    kept, moved = [], []
    for r in rotors:
        own = float(vehicle.spins[r.rotor] * kappa[r.rotor] * (eta[r.rotor] - 1.0))
        if r.flagged and not (yaw * own > 0 and abs(yaw) >= 0.5 * abs(own)):
            moved.append(r)
            r = replace(r, flagged=False)
        kept.append(r)
    return kept, moved


def _roll_pitch_consistent(rotors: list[RotorEffectiveness], eta: FloatArray, vehicle: Vehicle
                           ) -> tuple[list[RotorEffectiveness], list[RotorEffectiveness]]:
    """Keep the flag of a weak rotor only where the roll and pitch balance shows it too.

    A weak rotor k shifts the roll and pitch moment M = Σ_i (η_i − 1) (r_i × n_i) along its own
    arm term (η_k − 1)(r_k × n_k), by about 4/3 of it on a quad (the others share the mean);
    a same-spin pair weaker than the other pair (what tilted motors or a torque ratio off give
    in the yaw balance) shifts none. A flagged rotor whose M projects on its own arm term with
    the other sign, or by less than half of it, is moved to the second list (yaw only).
    """
    arms = np.cross(vehicle.positions, vehicle.axes)[:, :2]
    moment = (eta - 1.0) @ arms
    kept, moved = [], []
    for r in rotors:
        own = (eta[r.rotor] - 1.0) * arms[r.rotor]
        size = float(own @ own)
        if r.flagged and not (size > 0 and float(moment @ own) >= 0.5 * size):
            moved.append(r)
            r = replace(r, flagged=False)
        kept.append(r)
    return kept, moved


def _doubt_warnings(balance_only: list[RotorEffectiveness], yaw_only: list[RotorEffectiveness],
                    cog: tuple[float, float]) -> list[str]:
    """What the flags that one balance alone supports are more likely to be."""
    out = [f"flight: rotor {r.rotor + 1} (rotors[{r.rotor}]) looks {r.weakness:.1%} weaker than "
           "the others in the roll and pitch balance, but the yaw balance does not show the "
           "loss of its drag torque: more likely a CoG offset of about "
           f"({cog[0] * 1e3:.1f}, {cog[1] * 1e3:.1f}) mm than a propulsion fault"
           for r in balance_only]
    out += [f"flight: rotor {r.rotor + 1} (rotors[{r.rotor}]) looks {r.weakness:.1%} weaker than "
            "the others in the yaw balance alone, which the roll and pitch balance does not "
            "show: the rotors turning one way need more command than the other pair, as motors "
            "tilted by a fraction of a degree or a torque_ratio other than the vehicle file's "
            "would also give; not taken for a propulsion fault"
            for r in yaw_only]
    return out


def _equivalent_cog(vehicle: Vehicle, eta: FloatArray) -> tuple[float, float]:
    """The CoG offset (x, y) (m) that gives, in level hover, the roll and pitch torque of the
    η pattern: what the flight cannot tell apart from unequal rotors."""
    weight = vehicle.mass * GRAVITY
    lift = -vehicle.axes[:, 2]
    hover = weight / float(lift.sum()) if lift.sum() > 0 else 0.0
    moment = ((eta - 1.0) * hover) @ np.cross(vehicle.positions, vehicle.axes)
    return float(-moment[1] / weight), float(moment[0] / weight)


_Effect = tuple[list[RotorEffectiveness], FitRecord | None, dict[str, object], list[str]]


def _effectiveness(logs: Sequence[_Log], vehicle: Vehicle, expo: Mapping[str, float],
                   tmax: Mapping[str, float], loss: str) -> _Effect:
    """The per-rotor effectiveness fit, its record, its findings and warnings."""
    where = str(logs[0].flight.path or "log")
    warnings: list[str] = []
    try:
        kappa: FloatArray | None = torque_ratios(vehicle, where)[0]
    except VehicleError:
        kappa = None
        warnings.append("flight: the vehicle file gives no torque_ratio (nor k_q and k_t): the "
                        "yaw balance is left out, and the rotor effectiveness is not determined "
                        "in the pattern that only the yaw torque sees")
    if vehicle.n_rotors < 2:
        return [], None, {}, warnings
    design, hold = _effectiveness_design(logs, vehicle, expo, tmax, kappa)
    try:
        v = validated(_mean_balance(design, hold), design.subset(~hold), design.subset(hold))
    except RankDeficient as err:
        warnings.append(f"flight: the rotor effectiveness is not determined by these flights "
                        f"({err})")
        return [], None, {}, warnings
    rotors, eta = _rotors(v.fit)
    cog_x, cog_y = _equivalent_cog(vehicle, eta)
    rotors, balance_only = _yaw_consistent(rotors, eta, vehicle, kappa)
    rotors, yaw_only = _roll_pitch_consistent(rotors, eta, vehicle)
    flagged = [r for r in rotors if r.flagged]
    for r in flagged:
        warnings.append(
            f"flight: rotor {r.rotor + 1} (rotors[{r.rotor}]) gives {r.weakness:.1%} less thrust "
            f"than the others at the same command (η {r.eta:.3f}, 95 % [{r.ci95[0]:.3f}, "
            f"{r.ci95[1]:.3f}]): a likely propulsion fault (chipped or mismatched propeller, "
            "tired motor or ESC)")
    warnings += _doubt_warnings(balance_only, yaw_only, (cog_x, cog_y))
    if flagged:
        warnings.append(
            f"flight: the roll and pitch part of this pattern is also what a CoG offset of "
            f"({cog_x * 1e3:.1f}, {cog_y * 1e3:.1f}) mm would give, and its yaw part what motors "
            "tilted by a fraction of a degree would give; the flight cannot tell them apart "
            "(the vehicle file's CoG, rotor positions and axes are assumed)")
    record = fit_record("flight.rotor_effectiveness", _EFFECTIVENESS, design.names, v,
                        None, cutoff_hz=logs[0].cutoff, yaw_row=kappa is not None,
                        balance="mean over the fitted blocks (method of moments)",
                        block_s=BALANCE_BLOCK_S,
                        assumes="CoG, rotor positions and axes, inertia and torque ratio "
                                "from the vehicle file")
    findings: dict[str, object] = {
        "rotor_effectiveness_summary": {
            "threshold": FAULT_WEAKNESS, "flagged": [r.rotor for r in flagged],
            "equivalent_cog_offset_m": [round(cog_x, 6), round(cog_y, 6)],
            "assumes": "CoG, rotor positions and axes and inertia as in the vehicle file; the "
                       "roll/pitch pattern of eta is indistinguishable from a CoG offset, the "
                       "yaw pattern from tilted motors"}}
    return rotors, record, findings, warnings + list(v.fit.warnings)


def _implied_drive(vehicle: Vehicle, tmax: Mapping[str, float], expo: Mapping[str, float]
                   ) -> float:
    """The common drive r at which the rotors' thrust carries the weight in level hover
    (NaN when even full drive does not)."""
    lift = -vehicle.axes[:, 2]
    scale = np.array([tmax[r.group] for r in vehicle.rotors]) * lift
    e = np.array([expo[r.group] for r in vehicle.rotors])
    weight = vehicle.mass * GRAVITY

    def excess(r: float) -> float:
        return float(scale @ thrust_curve(np.full(e.shape, r), e)) - weight

    if excess(1.0) < 0 or excess(0.0) > 0:
        return math.nan
    return float(brentq(excess, 0.0, 1.0, xtol=1e-10))


def _autopilot_units(lg: _Log, drive: float) -> tuple[float, str, str, str | None]:
    """The drive in the units of the autopilot's hover estimate: (value, units, note,
    hover parameter name)."""
    d = lg.drive
    if d.model.startswith("px4"):
        f = float(d.parameters.get("THR_MDL_FAC", d.expo or 0.0))
        x = np.array([drive])
        t = float(thrust_curve(x, f)[0])
        return (t, "normalised collective thrust", f"PX4's thrust model with THR_MDL_FAC {f:g}",
                "MPC_THR_HOVER")
    if d.model == "ardupilot_pwm":
        e = float(d.expo or 0.0)
        t = float(thrust_curve(np.array([drive]), e)[0])
        gain, note = _ardupilot_gain(lg, e)
        return t / gain, "throttle (ArduPilot's throttle before its compensation gain)", \
            note, "MOT_THST_HOVER"
    return drive, "normalised drive", "", None


def _ardupilot_gain(lg: _Log, expo: float) -> tuple[float, str]:
    """ArduPilot's compensation gain (battery and air density): the log's ratio of the motors'
    thrust demand (its own curve, MOT_THST_EXPO) to the collective throttle CTUN.ThO."""
    fl = lg.flight
    if not fl.has("throttle_out"):
        return 1.0, "no CTUN.ThO in the log: compensation gain taken as 1"
    t_motor = np.nanmean(thrust_curve(np.nan_to_num(lg.drive.drive), expo), axis=1)
    thro = np.asarray(fl.data["throttle_out"][:, 0], dtype=float)
    ok = np.isfinite(thro) & (thro > 0.1) & np.isfinite(t_motor)
    ok &= np.interp(fl.t, lg.t, lg.use.astype(float)) > 0.5
    if np.count_nonzero(ok) < 10:
        return 1.0, "too few airborne CTUN.ThO samples: compensation gain taken as 1"
    gain = float(np.median(t_motor[ok] / thro[ok]))
    return gain, (f"ArduPilot's compensation gain {gain:.4f} (1/lift_max and the air-density "
                  "ratio: the motors' thrust demand over CTUN.ThO in flight)")


def _hover_checks(logs: Sequence[_Log], vehicle: Vehicle, tmax: Mapping[str, float],
                  expo: Mapping[str, float]) -> list[HoverCheck]:
    """The implied hover command of each log against the autopilot's latest in-flight one."""
    drive = _implied_drive(vehicle, tmax, expo)
    out = []
    for lg in logs:
        value, units, note, pname = _autopilot_units(lg, drive)
        fl = lg.flight
        auto, source = None, "none in the log"
        if fl.has("hover_throttle"):
            src = fl.sources["hover_throttle"]
            source = f"{src.topic}.{src.field}" if src.field else src.topic
            h = np.asarray(fl.data["hover_throttle"][:, 0], dtype=float)
            air = (np.interp(fl.t, lg.t, lg.use.astype(float)) > 0.5) & np.isfinite(h)
            auto = float(h[np.flatnonzero(air)[-1]]) if air.any() else None
        params = (fl.metadata or {}).get("parameters") or {}
        param = (pname, float(params[pname])) if pname and pname in params else None
        out.append(HoverCheck(str(fl.path or ""), value, auto, source, param, units, note))
    return out


def identify_command_flight(flights: Sequence[Flight], vehicle: Vehicle, *, holdout: float = 0.3,
                            cutoff_hz: float | None = None, loss: str = "linear",
                            formats: Sequence[str] | None = None) -> ModeResult:
    """Identify thrust_max, the thrust curve and the rotor effectiveness from free flights
    with motor commands only.

    Args:
        flights: aligned logs with ``imu``, ``attitude`` and ``actuator_command`` (normalised
            or PWM, see :mod:`wrenchid.estimate.propulsion`), no rotor speeds.
        vehicle: geometry, mass, inertia, CoG and (for the yaw balance) ``torque_ratio``.
        holdout: fraction of each log's free-flight time, at its end, kept for validation.
        cutoff_hz: the zero-phase low-pass of both sides (default ``min(10 Hz, rate / 5,
            command rate / 4)``).
        loss: ``linear``, ``huber``, ``cauchy`` or ``tukey``.
        formats: reader format of each log, for the provenance record.

    Raises:
        StreamMissing: no IMU, attitude or motor commands.
        DataError: a log parameter the command model needs, or no free-flight sample.
    """
    check_logs(flights, "flight")
    for fl in flights:
        if not has_commands_only(fl):
            raise StreamMissing(f"{fl.path or 'log'}: flight identification from motor commands "
                                "needs a log with actuator_command (normalised or PWM) and no "
                                "rotor speeds; identify logs with rotor speeds separately")
    logs = [_prepare(fl, vehicle, cutoff_hz, holdout, i, s0)
            for i, (fl, s0) in enumerate(zip(flights, sample_offsets(flights), strict=True))]
    curve = _thrust_curve(logs, vehicle, loss)
    rotors, record, findings, warnings = _effectiveness(logs, vehicle, curve.expo, curve.tmax,
                                                        loss)
    hover = _hover_checks(logs, vehicle, curve.tmax, curve.expo)
    findings["propulsion_model"] = {
        "models": sorted({lg.drive.model for lg in logs}),
        "parameters": {k: v for lg in logs for k, v in lg.drive.parameters.items()}}
    fits = [curve.record] + ([record] if record is not None else [])
    return ModeResult(mode="flight", parameters=tuple(curve.params), fits=tuple(fits),
                      data=data_used(logs, formats, "flight"),
                      frames={"fit_command_thrust": curve.frame},
                      warnings=tuple(dict.fromkeys(curve.warnings + warnings)),
                      rotors=tuple(rotors), hover=tuple(hover), findings=findings)
