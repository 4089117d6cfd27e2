"""``flight`` mode, drag stage: body drag D and rotor drag k_d from the translational balance.

With the thrust of the identified propulsion model removed, what the accelerometer measures
in free flight is the drag (``wrenchid.estimate.drag``), linear in its coefficients:

    𝓜 a − Σ k_T ω_i² n_i = X(v_b, ω) [D_x, D_y, D_z, k_d] + b_log,

X the drag regressors (−v_b,j for D_j, −Σ|ω_i| v_∥,i for k_d), the air velocity taken equal to
the ground velocity (the log's velocity, or the derivative of its position), b_log a constant
force per log (accelerometer bias, the k_T error at hover) as a nuisance. Both sides are
filtered alike (the zero-phase low-pass of the other stages) and decimated on the same grid.

A coefficient the flights do not determine (negative, its 95 % interval holds 0, or its
standard error above half its value) is dropped and the rest refitted, as is one the design
cannot separate from the others (in the rotor plane the body and rotor drag differ only by how
much Σω varies); such a coefficient is reported, marked not written, with the reason.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from wrenchid.estimate.drag import drag_regressors, flight_rotor_speeds, flight_velocity
from wrenchid.identify.prepare import decimation
from wrenchid.identify.regression import Design, RankDeficient
from wrenchid.identify.result import FitRecord, ParameterEstimate, estimates_from_fit
from wrenchid.identify.signals import lowpass
from wrenchid.identify.validate import Validated, fit_record, fit_validated, stack_logs
from wrenchid.vehicle import Vehicle

if TYPE_CHECKING:
    from wrenchid.identify.flight import _Log

__all__ = ["DRAG_KEYS", "RELATIVE_SE_LIMIT", "fit_drag"]

FloatArray = NDArray[np.float64]

DRAG_KEYS: tuple[str, ...] = ("drag.x", "drag.y", "drag.z", "rotor_drag")
"""The keys of the drag estimates, in the column order of the drag regressors."""
_UNITS = ("N·s/m", "N·s/m", "N·s/m", "N·s/m per rad/s")
_ACCEL = ("ax", "ay", "az")
RELATIVE_SE_LIMIT = 0.5
"""A drag coefficient whose standard error exceeds this fraction of its value is not written."""
_DESCRIPTION = ("𝓜 a − Σ k_T ω² n = −D ⊙ v_b − k_d Σ|ω_i| v_∥,i + b_log   (air velocity = "
                "ground velocity)")


def _log_rows(lg: _Log, vehicle: Vehicle, kt_rotor: FloatArray, mass: float, rotor: bool
              ) -> tuple[FloatArray, FloatArray, NDArray[np.intp]] | None:
    """One log's ``(regressors (n, 3, 4), response (n, 3), samples)`` on its decimated grid at
    its fitted samples, or None without a velocity (or position)."""
    fl = lg.flight
    got = flight_velocity(fl)
    if got is None:
        return None
    velocity, valid, _ = got
    speeds = flight_rotor_speeds(fl) if rotor else None
    x = drag_regressors(vehicle, fl.attitude, np.where(valid[:, None], velocity, 0.0), speeds)
    n = x.shape[0]
    x = lowpass(x.reshape(n, -1), fl.rate_hz, lg.cutoff).reshape(n, 3, 4)
    _, sel = decimation(n, fl.rate_hz, lg.cutoff)
    idx = np.flatnonzero(lg.use & valid[sel])
    if idx.size == 0:
        return None
    y: FloatArray = mass * lg.acc[idx] - (lg.w2[idx] * kt_rotor) @ vehicle.axes
    return x[sel[idx]], y, idx


def _stacked(logs: Sequence[_Log], vehicle: Vehicle, kt_rotor: FloatArray, mass: float,
             rotor: bool) -> tuple[Design, NDArray[np.bool_]] | None:
    """Every log's equations, with a constant force (three bias columns) per log."""
    rows = [(lg, r) for lg in logs if (r := _log_rows(lg, vehicle, kt_rotor, mass, rotor))]
    if not rows:
        return None
    names = [*DRAG_KEYS, *(f"bias_{ax}_{lg.index}" for lg, _ in rows for ax in "xyz")]
    parts = []
    for k, (lg, (x, y, idx)) in enumerate(rows):
        X = np.zeros((idx.size, 3, len(names)))
        X[:, :, :4] = x
        X[:, :, 4 + 3 * k:7 + 3 * k] = np.eye(3)
        parts.append((Design.from_blocks(X, y, sample=lg.sample0 + idx, time=lg.t[idx],
                                         log=lg.index, channels=_ACCEL, names=names,
                                         keep_channels=[True, True, True]), lg.hold[idx]))
    return stack_logs(parts)


def _undetermined(v: float, se: float, lo: float, hi: float) -> str:
    """Why a coefficient is not determined, or '' when it is."""
    if not v > 0:
        return "negative: not a drag"
    rel = se / abs(v)
    if lo <= 0 <= hi or rel > RELATIVE_SE_LIMIT:
        return (f"standard error {rel:.0%} of the value"
                + (", interval contains 0" if lo <= 0 <= hi else ""))
    return ""


def fit_drag(logs: Sequence[_Log], vehicle: Vehicle, kt_rotor: FloatArray, mass: float,
             loss: str, cutoff: float
             ) -> tuple[list[ParameterEstimate], FitRecord | None, list[str]]:
    """The drag coefficients from free flight: ``(estimates, fit record, warnings)``.

    Args:
        logs: the prepared flight logs (filtered specific force, rotor ω², fitted samples).
        vehicle: rotor axes, the prior drag and rotor drag.
        kt_rotor: (N,) k_T per rotor (N/(rad/s)²) the thrust is built from.
        mass: the mass (kg) the specific force is scaled by.
        loss: the robust loss of the regression.
        cutoff: the low-pass cut-off (Hz), for the record.

    The estimates are those of the last fit each coefficient took part in; the ones dropped
    are marked not applied with the reason. No log with a velocity or position: no estimates,
    one warning.
    """
    rotor = any(flight_rotor_speeds(lg.flight) is not None for lg in logs)
    got = _stacked(logs, vehicle, kt_rotor, mass, rotor)
    if got is None:
        return [], None, ["flight: no velocity or position in the logs, so the drag is not "
                          "identified"]
    design, hold = got
    priors = [None if vehicle.drag is None else float(vehicle.drag[j]) for j in range(3)]
    priors.append(vehicle.rotor_drag)
    columns = [0, 1, 2] + ([3] if rotor else [])
    reasons: dict[int, str] = {} if rotor else {3: "no rotor speeds"}
    last: dict[int, ParameterEstimate] = {}
    bias = list(range(4, len(design.names)))
    while columns:
        sub = design.columns(columns + bias)
        try:
            v = fit_validated(sub, hold, loss=loss, primary=len(columns),
                              context="flight: drag (translational balance)")
        except RankDeficient as err:
            drop = next((c for c in columns if DRAG_KEYS[c] in err.parameters), columns[-1])
            reasons[drop] = "not separable from the other drag terms in these flights"
            columns = [c for c in columns if c != drop]
            continue
        ests = estimates_from_fit(v.fit, "flight.drag", [DRAG_KEYS[c] for c in columns],
                                  [_UNITS[c] for c in columns], [priors[c] for c in columns])
        last.update(zip(columns, ests, strict=True))
        bad = {c: why for c, e in zip(columns, ests, strict=True)
               if (why := _undetermined(e.value, e.std_error, *e.ci95))}
        if not bad:
            return _estimates(last, reasons), _record(v, columns, cutoff), list(v.fit.warnings)
        worst = max(bad, key=lambda c: last[c].relative_error if last[c].value > 0 else math.inf)
        reasons[worst] = bad[worst]
        columns = [c for c in columns if c != worst]
    return _estimates(last, reasons), None, ["flight: no drag coefficient is determined by "
                                             "these logs"]


def _estimates(last: dict[int, ParameterEstimate], reasons: dict[int, str]
               ) -> list[ParameterEstimate]:
    out = []
    for c in sorted(last):
        e = last[c]
        if c in reasons:
            e = ParameterEstimate(
                key=e.key, value=e.value, std_error=e.std_error, ci95=e.ci95, unit=e.unit,
                fit=e.fit, std_error_naive=e.std_error_naive, prior=e.prior, applied=False,
                note=f"not determined by these logs ({reasons[c]}); the prior is kept")
        out.append(e)
    return out


def _record(v: Validated, columns: Sequence[int], cutoff: float) -> FitRecord:
    return fit_record("flight.drag", _DESCRIPTION, [DRAG_KEYS[c] for c in columns], v, None,
                      cutoff_hz=cutoff, air_velocity="ground velocity (no air-speed sensor)",
                      nuisance="a constant force per log")
