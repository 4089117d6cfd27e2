"""The semidefinite programmes over (c1, c2) and the choice of the cvxpy solver.

P (28), Q (32) and N (31) are affine in (c1, c2), so the (c1, c2) ≥ 0 that maximise λmin(Q)
subject to P ⪰ εI are the answer of a semidefinite programme solved with cvxpy
(:func:`maximise_lambda_min_q`), which names the failing block of Remark 2 when no c1, c2 work.
γ (36) is not quasi-convex in (c1, c2); :func:`minimise_gamma` minimises it by a documented
grid-and-polish scheme on the same affine structure.

cvxpy is imported when an SDP is first solved, not with this module: it adds about half a
second to the start of every ``wrenchid`` command (``bench/bench_iss.py`` measures it).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from wrenchid.errors import ConfigError, SolverError
from wrenchid.iss._linalg import FloatArray, finite_or_none, sym_eigvals
from wrenchid.iss._record import Record
from wrenchid.iss.gains import Gains
from wrenchid.iss.matrices import (
    Y_LABELS,
    IssMatrices,
    IssPoint,
    check_theta,
    evaluate_point,
    iss_matrices,
    resolve_convention,
)

__all__ = [
    "SDP_SOLVERS",
    "SOLVED",
    "GammaOptimum",
    "LmiResult",
    "cvxpy_module",
    "default_solver",
    "maximise_lambda_min_q",
    "minimise_gamma",
    "resolve_solver",
    "solve",
]

SDP_SOLVERS: tuple[str, ...] = ("CLARABEL", "SCS", "MOSEK", "CVXOPT", "COPT", "SDPA")
"""cvxpy solvers that accept semidefinite constraints (those installed can be chosen)."""

SOLVED: tuple[str, ...] = ("optimal", "optimal_inaccurate")
"""cvxpy statuses that come with a solution."""


def cvxpy_module() -> ModuleType:
    """cvxpy, imported on first use (see the module's docstring for why)."""
    import cvxpy

    return cvxpy


def default_solver() -> str:
    """CLARABEL when installed, else SCS (the SDP solvers cvxpy ships with)."""
    cp = cvxpy_module()

    installed = set(cp.installed_solvers())
    for name in ("CLARABEL", "SCS", "MOSEK", "CVXOPT"):
        if name in installed:
            return name
    raise SolverError("no cvxpy solver for semidefinite programmes is installed (need CLARABEL "
                      "or SCS)")


def resolve_solver(solver: str | None) -> str:
    """The cvxpy name of ``solver`` (any case), or :func:`default_solver` for None.

    Raises:
        ConfigError: ``solver`` is not an installed SDP solver (:data:`SDP_SOLVERS`).
    """
    cp = cvxpy_module()

    if solver is None:
        return default_solver()
    name = solver.upper()
    installed = set(cp.installed_solvers())
    usable = [s for s in SDP_SOLVERS if s in installed]
    if name not in usable:
        raise ConfigError(
            f"`solver`: expected one of the installed SDP solvers {', '.join(usable)}, "
            f"got {solver!r}", param="solver"
        )
    return name


def solve(problem: Any, solver: str) -> str:
    """Solve the cvxpy ``problem`` with ``solver`` (SCS to 1e-9); returns cvxpy's status.

    Raises:
        SolverError: the solver itself failed.
    """
    cp = cvxpy_module()

    kwargs: dict[str, Any] = {}
    if solver == "SCS":
        kwargs = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 100_000}
    try:
        with warnings.catch_warnings():
            # an inaccurate solution shows in the status and in the independent numpy check
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **kwargs)
    except cp.error.SolverError as err:
        raise SolverError(f"cvxpy solver {solver} failed: {err}") from err
    return str(problem.status)


@dataclass(frozen=True)
class _Affine:
    """M(c) = M0 + c1 M1 + c2 M2 for P, Q and N (exact: all three are affine in c ≥ 0)."""

    P: tuple[FloatArray, FloatArray, FloatArray]
    Q: tuple[FloatArray, FloatArray, FloatArray]
    N: tuple[FloatArray, FloatArray, FloatArray]
    c_max: tuple[float, float]
    has_position: bool


def _affine(gains: Gains, state: str, q_form: str) -> _Affine:
    def parts(c1: float, c2: float) -> IssMatrices:
        return iss_matrices(gains, c1, c2, state=state, q_form=q_form)

    m0, m1, m2 = parts(0.0, 0.0), parts(1.0, 0.0), parts(0.0, 1.0)

    def split(a: FloatArray, b: FloatArray, c: FloatArray) -> tuple[FloatArray, ...]:
        return a, b - a, c - a

    has_pos = m0.y_labels[0] == Y_LABELS[0]
    _, stiff = gains.stiff_axes()
    lam_d1 = float(sym_eigvals(gains.D1)[0])
    lam_k1 = float(np.min(stiff)) if stiff.size else 0.0
    lam_iv = float(sym_eigvals(gains.virtual_inertia)[0])
    lam_d2 = float(sym_eigvals(gains.D2)[0])
    # P ≻ 0 needs c1² < λ(K1)𝓜_v and c2² < c_v λ(𝓘_v); Q ≻ 0 needs c1 < λ(D1) and c2 < 2λ(D2)
    c1_max = min(math.sqrt(lam_k1 * gains.virtual_mass), lam_d1) if has_pos else 0.0
    c2_max = min(math.sqrt(gains.c_v * lam_iv), 2.0 * lam_d2)
    return _Affine(
        P=split(m0.P, m1.P, m2.P),  # type: ignore[arg-type]
        Q=split(m0.Q, m1.Q, m2.Q),  # type: ignore[arg-type]
        N=split(m0.N, m1.N, m2.N),  # type: ignore[arg-type]
        c_max=(c1_max, c2_max),
        has_position=has_pos,
    )


@dataclass(frozen=True)
class LmiResult:
    """The SDP ``max_{c1,c2,t} t  s.t.  Q(c) ⪰ tI, P(c) ⪰ εI, 0 ≤ c ≤ c_max``.

    Attributes:
        solver: cvxpy solver name.
        status: cvxpy status of the main problem.
        epsilon: ε of the constraint P ⪰ εI.
        c1: optimal c1 (kg/s).
        c2: optimal c2 (kg·m²/s).
        lambda_min_q_solver: the solver's optimal t.
        point: the conditions evaluated at (c1, c2) with numpy (the independent check).
        agrees: the numpy λmin(Q) and λmin(P) confirm the solver's t and P ⪰ εI to 1e-6
            (relative to the matrices' size).
        feasible: a (c1, c2) with P ≻ 0 and Q ≻ 0 exists (the numpy check at the optimum).
        margin_q: numpy λmin(Q) at the optimum (> 0 when feasible).
        margin_p: numpy λmin(P) − ε at the optimum.
        subsystem_best: when infeasible, the best λmin of Q_p and Q_a reachable on their own
            (each an SDP of its own); empty when feasible.
        failing: the failing block(s) when infeasible: ``Q_p``, ``Q_a`` or ``coupling``.
    """

    solver: str
    status: str
    epsilon: float
    c1: float
    c2: float
    lambda_min_q_solver: float
    point: IssPoint
    agrees: bool
    feasible: bool
    margin_q: float
    margin_p: float
    subsystem_best: Mapping[str, float] = field(default_factory=dict)
    failing: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            "solver": self.solver,
            "status": self.status,
            "epsilon": self.epsilon,
            "c1": self.c1,
            "c2": self.c2,
            "lambda_min_Q_solver": self.lambda_min_q_solver,
            "lambda_min_Q_numpy": self.point.lambda_min_q,
            "lambda_min_P_numpy": self.point.lambda_min_p,
            "agrees": self.agrees,
            "feasible": self.feasible,
            "margin_Q": self.margin_q,
            "margin_P": self.margin_p,
            "subsystem_best": dict(self.subsystem_best),
            "failing": list(self.failing),
            "point": self.point.to_dict(),
        }

    @classmethod
    def _from_record(cls, rec: Record, convention: str, q_form: str) -> LmiResult:
        """The inverse of :meth:`to_dict` (the numpy λmin are those of ``point``)."""
        return cls(
            solver=rec.text("solver"),
            status=rec.text("status"),
            epsilon=rec.number("epsilon"),
            c1=rec.number("c1"),
            c2=rec.number("c2"),
            lambda_min_q_solver=rec.number("lambda_min_Q_solver"),
            point=IssPoint._from_record(rec.sub("point"), convention, q_form),
            agrees=rec.flag("agrees"),
            feasible=rec.flag("feasible"),
            margin_q=rec.number("margin_Q"),
            margin_p=rec.number("margin_P"),
            subsystem_best=rec.number_map("subsystem_best"),
            failing=rec.texts("failing"),
        )


def _sdp_max_lambda_min(
    aff: _Affine, rows: slice, solver: str, eps: float, use: tuple[bool, bool]
) -> tuple[str, float, float, float]:
    """max t s.t. Q(c)[rows, rows] ⪰ tI, P(c) ⪰ εI; returns status, t, c1, c2.

    Scaling: c = c_max ⊙ x with x ∈ [0, 1]²; P ⪰ εI is imposed as S P S ⪰ ε S² with
    S = diag(P(0))^-½, and Q ⪰ tI as D Q D ⪰ t D² with D = diag(Q(c_ref))^-½ at
    c_ref = 0.1 c_max. Both are congruences, so the feasible sets and t are unchanged, but the
    LMIs stay near unit scale although P and Q mix entries of order 1e-3 and 1e3 (first-order
    solvers such as SCS need this).
    """
    cp = cvxpy_module()

    x = cp.Variable(2)
    t = cp.Variable()
    s1, s2 = aff.c_max
    p0, p1, p2 = aff.P
    q0, q1, q2 = (m[rows, rows] for m in aff.Q)
    sc = np.diag(1.0 / np.sqrt(np.diag(p0)))
    sp0, sp1, sp2 = (sc @ m @ sc for m in (p0, p1, p2))
    qd = np.diag(q0 + 0.1 * s1 * q1 + 0.1 * s2 * q2).copy()
    qd[~(qd > 0)] = 1.0
    dq = np.diag(1.0 / np.sqrt(qd))
    sq0, sq1, sq2 = (dq @ m @ dq for m in (q0, q1, q2))
    cons = [
        (s1 * x[0]) * sq1 + (s2 * x[1]) * sq2 - t * (dq @ dq) + sq0 >> 0,
        (s1 * x[0]) * sp1 + (s2 * x[1]) * sp2 + (sp0 - eps * (sc @ sc)) >> 0,
        x >= 0,
        x <= 1,
    ]
    for i, used in enumerate(use):
        if not used:
            cons.append(x[i] == 0)
    prob = cp.Problem(cp.Maximize(t), cons)
    status = solve(prob, solver)
    if status not in SOLVED or x.value is None or t.value is None:
        raise SolverError(f"cvxpy solver {solver}: the λmin(Q) programme ended with status "
                          f"{status}")
    xv = np.clip(np.asarray(x.value, dtype=float), 0.0, 1.0)
    return status, float(t.value), float(s1 * xv[0]), float(s2 * xv[1])


def maximise_lambda_min_q(
    gains: Gains,
    theta: float = 0.5,
    *,
    state: str = "auto",
    q_form: str = "paper",
    solver: str | None = None,
    eps_rel: float = 1e-2,
) -> LmiResult:
    """The (c1, c2) ≥ 0 that maximise λmin(Q) subject to P ⪰ εI (Remark 2's LMI problem).

    P and Q are affine in (c1, c2), so this is a semidefinite programme. ε is ``eps_rel`` times
    λmin(P(0, 0)), the smallest of the constant diagonal blocks of P, so the constraint keeps P
    uniformly away from singular without excluding useful c. The answer is checked
    independently: P and Q are rebuilt at the returned (c1, c2) and their eigenvalues computed
    with numpy. When the optimum has λmin(Q) ≤ 0, no c1, c2 satisfy Proposition 3, and the
    subsystems Q_p and Q_a of Remark 2 are tried on their own to name the failing block.

    Raises:
        SolverError: the solver failed or returned a status other than optimal.
    """
    name = resolve_solver(solver)
    conv = resolve_convention(gains, state)
    aff = _affine(gains, conv, q_form)
    eps = eps_rel * float(sym_eigvals(aff.P[0])[0])
    k = aff.Q[0].shape[0]
    use = (aff.has_position, True)
    status, t, c1, c2 = _sdp_max_lambda_min(aff, slice(0, k), name, eps, use)
    point = evaluate_point(gains, c1, c2, theta, state=conv, q_form=q_form)
    lam_q = float(point.eig_q[0])
    lam_p = float(point.eig_p[0])
    tol = 1e-6 * max(1.0, float(np.max(np.abs(point.matrices.Q))))
    agrees = abs(lam_q - t) <= tol and lam_p >= eps * (1 - 1e-6) - 1e-9
    feasible = point.feasible
    sub: dict[str, float] = {}
    failing: tuple[str, ...] = ()
    if not feasible:
        kp = k - 3
        _, tp, _, _ = _sdp_max_lambda_min(aff, slice(0, kp), name, eps, (aff.has_position, False))
        _, ta, _, _ = _sdp_max_lambda_min(aff, slice(kp, k), name, eps, (False, True))
        sub = {"Q_p": tp, "Q_a": ta}
        bad = tuple(n for n, v in sub.items() if v <= 1e-9)
        failing = bad or ("coupling",)
    return LmiResult(
        solver=name,
        status=status,
        epsilon=eps,
        c1=c1,
        c2=c2,
        lambda_min_q_solver=t,
        point=point,
        agrees=bool(agrees),
        feasible=feasible,
        margin_q=lam_q,
        margin_p=lam_p - eps,
        subsystem_best=sub,
        failing=failing,
    )


@dataclass(frozen=True)
class GammaOptimum:
    """The (c1, c2) that minimise γ (36) at a given θ.

    Attributes:
        feasible: some (c1, c2) give P ≻ 0 and Q ≻ 0.
        c1: minimiser c1 (kg/s), or None when infeasible.
        c2: minimiser c2 (kg·m²/s), or None.
        theta: θ used.
        gamma: minimal γ per unit ‖v‖ at θ, or None.
        gamma_theta_to_1: the infimum over θ ∈ (0, 1) as well: γ·θ (γ ∝ 1/θ, see
            :func:`minimise_gamma`), or None.
        point: the conditions at the minimiser, or None.
        evaluations: number of (c1, c2) at which γ was evaluated.
        method: a one-line description of the scheme.
    """

    feasible: bool
    c1: float | None
    c2: float | None
    theta: float
    gamma: float | None
    gamma_theta_to_1: float | None
    point: IssPoint | None
    evaluations: int
    method: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            "feasible": self.feasible,
            "c1": self.c1,
            "c2": self.c2,
            "theta": self.theta,
            "gamma": finite_or_none(self.gamma),
            "gamma_theta_to_1": finite_or_none(self.gamma_theta_to_1),
            "evaluations": self.evaluations,
            "method": self.method,
            "point": self.point.to_dict() if self.point is not None else None,
        }

    @classmethod
    def _from_record(cls, rec: Record, convention: str, q_form: str) -> GammaOptimum:
        """The inverse of :meth:`to_dict`."""
        point = rec.optional_sub("point")
        return cls(
            feasible=rec.flag("feasible"),
            c1=rec.optional_number("c1"),
            c2=rec.optional_number("c2"),
            theta=rec.number("theta"),
            gamma=rec.optional_number("gamma"),
            gamma_theta_to_1=rec.optional_number("gamma_theta_to_1"),
            point=None if point is None else IssPoint._from_record(point, convention, q_form),
            evaluations=rec.integer("evaluations"),
            method=rec.text("method"),
        )


def _gamma_batch(aff: _Affine, c1: FloatArray, c2: FloatArray) -> FloatArray:
    """θ·γ at many (c1, c2) (shape of c1); +inf where P or Q is not ≻ 0."""
    c1 = np.asarray(c1, dtype=float)
    c2 = np.asarray(c2, dtype=float)
    shape = c1.shape
    a = c1.reshape(-1, 1, 1)
    b = c2.reshape(-1, 1, 1)

    def at(parts: tuple[FloatArray, FloatArray, FloatArray]) -> FloatArray:
        out: FloatArray = parts[0][None] + a * parts[1][None] + b * parts[2][None]
        return out

    P, Q, N = at(aff.P), at(aff.Q), at(aff.N)
    ep = np.linalg.eigvalsh(P)
    eq = np.linalg.eigvalsh(Q)
    sn = np.linalg.svd(N, compute_uv=False)[:, 0]
    tol_p = 1e-12 * np.maximum(1.0, np.max(np.abs(P), axis=(1, 2)))
    tol_q = 1e-12 * np.maximum(1.0, np.max(np.abs(Q), axis=(1, 2)))
    ok = (ep[:, 0] > tol_p) & (eq[:, 0] > tol_q)
    g = np.full(ok.shape, np.inf)
    g[ok] = sn[ok] / eq[ok, 0] * np.sqrt(ep[ok, -1] / ep[ok, 0])
    return g.reshape(shape)


def _zoom(
    aff: _Affine, z: tuple[float, float], g_best: float, log_step: float, zoom: int, rounds: int
) -> tuple[tuple[float, float], int]:
    """Refine the best (log c1, log c2) = ``z`` (θ·γ = ``g_best``) ``rounds`` times on a
    zoom×zoom log grid of ±1.5 current steps around it; returns it and the evaluations."""
    z1, z2 = z
    evaluations = 0
    offsets = np.linspace(-1.5, 1.5, zoom)
    for _ in range(rounds):
        o1 = offsets * log_step if aff.has_position else np.zeros(1)
        a, b = np.meshgrid(z1 + o1, z2 + offsets * log_step, indexing="ij")
        c1s = np.exp(a.ravel()) if aff.has_position else np.zeros(a.size)
        c2s = np.exp(b.ravel())
        v = _gamma_batch(aff, c1s, c2s)
        evaluations += int(v.size)
        k = int(np.argmin(v))
        if float(v[k]) < g_best:
            g_best = float(v[k])
            z1 = float(a.ravel()[k]) if aff.has_position else 0.0
            z2 = float(b.ravel()[k])
        log_step *= 3.0 / (zoom - 1)
    return (z1, z2), evaluations


def minimise_gamma(
    gains: Gains,
    theta: float = 0.5,
    *,
    state: str = "auto",
    q_form: str = "paper",
    grid: int = 61,
    anchors: Sequence[tuple[float, float]] = (),
    zoom: int = 15,
    rounds: int = 4,
) -> GammaOptimum:
    """The (c1, c2) that minimise the ISS gain γ of (36) at θ.

    γ = ‖N‖₂ / (θ λmin(Q)) · √(λmax(P)/λmin(P)) depends on θ only through the factor 1/θ, so
    for any (c1, c2) the best θ is the largest one accepted; θ is therefore a user choice (it
    trades the size of the bound against the decay rate (1 − θ) yᵀQy of (35)) and
    ``gamma_theta_to_1`` gives the infimum over θ. Over (c1, c2), λmin(Q) is concave and
    λmin(P) concave, but ‖N‖₂ and λmax(P) enter as products, so γ is not quasi-convex and
    bisection on γ with an LMI feasibility test is not exact. The scheme used instead is
    deterministic and global on the box where P ≻ 0 and Q ≻ 0 are possible:

    1. The box 0 < c1 < min(√(λmin K1 · 𝓜_v), λmin D1), 0 < c2 < min(√(c_v λmin 𝓘_v), 2 λmin D2)
       contains every (c1, c2) with P ≻ 0 and Q ≻ 0 (from the 2×2 blocks of P and the diagonal
       of Q). γ is evaluated exactly (numpy eigenvalues) on a ``grid``×``grid`` grid spaced
       logarithmically from 1e-6 to 1 times the box (ten points per decade for 61), plus the
       ``anchors`` (e.g. the hand-picked and the λmin(Q)-optimal c).
    2. The best point is refined ``rounds`` times on a ``zoom``×``zoom`` log grid spanning
       ±1.5 steps of the previous grid around it (each round shrinks the step by
       3/(zoom − 1), so 4 rounds of 15 resolve c to about 1e-4 relative); points outside the
       feasible set count as +∞. Everything is vectorised over the grid points.
    """
    check_theta(theta)
    conv = resolve_convention(gains, state)
    aff = _affine(gains, conv, q_form)
    s1, s2 = aff.c_max
    frac = np.logspace(-6.0, 0.0, grid)[:-1] * (1 - 1e-9)
    frac = np.append(frac, 1 - 1e-6)
    if aff.has_position:
        g1, g2 = np.meshgrid(s1 * frac, s2 * frac, indexing="ij")
    else:
        g1, g2 = np.zeros_like(frac), s2 * frac
    cand1 = np.append(g1.ravel(), [a[0] for a in anchors])
    cand2 = np.append(g2.ravel(), [a[1] for a in anchors])
    if not aff.has_position:
        cand1 = np.zeros_like(cand1)
    vals = _gamma_batch(aff, cand1, cand2)
    evaluations = int(vals.size)
    method = (f"{grid}x{grid if aff.has_position else 1} log grid over the a-priori box plus "
              f"{len(anchors)} anchor(s), then {rounds} zoomed {zoom}x{zoom} log grids")
    best = int(np.argmin(vals))
    if not math.isfinite(float(vals[best])):
        return GammaOptimum(False, None, None, theta, None, None, None, evaluations, method)
    z0 = (math.log(cand1[best]) if aff.has_position else 0.0, math.log(cand2[best]))
    (z1, z2), more = _zoom(aff, z0, float(vals[best]), math.log(frac[1] / frac[0]), zoom, rounds)
    evaluations += more
    c1o = math.exp(z1) if aff.has_position else 0.0
    c2o = math.exp(z2)
    point = evaluate_point(gains, c1o, c2o, theta, state=conv, q_form=q_form)
    g = point.gamma
    return GammaOptimum(
        feasible=True,
        c1=c1o,
        c2=c2o,
        theta=theta,
        gamma=g,
        gamma_theta_to_1=None if g is None else g * theta,
        point=point,
        evaluations=evaluations,
        method=method,
    )
