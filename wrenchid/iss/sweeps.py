"""The sweeps behind Remark 3: γ and λmin(Q) as one gain is scaled, the others held.

:func:`sweep_parameter` scales one gain (:data:`SWEEP_PARAMETERS`) by each of a list of factors
and tabulates the conditions at the hand-picked (c1, c2) and at the γ-minimising ones;
:func:`remark3_sweeps` stacks that for every gain into the table ``wrenchid iss`` writes as
``iss_sweeps.parquet`` (columns :data:`SWEEP_COLUMNS`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from wrenchid.errors import ConfigError
from wrenchid.iss._linalg import sym_eigvals
from wrenchid.iss.gains import GAIN_UNITS, Gains
from wrenchid.iss.matrices import evaluate_point, resolve_convention
from wrenchid.iss.sdp import minimise_gamma

__all__ = ["SWEEP_COLUMNS", "SWEEP_PARAMETERS", "remark3_sweeps", "sweep_parameter"]

SWEEP_PARAMETERS: tuple[str, ...] = (
    "virtual_mass", "virtual_inertia", "K_I_f", "K_I_m", "D1", "D2", "K1", "c_v",
)
"""Gains swept by :func:`remark3_sweeps` (Remark 3: virtual mass and inertia, observer gains,
damping, stiffness)."""

SWEEP_COLUMNS: tuple[str, ...] = (
    "parameter", "unit", "factor", "value",
    "hand_c1", "hand_c2", "hand_feasible", "hand_lambda_min_Q", "hand_gamma",
    "opt_feasible", "opt_c1", "opt_c2", "opt_gamma", "opt_lambda_min_Q", "opt_lambda_min_P",
    "opt_lambda_max_P", "opt_norm_N",
)
"""Columns of the sweep table (see :func:`sweep_parameter`)."""


def _representative(gains: Gains, name: str) -> float:
    v = getattr(gains, name)
    if not isinstance(v, np.ndarray):
        return float(v)
    if name == "K1":
        _, stiff = gains.stiff_axes()
        return float(np.min(stiff)) if stiff.size else 0.0
    return float(sym_eigvals(v)[0])


def sweep_parameter(
    gains: Gains,
    name: str,
    factors: ArrayLike,
    *,
    c1: float | None = None,
    c2: float | None = None,
    theta: float = 0.5,
    state: str = "auto",
    q_form: str = "paper",
    grid: int = 41,
) -> pd.DataFrame:
    """γ and λmin(Q) as one gain is scaled by each factor, others fixed.

    One row per factor with :data:`SWEEP_COLUMNS`: ``value`` is the swept gain (its λmin for a
    matrix, over the stiff axes for K1) in ``unit``; ``hand_*`` are the conditions at the fixed
    (c1, c2) (NaN when none is given), ``opt_*`` at the γ-minimising (c1, c2) of
    :func:`minimise_gamma` (NaN when infeasible). γ is per unit ‖v‖ at θ.
    """
    if name not in SWEEP_PARAMETERS:
        raise ConfigError(f"`name`: expected a gain to sweep, one of "
                          f"{', '.join(SWEEP_PARAMETERS)}, got {name!r}", param="name")
    conv = resolve_convention(gains, state)
    rows = []
    nan = math.nan
    for f in np.asarray(factors, dtype=float).ravel():
        g = gains.scaled(name, float(f))
        row: dict[str, Any] = {"parameter": name, "unit": GAIN_UNITS[name], "factor": float(f),
                               "value": _representative(g, name)}
        try:
            conv_f = resolve_convention(g, conv)
        except ConfigError:
            conv_f = resolve_convention(g, "auto")
        if c1 is not None and c2 is not None:
            pt = evaluate_point(g, c1, c2, theta, state=conv_f, q_form=q_form)
            row.update(hand_c1=c1, hand_c2=c2, hand_feasible=pt.feasible,
                       hand_lambda_min_Q=float(pt.eig_q[0]),
                       hand_gamma=pt.gamma if pt.gamma is not None else nan)
        else:
            row.update(hand_c1=nan, hand_c2=nan, hand_feasible=False, hand_lambda_min_Q=nan,
                       hand_gamma=nan)
        anchors = [(c1, c2)] if c1 is not None and c2 is not None else []
        opt = minimise_gamma(g, theta, state=conv_f, q_form=q_form, grid=grid, anchors=anchors)
        if opt.point is not None:
            pt = opt.point
            row.update(opt_feasible=True, opt_c1=opt.c1, opt_c2=opt.c2,
                       opt_gamma=opt.gamma if opt.gamma is not None else nan,
                       opt_lambda_min_Q=float(pt.eig_q[0]), opt_lambda_min_P=float(pt.eig_p[0]),
                       opt_lambda_max_P=float(pt.eig_p[-1]), opt_norm_N=pt.norm_n)
        else:
            row.update(opt_feasible=False, opt_c1=nan, opt_c2=nan, opt_gamma=nan,
                       opt_lambda_min_Q=nan, opt_lambda_min_P=nan, opt_lambda_max_P=nan,
                       opt_norm_N=nan)
        rows.append(row)
    return pd.DataFrame(rows, columns=list(SWEEP_COLUMNS))


def remark3_sweeps(
    gains: Gains,
    *,
    c1: float | None = None,
    c2: float | None = None,
    theta: float = 0.5,
    state: str = "auto",
    q_form: str = "paper",
    factors: ArrayLike | None = None,
    parameters: Sequence[str] = SWEEP_PARAMETERS,
) -> pd.DataFrame:
    """:func:`sweep_parameter` for each of ``parameters``, stacked into one long table.

    Default factors are 17 logarithmically spaced values from 0.1 to 10, and from 0.01 to 100
    for the observer gains K_I_f and K_I_m (whose effect on γ appears only once 1/K_I becomes
    the smallest or largest eigenvalue of P, or dominates ‖N‖₂).
    """
    frames = []
    for name in parameters:
        if factors is not None:
            f = np.asarray(factors, dtype=float)
        elif name in ("K_I_f", "K_I_m"):
            f = np.logspace(-2.0, 2.0, 17)
        else:
            f = np.logspace(-1.0, 1.0, 17)
        frames.append(sweep_parameter(gains, name, f, c1=c1, c2=c2, theta=theta, state=state,
                                      q_form=q_form, grid=31))
    return pd.concat(frames, ignore_index=True)
