"""The gains file: vehicle references, defaults, and one clear message per bad value."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wrenchid.errors import ConfigError, VehicleError
from wrenchid.iss import gains_from_dict, load_gains

ROOT = Path(__file__).resolve().parents[2]
HUMMINGBIRD_GAINS = ROOT / "datasets" / "gains" / "hummingbird_impedance.yaml"


def test_vehicle_reference_fills_mass_inertia_and_thrust() -> None:
    g = load_gains(HUMMINGBIRD_GAINS)
    assert g.mass == 0.55
    np.testing.assert_allclose(np.diag(g.inertia), [3e-3, 3e-3, 4e-3])
    assert g.T_max == pytest.approx(4 * 5.3e-6 * 762.0**2, rel=1e-12)  # 12.31 N
    assert g.virtual_inertia is not None and np.allclose(g.virtual_inertia, g.inertia)


BASE = {
    "mass": 0.625, "virtual_mass": 0.25, "K1": [0, 0, 2], "D1": 1.0, "inertia": [3e-3, 3e-3, 4e-3],
    "c_v": 256, "D2": 32, "K_I_f": 10, "K_I_m": 30, "T_max": 12.3,
}


@pytest.mark.parametrize(
    ("change", "needles"),
    [
        ({"D1": -1.0}, ["D1", "positive definite", "-1"]),
        ({"D2": [1, -2, 1]}, ["D2", "positive definite"]),
        ({"virtual_mass": 0.0}, ["virtual_mass", "positive number"]),
        ({"virtual_mass": -0.3}, ["virtual_mass", "positive number"]),
        ({"K1": [1, 2]}, ["K1", "3×3", "shape (2,)"]),
        ({"K1": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]}, ["K1", "symmetric"]),
        ({"K1": [-1, 0, 2]}, ["K1", "positive semidefinite"]),
        ({"c_v": "high"}, ["c_v", "a number"]),
        ({"c_v": True}, ["c_v", "a number"]),
        ({"dampng": 1}, ["dampng", "unknown key"]),
        ({"T_max": None}, ["T_max", "missing"]),
    ],
)
def test_bad_gains(change: dict[str, object], needles: list[str]) -> None:
    data = {**BASE, **change}
    with pytest.raises(ConfigError) as err:
        gains_from_dict(data, source="g.yaml")
    msg = str(err.value)
    assert msg.startswith("g.yaml: ")
    for n in needles:
        assert n in msg, msg


@pytest.mark.parametrize("key", ["mass", "K1", "D1", "inertia", "c_v", "D2", "K_I_f", "K_I_m"])
def test_missing_key(key: str) -> None:
    data = {k: v for k, v in BASE.items() if k != key}
    with pytest.raises(ConfigError, match=f"g.yaml: {key}: missing required key"):
        gains_from_dict(data, source="g.yaml")


def test_defaults_and_bad_files(tmp_path: Path) -> None:
    data = {k: v for k, v in BASE.items() if k != "virtual_mass"}
    g = gains_from_dict(data)
    assert g.virtual_mass == g.mass and g.mu_bar == 1.0 and g.c1 is None
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass: [1,\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bad\.yaml: line"):
        load_gains(bad)
    with pytest.raises(ConfigError, match="no such file"):
        load_gains(tmp_path / "none.yaml")
    ref = tmp_path / "ref.yaml"
    ref.write_text("vehicle: missing_vehicle.yaml\n", encoding="utf-8")
    with pytest.raises(VehicleError, match=r"missing_vehicle\.yaml"):
        load_gains(ref)
