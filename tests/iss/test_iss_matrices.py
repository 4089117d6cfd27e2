"""P (28), N (31), Q (32) and the conditions at a point, against the paper's Appendix,
closed forms and a direct computation of V̇."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from wrenchid.errors import ConfigError
from wrenchid.iss import Gains, conservative_form, evaluate_point, iss_matrices

# The Appendix's printed eigenvalues, largest first, with multiplicities expanded.
PRINTED_EIG_Q = [856.81, 28.55, 1.32, 1.0, 0.75, 0.59]
PRINTED_EIG_P = [256.0] * 3 + [30.0] * 3 + [2.006, 0.244] + [0.1] * 3 + [0.004] + [0.003] * 2
# half a unit of the last printed digit of each value
PRINTED_EIG_P_TOL = [0.5] * 3 + [0.5] * 3 + [5e-4, 5e-4] + [0.05] * 3 + [5e-4] + [5e-4] * 2



def quad_eigs(a: float, b: float, d: float) -> tuple[float, float]:
    """Eigenvalues of the symmetric 2×2 [[a, b], [b, d]] by the quadratic formula."""
    m, r = 0.5 * (a + d), math.hypot(0.5 * (a - d), b)
    return m - r, m + r



def test_appendix_q_matches_printed_matrix_and_eigenvalues(appendix: Gains) -> None:
    pt = evaluate_point(appendix, 0.1, 0.01)
    printed_q = np.array([
        [0.80, 0.20, 0.12, 1.97, 0, 0],
        [0.20, 0.90, 0.30, 4.92, 0, 0],
        [0.12, 0.30, 1.00, 0, 0, 0],
        [1.97, 4.92, 0, 853.33, 53.33, 0],
        [0, 0, 0, 53.33, 32, 0],
        [0, 0, 0, 0, 0, 1],
    ])
    # (46) is printed to two decimals: every entry within half a unit of the last digit
    # (Q55 = 32 - c2/2 = 31.995 is printed as 32)
    np.testing.assert_allclose(pt.matrices.Q, printed_q, atol=0.0051, rtol=0)
    # eig(Q) "to two decimals": the third value is 1.3261, printed as 1.32 (truncated), so the
    # tolerance is 0.0075 rather than 0.005; every other value rounds to the printed digits
    np.testing.assert_allclose(pt.eig_q[::-1], PRINTED_EIG_Q, atol=0.0075, rtol=0)
    others = np.delete(pt.eig_q[::-1], 2)
    np.testing.assert_allclose(others, np.delete(PRINTED_EIG_Q, 2), atol=0.005, rtol=0)
    assert pt.q_positive_definite and pt.p_positive_definite and pt.failing == ()


def test_appendix_printed_p_needs_the_kim_slip_and_the_reduced_state(appendix: Gains) -> None:
    pt = evaluate_point(appendix, 0.1, 0.01, state="appendix-printed", kim_block="printed")
    eig = pt.eig_p[::-1]
    assert eig.size == 14 == len(PRINTED_EIG_P)
    assert np.all(np.abs(eig - PRINTED_EIG_P) <= PRINTED_EIG_P_TOL), eig

    # (45) exactly as printed (c2 coupling written one block lower) has the same eigenvalues
    # to the printed precision: built here by hand, independently of the code
    iv = np.diag([3e-3, 3e-3, 4e-3])
    p45 = np.zeros((14, 14))
    p45[:2, :2] = [[2, 0.1], [0.1, 0.25]]
    p45[2:5, 2:5] = 0.1 * np.eye(3)
    p45[5:8, 5:8] = 256 * np.eye(3)
    p45[8:11, 8:11] = iv
    p45[8:11, 11:14] = p45[11:14, 8:11] = 0.01 * np.eye(3)
    p45[11:14, 11:14] = 30 * np.eye(3)
    e45 = np.sort(np.linalg.eigvalsh(p45))[::-1]
    assert np.all(np.abs(e45 - PRINTED_EIG_P) <= PRINTED_EIG_P_TOL)
    np.testing.assert_allclose(eig, e45, rtol=0, atol=2e-5)


def test_appendix_correct_p_of_eq28(appendix: Gains) -> None:
    """With K_I,m⁻¹ as (28) says and the Appendix's state (x, y positions omitted, all
    velocities kept): closed-form eigenvalues of each block."""
    pt = evaluate_point(appendix, 0.1, 0.01, state="appendix")
    lo, hi = quad_eigs(2.0, 0.1, 0.25)  # [K1_z, c1; c1, M_v]
    expected = [lo, hi, 0.25, 0.25, 0.1, 0.1, 0.1, 1 / 30, 1 / 30, 1 / 30]
    for i_ii in (3e-3, 3e-3, 4e-3):  # [c_v, c2; c2, I_v,ii] per axis
        expected += list(quad_eigs(256.0, 0.01, i_ii))
    assert pt.eig_p.size == 16
    # eigvalsh is backward stable: absolute errors of order eps·‖P‖ = 2.2e-16 · 256
    np.testing.assert_allclose(pt.eig_p, np.sort(expected), rtol=1e-12, atol=1e-13)
    assert pt.matrices.state_labels[:4] == ("r_z", "dr_x", "dr_y", "dr_z")
    # the auto convention picks this one for a K1 with free axes
    np.testing.assert_array_equal(evaluate_point(appendix, 0.1, 0.01).eig_p, pt.eig_p)


def test_full_state_needs_stiffness_and_triples_position_block(appendix: Gains) -> None:
    with pytest.raises(ConfigError, match="K1"):
        evaluate_point(appendix, 0.1, 0.01, state="full")
    stiff = replace(appendix, K1=2.0 * np.eye(3))
    pt = evaluate_point(stiff, 0.1, 0.01, state="full")
    lo, hi = quad_eigs(2.0, 0.1, 0.25)
    assert pt.eig_p.size == 18
    assert np.sum(np.isclose(pt.eig_p, lo, rtol=1e-12)) == 3
    assert np.sum(np.isclose(pt.eig_p, hi, rtol=1e-12)) == 3
    # Q (scalar bounds) is the same as with the reduced state
    np.testing.assert_allclose(pt.matrices.Q, evaluate_point(appendix, 0.1, 0.01).matrices.Q)


def test_n_singular_values_and_gamma_closed_form(appendix: Gains) -> None:
    c1, c2, theta = 0.1, 0.01, 0.5
    pt = evaluate_point(appendix, c1, c2, theta)
    c_m, c_i = c1 / 0.25, c2 / 3e-3
    # N's columns have disjoint supports, so its singular values are the column norms
    sv = sorted([math.hypot(c_m, 1), 1 / 10, math.hypot(c_i, 1), 1 / 30], reverse=True)
    np.testing.assert_allclose(pt.singular_values_n, sv, rtol=1e-12)
    assert pt.lambda_max_n_eig == pytest.approx(c_m, rel=1e-12)  # Remark 3's reading
    lam_p_min = quad_eigs(256.0, 0.01, 3e-3)[0]
    gamma = sv[0] / (theta * pt.eig_q[0]) * math.sqrt(256.0000004 / lam_p_min)
    assert pt.gamma == pytest.approx(gamma, rel=1e-8)
    assert pt.rho == pytest.approx(sv[0] / (theta * pt.eig_q[0]), rel=1e-12)


def test_spectral_norm_is_needed_for_bound_34(appendix: Gains, rng: np.random.Generator) -> None:
    """yᵀNv ≤ ‖N‖₂‖y‖‖v‖ for every y, v ≥ 0, while the eigenvalue reading of λmax{N}
    (c_𝓜 = 0.4) is exceeded: (34) needs the singular value."""
    pt = evaluate_point(appendix, 0.1, 0.01)
    n = pt.matrices.N
    y = np.abs(rng.standard_normal((5000, 6)))
    v = np.abs(rng.standard_normal((5000, 4)))
    ratio = np.einsum("ij,jk,ik->i", y, n, v) / (np.linalg.norm(y, axis=1)
                                                  * np.linalg.norm(v, axis=1))
    assert np.all(ratio <= pt.norm_n * (1 + 1e-12))
    assert np.max(ratio) > pt.lambda_max_n_eig


def test_p_q_n_are_affine_in_c(appendix: Gains, rng: np.random.Generator) -> None:
    for q_form in ("paper", "conservative"):
        m0 = iss_matrices(appendix, 0, 0, q_form=q_form)
        m1 = iss_matrices(appendix, 1, 0, q_form=q_form)
        m2 = iss_matrices(appendix, 0, 1, q_form=q_form)
        for c1, c2 in rng.uniform(0, 0.5, (5, 2)):
            m = iss_matrices(appendix, c1, c2, q_form=q_form)
            for name in ("P", "Q", "N"):
                a0, a1, a2 = (getattr(x, name) for x in (m0, m1, m2))
                np.testing.assert_allclose(getattr(m, name),
                                           a0 + c1 * (a1 - a0) + c2 * (a2 - a0), atol=1e-12)


def test_conservative_q_bounds_the_translational_lyapunov_derivative(
    appendix: Gains, rng: np.random.Generator
) -> None:
    """V̇ of the position subsystem (25) with estimator (11) (f̃ = 0), computed here from the
    dynamics, is bounded by −yᵀQ_p y + yᵀN_p v with the conservative Q_p for every sample;
    (32)'s signs (with μ̄ < 1) give a bound that some states violate."""
    g = appendix
    c1 = 0.1
    mv, mb = g.virtual_mass, g.mu_bar
    k1, d1, kf = 2.0 * np.eye(3), g.D1, g.K_I_f
    full = replace(g, K1=k1)
    qp_paper = iss_matrices(full, c1, 0.01, state="full").q_position
    qp_safe = conservative_form(qp_paper)
    n_p = iss_matrices(full, c1, 0.01, state="full").N[:3, :2]
    worst_safe, worst_paper = -np.inf, -np.inf
    for _ in range(4000):
        r, dr, fe_err, f_e, df_e = rng.standard_normal((5, 3)) * rng.uniform(0.01, 10, (5, 1))
        ddr = (-d1 @ dr - k1 @ r + f_e + (mb - 1) * fe_err) / mv
        dfe_err = df_e - kf @ fe_err
        vdot = (r @ k1 @ dr + c1 * dr @ dr + c1 * r @ ddr + mv * dr @ ddr
                + fe_err @ np.linalg.solve(kf, dfe_err))
        y = np.array([np.linalg.norm(r), np.linalg.norm(dr), np.linalg.norm(fe_err)])
        v = np.array([np.linalg.norm(f_e), np.linalg.norm(df_e)])
        scale = y @ y + 1e-12
        worst_safe = max(worst_safe, (vdot - (-y @ qp_safe @ y + y @ n_p @ v)) / scale)
        worst_paper = max(worst_paper, (vdot - (-y @ qp_paper @ y + y @ n_p @ v)) / scale)
    assert worst_safe <= 1e-12
    assert worst_paper > 1e-3


def test_conservative_form_is_never_less_conservative(appendix: Gains) -> None:
    pt = evaluate_point(appendix, 0.1, 0.01)
    assert pt.eig_q_conservative[0] <= pt.eig_q[0]
    assert pt.eig_q_conservative[0] == pytest.approx(0.4551, abs=1e-4)
    assert pt.q_conservative_positive_definite
    q = pt.matrices.Q
    z = conservative_form(q)
    assert np.all(np.diag(z) == np.diag(q))
    assert np.all(z - np.diag(np.diag(z)) <= 0)


def test_hand_picked_failure_names_p_blocks(appendix: Gains) -> None:
    pt = evaluate_point(appendix, 0.8, 0.01)  # c1² > K1·M_v = 0.5
    assert not pt.p_positive_definite and "P_position" in pt.failing and pt.gamma is None
    pt = evaluate_point(appendix, 0.1, 0.9)  # c2² > c_v·I_v = 0.768
    assert "P_attitude" in pt.failing
