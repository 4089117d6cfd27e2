"""The aerodynamic drag model removed before detection (wrenchid.estimate.drag).

Truth: the drag written out rotor by rotor in tests/_wrench_truth.py (``drag_wrench``), and
closed-loop flights integrated with it by scipy's solve_ivp.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _wrench_truth import DRAG, ROTOR_DRAG, drag_wrench, to_flight

from wrenchid.estimate import (
    EstimatorGains,
    EstimatorInput,
    compensate_drag,
    drag_force,
    drag_regressors,
    estimate,
    first_order_lowpass,
)
from wrenchid.estimate import drag as drag_module
from wrenchid.estimate.drag import body_velocity, drag_rate, flight_velocity
from wrenchid.frames import quat_normalize, quat_to_matrix
from wrenchid.vehicle import Vehicle, load_vehicle

VEHICLES = Path(__file__).resolve().parents[1] / "datasets" / "vehicles"
GAINS = EstimatorGains(50.0, 30.0)


@pytest.fixture(scope="module")
def hummingbird() -> Vehicle:
    return load_vehicle(VEHICLES / "hummingbird.yaml")


def _tilted(vehicle: Vehicle) -> Vehicle:
    """The Hummingbird with its rotors tilted 15° about their arms (a fully actuated layout)."""
    rotors = []
    for r in vehicle.rotors:
        arm = np.asarray(r.position, dtype=float) / np.linalg.norm(r.position)
        c, s = np.cos(np.radians(15.0)), np.sin(np.radians(15.0))
        axis = np.asarray(r.axis, dtype=float)
        axis = c * axis + s * np.cross(arm, axis)  # rotation about the arm
        rotors.append(replace(r, axis=axis / np.linalg.norm(axis)))
    return replace(vehicle, rotors=tuple(rotors))


@pytest.mark.parametrize("tilt", [False, True])
def test_drag_force_is_the_model_written_out(hummingbird: Vehicle, rng: np.random.Generator,
                                             tilt: bool) -> None:
    """drag_force (vectorised, in-plane parts of every rotor by projection) against the model
    written out rotor by rotor: −D ⊙ Rᵀv − k_d Σ |ω_i| (v_b − (n_iᵀv_b) n_i), random states,
    rotors along body z and tilted 15°: equal to rounding. For rotors along z the rotor term is
    −k_d Σω [v_x, v_y, 0], and drag_rate is D + k_d Σω (1, 1, 0)."""
    veh = _tilted(hummingbird) if tilt else hummingbird
    veh = replace(veh, drag=np.array(DRAG), rotor_drag=ROTOR_DRAG)
    n = 200
    q = quat_normalize(rng.normal(size=(n, 4)))
    v = rng.normal(scale=3.0, size=(n, 3))
    w = rng.uniform(300.0, 800.0, size=(n, 4))
    got = drag_force(veh, q, v, w)
    truth = drag_wrench(veh, DRAG, ROTOR_DRAG)
    want = np.array([truth(0.0, np.zeros(3), v[k], q[k], np.zeros(3), w[k])[:3]
                     for k in range(n)])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    if not tilt:
        v_b = np.einsum("nji,nj->ni", quat_to_matrix(q), v)
        np.testing.assert_allclose(v_b, body_velocity(q, v), atol=1e-12)
        expected = -np.array(DRAG) * v_b - ROTOR_DRAG * w.sum(axis=1)[:, None] * v_b * [1, 1, 0]
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
        rate = drag_rate(veh, w, n)
        np.testing.assert_allclose(rate, np.array(DRAG) + ROTOR_DRAG * w.sum(axis=1)[:, None]
                                   * [1, 1, 0], rtol=1e-12)


@pytest.fixture(scope="module")
def fast_flight(drag_flights: dict[str, object]) -> object:
    """12 s at 500 Hz: hover, dashes at 4 and 3 m/s, under body and rotor drag."""
    return drag_flights["A"]


def test_compensation_removes_the_drag_the_estimator_shows(hummingbird: Vehicle,
                                                           fast_flight: object) -> None:
    """A noise-free fast flight (up to 4 m/s, 0.5 N of drag) whose only external force is drag:
    with the true coefficients in the vehicle file, the compensated estimate is zero to the
    estimator's discretisation (< 1 % of the drag); the removed force is the drag through the
    force estimator's low-pass (the continuous first-order low-pass of the truth, within 2 % of
    its peak: the estimator's first-order hold against the truth's sampling)."""
    tr = fast_flight
    assert np.linalg.norm(tr.velocity, axis=1).max() > 3.5  # type: ignore[attr-defined]
    drag_true = tr.wrench[:, :3]  # type: ignore[attr-defined]
    peak = float(np.linalg.norm(drag_true, axis=1).max())
    assert peak > 0.4
    veh = replace(hummingbird, drag=np.array(DRAG), rotor_drag=ROTOR_DRAG)
    inp = EstimatorInput(tr.t, tr.accel, tr.gyro, tr.attitude, tr.tau,  # type: ignore[attr-defined]
                         tr.velocity)  # type: ignore[attr-defined]
    est = estimate(inp, veh, GAINS)
    comp = compensate_drag(est, veh, to_flight(tr), tr.attitude)  # type: ignore[arg-type,attr-defined]
    assert comp is not None and comp.rotor_speeds
    keep = tr.t > 0.2  # type: ignore[attr-defined]
    assert np.abs(est.force[keep]).max() > 0.3  # the drag is what the estimate shows
    assert np.abs(comp.estimate.force[keep]).max() < 0.01 * peak
    lp = first_order_lowpass(drag_true, 50.0, 2e-3)
    assert np.abs(comp.force[keep] - lp[keep]).max() < 0.02 * peak
    assert "air velocity = ground velocity" in comp.describe()
    # without coefficients nothing is removed
    bare = replace(hummingbird, drag=None, rotor_drag=None)
    assert compensate_drag(est, bare, to_flight(tr), tr.attitude) is None  # type: ignore[arg-type,attr-defined]


def test_velocity_from_the_position_when_there_is_no_velocity_stream(
        hummingbird: Vehicle, fast_flight: object) -> None:
    """Without a velocity stream the air velocity is the central difference of the position
    (second order: within 1e-3 m/s of the true velocity at 500 Hz on this smooth flight)."""
    fl = to_flight(fast_flight, streams=("imu", "attitude", "rotor_speed", "position"))  # type: ignore[arg-type]
    got = flight_velocity(fl)
    assert got is not None and "derivative of the position" in got[2]
    np.testing.assert_allclose(got[0][1:-1], fast_flight.velocity[1:-1],  # type: ignore[attr-defined]
                               atol=1e-3)


def test_drag_force_block_by_block_is_the_regressors_times_the_coefficients(
        hummingbird: Vehicle, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch) -> None:
    """drag_force works in blocks of samples (memory on long logs): with blocks of 7 samples
    over 50 (a ragged last block), it equals ``drag_regressors @ [D, k_d]`` (built at once,
    an independent path) to rounding; without rotor speeds only the body drag is left, and
    drag_rate is then D on every sample."""
    veh = replace(_tilted(hummingbird), drag=np.array(DRAG), rotor_drag=ROTOR_DRAG)
    n = 50
    q = quat_normalize(rng.normal(size=(n, 4)))
    v = rng.normal(scale=3.0, size=(n, 3))
    w = rng.uniform(300.0, 800.0, size=(n, 4))
    coef = np.array([*DRAG, ROTOR_DRAG])
    whole = drag_force(veh, q, v, w)
    monkeypatch.setattr(drag_module, "_BLOCK", 7)
    got = drag_force(veh, q, v, w)
    np.testing.assert_allclose(got, drag_regressors(veh, q, v, w) @ coef, rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_array_equal(got, whole)
    body = drag_force(veh, q, v, None)
    np.testing.assert_allclose(body, -np.array(DRAG) * body_velocity(q, v), rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_array_equal(drag_rate(veh, None, n), np.broadcast_to(DRAG, (n, 3)))
