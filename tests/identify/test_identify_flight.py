"""Flight mode: inertia and CoG through eq. (2), k_T or mass from the thrust balance.

Truths: the simulator's excitation flight of the Table IV hexacopter (bundled dataset, with the
simulator's vehicle file as the truth) and, with the shared data, real Crazyflie flights with the
authors' published model.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wrenchid.align import align
from wrenchid.errors import ConfigError, StreamMissing
from wrenchid.identify.api import IdentifyOptions, identify
from wrenchid.identify.flight import FlightOptions, identify_flight
from wrenchid.identify.result import IdentificationResult, ModeResult
from wrenchid.logs import open_log
from wrenchid.recording import ReadOptions
from wrenchid.vehicle import Vehicle, load_vehicle, vehicle_from_dict

ROOT = Path(__file__).resolve().parents[2]
EXCITATION = ROOT / "datasets" / "excitation"
STAND = ROOT / "datasets" / "stand"
LANDING = ROOT / "datasets" / "takeoff_landing"
HEXA = ROOT / "datasets" / "vehicles" / "coaxial_hexacopter.yaml"
_INDEX = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def _flight(directory: Path, vehicle: Vehicle) -> object:
    rec = open_log(directory / "log.mcap", ReadOptions.build(vehicle))
    return align(rec, base="imu")


def _truth(v: Vehicle, key: str) -> float:
    kind, part = key.split(".", 1) if "." in key else (key, "")
    if kind == "inertia":
        return float(v.inertia[_INDEX[part]])
    if kind == "cog":
        return float(v.cog["xyz".index(part)])
    if kind == "mass":
        return v.mass
    _, g, k = key.split(".")
    return float(getattr(v.propulsion[g], k))


@pytest.fixture(scope="module")
def truth() -> Vehicle:
    return load_vehicle(EXCITATION / "vehicle.yaml")


@pytest.fixture(scope="module")
def excitation(truth: Vehicle) -> ModeResult:
    fl = _flight(EXCITATION, truth)
    return identify_flight([fl], truth)  # type: ignore[list-item]


def test_inertia_and_cog_from_the_excitation_flight(excitation: ModeResult,
                                                    truth: Vehicle) -> None:
    """Issue #4: inertia within 3 %, CoG within 0.2 mm, the 95 % intervals contain the truth."""
    for ax in ("xx", "yy", "zz"):
        p = excitation.parameter(f"inertia.{ax}")
        tv = _truth(truth, p.key)
        assert abs(p.value - tv) < 0.03 * tv
        assert p.ci95[0] <= tv <= p.ci95[1]
    for ax in "xyz":
        p = excitation.parameter(f"cog.{ax}")
        tv = _truth(truth, p.key)
        assert abs(p.value - tv) < 2e-4
        assert p.ci95[0] <= tv <= p.ci95[1]
    fit = excitation.fits[-1]
    assert fit.holdout is not None
    assert min(fit.holdout.r2.values()) > 0.95


def test_full_inertia_finds_no_products_of_inertia(truth: Vehicle) -> None:
    fl = _flight(EXCITATION, truth)
    res = identify_flight([fl], truth, FlightOptions(inertia="full"))  # type: ignore[list-item]
    for ax in ("xy", "xz", "yz"):
        p = res.parameter(f"inertia.{ax}")
        # the truth is diagonal; products of inertia resolved to a few 1e-4 kg·m²
        assert p.ci95[0] <= 0.0 <= p.ci95[1]
        assert abs(p.value) < 1e-3


def test_thrust_coefficient_from_the_thrust_balance(truth: Vehicle) -> None:
    """k_T of both groups unknown: 𝓜 a = Σ k_T ω² n with the true mass gives them back."""
    start = truth
    for g in truth.groups:
        start = start.with_propulsion(g, k_t=None)
    fl = _flight(EXCITATION, truth)
    res = identify_flight([fl], start)  # type: ignore[list-item]
    # upper and lower speeds move together in flight: only their thrust-weighted combination
    # is sharp, so check the total thrust at hover speeds
    hover = truth.hover_speeds()
    kt = np.array([res.parameter(f"propulsion.{r.group}.k_t").value for r in truth.rotors])
    thrust = float(np.sum(kt * hover**2))
    assert thrust == pytest.approx(truth.mass * 9.81, rel=0.01)


def test_mass_from_the_thrust_balance(truth: Vehicle) -> None:
    start = replace(truth, mass=2.0)
    fl = _flight(EXCITATION, truth)
    res = identify_flight([fl], start, FlightOptions(hover="mass"))  # type: ignore[list-item]
    p = res.parameter("mass")
    assert p.value == pytest.approx(truth.mass, rel=0.01)


def test_stand_then_flight_in_one_run() -> None:
    """The paper's procedure: propulsion from the stand, then inertia and CoG from flight with
    the identified propulsion (their uncertainty propagated): issue #4's inertia within 3 %,
    CoG within 0.2 mm, the 95 % intervals containing the truth. (I_zz rests on the stand's I_r
    through the I_r ω̇ yaw torque: with the stand's F/T sampled at tick instants, I_r came out
    3 % low and I_zz 2.8 % low, outside its interval.)"""
    start = load_vehicle(HEXA)
    truth = load_vehicle(EXCITATION / "vehicle.yaml")
    res = identify([STAND / "log.mcap", EXCITATION / "log.mcap"], start,
                   IdentifyOptions(topics=("rotor_current=/motor_current:current",)))
    assert [r.mode for r in res.results] == ["stand", "flight"]
    for ax in ("xx", "yy", "zz"):
        p = res.parameter(f"inertia.{ax}")
        tv = _truth(truth, p.key)
        assert abs(p.value - tv) < 0.03 * tv
        assert p.ci95[0] <= tv <= p.ci95[1], (p.key, p.value, p.ci95, tv)
    for ax in "xyz":
        p = res.parameter(f"cog.{ax}")
        tv = _truth(truth, p.key)
        assert abs(p.value - tv) < 2e-4
        assert p.ci95[0] <= tv <= p.ci95[1], (p.key, p.value, p.ci95, tv)
    flight_fit = res.results[1].fits[-1]
    assert "propulsion.upper.i_r" in flight_fit.method["propagated"]
    v = res.vehicle
    assert v.inertia[2, 2] == pytest.approx(res.parameter("inertia.zz").value)
    assert v.propulsion["upper"].k_t == pytest.approx(res.parameter("propulsion.upper.k_t").value)


def test_ground_and_idle_samples_are_excluded() -> None:
    """Take-off and landing flight: the landed phases (the truth's contact flag) are not used."""
    v = load_vehicle(LANDING / "vehicle.yaml")
    fl = _flight(LANDING, v)
    res = identify_flight([fl], v)  # type: ignore[list-item]
    data = res.data[0]
    assert data.excluded["ground_or_idle"] > 0
    tr = pd.read_parquet(LANDING / "truth.parquet")
    t = (tr["t_ns"].to_numpy() - fl.t0_ns) * 1e-9  # type: ignore[attr-defined]
    contact = tr["contact"].to_numpy().astype(bool)
    for lo, hi in data.fit_ranges_s + data.holdout_ranges_s:
        inside = (t >= lo) & (t <= hi)
        assert not np.any(contact[inside])


# ---- the rotor-speed telemetry delay ---------------------------------------------------------

ESC_LATENCY = 0.004
"""The simulated ESC telemetry is stamped 4 ms after its sample interval ends."""


def _excitation_with_esc(directory: Path, esc_rate: float) -> Path:
    """The bundled excitation flight's scenario and seed with ESC telemetry at ``esc_rate``."""
    from wrenchid.sim.output import write_outputs
    from wrenchid.sim.runner import simulate
    from wrenchid.sim.scenarios import build
    from wrenchid.sim.sensors import SensorSuite

    s = SensorSuite()
    sensors = replace(
        s, rotor_speed=replace(s.rotor_speed, rate_hz=esc_rate, latency=ESC_LATENCY),
        rotor_current=replace(s.rotor_current, rate_hz=esc_rate, latency=ESC_LATENCY),
        command=replace(s.command, rate_hz=100.0), mocap=replace(s.mocap, rate_hz=100.0),
        velocity=replace(s.velocity, rate_hz=100.0))
    sc = replace(build("excitation", duration=12.0), rate_hz=500.0, sensors=sensors)
    out = directory / f"esc{esc_rate:g}"
    write_outputs(simulate(sc, seed=102), out, "mcap", single_precision=True,
                  compact_truth=True, exclude=("wrench_command", "attitude"))
    return out


@pytest.fixture(scope="module")
def esc_flights(tmp_path_factory: pytest.TempPathFactory) -> dict[float, Path]:
    base = tmp_path_factory.mktemp("esc")
    return {rate: _excitation_with_esc(base, rate) for rate in (250.0, 100.0, 50.0)}


def _inertia_errors(res: ModeResult, v: Vehicle) -> tuple[list[float], list[bool]]:
    errs, inside = [], []
    for ax in ("xx", "yy", "zz"):
        p = res.parameter(f"inertia.{ax}")
        tv = _truth(v, p.key)
        errs.append(abs(p.value - tv) / tv)
        inside.append(p.ci95[0] <= tv <= p.ci95[1])
    return errs, inside


@pytest.mark.parametrize("rate", [250.0, 100.0, 50.0])
def test_rotor_speed_delay_is_the_latency_plus_half_an_esc_period(
        esc_flights: dict[float, Path], rate: float) -> None:
    """An ESC sample is the mean over its period, stamped 4 ms after it: its centre lags its
    stamp by 4 ms plus half a period, the IMU's (500 Hz, also a period mean) by 1 ms; the delay
    found is the difference, within 0.5 ms. With it, and the IMU side smoothed as the telemetry
    is, every moment of inertia is inside its interval at all three rates; with the stamps as
    logged the lag biases them low by up to 0.7, 2.2 and 4.7 %."""
    d = esc_flights[rate]
    v = load_vehicle(d / "vehicle.yaml")
    fl = _flight(d, v)
    res = identify_flight([fl], v)  # type: ignore[list-item]
    method = next(f for f in res.fits if f.name == "flight.inertia").method
    expected = ESC_LATENCY + 0.5 / rate - 0.5 / 500.0
    assert method["delays"] == ["estimated"]
    assert method["speed_delay_s"][0] == pytest.approx(expected, abs=5e-4)
    errs, inside = _inertia_errors(res, v)
    raw_errs, _ = _inertia_errors(
        identify_flight([fl], v, FlightOptions(delay_s=0.0)), v)  # type: ignore[list-item]
    assert all(inside)
    # measured: the summed |error| of the three moments drops 5.6x at 250 Hz, 3.6x at 100 Hz and
    # 14x at 50 Hz
    assert sum(errs) < 0.5 * sum(raw_errs)
    limit, raw_least = {250.0: (0.003, 0.006), 100.0: (0.014, 0.02), 50.0: (0.007, 0.04)}[rate]
    assert max(errs) < limit and max(raw_errs) > raw_least


def test_a_given_delay_is_used_and_recorded(esc_flights: dict[float, Path]) -> None:
    """A known delay is applied (the fit differs from the stamps as logged and agrees with the
    estimated 8.15 ms within a few hundredths of a percent) and recorded as given."""
    d = esc_flights[100.0]
    v = load_vehicle(d / "vehicle.yaml")
    fl = _flight(d, v)
    given = identify_flight([fl], v, FlightOptions(delay_s=0.008))  # type: ignore[list-item]
    method = next(f for f in given.fits if f.name == "flight.inertia").method
    assert method["delays"] == ["given"] and method["speed_delay_s"] == [0.008]
    raw = identify_flight([fl], v, FlightOptions(delay_s=0.0))  # type: ignore[list-item]
    found = identify_flight([fl], v)  # type: ignore[list-item]
    for ax in ("xx", "yy", "zz"):
        k = f"inertia.{ax}"
        g, r, e = (res.parameter(k).value for res in (given, raw, found))
        assert abs(g - r) > 0.005 * r
        assert g == pytest.approx(e, rel=5e-4)
    with pytest.raises(ConfigError, match="max_delay_s"):
        identify_flight([fl], v, FlightOptions(max_delay_s=-1.0))  # type: ignore[list-item]
    with pytest.raises(ConfigError, match="delay_s"):
        identify_flight([fl], v, FlightOptions(delay_s=float("nan")))  # type: ignore[list-item]


def test_each_log_gets_its_own_delay(esc_flights: dict[float, Path]) -> None:
    """Two flights whose ESC telemetry runs at 250 and 50 Hz: each gets its own delay (5 and
    13 ms), and the pooled inertia stays as close as the better log's alone allows."""
    flights, v = [], None
    for rate in (250.0, 50.0):
        v = load_vehicle(esc_flights[rate] / "vehicle.yaml")
        flights.append(_flight(esc_flights[rate], v))
    assert v is not None
    res = identify_flight(flights, v)  # type: ignore[arg-type]
    method = next(f for f in res.fits if f.name == "flight.inertia").method
    assert method["delays"] == ["estimated", "estimated"]
    got = method["speed_delay_s"]
    assert got[0] == pytest.approx(0.005, abs=5e-4) and got[1] == pytest.approx(0.013, abs=5e-4)
    errs, _ = _inertia_errors(res, v)
    assert max(errs) < 0.015


def test_delay_search_limit_is_reached_and_said(esc_flights: dict[float, Path]) -> None:
    """With a 3 ms search range the 5 ms delay of the 250 Hz flight lies outside: the estimate
    stops at the limit and a warning says so (the grid includes both ends)."""
    d = esc_flights[250.0]
    v = load_vehicle(d / "vehicle.yaml")
    res = identify_flight([_flight(d, v)], v, FlightOptions(max_delay_s=0.003))  # type: ignore[list-item]
    method = next(f for f in res.fits if f.name == "flight.inertia").method
    assert method["speed_delay_s"] == [pytest.approx(0.003, abs=1e-4)]
    assert any("search limit" in w for w in res.warnings)
    none = identify_flight([_flight(d, v)], v, FlightOptions(max_delay_s=0.0))  # type: ignore[list-item]
    method = next(f for f in none.fits if f.name == "flight.inertia").method
    assert method["speed_delay_s"] == [0.0] and method["delays"][0].startswith("not estimated")


def test_delay_is_estimated_without_k_t(esc_flights: dict[float, Path]) -> None:
    """A vehicle file without k_T: the thrust balance gives k_T and the delay is still found on
    eq. (2) (the thrust balance's x and y channels carry no rotor regressor)."""
    d = esc_flights[250.0]
    v = load_vehicle(d / "vehicle.yaml")
    bare = replace(v, propulsion={g: replace(p, k_t=None) for g, p in v.propulsion.items()})
    res = identify_flight([_flight(d, v)], bare)  # type: ignore[list-item]
    method = next(f for f in res.fits if f.name == "flight.inertia").method
    assert method["delays"] == ["estimated"]
    assert method["speed_delay_s"][0] == pytest.approx(0.005, abs=5e-4)


def test_flight_log_without_rotor_speeds_is_refused(truth: Vehicle) -> None:
    fl = _flight(EXCITATION, truth)
    data = {k: v for k, v in fl.data.items()  # type: ignore[attr-defined]
            if k not in ("rotor_speed", "actuator_command")}
    with pytest.raises(StreamMissing, match=r"log\.mcap: flight identification needs rotor "
                                            r"speeds \(stream rotor_speed"):
        identify_flight([replace(fl, data=data)], truth)  # type: ignore[type-var]


def test_flight_log_without_attitude_is_refused_naming_the_stream(truth: Vehicle) -> None:
    fl = _flight(EXCITATION, truth)
    data = {k: v for k, v in fl.data.items() if k != "attitude"}  # type: ignore[attr-defined]
    with pytest.raises(StreamMissing, match=r"log\.mcap: flight identification \(gyro, "
                                            r"accelerometer and attitude\) needs stream\(s\) "
                                            r"attitude, .*present: .*imu.*`topics`"):
        identify_flight([replace(fl, data=data)], truth)  # type: ignore[type-var]


# ---- what the flights do not determine is not written ---------------------------------------

ROTATIONAL_KEYS = ("inertia.xx", "inertia.yy", "inertia.zz", "cog.x", "cog.y", "cog.z")


def _wrong_rotors(v: Vehicle, shift: int = 0, flip: bool = False) -> Vehicle:
    """The vehicle file with its rotor positions listed ``shift`` places off, or every spin
    reversed: the mistakes a vehicle file for a log is prone to."""
    d = v.to_dict()
    positions = [r["position"] for r in d["rotors"]]
    for i, r in enumerate(d["rotors"]):
        r["position"] = positions[(i + shift) % len(positions)]
        if flip:
            r["spin"] = -r["spin"]
    return vehicle_from_dict(d, source="wrong rotors")


def _kept_prior(res: IdentificationResult, start: Vehicle, reason: str) -> None:
    for key in ROTATIONAL_KEYS:
        p = res.parameter(key)
        assert not p.applied and reason in (p.note or ""), (key, p.note)
    assert np.array_equal(res.vehicle.inertia, start.inertia)
    assert np.array_equal(res.vehicle.cog, start.cog)
    rows = {r[0]: r for r in res.summary_rows()}
    assert all(rows[k][1] == "kept prior" for k in ROTATIONAL_KEYS)


def test_a_rotational_model_that_does_not_fit_writes_neither_inertia_nor_cog(
        truth: Vehicle) -> None:
    """The excitation flight with the vehicle file's rotors listed one place off: eq. (2)
    explains less than half of the roll and pitch torque. Its inertia (negative moments) and
    its CoG are reported with the reason; the vehicle file keeps its prior for both (the CoG
    used to be written while the non-physical inertia was not)."""
    start = _wrong_rotors(truth, shift=1)
    res = identify([EXCITATION / "log.mcap"], start, IdentifyOptions(mode="flight"))
    r2 = res.results[0].fits[-1].fit.r2
    assert r2["mx"] < 0.5 and r2["my"] < 0.5
    _kept_prior(res, start, "rotational model does not fit")
    assert any("so they are not written" in w for w in res.warnings)


def test_a_non_physical_inertia_keeps_the_cog_of_its_fit_at_the_prior(truth: Vehicle) -> None:
    """Every spin reversed: the yaw torque runs against the yaw acceleration and eq. (2) still
    fits (R² above 0.9) with a negative I_zz. That inertia is not physical; the CoG of the same
    fit rests on the same wrong model and is not written either."""
    start = _wrong_rotors(truth, flip=True)
    res = identify([EXCITATION / "log.mcap"], start, IdentifyOptions(mode="flight"))
    assert min(res.results[0].fits[-1].fit.r2.values()) > 0.9
    assert res.parameter("inertia.zz").value < 0
    _kept_prior(res, start, "")
    assert res.parameter("cog.x").note == ("not determined by these logs (the inertia of the "
                                           "same fit is not physical); the prior is kept")


# ---- real Crazyflie flights (nanodrone-sysid-benchmark) -------------------------------------

AUTHORS_KT = 3.72e-8
AUTHORS_J = (2.3951e-5, 2.3951e-5, 3.2347e-6)


CRAZYFLIE = ROOT / "datasets" / "vehicles" / "crazyflie21_brushless.yaml"


def crazyflie(with_kt: bool, flip_spins: bool = False) -> Vehicle:
    """The shipped vehicle file of the authors' model (propeller size not given, so no C_T),
    optionally without k_T or with every spin reversed."""
    import yaml

    data = yaml.safe_load(CRAZYFLIE.read_text(encoding="utf-8"))
    if not with_kt:
        del data["propulsion"]["main"]["k_t"]
    if flip_spins:
        for r in data["rotors"]:
            r["spin"] = -r["spin"]
    return vehicle_from_dict(data, source=str(CRAZYFLIE))


@pytest.mark.shared_data
def test_crazyflie_thrust_coefficient_and_inertia(shared_data: Path) -> None:
    """k_T from flight within 10 % of the authors' 3.72e-8 N/(rad/s)² (eRPM / 6 pole pairs)."""
    files = sorted((shared_data / "nanodrone-sysid-benchmark" / "processed" / "train").glob(
        "*.parquet"))
    assert len(files) == 3
    res = identify(files, crazyflie(with_kt=False), IdentifyOptions(mode="flight"))
    # eq. (2) explains little of these flights' torques (R² below 0.2), so its residual says
    # nothing about the telemetry's timing: the delay is not estimated, and that is said
    method = next(f for f in res.results[0].fits if f.name == "flight.inertia").method
    assert method["speed_delay_s"] == [0.0, 0.0, 0.0]
    assert all(n.startswith("not estimated (eq. 2") for n in method["delays"])
    assert sum("delay is not estimated: eq. (2)" in w for w in res.results[0].warnings) == 3
    kt = res.parameter("propulsion.main.k_t")
    assert kt.value == pytest.approx(AUTHORS_KT, rel=0.10)
    assert kt.ci95[0] < kt.value < kt.ci95[1]
    # eq. (2) explains at most R² 0.15 of these torques: the inertia and CoG it gives are
    # reported with the reason, the vehicle file keeps the authors' values, the table says so
    prior = crazyflie(with_kt=False)
    for key in (*ROTATIONAL_KEYS,):
        p = res.parameter(key)
        assert not p.applied and "rotational model does not fit" in (p.note or ""), key
    assert np.array_equal(res.vehicle.inertia, prior.inertia)
    assert np.array_equal(res.vehicle.cog, prior.cog)
    assert kt.applied and res.vehicle.propulsion["main"].k_t == kt.value
    rows = {r[0]: r for r in res.summary_rows()}
    assert all(rows[k][1] == "kept prior" for k in ROTATIONAL_KEYS)
    assert rows["propulsion.main.k_t"][1] == f"{kt.value:.5g}"
    # the two 6e6 eRPM rows of the multisine log are screened out as glitches
    flight = res.results[0]
    assert sum(d.excluded["glitch"] for d in flight.data) >= 2
    for ax in ("xx", "yy", "zz"):
        p = res.parameter(f"inertia.{ax}")
        assert p.std_error > 0 and p.ci95[0] < p.value < p.ci95[1]
        assert p.value > 0
    # the shipped spins are the ones the flights agree with: reversed, the yaw torque runs
    # against the yaw acceleration and I_zz comes out negative
    flipped = identify(files, crazyflie(with_kt=False, flip_spins=True),
                       IdentifyOptions(mode="flight"))
    assert flipped.parameter("inertia.zz").value < 0


def test_undetermined_inertia_and_cog_keep_the_prior(truth: Vehicle) -> None:
    """An estimate the logs do not determine (a 4 cm CoG height ± 12 cm, a moment ± 400 %) is
    reported but not written; determined ones are written."""
    from wrenchid.identify.api import apply_parameters
    from wrenchid.identify.result import ParameterEstimate

    def est(key: str, value: float, se: float) -> ParameterEstimate:
        return ParameterEstimate(key, value, se, (value - 2 * se, value + 2 * se), "", "f")

    res = ModeResult("flight", (est("inertia.xx", 0.004, 0.016), est("inertia.yy", 0.031, 1e-4),
                                est("cog.x", 0.002, 1e-4), est("cog.z", 0.04, 0.12)), (), ())
    v, out = apply_parameters(truth, res)
    assert v.inertia[0, 0] == truth.inertia[0, 0] and v.inertia[1, 1] == 0.031
    assert v.cog[2] == truth.cog[2] and v.cog[0] == 0.002
    applied = {p.key: p.applied for p in out.parameters}
    assert applied == {"inertia.xx": False, "inertia.yy": True, "cog.x": True, "cog.z": False}
    assert sum("not written" in w for w in out.warnings) == 2
