"""The stand mode's report tables: the signals of each fit, Fig. 14 (the external wrench from
the tared sensor against the identified model) and Fig. 15 (the yaw torque of the three
propulsion models).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.identify.regression import LinearFit
from wrenchid.identify.validate import channel_table
from wrenchid.vehicle import Vehicle

if TYPE_CHECKING:
    from wrenchid.identify.stand import StandDesign, StandLog

__all__ = ["CHANNELS", "fit_table", "wrench_maps", "wrench_table", "yaw_table"]

FloatArray = NDArray[np.float64]

CHANNELS = ("fx", "fy", "fz", "mx", "my", "mz")
"""The six channels of the F/T sensor (forces, then torques)."""


def wrench_maps(vehicle: Vehicle) -> tuple[FloatArray, FloatArray]:
    """(6, N) maps from per-rotor ω² to the wrench of the thrusts ``[n_i; r_i × n_i]`` and
    from per-rotor ω² / ω̇ / i to that of the axis torques ``[0; δ_i n_i]`` (eqs. 5-7)."""
    n, r, s = vehicle.axes, vehicle.positions, vehicle.spins
    return np.vstack([n.T, np.cross(r, n).T]), np.vstack([np.zeros((3, vehicle.n_rotors)),
                                                         (s[:, None] * n).T])


def _tare_part(st: StandDesign, fit: LinearFit) -> FloatArray:
    """Per row, the fitted bias term of the design (the tare columns times their estimates)."""
    k = len(st.keys)
    out: FloatArray = st.design.X[:, k:] @ fit.theta[k:]
    return out


def fit_table(logs: Sequence[StandLog], st: StandDesign, fit: LinearFit) -> pd.DataFrame:
    """Per regression sample: tared measurement, model and residual per channel (wide table)."""
    d = st.design
    k = len(st.keys)
    table, _ = channel_table(d, d.y - _tare_part(st, fit), d.X[:, :k] @ fit.theta[:k],
                             {"held_out": st.hold, "motors_on": st.on})
    sp = np.vstack([lg.speed[lg.rows] for lg in logs if np.any(lg.rows)])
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


def _bias_curves(lg: StandLog, fit: LinearFit) -> FloatArray:
    """(n, 6) the fitted −bias(t) of one log (the tare term of the regression)."""
    out = np.zeros((lg.t.size, 6))
    for c, ch in enumerate(CHANNELS):
        cols = [i for i, nm in enumerate(fit.names) if nm.startswith(f"tare[{lg.index}].{ch}@")]
        if cols:
            out[:, c] = lg.phi @ fit.theta[cols]
    return out


def wrench_table(logs: Sequence[StandLog], vehicle: Vehicle, fit: LinearFit,
                  st: StandDesign) -> pd.DataFrame:
    """Fig. 14: the external wrench τ_e from the tared sensor against −τ of the model."""
    kt = _per_rotor(vehicle, fit, "k_t")
    kq = _per_rotor(vehicle, fit, "k_q")
    ir = _per_rotor(vehicle, fit, "i_r") if any(k.endswith(".i_r") for k in st.keys) \
        else np.zeros(vehicle.n_rotors)
    thrust_map, axis_map = wrench_maps(vehicle)
    parts = []
    names = ("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")
    for lg in logs:
        model = (lg.w2 * kt) @ thrust_map.T + (lg.w2 * kq + lg.wdot * ir) @ axis_map.T
        tared = lg.y - _bias_curves(lg, fit)  # = τ measured
        d: dict[str, object] = {"t": lg.t, "log": np.full(lg.t.size, lg.index),
                                "motors_on": lg.use, "held_out": lg.hold}
        for j, nm in enumerate(names):
            d[f"{nm}_sensor"] = -tared[:, j]
            d[f"{nm}_model"] = -model[:, j]
            if lg.cmd_wrench is not None:
                d[f"{nm}_command"] = -lg.cmd_wrench[:, j]
        for j in range(lg.speed.shape[1]):
            d[f"w{j}"] = lg.speed[:, j]
        parts.append(pd.DataFrame(d))
    return pd.concat(parts, ignore_index=True)


def yaw_table(logs: Sequence[StandLog], vehicle: Vehicle,
               results: dict[str, tuple[LinearFit, StandDesign]]) -> pd.DataFrame:
    """Fig. 15: the external yaw torque from the tared sensor and the three propulsion models."""
    thrust_map, axis_map = wrench_maps(vehicle)
    tz, az = thrust_map[5], axis_map[5]
    ref_fit = results["speed_accel" if "speed_accel" in results else "speed"][0]
    parts = []
    for lg in logs:
        tared = lg.y - _bias_curves(lg, ref_fit)
        d: dict[str, object] = {"t": lg.t, "log": np.full(lg.t.size, lg.index),
                                "motors_on": lg.use, "held_out": lg.hold,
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
