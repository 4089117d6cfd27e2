"""Rotor-speed streams that hold something else: ESC pulse widths (µs) or normalised commands.

Every reader builds its rotor_speed through ``finalize_series``, which names the likely unit in
a warning; real rotor speeds (stand sweeps, ESC telemetry, simulated logs) raise none.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wrenchid.logs import open_log
from wrenchid.recording import ReadOptions, rotor_speed_unit_hint

PX4_PWM_LOG = "px4-ulog-rs/quadrotor_local.ulg"


def _hints(rec: object) -> list[str]:
    return [i.message for i in rec.issues if "looks like" in i.message]  # type: ignore[attr-defined]


def test_pwm_and_normalised_values_are_named(rng: np.random.Generator) -> None:
    pwm = np.round(1000 + 900 * rng.random((500, 4)))
    pwm[:50] = 1000.0                                   # idle on the ground
    assert "PWM" in (rotor_speed_unit_hint(pwm, "rpm") or "")
    disarmed = np.vstack([np.zeros((100, 4)), pwm])     # outputs off before arming
    assert "PWM" in (rotor_speed_unit_hint(disarmed, "") or "")
    norm = 0.3 + 0.4 * rng.random((500, 4))
    assert "normalised motor commands" in (rotor_speed_unit_hint(norm, "rad/s") or "")


@pytest.mark.parametrize("values", [
    np.linspace(0, 12000, 400)[:, None] * np.ones((1, 4)),            # an RPM sweep from rest
    np.round(np.linspace(3000, 9000, 400))[:, None] * np.ones((1, 4)),  # integer RPM in flight
    np.linspace(400, 900, 400)[:, None] * np.ones((1, 4)),            # rad/s in flight
    np.zeros((400, 4)),                                                # rotors at rest
    np.round(np.linspace(1000, 1900, 400))[:, None] + 0.5,             # not integers
])
def test_rotor_speeds_raise_no_hint(values: np.ndarray) -> None:
    assert rotor_speed_unit_hint(values, "rpm") is None


def test_csv_reader_reports_it_in_inspect(tmp_path: Path, cli) -> None:
    p = tmp_path / "pwm.csv"
    rows = ["t,rotor_speed.w0[rpm],rotor_speed.w1[rpm]"]
    rows += [f"{k * 0.01:.2f},{1000 + 5 * k},{1100 + 4 * k}" for k in range(150)]
    p.write_text("\n".join(rows) + "\n")
    res = cli("inspect", p)
    assert res.returncode == 0
    lines = [ln for ln in res.stdout.splitlines() if "looks like" in ln]
    assert len(lines) == 1 and str(p) in lines[0] and "rotor_speed" in lines[0]
    assert "ESC pulse widths (PWM, µs)" in lines[0] and "not rotor speeds in rpm" in lines[0]


@pytest.mark.shared_data
@pytest.mark.parametrize(("field", "needle"), [
    ("actuator_outputs:output[0,1,2,3]", "ESC pulse widths (PWM, µs)"),
    ("actuator_motors:control[0,1,2,3]", "normalised motor commands (unit 1)"),
])
def test_real_px4_commands_mapped_to_rotor_speed(shared_data: Path, field: str,
                                                 needle: str) -> None:
    rec = open_log(shared_data / PX4_PWM_LOG,
                   ReadOptions.build(topic_args=[f"rotor_speed={field}"]))
    hints = _hints(rec)
    assert len(hints) == 1 and needle in hints[0] and str(shared_data / PX4_PWM_LOG) in hints[0]


@pytest.mark.shared_data
@pytest.mark.parametrize("log", ["flight-review-rs/ekf_failure.ulg",
                                 "nanodrone-sysid-benchmark/processed/train/"
                                 "random1_20251017_run1.parquet",
                                 "multicopter_design/resources/measurement/motor_10inch_prop.txt"])
def test_real_rotor_speeds_raise_no_hint(shared_data: Path, log: str) -> None:
    path = shared_data / log
    if not path.exists():
        pytest.skip(f"{path} is absent")
    rec = open_log(path, ReadOptions(pole_pairs=6))
    assert "rotor_speed" in rec.streams and not _hints(rec)
