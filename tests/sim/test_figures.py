"""Reproductions of the paper's simulation figures with the real simulator.

Everything here runs :func:`wrenchid.sim.runner.simulate`: compiled physics with first-order
motors, Hunt–Crossley contacts and drag, noisy delayed sensors, and the online hybrid estimator
and collision detector that ``replay`` uses, feeding the controllers of
:mod:`wrenchid.sim.control` and :mod:`wrenchid.sim.reflex`.

* Fig. 6: impedance control (22) in damping mode (K_v = 0 in x), step force in x, several
  virtual masses and dampings; closed form: (25) driven by f_e + (μ̄ − 1) f̃_e with the first-order
  estimate; ẋ_ss = D_v⁻¹ f_e; x̃ = K_v⁻¹ f_e with a spring.
* Fig. 9: admittance control (39) with K_a = 0; ẋ_ss = D_a⁻¹ τ_v (the printed D_a⁻¹ M_a⁻¹ τ_v
  is not what (39) gives).
* Fig. 17: a 100 g load in hover under impedance control with several virtual masses.
* Fig. 12: the wall scenario with the five reactions; ``python tests/sim/test_figures.py``
  prints the table of docs/control.md.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import signal

from wrenchid.frames import GRAVITY
from wrenchid.sim.control import Admittance, AdmittanceController, CascadedController, Impedance
from wrenchid.sim.forces import AppliedForce
from wrenchid.sim.physics import OUT
from wrenchid.sim.reflex import REACTIONS
from wrenchid.sim.runner import SimResult, simulate
from wrenchid.sim.scenarios import build
from wrenchid.vehicle import Vehicle, load_vehicle

HB_PATH = Path(__file__).resolve().parents[2] / "datasets" / "vehicles" / "hummingbird.yaml"
K_FORCE = 10.0  # K_I,f (1/s) of the online estimate in the Fig. 6/9/17 runs
T_STEP = 1.0  # s, start of the step force
F_STEP = 0.5  # N, world x


@pytest.fixture(scope="module")
def hb() -> Vehicle:
    return load_vehicle(HB_PATH)


def _estimator(k_force: float) -> Any:
    def make(vehicle: Vehicle, dt: float) -> Any:
        from wrenchid.estimate import EstimatorGains, StreamingEstimator

        return StreamingEstimator(vehicle, EstimatorGains(k_force, 30.0), dt, "hybrid")

    return make


def hover_run(vehicle: Vehicle, controller: Any, force: tuple[float, float, float],
              duration: float, seed: int = 3) -> SimResult:
    """Hover at 1 m with the given controller factory and a world-frame step force at T_STEP."""
    base = build("hover", vehicle=vehicle)
    sc = replace(
        base, duration=duration, controller=controller, estimator=_estimator(K_FORCE),
        applied=(AppliedForce(T_STEP, math.inf, np.array(force, dtype=float), np.zeros(3)),),
    )
    return simulate(sc, seed=seed)


def closed_form(m_v: float, d: float, k: float, mass: float, t: np.ndarray, force: float,
                drag: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Position and velocity of (25) under a step ``force`` at T_STEP with the first-order
    estimate f̂ = K/(s + K) f_e, where f_e = force − drag·ẋ includes the linear drag:
    (M_v s² + D s + k) X = (1 + (μ̄ − 1) s/(s + K)) (F − drag s X), μ̄ = M_v/M, i.e.
    X/F = (μ̄ s + K) / ((s + K)(M_v s² + D s + k) + drag s (μ̄ s + K))."""
    mub = m_v / mass
    num = np.array([mub, K_FORCE]) * force
    den = np.polyadd(np.polymul([1.0, K_FORCE], [m_v, d, k]),
                     np.polymul([drag, 0.0], [mub, K_FORCE]))
    after = t >= T_STEP
    tt = t[after] - T_STEP
    x = np.zeros_like(t)
    v = np.zeros_like(t)
    _, xa, _ = signal.lsim(signal.lti(num, den), np.ones_like(tt), tt)
    _, va, _ = signal.lsim(signal.lti(np.polymul(num, [1.0, 0.0]), den), np.ones_like(tt), tt)
    x[after] = xa
    v[after] = va
    return x, v


def world_estimate(r: SimResult) -> np.ndarray:
    """(n, 3) online estimate f̂_e rotated to the world frame with the true attitude (N)."""
    from wrenchid.frames import quat_to_matrix

    rot = quat_to_matrix(r.state[:, 6:10])
    return np.einsum("nij,nj->ni", rot, r.estimate[:, :3])


def world_external_force(r: SimResult) -> np.ndarray:
    """(n, 3) true external force in the world frame (N)."""
    from wrenchid.frames import quat_to_matrix

    rot = quat_to_matrix(r.state[:, 6:10])
    return np.einsum("nij,nj->ni", rot, r.external_wrench[:, :3])


# ---- Fig. 6: impedance, damping mode ------------------------------------------------------

FIG6 = [  # (M_v kg, D_v N·s/m): virtual mass varied at D_v = 1, damping varied at M_v = 0.55
    (0.25, 1.0), (0.55, 1.0), (1.0, 1.0), (0.55, 0.5), (0.55, 2.0),
]


def fig6_runs(vehicle: Vehicle) -> list[tuple[float, float, SimResult]]:
    out = []
    for mv, d in FIG6:
        def ctrl(v: Vehicle, dt: float, mv: float = mv, d: float = d) -> CascadedController:
            z = Impedance.from_tracking(mv)
            law = Impedance(mv, damping=(d, d, z.damping[2]), stiffness=(0.0, 0.0, z.stiffness[2]))
            return CascadedController(v, law, rate_feedforward=True)

        out.append((mv, d, hover_run(vehicle, ctrl, (F_STEP, 0.0, 0.0), 7.0)))
    return out


def test_fig6_impedance_damping_mode(hb: Vehicle) -> None:
    runs = fig6_runs(hb)
    drag = float(np.asarray(hb.drag)[0]) if hb.drag is not None else 0.0
    for mv, d, r in runs:
        t = r.t
        x = r.state[:, 0]
        v = r.state[:, 3]
        xa, va = closed_form(mv, d, 0.0, hb.mass, t, F_STEP, drag)
        # (25) up to the control force error of the attitude loop and sensor noise: measured
        # 2-6 % of the steady velocity F/D
        assert np.max(np.abs(v - va)) < 0.1 * F_STEP / d, (mv, d)
        assert np.max(np.abs((x - x[0]) - xa)) < 0.1 * np.max(xa), (mv, d)
        # damping mode: ẋ_ss = D_v⁻¹ f_e, whatever the virtual mass; f_e is the true external
        # force, i.e. the applied step less the drag on the airspeed
        late = t > t[-1] - 1.0
        v_ss = float(np.mean(v[late]))
        f_e = float(np.mean(world_external_force(r)[late, 0]))
        f_hat = float(np.mean(world_estimate(r)[late, 0]))
        assert f_e == pytest.approx(F_STEP - drag * v_ss, rel=0.01)
        # the steady state of (25) with the estimate's own error f̃_e = f_e − f̂_e (the IMU
        # bias of the sensor models, ~0.01 N): D ẋ = f_e + (μ̄ − 1) f̃_e
        mub = mv / hb.mass
        assert v_ss == pytest.approx((f_e + (mub - 1.0) * (f_e - f_hat)) / d, rel=0.01), (mv, d)
        # and within 3.5 % of the ideal D⁻¹ f_e
        assert v_ss == pytest.approx(f_e / d, rel=0.035), (mv, d)
        # altitude held by the z spring meanwhile (up to the (μ̄ − 1) f̃_e offset of the
        # estimate's IMU-bias error, ~0.06 N in z, i.e. 3 cm at M_v = 0.25 kg)
        assert np.max(np.abs(r.state[t > T_STEP, 2] + 1.0)) < 0.05
    # a lower virtual mass responds faster: more distance covered early on at the same damping
    early = {mv: r.state[np.searchsorted(r.t, T_STEP + 0.5), 0] - r.state[0, 0]
             for mv, d, r in runs if d == 1.0}
    assert early[0.25] > early[0.55] > early[1.0]


def test_fig6_spring_steady_state(hb: Vehicle) -> None:
    # with a spring the steady state is x̃ = K_v⁻¹ f_e (Remark 1), independent of M_v
    k = 2.0
    finals = []
    for mv in (0.25, 1.0):
        def ctrl(v: Vehicle, dt: float, mv: float = mv) -> CascadedController:
            z = Impedance.from_tracking(mv)
            law = Impedance(mv, damping=(2.0, 2.0, z.damping[2]),
                            stiffness=(k, k, z.stiffness[2]))
            return CascadedController(v, law, rate_feedforward=True)

        r = hover_run(hb, ctrl, (F_STEP, 0.0, 0.0), 8.0)
        finals.append(float(np.mean(r.state[r.t > r.t[-1] - 1.0, 0])))
    # 3 %: the estimate carries the IMU bias of the sensor models (measured ~0.007 N in x),
    # which (25) passes on as (μ̄ − 1) f̃_e / K_v, about 1 % here
    np.testing.assert_allclose(finals, F_STEP / k, rtol=0.03)


# ---- Fig. 9: admittance ---------------------------------------------------------------------

FIG9 = [(0.25, 3.0), (1.0, 3.0), (0.55, 1.5)]  # (M_a kg, D_a N·s/m)


def test_fig9_admittance_steady_velocity(hb: Vehicle) -> None:
    for ma, da in FIG9:
        made: list[AdmittanceController] = []

        def ctrl(v: Vehicle, dt: float, ma: float = ma, da: float = da,
                 made: list[AdmittanceController] = made) -> AdmittanceController:
            adm = Admittance(ma, damping=(da, da, 3.0), stiffness=(0.0, 0.0, 2.0))
            made.append(AdmittanceController(v, adm, rate_feedforward=True))
            return made[-1]

        r = hover_run(hb, ctrl, (F_STEP, 0.0, 0.0), 7.0)
        t = r.t
        late = t > t[-1] - 1.0
        # τ_v of (39) is the online estimate in the world frame: the true force less drag,
        # plus the estimate's IMU-bias error
        tau_v = float(np.mean(world_estimate(r)[late, 0]))
        f_e = float(np.mean(world_external_force(r)[late, 0]))
        assert tau_v == pytest.approx(f_e, abs=0.02)
        # (39), K_a = 0: ẋ_v,ss = D_a⁻¹ τ_v; the printed D_a⁻¹ M_a⁻¹ τ_v differs unless M_a = 1
        v_virtual = made[0].virtual.velocity[0]
        assert v_virtual == pytest.approx(tau_v / da, rel=0.005), (ma, da)
        if ma != 1.0:
            assert abs(v_virtual - tau_v / (da * ma)) > 0.2 * tau_v / (da * ma)
        # the vehicle follows the virtual system through the inner position loop (measured 1.5 %
        # faster after 6 s, still closing its lag of f_e / (M K1))
        v_end = float(np.mean(r.state[late, 3]))
        assert v_end == pytest.approx(v_virtual, rel=0.03), (ma, da)


# ---- Fig. 17: inertia shaping with a load ---------------------------------------------------


def test_fig17_load_with_virtual_masses(hb: Vehicle) -> None:
    # the load scenario: 100 g hung under the hovering vehicle at t = 2 s, impedance control
    # with K_v = M_v K1, D_v = M_v D1 (Table III per unit mass); steady state = load / K_v,z
    load = 0.1 * GRAVITY
    t_load = 2.0
    drops = {}
    for mv in (0.25, 0.55, 1.0):
        sc = build("load", vehicle=hb, virtual_mass=mv, duration=9.0)
        sc = replace(sc, estimator=_estimator(K_FORCE))
        r = simulate(sc, seed=5)
        t = r.t
        z = r.state[:, 2] - (-1.0)
        kz = Impedance.from_tracking(mv).stiffness[2]
        dz = Impedance.from_tracking(mv).damping[2]
        # total mass changes with the load: (25) for the vehicle + load, closed form with the
        # estimate lag; the load is an external force on the vehicle
        drag_z = float(np.asarray(hb.drag)[2]) if hb.drag is not None else 0.0
        za, _ = closed_form(mv, dz, kz, hb.mass, t - (t_load - T_STEP), load, drag_z)
        assert np.max(np.abs(z - za)) < 0.05 * load / kz + 2e-3, mv
        assert float(np.mean(z[t > t[-1] - 1.0])) == pytest.approx(load / kz, rel=0.02), mv
        drops[mv] = float(z[np.searchsorted(t, t_load + 0.3)])
    # the lighter the virtual mass, the faster the vehicle gives way to the load
    assert drops[0.25] > drops[0.55] > drops[1.0] > 0.0


def test_fig17_lower_virtual_mass_rises_faster_at_fixed_stiffness(hb: Vehicle) -> None:
    # the same load with a fixed spring and damper (K_v,z = 2 N/m, D_v,z = 1 N·s/m, as in the
    # Fig. 16 experiment): same steady state load/K_v,z for all M_v, shorter rise for lower M_v
    load = 0.1 * GRAVITY
    kz, dz = 2.0, 1.0
    drag_z = float(np.asarray(hb.drag)[2]) if hb.drag is not None else 0.0
    rise = {}
    for mv in (0.25, 0.55, 1.0):
        def ctrl(v: Vehicle, dt: float, mv: float = mv) -> CascadedController:
            xy = Impedance.from_tracking(mv)
            law = Impedance(mv, damping=(xy.damping[0], xy.damping[1], dz),
                            stiffness=(xy.stiffness[0], xy.stiffness[1], kz))
            return CascadedController(v, law, rate_feedforward=True)

        sc = build("load", vehicle=hb, virtual_mass=mv, duration=10.0)
        r = simulate(replace(sc, controller=ctrl, estimator=_estimator(K_FORCE)), seed=5)
        z = r.state[:, 2] + 1.0
        assert float(np.mean(z[r.t > r.t[-1] - 1.0])) == pytest.approx(load / kz, rel=0.03)
        half = np.flatnonzero(z > 0.5 * load / kz)
        rise[mv] = float(r.t[half[0]] - 2.0)
        za, _ = closed_form(mv, dz, kz, hb.mass, r.t - (2.0 - T_STEP), load, drag_z)
        expected = float(r.t[np.flatnonzero(za > 0.5 * load / kz)[0]] - 2.0)
        assert rise[mv] == pytest.approx(expected, rel=0.05), mv
    assert rise[0.25] < rise[0.55] < rise[1.0]


# ---- Fig. 12: collision reflexes ------------------------------------------------------------


@dataclass(frozen=True)
class WallOutcome:
    """One row of the Fig. 12 table (all from the true state, not the estimate)."""

    reaction: str
    peak_force: float  # N, largest true contact force with the wall
    peak_estimate: float  # N, largest ‖f̂_e‖ of the online estimate
    detection_delay: float  # s, first CD after first touch (nan without reflex)
    settling_time: float  # s after first touch; inf when the vehicle crashed
    wall_distance: float  # m, gap between the hull (final pose) and the wall at the end
    max_tilt: float  # deg after first touch
    altitude_excursion: float  # m, largest |z − z_ref| after first touch
    retreat: float  # m, farthest body-origin x behind the first-touch position
    wall_contacts: int  # separate contact episodes with the wall
    final_speed: float  # m/s, mean over the last second
    crashed: bool


SETTLE_BAND = 0.02  # m


def wall_outcome(r: SimResult) -> WallOutcome:
    """Metrics of a wall run. Settling time: time from the first touch until the body origin
    stays within SETTLE_BAND of its final position (mean over the last 0.5 s) and, like all
    settled flight, below 0.05 m/s; a vehicle that crashed (tilt beyond 60° or 0.3 m of altitude
    lost) does not settle."""
    sc = r.scenario
    names = [p.name for p in sc.planes]
    plane = r.out[:, OUT.PLANE].astype(int)
    on_wall = np.array([p >= 0 and names[p] != "floor" for p in plane])
    f_contact = np.linalg.norm(r.out[:, OUT.F_CONTACT], axis=1)
    t = r.t
    i0 = int(np.flatnonzero(on_wall)[0])
    t0 = t[i0]
    after = t >= t0
    q = r.state[:, 6:10]
    # tilt: angle between body z and world z, cos = R_33 = 1 − 2(x² + y²)
    tilt = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1, 1)))
    z_ref = -1.0
    alt = np.abs(r.state[:, 2] - z_ref)
    crashed = bool(tilt[after].max() > 60.0 or alt[after].max() > 0.3)
    pos = r.state[:, 0:3]
    final = pos[t > t[-1] - 0.5].mean(axis=0)
    speed = np.linalg.norm(r.state[:, 3:6], axis=1)
    unsettled = (np.linalg.norm(pos - final, axis=1) > SETTLE_BAND) | (speed > 0.05)
    late = np.flatnonzero(unsettled & after)
    settling = math.inf if crashed else (float(t[late[-1]] - t0) if late.size else 0.0)
    cd = np.flatnonzero(r.flags[:, 0] & after)
    reacted = np.flatnonzero(np.array([s not in ("none", "disarmed") for s in r.reflex]))
    delay = float(t[reacted[0]] - t0) if reacted.size else math.nan
    if not reacted.size and cd.size:
        delay = math.nan
    gap = max(1, round(0.05 / r.dt))
    idx = np.flatnonzero(on_wall)
    episodes = int(1 + np.count_nonzero(np.diff(idx) > gap)) if idx.size else 0
    # clearance of the hull at its final pose (mean position, last attitude)
    from wrenchid.frames import quat_to_matrix

    hull = sc.vehicle.hull.vertices if sc.vehicle.hull is not None else np.zeros((1, 3))
    front = float(np.max((quat_to_matrix(q[-1]) @ hull.T)[0]))
    wall_x = float(sc.metadata.get("wall_x", math.nan))  # nan: a plane that is not x = const
    return WallOutcome(
        reaction=str(sc.metadata["reaction"]),
        peak_force=float(f_contact[on_wall].max()),
        peak_estimate=float(np.linalg.norm(r.estimate[:, :3], axis=1).max()),
        detection_delay=delay,
        settling_time=settling,
        wall_distance=wall_x - (float(final[0]) + front),
        max_tilt=float(tilt[after].max()),
        altitude_excursion=float(alt[after].max()),
        retreat=float(pos[i0, 0] - pos[after, 0].min()),
        wall_contacts=episodes,
        final_speed=float(speed[t > t[-1] - 1.0].mean()),
        crashed=crashed,
    )


def fig12_outcomes(seed: int = 1) -> dict[str, WallOutcome]:
    hb = load_vehicle(HB_PATH)
    return {rx: wall_outcome(simulate(build("wall", vehicle=hb, reaction=rx), seed=seed))
            for rx in REACTIONS}


@pytest.fixture(scope="module")
def fig12() -> dict[str, WallOutcome]:
    return fig12_outcomes()


def test_fig12_no_reaction_has_the_largest_excursion(fig12: dict[str, WallOutcome]) -> None:
    none = fig12["none"]
    assert none.crashed
    for rx in REACTIONS[1:]:
        o = fig12[rx]
        assert none.max_tilt > 2 * o.max_tilt, rx
        assert none.altitude_excursion > 3 * o.altitude_excursion, rx
        assert none.wall_contacts > o.wall_contacts or rx == "stop", rx


def test_fig12_reflexes_stabilise(fig12: dict[str, WallOutcome]) -> None:
    for rx in REACTIONS[1:]:
        o = fig12[rx]
        assert not o.crashed, rx
        assert o.final_speed < 0.02, rx
        # settled with at least a second of quiet flight left (the run ends ~7 s after impact);
        # stop keeps nudging the wall with its frozen reference before it comes to rest there
        assert math.isfinite(o.settling_time) and o.settling_time < 6.0, rx
        assert o.max_tilt < 30.0, rx
        assert o.altitude_excursion < 0.1, rx
        # the detector fired within a few ticks of the impact
        assert 0.0 <= o.detection_delay < 0.01, rx


def test_fig12_reaction_specifics(fig12: dict[str, WallOutcome]) -> None:
    # the first impact is the same for every reaction (nothing can act before detection)
    peaks = [fig12[rx].peak_force for rx in REACTIONS[1:]]
    assert max(peaks) < 1.05 * min(peaks)
    # stop halts at the obstacle: the frozen reference is where the wall is
    assert fig12["stop"].wall_distance < 0.03
    # bounce settles about δ_c = 0.5 m back along the estimated collision normal
    assert 0.4 < fig12["bounce"].wall_distance < 0.55
    # the force-amplification reflexes leave the wall after one touch
    for rx in ("bounce", "admittance", "impedance"):
        assert fig12[rx].wall_contacts == 1, rx
        assert fig12[rx].wall_distance > 0.05, rx


def test_fig12_impedance_amplification_settles_fastest(fig12: dict[str, WallOutcome]) -> None:
    """Eqs. (43) and (44) as printed (no saturation; Fig. 12 gives no level): impedance
    amplification settles first, then admittance, bounce and stop. Measured over seeds 1-4:
    impedance 1.78-1.80 s, admittance 2.49-2.52 s, bounce 2.91-3.00 s, stop 5.31-6.93 s.
    Impedance is also the smoother (max tilt 9.4-9.7° against 17.9-18.2°, a sixth of the
    altitude excursion): it gives way to the collision instead of braking against it."""
    t = {rx: fig12[rx].settling_time for rx in REACTIONS[1:]}
    assert t["impedance"] < 0.8 * t["admittance"], t
    assert t["admittance"] < t["bounce"] < t["stop"], t
    assert t["impedance"] < 0.65 * t["bounce"], t
    imp, adm = fig12["impedance"], fig12["admittance"]
    assert imp.max_tilt < 0.7 * adm.max_tilt
    assert imp.altitude_excursion < 0.5 * adm.altitude_excursion


def test_fig12_order_with_a_saturated_amplification() -> None:
    """The order of the two amplification reflexes depends on where ‖K_r f̂_e‖ is saturated:
    at the weight (the library's default elsewhere) admittance comes to rest 0.06 s before
    impedance (measured 1.70 s against 1.76 s); at half the weight or twice it, impedance
    leads again (1.72 against 1.80 s, 1.77 against 2.10 s)."""
    sweep = force_limit_sweep((0.5, 1.0, 2.0))
    adm, imp = sweep[1.0]
    assert 0.0 < imp.settling_time - adm.settling_time < 0.15
    for frac in (0.5, 2.0):
        adm, imp = sweep[frac]
        assert imp.settling_time < adm.settling_time, frac


# ---- Fig. 18: the polystyrene-block experiment, simulated --------------------------------------

FIG18_REACTIONS = ("none", "stop", "bounce", "impedance")
"""The reactions of the Fig. 18 experiment (the paper ran no admittance reflex there)."""


def fig18_outcomes(seed: int = 1, speed: float = 1.0,
                   reactions: tuple[str, ...] = FIG18_REACTIONS) -> dict[str, WallOutcome]:
    hb = load_vehicle(HB_PATH)
    return {rx: wall_outcome(simulate(build("block", vehicle=hb, reaction=rx, speed=speed),
                                      seed=seed))
            for rx in reactions}


@pytest.fixture(scope="module")
def fig18() -> dict[str, WallOutcome]:
    return fig18_outcomes()


def test_fig18_every_reaction_stabilises_and_impedance_is_fastest(
        fig18: dict[str, WallOutcome]) -> None:
    """Fig. 18 (polystyrene block, force estimate filtered with K_I = 3 s⁻¹, f_c = 0.6 N,
    impedance d_v = 0.5 N·s/m): "The quadrotor crashed when the collision was not accounted for.
    All reaction schemes stabilize the robot upon collision. Impedance mode with collision force
    augmentation provides the fastest response." Measured at 0.5 and 1 m/s over seeds 1-2:
    impedance 1.97-2.41 s, bounce 3.21-3.45 s, stop 2.91-6.05 s."""
    assert fig18["none"].crashed
    for rx in FIG18_REACTIONS[1:]:
        o = fig18[rx]
        assert not o.crashed, rx
        # stop nudges the block with its frozen reference for 6 s before it rests (the run
        # ends 7 s after the impact), so its last second still averages 0.02-0.03 m/s
        assert math.isfinite(o.settling_time) and o.final_speed < 0.05, rx
        assert o.max_tilt < 30.0 and o.altitude_excursion < 0.1, rx
        # even the heavily filtered estimate's high-pass fires within a few ticks of the impact
        assert 0.0 <= o.detection_delay < 0.02, rx
    imp = fig18["impedance"].settling_time
    for slow in ("stop", "bounce"):
        assert imp < 0.85 * fig18[slow].settling_time, slow
    # the softer block: the same impact is gentler than on polycarbonate (290 N there)
    assert fig18["impedance"].peak_force < 250.0


def fig18_table(outcomes: dict[str, WallOutcome]) -> str:
    """The Fig. 18 Markdown table of docs/control.md."""
    return fig12_table(outcomes).replace("wall contacts", "block contacts") \
        .replace("gap to wall", "gap to block")


def fig12_table(outcomes: dict[str, WallOutcome]) -> str:
    """The Markdown table of docs/control.md."""
    rows = [
        "| reaction | peak contact force (N) | peak ‖f̂_e‖ (N) | settling time (s) | "
        "gap to wall at end (m) | retreat (m) | max tilt (°) | altitude excursion (m) | "
        "wall contacts |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for rx in outcomes:
        o = outcomes[rx]
        settle = "crashed" if o.crashed else f"{o.settling_time:.2f}"
        rows.append(
            f"| {rx} | {o.peak_force:.0f} | {o.peak_estimate:.1f} | {settle} | "
            f"{'touching' if o.wall_distance < 1e-3 else f'{o.wall_distance:.3f}'} | "
            f"{o.retreat:.2f} | {o.max_tilt:.1f} | "
            f"{o.altitude_excursion:.3f} | {o.wall_contacts} |"
        )
    return "\n".join(rows)


def impedance_damping_sweep(dampings: tuple[float, ...], seed: int = 1) -> dict[float, WallOutcome]:
    """The Fig. 12 impedance reflex with other d_v (x, y), for docs/control.md."""
    from dataclasses import replace

    from wrenchid.sim.control import Impedance
    from wrenchid.sim.reflex import _TABLE_III
    from wrenchid.sim.scenarios import _reflex

    hb = load_vehicle(HB_PATH)
    mv = 0.25
    out = {}
    for dv in dampings:
        imp = Impedance(virtual_mass=mv, damping=(dv, dv, mv * _TABLE_III.damping[2]),
                        stiffness=(0.0, 0.0, mv * _TABLE_III.stiffness[2]))
        sc = build("wall", vehicle=hb, reaction="impedance")
        sc = replace(sc, controller=_reflex("impedance", impedance=imp, force_limit=math.inf))
        out[dv] = wall_outcome(simulate(sc, seed=seed))
    return out


def force_limit_sweep(fractions: tuple[float, ...], seed: int = 1
                      ) -> dict[float, tuple[WallOutcome, WallOutcome]]:
    """Fig. 12's admittance and impedance reflexes with ‖K_r f̂_e‖ saturated at fractions of the
    weight (0: none), for docs/control.md."""
    hb = load_vehicle(HB_PATH)
    w = hb.mass * 9.81
    out = {}
    for frac in fractions:
        lim = frac * w if frac > 0 else None
        adm, imp = (wall_outcome(simulate(build("wall", vehicle=hb, reaction=rx,
                                                force_limit=lim), seed=seed))
                    for rx in ("admittance", "impedance"))
        out[frac] = (adm, imp)
    return out


if __name__ == "__main__":
    # python tests/sim/test_figures.py [--fig18 | --damping | --saturation] [SEEDS...]
    args = sys.argv[1:]
    mode = args.pop(0) if args and args[0].startswith("--") else "--fig12"
    seeds = [int(a) for a in args] or [1]
    for s in seeds:
        if mode == "--fig18":
            for v in (0.5, 1.0):
                print(f"seed {s}, {v:g} m/s")
                print(fig18_table(fig18_outcomes(s, v, (*FIG18_REACTIONS, "admittance"))))
        elif mode == "--saturation":
            print(f"seed {s}")
            print("| saturation of ‖K_r f̂_e‖ | admittance settling (s) | impedance settling (s) |")
            print("|---|---|---|")
            for frac, (adm, imp) in force_limit_sweep((0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 4.0, 0.0),
                                                      s).items():
                label = f"{frac:g} 𝓜g" if frac > 0 else "none"
                print(f"| {label} | {adm.settling_time:.2f} | {imp.settling_time:.2f} |")
        elif mode == "--damping":
            print(f"seed {s}")
            print("| d_v (N·s/m) | settling time (s) | retreat (m) | max tilt (°) |")
            print("|---|---|---|---|")
            for dv, o in impedance_damping_sweep((0.25, 0.5, 1.0, 2.0, 3.0), s).items():
                print(f"| {dv:g} | {o.settling_time:.2f} | {o.retreat:.2f} | {o.max_tilt:.1f} |")
        else:
            print(f"seed {s}")
            print(fig12_table(fig12_outcomes(s)))
