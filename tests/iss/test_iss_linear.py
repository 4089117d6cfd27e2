"""The linear error dynamics (19)-(20), the Lyapunov LMI and the L2 gain, against closed forms
and transfer functions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from wrenchid.iss import (
    Gains,
    error_dynamics,
    gains_from_dict,
    hinf_norm_sweep,
    l2_gain_lmi,
    linear_analysis,
    lyapunov_lmi,
    minimal_balanced_realization,
)


def test_lyapunov_lmi_scalar_closed_form() -> None:
    res = lyapunov_lmi(np.array([[-3.0]]))
    assert res.feasible and res.X is not None
    assert res.X[0, 0] == pytest.approx(1 / 6, rel=1e-6)  # 2aX = −1
    unstable = lyapunov_lmi(np.array([[1.0]]))
    assert not unstable.feasible


def test_lyapunov_lmi_matches_lyapunov_equation() -> None:
    a = np.array([[0.0, 1.0], [-8.0, -0.4]])  # lightly damped oscillator
    res = lyapunov_lmi(a, balance=False)
    assert res.feasible and res.X is not None
    np.testing.assert_allclose(res.X, solve_continuous_lyapunov(a.T, -np.eye(2)), rtol=1e-5)
    # closed form for the companion matrix [[0, 1], [−k, −d]]: x11 = (d² + k + k²)/(2dk),
    # x12 = 1/(2k), x22 = (1 + k)/(2dk)
    k, d = 8.0, 0.4
    expected = np.array([[(d * d + k + k * k) / (2 * d * k), 1 / (2 * k)],
                         [1 / (2 * k), (1 + k) / (2 * d * k)]])
    np.testing.assert_allclose(res.X, expected, rtol=1e-5)


def test_l2_gain_first_order_closed_form() -> None:
    a, b, c = -4.0, 3.0, 2.0  # G = cb/(s − a): H∞ = |cb/a| = 1.5 at DC
    res = l2_gain_lmi(np.array([[a]]), np.array([[b]]), np.array([[c]]))
    assert res.gain == pytest.approx(1.5, rel=1e-6)
    assert res.gain_sweep == pytest.approx(1.5, rel=1e-9) and res.agrees


@pytest.mark.parametrize(("m", "d", "k"), [(0.5, 0.2, 8.0), (1.0, 3.0, 2.0)])
def test_l2_gain_mass_spring_damper_closed_form(m: float, d: float, k: float) -> None:
    a = np.array([[0.0, 1.0], [-k / m, -d / m]])
    b = np.array([[0.0], [1.0 / m]])
    c = np.array([[1.0, 0.0]])
    if d * d < 2 * m * k:  # resonant peak of 1/(ms² + ds + k)
        expected = 1.0 / (d * math.sqrt(k / m - d * d / (4 * m * m)))
    else:
        expected = 1.0 / k
    res = l2_gain_lmi(a, b, c)
    sweep, _ = hinf_norm_sweep(a, b, c)
    assert sweep == pytest.approx(expected, rel=1e-8)
    assert res.gain == pytest.approx(expected, rel=1e-5) and res.agrees


def test_minimal_realization_keeps_the_transfer_function(rng: np.random.Generator) -> None:
    # a stable system with an unobservable mode: the reduction drops it, G(jω) unchanged
    a = np.diag([-1.0, -5.0, -20.0])
    b = np.array([[1.0], [2.0], [1.0]])
    c = np.array([[1.0, 1.0, 0.0]])
    ar, br, cr, hsv = minimal_balanced_realization(a, b, c)
    assert ar.shape == (2, 2) and hsv[-1] < 1e-10 * hsv[0]
    for w in rng.uniform(0, 50, 5):
        g_full = c @ np.linalg.solve(1j * w * np.eye(3) - a, b)
        g_red = cr @ np.linalg.solve(1j * w * np.eye(2) - ar, br)
        np.testing.assert_allclose(g_red, g_full, rtol=1e-9)


def test_appendix_error_dynamics_closed_form(appendix: Gains) -> None:
    dyn = error_dynamics(appendix)
    ev = np.linalg.eigvals(dyn.A)
    # z: 0.25 s² + s + 2 = 0; free x, y velocities: −D1/M_v; force estimator: −K_I,f;
    # attitude: I_v s² + D2 s + c_v/2 = 0 per axis; torque estimator: −K_I,m
    expected = [-2 + 2j, -2 - 2j, -4, -4, -10, -10, -10, -30, -30, -30]
    for i_ii in (3e-3, 3e-3, 4e-3):
        expected += list(np.roots([i_ii, 32.0, 128.0]))
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(np.array(expected)),
                               rtol=1e-9)
    lin = linear_analysis(appendix)
    assert lin.hurwitz and lin.spectral_abscissa == pytest.approx(-2.0)
    assert lin.lyapunov.feasible and lin.lyapunov.max_eig_residual is not None
    assert lin.lyapunov.max_eig_residual < 0


def test_translational_l2_gain_against_transfer_function(rng: np.random.Generator) -> None:
    """f_e → r̃ of (18)+(11) in closed form: G(s) = (s/𝓜 + K_I/𝓜_v)/(s + K_I) /
    (s² + (D/𝓜_v)s + K/𝓜_v); the LMI and the state-space sweep must match its peak."""
    m, mv, k, d, ki = 0.55, 0.3, 6.0, 0.4, 10.0
    g = gains_from_dict({
        "mass": m, "virtual_mass": mv, "K1": k, "D1": d, "inertia": 3e-3, "c_v": 2.0,
        "D2": 0.05, "K_I_f": ki, "K_I_m": 30.0, "T_max": 12.0,
    })
    dyn = error_dynamics(g)
    a, b, c = dyn.translation()
    # the transfer of the x axis alone (the three axes are identical and decoupled)
    w = np.geomspace(1e-3, 1e3, 200_001)
    s = 1j * w
    gs = (s / m + ki / mv) / (s + ki) / (s * s + (d / mv) * s + k / mv)
    peak = float(np.max(np.abs(gs)))
    lin = l2_gain_lmi(a, b, c)
    assert lin.gain_sweep == pytest.approx(peak, rel=1e-6)
    assert lin.gain == pytest.approx(peak, rel=1e-4)
    assert lin.peak_frequency == pytest.approx(float(w[np.argmax(np.abs(gs))]), rel=1e-3)
