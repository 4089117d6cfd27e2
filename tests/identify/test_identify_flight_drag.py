"""``identify --mode flight``: body drag D and rotor drag k_d from the translational balance.

Truth: closed-loop fast flights integrated by scipy's solve_ivp under a known body drag D and
rotor drag k_d (tests/_wrench_truth.py, the model written out rotor by rotor), with white
accelerometer noise of 0.05 m/s².
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _wrench_truth import DRAG, ROTOR_DRAG, to_flight, write_parquet_log
from cliutil import CliResult

from wrenchid.identify.flight import FlightOptions, identify_flight
from wrenchid.vehicle import Vehicle, load_vehicle

VEHICLES = Path(__file__).resolve().parents[2] / "datasets" / "vehicles"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def bare() -> Vehicle:
    """The Hummingbird without drag coefficients."""
    return replace(load_vehicle(VEHICLES / "hummingbird.yaml"), drag=None, rotor_drag=None)


def _noisy(tr: object, seed: int, streams: tuple[str, ...] | None = None) -> object:
    rng = np.random.default_rng(seed)
    acc = tr.accel + rng.normal(scale=0.05, size=tr.accel.shape)  # type: ignore[attr-defined]
    imu = np.hstack([acc, tr.gyro])  # type: ignore[attr-defined]
    if streams is None:
        return to_flight(tr, overrides={"imu": imu})  # type: ignore[arg-type]
    return to_flight(tr, streams=streams, overrides={"imu": imu})  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["A", "B"])
def test_drag_is_identified_with_intervals(drag_flights: dict[str, object], bare: Vehicle,
                                           name: str) -> None:
    """Flights A (4 then 3 m/s) and B (3.5 then 2.5 m/s), each alone. D_z (vertical, no rotor
    term): its 95 % interval holds the truth, within 5 %. In the rotor plane body and rotor
    drag are told apart only by how much Σω varies (a few per cent): on A both are determined
    (standard errors about 30 %) and every interval holds its truth; on B the rotor drag is
    not (dropped, not written, with the reason) and the body drag carries both. Either way the
    drag written makes at hover speed, D_j + k_d Σω, that of the truth within 5 %."""
    res = identify_flight([_noisy(drag_flights[name], 3)], bare)  # type: ignore[list-item]
    p = {e.key: e for e in res.parameters}
    z = p["drag.z"]
    assert z.applied and z.ci95[0] <= DRAG[2] <= z.ci95[1], z
    assert z.value == pytest.approx(DRAG[2], rel=0.05)
    rotor = p["rotor_drag"]
    if name == "A":
        assert rotor.applied
        truth = {"drag.x": DRAG[0], "drag.y": DRAG[1], "rotor_drag": ROTOR_DRAG}
        for key, want in truth.items():
            e = p[key]
            assert e.applied and e.ci95[0] <= want <= e.ci95[1], (key, e)
    else:
        assert not rotor.applied and "not determined" in (rotor.note or ""), rotor
    k_d = rotor.value if rotor.applied else 0.0
    sum_w = 4 * float(np.mean(bare.hover_speeds()))
    for j, ax in enumerate("xy"):
        e = p[f"drag.{ax}"]
        assert e.applied and e.std_error > 0 and e.unit == "N·s/m"
        assert e.value + k_d * sum_w == pytest.approx(DRAG[j] + ROTOR_DRAG * sum_w, rel=0.05)
    assert any(f.name == "flight.drag" for f in res.fits)


def test_a_hover_determines_no_drag(drag_flights: dict[str, object], bare: Vehicle) -> None:
    """A hover (no speed): no drag coefficient is determined; none is written, each says why,
    and the printed table shows ``kept prior``."""
    from wrenchid.identify.api import apply_parameters

    res = identify_flight([_noisy(drag_flights["hover"], 4)], bare)  # type: ignore[list-item]
    drag = [e for e in res.parameters if e.key.startswith("drag.") or e.key == "rotor_drag"]
    assert drag and not any(e.applied for e in drag)
    assert all("not determined" in (e.note or "") for e in drag)
    v, _ = apply_parameters(bare, res)
    assert v.drag is None and v.rotor_drag is None


def test_no_velocity_no_drag_fit(drag_flights: dict[str, object], bare: Vehicle) -> None:
    """Without a velocity or position stream the drag stage says so and fits nothing; with
    ``drag`` off it is not run."""
    fl = _noisy(drag_flights["A"], 5, ("imu", "attitude", "rotor_speed"))
    res = identify_flight([fl], bare)  # type: ignore[list-item]
    assert not [e for e in res.parameters if e.key.startswith("drag")]
    assert any("drag is not identified" in w for w in res.warnings)
    off = identify_flight([fl], bare, FlightOptions(drag=False))  # type: ignore[list-item]
    assert not any("drag" in w for w in off.warnings)


def test_cli_writes_the_drag(cli: object, drag_flights: dict[str, object], bare: Vehicle,
                             tmp_path: Path) -> None:
    """``wrenchid identify --mode flight`` on a Parquet log of flight A: the table prints the
    drag rows with their intervals; the written file holds drag and rotor_drag and replay
    would use them."""
    log = write_parquet_log(drag_flights["A"], tmp_path / "a.parquet",  # type: ignore[arg-type]
                            np.random.default_rng(6))
    vin = tmp_path / "bare.yaml"
    vin.write_text(bare.to_yaml())
    out = tmp_path / "out.yaml"
    r: CliResult = cli("identify", "--mode", "flight", str(log), "-v", str(vin), "-o", str(out))  # type: ignore[operator]
    assert r.returncode == 0, r.stderr
    rows = [ln for ln in r.stdout.splitlines() if ln.lstrip().startswith(("drag.", "rotor_drag"))]
    assert len(rows) == 4, r.stdout
    v = load_vehicle(out)
    assert v.drag is not None and v.drag[2] == pytest.approx(DRAG[2], rel=0.05)
    assert v.rotor_drag is not None and v.rotor_drag > 0
    params = v.identification["parameters"]  # type: ignore[index]
    assert params["drag.z"]["ci95"][0] <= DRAG[2] <= params["drag.z"]["ci95"][1]


@pytest.mark.shared_data
def test_real_crazyflie_flights_agree_on_the_drag(shared_data: Path) -> None:
    """Two different real Crazyflie flights (nanodrone-sysid-benchmark, the authors' published
    model, no drag in the file): ``random1`` determines the body drag in the rotor plane,
    ``multisine`` the rotor drag instead (its body drag comes out negative and is not written),
    yet the rotor-plane drag they write, D_j + k_d Σω at hover rotor speeds, agrees within
    15 % on each axis, and the vertical drag D_z within 10 %: one vehicle's air, two flights."""
    from wrenchid.identify.api import IdentifyOptions, identify

    veh = load_vehicle(VEHICLES / "crazyflie21_brushless.yaml")
    root = shared_data / "nanodrone-sysid-benchmark" / "processed" / "train"
    sum_w = float(np.sum(veh.hover_speeds()))
    plane, vertical = {}, {}
    for flight in ("random1", "multisine"):
        res = identify([root / f"{flight}_20251017_run1.parquet"], veh,
                       IdentifyOptions(mode="flight"))
        v = res.vehicle
        assert v.drag is not None or v.rotor_drag is not None, flight
        d = np.zeros(3) if v.drag is None else np.asarray(v.drag, dtype=float)
        plane[flight] = d[:2] + (v.rotor_drag or 0.0) * sum_w
        vertical[flight] = d[2]
        drag = {p.key: p for p in res.parameters if p.fit == "flight.drag"}
        assert all(p.applied or p.note for p in drag.values())
    np.testing.assert_allclose(plane["random1"], plane["multisine"], rtol=0.15)
    assert vertical["random1"] == pytest.approx(vertical["multisine"], rel=0.10)
