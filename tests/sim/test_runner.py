"""The simulation loop: determinism, sensors, truth bookkeeping, and each scenario's physics."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from wrenchid.errors import ConfigError
from wrenchid.frames import GRAVITY, quat_to_matrix
from wrenchid.sim.physics import OUT
from wrenchid.sim.runner import simulate
from wrenchid.sim.scenarios import build, stand_vehicle
from wrenchid.sim.sensors import SensorSpec, interval_means
from wrenchid.sim.trajectory import Trajectory, Waypoint
from wrenchid.sim.truth import sensor_streams, truth_table
from wrenchid.sim.wind import WindModel
from wrenchid.vehicle import load_vehicle

sys.path.insert(0, str(Path(__file__).parent))
from motor_closed_form import run_means


def _numeric(df):
    return {c: df[c].to_numpy() for c in df.select_dtypes(include=[np.number, bool]).columns}


def test_same_seed_gives_byte_identical_truth():
    a = truth_table(simulate(build("wind-wall", duration=2.0), seed=11))
    b = truth_table(simulate(build("wind-wall", duration=2.0), seed=11))
    c = truth_table(simulate(build("wind-wall", duration=2.0), seed=12))
    na, nb, nc = _numeric(a), _numeric(b), _numeric(c)
    assert na.keys() == nb.keys()
    for k in na:
        assert na[k].tobytes() == nb[k].tobytes(), k
    assert (a["reflex"] == b["reflex"]).all()
    # another seed changes the turbulence and the noise the controller saw
    assert na["wind_x"].tobytes() != nc["wind_x"].tobytes()
    assert na["x"].tobytes() != nc["x"].tobytes()


def test_external_wrench_is_the_sum_of_its_parts():
    df = truth_table(simulate(build("multi-collision", duration=24.0), seed=1))
    for axis in "xyz":
        parts = sum(df[f"f_{p}_{axis}"] for p in ("contact", "wind", "load", "push", "mount"))
        np.testing.assert_allclose(df[f"fe_{axis}"], parts, rtol=1e-12, atol=1e-12)
    assert (df["contact"] == (df["n_touch"] > 0)).all()
    touching = df["contact"].to_numpy()
    assert np.isnan(df["contact_point_x"].to_numpy()[~touching]).all()
    assert (df["contact_plane"].to_numpy()[~touching] == -1).all()


def test_noiseless_sensors_show_the_truth_with_their_latency():
    sc = build("hover", duration=1.0)
    sensors = sc.sensors.noiseless()
    sensors = replace(sensors, rotor_speed=replace(sensors.rotor_speed, latency=0.004))
    r = simulate(replace(sc, sensors=sensors), seed=0)
    s = sensor_streams(r)
    imu = s["imu"]
    # at the loop rate the IMU's sample is the mean over the period that ended at its tick
    np.testing.assert_array_equal(imu.values[:, :3], r.out[:, OUT.MEAN_SPECIFIC_FORCE])
    np.testing.assert_array_equal(imu.values[:, 3:], r.out[:, OUT.MEAN_OMEGA])
    # and the truth's IMU columns are those means
    df = truth_table(r)
    np.testing.assert_array_equal(
        df[["specific_force_x", "specific_force_y", "specific_force_z"]].to_numpy(),
        imu.values[:, :3])
    np.testing.assert_array_equal(df[["gyro_x", "gyro_y", "gyro_z"]].to_numpy(), imu.values[:, 3:])
    # rotor speeds at 500 Hz, stamped 4 ms after they were measured: the mean speed over the
    # 2 ms before the measurement, the exact first-order response averaged over its two
    # periods (RK4's quadrature agrees to 1.6e-7 of the speed changes, < 1e-6 rad/s here)
    rs = s["rotor_speed"]
    dt_ns = round(r.dt * 1e9)
    ticks = (rs.t_ns - r.t_ns[0]) // dt_ns
    np.testing.assert_array_equal(np.diff(ticks), 2)
    j = ticks - 4
    mean_w = run_means(r)["w"]
    window = np.where((j >= 1)[:, None], 0.5 * (mean_w[j] + mean_w[np.maximum(j - 1, 0)]),
                      mean_w[j])
    np.testing.assert_allclose(rs.values, window, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(rs.values, interval_means(r.mean_rotor_speed, j, 2))
    # a hovering IMU: the specific force is −g along body z
    assert np.median(imu.values[:, 2]) == pytest.approx(-GRAVITY, abs=1e-3)


def test_sensor_noise_has_the_configured_spread():
    r = simulate(build("hover", duration=2.0), seed=4)
    s = sensor_streams(r)
    imu_err = s["imu"].values - np.hstack([r.out[:, OUT.MEAN_SPECIFIC_FORCE],
                                           r.out[:, OUT.MEAN_OMEGA]])
    spec = r.scenario.sensors.imu
    np.testing.assert_allclose(imu_err.std(axis=0), spec.noise, rtol=0.05)
    np.testing.assert_allclose(imu_err.mean(axis=0), spec.bias, atol=4 * 0.05 / math.sqrt(2000))


def test_a_rate_that_does_not_divide_the_tick_is_refused():
    sc = build("hover", duration=0.5)
    sc = replace(sc, sensors=replace(sc.sensors, mocap=SensorSpec(300.0)))
    with pytest.raises(ConfigError, match="sensor mocap: expected a rate that divides"):
        simulate(sc)


def test_hover_holds_position():
    r = simulate(build("hover", duration=5.0), seed=2)
    assert np.abs(r.state[-1000:, 0:3] - [0, 0, -1]).max() < 0.02
    assert r.collisions == 0
    # no external wrench acts: the online estimate stays near zero (sensor bias and noise)
    assert np.abs(r.estimate[-1000:, :3]).max() < 0.3


def test_wall_impact_at_the_commanded_speed_on_the_front_face():
    r = simulate(build("wall", reaction="bounce", speed=1.0), seed=0)
    df = truth_table(r)
    first = int(np.argmax(df["contact"].to_numpy()))
    assert df["contact_plane_name"][first] == "wall"
    # the Table III cascade tracks the 1 m/s cruise to within 1 %
    assert r.state[first - 1, 3] == pytest.approx(1.0, rel=0.01)
    assert df["t"][first] == pytest.approx(r.scenario.metadata["reference_contact_time"], abs=0.1)
    # the level box touches with its front face: body x = 0.27 m, world x = 1 m
    assert df["contact_point_x"][first] == pytest.approx(0.27, abs=1e-9)
    assert df["contact_world_x"][first] == pytest.approx(1.0, abs=2e-3)
    np.testing.assert_allclose([df["plane_nx"][first], df["plane_px"][first]], [-1.0, 1.0])
    # the wall pushes back along −x, and the online detector saw it within 5 ms
    assert df["f_contact_x"].min() < -50.0
    cd = df["cd"].to_numpy()
    assert 0 <= df["t"][int(np.argmax(cd))] - df["t"][first] <= 0.005
    assert r.collisions == 1
    # the bounce reflex took the vehicle away from the wall
    assert r.state[-1, 0] < 1.0 - 0.27 - 0.3


def test_load_appears_as_a_body_force_from_its_start():
    """A 0.1 kg load hung from t = 2 s: the truth's load force of a tick is its mean over the
    period ending there, zero up to the tick at 2 s (the load acts from then on), then the
    world force 𝓜_l g e3 in body axes, Rᵀ at mid-period to O(ω̇ Δt²) (4e-8 N here as the
    vehicle pitches to the new load), and exactly the instantaneous Rᵀ f at the tick in
    ``out``."""
    r = simulate(build("load", duration=4.0), seed=0)
    df = truth_table(r)
    t = df["t"].to_numpy()
    before = t < 2.0 + 0.5 * r.dt
    assert (df["f_load_z"][before] == 0).all()
    rot = quat_to_matrix(r.state[:, 6:10])
    load = [0.0, 0.0, 0.1 * GRAVITY]
    k = np.flatnonzero(~before)
    rot_mid = _mid_rotation(r.state[k - 1, 6:10], r.state[k, 6:10])
    np.testing.assert_allclose(df[["f_load_x", "f_load_y", "f_load_z"]].to_numpy()[k],
                               np.einsum("nji,j->ni", rot_mid, load), atol=1e-6)
    at_tick = t >= 2.0 - 0.5 * r.dt
    np.testing.assert_allclose(r.out[at_tick, OUT.F_LOAD],
                               np.einsum("nji,j->ni", rot[at_tick], load), atol=1e-12)


def test_takeoff_and_landing_phases():
    r = simulate(build("takeoff-landing"), seed=0)
    df = truth_table(r)
    on_floor = (df["contact_plane_name"] == "floor").to_numpy()
    t = df["t"].to_numpy()
    # the reference starts and ends 5 cm below the resting height: the vehicle sits on the floor
    # until the take-off reference rises, and is down before the motors are disarmed
    assert on_floor[t < 2.05].all()
    assert not on_floor[(t > 4.0) & (t < 10.0)].any()
    assert on_floor[t > 12.0].all()
    # resting on the floor the ground carries the weight, the motors being off
    fz = df["fe_z"].to_numpy()
    assert fz[t > 13.0].mean() == pytest.approx(-r.vehicle.mass * GRAVITY, rel=1e-3)
    assert set(df["reflex"][t < 1.0]) == {"disarmed"}


def test_multi_collision_hits_the_wall_three_times_and_is_pushed_twice():
    r = simulate(build("multi-collision"), seed=0)
    df = truth_table(r)
    assert r.collisions == 3
    push = np.linalg.norm(df[["f_push_x", "f_push_y", "f_push_z"]].to_numpy(), axis=1)
    t = df["t"].to_numpy()
    assert push[(t > 20.9) & (t < 21.3)].max() == pytest.approx(2.5, rel=1e-3)
    assert push[(t > 23.4) & (t < 23.8)].max() == pytest.approx(2.5, rel=1e-3)
    assert push[t < 20.9].max() == 0.0
    assert "bounce" in set(df["reflex"])


def test_ft_stand_holds_the_vehicle_and_logs_currents():
    r = simulate(build("ft-stand", duration=10.0), seed=0)
    assert np.all(r.state[:, :13] == r.state[0, :13])
    current = r.rotor_current()
    assert current is not None
    assert r.current_saturated == 0
    # driving currents while the speeds hold; braking on the ramps down draws negative current
    steady = (r.state[:, 13:] > 200.0) & (np.abs(r.out[:, OUT.rotor_accel(6)]) < 1.0)
    assert steady.sum() > 1000
    assert np.all(current[steady] > 0.0)
    assert current.min() < 0.0
    s = sensor_streams(r)
    assert {"ft_wrench", "rotor_current", "rotor_speed", "actuator_command"} <= set(s)
    # motors off for the first two seconds, for taring the sensor
    assert np.all(r.command[r.t < 2.0] == 0.0)


def test_stand_sensors_report_the_means_of_their_intervals():
    """A noiseless stand with the ESC telemetry at 250 Hz (stride 2) and the F/T at 500 Hz:
    every F/T sample is −(B mean(ω²) + B_r Δω/h + gravity) of its period, every ESC speed and
    current the mean of its 4 ms interval, from the exact first-order response of the motors
    (motor_closed_form; RK4 agrees to 1.6e-7 of the speed steps). The truth's f_mount_*,
    w_mean*, wdot_mean* and i_mean* columns are those period means."""
    from wrenchid.frames import transform_wrench

    sc = build("ft-stand", duration=6.0)
    sens = sc.sensors.noiseless()
    sens = replace(sens, rotor_speed=replace(sens.rotor_speed, rate_hz=250.0),
                   rotor_current=replace(sens.rotor_current, rate_hz=250.0))
    r = simulate(replace(sc, sensors=sens), seed=0)
    v = r.vehicle
    cf = run_means(r)
    weight = np.array([0.0, 0.0, v.mass * GRAVITY])
    tau = v.control_wrench(np.sqrt(cf["w2"]), rotor_accel=cf["wdot"])
    mount = -(tau + np.concatenate([weight, np.cross(v.cog, weight)]))
    df = truth_table(r)
    names = [f"f_mount_{a}" for a in "xyz"] + [f"m_mount_{a}" for a in "xyz"]
    scale = np.abs(mount).max(axis=0)
    np.testing.assert_allclose(df[names].to_numpy(), mount, rtol=0, atol=1e-6 * scale.max())
    # the current's tolerance: where it changes sign inside a period (braking on the ramps),
    # the odd extension of (8) has a kink and RK4's quadrature is good to 2e-5 of the peak
    tol = {"w": 1e-6, "wdot": 1e-6, "current": 5e-5}
    for key, col in (("w", "w_mean"), ("wdot", "wdot_mean"), ("current", "i_mean")):
        got = df[[f"{col}{i}" for i in range(6)]].to_numpy()
        np.testing.assert_allclose(got, cf[key], rtol=0,
                                   atol=tol[key] * np.abs(cf[key]).max())
    s = sensor_streams(r)
    dt_ns = round(r.dt * 1e9)
    ft = s["ft_wrench"]
    j = (ft.t_ns - r.t_ns[0]) // dt_ns
    np.testing.assert_array_equal(j, np.arange(r.n))
    f_b, m_b = transform_wrench(ft.values[:, :3], ft.values[:, 3:], v.ft_sensor.rotation,
                                v.ft_sensor.position)
    np.testing.assert_allclose(np.hstack([f_b, m_b]), mount, rtol=0, atol=1e-6 * scale.max())
    for name, key in (("rotor_speed", "w"), ("rotor_current", "current")):
        st = s[name]
        j = (st.t_ns - r.t_ns[0]) // dt_ns - 1  # 2 ms late
        assert np.all(j % 2 == 0)
        window = 0.5 * (cf[key][j] + cf[key][np.maximum(j - 1, 0)])
        window[j == 0] = cf[key][0]
        np.testing.assert_allclose(st.values, window, rtol=0,
                                   atol=tol[key] * np.abs(cf[key]).max())
    # the ramps make the difference: the tick instant's current (left-limit ω̇) is not the mean
    inst = r.rotor_current()
    assert inst is not None
    assert np.abs(inst - cf["current"]).max() > 0.01 * np.abs(cf["current"]).max()


def test_stand_vehicle_flips_k_q1_only_where_eq_8_cannot_reach_the_torque(
        hexacopter_path, hummingbird_path):
    hexa = load_vehicle(hexacopter_path)
    flipped = stand_vehicle(hexa)
    for name in ("upper", "lower"):
        assert flipped.propulsion[name].k_q1 == -hexa.propulsion[name].k_q1 > 0
        assert flipped.propulsion[name].k_q0 == hexa.propulsion[name].k_q0
    bird = load_vehicle(hummingbird_path)
    assert stand_vehicle(bird).propulsion == bird.propulsion


def test_excitation_moves_all_three_axes():
    r = simulate(build("excitation", duration=12.0), seed=0)
    w = r.state[r.t > 3.0, 10:13]
    assert np.all(w.std(axis=0) > 0.2)
    assert r.saturated.mean() < 0.05


def test_trajectory_is_smooth_and_passes_its_waypoints():
    tr = Trajectory.of([Waypoint(1.0, (0, 0, -1)), Waypoint(3.0, (1, 2, -1), (0.5, 0, 0), 0.3),
                        Waypoint(4.0, (2, 2, -1.5))])
    t = np.linspace(0.0, 5.0, 50001)
    p, v, a, yaw = tr.sample(t)
    np.testing.assert_allclose(tr.sample([3.0])[0][0], [1, 2, -1], atol=1e-12)
    np.testing.assert_allclose(tr.sample([3.0])[1][0], [0.5, 0, 0], atol=1e-12)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(p, dt, axis=0)[1:-1], v[1:-1], atol=2e-4)
    np.testing.assert_allclose(np.gradient(v, dt, axis=0)[1:-1], a[1:-1], atol=2e-3)
    assert yaw[-1] == 0.0 and yaw[30000] == pytest.approx(0.3)


def test_turbulence_statistics():
    wind = WindModel.make(mean=(1.0, 0.0, 0.0), turbulence=(0.5, 0.5, 0.2),
                          correlation_time=(1.0, 1.0, 0.5))
    v = wind.sample(400000, 0.01, np.random.default_rng(0))
    np.testing.assert_allclose(v.mean(axis=0), [1.0, 0.0, 0.0], atol=0.05)
    np.testing.assert_allclose(v.std(axis=0), [0.5, 0.5, 0.2], rtol=0.05)
    # Gauss–Markov: the autocorrelation at one correlation time is e^-1
    x = v[:, 1] - v[:, 1].mean()
    lag = 100
    rho = float(x[:-lag] @ x[lag:] / (x @ x))
    assert rho == pytest.approx(math.exp(-1.0), abs=0.03)


def test_bad_scenarios_are_refused(hummingbird_path):
    with pytest.raises(ConfigError, match="scenario: expected one of"):
        build("tornado")
    with pytest.raises(ConfigError, match="ft_sensor"):
        build("ft-stand", load_vehicle(hummingbird_path))
    with pytest.raises(ConfigError, match="`reaction`"):
        build("wall", reaction="panic")
    with pytest.raises(ConfigError, match="`duration`"):
        build("hover", duration=-1.0)


def _mid_rotation(q_a, q_b):
    """(n, 3, 3) rotation half-way between two attitudes: slerp at ½ is the normalised sum of
    the two quaternions taken in the same hemisphere."""
    q_b = np.where((np.sum(q_a * q_b, axis=1) < 0.0)[:, None], -q_b, q_b)
    q = q_a + q_b
    return quat_to_matrix(q / np.linalg.norm(q, axis=1)[:, None])


def _check_imu_against_the_motion(r, imu, stride, atol_acc, atol_gyro):
    """The IMU's sample j (measured over ticks j − stride .. j) against the true motion over its
    interval T: the world velocity increment Δv/T = R_mid a + g e3, and the rotation over the
    interval R_aᵀ R_b = exp(S(ω̄ T)). Both hold to O(T²) (the attitude changes inside the
    interval), which is what the tolerances allow."""
    dt = r.dt
    period = stride * dt
    ticks = np.arange(stride, r.n, stride)
    a, b = ticks - stride, ticks
    gravity = np.array([0.0, 0.0, GRAVITY])
    rot_mid = _mid_rotation(r.state[a, 6:10], r.state[b, 6:10])
    dv = (r.state[b, 3:6] - r.state[a, 3:6]) / period
    sample = imu.values[b // stride] if imu.values.shape[0] != r.n else imu.values[b]
    np.testing.assert_allclose(dv, np.einsum("nij,nj->ni", rot_mid, sample[:, :3]) + gravity,
                               atol=atol_acc)
    from scipy.spatial.transform import Rotation

    rot = quat_to_matrix(r.state[:, 6:10])
    rel = np.einsum("nji,njk->nik", rot[a], rot[b])
    np.testing.assert_allclose(Rotation.from_matrix(rel).as_rotvec() / period, sample[:, 3:],
                               atol=atol_gyro)


def test_specific_force_and_gyro_agree_with_the_motion():
    """What the IMU measures is what the body did over its sample interval: the mean specific
    force rotated with the mid-interval attitude is the velocity increment, the mean rate the
    rotation, in a manoeuvring flight (tilts of 20°, rates above 0.5 rad/s, 500 Hz)."""
    sc = build("excitation", duration=8.0)
    r = simulate(replace(sc, sensors=sc.sensors.noiseless()), seed=0)
    imu = sensor_streams(r)["imu"]
    # the O(T²) terms (ω² a T², ω̇ a T² and the coning ω × ω̇ T², T = 2 ms, rates up to
    # 2.3 rad/s, accelerations up to 12 m/s²) measure 7e-5 m/s² and 8e-6 rad/s at most
    _check_imu_against_the_motion(r, imu, 1, atol_acc=2e-4, atol_gyro=3e-5)
    # the motion was not trivial: horizontal accelerations above 1 m/s², rates above 0.5 rad/s
    assert np.abs(np.diff(r.state[:, 3:5], axis=0) / r.dt).max() > 1.0
    assert np.abs(imu.values[:, 3:]).max() > 0.5


def test_imu_integrates_a_friction_wall_hit():
    """A 1 m/s hit of the stock polycarbonate wall (friction 0.3), with a 1 kHz loop and the IMU
    at 1 kHz and at 500 Hz: during the 7 ms impact (peak 500 m/s²) every IMU sample is the
    velocity increment over its interval, and the external impulse it gives over the impact is
    the truth's, within 4° of the wall normal. (Sampling the force at tick instants, with the
    friction chattering at the contact sub-step, tilted it by 16° here.) The O(T²) terms of
    the check measure 0.005 m/s² at 1 kHz and 0.02 m/s² at 500 Hz, 1e-5 and 4e-5 of the peak;
    the impulse agrees to 2e-7 (tested at 1e-5: the trapezoid of the smooth control force)."""
    sc = build("wall", speed=1.0, reaction="stop", duration=6.5)
    sensors = sc.sensors.noiseless()
    for rate, stride, atol in ((1000.0, 1, 0.02), (500.0, 2, 0.08)):
        sens = replace(sensors, imu=replace(sensors.imu, rate_hz=rate))
        r = simulate(replace(sc, sensors=sens), seed=3)
        imu = sensor_streams(r)["imu"]
        _check_imu_against_the_motion(r, imu, stride, atol_acc=atol, atol_gyro=1e-5)
        # the external impulse over the impact as the IMU gives it, 𝓜 Σ a T − ∫ f (control
        # force from the true rotor speeds, trapezoid), against the truth's impulse of the
        # contact and the drag (body axes)
        touch = np.flatnonzero(r.out[:, OUT.N_TOUCH] > 0)
        first = (int(touch[0]) - 1) // stride + 1  # the sample whose interval holds the touch
        samples = np.arange(first, first + 12 // stride + 1)
        ticks = samples * stride
        period = stride * r.dt
        tau_f = r.out[:, OUT.CONTROL][:, :3]
        control = sum(0.5 * (tau_f[ticks - i] + tau_f[ticks - i - 1]) for i in range(stride))
        j_imu = (r.vehicle.mass * imu.values[samples, :3].sum(axis=0) * period
                 - control.sum(axis=0) * r.dt)
        ext = r.out[:, OUT.MEAN_F_CONTACT] + r.out[:, OUT.MEAN_F_WIND]
        j_truth = ext[ticks[0] - stride + 1:ticks[-1] + 1].sum(axis=0) * r.dt
        assert np.abs(imu.values[samples, :3]).max() > 200.0
        np.testing.assert_allclose(j_imu, j_truth, atol=1e-5 * np.linalg.norm(j_truth))

        def tilt(j):
            return np.degrees(np.arctan2(np.hypot(j[1], j[2]), -j[0]))

        assert tilt(j_imu) < 5.0
        assert abs(tilt(j_imu) - tilt(j_truth)) < 0.01


def test_truth_wrench_is_the_impulse_of_the_tick():
    """Through a friction wall hit, the truth's contact wrench of each tick (the mean over the
    period that ended there) is what the true state's momentum changes say: 𝓘 Δω/Δt minus the
    control and gyroscopic torques, and 𝓜 Δv/Δt minus gravity, drag and the control force
    (body axes at mid-tick). The control wrench is the period's mean (its rotor-acceleration
    term jumps when the command changes at a tick, so no interpolation of tick values
    integrates it); the gyroscopic term is the trapezoid of the tick values. Sampling the
    wrench at the tick instants instead gave a pitch torque 70 times the momentum change here.
    Tolerance 1 % of the contact peaks: the O(Δt²) trapezoid and mid-tick rotation."""
    r = simulate(build("wall", speed=1.0, reaction="stop", duration=6.5), seed=3)
    df = truth_table(r)
    dt = r.dt
    vehicle = r.vehicle
    k = np.arange(1, r.n)
    touch = df["contact"].to_numpy()
    hit = np.flatnonzero(touch[1:] | touch[:-1]) + 1
    control = r.out[:, OUT.MEAN_CONTROL][k]
    w = df[["omega_x", "omega_y", "omega_z"]].to_numpy()
    p = w @ vehicle.inertia.T
    gyro = np.cross(p, w)
    m_contact = (p[k] - p[k - 1]) / dt - control[:, 3:] - 0.5 * (gyro[k] + gyro[k - 1])
    m_truth = df[["m_contact_x", "m_contact_y", "m_contact_z"]].to_numpy()[k]
    peak_m = np.abs(m_truth[hit - 1]).max()
    assert peak_m > 0.05
    np.testing.assert_allclose(m_truth[hit - 1], m_contact[hit - 1], atol=0.01 * peak_m)
    v = df[["vx", "vy", "vz"]].to_numpy()
    rot_mid = _mid_rotation(r.state[k - 1, 6:10], r.state[k, 6:10])
    acc_body = np.einsum("nji,nj->ni", rot_mid, (v[k] - v[k - 1]) / dt - [0.0, 0.0, GRAVITY])
    drag = df[["f_wind_x", "f_wind_y", "f_wind_z"]].to_numpy()[k]
    f_contact = vehicle.mass * acc_body - control[:, :3] - drag
    f_truth = df[["f_contact_x", "f_contact_y", "f_contact_z"]].to_numpy()[k]
    peak_f = np.abs(f_truth[hit - 1]).max()
    assert peak_f > 100.0
    np.testing.assert_allclose(f_truth[hit - 1], f_contact[hit - 1], atol=0.01 * peak_f)
    # the truth's specific force is the same mean
    sf = df[["specific_force_x", "specific_force_y", "specific_force_z"]].to_numpy()[k]
    np.testing.assert_allclose(sf[hit - 1], acc_body[hit - 1], atol=0.01 * peak_f / vehicle.mass)
