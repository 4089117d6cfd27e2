"""A weak rotor the controller does not know of, flown with command-only logging.

The truth is the simulation's own: rotor 2 of the Hummingbird flies with k_T and k_Q 10 % below
the vehicle file's, the controller and the online estimator keep the vehicle file, and the log
holds only what a vehicle with PWM ESCs logs (normalised thrust commands, IMU, attitude, mocap).
``wrenchid identify`` with the vehicle file must name that rotor and give its effectiveness
η_2 = 0.9 / mean(1, 0.9, 1, 1) within 2 %; the same flight with healthy rotors names none.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from wrenchid.errors import ConfigError
from wrenchid.logs import open_log
from wrenchid.recording import ReadOptions
from wrenchid.sim import build, simulate, write_outputs
from wrenchid.sim.faults import with_rotor_efficiency
from wrenchid.vehicle import load_vehicle

HUMMINGBIRD = Path(__file__).resolve().parents[2] / "datasets" / "vehicles" / "hummingbird.yaml"
WEAK = (1.0, 0.9, 1.0, 1.0)


def _fly(directory: Path, efficiency: tuple[float, ...] | None, fmt: str) -> dict[str, Path]:
    sc = build("excitation", load_vehicle(HUMMINGBIRD), duration=20.0,
               rotor_efficiency=efficiency, log="commands")
    return write_outputs(simulate(sc, seed=3), directory, fmt)


@pytest.fixture(scope="module")
def weak_flight(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return _fly(tmp_path_factory.mktemp("weak"), WEAK, "mcap")


@pytest.fixture(scope="module")
def healthy_flight(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return _fly(tmp_path_factory.mktemp("healthy"), None, "csv")


def _identify(cli, log: Path, out: Path) -> tuple[object, dict[str, object]]:
    res = cli("identify", log, "--vehicle", HUMMINGBIRD, "--mode", "flight", "-o", out)
    assert res.returncode == 0, res.stderr
    return res, yaml.safe_load(out.read_text())["identification"]


def test_the_log_has_commands_only(weak_flight: dict[str, Path]) -> None:
    rec = open_log(weak_flight["log"], ReadOptions())
    assert "rotor_speed" not in rec.streams and "rotor_current" not in rec.streams
    assert "wrench_command" not in rec.streams
    cmd = rec.streams["actuator_command"]
    assert cmd.unit == "1" and cmd.values.shape[1] == 4
    truth = pd.read_parquet(weak_flight["truth"])
    v = load_vehicle(HUMMINGBIRD)
    k_t, w_max = 5.3e-6, 762.0
    # the logged command is the controller's speed command as normalised thrust (PX4 convention)
    u_cmd = truth[[f"u{i}" for i in range(4)]].to_numpy()
    stamps = np.searchsorted(truth["t_ns"].to_numpy(), cmd.t_ns)
    expected = k_t * u_cmd[stamps] ** 2 / (k_t * w_max**2)
    assert np.allclose(cmd.values, expected, rtol=1e-9, atol=1e-12)
    # the physics flew the weak rotor: the total thrust is Σ η_i k_T ω_i² (body z is down)
    w = truth[[f"w{i}" for i in range(4)]].to_numpy()
    assert np.allclose(-truth["tau_fz"], (np.array(WEAK) * k_t * w**2).sum(axis=1), rtol=1e-9)
    written = load_vehicle(weak_flight["vehicle"])
    assert written.k_t == pytest.approx(np.array(WEAK) * k_t)
    assert v.k_t == pytest.approx(np.full(4, k_t))


def test_the_weak_rotor_is_named_with_its_effectiveness(weak_flight: dict[str, Path],
                                                        tmp_path: Path, cli) -> None:
    res, ident = _identify(cli, weak_flight["log"], tmp_path / "p.yaml")
    truth = np.array(WEAK) / np.mean(WEAK)
    rotors = ident["flight"]["rotor_effectiveness"]  # type: ignore[index]
    eta = np.array([r["eta"] for r in rotors])
    assert np.all(np.abs(eta / truth - 1) < 0.02), eta
    assert [r["rotor"] for r in rotors if r["flagged"]] == [1]
    lo, hi = rotors[1]["ci95"]
    assert lo < truth[1] < hi
    assert "rotor 2 (rotors[1])" in res.stderr and "likely propulsion fault" in res.stderr
    # thrust_max of the mean rotor: k_T ω_max² of the vehicle file times mean η
    t_max = ident["parameters"]["propulsion.main.thrust_max"]["value"]  # type: ignore[index]
    assert t_max == pytest.approx(5.3e-6 * 762.0**2 * np.mean(WEAK), rel=0.02)


def test_the_healthy_quad_names_no_rotor(healthy_flight: dict[str, Path], tmp_path: Path,
                                         cli) -> None:
    _, ident = _identify(cli, healthy_flight["log"], tmp_path / "p.yaml")
    rotors = ident["flight"]["rotor_effectiveness"]  # type: ignore[index]
    assert not any(r["flagged"] for r in rotors)
    assert max(abs(r["eta"] - 1) for r in rotors) < 0.02


def test_bad_efficiencies_and_log_kinds(tmp_path: Path, run) -> None:
    v = load_vehicle(HUMMINGBIRD)
    for bad in ((1.0, 0.9), (1.0, 0.0, 1.0, 1.0), (1.0, float("nan"), 1.0, 1.0)):
        with pytest.raises(ConfigError, match="`rotor_efficiency`"):
            with_rotor_efficiency(v, bad)
    with pytest.raises(ConfigError, match="`log`"):
        build("hover", v, log="pwm")
    for args in (("--rotor-efficiency", "1,0.9"), ("--rotor-efficiency", "1,x,1,1"),
                 ("--log", "pwm")):
        res = run("simulate", "hover", "-o", str(tmp_path / "out"), *args)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and args[0] in lines[0]
        assert not (tmp_path / "out").exists()
