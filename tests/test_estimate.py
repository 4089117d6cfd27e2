"""The external-wrench estimators of section IV against an independent truth.

The truth is a closed-loop rigid body integrated with scipy's solve_ivp (tests/_wrench_truth.py);
the reference for an estimate is the continuous first-order low-pass of the true wrench, in
closed form for steps (f (1 − e^{−K t})) or integrated on a 50x finer grid for smooth wrenches.
"""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _wrench_truth import Truth, lowpass_truth, simulate, to_flight

from wrenchid.errors import ConfigError, StreamMissing, VehicleError
from wrenchid.estimate import (
    METHODS,
    ChunkedEstimator,
    EstimatorGains,
    EstimatorInput,
    StreamingEstimator,
    bias_report,
    control_wrench_from_flight,
    estimate,
    first_order_coefficients,
)
from wrenchid.recording import Source
from wrenchid.vehicle import PropulsionGroup, Vehicle, load_vehicle

VEHICLES = Path(__file__).resolve().parents[1] / "datasets" / "vehicles"
KF, KM = 50.0, 30.0
DT = 1e-3
T_STEP = 0.4
STEP = np.array([0.8, -0.5, 0.3, 0.01, -0.02, 0.005])  # N, N·m (body FRD)


def step_wrench(t: float) -> np.ndarray:
    return STEP * (t >= T_STEP)


def smooth_wrench(t: float) -> np.ndarray:
    w = 2.0 * np.pi
    return np.array([
        0.5 * np.sin(w * 0.7 * t), 0.3 * np.sin(w * 1.3 * t + 1.0), 0.2 * np.sin(w * 0.4 * t),
        0.005 * np.sin(w * 0.9 * t), 0.004 * np.cos(w * 0.5 * t) - 0.004,
        0.003 * np.sin(w * 1.1 * t),
    ])


@pytest.fixture(scope="module")
def hummingbird() -> Vehicle:
    return load_vehicle(VEHICLES / "hummingbird.yaml")


@pytest.fixture(scope="module")
def step_truth(hummingbird: Vehicle) -> Truth:
    return simulate(hummingbird, 1.2, DT, step_wrench, breaks=[T_STEP])


@pytest.fixture(scope="module")
def smooth_truth(hummingbird: Vehicle) -> Truth:
    # a yaw manoeuvre makes the rotor speeds change quickly (the I_r ω̇ term of (7) matters)
    return simulate(hummingbird, 2.0, DT, smooth_wrench,
                    yaw_rate=lambda t: 1.5 * np.sin(2.0 * np.pi * 0.8 * t), rtol=1e-9,
                    atol=1e-10)


def truth_input(tr: Truth, **over: np.ndarray) -> EstimatorInput:
    fields = {"accel": tr.accel, "gyro": tr.gyro, "attitude": tr.attitude, "tau": tr.tau,
              "velocity": tr.velocity}
    fields.update(over)
    return EstimatorInput(t=tr.t, **fields)


def closed_form_step(t: np.ndarray, k: np.ndarray) -> np.ndarray:
    """f (1 − e^{−K (t − t_s)}) for t >= t_s, (n, 6)."""
    s = np.clip(t - T_STEP, 0.0, None)[:, None]
    return STEP * (t >= T_STEP - 1e-12)[:, None] * (1.0 - np.exp(-k * s))


@pytest.mark.parametrize("method", ["hybrid", "acceleration"])
def test_accelerometer_force_row_is_the_low_pass_of_a_step(
    hummingbird: Vehicle, step_truth: Truth, method: str
) -> None:
    """(14): f̂ = f_e (1 − e^{−K t}) after a force step, up to the first-order-hold bound.

    The accelerometer samples the step at t_s; the exact first-order-hold discretisation
    treats the signal as linear over the preceding interval, so at t_s + j h the estimate is
    ahead of the continuous response by exactly f b₁ e^{−K j h} with b₁ = 1 − (1 − e^{−Kh})/(Kh)
    ≈ Kh/2 (2.5 % of the step at 50 1/s and 1 kHz, decaying with the time constant). Anything
    else (a wrong gain, sign, delay or mass) breaks the bound.
    """
    est = estimate(truth_input(step_truth), hummingbird, EstimatorGains(KF, KM), method)
    k = np.full(3, KF)
    ref = closed_form_step(step_truth.t, np.concatenate([k, k]))[:, :3]
    _, _, b1, _ = first_order_coefficients(KF, DT)
    after = np.clip(step_truth.t - T_STEP, 0.0, None)
    bound = np.abs(STEP[:3]) * float(b1) * np.exp(-KF * after)[:, None]
    bound[step_truth.t < T_STEP - 1e-12] = 0.0
    err = np.abs(est.force - ref)
    assert np.all(err <= bound * (1 + 1e-6) + 1e-9)
    # and the bound is attained: the estimate leads by the first-order-hold ramp
    i_s = round(T_STEP / DT)
    np.testing.assert_allclose(est.force[i_s], STEP[:3] * float(b1), rtol=1e-6)


@pytest.mark.parametrize("method", ["hybrid", "momentum"])
def test_momentum_torque_row_is_the_low_pass_of_a_step(
    hummingbird: Vehicle, step_truth: Truth, method: str
) -> None:
    """(10)-(11) with the corrected sign of (15): m̂ = m_e (1 − e^{−K t}) for a torque step.

    With the printed sign (−m̂ inside the integral) ρ̇ = K(m_e + ρ) grows without bound; with
    the sign of (10) the error is only the linear interpolation of the control torque between
    samples while the controller answers the step through the motors (time constant τ_m =
    20 ms): about h² m̈ / 12 with m̈ ≈ m_e/τ_m², i.e. (h/τ_m)²/12 ≈ 2e-4 of the step; the test
    allows 6e-4.
    """
    est = estimate(truth_input(step_truth), hummingbird, EstimatorGains(KF, KM), method)
    ref = closed_form_step(step_truth.t, np.full(6, KM))[:, 3:]
    err = np.abs(est.torque - ref)
    assert np.all(err.max(axis=0) < 6e-4 * np.abs(STEP[3:]))
    # converged: within 1e-4 of the applied torque after 10 time constants
    late = step_truth.t > T_STEP + 10.0 / KM
    np.testing.assert_allclose(est.torque[late], np.broadcast_to(STEP[3:], est.torque[late].shape),
                               atol=1e-4 * np.abs(STEP[3:]).max())


def test_momentum_force_row_integrates_a_step(hummingbird: Vehicle, step_truth: Truth) -> None:
    """The body-frame momentum observer integrates the accelerometer-free dynamics: a force step
    on a sample instant is reproduced to the interpolation error of the momentum (< 1e-4 of f)."""
    est = estimate(truth_input(step_truth), hummingbird, EstimatorGains(KF, KM), "momentum")
    ref = closed_form_step(step_truth.t, np.full(6, KF))[:, :3]
    assert np.abs(est.force - ref).max() < 1e-4 * np.abs(STEP[:3]).max()


@pytest.mark.parametrize("method", METHODS)
def test_streaming_matches_vectorised(hummingbird: Vehicle, rng: np.random.Generator,
                                      method: str) -> None:
    """The per-sample reference and the vectorised lfilter code agree to 1e-9 (relative to the
    signal's peak), across the block boundaries of the vectorised code (70 000 samples), with
    per-axis gains, a CoG offset and non-trivial inputs on every channel."""
    n = 70_000
    t = np.arange(n) * DT

    def smooth(k: int, scale: float) -> np.ndarray:
        freq = rng.uniform(0.1, 20.0, size=(1, k))
        phase = rng.uniform(0.0, 6.3, size=(1, k))
        return scale * np.sin(2 * np.pi * freq * t[:, None] + phase) + rng.normal(
            scale=0.1 * scale, size=(n, k))

    q = smooth(4, 1.0) + np.array([3.0, 0.0, 0.0, 0.0])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    veh = replace(hummingbird, cog=np.array([0.003, -0.002, 0.01]))
    inp = EstimatorInput(t=t, accel=smooth(3, 5.0), gyro=smooth(3, 2.0), attitude=q,
                         tau=smooth(6, 3.0), velocity=smooth(3, 1.0))
    gains = EstimatorGains([40.0, 50.0, 60.0], [20.0, 30.0, 35.0])
    est = estimate(inp, veh, gains, method)
    ref = np.hstack([est.force, est.torque])
    stream = StreamingEstimator(veh, gains, DT, method)
    out = np.empty_like(ref)
    for i in range(n):
        f, m = stream.step(inp.accel[i], inp.gyro[i], q[i], inp.tau[i], inp.velocity[i])
        out[i, :3], out[i, 3:] = f, m
    scale = np.abs(ref).max(axis=0)
    assert np.all(np.abs(out - ref).max(axis=0) <= 1e-9 * scale)
    # reset() restarts from rest
    stream.reset()
    f0, m0 = stream.step(inp.accel[0], inp.gyro[0], q[0], inp.tau[0], inp.velocity[0])
    assert not f0.any() and not m0.any()


@pytest.mark.parametrize("method", METHODS)
def test_chunked_estimator_equals_the_whole_flight(hummingbird: Vehicle,
                                                   rng: np.random.Generator, method: str) -> None:
    """A flight fed in chunks cut anywhere (one sample, across the vectorised code's internal
    blocks of 65 536, a chunk of two) gives the whole-flight estimate to 1e-12 of its peak, with
    a CoG offset and the acceleration method's carried gyro sample; cut at multiples of the
    internal block, bit for bit (the same operations in the same order)."""
    n = 140_000
    t = np.arange(n) * DT
    q = rng.normal(size=(n, 4)) * 0.05 + np.array([1.0, 0.0, 0.0, 0.0])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    inp = EstimatorInput(t=t, accel=rng.normal(size=(n, 3)), gyro=rng.normal(size=(n, 3)),
                         attitude=q, tau=rng.normal(size=(n, 6)),
                         velocity=rng.normal(size=(n, 3)))
    veh = replace(hummingbird, cog=np.array([0.003, -0.002, 0.01]))
    gains = EstimatorGains([40.0, 50.0, 60.0], [20.0, 30.0, 35.0])
    whole = estimate(inp, veh, gains, method)
    for cuts in ([0, 1, 3, 5000, 65_535, 65_537, 70_000, 139_998, n], [0, 65_536, 131_072, n]):
        chunked = ChunkedEstimator(veh, inp.dt, gains, method)
        parts = [chunked.add(EstimatorInput(t=t[a:b], accel=inp.accel[a:b],
                                            gyro=inp.gyro[a:b], attitude=q[a:b],
                                            tau=inp.tau[a:b], velocity=inp.velocity[a:b]))
                 for a, b in itertools.pairwise(cuts)]
        for name in ("force", "torque"):
            got = np.concatenate([getattr(p, name) for p in parts])
            ref = getattr(whole, name)
            assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max(), name
            if cuts[1] == 65_536:
                np.testing.assert_array_equal(got, ref)


def test_estimators_agree_where_their_assumptions_hold(
    hummingbird: Vehicle, smooth_truth: Truth
) -> None:
    """With exact velocity and no noise, all three estimate the low-pass of the true wrench.

    Tolerances relative to each channel's peak: force rows 1e-4 (the momentum row carries the
    interpolation error of the body momentum during the manoeuvre, ~4e-5); torque rows of the
    momentum observer 3e-4 (the yaw control torque changes with the 20 ms motor lag during the
    yaw manoeuvre and is interpolated linearly between samples: ~1e-4 of the small 3 mN·m yaw
    peak). The acceleration-based torque row needs ω̇ from a backward difference, which lags
    the true angular acceleration by about half a sample: its error is 2e-4 to 2e-2 of the peak
    here, at least 20 times the momentum observer's on every axis. That, and the velocity
    the momentum force row needs (next tests), is why hybrid is the default.
    """
    ref = lowpass_truth(smooth_wrench, smooth_truth.t, KF, KM)
    peak = np.abs(ref).max(axis=0)
    skip = smooth_truth.t > 0.2  # the 5 ms start-up of the controller is not the point here
    errs = {}
    for method in METHODS:
        est = estimate(truth_input(smooth_truth), hummingbird, EstimatorGains(KF, KM), method)
        err = np.abs(np.hstack([est.force, est.torque]) - ref)[skip].max(axis=0) / peak
        errs[method] = err
        assert np.all(err[:3] < 1e-4), (method, err)
    assert np.all(errs["hybrid"][3:] < 3e-4)
    assert np.all(errs["momentum"][3:] < 3e-4)
    np.testing.assert_array_equal(errs["hybrid"][:3], errs["acceleration"][:3])
    np.testing.assert_array_equal(errs["hybrid"][3:], errs["momentum"][3:])
    assert np.all(errs["acceleration"][3:] > 20.0 * errs["momentum"][3:])


def test_hybrid_force_beats_momentum_with_motion_capture_velocity(
    hummingbird: Vehicle, smooth_truth: Truth, rng: np.random.Generator
) -> None:
    """Why not the momentum force row: it needs ṙ, which in practice is motion capture.

    Accelerometer noise 0.05 m/s² per sample enters the hybrid force row low-passed: its
    standard deviation is 𝓜 σ_a sqrt(Kh/2) ≈ 0.0043 N. Motion-capture velocity at 250 Hz with
    5 mm/s noise enters the momentum residual *unfiltered*, multiplied by K𝓜 (the residual is
    K(p − ...)): about K𝓜 σ_v ≈ 0.14 N. The test requires the momentum row to be at least 10
    times worse and the hybrid row within 30 % of its predicted noise.
    """
    tr = smooth_truth
    n = tr.t.shape[0]
    accel = tr.accel + rng.normal(scale=0.05, size=(n, 3))
    hold = (np.arange(n) // 4) * 4  # 250 Hz samples held on the 1 kHz grid
    vel = (tr.velocity + rng.normal(scale=0.005, size=(n, 3)))[hold]
    ref = lowpass_truth(smooth_wrench, tr.t, KF, KM)[:, :3]
    keep = tr.t > 0.2
    noise = {}
    for method in ("hybrid", "momentum"):
        est = estimate(truth_input(tr, accel=accel, velocity=vel), hummingbird,
                       EstimatorGains(KF, KM), method)
        noise[method] = (est.force - ref)[keep].std(axis=0)
    predicted = hummingbird.mass * 0.05 * np.sqrt(KF * DT / 2.0)
    np.testing.assert_allclose(noise["hybrid"], predicted, rtol=0.3)
    assert np.all(noise["momentum"] > 10.0 * noise["hybrid"])


def test_momentum_needs_velocity(hummingbird: Vehicle, smooth_truth: Truth) -> None:
    """Without velocity or position the momentum estimator refuses, naming what is missing; the
    hybrid estimator needs neither. With position only the velocity is differentiated."""
    fl = to_flight(smooth_truth, streams=("imu", "attitude", "rotor_speed"))
    with pytest.raises(StreamMissing, match="velocity") as info:
        estimate(fl, hummingbird, method="momentum")
    assert "hybrid" in str(info.value)
    est = estimate(fl, hummingbird, method="hybrid")
    assert np.isfinite(est.force).all()
    fl_pos = to_flight(smooth_truth, streams=("imu", "attitude", "rotor_speed", "position"))
    est_pos = estimate(fl_pos, hummingbird, method="momentum")
    ref = lowpass_truth(smooth_wrench, smooth_truth.t, KF, KM)[:, :3]
    # central differences of an exact position: error O(h² r⃛), well under 1 % of the 0.5 N peak
    assert np.abs(est_pos.force - ref)[smooth_truth.t > 0.2].max() < 5e-3


def test_yaw_torque_models_of_fig15(hummingbird: Vehicle, smooth_truth: Truth) -> None:
    """Fig. 15: the yaw torque from rotor speeds only misses I_r ω̇; adding it (ω̇ from the
    measured speeds) or using the motor currents of (8) recovers the true yaw torque.

    The truth's currents satisfy (8) exactly for the true rotor torque k_Q ω² + I_r ω̇, so the
    current model is exact up to the estimator's own discretisation; speed-accel differentiates
    the sampled speeds (central differences, O(h²)). In this manoeuvre the rotor acceleration
    torque is several percent of the yaw channel's peak.
    """
    fl = to_flight(smooth_truth)
    ref = lowpass_truth(smooth_wrench, smooth_truth.t, KF, KM)[:, 5]
    keep = smooth_truth.t > 0.2
    rms = {}
    for model in ("speed", "speed-accel", "current"):
        est = estimate(fl, hummingbird, EstimatorGains(KF, KM), "hybrid", model)
        rms[model] = float(np.sqrt(np.mean((est.torque[keep, 2] - ref[keep]) ** 2)))
    peak = np.abs(ref).max()
    assert rms["speed"] > 0.02 * peak
    assert rms["speed-accel"] < 0.1 * rms["speed"]
    assert rms["current"] < 1e-3 * peak


def test_cog_offset_gravity_torque(hexacopter_path: object) -> None:
    """m_g = 𝓜 g S(r_g) Rᵀe3 of (2) is removed: the Table IV hexacopter's CoG offset produces
    about 0.011 N·m of gravity torque even when level; with no external torque the estimate
    must stay below 1 % of that, starting tilted by 10 degrees. (The acceleration-based row is
    checked once the levelling manoeuvre is over: its numerical ω̇ lags during it.)"""
    veh = load_vehicle(hexacopter_path)  # type: ignore[arg-type]
    half = np.radians(10.0) / 2
    tr = simulate(veh, 1.0, DT, q0=(np.cos(half), np.sin(half), 0.0, 0.0), rtol=1e-9,
                  atol=1e-10)
    mg = veh.mass * 9.81 * np.linalg.norm(np.cross(veh.cog, [0.0, 0.0, 1.0]))
    assert mg > 0.01
    for method in METHODS:
        est = estimate(truth_input(tr), veh, EstimatorGains(KF, KM), method)
        settled = tr.t > (0.6 if method == "acceleration" else 0.2)
        assert np.abs(est.torque[settled]).max() < 0.01 * mg, method


def test_bias_report_finds_a_mass_error(hummingbird: Vehicle, step_truth: Truth) -> None:
    """A vehicle file 2 % heavy than the truth biases f̂_z by Δ𝓜 a_z ≈ −Δ𝓜 g in hover."""
    heavy = replace(hummingbird, mass=hummingbird.mass * 1.02)
    still = step_truth.t < T_STEP
    est = estimate(truth_input(step_truth), heavy, EstimatorGains(KF, KM))
    rep = bias_report(est, still)
    expected = 0.02 * hummingbird.mass * float(np.mean(step_truth.accel[still, 2][100:]))
    np.testing.assert_allclose(rep.mean[2], expected, rtol=0.02)
    assert abs(rep.mean[0]) < 1e-3 and rep.n_samples > 0
    assert rep.to_dict()["mean"]["fe_z"] == pytest.approx(rep.mean[2])


def test_gains_validation() -> None:
    g = EstimatorGains(50, [10, 20, 30])
    np.testing.assert_array_equal(g.k_force, [50, 50, 50])
    np.testing.assert_array_equal(g.k_torque, [10, 20, 30])
    for bad in (0.0, -1.0, float("nan"), [1.0, 2.0]):
        with pytest.raises(ConfigError, match="k_force"):
            EstimatorGains(bad, 30)


def test_control_wrench_needs_rotor_speeds_and_coefficients(
    hummingbird: Vehicle, smooth_truth: Truth
) -> None:
    fl = to_flight(smooth_truth, streams=("imu", "attitude"))
    with pytest.raises(StreamMissing, match="rotor speeds") as info:
        control_wrench_from_flight(fl, hummingbird)
    assert "streams present: attitude, imu" in str(info.value)
    bare = replace(hummingbird, propulsion={"main": PropulsionGroup()})
    with pytest.raises(VehicleError, match=r"propulsion\.main\.k_t"):
        control_wrench_from_flight(to_flight(smooth_truth), bare)
    with pytest.raises(StreamMissing, match="rotor_current"):
        control_wrench_from_flight(to_flight(smooth_truth, streams=("imu", "attitude",
                                                                    "rotor_speed")),
                                   hummingbird, "current")


def test_commanded_speeds_fallback_is_reported(hummingbird: Vehicle, smooth_truth: Truth) -> None:
    fl = to_flight(smooth_truth, streams=("imu", "attitude"))
    data = dict(fl.data)
    data["actuator_command"] = smooth_truth.rotor_speed
    fl = replace(fl, data=data, sources={**fl.sources, "actuator_command": Source(
        "/cmd", "actuator_msgs/msg/Actuators", unit="rad/s")})
    cw = control_wrench_from_flight(fl, hummingbird)
    assert cw.source == "actuator_command"
    assert any("commanded speeds" in n for n in cw.notes)
    ref = hummingbird.control_wrench(smooth_truth.rotor_speed)
    np.testing.assert_allclose(cw.tau, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_fast_control_wrench_equals_the_vehicle_model(hexacopter_path: object,
                                                      rng: np.random.Generator) -> None:
    """The column-wise control wrench used for long logs is Vehicle.control_wrench, eqs.
    (5)-(8), to rounding, for every torque model, with rotor axes tilted off the vertical."""
    from wrenchid.estimate import fast_control_wrench
    from wrenchid.vehicle import Rotor

    veh = load_vehicle(hexacopter_path)  # type: ignore[arg-type]
    tilted = []
    for r in veh.rotors:
        axis = r.axis + rng.normal(scale=0.2, size=3)
        tilted.append(Rotor(r.position, axis / np.linalg.norm(axis), r.spin, r.diameter, r.group))
    veh = replace(veh, rotors=tuple(tilted))
    n = 5000
    speeds = rng.uniform(150.0, 1100.0, size=(n, 6))
    accel = rng.normal(scale=2000.0, size=(n, 6))
    current = rng.uniform(0.0, 4.0, size=(n, 6))
    for kw in ({}, {"rotor_accel": accel}, {"rotor_current": current}):
        ref = veh.control_wrench(speeds, **kw)
        got = fast_control_wrench(veh, speeds, **kw)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
