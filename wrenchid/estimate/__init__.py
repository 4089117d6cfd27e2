"""External-wrench estimation, section IV of the paper: eqs. (10)-(15) and Fig. 3.

Three estimators, each a first-order low-pass reconstruction of the external wrench τ_e = [f_e; m_e]
(body FRD, N and N·m) with per-axis gains K_I,f (force) and K_I,m (torque), in 1/s:

``momentum`` (10)-(11)
    Residual of the generalised momentum. The rotational momentum is 𝓘ω; the translational one is
    taken in body coordinates, p_b = 𝓜 Rᵀṙ, whose dynamics are ṗ_b = 𝓜 g Rᵀe3 + f + f_e − ω × p_b,
    so that ρ̇ = K(f_e − ρ) is the low-pass of the *body-frame* force, the same quantity the other
    estimators return. Needs the velocity ṙ (world NED) from motion capture or odometry.
``acceleration`` (12)-(14)
    The algebraic wrench 𝓜a − f (the accelerometer measures a = Rᵀ(r̈ − g e3)) and
    𝓘ω̇ − m − m_g − (𝓘ω) × ω, passed through the filter (13). ω̇ is the backward difference of the
    gyro.
``hybrid`` (15), the default
    The accelerometer force row of (14) and the momentum-observer torque row of (10), written with
    the sign of (10): ρ = K(𝓘ω − ∫(m + m_g + (𝓘ω) × ω + ρ) dt − 𝓘ω(0)). The printed (15) has a minus
    before m̂_e inside the integral, which makes the residual diverge (an erratum listed in the
    README, "What we found in the paper's text").

Discrete time. Every row obeys ẋ = K(u − x) for a measured input u, or the momentum form
ẋ = K(ṗ − w − x). Both are solved exactly over each sample interval h under a first-order hold
(the measured signals are taken linear between samples), which gives, with a = e^{−Kh},

    x_k = a x_{k−1} + b₁ u_k + b₀ u_{k−1},   b₁ = 1 − (1 − a)/(Kh),   b₀ = (1 − a)/(Kh) − a
    x_k = a x_{k−1} + (1 − a)(p_k − p_{k−1})/h − (b₁ w_k + b₀ w_{k−1})

and x_0 = 0: for a constant input u from t = 0, x_k = u (1 − e^{−K t_k}) exactly. The
vectorised :func:`estimate` runs these recursions with :func:`scipy.signal.lfilter`;
:class:`StreamingEstimator` (:mod:`~wrenchid.estimate.streaming`) runs the same arithmetic one
sample at a time with Python floats
(for the simulator's reflexes, and as the reference the vectorised code is tested against).

The control wrench τ = [f; m] comes from the measured rotor speeds through B of (5), optionally
with the rotor-acceleration term I_r ω̇ of (7), or from the motor currents through (8): the three
yaw-torque models of Fig. 15 (:func:`control_wrench_from_flight`).

Modules: :mod:`~wrenchid.estimate.filters` (gains, the discretisation),
:mod:`~wrenchid.estimate.inputs` (the control wrench and the estimator input),
:mod:`~wrenchid.estimate.vectorised`, :mod:`~wrenchid.estimate.streaming`,
:mod:`~wrenchid.estimate.bias` (the free-flight bias), :mod:`~wrenchid.estimate.propulsion`
(thrust from normalised or PWM motor commands when no rotor speed is logged),
:mod:`~wrenchid.estimate.drag` (the aerodynamic drag removed before detection).
"""

from __future__ import annotations

from wrenchid.estimate.bias import BiasReport, bias_report
from wrenchid.estimate.drag import (
    DRAG_NAMES,
    DragCompensation,
    compensate_drag,
    drag_force,
    drag_regressors,
)
from wrenchid.estimate.filters import (
    METHODS,
    TORQUE_MODELS,
    EstimatorGains,
    Method,
    TorqueModel,
    first_order_coefficients,
    first_order_lowpass,
)
from wrenchid.estimate.inputs import (
    ControlWrench,
    EstimatorInput,
    control_wrench_from_flight,
    estimator_input,
    fast_control_wrench,
)
from wrenchid.estimate.propulsion import PropulsionUsed
from wrenchid.estimate.streaming import StreamingEstimator
from wrenchid.estimate.vectorised import ChunkedEstimator, WrenchEstimate, estimate

__all__ = [
    "DRAG_NAMES",
    "METHODS",
    "TORQUE_MODELS",
    "BiasReport",
    "ChunkedEstimator",
    "ControlWrench",
    "DragCompensation",
    "EstimatorGains",
    "EstimatorInput",
    "Method",
    "PropulsionUsed",
    "StreamingEstimator",
    "TorqueModel",
    "WrenchEstimate",
    "bias_report",
    "compensate_drag",
    "control_wrench_from_flight",
    "drag_force",
    "drag_regressors",
    "estimate",
    "estimator_input",
    "fast_control_wrench",
    "first_order_coefficients",
    "first_order_lowpass",
]
