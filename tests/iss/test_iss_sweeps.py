"""The Remark 3 sweeps against direct evaluation and the conditioning of P."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from wrenchid.iss import Gains, evaluate_point, sweep_parameter


def test_sweep_rows_match_direct_evaluation(appendix: Gains) -> None:
    factors = [0.5, 1.0, 2.0]
    df = sweep_parameter(appendix, "virtual_mass", factors, c1=0.1, c2=0.01, grid=21)
    assert list(df["factor"]) == factors
    np.testing.assert_allclose(df["value"], [0.125, 0.25, 0.5])
    for f, gam in zip(factors, df["hand_gamma"], strict=True):
        direct = evaluate_point(replace(appendix, virtual_mass=0.25 * f), 0.1, 0.01).gamma
        assert gam == pytest.approx(direct, rel=1e-12)
    assert np.all(df["opt_gamma"] <= df["hand_gamma"] * (1 + 1e-9))


def test_observer_gain_sweep_follows_conditioning_of_p(appendix: Gains) -> None:
    """Remark 3 on observer gains: γ is unchanged while 1/K_I,f lies inside [λmin P, λmax P]
    and ‖N‖₂ is set by the attitude column; at K_I,f = 1000, 1/K_I,f = 1e-3 becomes λmin(P),
    so γ grows by √(λmin,old / 1e-3)."""
    df = sweep_parameter(appendix, "K_I_f", [0.3, 1.0, 10.0, 100.0], c1=0.1, c2=0.01, grid=21)
    base = evaluate_point(appendix, 0.1, 0.01)
    hand = df["hand_gamma"].to_numpy()
    np.testing.assert_allclose(hand[:3], base.gamma, rtol=1e-12)
    assert hand[3] == pytest.approx(base.gamma * math.sqrt(base.eig_p[0] / 1e-3), rel=1e-9)
