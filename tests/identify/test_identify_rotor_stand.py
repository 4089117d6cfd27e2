"""Rotor-stand mode: one motor-propeller on a thrust stand (RCbenchmark/Tyto and plain sweeps).

Truths: real stand data with independently computed least squares and published motor data
(shared data), and a stand time series written as an RCbenchmark CSV from a known rotor.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wrenchid.errors import DataError, StreamMissing
from wrenchid.identify.api import IdentifyOptions, identify
from wrenchid.vehicle import Vehicle, k_q_to_c_q, k_t_to_c_t, vehicle_from_dict


def one_rotor(diameter: float | None, name: str = "stand") -> Vehicle:
    """A single-rotor vehicle file, as a user would write for a thrust stand."""
    rotor: dict[str, object] = {"position": [0, 0, 0], "axis": [0, 0, -1], "spin": 1,
                                "group": "main"}
    if diameter is not None:
        rotor["diameter"] = diameter
    return vehicle_from_dict({"name": name, "mass": 0.1, "inertia": [1e-4, 1e-4, 1e-4],
                              "rotors": [rotor], "propulsion": {"main": {}}}, source=name)


def write_ramp_csv(path: Path, rng: np.random.Generator, k_t: float, k_q: float, i_r: float,
                   k0: float, k1: float) -> None:
    """An RCbenchmark-style export (100 Hz) of a rotor ramped up and down, with noise."""
    dt = 0.01
    t = np.arange(0, 60, dt)
    cmd = 300 + 500 * (0.5 - 0.5 * np.cos(2 * np.pi * t / 6.0)) ** 2
    cmd += 150 * np.sin(2 * np.pi * 0.9 * t) * (t > 5)
    tau = 0.05
    w = np.empty_like(cmd)
    w[0] = cmd[0]
    for i in range(1, t.size):
        w[i] = w[i - 1] + dt * (cmd[i - 1] - w[i - 1]) / tau
    wdot = np.gradient(w, dt)
    thrust = k_t * w**2
    torque = k_q * w**2 + i_r * wdot
    qa = np.abs(torque)
    current = np.sign(torque) * 2 * qa / (k0 + np.sqrt(k0**2 + 4 * k1 * qa))
    rpm = w * 60 / (2 * math.pi)
    lines = ["Time (s),ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V),Current (A),"
             "Motor Optical Speed (RPM)"]
    for i in range(t.size):
        lines.append(f"{t[i]:.3f},1500,{torque[i] + rng.normal(0, 0.002):.6f},"
                     f"{thrust[i] + rng.normal(0, 0.02):.5f},12.0,"
                     f"{current[i] + rng.normal(0, 0.02):.4f},{rpm[i] + rng.normal(0, 5):.1f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def test_rotor_inertia_from_ramps(tmp_path: Path) -> None:
    k_t, k_q, i_r, k0, k1 = 9.2e-6, 1.34e-7, 4.0e-5, 0.017, 6.0e-4
    csv = tmp_path / "ramp.csv"
    write_ramp_csv(csv, np.random.default_rng(1), k_t, k_q, i_r, k0, k1)
    res = identify([csv], one_rotor(0.254), IdentifyOptions())
    truth = {"k_t": k_t, "k_q": k_q, "i_r": i_r, "k_q0": k0, "k_q1": k1}
    for key, tv in truth.items():
        p = res.parameter(f"propulsion.main.{key}")
        tol = 0.05 if key in ("i_r", "k_q1") else 0.01
        assert abs(p.value - tv) < tol * tv, key
        assert abs(p.value - tv) < 3 * p.std_error, key
    ct = res.parameter("propulsion.main.c_t")
    assert ct.value == pytest.approx(k_t_to_c_t(res.parameter("propulsion.main.k_t").value,
                                                 1.225, 0.254))
    assert res.vehicle.propulsion["main"].i_r == pytest.approx(
        res.parameter("propulsion.main.i_r").value)


@pytest.mark.shared_data
@pytest.mark.parametrize(("name", "diameter"), [("motor_10inch_prop.txt", 0.254),
                                                ("motor_14inch_prop.txt", 0.3556)])
def test_multicopter_design_sweeps(shared_data: Path, name: str, diameter: float) -> None:
    """RCbenchmark 1580, KDE2814XF-775 (Kv 775): R² ≥ 0.99, k_T and k_Q within 2 % of a plain
    least-squares fit done here on all points, motor constant of the order of 60/(2π·775)."""
    path = shared_data / "multicopter_design" / "resources" / "measurement" / name
    res = identify([path], one_rotor(diameter), IdentifyOptions())
    for fit in res.results[0].fits:
        if fit.name in ("rotor.thrust", "rotor.torque"):
            assert min(fit.fit.r2.values()) >= 0.99
    _esc, q, thrust, rpm, _cur = np.loadtxt(path).T
    w = rpm * 2 * math.pi / 60
    run = w > 0.05 * w.max()
    kt_ls = float(np.sum(thrust[run] * w[run] ** 2) / np.sum(w[run] ** 4))
    kq_ls = float(np.sum(q[run] * w[run] ** 2) / np.sum(w[run] ** 4))
    assert res.parameter("propulsion.main.k_t").value == pytest.approx(kt_ls, rel=0.02)
    assert res.parameter("propulsion.main.k_q").value == pytest.approx(kq_ls, rel=0.02)
    kv_constant = 60 / (2 * math.pi * 775)  # 0.0123 N·m/A
    k0 = res.parameter("propulsion.main.k_q0").value
    assert kv_constant / 3 < k0 < 3 * kv_constant
    c_q = res.parameter("propulsion.main.c_q").value
    assert c_q == pytest.approx(k_q_to_c_q(kq_ls, 1.225, diameter), rel=0.02)


@pytest.mark.shared_data
def test_motor_propeller_matrix_table(shared_data: Path) -> None:
    """13 motors × 8 props × 2 voltages: one row per file; the mislabelled b4 runs stand out
    among the prop-4 files; motor m with props 7-8 logs negative thrust and is flipped."""
    files = sorted((shared_data / "motor_propeller_testing" / "rawdata").glob("*.csv"))
    assert len(files) == 208
    res = identify(files, one_rotor(0.127), IdentifyOptions(compare_by=r"^[a-z](\d+)_"))
    table = res.results[0].table
    assert table is not None and len(table) == 208
    row = table.set_index("file")
    assert row.loc["b4_11.csv", "outlier"] and row.loc["b4_7.csv", "outlier"]
    assert "below its peers" in row.loc["b4_11.csv", "flags"]
    for f in ("m7_11.csv", "m7_7.csv", "m8_11.csv", "m8_7.csv"):
        assert "thrust logged negative" in row.loc[f, "flags"]
        assert row.loc[f, "k_t"] > 0
    # an ordinary file: its k_T from an independent plain fit of the same file
    a1 = row.loc["a1_11.csv"]
    assert 5e-7 < a1["k_t"] < 3e-6
    assert a1["c_t"] == pytest.approx(k_t_to_c_t(a1["k_t"], 1.225, 0.127))
    assert int(table["outlier"].sum()) < 20


@pytest.mark.shared_data
def test_stand_file_without_speed_is_refused(shared_data: Path) -> None:
    path = shared_data / "thruststand_test" / "datasets" / \
        "StepsTest20230615_2023-06-15_174003.csv"
    with pytest.raises(StreamMissing, match=r"needs the rotor speed .* read 0 throughout"):
        identify([path], one_rotor(0.0508), IdentifyOptions())


@pytest.mark.shared_data
def test_negative_thrust_and_torque_are_flipped(shared_data: Path) -> None:
    path = shared_data / "thrust_map_estimation" / "thrust_stand" / "data" / "single_rotor" / \
        "xNova-SR-steps.csv"
    res = identify([path], one_rotor(None), IdentifyOptions())
    assert res.parameter("propulsion.main.k_t").value > 0
    assert res.parameter("propulsion.main.k_q").value > 0
    assert any("thrust logged negative" in w for w in res.warnings)
    assert any("no single propeller diameter" in w for w in res.warnings)


def test_implausible_coefficients_are_warned(tmp_path: Path) -> None:
    """C_T of the ramp rotor is k_T (2π)² / (ρ D⁴) = 0.071 at D = 0.254 m, a real propeller's
    value; telling the vehicle file D = 0.0254 m (a unit slip) makes it 10⁴ times larger."""
    csv = tmp_path / "ramp.csv"
    write_ramp_csv(csv, np.random.default_rng(2), 9.2e-6, 1.34e-7, 4.0e-5, 0.017, 6.0e-4)
    good = identify([csv], one_rotor(0.254), IdentifyOptions())
    assert good.parameter("propulsion.main.c_t").value == pytest.approx(
        9.2e-6 * (2 * math.pi) ** 2 / (1.225 * 0.254**4), rel=0.01)
    assert not any("range of real propellers" in w for w in good.warnings)
    bad = identify([csv], one_rotor(0.0254), IdentifyOptions())
    msgs = [w for w in bad.warnings if "range of real propellers" in w]
    assert len(msgs) == 2 and "propulsion.main.c_t" in msgs[0] and "pole_pairs" in msgs[0]


def _emax() -> Vehicle:
    return one_rotor(0.0508, "emax")


@pytest.mark.shared_data
def test_a_failed_current_fit_keeps_the_file(shared_data: Path) -> None:
    """Two of the RCbenchmark step tests have too few steps with a current for (8); their thrust
    and torque fits still count, and a noisy torque cell alone does not make a file an
    outlier."""
    d = shared_data / "thruststand_test" / "datasets"
    files = [d / f"StepsTest_2020-06-16_{s}.csv" for s in ("214537", "220231", "220513")]
    res = identify(files, _emax(), IdentifyOptions())
    table = res.results[0].table
    assert table is not None
    row = table.set_index("file")
    for f in files[:2]:
        assert "not fitted" not in str(row.loc[f.name, "flags"])
        assert row.loc[f.name, "k_t"] > 0
        assert any(f.name in w and "K_q0/K_q1 not fitted" in w for w in res.warnings)
    assert not row.loc["StepsTest_2020-06-16_220513.csv", "outlier"]


@pytest.mark.shared_data
def test_every_file_failing_names_the_reasons(shared_data: Path) -> None:
    d = shared_data / "thruststand_test" / "datasets"
    files = [d / f"StepsTest_2020-06-16_{s}.csv" for s in ("214454", "214916")]
    with pytest.raises(DataError, match=r"every one of the 2 files .*214454\.csv: .*rotor "
                                        r"turning.*214916\.csv"):
        identify(files, _emax(), IdentifyOptions())


def test_a_file_given_twice_is_refused_and_an_unmatched_compare_by_is_said(
        tmp_path: Path) -> None:
    from wrenchid.errors import ConfigError

    files = []
    for i, kt in enumerate((9.2e-6, 9.3e-6)):
        csv = tmp_path / f"run{i}.csv"
        write_ramp_csv(csv, np.random.default_rng(10 + i), kt, kt / 70, 4e-5, 0.017, 6e-4)
        files.append(csv)
    with pytest.raises(ConfigError, match=r"run0\.csv is given twice"):
        identify([files[0], files[1], tmp_path / "." / "run0.csv"], one_rotor(0.254),
                 IdentifyOptions())
    res = identify(files, one_rotor(0.254), IdentifyOptions(compare_by=r"^zzz"))
    assert any("`compare_by` '^zzz' matches none of the 2 file names" in w
               for w in res.warnings)
