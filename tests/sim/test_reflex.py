"""The collision reflexes of Section VI-C: state machine, targets, amplified force (43)/(44).

Single ticks are checked against the control laws written out by hand; the state machine is
driven with synthetic detector signals; one closed-loop run uses the real simulator's
multi-collision scenario (bounce with resume, three hits).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from wrenchid.errors import ConfigError
from wrenchid.frames import GRAVITY, quat_rotate
from wrenchid.sim.control import CascadedController, Impedance, Tracking
from wrenchid.sim.interface import ControlInput, Reference
from wrenchid.sim.reflex import REACTIONS, Reflex, ReflexConfig, reflex_controller
from wrenchid.vehicle import Vehicle, load_vehicle

DT = 1e-3
HB_PATH = Path(__file__).resolve().parents[2] / "datasets" / "vehicles" / "hummingbird.yaml"
YAW30 = (math.cos(math.pi / 12), 0.0, 0.0, math.sin(math.pi / 12))  # 30° yaw: body ≠ world


@pytest.fixture(scope="module")
def hb() -> Vehicle:
    return load_vehicle(HB_PATH)


def tick(t: float, *, cd: bool = False, cd0: bool = False, position: tuple = (0.7, 0.0, -1.0),
         velocity: tuple = (0.0, 0.0, 0.0), f_hat: tuple = (0.0, 0.0, 0.0),
         ref: tuple = (0.8, 0.0, -1.0), ref_velocity: tuple = (1.0, 0.0, 0.0),
         attitude: tuple = YAW30, yaw: float = math.pi / 6) -> ControlInput:
    return ControlInput(
        t=t, dt=DT, position=np.array(position, dtype=float),
        velocity=np.array(velocity, dtype=float), attitude=np.array(attitude, dtype=float),
        gyro=np.zeros(3), f_hat=np.array(f_hat, dtype=float), m_hat=np.zeros(3),
        hp=np.zeros(3), cd=cd, cd0=cd0, contact=False,
        reference=Reference(position=np.array(ref, dtype=float),
                            velocity=np.array(ref_velocity, dtype=float), yaw=yaw),
    )


def test_idle_passes_the_flight_controller_through(hb: Vehicle) -> None:
    base = CascadedController(hb)
    twin = CascadedController(hb)
    reflex = Reflex(hb, ReflexConfig(reaction="bounce"), base=base)
    for k in range(5):
        inp = tick(k * DT)
        a = reflex.update(inp)
        b = twin.update(inp)
        np.testing.assert_array_equal(a.rotor_speed, b.rotor_speed)
        assert a.reflex == "none"
    assert reflex.state == "idle"


def test_none_never_reacts(hb: Vehicle) -> None:
    reflex = reflex_controller(hb, "none")
    out = reflex.update(tick(0.0, cd=True, f_hat=(-5.0, 0.0, 0.0)))
    assert out.reflex == "none"
    assert reflex.state == "idle"


def test_stop_freezes_the_reference_position(hb: Vehicle) -> None:
    reflex = reflex_controller(hb, "stop")
    reflex.update(tick(0.0))
    out = reflex.update(tick(DT, cd=True, f_hat=(-3.0, 0.0, 0.0)))
    assert out.reflex == "stop" and reflex.state == "active"
    assert reflex.triggered_at == pytest.approx(DT)
    # the reference position at detection, not the measured one
    np.testing.assert_allclose(reflex.target, (0.8, 0.0, -1.0))
    # the same command as a tracker holding that point at rest with the yaw of detection
    ref = tick(2 * DT, ref=(5.0, 5.0, -3.0))
    expected = CascadedController(hb).track(ref, (0.8, 0.0, -1.0), (0, 0, 0), (0, 0, 0),
                                            math.pi / 6)
    np.testing.assert_allclose(reflex.update(ref).rotor_speed, expected.rotor_speed)


def test_bounce_target_along_the_world_frame_force(hb: Vehicle) -> None:
    # r_d = r_k + δ_c f̂_e⁰ with f̂_e⁰ the unit estimated force in the world frame: the body
    # estimate must be rotated by the attitude (30° of yaw here)
    f_body = np.array([-4.0, 1.0, 0.5])
    reflex = reflex_controller(hb, "bounce", bounce_distance=0.4)
    reflex.update(tick(0.0, cd=True, f_hat=tuple(f_body), position=(0.7, 0.1, -1.0)))
    f_world = quat_rotate(np.array(YAW30), f_body)
    expected = np.array([0.7, 0.1, -1.0]) + 0.4 * f_world / np.linalg.norm(f_world)
    np.testing.assert_allclose(reflex.target, expected, atol=1e-12)
    # not the body-frame direction
    wrong = np.array([0.7, 0.1, -1.0]) + 0.4 * f_body / np.linalg.norm(f_body)
    assert np.linalg.norm(np.array(reflex.target) - wrong) > 0.05


def test_impedance_reflex_is_44_with_a_saturated_amplified_force(hb: Vehicle) -> None:
    # (44): f_c = (μ − 1) sat(K_r f̂_e) − μ D_v ṽ − M g e3 in x, y (K_v = 0); z keeps its spring
    kr = (2.0, 1.0, 1.0)
    limit = 1.5
    imp = Impedance(0.25, damping=(0.25, 0.25, 1.0), stiffness=(0.0, 0.0, 1.0))
    reflex = reflex_controller(hb, "impedance", amplification=kr, force_limit=limit,
                               impedance=imp)
    f_body = (-1.2, 0.3, 0.0)
    inp = tick(0.0, cd=True, f_hat=f_body, velocity=(-0.4, 0.1, 0.0), position=(0.7, 0.0, -1.0))
    out = reflex.update(inp)
    assert out.reflex == "impedance"
    f_world = quat_rotate(np.array(YAW30), np.array(f_body))
    amp = np.array(kr) * f_world
    assert np.linalg.norm(amp) > limit  # the saturation is active in this case
    amp *= limit / np.linalg.norm(amp)
    m = hb.mass
    mu = m / 0.25
    v = np.array([-0.4, 0.1, 0.0])
    expected = (mu - 1.0) * amp - mu * np.array(imp.damping) * v
    expected[2] -= m * GRAVITY
    assert reflex._impedance is not None
    np.testing.assert_allclose(reflex._impedance.last_force, expected, atol=1e-12)


def test_admittance_reflex_reference_follows_43(hb: Vehicle) -> None:
    # (43) M_v ẍ_v + D_v ẋ_v = sat(K_r f̂_e), started at rest at the position of detection;
    # with the vehicle held still the tracker's force reveals r_d, ṙ_d, r̈_d:
    # f_c,x = M r̈_d,x − M (D1 (0 − ṙ_d,x) + K1 (r_x − r_d,x))
    reflex = reflex_controller(hb, "admittance", force_limit=100.0)
    f = 0.8  # N, world x (identity attitude)
    n = 400
    fcx = []
    for k in range(n):
        reflex.update(tick(k * DT, cd=(k == 0), f_hat=(f, 0.0, 0.0), attitude=(1, 0, 0, 0),
                           yaw=0.0))
        fcx.append(reflex._tracker.last_force[0])
    t = np.arange(n) * DT
    ma, da = 0.25, 3.0
    sys_x = signal.lti([f], [ma, da, 0.0])
    _, x, _ = signal.lsim(sys_x, np.ones(n), t)
    v = f / da * (1.0 - np.exp(-da / ma * t))
    a = f / ma * np.exp(-da / ma * t)
    k1, d1 = Tracking().stiffness[0], Tracking().damping[0]
    m = hb.mass
    expected = m * a + m * d1 * v + m * k1 * x
    np.testing.assert_allclose(fcx, expected, atol=1e-6 * m * f / ma)


def test_settle_then_hold_or_resume(hb: Vehicle) -> None:
    cfg = {"settle_time": 0.2, "settle_speed": 0.05, "rearm_time": 0.1}
    hold = reflex_controller(hb, "impedance", **cfg)
    resume = reflex_controller(hb, "impedance", resume=True, **cfg)
    t = 0.0
    for r in (hold, resume):
        r.update(tick(0.0, cd=True, f_hat=(-2.0, 0.0, 0.0), velocity=(-0.5, 0.0, 0.0)))
    # moving: stays active however long the detector is quiet
    for k in range(1, 300):
        t = k * DT
        for r in (hold, resume):
            assert r.update(tick(t, velocity=(-0.5, 0.0, 0.0))).reflex == "impedance"
    # at rest: the low-passed speed drops below 5 cm/s within ~0.3 s, then 0.2 s of quiet
    states = []
    for k in range(300, 1200):
        t = k * DT
        states.append((hold.update(tick(t)).reflex, resume.update(tick(t)).reflex))
    assert states[-1] == ("hold", "none")
    switch = next(i for i, s in enumerate(states) if s[0] == "hold")
    t_switch = (300 + switch) * DT
    # expected: filter (τ = 0.1 s) takes τ ln(0.5/0.05) to bring 0.5 m/s under 0.05, then 0.2 s
    assert t_switch == pytest.approx(0.3 + 0.1 * math.log(10.0) + 0.2, abs=0.01)
    assert states[switch][1] == "none"
    # hold keeps the position where it settled (the measured position then)
    np.testing.assert_allclose(hold.target, (0.7, 0.0, -1.0))
    # resumed: re-armed only after the trigger was low for rearm_time; hold never re-triggers
    assert resume.update(tick(t + DT, cd=True, f_hat=(-2.0, 0.0, 0.0))).reflex == "impedance"
    assert hold.update(tick(t + DT, cd=True, f_hat=(-2.0, 0.0, 0.0))).reflex == "hold"


def test_rearm_needs_a_quiet_trigger(hb: Vehicle) -> None:
    r = reflex_controller(hb, "stop", resume=True, settle_time=0.0, settle_radius=10.0,
                          rearm_time=0.1)
    r.update(tick(0.0, cd=True, f_hat=(-2.0, 0.0, 0.0)))
    # the detector still fires: not settled, however still the vehicle is
    for k in range(1, 100):
        assert r.update(tick(k * DT, cd=True)).reflex == "stop"
    # quiet and at rest: settles at once and resumes
    assert r.update(tick(0.1)).reflex == "stop"
    assert r.state == "idle"
    # a detection 50 ms later finds the reflex not yet re-armed
    for k in range(101, 150):
        r.update(tick(k * DT))
    assert r.update(tick(0.15, cd=True)).reflex == "none"
    # ... and that detection restarted the quiet period
    for k in range(151, 200):
        r.update(tick(k * DT))
    assert r.update(tick(0.2, cd=True)).reflex == "none"
    for k in range(201, 320):
        r.update(tick(k * DT))
    assert r.update(tick(0.32, cd=True, f_hat=(-1.0, 0.0, 0.0))).reflex == "stop"


def test_timeout_ends_the_reaction(hb: Vehicle) -> None:
    r = reflex_controller(hb, "bounce", timeout=0.05)
    r.update(tick(0.0, cd=True, f_hat=(-2.0, 0.0, 0.0), velocity=(1.0, 0.0, 0.0)))
    outs = [r.update(tick(k * DT, velocity=(1.0, 0.0, 0.0))).reflex for k in range(1, 80)]
    assert outs[40] == "bounce" and outs[-1] == "hold"


def test_trigger_on_cd0(hb: Vehicle) -> None:
    r = reflex_controller(hb, "stop", trigger="cd0")
    assert r.update(tick(0.0, cd=True)).reflex == "none"
    assert r.update(tick(DT, cd0=True, f_hat=(-1.0, 0.0, 0.0))).reflex == "stop"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"reaction": "flip"}, "reaction: expected one of none, stop, bounce"),
        ({"reaction": "stop", "trigger": "cd2"}, "trigger: expected 'cd' or 'cd0'"),
        ({"reaction": "stop", "bounce_distance": -1.0}, "bounce_distance: expected"),
        ({"reaction": "stop", "force_limit": 0.0}, "force_limit: expected a positive force"),
        ({"reaction": "stop", "amplification": (1.0, 1.0)}, "amplification: expected 3"),
        ({"reaction": "impedance", "impedance": 0.25}, "impedance: expected an Impedance"),
    ],
)
def test_bad_settings(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        ReflexConfig(**kwargs)


def test_unknown_setting_is_named(hb: Vehicle) -> None:
    with pytest.raises(ConfigError, match="got bounce_distanse"):
        reflex_controller(hb, "bounce", bounce_distanse=0.5)


def test_reactions_list() -> None:
    assert REACTIONS == ("none", "stop", "bounce", "admittance", "impedance")


def test_multi_collision_bounces_resume_and_rearm(hb: Vehicle) -> None:
    # the real loop: three wall hits, each answered by a bounce that settles and resumes
    from wrenchid.sim.runner import simulate
    from wrenchid.sim.scenarios import build

    r = simulate(build("multi-collision", vehicle=hb), seed=2)
    names = list(r.reflex)
    starts = [k for k in range(1, len(names)) if names[k] == "bounce" and names[k - 1] != "bounce"]
    plane = r.out[:, 37].astype(int)
    wall = next(i for i, p in enumerate(r.scenario.planes) if p.name != "floor")
    on_wall = np.flatnonzero(plane == wall)
    gap = round(0.05 / r.dt)
    hits = [int(on_wall[0])] + [int(b) for a, b in itertools.pairwise(on_wall)
                                if b - a > gap]
    assert len(hits) == r.collisions == 3
    # every hit is answered by a bounce within 10 ms (the pushes in hover may add more)
    for h in hits:
        assert any(0 <= s - h <= round(0.01 / r.dt) for s in starts), h * r.dt
    # every bounce handed control back before the next one
    for a, b in itertools.pairwise(starts):
        assert "none" in names[a:b]
    # the vehicle left the wall after each hit: no wall contact from 0.5 s to 1 s after it
    for h in hits:
        k = h + round(0.5 / r.dt)
        assert not np.any(plane[k:k + round(0.5 / r.dt)] == wall)


def test_the_fig12_virtual_systems_scale_with_the_vehicle_mass() -> None:
    """The Fig. 12 values are for 0.55 kg; a vehicle of another mass gets M_v and D_v scaled
    alike, so μ = M/M_v and M_v/D_v (the figure's dynamics) are kept."""
    from wrenchid.sim.reflex import fig12_admittance, fig12_impedance

    imp, adm = fig12_impedance(), fig12_admittance()
    assert imp.virtual_mass == 0.25 and imp.damping[0] == 0.25
    assert adm.mass == 0.25 and adm.damping[0] == 3.0
    big = fig12_impedance(2.2)
    assert big.virtual_mass == pytest.approx(1.0) and big.damping[0] == pytest.approx(1.0)
    assert fig12_admittance(2.2).damping[0] == pytest.approx(12.0)
    hexa = load_vehicle(HB_PATH.parent / "coaxial_hexacopter.yaml")
    r = reflex_controller(hexa, "impedance")
    assert r.config.impedance.virtual_mass == pytest.approx(0.25 * hexa.mass / 0.55)


@pytest.mark.parametrize("name", ["coaxial_hexacopter", "crazyflie21_brushless"])
def test_other_vehicles_get_the_figure_s_reflexes(name: str) -> None:
    """The 2.4 kg hexacopter and the 45 g Crazyflie into the Fig. 18 block with the impedance
    reflex: one touch, upright, at rest within the run, retreating about as far as the
    Hummingbird (1.1 m there). With the Hummingbird's absolute M_v = 0.25 kg the hexacopter
    had tilted 37° and was still moving 4 m out; the Crazyflie had hit the block 6 times."""
    from wrenchid.sim.physics import OUT
    from wrenchid.sim.runner import simulate
    from wrenchid.sim.scenarios import build

    v = load_vehicle(HB_PATH.parent / f"{name}.yaml")
    r = simulate(build("block", vehicle=v, reaction="impedance"), seed=1)
    plane = r.out[:, OUT.PLANE].astype(int)
    block = next(i for i, p in enumerate(r.scenario.planes) if p.name != "floor")
    on = np.flatnonzero(plane == block)
    assert on.size and np.all(np.diff(on) <= round(0.05 / r.dt))  # one contact episode
    q = r.state[on[0]:, 6:10]
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1, 1)))
    assert tilt.max() < 20.0
    x = r.state[:, 0]
    retreat = x[on[0]] - x[on[0]:].min()
    assert 0.7 < retreat < 1.5
    assert np.linalg.norm(r.state[-1, 3:6]) < 0.05
