"""The ground truth of a run (``truth.parquet``) and the sensor streams rebuilt from it.

``truth.parquet`` has one row per simulation tick. Columns (float64 unless noted; body quantities
in body FRD about the body origin, world quantities in NED):

====================================  ===========================================================
column                                meaning
====================================  ===========================================================
t                                     time since the start (s)
t_ns                                  absolute stamp (int64 ns), the same clock as the log
x y z, vx vy vz                       true position (m) and velocity (m/s), world NED
qw qx qy qz                           true attitude, body FRD to world NED, (w, x, y, z)
omega_x omega_y omega_z               true angular velocity (rad/s, body)
w0..w{N-1}                            true rotor speeds (rad/s)
wdot0..                               true rotor accelerations (rad/s²), at the tick with the
                                      command of the period that ended there (the left limit)
u0..                                  rotor speed commands applied from this tick (rad/s)
i0..                                  true motor currents from eq. (8) (A), when K_q0 is known
w_mean0..                             rotor speeds averaged over the period ending at the tick
                                      (rad/s): what the ESC telemetry integrates
wdot_mean0..                          mean rotor accelerations of that period, Δω/Δt (rad/s²):
                                      what the F/T sensor's I_r term carries
i_mean0..                             motor currents of (8) averaged over that period (A), when
                                      K_q0 is known: what the ESC current sense integrates
tau_fx tau_fy tau_fz tau_mx ..        true control wrench B ω² + B_r ω̇ at the tick (N, N·m, body)
fe_x fe_y fe_z me_x me_y me_z         total true external wrench (N, N·m, body) = the sum below,
                                      each part the mean over the period ending at the tick
f_contact_* m_contact_*               contact part (walls, floor, obstacles)
f_wind_* m_wind_*                     aerodynamic drag part on the relative airspeed
f_load_* m_load_*                     attached loads
f_push_* m_push_*                     pushes
f_mount_* m_mount_*                   the mount of a vehicle bolted to a F/T sensor, the mean
                                      over the period ending at the tick (what the F/T integrates)
specific_force_x ..                   true specific force (f + f_e)/𝓜 (m/s², body), the mean over
                                      the period ending at the tick (what the IMU integrates)
gyro_x gyro_y gyro_z                  true body rate averaged over the period ending at the tick
                                      (rad/s, body): what the IMU's gyro integrates
contact                               bool: a hull vertex touches a plane
n_touch                               int: number of touching hull vertices
contact_point_x ..                    force-weighted contact point (m, body), NaN without contact
contact_world_x ..                    the same point in the world (m, NED), NaN without contact
contact_plane                         int: index of the plane carrying the largest force, −1 none
contact_plane_name                    string: that plane's name ('' without contact)
plane_nx plane_ny plane_nz            that plane's normal, out of the obstacle (NED), NaN none
plane_px plane_py plane_pz            a point of that plane (m, NED), NaN none
penetration                           deepest vertex penetration (m)
wind_x wind_y wind_z                  wind velocity (m/s, NED)
cmd_fx .. cmd_mz                      commanded control wrench (N, N·m, body)
saturated                             bool: the controller limited its command
reflex                                string: the active reflex state
est_fe_x .. est_me_z                  the online estimate f̂_e, m̂_e the controller saw (body)
hp_x hp_y hp_z                        the online high-pass force of the detector (N, body)
cd cd0 detector_contact               bool: the online detector's signals
substeps                              int: RK4 sub-steps of the period ending at this tick
====================================  ===========================================================

Means over a period are the impulse of the part over the period divided by the period, integrated
with the quadrature that moved the state, so that 𝓜 Δv and 𝓘 Δω over a period follow from them
exactly; a contact lasting a few milliseconds is seen by them as the impulse it delivers in each
tick, never as the value at an instant. The ``*_mean`` rotor columns are the same period means
of the rotor speeds, accelerations and currents. Everything else (state, rotors, control wrench,
contact geometry) is the value at the tick.

A compact truth (``write_truth(..., compact=True)``, ``wrenchid simulate --truth compact``, the
bundled datasets) leaves out the columns :data:`COMPACT_DROPPED` matches: the rotor internals
(``w``, ``wdot``, ``u``, ``i`` and their means), ``tau_*``, ``cmd_*``, ``specific_force_*``,
``gyro_*``, ``est_*``, ``hp_*`` and the drag part ``f_wind_*``/``m_wind_*``.

The file's key-value metadata hold ``wrenchid.scenario`` (name, description, seed, rate, planes,
loads, wind and scenario parameters as JSON).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from wrenchid.fileio import Transaction, dumps
from wrenchid.frames import quat_rotate
from wrenchid.recording import Series, Source, stream_columns
from wrenchid.sim.faults import normalised_thrust_commands
from wrenchid.sim.physics import OUT
from wrenchid.sim.runner import SimResult
from wrenchid.sim.sensors import interval_means, noisy_quaternions, sample_ticks
from wrenchid.vehicle import FtSensor

__all__ = ["COMPACT_DROPPED", "scenario_metadata", "sensor_streams", "truth_table", "write_truth"]

FloatArray = NDArray[np.float64]

_XYZ = ("x", "y", "z")
_WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")


COMPACT_DROPPED = re.compile(
    r"^(w|wdot|u|i|w_mean|wdot_mean|i_mean)\d+$|^(tau|cmd|est|hp|specific_force|gyro)_"
    r"|^[fm]_wind_")
"""Columns a compact truth leaves out: the rotor internals (true speeds, accelerations, commands
and currents, instantaneous and period means), the propulsion and commanded wrenches, the ideal
IMU values, the online estimator's outputs and the drag part of the external wrench (it is
``fe``/``me`` minus the contact, load, push and mount parts). It keeps the time, the rigid-body
state, the external wrench and those parts, the contact geometry, the wind, the reflex state and
the online detector's flags."""


def truth_table(result: SimResult, *, compact: bool = False) -> Any:
    """The truth as a pandas DataFrame with the columns of the module table.

    Args:
        result: the run.
        compact: leave out the columns matched by :data:`COMPACT_DROPPED`.
    """
    r = result
    cols: dict[str, Any] = {"t": r.t, "t_ns": r.t_ns}
    for i, c in enumerate(("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz")):
        cols[c] = r.state[:, i]
    for i, a in enumerate(_XYZ):
        cols[f"omega_{a}"] = r.state[:, 10 + i]
    _rotor_columns(r, cols)
    _wrench_columns(r, cols)
    _contact_columns(r, cols)
    _online_columns(r, cols)
    if compact:
        cols = {k: v for k, v in cols.items() if not COMPACT_DROPPED.match(k)}
    return pd.DataFrame(cols)


def _rotor_columns(r: SimResult, cols: dict[str, Any]) -> None:
    """The rotor speeds, accelerations, commands and currents, at the tick and as period
    means."""
    nr = r.vehicle.n_rotors
    s, o = r.state, r.out
    for i in range(nr):
        cols[f"w{i}"] = s[:, 13 + i]
    wdot = o[:, OUT.rotor_accel(nr)]
    for i in range(nr):
        cols[f"wdot{i}"] = wdot[:, i]
    for i in range(nr):
        cols[f"u{i}"] = r.command[:, i]
    current = r.rotor_current()
    if current is not None:
        for i in range(nr):
            cols[f"i{i}"] = current[:, i]
    w_mean = r.mean_rotor_speed
    for i in range(nr):
        cols[f"w_mean{i}"] = w_mean[:, i]
    # Δω/Δt over each period (tick 0: the acceleration at t = 0)
    wdot_mean = wdot.copy()
    if r.n > 1:
        wdot_mean[1:] = np.diff(s[:, 13:], axis=0) / r.dt
    for i in range(nr):
        cols[f"wdot_mean{i}"] = wdot_mean[:, i]
    i_mean = r.mean_rotor_current()
    if i_mean is not None:
        for i in range(nr):
            cols[f"i_mean{i}"] = i_mean[:, i]


def _wrench_columns(r: SimResult, cols: dict[str, Any]) -> None:
    """The control wrench, the external wrench and its parts, the mount's, the specific force
    and the body rate the IMU integrates."""
    o = r.out
    for j, c in enumerate(_WRENCH):
        cols[f"tau_{c}"] = o[:, OUT.CONTROL][:, j]
    ext = r.external_wrench
    for j, a in enumerate(_XYZ):
        cols[f"fe_{a}"] = ext[:, j]
    for j, a in enumerate(_XYZ):
        cols[f"me_{a}"] = ext[:, 3 + j]
    parts = {
        "contact": (OUT.MEAN_F_CONTACT, OUT.MEAN_M_CONTACT),
        "wind": (OUT.MEAN_F_WIND, OUT.MEAN_M_WIND),
        "load": (OUT.MEAN_F_LOAD, OUT.MEAN_M_LOAD),
        "push": (OUT.MEAN_F_PUSH, OUT.MEAN_M_PUSH),
    }
    for name, (fs, ms) in parts.items():
        for j, a in enumerate(_XYZ):
            cols[f"f_{name}_{a}"] = o[:, fs][:, j]
        for j, a in enumerate(_XYZ):
            cols[f"m_{name}_{a}"] = o[:, ms][:, j]
    for j, a in enumerate(_XYZ):
        cols[f"f_mount_{a}"] = r.mount[:, j]
    for j, a in enumerate(_XYZ):
        cols[f"m_mount_{a}"] = r.mount[:, 3 + j]
    for j, a in enumerate(_XYZ):
        cols[f"specific_force_{a}"] = o[:, OUT.MEAN_SPECIFIC_FORCE][:, j]
    for j, a in enumerate(_XYZ):
        cols[f"gyro_{a}"] = o[:, OUT.MEAN_OMEGA][:, j]


def _contact_columns(r: SimResult, cols: dict[str, Any]) -> None:
    """Contact flag and count, the force-weighted point (body and world), the plane carrying
    the largest force and the penetration."""
    s, o = r.state, r.out
    touching = o[:, OUT.N_TOUCH] > 0
    cols["contact"] = touching
    cols["n_touch"] = o[:, OUT.N_TOUCH].astype(np.int32)
    point = np.where(touching[:, None], o[:, OUT.CONTACT_POINT], np.nan)
    world = s[:, 0:3] + quat_rotate(s[:, 6:10], np.nan_to_num(point))
    world[~touching] = np.nan
    for j, a in enumerate(_XYZ):
        cols[f"contact_point_{a}"] = point[:, j]
    for j, a in enumerate(_XYZ):
        cols[f"contact_world_{a}"] = world[:, j]
    plane = o[:, OUT.PLANE].astype(np.int32)
    planes = r.scenario.planes
    cols["contact_plane"] = plane
    names = np.array([""] + [p.name for p in planes], dtype=object)
    cols["contact_plane_name"] = names[plane + 1]
    normals = np.vstack([np.full((1, 3), np.nan)] + [p.normal[None, :] for p in planes])
    points = np.vstack([np.full((1, 3), np.nan)] + [p.point[None, :] for p in planes])
    for j, a in enumerate(_XYZ):
        cols[f"plane_n{a}"] = normals[plane + 1, j]
    for j, a in enumerate(_XYZ):
        cols[f"plane_p{a}"] = points[plane + 1, j]
    cols["penetration"] = o[:, OUT.PENETRATION]


def _online_columns(r: SimResult, cols: dict[str, Any]) -> None:
    """The wind, then what the controller, estimator and detector did online."""
    for j, a in enumerate(_XYZ):
        cols[f"wind_{a}"] = r.wind[:, j]
    for j, c in enumerate(_WRENCH):
        cols[f"cmd_{c}"] = r.wrench_command[:, j]
    cols["saturated"] = r.saturated
    cols["reflex"] = r.reflex.astype(object)
    for j, c in enumerate(("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")):
        cols[f"est_{c}"] = r.estimate[:, j]
    for j, a in enumerate(_XYZ):
        cols[f"hp_{a}"] = r.detector[:, j]
    cols["cd"] = r.flags[:, 0]
    cols["cd0"] = r.flags[:, 1]
    cols["detector_contact"] = r.flags[:, 2]
    cols["substeps"] = r.out[:, OUT.SUBSTEPS].astype(np.int32)


def scenario_metadata(result: SimResult) -> dict[str, Any]:
    """JSON-ready description of the run (scenario, seed, rate, environment)."""
    sc = result.scenario
    return {
        "scenario": sc.name,
        "description": sc.description,
        "seed": result.seed,
        "rate_hz": sc.rate_hz,
        "duration_s": sc.duration,
        "vehicle": sc.vehicle.name,
        "fixed": sc.fixed,
        "start_ns": int(result.t_ns[0]) if result.n else 0,
        "planes": [
            {"name": p.name, "point": p.point.tolist(), "normal": p.normal.tolist(),
             "stiffness": p.material.stiffness, "exponent": p.material.exponent,
             "damping": p.material.damping, "restitution": p.material.restitution,
             "friction": p.material.friction}
            for p in sc.planes
        ],
        "applied": [
            {"category": f.category, "profile": f.profile, "t_start": f.t_start,
             "t_end": f.t_end if np.isfinite(f.t_end) else None,
             "force": f.force.tolist(), "point": f.point.tolist()}
            for f in sc.applied
        ],
        "wind": {"mean": np.asarray(sc.wind.mean).tolist(),
                 "turbulence": np.asarray(sc.wind.turbulence).tolist(),
                 "correlation_time": np.asarray(sc.wind.correlation_time).tolist(),
                 "gusts": [{"t_start": g.t_start, "duration": g.duration,
                            "amplitude": np.asarray(g.amplitude).tolist()}
                           for g in sc.wind.gusts]},
        "collisions": result.collisions,
        "motor_current_saturated_samples": result.current_saturated,
        **dict(sc.metadata.items()),
    }


def write_truth(result: SimResult, path: Path, *, single_precision: bool = False,
                compact: bool = False, tx: Transaction | None = None) -> None:
    """Write ``truth.parquet`` atomically.

    Args:
        result: the run.
        path: target file.
        single_precision: store the float columns as float32 (the bundled datasets do, to stay
            small; ``t`` and ``t_ns`` stay exact).
        compact: leave out the columns :data:`COMPACT_DROPPED` matches (rotor internals,
            propulsion and commanded wrenches, ideal IMU values, online estimate and high-pass
            force, drag part); the bundled datasets do.
        tx: the transaction the file belongs to (it appears when that commits, e.g. with its
            log); None writes it in a transaction of its own.

    Raises:
        OutputError: the file cannot be written (nothing of it remains).
    """
    if tx is None:
        with Transaction() as own:
            write_truth(result, path, single_precision=single_precision, compact=compact,
                        tx=own)
        return
    df = truth_table(result, compact=compact)
    if single_precision:
        floats = [c for c in df.columns if df[c].dtype == np.float64 and c != "t"]
        df[floats] = df[floats].astype(np.float32)
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"wrenchid.scenario"] = dumps(scenario_metadata(result), indent=None).encode()
    table = table.replace_schema_metadata(meta)
    float_columns = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    # the tick stamps step by a constant: delta encoding stores them in a few bytes
    pq.write_table(table, tx.reserve(path), compression="zstd", compression_level=9,
                   use_dictionary=False, use_byte_stream_split=float_columns,
                   column_encoding={"t_ns": "DELTA_BINARY_PACKED"})


def _source(topic: str, frame: str = "ned") -> Source:
    return Source(topic=topic, msgtype="wrenchid/simulated", frame=frame,  # type: ignore[arg-type]
                  stamp="header")


def sensor_streams(result: SimResult) -> dict[str, Series]:
    """The logged sensor streams in canonical frames and units (NED/FRD, SI).

    Streams: ``imu``, ``attitude`` (the onboard estimate, IMU rate), ``mocap_attitude``,
    ``position``, ``velocity``, ``rotor_speed``, ``rotor_current`` (when K_q0 is known),
    ``actuator_command`` (commanded rotor speeds, rad/s), ``wrench_command``; with
    ``Scenario.log`` = ``commands`` the normalised thrust commands (unit 1) of
    :func:`wrenchid.sim.faults.normalised_thrust_commands` instead of all four; for a vehicle
    on a F/T sensor ``ft_wrench`` in the **sensor's own frame** (as the sensor logs it; the
    readers move it to the body origin with the vehicle's ``ft_sensor``). Values are the truth
    at the measurement tick, or for the interval-mean sensors (IMU, ESC speeds and currents,
    F/T) its mean over the sample interval ending there, plus the noise and bias the controller
    saw; stamps lag by the sensor latency.
    """
    r = result
    sc = r.scenario
    sens = sc.sensors
    rate = sc.rate_hz
    n = r.n
    t_ns = r.t_ns
    nr = r.vehicle.n_rotors
    out: dict[str, Series] = {}

    def ticks(spec_name: str) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        spec = getattr(sens, spec_name)
        return sample_ticks(n, spec.stride(rate, spec_name), spec.delay_ticks(rate))

    def add(name: str, stamp: NDArray[np.int64], values: FloatArray, topic: str,
            unit: str = "") -> None:
        v = np.ascontiguousarray(values, dtype=np.float64)
        out[name] = Series(name=name, t_ns=t_ns[stamp], values=v,
                           columns=stream_columns(name, v.shape[1]), source=_source(topic),
                           unit=unit)

    s = r.state
    meas = r.measured
    # the streams the controller and the online estimator used are the recorded online samples
    if sens.imu.enabled:
        m, st = ticks("imu")
        add("imu", st, meas["imu"][m], "imu")
    if sens.attitude.enabled:
        m, st = ticks("attitude")
        add("attitude", st, meas["attitude"][m], "imu")
    if sens.mocap.enabled:
        m, st = ticks("mocap")
        sig = sens.mocap.noise_vector(4)
        add("position", st, meas["position"][m], "mocap")
        q = noisy_quaternions(s[m, 6:10], float(sig[3]), r.noise["mocap"][m, 3:])
        add("mocap_attitude", st, _quantise_quat(sens.mocap.resolution, q), "mocap")
    if sens.velocity.enabled:
        m, st = ticks("velocity")
        add("velocity", st, meas["velocity"][m], "mocap")
    speeds = sc.log != "commands"
    if sens.rotor_speed.enabled and speeds:
        m, st = ticks("rotor_speed")
        add("rotor_speed", st, meas["rotor_speed"][m], "esc", "rad/s")
    current = r.mean_rotor_current()
    if sens.rotor_current.enabled and current is not None and speeds:
        m, st = ticks("rotor_current")
        vals = interval_means(current, m, sens.rotor_current.stride(rate, "rotor_current"))
        vals = vals + r.noise["rotor_current"][m] * sens.rotor_current.noise_vector(nr)
        vals = sens.rotor_current.quantise(vals + sens.rotor_current.bias_vector(nr))
        add("rotor_current", st, vals, "esc", "A")
    if sens.command.enabled:
        m, st = ticks("command")
        if speeds:
            add("actuator_command", st, r.command[m], "command", "rad/s")
        else:
            add("actuator_command", st,
                normalised_thrust_commands(sc.nominal or r.vehicle, r.command[m]), "command",
                "1")
        if sc.controller is not None and speeds:
            add("wrench_command", st, r.wrench_command[m], "command")
    ft = r.vehicle.ft_sensor
    if sens.ft.enabled and ft is not None:
        m, st = ticks("ft")
        add("ft_wrench", st, _ft_values(r, ft, m), "ft_sensor")
    return out


def _ft_values(r: SimResult, ft: FtSensor, m: NDArray[np.int64]) -> FloatArray:
    """The F/T sensor's samples at ticks ``m``: the mean mount wrench of each interval in the
    sensor's own axes about its own origin, with noise and bias, quantised."""
    sens = r.scenario.sensors
    w = interval_means(r.mount, m, sens.ft.stride(r.scenario.rate_hz, "ft"))
    if ft.measures == "by_vehicle":
        w = -w
    f_s = w[:, :3] @ ft.rotation  # Rᵀ f_b, row-wise
    m_s = (w[:, 3:] - np.cross(ft.position, w[:, :3])) @ ft.rotation
    vals = np.hstack([f_s, m_s]) + r.noise["ft"][m] * sens.ft.noise_vector(6) \
        + sens.ft.bias_vector(6)
    out: FloatArray = sens.ft.quantise(vals)
    return out


def _quantise_quat(resolution: tuple[float, ...], q: FloatArray) -> FloatArray:
    """Quaternion components rounded to the last resolution entry (the attitude LSB)."""
    step = float(np.asarray(resolution, dtype=float).ravel()[-1])
    if step <= 0:
        return q
    out: FloatArray = np.round(q / step) * step
    return out
