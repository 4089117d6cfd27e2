"""``wrenchid identify`` end to end: the vehicle file it writes, the report data, bad input."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pandas as pd
import pytest

from wrenchid.cli import main
from wrenchid.logs import open_log
from wrenchid.logs.csv import write_csv
from wrenchid.recording import ReadOptions
from wrenchid.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[2]
STAND = ROOT / "datasets" / "stand" / "log.mcap"
EXCITATION = ROOT / "datasets" / "excitation" / "log.mcap"
HEXA = ROOT / "datasets" / "vehicles" / "coaxial_hexacopter.yaml"
CURRENT = "rotor_current=/motor_current:current"


def _one_line_error(capsys: pytest.CaptureFixture[str], code: int, *needles: str) -> None:
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("wrenchid: error: ")
    for n in needles:
        assert n in lines[0], lines[0]


def test_identify_writes_a_usable_vehicle_and_report_data(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "params.yaml"
    rd = tmp_path / "report"
    code = main(["identify", str(STAND), str(EXCITATION), "-v", str(HEXA), "-t", CURRENT,
                 "-o", str(out), "--report-data", str(rd)])
    printed = capsys.readouterr().out
    assert code == 0
    assert "propulsion.upper.c_t" in printed and "inertia.zz" in printed
    # the telemetry delays each mode applied (the ESC 2 ms behind the stand's F/T; 4 ms plus
    # the averaging's 1 ms behind the flight's IMU), one line per mode
    delays = {ln.split(":")[0]: ln for ln in printed.splitlines() if "delay behind" in ln}
    stand_ms = float(delays["stand"].split(": ")[2].split(" ms")[0])
    flight_ms = float(delays["flight"].split(": ")[2].split(" ms")[0])
    assert 1.5 < stand_ms < 2.5 and "motor currents" in delays["stand"]
    assert 4.5 < flight_ms < 5.5 and "(estimated)" in delays["flight"]
    v = load_vehicle(out)  # a complete, valid vehicle file
    ident = v.identification
    assert ident is not None
    assert ident["modes"] == ["stand", "flight"]
    p = ident["parameters"]["propulsion.lower.k_t"]
    assert v.propulsion["lower"].k_t == pytest.approx(p["value"], rel=1e-6)
    assert p["ci95"][0] < p["value"] < p["ci95"][1] and p["std_error"] > 0
    assert ident["parameters"]["propulsion.lower.c_t"]["derived_from"] == \
        "propulsion.lower.k_t"
    assert v.inertia[0, 0] == pytest.approx(ident["parameters"]["inertia.xx"]["value"],
                                            rel=1e-6)
    data = {d["path"]: d for d in ident["data"]}
    stand = data[str(STAND)]
    assert stand["sha256"] == hashlib.sha256(STAND.read_bytes()).hexdigest()
    assert stand["fit_ranges_s"] and stand["holdout_ranges_s"]
    fit = ident["fits"]["stand.speed_accel"]
    assert fit["fit"]["r2"]["fz"] > 0.999 and fit["holdout"]["r2"]["fz"] > 0.999
    assert fit["fit"]["condition_number"] > 1
    # the report-data directory: the manifest and every table it names
    manifest = json.loads((rd / "identify.json").read_text(encoding="utf-8"))
    assert [m["mode"] for m in manifest["modes"]] == ["stand", "flight"]
    for m in manifest["modes"]:
        for name in list(m["tables"].values()) + [f["table"] for f in m["fits"].values()]:
            frame = pd.read_parquet(rd / name)
            assert len(frame) > 0
    wrench = pd.read_parquet(rd / "stand_wrench.parquet")
    assert {"t", "fe_z_sensor", "fe_z_model", "me_z_sensor", "w0"} <= set(wrench.columns)
    yaw = pd.read_parquet(rd / "stand_yaw_models.parquet")
    assert {"me_z_sensor", "me_z_speed", "me_z_speed_accel", "me_z_current"} <= set(yaw.columns)
    assert not list(rd.glob(".*tmp"))


def test_rotor_stand_table_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import numpy as np
    from test_identify_rotor_stand import write_ramp_csv  # type: ignore[import-not-found]

    v = tmp_path / "rotor.yaml"
    v.write_text("name: r\nmass: 0.1\ninertia: [1.0e-4, 1.0e-4, 1.0e-4]\nrotors:\n"
                 "  - {position: [0, 0, 0], spin: 1, diameter: 0.254, group: main}\n"
                 "propulsion: {main: {}}\n", encoding="utf-8")
    logs = []
    for i, kt in enumerate((9.2e-6, 9.3e-6, 9.1e-6, 9.2e-6)):
        p = tmp_path / f"run{i}.csv"
        write_ramp_csv(p, np.random.default_rng(i), kt, 1.34e-7, 4e-5, 0.017, 6e-4)
        logs.append(str(p))
    rd = tmp_path / "rd"
    code = main(["identify", *logs, "-v", str(v), "-o", str(tmp_path / "p.yaml"),
                 "--report-data", str(rd)])
    assert code == 0, capsys.readouterr().err
    table = pd.read_csv(rd / "rotor_stand_table.csv")
    assert len(table) == 4 and not table["outlier"].any()
    assert table["k_t"].to_numpy() == pytest.approx([9.2e-6, 9.3e-6, 9.1e-6, 9.2e-6], rel=0.01)


def test_stand_mode_on_a_log_without_ft_data(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "p.yaml"
    code = main(["identify", str(EXCITATION), "-v", str(HEXA), "--mode", "stand", "-o",
                 str(out)])
    _one_line_error(capsys, code, "log.mcap", "ft_wrench")
    assert not out.exists()


def test_flight_log_without_rotor_speeds(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    rec = open_log(EXCITATION, ReadOptions())
    csv = tmp_path / "flight.csv"
    write_csv(csv, {k: s for k, s in rec.streams.items() if k in ("imu", "attitude")})
    code = main(["identify", str(csv), "-v", str(HEXA), "-o", str(tmp_path / "p.yaml")])
    _one_line_error(capsys, code, "flight.csv", "needs rotor speeds")


def test_output_may_not_overwrite_an_input(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    v = tmp_path / "v.yaml"
    v.write_bytes(HEXA.read_bytes())
    before = v.read_bytes()
    code = main(["identify", str(STAND), "-v", str(v), "-o", str(v)])
    _one_line_error(capsys, code, "is an input file")
    assert v.read_bytes() == before


@pytest.mark.parametrize(("args", "needle"), [
    (["--holdout", "1.5"], "--holdout"),
    (["--mode", "wind"], "--mode"),
    (["--loss", "l1"], "--loss"),
    (["--compare-by", "("], "--compare-by"),
    (["--cutoff", "1000"], "below 0.4 x the 500 Hz sample rate"),
])
def test_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
                     needle: str) -> None:
    code = main(["identify", str(STAND), "-v", str(HEXA), "-o", str(tmp_path / "p.yaml"),
                 *args])
    _one_line_error(capsys, code, needle)


def test_missing_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["identify", str(tmp_path / "nope.mcap"), "-v", str(HEXA), "-o",
                 str(tmp_path / "p.yaml")])
    _one_line_error(capsys, code, "nope.mcap")


def _ramp_inputs(tmp_path: Path) -> tuple[Path, Path]:
    import numpy as np
    from test_identify_rotor_stand import write_ramp_csv  # type: ignore[import-not-found]

    v = tmp_path / "rotor.yaml"
    v.write_text("name: r\nmass: 0.1\ninertia: [1.0e-4, 1.0e-4, 1.0e-4]\nrotors:\n"
                 "  - {position: [0, 0, 0], spin: 1, diameter: 0.254, group: main}\n"
                 "propulsion: {main: {}}\n", encoding="utf-8")
    log = tmp_path / "run.csv"
    write_ramp_csv(log, np.random.default_rng(0), 9.2e-6, 1.34e-7, 4e-5, 0.017, 6e-4)
    return v, log


def test_output_folders_are_created(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    v, log = _ramp_inputs(tmp_path)
    out = tmp_path / "new" / "sub" / "p.yaml"
    code = main(["identify", str(log), "-v", str(v), "-o", str(out),
                 "--report-data", str(tmp_path / "rd")])
    assert code == 0, capsys.readouterr().err
    assert load_vehicle(out).propulsion["main"].k_t == pytest.approx(9.2e-6, rel=0.01)
    assert sorted(p.name for p in out.parent.iterdir()) == ["p.yaml"]  # no temporary left


def test_output_under_a_file_writes_nothing(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    v, log = _ramp_inputs(tmp_path)
    blocker = tmp_path / "afile"
    blocker.write_text("x", encoding="utf-8")
    rd = tmp_path / "rd"
    code = main(["identify", str(log), "-v", str(v), "-o", str(blocker / "p.yaml"),
                 "--report-data", str(rd)])
    _one_line_error(capsys, code, "afile", "not a directory")
    assert not rd.exists()


def test_a_failed_report_write_leaves_nothing(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    """The vehicle file and the report data are one transaction: when the manifest cannot be
    written (its name is taken by a folder), neither the vehicle file nor any report table
    appears, and no temporary file is left."""
    v, log = _ramp_inputs(tmp_path)
    out = tmp_path / "p.yaml"
    rd = tmp_path / "rd"
    (rd / "identify.json").mkdir(parents=True)
    code = main(["identify", str(log), "-v", str(v), "-o", str(out), "--report-data", str(rd)])
    _one_line_error(capsys, code, "identify.json")
    assert not out.exists()
    assert [p.name for p in rd.iterdir()] == ["identify.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rd", "rotor.yaml", "run.csv"]


def test_written_files_are_the_result(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """params.yaml is the vehicle's YAML; identify.json is strict JSON (no NaN) of the manifest."""
    from wrenchid.identify.api import IdentifyOptions, identify

    v, log = _ramp_inputs(tmp_path)
    out, rd = tmp_path / "p.yaml", tmp_path / "rd"
    assert main(["identify", str(log), "-v", str(v), "-o", str(out),
                 "--report-data", str(rd)]) == 0
    res = identify([log], load_vehicle(v), IdentifyOptions())
    text = out.read_text(encoding="utf-8")
    strip = [ln for ln in text.splitlines() if not ln.lstrip().startswith("created:")]
    assert strip == [ln for ln in res.vehicle.to_yaml().splitlines()
                     if not ln.lstrip().startswith("created:")]
    raw = (rd / "identify.json").read_text(encoding="utf-8")
    json.loads(raw, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert not [p for p in rd.iterdir() if p.name.startswith(".")]
