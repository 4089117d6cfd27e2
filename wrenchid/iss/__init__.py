"""Input-to-state stability of the impedance-controlled flying robot (paper section V-A).

The paper proves local ISS of the cascaded impedance controller (22)-(23) together with the
first-order wrench-estimator dynamics (11) through the Lyapunov candidate ``V = ½ xᵀ P x`` with
P of eq. (28), the input coupling N of eq. (31) and the dissipation matrix Q of eq. (32); the ISS
gain is γ of eq. (36) and the ISS region ρ(‖u‖) of eq. (35). One module per concern:

- :mod:`~wrenchid.iss.gains`: the gains file (:func:`load_gains`, :class:`Gains`);
- :mod:`~wrenchid.iss.matrices`: P, N and Q exactly as printed (:func:`iss_matrices`) and the
  conditions at given c1, c2, θ (:func:`evaluate_point`);
- :mod:`~wrenchid.iss.sdp`: the semidefinite programme that maximises λmin(Q) over (c1, c2)
  (:func:`maximise_lambda_min_q`), the minimisation of γ (:func:`minimise_gamma`) and the
  choice of the cvxpy solver;
- :mod:`~wrenchid.iss.linear`: the nominal linear error dynamics (19)-(20): Hurwitz test,
  Lyapunov LMI and the L2 gain by the bounded-real lemma (:func:`linear_analysis`);
- :mod:`~wrenchid.iss.sweeps`: single-gain sweeps for Remark 3 (:func:`remark3_sweeps`);
- :mod:`~wrenchid.iss.result`: everything at once (:func:`check_iss`), and
  :class:`IssResult`, which writes and reads ``iss.json`` and ``iss_sweeps.parquet``.

Conventions: SI units throughout; γ and ρ are linear in ‖v‖ and are reported per unit ‖v‖ (the
entries of v mix N, N/s, N·m and N·m/s, as in the paper). The library never prints.
"""

from __future__ import annotations

from wrenchid.iss.gains import GAIN_KEYS, GAIN_UNITS, Gains, gains_from_dict, load_gains
from wrenchid.iss.linear import (
    ErrorDynamics,
    L2GainResult,
    LinearAnalysis,
    LyapunovResult,
    error_dynamics,
    hinf_norm_sweep,
    l2_gain_lmi,
    linear_analysis,
    lyapunov_lmi,
    minimal_balanced_realization,
)
from wrenchid.iss.matrices import (
    IssMatrices,
    IssPoint,
    KimBlock,
    QForm,
    StateConvention,
    conservative_form,
    evaluate_point,
    iss_matrices,
    resolve_convention,
)
from wrenchid.iss.result import (
    ISS_FILE,
    ISS_FORMAT_VERSION,
    SWEEPS_FILE,
    IssResult,
    check_iss,
)
from wrenchid.iss.sdp import (
    SDP_SOLVERS,
    GammaOptimum,
    LmiResult,
    default_solver,
    maximise_lambda_min_q,
    minimise_gamma,
)
from wrenchid.iss.sweeps import SWEEP_COLUMNS, SWEEP_PARAMETERS, remark3_sweeps, sweep_parameter

__all__ = [
    "GAIN_KEYS",
    "GAIN_UNITS",
    "ISS_FILE",
    "ISS_FORMAT_VERSION",
    "SDP_SOLVERS",
    "SWEEPS_FILE",
    "SWEEP_COLUMNS",
    "SWEEP_PARAMETERS",
    "ErrorDynamics",
    "Gains",
    "GammaOptimum",
    "IssMatrices",
    "IssPoint",
    "IssResult",
    "KimBlock",
    "L2GainResult",
    "LinearAnalysis",
    "LmiResult",
    "LyapunovResult",
    "QForm",
    "StateConvention",
    "check_iss",
    "conservative_form",
    "default_solver",
    "error_dynamics",
    "evaluate_point",
    "gains_from_dict",
    "hinf_norm_sweep",
    "iss_matrices",
    "l2_gain_lmi",
    "linear_analysis",
    "load_gains",
    "lyapunov_lmi",
    "maximise_lambda_min_q",
    "minimal_balanced_realization",
    "minimise_gamma",
    "remark3_sweeps",
    "resolve_convention",
    "sweep_parameter",
]
