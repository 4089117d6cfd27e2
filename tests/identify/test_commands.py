"""Propulsion from motor commands and flight identification without rotor speeds.

The curves are checked against the autopilots' forward formulas written out here
independently (PX4 ``FunctionMotors::updateValues``' model, ArduPilot's
``calc_thrust_to_pwm``), the identification against synthetic hovers with known thrust_max,
curve and per-rotor effectiveness, and the whole chain on real PX4 and ArduCopter logs.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from wrenchid.align import Flight, align
from wrenchid.errors import DataError, VehicleError
from wrenchid.estimate import control_wrench_from_flight
from wrenchid.estimate.propulsion import command_drive, px4_output_from_thrust, thrust_curve
from wrenchid.frames import GRAVITY
from wrenchid.identify.commands import identify_command_flight
from wrenchid.recording import Recording, Series, Source
from wrenchid.replay import ReplayOptions, run_replay
from wrenchid.vehicle import Vehicle, load_vehicle, vehicle_from_dict

ARM = 0.2


def _quad(**group: float) -> Vehicle:
    a = ARM / math.sqrt(2.0)
    rotors = [{"position": [a, a, 0], "spin": -1}, {"position": [-a, -a, 0], "spin": -1},
              {"position": [a, -a, 0], "spin": 1}, {"position": [-a, a, 0], "spin": 1}]
    return vehicle_from_dict({"name": "quad", "mass": 1.5, "inertia": [0.02, 0.02, 0.035],
                              "rotors": rotors, "propulsion": {"main": dict(group)}})


def _ardupilot_pwm(t: np.ndarray, e: float, spin_min: float, spin_max: float, lo: float,
                   hi: float, v: float = 1.0) -> np.ndarray:
    """ArduPilot's calc_thrust_to_pwm: the thrust demand t through the inverse thrust curve,
    the battery scale 1/v and the spin range (AP_MotorsMulticopter, written out here)."""
    lift_max = v * (1 - e) + e * v * v
    r = ((e - 1) + np.sqrt((1 - e) ** 2 + 4 * e * lift_max * t)) / (2 * e)
    return lo + (hi - lo) * (spin_min + (spin_max - spin_min) * np.clip(r / v, 0, 1))


def _flight(streams: dict[str, tuple[np.ndarray, str, str]], n: int, rate: float,
            params: dict[str, float], fmt: str = "dataflash") -> Flight:
    """A Flight on a uniform grid from arrays (stream: (values, topic, unit))."""
    t_ns = np.arange(n, dtype=np.int64) * round(1e9 / rate)
    series = {}
    for name, (vals, topic, unit) in streams.items():
        vals2 = vals.reshape(n, -1)
        series[name] = Series(name, t_ns, vals2, tuple(f"c{i}" for i in range(vals2.shape[1])),
                              Source(topic, topic, unit=unit, frame="ned"), unit)
    rec = Recording(path=Path(f"synthetic.{fmt}"), format=fmt, streams=series,
                    start_ns=0, end_ns=int(t_ns[-1]), topics=(),
                    metadata={"parameters": params, "layout": fmt})
    return align(rec, base=next(iter(series)))


def test_px4_output_inverts_the_thrust_model() -> None:
    x = np.linspace(0, 1, 101)
    for f in (0.0, 0.25, 0.6, 1.0):
        t = f * x**2 + (1 - f) * x  # THR_MDL_FAC model (motor_params.c)
        assert np.allclose(px4_output_from_thrust(t, f), x, atol=1e-12)
        assert np.allclose(thrust_curve(x, f), t, atol=1e-15)


ARDU = {"MOT_PWM_MIN": 0.0, "MOT_PWM_MAX": 0.0, "RC3_MIN": 999.0, "RC3_MAX": 2000.0,
        "MOT_SPIN_MIN": 0.15, "MOT_SPIN_MAX": 0.95, "MOT_THST_EXPO": 0.65,
        "MOT_BAT_VOLT_MAX": 0.0, "MOT_BAT_VOLT_MIN": 0.0}


@pytest.mark.parametrize("battery", [False, True])
def test_ardupilot_rcou_gives_back_the_thrust_demand(battery: bool) -> None:
    """RCOU made by ArduPilot's forward formula from known demands t: drive and curve return
    t (times lift_max with battery compensation: T is relative to the thrust at V_max)."""
    n = 400
    t = np.linspace(0.05, 0.9, n)[:, None] * np.array([1.0, 0.9, 1.1, 0.95])
    params = dict(ARDU)
    volt = np.full(n, 11.1)
    v = 1.0
    if battery:
        params.update(MOT_BAT_VOLT_MAX=12.6, MOT_BAT_VOLT_MIN=9.9)
        v = 11.1 / 12.6
    pwm = _ardupilot_pwm(np.clip(t, 0, 1), 0.65, 0.15, 0.95, 999.0, 2000.0, v)
    fl = _flight({"actuator_command": (pwm, "RCOU", "us"), "voltage": (volt, "BAT", "V")},
                 n, 10.0, params)
    d = command_drive(fl, 4)
    assert d.model == "ardupilot_pwm"
    lift_max = v * 0.35 + 0.65 * v * v
    assert np.allclose(thrust_curve(d.drive, 0.65), lift_max * np.clip(t, 0, 1), atol=1e-9)
    assert d.parameters["RC3_MIN"] == 999.0 and d.parameters["MOT_THST_EXPO"] == 0.65


def test_ardupilot_mot_pwm_range_wins_when_set() -> None:
    n = 50
    t = np.full((n, 4), 0.4)
    params = {**ARDU, "MOT_PWM_MIN": 1100.0, "MOT_PWM_MAX": 1900.0}
    pwm = _ardupilot_pwm(t, 0.65, 0.15, 0.95, 1100.0, 1900.0)
    fl = _flight({"actuator_command": (pwm, "RCOU", "us")}, n, 10.0, params)
    assert np.allclose(thrust_curve(command_drive(fl, 4).drive, 0.65), 0.4, atol=1e-9)


def test_missing_parameter_is_named() -> None:
    params = {k: v for k, v in ARDU.items() if k != "MOT_SPIN_MIN"}
    fl = _flight({"actuator_command": (np.full((20, 4), 1500.0), "RCOU", "us")}, 20, 10.0, params)
    with pytest.raises(DataError, match=r"synthetic\.dataflash: parameter MOT_SPIN_MIN is missing"):
        command_drive(fl, 4)


def test_command_wrench_needs_thrust_max() -> None:
    fl = _flight({"actuator_command": (np.full((20, 4), 0.5), "actuator_motors", "1")}, 20,
                 100.0, {"THR_MDL_FAC": 0.0}, fmt="ulog")
    with pytest.raises(VehicleError, match=r"propulsion\.main\.thrust_max"):
        control_wrench_from_flight(fl, _quad(torque_ratio=0.02))
    cw = control_wrench_from_flight(fl, _quad(thrust_max=8.0, torque_ratio=0.02))
    assert cw.propulsion == "px4_thrust"
    assert cw.propulsion_parameters["propulsion.main.thrust_max"] == 8.0
    assert np.allclose(cw.tau[:, 2], -4 * 8.0 * 0.5) and np.allclose(cw.tau[:, 3:], 0, atol=1e-12)


def _hover(rng: np.random.Generator, eta: np.ndarray, tmax: float, expo: float,
           seconds: float = 120.0, rate: float = 100.0, swing: float = 0.08) -> Flight:
    """A synthetic hover logged with commands only (PX4 actuator_motors, THR_MDL_FAC 0).

    The controller asks per rotor for the thrust that holds the weight with a slow climb and
    sink of ``swing`` and small random torques; rotor i gives η_i T_max ((1 − e) x + e x²) at
    output x, so its command is the curve's inverse at T_i / (η_i T_max). The accelerometer
    reads the thrust over the mass, the gyro the integral of the torque over the inertia.
    """
    v = _quad(torque_ratio=0.02)
    n = int(seconds * rate)
    t = np.arange(n) / rate
    weight = v.mass * GRAVITY
    collective = weight * (1 + swing * np.sin(2 * np.pi * t / 7.0))
    torque = 0.01 * rng.standard_normal((n, 3))
    arms = np.cross(v.positions, v.axes)
    alloc = np.vstack([v.axes[:, 2], arms[:, 0], arms[:, 1], v.spins * 0.02 * v.axes[:, 2]])
    thrust = np.linalg.solve(alloc, np.column_stack([-collective, torque]).T).T
    command = px4_output_from_thrust(thrust / (eta * tmax), expo)
    true = eta * tmax * thrust_curve(command, expo)
    force = true @ v.axes
    moment = true @ arms + (true * 0.02 * v.spins) @ v.axes
    gyro = np.cumsum(moment / np.diag(v.inertia), axis=0) / rate
    acc = force / v.mass + 0.05 * rng.standard_normal((n, 3))
    quat = np.tile([1.0, 0, 0, 0], (n, 1))
    return _flight({"imu": (np.column_stack([acc, gyro]), "sensor_combined", "m/s^2"),
                    "attitude": (quat, "vehicle_attitude", "1"),
                    "actuator_command": (command, "actuator_motors", "1")}, n, rate,
                   {"THR_MDL_FAC": 0.0}, fmt="ulog")


def test_identify_finds_the_weak_rotor(rng: np.random.Generator) -> None:
    eta_true = np.array([1.0, 0.9, 1.0, 1.0])
    fl = _hover(rng, eta_true, tmax=9.0, expo=0.0)
    res = identify_command_flight([fl], _quad(torque_ratio=0.02), holdout=0.3)
    tmax = res.parameter("propulsion.main.thrust_max")
    # thrust_max of the mean rotor: 9 N x mean η
    assert tmax.value == pytest.approx(9.0 * eta_true.mean(), rel=0.01)
    eta = np.array([r.eta for r in res.rotors])
    assert np.allclose(eta, eta_true / eta_true.mean(), atol=0.02)
    assert [r.rotor for r in res.rotors if r.flagged] == [1]
    assert res.rotors[1].ci95[0] < eta_true[1] / eta_true.mean() < res.rotors[1].ci95[1]


def test_identify_healthy_quad_names_none(rng: np.random.Generator) -> None:
    fl = _hover(rng, np.ones(4), tmax=9.0, expo=0.0)
    res = identify_command_flight([fl], _quad(torque_ratio=0.02))
    assert not any(r.flagged for r in res.rotors)
    assert max(abs(r.eta - 1) for r in res.rotors) < 0.01
    hover = res.hover[0]
    # no hover estimate in this log; the implied command is the weight over 4 thrust_max
    assert hover.autopilot is None
    assert hover.implied == pytest.approx(1.5 * GRAVITY / (4 * 9.0), rel=0.01)


def test_a_same_spin_pair_seen_by_the_yaw_balance_alone_is_no_fault(rng: np.random.Generator
                                                                     ) -> None:
    # rotors 0 and 1 (diagonal, both spin −1) 12 % weaker: no roll or pitch moment, only yaw,
    # which tilted motors or another torque ratio would give as well
    eta_true = np.array([0.88, 0.88, 1.0, 1.0])
    res = identify_command_flight([_hover(rng, eta_true, tmax=9.0, expo=0.0)],
                                  _quad(torque_ratio=0.02))
    eta = np.array([r.eta for r in res.rotors])
    assert np.allclose(eta, eta_true / eta_true.mean(), atol=0.02)      # still measured
    assert not any(r.flagged for r in res.rotors)
    said = [w for w in res.warnings if "yaw balance alone" in w]
    assert len(said) == 2 and all("not taken for a propulsion fault" in w for w in said)


def test_identify_fits_the_curve_when_the_throttle_range_allows(rng: np.random.Generator
                                                                ) -> None:
    fl = _hover(rng, np.ones(4), tmax=9.0, expo=0.4, swing=0.6)
    res = identify_command_flight([fl], _quad(torque_ratio=0.02))
    e = res.parameter("propulsion.main.thrust_expo")
    assert e.value == pytest.approx(0.4, abs=0.03)
    assert e.ci95[0] < 0.4 < e.ci95[1]
    assert res.parameter("propulsion.main.thrust_max").value == pytest.approx(9.0, rel=0.02)
    narrow = identify_command_flight([_hover(rng, np.ones(4), 9.0, 0.0, swing=0.0)],
                                     _quad(torque_ratio=0.02))
    assert any("does not determine the thrust curve" in w for w in narrow.warnings)


PX4_LOG = "px4-ulog-rs/quadrotor_local.ulg"
ARDU_LOG = "rrc_fault_tolerant_control/good_prop_hover_1.BIN"
VEHICLES = Path(__file__).resolve().parents[2] / "datasets" / "vehicles"


def _first_half_then_second(log: Path, vehicle: Vehicle) -> tuple[object, object]:
    """Identify on the first half of the free flight, replay from the held-out start."""
    from wrenchid.identify import IdentifyOptions, identify

    ident = identify([log], vehicle, IdentifyOptions(mode="flight", holdout=0.5))
    start = ident.results[0].data[0].holdout_ranges_s[0][0]
    rep = run_replay(log, ident.vehicle, ReplayOptions(start_s=start))
    return ident, rep


@pytest.mark.shared_data
@pytest.mark.parametrize(("log", "vehicle", "hover_tol"), [
    (PX4_LOG, "px4_generic_quad_x.yaml", 0.05),
    # ArduPilot's ThH was still converging (10 s time constant from 0.4265, learning from 40 s)
    # when the hover learning stopped; its last value lies 7 % above the implied throttle
    (ARDU_LOG, "arducopter_cuav_quad_x.yaml", 0.08),
])
def test_real_command_only_flight(shared_data: Path, log: str, vehicle: str,
                                  hover_tol: float) -> None:
    v = load_vehicle(VEHICLES / vehicle)
    ident, rep = _first_half_then_second(shared_data / log, v)
    res = ident.results[0]  # type: ignore[attr-defined]
    tmax = res.parameter("propulsion.main.thrust_max")
    assert tmax.ci95[0] < tmax.value < tmax.ci95[1] and tmax.relative_error < 0.05
    hover = res.hover[0]
    assert hover.autopilot is not None and abs(hover.difference) < hover_tol
    assert len(res.rotors) == 4 and abs(np.mean([r.eta for r in res.rotors]) - 1) < 1e-9
    bias = rep.bias  # type: ignore[attr-defined]
    assert bias.n_samples > 0
    assert np.all(np.abs(bias.mean[:3]) < 0.05 * v.mass * GRAVITY)
    assert rep.control.propulsion in ("px4_thrust", "ardupilot_pwm")  # type: ignore[attr-defined]


@pytest.mark.shared_data
def test_command_only_log_without_thrust_model(shared_data: Path, cli, tmp_path: Path) -> None:
    log = shared_data / PX4_LOG
    res = cli("replay", log, "--vehicle", VEHICLES / "px4_generic_quad_x.yaml", "-o",
              tmp_path / "out")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "propulsion.main.thrust_max" in lines[0] and str(log) in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.shared_data
def test_missing_parm_for_a_pwm_model(shared_data: Path, cli, tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    import wrenchid.identify.api as api

    real = api.open_log

    def without_spin_min(path: object, options: object) -> Recording:
        rec = real(path, options)  # type: ignore[arg-type]
        params = {k: v for k, v in rec.metadata["parameters"].items() if k != "MOT_SPIN_MIN"}
        return replace(rec, metadata={**rec.metadata, "parameters": params})

    monkeypatch.setattr(api, "open_log", without_spin_min)
    log = shared_data / ARDU_LOG
    res = cli("identify", log, "--vehicle", VEHICLES / "arducopter_cuav_quad_x.yaml",
              "--mode", "flight", "-o", tmp_path / "p.yaml")
    assert res.returncode == 2
    err = [ln for ln in res.stderr.strip().splitlines() if "error" in ln]
    assert len(err) == 1 and "MOT_SPIN_MIN" in err[0] and str(log) in err[0]
    assert not (tmp_path / "p.yaml").exists()
