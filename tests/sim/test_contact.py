"""Hunt–Crossley contacts against their closed forms and an independent 1-D integration."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wrenchid.frames import GRAVITY
from wrenchid.sim.contact import (
    FLOOR,
    POLYCARBONATE,
    POLYSTYRENE,
    ContactMaterial,
    Plane,
    damping_for_restitution,
    hunt_crossley_force,
    restitution,
)
from wrenchid.sim.forces import AppliedForce
from wrenchid.sim.physics import CONTACT_COURANT, OUT, Physics
from wrenchid.vehicle import Hull, load_vehicle


@pytest.fixture
def box(hummingbird_path):
    """The Hummingbird with its box hull, no drag, rotors off."""
    return replace(load_vehicle(hummingbird_path), drag=None)


def _impact(vehicle, material, speed, gravity=0.0):
    """Fly the level box at ``speed`` into a wall at x = 1; return (v_in, v_out, peak force)."""
    front = vehicle.hull.vertices[:, 0].max()
    wall = Plane.wall_x(1.0, material)
    ph = Physics.build(vehicle, [wall], gravity=gravity)
    x = ph.initial_state(position=(1.0 - front - 0.01, 0, -1), velocity=(speed, 0, 0))
    off = np.zeros(vehicle.n_rotors)
    peak = 0.0
    touched = False
    for k in range(200):
        ph.advance(x, off, k * 1e-3, 1e-3, np.zeros(3))
        touching = ph.out[OUT.N_TOUCH] > 0
        peak = max(peak, -ph.out[0])
        touched |= touching
        if touched and not touching:
            break
    return speed, -x[3], peak


def test_restitution_relation_is_exact_for_the_kernel(box):
    """v_out from the simulated impact matches the exact Hunt–Crossley relation
    α v_in − ln(1 + α v_in) = −α v_out − ln(1 − α v_out) (Marhefka & Orin 1999), which
    holds for any mass, stiffness and exponent (no gravity in this test)."""
    for e, speed, k, n_exp in [(0.7, 1.0, 1e6, 1.5), (0.5, 0.5, 2e5, 1.0), (0.9, 2.0, 5e6, 1.5)]:
        mat = ContactMaterial(stiffness=k, exponent=n_exp, restitution=e, restitution_speed=1.0,
                              friction=0.0, substep=2e-5)
        v_in, v_out, _ = _impact(box, mat, speed)
        expected = restitution(k, mat.damping, v_in)
        # 2e-5 s RK4 sub-steps over a contact of a few ms agree to about 1e-6; the margin covers
        # the discontinuity of the force at first touch inside one sub-step
        assert v_out / v_in == pytest.approx(expected, rel=1e-4)


def test_linearised_restitution_holds_for_small_losses():
    """e ≈ 1 − (2/3) α v_in, i.e. λ = 3 (1 − e) k / (2 v_in) (Hunt & Crossley 1975), for e → 1."""
    k = 1e6
    for e in (0.99, 0.95, 0.9):
        lam = damping_for_restitution(k, e, 1.0)
        exact = restitution(k, lam, 1.0)
        # the expansion error is of second order in (1 − e)
        assert exact == pytest.approx(e, abs=1.5 * (1 - e) ** 2)
    # the exact relation itself: plug the solution back in
    alpha, v_in = 0.3, 1.0
    e = restitution(1.0, alpha, v_in)
    lhs = alpha * v_in - math.log1p(alpha * v_in)
    rhs = -alpha * e * v_in - math.log1p(-alpha * e * v_in)
    assert lhs == pytest.approx(rhs, rel=1e-12)


def test_force_law():
    """F = k δⁿ + λ δⁿ δ̇, never pulling, zero outside the surface."""
    f = hunt_crossley_force([0.001, 0.001, -0.001, 0.001], [0.0, 0.5, 1.0, -100.0], 1e6, 1.5, 3e5)
    assert f[0] == pytest.approx(1e6 * 0.001**1.5)
    assert f[1] == pytest.approx(0.001**1.5 * (1e6 + 3e5 * 0.5))
    assert f[2] == 0.0
    assert f[3] == 0.0


def _bounce_reference(mass, n_feet, mat, z0, v0, t_end):
    """Independent 1-D truth: m z̈ = m g − n_feet F_HC(δ, δ̇), δ = z − z_floor_contact."""
    lam = mat.damping

    def rhs(_t, s):
        z, v = s
        delta = z  # penetration of the feet below the floor
        f = 0.0
        if delta > 0:
            f = max(0.0, delta**mat.exponent * (mat.stiffness + lam * v)) * n_feet
        return [v, GRAVITY - f / mass]

    return solve_ivp(rhs, (0, t_end), [z0, v0], method="DOP853", rtol=1e-11, atol=1e-13,
                    max_step=1e-4, dense_output=True)


def test_falling_box_bounces_as_the_1d_model(box):
    """A level box dropped 0.2 m onto the floor: height and velocity match an independent
    high-accuracy 1-D integration of the same contact law (4 feet) through two bounces."""
    mat = ContactMaterial(stiffness=1e5, exponent=1.5, restitution=0.6, restitution_speed=1.0,
                          friction=0.5, substep=5e-5)
    floor = Plane.floor(0.0, mat)
    ph = Physics.build(box, [floor])
    h = box.hull.vertices[:, 2].max()
    x = ph.initial_state(position=(0, 0, -h - 0.2))
    off = np.zeros(4)
    n = 1200
    z = np.empty(n)
    for k in range(n):
        z[k] = x[2] + h
        ph.advance(x, off, k * 1e-3, 1e-3, np.zeros(3))
    ref = _bounce_reference(box.mass, 4, mat, -0.2, 0.0, (n - 1) * 1e-3)
    t = np.arange(n) * 1e-3
    zr = ref.sol(t)[0]
    # after two impacts the trajectories agree to 0.1 mm
    np.testing.assert_allclose(z, zr, atol=1e-4)
    # and the box did bounce: it rose again above 3 cm after the first impact
    first = np.argmax(z > -1e-9)
    assert -z[first:].min() > 0.03
    # it stayed level: no torque from a symmetric landing
    np.testing.assert_allclose(x[10:13], 0.0, atol=1e-9)


def test_sliding_friction_decelerates_at_mu_g(box):
    """A box sliding on the floor slows at μ g (regularised Coulomb, v ≫ v_ε)."""
    mat = ContactMaterial(stiffness=1e5, exponent=1.5, restitution=0.3, restitution_speed=1.0,
                          friction=0.4, slip_speed=0.005, substep=1e-4)
    ph = Physics.build(box, [Plane.floor(0.0, mat)])
    h = box.hull.vertices[:, 2].max()
    sink = (box.mass * GRAVITY / (4 * mat.stiffness)) ** (1 / 1.5)
    x = ph.initial_state(position=(0, 0, -h + sink), velocity=(2.0, 0, 0))
    off = np.zeros(4)
    for k in range(200):  # settle the normal force
        ph.advance(x, off, k * 1e-3, 1e-3, np.zeros(3))
    v0 = x[3]
    for k in range(200, 400):
        ph.advance(x, off, k * 1e-3, 1e-3, np.zeros(3))
    decel = (v0 - x[3]) / 0.2
    assert decel == pytest.approx(0.4 * GRAVITY, rel=0.01)


def test_contact_point_and_plane_in_the_outputs(box):
    """A corner hit reports the touching vertex as the contact point and the wall's index."""
    vehicle = replace(box, hull=Hull.from_box([0.4, 0.4, 0.1]))
    q = np.array([math.cos(math.pi / 8), 0, 0, math.sin(math.pi / 8)])  # yawed 45°: corner first
    walls = [Plane.floor(5.0), Plane.wall_x(1.0)]  # the floor 6 m below: index 0, untouched
    ph = Physics.build(vehicle, walls, gravity=0.0)
    corner = 0.2 * math.sqrt(2)
    x = ph.initial_state(position=(1.0 - corner - 0.001, 0, -1), velocity=(0.5, 0, 0),
                         attitude=q)
    for k in range(10):
        ph.advance(x, np.zeros(4), k * 1e-3, 1e-3, np.zeros(3))
        if ph.out[OUT.N_TOUCH] > 0:
            break
    assert ph.out[OUT.PLANE] == 1
    # two vertices (top and bottom of the corner edge) touch; their mean is the edge centre
    assert ph.out[OUT.N_TOUCH] == 2
    np.testing.assert_allclose(ph.out[OUT.CONTACT_POINT], [0.2, -0.2, 0.0], atol=1e-12)
    # the wall pushes the vehicle back along −x (world), i.e. along the rotated body axes
    f_b = ph.out[OUT.F_CONTACT]
    f_w = np.array([[math.cos(math.pi / 4), -math.sin(math.pi / 4), 0],
                    [math.sin(math.pi / 4), math.cos(math.pi / 4), 0], [0, 0, 1]]) @ f_b
    assert f_w[0] < 0
    np.testing.assert_allclose(f_w[1:], 0.0, atol=1e-9 * abs(f_w[0]))


@pytest.mark.parametrize("couple", [0.1, 0.3, 0.8])
def test_friction_holds_a_yaw_couple_at_the_regularised_creep(box, couple):
    """The box resting on the floor (four feet at radius r, μ = 0.8, v_ε = 0.01 m/s) under a
    pure yaw couple M below the stiction limit μ 𝓜 g r = 1.65 N·m. Closed form of the
    regularised law in steady state: every foot slides tangentially at v = ω r and
    μ 𝓜 g r v / √(v² + v_ε²) = M, so ω = v_ε s / (r √(1 − s²)), s = M / (μ 𝓜 g r); the contact
    torque is −M at every instant. The friction's relaxation time at a foot is 5e-5 s, shorter
    than the floor's 2.5e-4 s sub-step: unbounded, RK4 chatters there (at M = 0.1 N·m the
    sampled torque was +0.21 N·m and the yaw rate −0.0033 rad/s, against +0.0016), while the
    rate-bounded sub-steps follow the closed form to 3e-7 (M = 0.1) and 4e-5 (M = 0.8, the
    heave still settling); tested at 1e-4."""
    hull = box.hull.vertices
    r_foot = float(np.hypot(hull[0, 0], hull[0, 1]))
    arm = 0.2
    force = couple / (2 * arm)
    pair = (AppliedForce(0.0, 1e9, np.array([0.0, force, 0.0]), np.array([arm, 0.0, 0.0])),
            AppliedForce(0.0, 1e9, np.array([0.0, -force, 0.0]), np.array([-arm, 0.0, 0.0])))
    ph = Physics.build(box, [Plane.floor(0.0, FLOOR)], pair)
    h = hull[:, 2].max()
    sink = (box.mass * GRAVITY / (4 * FLOOR.stiffness)) ** (1 / 1.5)
    x = ph.initial_state(position=(0, 0, -h + sink))
    off = np.zeros(4)
    torque, rate = [], []
    for k in range(500):
        ph.advance(x, off, k * 1e-3, 1e-3, np.zeros(3))
        if k >= 200:  # the yaw mode settles within a few ms; the heave within 0.1 s
            torque.append(ph.out[OUT.M_CONTACT][2])
            rate.append(x[12])
    s = couple / (FLOOR.friction * box.mass * GRAVITY * r_foot)
    omega = FLOOR.slip_speed * s / (r_foot * math.sqrt(1 - s * s))
    np.testing.assert_allclose(rate, omega, rtol=1e-4)
    np.testing.assert_allclose(torque, -couple, rtol=1e-4)


@pytest.mark.parametrize("material", [POLYCARBONATE, POLYSTYRENE],
                         ids=["polycarbonate", "polystyrene"])
def test_friction_wall_hit_converges_at_the_default_steps(box, material):
    """A pitched box sliding down as it hits the stock wall (μ = 0.3), or the Fig. 18 polystyrene
    block (μ = 0.5), at 1 m/s: the default
    stepping (at most 1e-4 s, shortened by the contact rate bound to h·λ <= 2) against the same
    equations integrated in 1e-6 s steps at h·λ <= 0.25. Measured: velocities 3e-6 m/s,
    rates 5e-5 rad/s (of 1 rad/s), period-mean and instantaneous contact forces 7e-6 and
    torques 7e-5 of their peaks (234 N, 2.2 N·m), all set by the 1e-4 s cap on the normal
    impact (a 1e-5 s cap gives 100 times less); tested at twice these. Without the rate bound
    the friction chatters: 0.26 rad/s, and instantaneous torques off by 16 N·m."""
    pitch = math.radians(4.0)
    q = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
    front = box.hull.vertices[:, 0].max()

    def run(material, courant):
        ph = Physics.build(box, [Plane.wall_x(1.0, material)], contact_courant=courant)
        x = ph.initial_state(position=(1.0 - front - 0.005, 0, -1), velocity=(1.0, 0.0, -0.3),
                             attitude=q)
        states, means, instants = [], [], []
        for k in range(25):
            ph.advance(x, np.zeros(4), k * 1e-3, 1e-3, np.zeros(3))
            states.append(x[:13].copy())
            means.append(np.concatenate([ph.out[OUT.MEAN_F_CONTACT], ph.out[OUT.MEAN_M_CONTACT]]))
            instants.append(np.concatenate([ph.out[OUT.F_CONTACT], ph.out[OUT.M_CONTACT]]))
        return np.array(states), np.array(means), np.array(instants)

    s, m, i = run(material, CONTACT_COURANT)
    s_ref, m_ref, i_ref = run(replace(material, substep=1e-6), 0.25)
    assert np.abs(m_ref[:, 3:]).max() > 0.1 and np.abs(m_ref[:, 1:3]).max() > 10.0  # friction
    np.testing.assert_allclose(s[:, :10], s_ref[:, :10], atol=1e-5)
    np.testing.assert_allclose(s[:, 10:], s_ref[:, 10:], atol=1e-4)
    for got, ref in ((m, m_ref), (i, i_ref)):
        np.testing.assert_allclose(got[:, :3], ref[:, :3], atol=1.5e-5 * np.abs(ref[:, :3]).max())
        np.testing.assert_allclose(got[:, 3:], ref[:, 3:], atol=1.5e-4 * np.abs(ref[:, 3:]).max())
