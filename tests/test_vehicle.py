"""Vehicle files: the allocation matrix of eq. (5), hover speeds, conversions, and bad files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wrenchid.errors import VehicleError
from wrenchid.vehicle import (
    c_t_to_k_t,
    k_q_to_c_q,
    k_t_to_c_t,
    load_vehicle,
    vehicle_from_dict,
)

KT, KQ, L = 5.3e-6, 7.0e-8, 0.17


def _plus_quad(**extra: object) -> dict[str, object]:
    d: dict[str, object] = {
        "name": "q",
        "mass": 0.55,
        "inertia": [3e-3, 3e-3, 4e-3],
        "rotors": [
            {"position": [L, 0, 0], "axis": [0, 0, -1], "spin": 1, "group": "main"},
            {"position": [0, L, 0], "axis": [0, 0, -1], "spin": -1, "group": "main"},
            {"position": [-L, 0, 0], "axis": [0, 0, -1], "spin": 1, "group": "main"},
            {"position": [0, -L, 0], "axis": [0, 0, -1], "spin": -1, "group": "main"},
        ],
        "propulsion": {"main": {"k_t": KT, "k_q": KQ, "i_r": 3e-5, "k_q0": 0.016, "k_q1": -5e-4}},
    }
    d.update(extra)
    return d


def test_allocation_of_plus_quad_matches_hand_derivation() -> None:
    v = vehicle_from_dict(_plus_quad())
    # Derived by hand: thrust T along n = -e3 (up). Front rotor at (L,0,0): r x n = (0, L, 0),
    # a nose-up (+pitch) moment; right rotor at (0,L,0): r x n = (-L, 0, 0), a left-roll moment.
    # Drag torque δ k_Q n: δ = +1 gives -k_Q about z (body yaws counter-clockwise from above).
    expected = np.array(
        [
            [0, 0, 0, 0],
            [0, 0, 0, 0],
            [-KT, -KT, -KT, -KT],
            [0, -KT * L, 0, KT * L],
            [KT * L, 0, -KT * L, 0],
            [-KQ, KQ, -KQ, KQ],
        ]
    )
    np.testing.assert_allclose(v.allocation(), expected, rtol=1e-12, atol=1e-20)


def test_k_q_from_the_torque_ratio_when_only_the_ratio_is_known() -> None:
    ratio = 0.02
    v = vehicle_from_dict(_plus_quad(propulsion={"main": {"k_t": KT, "torque_ratio": ratio}}))
    np.testing.assert_allclose(v.k_q, np.full(4, ratio * KT), rtol=1e-12)
    # the yaw row of B: δ_i k_T ratio n_z with n_z = -1 (hand-derived as above)
    np.testing.assert_allclose(v.allocation()[5], [-ratio * KT, ratio * KT] * 2, rtol=1e-12)
    given = vehicle_from_dict(_plus_quad(propulsion={"main": {"k_t": KT, "k_q": KQ,
                                                              "torque_ratio": ratio}}))
    np.testing.assert_allclose(given.k_q, np.full(4, KQ))      # a given k_q wins
    with pytest.raises(VehicleError, match="k_q"):
        _ = vehicle_from_dict(_plus_quad(propulsion={"main": {"k_t": KT}})).k_q


def test_hover_speeds_balance_weight() -> None:
    v = vehicle_from_dict(_plus_quad())
    w = v.hover_speeds()
    np.testing.assert_allclose(w, math.sqrt(0.55 * 9.81 / (4 * KT)), rtol=1e-10)
    wrench = v.control_wrench(w)
    np.testing.assert_allclose(wrench, [0, 0, -0.55 * 9.81, 0, 0, 0], atol=1e-12)


def test_hover_with_cog_offset_cancels_gravity_torque() -> None:
    v = vehicle_from_dict(_plus_quad(cog=[0.01, 0.0, 0.0]))
    w = v.hover_speeds()
    wrench = v.control_wrench(w)
    # CoG 1 cm forward: gravity pulls the nose down with M g x_g about -y; the rotors push back
    assert wrench[4] == pytest.approx(0.55 * 9.81 * 0.01, rel=1e-9)
    assert wrench[2] == pytest.approx(-0.55 * 9.81, rel=1e-9)
    assert w[0] > w[2]  # the front rotor works harder


def test_rotor_acceleration_and_current_torque_models() -> None:
    v = vehicle_from_dict(_plus_quad())
    w = np.full((1, 4), 500.0)
    acc = np.array([[100.0, 0.0, 0.0, 0.0]])
    d = v.control_wrench(w, rotor_accel=acc) - v.control_wrench(w)
    # only yaw changes: δ_0 I_r ω̇_0 n_0 = +1 * 3e-5 * 100 * (-1) about z
    np.testing.assert_allclose(d[0], [0, 0, 0, 0, 0, -3e-3], atol=1e-15)
    i = np.array([[2.0, 2.0, 2.0, 1.0]])
    q = (0.016 - 5e-4 * i) * i
    yaw = v.control_wrench(w, rotor_current=i)[0, 5]
    assert yaw == pytest.approx(-q[0, 0] + q[0, 1] - q[0, 2] + q[0, 3], rel=1e-12)


def test_ct_convention_gives_table_iv_hover() -> None:
    # Table IV hexacopter: with C_T in the rev/s convention hover is near 600-750 rad/s;
    # with ω in rad/s it would be about ten times lower, as the README's conventions note.
    rho, d = 1.225, 0.254
    k_up = c_t_to_k_t(5.1137e-2, rho, d)
    assert k_up == pytest.approx(1.225 * 5.1137e-2 * 0.254**4 / (4 * math.pi**2), rel=1e-12)
    k_lo = c_t_to_k_t(7.8176e-2, rho, d)
    w = math.sqrt(2.445 * 9.81 / (3 * (k_up + k_lo)))
    assert 550 < w < 800
    assert k_t_to_c_t(k_up, rho, d) == pytest.approx(5.1137e-2, rel=1e-12)
    assert k_q_to_c_q(1e-7, rho, d) > 0


def test_bundled_vehicles_load(hummingbird_path: Path, hexacopter_path: Path) -> None:
    hb = load_vehicle(hummingbird_path)
    assert hb.n_rotors == 4 and hb.hull is not None and hb.hull.box is not None
    hx = load_vehicle(hexacopter_path)
    assert hx.groups == ("upper", "lower")
    assert hx.ft_sensor is not None
    # rpy (0, 0, 30 deg) relative to FLU: the sensor's z axis points up, body -z
    np.testing.assert_allclose(hx.ft_sensor.rotation[:, 2], [0, 0, -1], atol=1e-12)


def test_yaml_round_trip(tmp_path: Path, hexacopter_path: Path) -> None:
    v = load_vehicle(hexacopter_path)
    out = tmp_path / "v.yaml"
    v.save(out)
    w = load_vehicle(out)
    np.testing.assert_allclose(w.allocation(), v.allocation(), rtol=1e-12)
    np.testing.assert_allclose(w.ft_sensor.rotation, v.ft_sensor.rotation, atol=1e-9)  # type: ignore[union-attr]
    np.testing.assert_allclose(w.hull.vertices, v.hull.vertices)  # type: ignore[union-attr]


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


BASE = """
mass: 0.55
inertia: [3.0e-3, 3.0e-3, 4.0e-3]
rotors:
  - {position: [0.1, 0, 0], axis: [0, 0, -1], spin: 1, group: main}
propulsion:
  main: {k_t: 5.0e-6, k_q: 7.0e-8}
"""


@pytest.mark.parametrize(
    ("old", "new", "expect"),
    [
        ("mass: 0.55\n", "", "mass: required key is missing"),
        ("mass: 0.55", "mass: -1", "mass: expected a positive number (kg), got -1"),
        ("[0.1, 0, 0]", "[0.1, 0]", "rotors[0].position: expected 3 numbers (m), got 2"),
        ("axis: [0, 0, -1]", "axis: [0, 0, -2]",
         "rotors[0].axis: expected a unit vector, got length 2"),
        ("group: main}", "group: top}",
         "rotors[0].group: expected a group defined under propulsion"),
        ("[3.0e-3, 3.0e-3, 4.0e-3]", "[[1, 0, 0], [0, 1, 0], [0, 0, 0]]",
         "inertia: expected a positive-definite matrix"),
        ("[3.0e-3, 3.0e-3, 4.0e-3]", "[1.0e-3, 1.0e-3, 4.0e-3]", "triangle inequality"),
        ("spin: 1", "spin: 2", "rotors[0].spin: expected 1 or -1, got 2"),
        ("k_t: 5.0e-6", "k_t: abc",
         "propulsion.main.k_t: expected a number (N/(rad/s)²), got 'abc'"),
        ("mass: 0.55", "mass: 0.55\nmas: 1", "mas: unknown key"),
    ],
)
def test_bad_vehicle_files_name_file_key_expected_got(
    tmp_path: Path, old: str, new: str, expect: str
) -> None:
    assert old in BASE
    p = _write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(VehicleError) as err:
        load_vehicle(p)
    msg = str(err.value)
    assert msg.startswith(str(p))
    assert expect in msg
    assert "\n" not in msg


def test_ct_needs_diameter(tmp_path: Path) -> None:
    p = _write(tmp_path, BASE.replace("k_t: 5.0e-6", "c_t: 0.05"))
    with pytest.raises(VehicleError, match=r"propulsion\.main\.c_t: expected every rotor"):
        load_vehicle(p)


def test_missing_coefficient_is_reported_when_used(tmp_path: Path) -> None:
    v = load_vehicle(_write(tmp_path, BASE.replace(", k_q: 7.0e-8", "")))
    with pytest.raises(VehicleError, match=r"propulsion\.main\.k_q: needed for rotor 0"):
        v.allocation()


def test_invalid_yaml_names_the_line(tmp_path: Path) -> None:
    p = _write(tmp_path, "mass: [1, 2\ninertia: 3\n")
    with pytest.raises(VehicleError, match=r"bad\.yaml: line \d+: not valid YAML"):
        load_vehicle(p)


HB_TEXT = (Path(__file__).resolve().parents[1] / "datasets" / "vehicles" /
           "hummingbird.yaml").read_text(encoding="utf-8")


def test_a_key_given_twice_is_an_error(tmp_path: Path) -> None:
    """PyYAML would keep the last of two `mass:` lines silently; the user meant one."""
    p = tmp_path / "v.yaml"
    p.write_text(HB_TEXT + "mass: 5.5\n", encoding="utf-8")
    line = HB_TEXT.count("\n") + 1
    with pytest.raises(VehicleError, match=rf"v\.yaml: line {line}: .*key 'mass' appears twice"):
        load_vehicle(p)
    p.write_text(HB_TEXT.replace("k_t: 5.3e-6,", "k_t: 5.3e-6, k_t: 1.0e-4,"), encoding="utf-8")
    with pytest.raises(VehicleError, match="key 'k_t' appears twice"):
        load_vehicle(p)


def test_exponent_numbers_without_a_point_are_numbers(tmp_path: Path) -> None:
    p = tmp_path / "v.yaml"
    p.write_text(HB_TEXT.replace("mass: 0.55", "mass: 55e-2").replace("k_t: 5.3e-6",
                                                                        "k_t: 53e-7"),
                 encoding="utf-8")
    v = load_vehicle(p)
    assert v.mass == 0.55 and v.propulsion["main"].k_t == pytest.approx(5.3e-6, rel=1e-12)


def test_a_vehicle_file_that_is_not_a_mapping(tmp_path: Path) -> None:
    p = tmp_path / "list.yaml"
    p.write_text("- a\n- b\n", encoding="utf-8")
    with pytest.raises(VehicleError, match=r"list\.yaml: the top level: expected a mapping"):
        load_vehicle(p)
