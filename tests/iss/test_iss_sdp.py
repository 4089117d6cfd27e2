"""The λmin(Q) SDP against brute force and the paper's hand-picked c; the γ minimiser against
independent grids."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from wrenchid.iss import Gains, evaluate_point, iss_matrices, maximise_lambda_min_q, minimise_gamma


def _brute_force_lambda_min_q(g: Gains, eps: float, n: int = 120) -> float:
    """Largest numpy λmin(Q) over a log grid of (c1, c2) where λmin(P) ≥ ε."""
    best = -np.inf
    for c1 in np.geomspace(1e-4, 0.7, n):
        for c2 in np.geomspace(1e-5, 0.9, n):
            m = iss_matrices(g, c1, c2)
            if np.linalg.eigvalsh(m.P)[0] >= eps:
                best = max(best, float(np.linalg.eigvalsh(m.Q)[0]))
    return best


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_sdp_beats_hand_picked_and_numpy_confirms(appendix: Gains, solver: str) -> None:
    res = maximise_lambda_min_q(appendix, solver=solver)
    hand = evaluate_point(appendix, 0.1, 0.01)
    assert res.status == "optimal" and res.solver == solver
    assert res.feasible and res.agrees
    assert res.c1 > 0 and res.c2 > 0
    # at least as good as the paper's hand-picked c1 = 0.1, c2 = 0.01
    assert res.lambda_min_q_solver >= float(hand.eig_q[0])
    # independent check: the matrices rebuilt at the returned c, eigenvalues by numpy
    m = iss_matrices(appendix, res.c1, res.c2)
    assert np.linalg.eigvalsh(m.Q)[0] == pytest.approx(res.lambda_min_q_solver, abs=1e-6)
    assert np.linalg.eigvalsh(m.P)[0] >= res.epsilon * (1 - 1e-6)


def test_sdp_optimum_is_not_beaten_by_brute_force(appendix: Gains) -> None:
    res = maximise_lambda_min_q(appendix)
    best = _brute_force_lambda_min_q(appendix, res.epsilon, n=50)
    assert best <= res.lambda_min_q_solver + 1e-6
    assert best >= res.lambda_min_q_solver - 0.01  # the grid comes close: the SDP is no fluke


@pytest.mark.parametrize(
    ("change", "block"),
    [
        ({"D1": 0.05 * np.eye(3)}, "Q_p"),
        ({"virtual_inertia": 3 * np.diag([3e-3, 3e-3, 4e-3]), "D2": 0.01 * np.eye(3)}, "Q_a"),
        ({"T_max": 300.0}, "coupling"),
    ],
)
def test_infeasible_gains_name_the_failing_block(
    appendix: Gains, change: dict[str, object], block: str
) -> None:
    g = replace(appendix, **change)  # type: ignore[arg-type]
    res = maximise_lambda_min_q(g)
    assert not res.feasible
    assert res.failing == (block,)
    # independently: no (c1, c2) on a grid gives Q ≻ 0
    assert _brute_force_lambda_min_q(g, res.epsilon, n=30) <= 0
    if block == "coupling":
        assert res.subsystem_best["Q_p"] > 0 and res.subsystem_best["Q_a"] > 0
    # the same block is named at the hand-picked point (or Q_p/Q_a fail there too)
    pt = evaluate_point(g, 0.1, 0.01)
    assert not pt.feasible and block in pt.failing


def test_gamma_minimum_beats_anchors_and_a_fine_grid(appendix: Gains) -> None:
    hand = evaluate_point(appendix, 0.1, 0.01)
    sdp = maximise_lambda_min_q(appendix)
    opt = minimise_gamma(appendix, 0.5, anchors=[(0.1, 0.01), (sdp.c1, sdp.c2)])
    assert opt.feasible and opt.gamma is not None and hand.gamma is not None
    assert opt.gamma <= hand.gamma and opt.gamma <= sdp.point.gamma  # type: ignore[operator]
    assert opt.gamma_theta_to_1 == pytest.approx(opt.gamma * 0.5)
    # an independent grid (offset from the optimiser's), through evaluate_point
    best = math.inf
    for c1 in np.geomspace(0.03, 0.3, 45):
        for c2 in np.geomspace(3e-4, 0.01, 45):
            gam = evaluate_point(appendix, float(c1), float(c2)).gamma
            if gam is not None:
                best = min(best, gam)
    assert opt.gamma <= best * (1 + 1e-6)
    assert opt.gamma >= best * 0.97
    # γ ∝ 1/θ
    opt9 = minimise_gamma(appendix, 0.9)
    assert opt9.gamma == pytest.approx(opt.gamma * 0.5 / 0.9, rel=1e-6)


def test_gamma_infeasible(appendix: Gains) -> None:
    opt = minimise_gamma(replace(appendix, D1=0.05 * np.eye(3)))
    assert not opt.feasible and opt.gamma is None and opt.c1 is None


def test_free_positions_only(appendix: Gains) -> None:
    """K1 = 0 (pure damping mode): no position state, c1 drops out, Q and N lose a row."""
    g = replace(appendix, K1=np.zeros((3, 3)))
    pt = evaluate_point(g, 0.1, 0.01)
    assert pt.matrices.Q.shape == (5, 5) and pt.matrices.N.shape == (5, 4)
    np.testing.assert_allclose(pt.matrices.Q[1:, 1:], evaluate_point(appendix, 0.1, 0.01)
                               .matrices.Q[2:, 2:])
    assert pt.matrices.Q[0, 0] == pytest.approx(1.0)  # λmin(D1) − 0: no c1 cross term
    res = maximise_lambda_min_q(g)
    assert res.feasible and res.c1 == 0.0
    opt = minimise_gamma(g)
    assert opt.feasible and opt.c1 == 0.0
