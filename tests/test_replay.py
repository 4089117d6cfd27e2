"""``wrenchid replay`` end to end: simulated MCAP logs with ground truth, the CLI, bad input.

The logs come from wrenchid's simulator (real MCAP files through its ROS 2 writer) and are read
back by wrenchid's MCAP reader; the truth is the simulator's ``truth.parquet``. What is checked
against what, and why the tolerances, is written at each test.

The walls are the stock polycarbonate wall (friction 0.3) and the floor has its friction too:
the simulator's IMU reports the mean specific force and body rate over each sample interval and
the truth's wrench is the impulse of each tick, so friction contacts are compared like any
other.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from wrenchid.calibrate import calibrate
from wrenchid.cli import main
from wrenchid.estimate import first_order_lowpass
from wrenchid.outputs import ESTIMATE_COLUMNS, EVENT_COLUMNS, RunRecord, write_replay
from wrenchid.replay import ReplayOptions, ReplayResult, _events_text, run_replay
from wrenchid.vehicle import Vehicle, load_vehicle

pytestmark = pytest.mark.slow

KF, KM = 50.0, 30.0
# the simulator's ESC telemetry (500 Hz) is stamped 2 ms late and averages over the 2 ms before
# its stamp, i.e. is centred 3 ms early; its 1 kHz IMU averages over the millisecond before its
# stamp, i.e. is centred 0.5 ms early (wrenchid.sim.sensors): moving the rotor speeds 2.5 ms
# earlier puts the control wrench where the IMU's samples are; the yaw torque needs the
# rotor-acceleration term of (7) during reflexes (Fig. 15)
ACCURATE = ReplayOptions(torque_model="speed-accel", latency=(("rotor_speed", 0.0025),))


def _simulate(name: str, directory: Path, **options: Any) -> dict[str, Path]:
    from wrenchid.sim.output import write_outputs
    from wrenchid.sim.runner import simulate
    from wrenchid.sim.scenarios import build

    return write_outputs(simulate(build(name, **options), seed=3), directory, "mcap")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Path]]:
    root = tmp_path_factory.mktemp("sim")
    out = {
        "hover": _simulate("hover", root / "hover", duration=8.0),
        "multi": _simulate("multi-collision", root / "multi"),
        "wind": _simulate("wind-wall", root / "wind"),
    }
    for speed in (0.3, 1.0, 2.0):
        out[f"wall{speed}"] = _simulate("wall", root / f"wall{speed}", speed=speed,
                                        reaction="stop")
    return out


_REPLAYED: dict[tuple[str, str], ReplayResult] = {}


@pytest.fixture(scope="module", autouse=True)
def _forget_replays() -> Any:
    yield
    _REPLAYED.clear()


def _replay(paths: dict[str, Path], options: ReplayOptions | None = None) -> ReplayResult:
    """The replay of a simulated log, computed once per log and options (the results are
    frozen and only read by the tests)."""
    key = (str(paths["log"]), repr(options))
    if key not in _REPLAYED:
        _REPLAYED[key] = run_replay(paths["log"], load_vehicle(paths["vehicle"]), options)
    return _REPLAYED[key]


def _truth(paths: dict[str, Path]) -> pd.DataFrame:
    return pd.read_parquet(paths["truth"])


def _runs(mask: np.ndarray, merge: int) -> list[tuple[int, int]]:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    out = [[int(idx[0]), int(idx[0])]]
    for i in idx[1:].tolist():
        if i - out[-1][1] <= merge:
            out[-1][1] = i
        else:
            out.append([i, i])
    return [(a, b) for a, b in out]


def _true_collisions(tr: pd.DataFrame) -> list[tuple[float, float]]:
    """(onset, end) of each wall contact (runs merged over 0.25 s) and each push."""
    t = tr.t.to_numpy()
    wall = (tr.contact_plane_name == "wall").to_numpy()
    push = np.linalg.norm(tr[["f_push_x", "f_push_y", "f_push_z"]].to_numpy(), axis=1) > 0
    hits = [(t[a], t[b]) for a, b in _runs(wall, 250)]
    hits += [(t[a], t[b]) for a, b in _runs(push, 250)]
    return sorted(hits)


def _noise_floor(hover: ReplayResult, tr: pd.DataFrame) -> np.ndarray:
    """|bias| + 5σ of (estimate − low-pass of the truth) per channel in a quiet hover: the
    sensor bias and noise the estimate cannot remove (IMU bias, rotor-speed noise)."""
    err = np.hstack([hover.estimate.force, hover.estimate.torque]) - _truth_lowpass(
        tr, hover.vehicle)
    quiet = hover.estimate.t > 1.0
    return np.abs(err[quiet].mean(axis=0)) + 5.0 * err[quiet].std(axis=0)


def _truth_lowpass(tr: pd.DataFrame, vehicle: Vehicle | None = None) -> np.ndarray:
    """First-order low-pass of the true external wrench, (n, 6).

    Forces: of the truth's force, the mean over each tick as the accelerometer's. Torques: when
    the vehicle is given, from the true momentum 𝓘ω̄ of the truth's mean body rate (what the
    gyro integrates, so that the reference has the IMU's timing), whose change over a tick is
    the exact integral of the applied torques; the other torques at the ticks, linear between.
    """
    w = tr[["fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z"]].to_numpy()
    dt = float(tr.t.iloc[1] - tr.t.iloc[0])
    force = first_order_lowpass(w[:, :3], KF, dt)
    if vehicle is None:
        return np.hstack([force, first_order_lowpass(w[:, 3:], KM, dt)])
    from scipy.signal import lfilter

    from wrenchid.frames import quat_to_matrix

    inertia = vehicle.inertia
    om = tr[["gyro_x", "gyro_y", "gyro_z"]].to_numpy()
    tau = tr[["tau_mx", "tau_my", "tau_mz"]].to_numpy()
    rot = quat_to_matrix(tr[["qw", "qx", "qy", "qz"]].to_numpy())
    p = om @ inertia.T
    known = tau + np.cross(p, om) + vehicle.mass * 9.81 * np.cross(vehicle.cog, rot[:, 2, :])
    # ρ̇ = K(ṗ − known − ρ), exact over each tick for p and `known` linear between samples
    a = np.exp(-KM * dt)
    g = (1.0 - a) / (KM * dt)
    torque = np.zeros_like(p)
    for j in range(3):
        v = np.zeros(p.shape[0])
        v[1:] = (1.0 - a) / dt * np.diff(p[:, j]) - ((1.0 - g) * known[1:, j]
                                                     + (g - a) * known[:-1, j])
        torque[:, j] = lfilter([1.0], [1.0, -a], v)
    return np.hstack([force, torque])


def test_multi_collision_events_takeoff_and_landing(runs: dict[str, dict[str, Path]]) -> None:
    """Fig. 20 flight: take-off, three wall hits with bounce reflexes, two pushes, landing.

    Every true collision (a wall contact or a push) is detected as a collision starting within
    20 ms of its onset; no collision is detected in flight away from a true one; take-off and
    landing within 0.2 s (definitions below).
    """
    res = _replay(runs["multi"])
    tr = _truth(runs["multi"])
    truth = _true_collisions(tr)
    assert len(truth) == 5
    found = [e for e in res.detection.events if e.kind == "collision"]
    for onset, _ in truth:
        assert any(abs(e.t_start - onset) <= 0.020 for e in found), onset
    for e in found:
        assert any(a - 0.05 <= e.t_start <= b + 0.05 for a, b in truth), e
    t = tr.t.to_numpy()
    floor = _runs((tr.contact_plane_name == "floor").to_numpy(), 50)
    # take-off: the last instant the floor still carries half the weight (the vehicle may hop
    # once or twice afterwards as the thrust builds up); landing: the first floor contact
    # after the flight (at hover thrust the floor carries little until the motors stop)
    from wrenchid.frames import quat_rotate

    support = -quat_rotate(tr[["qw", "qx", "qy", "qz"]].to_numpy(),
                           tr[["f_contact_x", "f_contact_y", "f_contact_z"]].to_numpy())[:, 2]
    weight = res.vehicle.mass * 9.81
    takeoff_true = t[np.flatnonzero((support > 0.5 * weight) & (t < 5.0))[-1]]
    landing_true = next(t[a] for a, _ in floor if t[a] > 5.0)
    takeoffs = [e.t_start for e in res.detection.events if e.kind == "takeoff"]
    landings = [e.t_start for e in res.detection.events if e.kind == "landing"]
    assert len(takeoffs) == 1 and abs(takeoffs[0] - takeoff_true) <= 0.2
    assert len(landings) == 1 and abs(landings[0] - landing_true) <= 0.2


def test_pushes_are_located_on_the_hull(runs: dict[str, dict[str, Path]]) -> None:
    """The two pushes of the multi-collision flight act at known hull points with known world
    directions (frictionless): contact point within 1 cm, normal within 3 degrees."""
    res = _replay(runs["multi"], ACCURATE)
    sc = json.loads(runs["multi"]["scenario"].read_text())
    contacts = res.isolation.by_event()
    for push in sc["applied"]:
        ev = min((e for e in res.detection.events if e.kind == "collision"),
                 key=lambda e: abs(e.t_start - push["t_start"]))
        c = contacts[ev.id]
        np.testing.assert_allclose(c.point, push["point"], atol=0.01)
        n_true = np.asarray(push["force"]) / np.linalg.norm(push["force"])
        assert np.degrees(np.arccos(np.clip(c.normal @ n_true, -1.0, 1.0))) < 3.0


def test_estimate_matches_the_low_pass_of_the_true_wrench(
    runs: dict[str, dict[str, Path]]
) -> None:
    """Against the first-order low-pass of the true external wrench with the same gains: within
    2 % of each channel's peak plus the noise floor measured in a hover with the same sensors,
    on the multi-collision flight (take-off and landing on the floor, friction wall hits,
    pushes, manoeuvres, drag), the wind-wall flight and the wall hits, every channel and every
    sample after the first 0.5 s (friction contacts included) but the last 10 ms: the latency
    shift moves the ESC telemetry's last samples 2.5 ms before the end of the log, and the
    stop-reflex flight touches the wall again there. The torque reference is built from the true
    momentum (see _truth_lowpass)."""
    hover = _replay(runs["hover"], ACCURATE)
    floor = _noise_floor(hover, _truth(runs["hover"]))
    for name in ("multi", "wind", "wall0.3", "wall1.0", "wall2.0"):
        res = _replay(runs[name], ACCURATE)
        tr = _truth(runs[name])
        lp = _truth_lowpass(tr, res.vehicle)
        err = np.abs(np.hstack([res.estimate.force, res.estimate.torque]) - lp)
        t = res.estimate.t
        keep = (t > 0.5) & (t < t[-1] - 0.01)
        peak = np.abs(lp[keep]).max(axis=0)
        worst = err[keep].max(axis=0)
        for j in range(6):
            assert worst[j] <= 0.02 * peak[j] + floor[j], (name, j, worst[j], peak[j], floor[j])


def test_wind_wall_collision_detected_under_gusts(runs: dict[str, dict[str, Path]]) -> None:
    """Turbulent wind, a 2.5 s gust and a 0.8 m/s wall hit: the wind's drag (up to about 1 N,
    above the CD0 level of a calm flight) is never a collision; the hit is, within 20 ms."""
    res = _replay(runs["wind"])
    truth = _true_collisions(_truth(runs["wind"]))
    assert len(truth) == 1
    found = [e for e in res.detection.events if e.kind == "collision"]
    assert len(found) == 1
    assert abs(found[0].t_start - truth[0][0]) <= 0.020


@pytest.mark.parametrize("speed", [0.3, 1.0, 2.0])
def test_wall_plane_fig11(runs: dict[str, dict[str, Path]], speed: float) -> None:
    """Fig. 11: a straight hit of the stock polycarbonate wall (friction 0.3) at x = 1 m, normal
    −x: the estimated plane normal within 3 degrees and its position n·(r_p − o) within 2 cm;
    the contact on the hull's front face (x = 0.27 m); detected within 20 ms.

    The normal is the direction of the contact force (42), and friction tilts the true force:
    the front face slides up the wall as the vehicle pitches, and the contact impulse is 2.6-2.8
    degrees off the wall normal at these speeds. The estimate follows the true force to within
    0.5 degrees (measured 0.01-0.25): what is left of the 3 degrees is physics, not
    estimation."""
    paths = runs[f"wall{speed}"]
    res = _replay(paths)
    tr = _truth(paths)
    onset = _true_collisions(tr)[0][0]
    first = next(e for e in res.detection.events if e.kind == "collision")
    assert abs(first.t_start - onset) <= 0.020
    c = res.isolation.by_event()[first.id]
    n = np.array([-1.0, 0.0, 0.0])
    assert np.degrees(np.arccos(np.clip(c.normal @ n, -1.0, 1.0))) < 3.0
    assert abs(n @ (c.plane_point - np.array([1.0, 0.0, 0.0]))) < 0.02
    assert c.point[0] == pytest.approx(0.27, abs=1e-6) and c.alpha < 0 and not c.flags
    # the true contact impulse of the first touch (world), from the truth's tick means
    from wrenchid.frames import quat_rotate

    wall = (tr.contact_plane_name == "wall").to_numpy()
    a, b = _runs(wall, 50)[0]
    f_world = quat_rotate(tr[["qw", "qx", "qy", "qz"]].to_numpy()[a:b + 2],
                          tr[["f_contact_x", "f_contact_y", "f_contact_z"]].to_numpy()[a:b + 2])
    impulse = f_world.sum(axis=0)
    true_dir = impulse / np.linalg.norm(impulse)
    assert np.degrees(np.arccos(np.clip(true_dir @ n, -1.0, 1.0))) > 1.0  # friction tilts it
    assert np.degrees(np.arccos(np.clip(c.normal @ true_dir, -1.0, 1.0))) < 0.5


def test_cli_writes_the_documented_outputs(runs: dict[str, dict[str, Path]], tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    paths = runs["multi"]
    out = tmp_path / "out"
    code = main(["replay", str(paths["log"]), "--vehicle", str(paths["vehicle"]), "-o", str(out),
                 "--k-force", "50", "--k-torque", "30", "--detector", "cutoff=2",
                 "--start", "2", "--end", "26"])
    assert code == 0
    assert "collision" in capsys.readouterr().out
    table = pq.read_table(out / "estimate.parquet")
    assert tuple(table.column_names) == ESTIMATE_COLUMNS
    df = table.to_pandas()
    assert df.t_ns.dtype == np.int64 and df.cd.dtype == bool and df.contact.dtype == bool
    assert df.t.iloc[0] == pytest.approx(2.0, abs=1e-3) and df.t.iloc[-1] <= 26.0
    # t_ns is the absolute stamp of t: the simulator's clock starts at 2017-12-14T00:00:00Z
    assert df.t_ns.iloc[0] == 1_513_209_600_000_000_000 + round(df.t.iloc[0] * 1e9)
    events = pd.read_csv(out / "events.csv")
    assert tuple(events.columns) == EVENT_COLUMNS
    assert (events.kind == "collision").sum() == 5
    hits = events[events.kind == "collision"]
    assert hits[["point_x", "normal_x", "plane_x"]].notna().all().all()
    run = json.loads((out / "run.json").read_text())
    digest = hashlib.sha256(paths["log"].read_bytes()).hexdigest()
    assert run["inputs"]["log"]["sha256"] == digest
    assert run["inputs"]["vehicle"]["sha256"] == hashlib.sha256(
        paths["vehicle"].read_bytes()).hexdigest()
    assert run["options"]["gains"] == {"k_force": [50.0] * 3, "k_torque": [30.0] * 3}
    assert run["vehicle"]["mass"] == pytest.approx(0.55)
    assert run["packages"]["numpy"] == np.__version__
    assert {"f_c", "f_k"} <= set(run["thresholds"])
    assert not list(out.glob(".*tmp*"))


# ---- bad input -------------------------------------------------------------------------------


def _write_subset(directory: Path, drop: set[str]) -> Path:
    """A real MCAP of the hover run without some sensor streams (the simulator's writer)."""
    from wrenchid.sim.runner import simulate
    from wrenchid.sim.scenarios import build
    from wrenchid.sim.truth import sensor_streams
    from wrenchid.sim.writers import write_log

    streams = sensor_streams(simulate(build("hover", duration=1.0), seed=3))
    kept = {k: v for k, v in streams.items() if k not in drop}
    directory.mkdir(parents=True, exist_ok=True)
    return write_log(directory, "mcap", kept)


def _fails(argv: list[str], capsys: pytest.CaptureFixture[str], out: Path, *needles: str) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("wrenchid: error: ") and "\n" not in err and "Traceback" not in err
    for needle in needles:
        assert needle in err, (needle, err)
    assert not out.exists()
    return err


def test_bad_input_one_line_nothing_written(runs: dict[str, dict[str, Path]], tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    hover = runs["hover"]
    out = tmp_path / "out"
    base = ["replay", str(hover["log"]), "-v", str(hover["vehicle"]), "-o", str(out)]
    _fails([*base, "--k-force", "0"], capsys, out, "--k-force", "positive")
    _fails([*base, "--k-torque", "-3"], capsys, out, "--k-torque")
    _fails([*base, "--start", "100", "--end", "200"], capsys, out, "outside the log")
    _fails([*base, "--start", "100"], capsys, out, "the window from 100 s on lies outside")
    _fails([*base, "--estimator", "magic"], capsys, out, "--estimator")
    _fails([*base, "--detector", "cutoff=600"], capsys, out, "Nyquist")
    # the simulated IMU runs at 1 kHz: a 10 MHz grid would only interpolate it (GBs of output)
    _fails([*base, "--rate", "1e7"], capsys, out, "--rate", "at most 4 x the IMU's 1000 Hz")
    bare = tmp_path / "bare.yaml"
    text = hover["vehicle"].read_text()
    veh = load_vehicle(hover["vehicle"])
    bare_vehicle: Vehicle = dataclasses.replace(
        veh, propulsion={g: dataclasses.replace(p, k_t=None, k_q=None)
                         for g, p in veh.propulsion.items()}, source=None)
    bare_vehicle.save(bare)
    assert text != bare.read_text()
    _fails(["replay", str(hover["log"]), "-v", str(bare), "-o", str(out)], capsys, out,
           str(bare), "k_t")
    no_att = _write_subset(tmp_path / "no_att", {"attitude", "mocap_attitude"})
    _fails(["replay", str(no_att), "-v", str(hover["vehicle"]), "-o", str(out)], capsys, out,
           "attitude", str(no_att))
    no_rot = _write_subset(tmp_path / "no_rot",
                           {"rotor_speed", "rotor_current", "actuator_command", "wrench_command"})
    plain = tmp_path / "plain.yaml"  # without the simulator's topic overrides
    dataclasses.replace(veh, topics={}, source=None).save(plain)
    err = _fails(["replay", str(no_rot), "-v", str(plain), "-o", str(out)], capsys,
                 out, "rotor speeds", str(no_rot))
    assert "--topic rotor_speed=" in err
    _fails(["replay", str(tmp_path / "missing.mcap"), "-v", str(hover["vehicle"]), "-o",
            str(out)], capsys, out, "missing.mcap")


# ---- real data -------------------------------------------------------------------------------

CRAZYFLIE = Path(__file__).resolve().parents[1] / "datasets" / "vehicles" / \
    "crazyflie21_brushless.yaml"


@pytest.fixture(scope="module")
def crazyflie_calibrated() -> Vehicle:
    """The published Crazyflie model calibrated (drag, thresholds) on the square flight."""
    log = (Path(__file__).resolve().parents[2] / "shared" / "data" / "nanodrone-sysid-benchmark"
           / "processed" / "train" / "square_20251017_run1.parquet")
    if not log.is_file():
        pytest.skip(f"real data {log} is absent")
    return calibrate([log], load_vehicle(CRAZYFLIE)).vehicle


@pytest.mark.shared_data
@pytest.mark.parametrize("flight", ["square", "random1", "multisine"])
def test_crazyflie_free_flight_bias(shared_data: Path, crazyflie_calibrated: Vehicle,
                                    flight: str) -> None:
    """Real Crazyflie flights under motion capture (no contact), replayed with the published
    model and the thresholds calibrated on the square flight (so that no false event takes
    free flight away from the statistics): the free-flight bias of the hybrid estimate (before
    the drag model) is bounded: mean force within 2 % of the 0.44 N weight per axis, spread
    below 15 % of it (the aggressive square flight has the largest), mean torque below
    5e-4 N·m. The published k_T makes the vertical mean vanish to 2 % of the weight once the
    logged world-frame specific force is rotated into the body, an independent check of the
    propulsion model and of the frames. The two eRPM glitch rows of the multisine flight
    (1.9e6 and 6e6 eRPM) are repaired, reported, and cannot become collisions."""
    log = (shared_data / "nanodrone-sysid-benchmark" / "processed" / "train"
           / f"{flight}_20251017_run1.parquet")
    res = run_replay(log, crazyflie_calibrated)
    weight = 0.045 * 9.81
    bias = res.bias
    assert bias.duration_s > 0.3 * (res.flight.t[-1] - res.flight.t[0])
    assert np.all(np.abs(bias.mean[:3]) < 0.02 * weight), bias.mean
    assert np.all(bias.std[:3] < 0.15 * weight), bias.std
    assert np.all(np.abs(bias.mean[3:]) < 5e-4), bias.mean
    assert all(e.peak_force < weight for e in res.detection.events)
    glitches = [w for w in res.warnings if "telemetry glitches" in w]
    assert (len(glitches) == 1) == (flight == "multisine")


ARDRONE = """\
# Parrot AR.Drone 2.0 with the indoor hull (approximate values: the bag carries no propulsion)
name: ardrone-2
mass: 0.42
inertia: [2.4e-3, 2.9e-3, 5.2e-3]
rotors:
  - {position: [0.09, 0.09, 0.0], axis: [0, 0, -1], spin: 1, group: main}
  - {position: [-0.09, 0.09, 0.0], axis: [0, 0, -1], spin: -1, group: main}
  - {position: [-0.09, -0.09, 0.0], axis: [0, 0, -1], spin: 1, group: main}
  - {position: [0.09, -0.09, 0.0], axis: [0, 0, -1], spin: -1, group: main}
propulsion:
  main: {k_t: 8.0e-6, k_q: 1.5e-7}
hull: {box: [0.52, 0.52, 0.12]}
"""


@pytest.mark.shared_data
def test_ardrone_bag_without_rotor_speeds(shared_data: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    """The real ROS 1 AR.Drone bag (sensor_msgs/Imu with orientation, nav_msgs/Odometry) is read
    and aligned; it has no rotor speeds, so replay stops with one line naming what is missing,
    what would do instead, and the streams that were found; nothing is written."""
    bag = shared_data / "robot_localization" / "test" / "test3_groovy-devel_ardrone.bag"
    vehicle = tmp_path / "ardrone.yaml"
    vehicle.write_text(ARDRONE)
    out = tmp_path / "out"
    err = _fails(["replay", str(bag), "-v", str(vehicle), "-o", str(out)], capsys, out,
                 str(bag), "rotor speeds", "actuator_command", "wrench_command",
                 "streams present: attitude, imu, position", "--topic rotor_speed=")
    assert "Traceback" not in err


def test_a_vehicle_file_that_contradicts_the_log_is_warned(
        runs: dict[str, dict[str, Path]]) -> None:
    """The simulated hover is carried by its rotors at exactly the weight: the true vehicle
    gives no plausibility warning; a mass typed in grams (×1000) makes the rotors' thrust a
    thousandth of the weight, and is said."""
    paths = runs["hover"]
    good = _replay(paths)
    assert not [w for w in good.warnings if "weight" in w]
    truth = load_vehicle(paths["vehicle"])
    grams = dataclasses.replace(truth, mass=truth.mass * 1000.0)
    bad = run_replay(paths["log"], grams)
    msg = [w for w in bad.warnings if "median thrust" in w]
    assert len(msg) == 1 and "0.001 x the weight" in msg[0] and "mass (kg)" in msg[0]


def test_a_wrong_imu_frame_is_warned(runs: dict[str, dict[str, Path]]) -> None:
    """Reading the ROS (FLU) log as NED flips the accelerometer's z: the free-flight force
    bias becomes about twice the weight, and is said."""
    paths = runs["hover"]
    res = run_replay(paths["log"], load_vehicle(paths["vehicle"]), ReplayOptions(frame="ned"))
    msg = [w for w in res.warnings if "free-flight force bias" in w]
    assert len(msg) == 1 and "IMU frame" in msg[0]
    weight = res.vehicle.mass * 9.80665
    assert float(np.linalg.norm(res.bias.mean[:3])) == pytest.approx(2 * weight, rel=0.1)


def _speed_flight(name: str, unit: str, values: np.ndarray) -> Any:
    from wrenchid.align import Flight
    from wrenchid.recording import Source

    n = values.shape[0]
    return Flight(t=np.arange(n) * 0.01, t0_ns=0, rate_hz=100.0, data={name: values},
                  valid={name: np.ones(n, dtype=bool)}, columns={name: ("w0", "w1")},
                  sources={name: Source("/esc", "x", unit=unit)})


@pytest.mark.parametrize(("name", "unit", "scale"), [
    ("rotor_speed", "rpm", 1.0),  # measured RPM is converted to rad/s by the readers
    ("rotor_speed", "rad/s", 1.0),
    ("actuator_command", "rpm", 60.0 / (2.0 * np.pi)),  # commanded RPM stays in RPM
])
def test_rotor_speed_glitch_limits_are_in_the_data_units(name: str, unit: str,
                                                         scale: float) -> None:
    """With speed_max = 800 rad/s the limit is 1200 rad/s in the data's own unit: 1100 rad/s
    is kept and 1300 rad/s replaced, whichever unit the log used."""
    from wrenchid.replay import _repair_rotor_speeds

    veh = load_vehicle(Path(__file__).resolve().parents[1] / "datasets" / "vehicles" /
                       "hummingbird.yaml")
    veh = dataclasses.replace(veh, propulsion={
        g: dataclasses.replace(p, speed_max=800.0) for g, p in veh.propulsion.items()})
    w = np.full((50, 2), 500.0)
    w[10, 0], w[20, 1] = 1100.0, 1300.0
    fixed, notes = _repair_rotor_speeds(_speed_flight(name, unit, w * scale), veh)
    out = fixed.data[name] / scale
    assert out[10, 0] == pytest.approx(1100.0) and out[20, 1] == pytest.approx(500.0)
    assert len(notes) == 1 and ("1200 rad/s" in notes[0] or "11459 rpm" in notes[0])


DATASETS = Path(__file__).resolve().parents[1] / "datasets"


@pytest.mark.parametrize(("name", "expected"), [
    ("multi_collision", {"collision": 5, "contact": 2, "takeoff": 1, "landing": 1}),
    ("wind_wall", {"collision": 1, "contact": 1}),
    ("takeoff_landing", {"takeoff": 1, "landing": 1}),
])
def test_the_bundled_datasets_give_their_documented_events(name: str,
                                                           expected: dict[str, int]) -> None:
    """The bundled logs (500 Hz, README and docs/replay.md list their events) at default
    settings, with their vehicle files' drag model removed: exactly the documented events, and
    every true collision (a wall contact or a push of the truth) detected with its onset within
    10 ms (the pushes are half-sines from zero, whose force rises slowly: +8 and +10 ms)."""
    res = run_replay(DATASETS / name / "log.mcap", load_vehicle(DATASETS / name / "vehicle.yaml"))
    assert res.drag is not None
    assert dict(Counter(e.kind for e in res.detection.events)) == expected
    found = [e.t_start for e in res.detection.events if e.kind == "collision"]
    truth = _true_collisions(pd.read_parquet(DATASETS / name / "truth.parquet"))
    assert len(truth) == expected.get("collision", 0)
    for onset, _ in truth:
        assert min(abs(t - onset) for t in found) <= 0.010 + 1e-6, onset


def test_a_landing_that_skips_along_the_floor_is_one_landing() -> None:
    """The bundled take-off/landing flight touches down at hover thrust, hops 7 mm and skips on
    the floor for 2.5 s before the ground takes its weight: one landing at the first touch
    (truth), no collision."""
    root = Path(__file__).resolve().parents[1] / "datasets" / "takeoff_landing"
    res = run_replay(root / "log.mcap", load_vehicle(root / "vehicle.yaml"))
    tr = pd.read_parquet(root / "truth.parquet")
    t = tr.t.to_numpy()
    floor = (tr.contact_plane_name == "floor").to_numpy()
    first_touch = float(t[np.flatnonzero(floor & (t > 5.0))[0]])  # after the hover
    kinds = [e.kind for e in res.detection.events]
    assert kinds == ["takeoff", "landing"], kinds
    landing = res.detection.events[1].t_start
    assert 0.0 <= landing - first_touch < 0.02, (landing, first_touch)


def test_results_and_logs_moved_together_still_find_the_truth(tmp_path: Path) -> None:
    """run.json records each input's path relative to the output directory as well, so the
    report still finds the simulator's truth after the whole tree has moved."""
    import shutil

    from wrenchid.report.inputs import find_truth

    src = Path(__file__).resolve().parents[1] / "datasets" / "takeoff_landing"
    a = tmp_path / "a"
    shutil.copytree(src, a / "logs" / "tl")
    res = run_replay(a / "logs" / "tl" / "log.mcap", load_vehicle(a / "logs" / "tl" /
                                                                   "vehicle.yaml"))
    write_replay(res, a / "results" / "tl")
    run = json.loads((a / "results" / "tl" / "run.json").read_text())
    assert run["inputs"]["log"]["relative_path"] == "../../logs/tl/log.mcap"
    assert run["inputs"]["vehicle"]["relative_path"] == "../../logs/tl/vehicle.yaml"
    b = tmp_path / "b"
    a.rename(b)
    found = find_truth(b / "results" / "tl", RunRecord.read(b / "results" / "tl" / "run.json"))
    assert found is not None and found.resolve() == (b / "logs" / "tl" / "truth.parquet").resolve()


@pytest.mark.parametrize(("scenario", "speed"), [("block", 1.0), ("wall", 1.5), ("wall", 3.0)])
def test_a_vehicle_crashing_against_a_wall_has_not_landed(tmp_path: Path, scenario: str,
                                                          speed: float) -> None:
    """Without a reaction the vehicle tips over against the obstacle, which then holds up much
    of its weight by friction while pushing it sideways: a collision at the first touch, and no
    landing while it is still a metre above the floor (the lean of the support, more than 45°
    from the vertical, tells the wall from the ground)."""
    paths = _simulate(scenario, tmp_path / "crash", reaction="none", speed=speed)
    res = _replay(paths)
    tr = _truth(paths)
    t = tr.t.to_numpy()
    wall = (tr.contact_plane_name == "wall").to_numpy()
    first = float(t[np.flatnonzero(wall)[0]])
    first_ev = res.detection.events[0]
    assert first_ev.kind == "collision" and abs(first_ev.t_start - first) < 0.02
    for ev in res.detection.events:
        if ev.kind == "landing":
            z = float(np.interp(ev.t_start, t, tr.z.to_numpy()))
            assert z > -0.3, (ev.t_start, z)  # only a landing near the floor (z = 0)


def test_many_weak_events_make_one_warning_line() -> None:
    """Runs of three or more consecutive event ids are joined, others listed."""
    assert _events_text([4]) == "event 4"
    assert _events_text([2, 3]) == "events 2, 3"
    assert _events_text([9, 2, 3, 4, 5, 7, 8]) == "events 2-5, 7-9"
    assert _events_text([2, 3, 4, 5, 7, 8]) == "events 2-5, 7, 8"
    assert _events_text([1, 2, 3, 10, 11, 12]) == "events 1-3, 10-12"
