"""``wrenchid calibrate``: drag coefficients and detector thresholds from contact-free flights.

Truth: closed-loop flights integrated by scipy's solve_ivp under a known body drag D and rotor
drag k_d (tests/_wrench_truth.py, the model written out rotor by rotor), written as logs in the
wrenchid Parquet layout with accelerometer noise; and the real Crazyflie flights of the
nanodrone-sysid-benchmark, which have no contact.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _wrench_truth import DRAG, ROTOR_DRAG, write_parquet_log
from cliutil import CliResult

from wrenchid.calibrate import CalibrateOptions, calibrate
from wrenchid.errors import ConfigError
from wrenchid.replay import run_replay
from wrenchid.vehicle import Vehicle, load_vehicle

VEHICLES = Path(__file__).resolve().parents[1] / "datasets" / "vehicles"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def bare() -> Vehicle:
    """The Hummingbird without drag coefficients (what calibrate is to find)."""
    return replace(load_vehicle(VEHICLES / "hummingbird.yaml"), drag=None, rotor_drag=None)


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory, drag_flights: dict[str, object]
         ) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("calib")
    return {name: write_parquet_log(tr, root / f"{name}.parquet",  # type: ignore[arg-type]
                                    np.random.default_rng(seed))
            for seed, (name, tr) in enumerate(drag_flights.items())}


@pytest.fixture(scope="module")
def calibrated(logs: dict[str, Path], bare: Vehicle) -> object:
    return calibrate([logs["A"]], bare)


def test_the_drag_coefficients_are_found(calibrated: object) -> None:
    """Fitted on flight A (dashes at 4 and 3 m/s along x then y, accelerometer noise 0.05 m/s²).

    In the rotor plane, body drag D and rotor drag k_d Σω differ only through the few per cent
    that Σω varies in this flight: the fit cannot tell them apart, says so (rotor_drag not
    determined, not written) and keeps the body drag, which then carries both: D_x, D_y equal to
    D + k_d Σω within 2 % (Σω varies 4 % here), with the vertical D_z (no rotor term) within its
    95 % interval. The residual of f̂_e falls to the accelerometer's noise (0.006 N through the
    estimator's low-pass) on the fitted and the held-out part, from 0.1-0.2 N on the axis each
    part moves along."""
    res = calibrated
    coefs = {c.name: c for c in res.coefficients}  # type: ignore[attr-defined]
    assert coefs["rotor_drag"].written is None and coefs["rotor_drag"].reason
    veh = res.vehicle  # type: ignore[attr-defined]
    assert veh.rotor_drag is None
    sum_w = 4 * float(np.mean(veh.hover_speeds()))
    for j in (0, 1):
        assert float(veh.drag[j]) == pytest.approx(DRAG[j] + ROTOR_DRAG * sum_w, rel=0.02)
    z = coefs["drag_z"]
    assert z.determined and z.ci95[0] <= DRAG[2] <= z.ci95[1]
    for part, axis in (("fit", 0), ("holdout", 1)):
        spread = res.spread[part]  # type: ignore[attr-defined]
        assert spread["before"][axis] > 0.1, (part, spread)
        assert max(spread["after"]) < 0.01, (part, spread)


def test_rotor_drag_is_found_when_the_rotor_speeds_tell_it_apart(
        logs: dict[str, Path], bare: Vehicle) -> None:
    """The rotor-drag regressor on its own: with the body drag removed at its true value, the
    rotor drag fitted alone on flights A and B comes out at the truth, within its 95 % interval
    and to better than 20 % (N·s/m per rad/s): what the regressor, through the estimator's
    low-pass, stands for."""
    from wrenchid.calibrate import _design, _read
    from wrenchid.identify.regression import fit_linear

    opts = CalibrateOptions()
    data = [_read(logs[k], bare, opts) for k in ("A", "B")]
    # the body drag removed with its true value, the rotor drag fitted alone
    true_d = np.array(DRAG)
    shifted = [replace(d, result=replace(d.result, estimate=replace(
        d.result.estimate, force=d.result.estimate.force - d.regressors[:, :, :3] @ true_d)))
        for d in data]
    fit = fit_linear(_design(shifted, [3], "fit"), primary=1)
    lo, hi = fit.interval(0.95)
    assert lo[0] <= ROTOR_DRAG <= hi[0] and fit.se[0] < 0.2 * ROTOR_DRAG, (fit.theta, fit.se)


def test_calibrated_thresholds_are_written_and_used(calibrated: object, logs: dict[str, Path],
                                                    bare: Vehicle) -> None:
    """Flight B (dashes at 3.5 and 2.5 m/s, another noise seed) replayed with the published
    vehicle (no drag, automatic thresholds) cries wolf: the drag of the dashes, up to 0.4 N, is
    reported as wind. Replayed with the file calibrated on A (its drag model removed, its
    thresholds from the vehicle file, say the sources): no event at all."""
    before = run_replay(logs["B"], bare)
    assert [e for e in before.detection.events if e.kind in ("wind", "contact", "collision")]
    veh = calibrated.vehicle  # type: ignore[attr-defined]
    assert veh.detector is not None and veh.detector.f_c is not None
    assert veh.detector.highpass == "butter" and veh.detector.cutoff_hz == 2.0
    after = run_replay(logs["B"], veh)
    assert after.detection.events == ()
    assert dict(after.detection.sources) == {"f_c": "vehicle file", "f_k": "vehicle file"}
    assert after.drag is not None
    np.testing.assert_allclose(after.detection.f_c, veh.detector.f_c)


def test_a_hover_determines_no_drag(logs: dict[str, Path], bare: Vehicle) -> None:
    """A hover has no speed to see drag with: every coefficient is reported as not determined
    (interval containing 0, or not positive) and none is written; the vehicle file keeps
    having no drag, and still gets its thresholds."""
    res = calibrate([logs["hover"]], bare)
    assert res.coefficients and all(c.written is None and c.reason for c in res.coefficients)
    assert res.vehicle.drag is None and res.vehicle.rotor_drag is None
    assert res.vehicle.detector is not None and res.vehicle.detector.f_k is not None


def test_options_are_checked(logs: dict[str, Path], bare: Vehicle) -> None:
    with pytest.raises(ConfigError, match="`holdout`"):
        CalibrateOptions(holdout=1.5)
    with pytest.raises(ConfigError, match="`margin`"):
        CalibrateOptions(margin=0.5)
    with pytest.raises(ConfigError, match="`logs`"):
        calibrate([], bare)


def test_cli_writes_the_vehicle_file_replay_then_uses(cli: object, logs: dict[str, Path],
                                                      bare: Vehicle, tmp_path: Path) -> None:
    """The command line: coefficients with intervals, residual spread before and after, the
    thresholds and where they come from; the file it writes is a vehicle file replay reads
    and takes its thresholds from (the replay says so)."""
    src = tmp_path / "v.yaml"
    bare.save(src)
    out = tmp_path / "cal.yaml"
    r: CliResult = cli("calibrate", str(logs["A"]), "--vehicle", str(src), "-o",  # type: ignore[operator]
                       str(out))
    assert r.returncode == 0, r.stderr
    assert "residual std (held-out data)" in r.stdout and "95 %" in r.stdout
    assert "thresholds" in r.stdout and f"wrote {out}" in r.stdout
    veh = load_vehicle(out)
    assert veh.detector is not None and veh.calibration is not None
    assert veh.calibration["logs"][0]["sha256"]
    rep = cli("replay", str(logs["B"]), "-v", str(out), "-o", str(tmp_path / "rep"))  # type: ignore[operator]
    assert rep.returncode == 0, rep.stderr
    assert "(vehicle file)" in rep.stdout and "drag model: body drag" in rep.stdout
    # the vehicle file may be its own output: replaced as a whole
    again = cli("calibrate", str(logs["A"]), "-v", str(out), "-o", str(out))  # type: ignore[operator]
    assert again.returncode == 0, again.stderr


@pytest.mark.parametrize(("args", "needle"), [
    (["--holdout", "2"], "--holdout"),
    (["--detector", "f_c=0.1"], "f_c and f_k are what calibrate sets"),
    (["--k-sigma", "-1"], "--k-sigma"),
])
def test_cli_bad_input_one_line_nothing_written(cli: object, logs: dict[str, Path],
                                                bare: Vehicle, tmp_path: Path,
                                                args: list[str], needle: str) -> None:
    src = tmp_path / "v.yaml"
    bare.save(src)
    out = tmp_path / "cal.yaml"
    r = cli("calibrate", str(logs["hover"]), "-v", str(src), "-o", str(out), *args)  # type: ignore[operator]
    assert r.returncode == 2 and needle in r.stderr
    assert r.stderr.startswith("wrenchid: error: ") and r.stderr.count("\n") == 1
    assert not out.exists()
    d = tmp_path / "adir"
    d.mkdir()
    r = cli("calibrate", str(logs["hover"]), "-v", str(src), "-o", str(d))  # type: ignore[operator]
    assert r.returncode == 2 and "is a directory" in r.stderr


# ---- real data ---------------------------------------------------------------------------------

CRAZYFLIE = VEHICLES / "crazyflie21_brushless.yaml"


def _nanodrone(shared_data: Path, flight: str) -> Path:
    return (shared_data / "nanodrone-sysid-benchmark" / "processed" / "train"
            / f"{flight}_20251017_run1.parquet")


@pytest.mark.shared_data
def test_crazyflie_calibrated_on_one_flight_replays_the_others_clean(shared_data: Path) -> None:
    """The real Crazyflie flights (no contact) with the published model: replayed as is, they
    give collisions (the square flight a dozen and more); calibrated on the aggressive square
    flight, the other two replay with no collision and no contact at default settings. The fit
    finds a vertical drag and the rotor-plane drag (as rotor drag; the body drag in x and y,
    which the flights cannot tell from it, comes out negative and is not written), and removes
    more than half the horizontal residual variance on held-out data."""
    veh = load_vehicle(CRAZYFLIE)
    raw = run_replay(_nanodrone(shared_data, "square"), veh)
    assert sum(e.kind == "collision" for e in raw.detection.events) >= 10
    res = calibrate([_nanodrone(shared_data, "square")], veh)
    written = {c.name: c.written for c in res.coefficients if c.written is not None}
    assert set(written) == {"drag_z", "rotor_drag"}
    assert np.all(res.removed_fraction("holdout")[:2] > 0.5)
    for flight in ("random1", "multisine"):
        out = run_replay(_nanodrone(shared_data, flight), res.vehicle)
        kinds = [e.kind for e in out.detection.events]
        assert "collision" not in kinds and "contact" not in kinds, (flight, kinds)
