"""The logs most pilots have, end to end on the command line: inspect → identify → replay → report.

* ``px4-ulog-rs/quadrotor_local.ulg``: real PX4, PWM ESCs, no rotor speeds (actuator_motors).
* ``rrc_fault_tolerant_control/good_prop_hover_1.BIN``: real ArduCopter 4.1.3, PWM, no ESC
  telemetry (RCOU in µs).
* ``drone-swarm-orchestrator/00000001.BIN``: ArduCopter SITL, never armed, ESC RPM all zero.
* ``flight-review-rs/ekf_failure.ulg``: real PX4 with DShot telemetry (esc_status 4 Hz) and an
  upset: roll to −113° from 67.3 s, recovered by 69 s.

The independent references are computed here from the raw logs with pyulog and pymavlink
(test dependencies): the roll of the upset, a plain least-squares k_T, ArduPilot's own
throttle output in the steady hover.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from cliutil import run_cli

from wrenchid.identify import IdentifyOptions, identify
from wrenchid.vehicle import load_vehicle

pytestmark = pytest.mark.shared_data

ROOT = Path(__file__).resolve().parents[1]
VEHICLES = ROOT / "datasets" / "vehicles"
SHARED_DATA = ROOT.parent / "shared" / "data"
PX4_PWM = "px4-ulog-rs/quadrotor_local.ulg"
ARDU_HOVER = "rrc_fault_tolerant_control/good_prop_hover_1.BIN"
ARDU_SITL = "drone-swarm-orchestrator/00000001.BIN"
EKF = "flight-review-rs/ekf_failure.ulg"
G = 9.80665


def _chain(cli, log: Path, vehicle: Path, work: Path) -> dict[str, object]:
    """inspect, identify (flight, first half), replay with the identified file, report."""
    res = cli("inspect", log)
    assert res.returncode == 0, res.stderr
    ident = work / "ident.yaml"
    res = cli("identify", log, "--vehicle", vehicle, "--mode", "flight", "--holdout", "0.5",
              "-o", ident, "--report-data", work / "ident")
    assert res.returncode == 0, res.stderr
    rep = cli("replay", log, "--vehicle", ident, "-o", work / "replay")
    assert rep.returncode == 0, rep.stderr
    res = cli("report", work / "replay", work / "ident", "-o", work / "report.html")
    assert res.returncode == 0, res.stderr
    html = (work / "report.html").read_text()
    assert "wrenchid: error" not in rep.stderr
    return {"ident": yaml.safe_load(ident.read_text()), "html": html, "replay": rep,
            "run": json.loads((work / "replay" / "run.json").read_text())}


@pytest.mark.parametrize(("log", "vehicle", "model"), [
    (PX4_PWM, "px4_generic_quad_x.yaml", "px4_thrust"),
    (ARDU_HOVER, "arducopter_cuav_quad_x.yaml", "ardupilot_pwm"),
])
def test_command_only_logs_end_to_end(shared_data: Path, tmp_path: Path, cli, log: str,
                                      vehicle: str, model: str) -> None:
    out = _chain(cli, shared_data / log, VEHICLES / vehicle, tmp_path)
    ident = out["ident"]
    t_max = ident["propulsion"]["main"]["thrust_max"]  # type: ignore[index]
    assert t_max > 0
    flight = ident["identification"]["flight"]  # type: ignore[index]
    assert flight["propulsion_model"]["models"] == [model]
    assert len(flight["rotor_effectiveness"]) == 4
    run = out["run"]
    assert run["control_wrench"]["propulsion"] == model  # type: ignore[index]
    assert "no rotor speeds in the log" in out["replay"].stderr  # type: ignore[attr-defined]
    html = out["html"]
    assert model in html and "rotor_effectiveness" in html  # type: ignore[operator]


def test_never_armed_sitl_log(shared_data: Path, tmp_path: Path, cli) -> None:
    log = shared_data / ARDU_SITL
    res = cli("inspect", log)
    assert res.returncode == 0 and "ESCX" in res.stdout
    vehicle = VEHICLES / "arducopter_cuav_quad_x.yaml"
    res = cli("identify", log, "--vehicle", vehicle, "--mode", "flight", "-o", tmp_path / "p.yaml")
    err = [ln for ln in res.stderr.splitlines() if "error" in ln]
    assert res.returncode == 2 and len(err) == 1 and "no free-flight samples" in err[0]
    assert not (tmp_path / "p.yaml").exists()
    # its ESC streams carry RPM 0: a vehicle file with k_t replays it, on the ground throughout
    doc = yaml.safe_load(vehicle.read_text())
    doc["propulsion"]["main"]["k_t"] = 1.0e-5
    with_kt = tmp_path / "v.yaml"
    with_kt.write_text(yaml.safe_dump(doc))
    res = cli("replay", log, "--vehicle", with_kt, "-o", tmp_path / "replay")
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "replay" / "run.json").read_text())["events"] == []
    res = cli("report", tmp_path / "replay", "-o", tmp_path / "r.html")
    assert res.returncode == 0, res.stderr


def test_ardupilot_hover_against_its_own_throttle(shared_data: Path) -> None:
    """The implied hover throttle against ArduPilot's throttle output in the steady hover.

    CTUN.ThH learns the hover throttle with a 10 s time constant from MOT_THST_HOVER (0.4265)
    and only from 40 s on in this log; the learning stops when the descent starts at 62 s, at
    0.3463, still falling. CTUN.ThO, the throttle ArduPilot actually flew (same units: the
    throttle before the compensation gain, which is 1 with MOT_BAT_VOLT_MAX = 0), is what ThH
    converges to; its mean over the steady hover (alt within 0.2 m of 2.85 m, 30-62 s) is
    the reference here.
    """
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(shared_data / ARDU_HOVER))
    rows = []
    while (m := r.recv_match(type=["CTUN"])) is not None:
        rows.append((m.TimeUS * 1e-6, m.ThO, m.ThH, m.Alt))
    a = np.array(rows)
    t = a[:, 0] - a[0, 0]
    steady = (t > 30) & (t < 62) & (np.abs(a[:, 3] - 2.85) < 0.2)
    tho = float(a[steady, 1].mean())
    vehicle = load_vehicle(VEHICLES / "arducopter_cuav_quad_x.yaml")
    res = identify([shared_data / ARDU_HOVER], vehicle,
                   IdentifyOptions(mode="flight", holdout=0.5)).results[0]
    hover = res.hover[0]  # type: ignore[attr-defined]
    assert hover.autopilot == pytest.approx(float(a[-1, 2]), abs=1e-4)   # ThH's last value
    assert hover.implied == pytest.approx(tho, rel=0.05)
    assert abs(hover.implied / tho - 1) < abs(hover.difference)   # closer than the stale ThH


@pytest.fixture(scope="module")
def ekf_chain(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent")
    work = tmp_path_factory.mktemp("ekf")
    log = SHARED_DATA / EKF
    ident = work / "ident.yaml"
    res = run_cli("identify", log, "--vehicle", VEHICLES / "px4_generic_quad_x.yaml",
                  "--mode", "flight", "-o", ident, "--report-data", work / "ident")
    assert res.returncode == 0, res.stderr
    rep = run_cli("replay", log, "--vehicle", ident, "-o", work / "replay")
    assert rep.returncode == 0, rep.stderr
    res = run_cli("report", work / "replay", work / "ident", "-o", work / "report.html")
    assert res.returncode == 0, res.stderr
    return {"work": work, "ident": yaml.safe_load(ident.read_text())}


def _ulog_roll_and_thrust(path: Path) -> tuple[np.ndarray, np.ndarray, float]:
    """Roll (deg) at its stamps (s from the log start), and a plain least-squares k_T:
    𝓜 (−a_z) = k_T Σ ω² over the airborne first 70 % (3 s to 55.7 s), the accelerometer
    averaged over ±0.125 s about each esc_status sample, 𝓜 = 5 kg of the vehicle file."""
    from pyulog import ULog

    u = ULog(str(path))
    t0 = u.start_timestamp
    att = u.get_dataset("vehicle_attitude").data
    q = np.column_stack([att[f"q[{i}]"] for i in range(4)])
    roll = np.degrees(np.arctan2(2 * (q[:, 0] * q[:, 1] + q[:, 2] * q[:, 3]),
                                 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)))
    esc = u.get_dataset("esc_status").data
    te = (esc["timestamp"] - t0) * 1e-6
    w2 = (np.column_stack([esc[f"esc[{i}].esc_rpm"] for i in range(4)]) * np.pi / 30) ** 2
    sc = u.get_dataset("sensor_combined").data
    ts = (sc["timestamp"] - t0) * 1e-6
    az = sc["accelerometer_m_s2[2]"]
    mean_az = np.array([az[np.abs(ts - x) <= 0.125].mean() for x in te])
    s = w2.sum(axis=1)
    k = (te > 3.0) & (te < 55.7) & (s > 0)
    k_t = float((5.0 * -mean_az[k]) @ s[k] / (s[k] @ s[k]))
    return (att["timestamp"] - t0) * 1e-6, roll, k_t


def test_ekf_failure_k_t_and_the_upset(shared_data: Path, ekf_chain: dict[str, object]) -> None:
    t_att, roll, k_ref = _ulog_roll_and_thrust(shared_data / EKF)
    params = ekf_chain["ident"]["identification"]["parameters"]  # type: ignore[index]
    k_t = params["propulsion.main.k_t"]
    lo, hi = k_t["ci95"]
    assert lo < k_t["value"] < hi and hi - lo < k_t["value"]
    assert k_t["value"] == pytest.approx(k_ref, rel=0.05)
    assert lo < k_ref < hi

    # the upset: the run of |roll| > 30° about the largest roll of the flight
    peak = int(np.argmax(np.abs(roll)))
    assert roll[peak] < -100.0
    over = np.abs(roll) > 30.0
    a = peak - int(np.argmin(over[peak::-1]))
    b = peak + int(np.argmin(over[peak:]))
    start, end = float(t_att[a + 1]), float(t_att[b - 1])
    assert 67.0 < start < 68.0 and 68.5 < end < 69.5
    work = ekf_chain["work"]
    est = pd.read_parquet(work / "replay" / "estimate.parquet")  # type: ignore[operator]
    t = est["t"].to_numpy()
    f = np.linalg.norm(est[["fe_x", "fe_y", "fe_z"]].to_numpy(), axis=1)
    f = np.where(np.isfinite(f), f, 0.0)
    # the largest external force of the whole flight comes with the upset and its recovery
    assert start <= t[np.argmax(f)] <= end + 1.0
    during = (t >= start) & (t <= end + 1.0)
    assert est["cd"].to_numpy()[during].any()
    events = pd.read_csv(work / "replay" / "events.csv")  # type: ignore[operator]
    there = events[(events["t_start"] >= start) & (events["t_start"] <= end + 1.0)]
    assert len(there) >= 1
    html = (work / "report.html").read_text()  # type: ignore[operator]
    assert f"{there['t_start'].iloc[0]:.4f}" in html
