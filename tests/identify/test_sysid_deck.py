"""A whole vehicle on a one-axis load cell: the Bitcraze system-id deck export.

The reader is checked against a plain-text parse of the file; the identification against a
synthetic deck ramp with known k_T, thrust_max and curve exponent, and on the real Crazyflie 2.1
ramp against the published method (the repository's own: thrust/4 against the mean RPM²,
ω in rad/s, no intercept; its quadratic fit of thrust against pwm for the value at full pwm),
both computed here with plain numpy from the CSV text.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from wrenchid.logs import open_log
from wrenchid.recording import ReadOptions

DECK = "crazyflie-system-id/cf2.1-stock-prop.csv"
CF21 = Path(__file__).resolve().parents[2] / "datasets" / "vehicles" / "crazyflie21.yaml"
G0 = 9.80665
RPM = 2 * math.pi / 60


def _plain(path: Path) -> dict[str, np.ndarray]:
    """The columns by header, parsed with the standard library only."""
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = np.array([[float(c) for c in ln.split(",")] for ln in lines[1:] if ln.strip()])
    return {h: rows[:, j] for j, h in enumerate(header)}


def _synthetic(path: Path, rng: np.random.Generator, k_t: float, t_max: float, expo: float,
               rate: float = 100.0) -> None:
    """A deck ramp without a time column: pwm up to 65500 and back in steps of 500 every
    0.1 s; each rotor's thrust follows the command through the curve (its speed from k_T),
    the load cell reads the sum with noise and a 1 g offset-free zero."""
    up = np.arange(0, 65501, 500)
    pwm = np.repeat(np.concatenate([up, up[::-1]]), int(rate / 10))
    r = pwm / 65535
    spread = np.array([1.0, 0.97, 1.02, 0.99])           # unequal rotors, same command
    thrust = t_max * ((1 - expo) * r + expo * r * r)[:, None] * spread
    omega = np.sqrt(thrust / k_t)
    rpm = np.round(omega / RPM + 20 * rng.standard_normal(omega.shape)).clip(0)
    weight = thrust.sum(axis=1) / (G0 * 1e-3) + 0.05 * rng.standard_normal(pwm.size)
    lines = ["weight[g],pwm,vbat[V],rpm1,rpm2,rpm3,rpm4,v[V],i[A],p[W]"]
    for k in range(pwm.size):
        lines.append(f"{weight[k]:.5f},{pwm[k]},3.9,{rpm[k, 0]:.0f},{rpm[k, 1]:.0f},"
                     f"{rpm[k, 2]:.0f},{rpm[k, 3]:.0f},3.8,1.0,3.8")
    path.write_text("\n".join(lines) + "\n")


def _identified(out: Path) -> dict[str, dict[str, float]]:
    doc = yaml.safe_load(out.read_text())
    return doc["identification"]["parameters"]  # type: ignore[no-any-return]


def test_synthetic_deck_gives_k_t_and_the_curve(tmp_path: Path, rng: np.random.Generator,
                                                cli) -> None:
    log = tmp_path / "deck.csv"
    k_t, t_max, expo = 2.1e-8, 0.13, 0.6
    _synthetic(log, rng, k_t, t_max, expo)
    out = tmp_path / "p.yaml"
    res = cli("identify", log, "--vehicle", CF21, "--rate", "100", "-o", out)
    assert res.returncode == 0, res.stderr
    got = _identified(out)
    # k_T of the mean rotor: T/4 = k_T mean ω_i² holds exactly for unequal rotors
    assert got["propulsion.main.k_t"]["value"] == pytest.approx(k_t, rel=0.005)
    # the curve of the mean rotor: thrust_max times the mean spread (1.0)
    assert got["propulsion.main.thrust_max"]["value"] == pytest.approx(t_max, rel=0.01)
    assert got["propulsion.main.thrust_expo"]["value"] == pytest.approx(expo, abs=0.02)
    lo, hi = got["propulsion.main.thrust_expo"]["ci95"]
    assert lo < expo < hi
    written = yaml.safe_load(out.read_text())["propulsion"]["main"]
    assert {"k_t", "thrust_max", "thrust_expo"} <= set(written)


def test_deck_without_time_needs_the_rate(tmp_path: Path, rng: np.random.Generator,
                                          cli) -> None:
    log = tmp_path / "deck.csv"
    _synthetic(log, rng, 2e-8, 0.13, 0.6)
    out = tmp_path / "p.yaml"
    for extra in ([], ["--rate", "0"], ["--rate", "nan"]):
        res = cli("identify", log, "--vehicle", CF21, "-o", out, *extra)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and "--rate" in lines[0]
        assert not out.exists()
    assert str(log) in cli("inspect", log).stderr
    res = cli("inspect", log, "--rate", "100")
    assert res.returncode == 0 and "actuator_command" in res.stdout


def test_wrenchid_layout_without_time_at_a_given_rate(tmp_path: Path) -> None:
    p = tmp_path / "plain.csv"
    p.write_text("thrust[N],rotor_speed.w0[rpm]\n" + "".join(f"{0.1 * k},{1000 + k}\n"
                                                            for k in range(50)))
    rec = open_log(p, ReadOptions(sample_rate_hz=50.0))
    s = rec.streams["thrust"]
    assert np.array_equal(s.t_ns, np.arange(50) * 20_000_000)
    assert rec.metadata["sample_rate_hz"] == 50.0


@pytest.mark.shared_data
def test_real_deck_is_read_as_logged(shared_data: Path) -> None:
    path = shared_data / DECK
    cols = _plain(path)
    rec = open_log(path, ReadOptions(sample_rate_hz=100.0))
    assert rec.metadata["layout"] == "bitcraze-sysid-deck"
    assert np.allclose(rec.streams["thrust"].values[:, 0], cols["weight[g]"] * G0 * 1e-3)
    speeds = np.column_stack([cols[f"rpm{i}"] for i in range(1, 5)]) * RPM
    assert np.allclose(rec.streams["rotor_speed"].values, speeds)
    duty = rec.streams["actuator_command"].values
    assert np.allclose(duty, cols["pwm"][:, None] / 65535) and rec.streams[
        "actuator_command"].unit == "1"
    assert np.allclose(rec.streams["supply_current"].values[:, 0], cols["i[A]"])
    t = rec.streams["thrust"].t_ns
    assert t.size == len(cols["pwm"]) and np.all(np.diff(t) == 10_000_000)


@pytest.mark.shared_data
def test_real_deck_k_t_and_curve_against_the_published_method(shared_data: Path, tmp_path: Path,
                                                              cli) -> None:
    path = shared_data / DECK
    cols = _plain(path)
    per_rotor = cols["weight[g]"] / 4 * G0 * 1e-3                      # N per motor
    mean_w = np.mean([cols[f"rpm{i}"] for i in range(1, 5)], axis=0) * RPM
    k_ref = float(per_rotor @ mean_w**2 / (mean_w**2 @ mean_w**2))     # no intercept
    assert k_ref == pytest.approx(2.02e-8, rel=0.005)                  # the data's own figure
    # the repository's pwm2thrust.py: thrust/4 against pwm, a quadratic with intercept
    poly = np.polyfit(cols["pwm"], cols["weight[g]"] / 4, 2)
    t_full_ref = float(np.polyval(poly, 65535)) * G0 * 1e-3

    out = tmp_path / "cf.yaml"
    res = cli("identify", path, "--vehicle", CF21, "--rate", "100", "-o", out)
    assert res.returncode == 0, res.stderr
    got = _identified(out)
    k_t = got["propulsion.main.k_t"]
    assert k_t["value"] == pytest.approx(k_ref, rel=0.01)
    assert k_t["ci95"][0] < k_ref < k_t["ci95"][1]
    t_max = got["propulsion.main.thrust_max"]["value"]
    # the load cell lags the ramp (thrust 4 % apart up and down at one speed) and the battery
    # sags from 3.9 V to 3.0 V at full pwm: the curve agrees with the quadratic within 3 %
    assert t_max == pytest.approx(t_full_ref, rel=0.03)
    e = got["propulsion.main.thrust_expo"]
    assert 0.0 < e["value"] < 1.0 and e["std_error"] < 0.1
    fits = yaml.safe_load(out.read_text())["identification"]["fits"]
    assert fits["rotor.thrust"]["method"]["rotors"] == 4
    assert fits["rotor.thrust"]["model"].startswith("T/N = k_T mean_i ω_i²")
