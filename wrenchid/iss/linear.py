"""Linear-system analysis of the nominal error dynamics (19)-(20).

:func:`error_dynamics` builds the state-space model ż = Az + Bτ_e, y = Cz from the gains;
:func:`linear_analysis` gives its eigenvalues and Hurwitz test, a Lyapunov LMI certificate
(:func:`lyapunov_lmi`) and the L2 gain from the external wrench τ_e to the tracking error by the
bounded-real lemma (:func:`l2_gain_lmi`), checked against a frequency sweep of σmax(G(jω))
(:func:`hinf_norm_sweep`); :func:`minimal_balanced_realization` keeps those LMIs well scaled.
The tools other than :func:`error_dynamics` work on any stable (A, B, C).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import matrix_balance, solve_continuous_lyapunov
from scipy.optimize import minimize_scalar

from wrenchid.iss._linalg import FloatArray, finite_or_none, sym_eigvals
from wrenchid.iss._record import Record
from wrenchid.iss.gains import Gains
from wrenchid.iss.matrices import axis_names, resolve_convention
from wrenchid.iss.sdp import SOLVED, cvxpy_module, resolve_solver, solve

__all__ = [
    "ErrorDynamics",
    "L2GainResult",
    "LinearAnalysis",
    "LyapunovResult",
    "error_dynamics",
    "hinf_norm_sweep",
    "l2_gain_lmi",
    "linear_analysis",
    "lyapunov_lmi",
    "minimal_balanced_realization",
]


@dataclass(frozen=True)
class ErrorDynamics:
    """The nominal linear error dynamics ż = Az + Bτ_e, y = Cz of :func:`error_dynamics`.

    Attributes:
        A: (n, n) state matrix of (20).
        B: (n, 6) input matrix; columns (f_e (N), m_e (N·m)).
        C: (p + 3, n) output matrix; rows (r̃_s (m), φ̃ (rad)).
        state_labels: names of the n states.
        translation_states: indices of the translational states (r̃_s, ṙ̃, ξ_f).
        rotation_states: indices of the rotational states (φ̃, ω̃, ξ_m).
        n_position_outputs: p, the number of stiff position outputs (the first rows of C).
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    state_labels: tuple[str, ...]
    translation_states: NDArray[np.intp]
    rotation_states: NDArray[np.intp]
    n_position_outputs: int

    def translation(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(A, B, C) of the translational subsystem alone: f_e (N) to r̃_s (m)."""
        i = self.translation_states
        p = self.n_position_outputs
        return self.A[np.ix_(i, i)], self.B[i, 0:3], self.C[:p][:, i]

    def rotation(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(A, B, C) of the rotational subsystem alone: m_e (N·m) to φ̃ (rad)."""
        i = self.rotation_states
        p = self.n_position_outputs
        return self.A[np.ix_(i, i)], self.B[i, 3:6], self.C[p:][:, i]


def error_dynamics(gains: Gains, state: str = "auto") -> ErrorDynamics:
    """The linear error dynamics of (18)-(20) with the external wrench τ_e as input.

    States ``z = [x̃, ṽ, ξ]`` in the order of (19): x̃ = (the stiff positions r̃_s (m), the
    small-angle attitude error φ̃ (rad)), ṽ = (ṙ̃, ω̃), and ξ = τ̃_e − τ_e = −τ̂_e. In these
    coordinates the state matrix is exactly A of (20),

        A = [[0, T, 0], [−M_v⁻¹K_v, −M_v⁻¹D_v, M⁻¹ − M_v⁻¹], [0, 0, −K_I]],

    and τ_e enters through B = [0; M⁻¹; −K_I] instead of the derivative τ̇_e of (21), so the
    transfer from τ_e to the tracking error y = x̃ is a proper state-space system (A, B, C).
    M = blockdiag(𝓜 I, 𝓘), M_v = blockdiag(𝓜_v I, 𝓘_v), D_v = blockdiag(D1, D2),
    K_I = blockdiag(K_I,f, K_I,m). The attitude error is the rotation vector φ̃ with φ̃̇ = ω̃
    (T = I, det T = 1 as in the paper); the controller's c_v ẽ = c_v η̃ε̃ linearises to
    (c_v/2) φ̃, so K_v = blockdiag(K1 on the stiff axes, (c_v/2) I). Position axes without
    stiffness are left out (their error is a free integrator), as in the Appendix, unless the
    ``full`` convention is asked for. The control-force error f̃ of the under-actuated
    cascade (24) is not part of (20) and is not modelled here.

    Translation and rotation are decoupled in (20); :class:`ErrorDynamics` gives each
    subsystem on its own as well.
    """
    conv = resolve_convention(gains, state)
    basis, _ = gains.stiff_axes()
    if conv == "full":
        basis = np.eye(3)
        k1s = gains.K1
    else:
        k1s = basis.T @ gains.K1 @ basis
    p = basis.shape[1]
    at, bt, ct = _translation(gains, basis, k1s)
    ar, br, cr = _rotation(gains)
    # assemble in the order of (19): [x̃ = (r̃_s, φ̃), ṽ = (ṙ̃, ω̃), ξ = (ξ_f, ξ_m)]
    n = p + 15
    idx_t = {"x": list(range(p)), "v": list(range(p, p + 3)), "xi": list(range(p + 3, p + 6))}
    idx_r = {"x": [0, 1, 2], "v": [3, 4, 5], "xi": [6, 7, 8]}
    pos: list[tuple[str, int]] = []
    for part in ("x", "v", "xi"):
        pos += [("t", i) for i in idx_t[part]] + [("r", i) for i in idx_r[part]]
    perm_t = [k for k, (s, _) in enumerate(pos) if s == "t"]
    perm_r = [k for k, (s, _) in enumerate(pos) if s == "r"]
    src_t = [i for s, i in pos if s == "t"]
    src_r = [i for s, i in pos if s == "r"]
    A = np.zeros((n, n))
    A[np.ix_(perm_t, perm_t)] = at[np.ix_(src_t, src_t)]
    A[np.ix_(perm_r, perm_r)] = ar[np.ix_(src_r, src_r)]
    B = np.zeros((n, 6))
    B[perm_t, :3] = bt[src_t]
    B[perm_r, 3:] = br[src_r]
    C = np.zeros((p + 3, n))
    C[:p, perm_t] = ct[:, src_t]
    C[p:, perm_r] = cr[:, src_r]
    names = axis_names(basis) if conv != "full" else ["x", "y", "z"]
    labels = (
        [f"r_{a}" for a in names] + ["phi_x", "phi_y", "phi_z"]
        + ["dr_x", "dr_y", "dr_z", "w_x", "w_y", "w_z"]
        + ["xi_fx", "xi_fy", "xi_fz", "xi_mx", "xi_my", "xi_mz"]
    )
    return ErrorDynamics(
        A=A,
        B=B,
        C=C,
        state_labels=tuple(labels),
        translation_states=np.asarray(perm_t, dtype=np.intp),
        rotation_states=np.asarray(perm_r, dtype=np.intp),
        n_position_outputs=p,
    )


def _translation(
    gains: Gains, basis: FloatArray, k1s: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A, B, C) of the translation, states [r̃_s (p), ṙ̃ (3), ξ_f (3)], f_e to r̃_s."""
    p = basis.shape[1]
    mv, m = gains.virtual_mass, gains.mass
    at = np.zeros((p + 6, p + 6))
    at[:p, p : p + 3] = basis.T
    at[p : p + 3, :p] = -(basis @ k1s) / mv
    at[p : p + 3, p : p + 3] = -gains.D1 / mv
    at[p : p + 3, p + 3 :] = (1.0 / m - 1.0 / mv) * np.eye(3)
    at[p + 3 :, p + 3 :] = -gains.K_I_f
    bt = np.zeros((p + 6, 3))
    bt[p : p + 3] = np.eye(3) / m
    bt[p + 3 :] = -gains.K_I_f
    ct = np.zeros((p, p + 6))
    ct[:, :p] = np.eye(p)
    return at, bt, ct


def _rotation(gains: Gains) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A, B, C) of the rotation, states [φ̃ (3), ω̃ (3), ξ_m (3)], m_e to φ̃."""
    iv_inv = np.linalg.inv(gains.virtual_inertia)
    i_inv = np.linalg.inv(gains.inertia)
    ar = np.zeros((9, 9))
    ar[:3, 3:6] = np.eye(3)
    ar[3:6, :3] = -iv_inv * (0.5 * gains.c_v)
    ar[3:6, 3:6] = -iv_inv @ gains.D2
    ar[3:6, 6:] = i_inv - iv_inv
    ar[6:, 6:] = -gains.K_I_m
    br = np.zeros((9, 3))
    br[3:6] = i_inv
    br[6:] = -gains.K_I_m
    cr = np.zeros((3, 9))
    cr[:, :3] = np.eye(3)
    return ar, br, cr


@dataclass(frozen=True)
class LyapunovResult:
    """``min trace X  s.t.  AᵀX + XA ⪯ −I, X ⪰ 0`` (feasible iff A is Hurwitz).

    Its minimiser is the solution of the Lyapunov equation AᵀX + XA = −I (any feasible X
    exceeds it in the semidefinite order), which gives a closed-form check.

    Attributes:
        solver: cvxpy solver.
        status: cvxpy status.
        feasible: a certificate X ≻ 0 with AᵀX + XA ≺ 0 was found and checked with numpy.
        X: (n, n) the certificate in the coordinates of the A given, or None.
        balancing: (n,) the diagonal state scaling T used for conditioning (X was computed for
            T⁻¹AT and mapped back: X = T⁻ᵀ X_b T⁻¹).
        max_eig_residual: numpy λmax(AᵀX + XA) (< 0 certifies stability).
        eig_x: (min, max) eigenvalues of X.
    """

    solver: str
    status: str
    feasible: bool
    X: FloatArray | None
    balancing: FloatArray
    max_eig_residual: float | None
    eig_x: tuple[float, float] | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            "solver": self.solver,
            "status": self.status,
            "feasible": self.feasible,
            "X": None if self.X is None else self.X.tolist(),
            "balancing": self.balancing.tolist(),
            "max_eig_residual": self.max_eig_residual,
            "eig_X": None if self.eig_x is None else list(self.eig_x),
        }

    @classmethod
    def _from_record(cls, rec: Record) -> LyapunovResult:
        """The inverse of :meth:`to_dict`."""
        eig_x = rec.optional_array("eig_X", 1)
        if eig_x is not None and eig_x.shape != (2,):
            raise rec.fail("eig_X", "[min, max]", rec.value("eig_X"))
        return cls(
            solver=rec.text("solver"),
            status=rec.text("status"),
            feasible=rec.flag("feasible"),
            X=rec.optional_array("X", 2),
            balancing=rec.array("balancing", 1),
            max_eig_residual=rec.optional_number("max_eig_residual"),
            eig_x=None if eig_x is None else (float(eig_x[0]), float(eig_x[1])),
        )


def _balance(A: FloatArray, balance: bool) -> tuple[FloatArray, FloatArray]:
    if not balance:
        return A, np.ones(A.shape[0])
    ab, t = matrix_balance(A, permute=False, separate=True)
    scale = np.asarray(t[0], dtype=float)
    return np.asarray(ab, dtype=float), scale


def lyapunov_lmi(
    A: ArrayLike, solver: str | None = None, *, balance: bool = True
) -> LyapunovResult:
    """Solve the Lyapunov LMI for A (see :class:`LyapunovResult`) with cvxpy.

    With ``balance`` the LMI is posed for T⁻¹AT, T the diagonal scaling of
    scipy.linalg.matrix_balance, which evens out entries spanning many decades.
    """
    cp = cvxpy_module()

    name = resolve_solver(solver)
    a = np.asarray(A, dtype=float)
    n = a.shape[0]
    ab, scale = _balance(a, balance)
    X = cp.Variable((n, n), symmetric=True)
    prob = cp.Problem(cp.Minimize(cp.trace(X)), [ab.T @ X + X @ ab << -np.eye(n), X >> 0])
    status = solve(prob, name)
    if status not in SOLVED or X.value is None:
        return LyapunovResult(name, status, False, None, scale, None, None)
    xb = 0.5 * (X.value + X.value.T)
    tinv = np.diag(1.0 / scale)
    x = tinv @ xb @ tinv
    x = 0.5 * (x + x.T)
    resid = float(sym_eigvals(a.T @ x + x @ a)[-1])
    ex = sym_eigvals(x)
    ok = bool(resid < 0 and ex[0] > 0)
    return LyapunovResult(name, status, ok, x, scale, resid, (float(ex[0]), float(ex[-1])))


@dataclass(frozen=True)
class L2GainResult:
    """The L2 (H∞) gain of (A, B, C) by the bounded-real lemma, with a frequency-sweep check.

    The LMI is ``min γ  s.t.  X ⪰ 0, [[AᵀX + XA, XB, Cᵀ], [BᵀX, −γI, 0], [C, 0, −γI]] ⪯ 0``.

    Attributes:
        solver: cvxpy solver.
        status: cvxpy status.
        gain: the LMI's γ (output units per input unit), or None.
        gain_sweep: max over ω of σmax(C(jωI − A)⁻¹B) by a frequency sweep (independent).
        peak_frequency: ω (rad/s) of the sweep's peak (0 for a DC peak).
        agrees: the two agree to 1e-4 relative.
    """

    solver: str
    status: str
    gain: float | None
    gain_sweep: float
    peak_frequency: float
    agrees: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            "solver": self.solver,
            "status": self.status,
            "gain": finite_or_none(self.gain),
            "gain_sweep": finite_or_none(self.gain_sweep),
            "peak_frequency": self.peak_frequency,
            "agrees": self.agrees,
        }

    @classmethod
    def _from_record(cls, rec: Record) -> L2GainResult:
        """The inverse of :meth:`to_dict` (a null ``gain_sweep`` is +inf: A not Hurwitz)."""
        return cls(
            solver=rec.text("solver"),
            status=rec.text("status"),
            gain=rec.optional_number("gain"),
            gain_sweep=rec.number("gain_sweep", null=math.inf),
            peak_frequency=rec.number("peak_frequency", null=math.nan),
            agrees=rec.flag("agrees"),
        )


def _sigma_max(A: FloatArray, B: FloatArray, C: FloatArray, w: float) -> float:
    n = A.shape[0]
    g = C @ np.linalg.solve(1j * w * np.eye(n) - A, B.astype(complex))
    return float(np.linalg.svd(g, compute_uv=False)[0])


def hinf_norm_sweep(
    A: ArrayLike, B: ArrayLike, C: ArrayLike, points: int = 400
) -> tuple[float, float]:
    """H∞ norm of a stable (A, B, C) by a frequency sweep of σmax(G(jω)); returns (norm, ω_peak).

    The sweep covers 1e-3 to 1e3 times the range of |eig(A)| logarithmically, includes ω = 0,
    and refines the best sample with a bounded scalar search between its neighbours. Returns
    (inf, nan) when A is not Hurwitz.
    """
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float)
    c = np.asarray(C, dtype=float)
    ev = np.linalg.eigvals(a)
    if np.max(ev.real) >= 0:
        return math.inf, math.nan
    mags = np.abs(ev)
    lo = max(float(np.min(mags)), 1e-12) * 1e-3
    hi = float(np.max(mags)) * 1e3
    ws = np.concatenate([[0.0], np.logspace(math.log10(lo), math.log10(hi), points),
                         np.abs(ev.imag[ev.imag > 0])])
    ws = np.unique(ws)
    vals = np.array([_sigma_max(a, b, c, float(w)) for w in ws])
    k = int(np.argmax(vals))
    best, w_best = float(vals[k]), float(ws[k])
    if 0 < k < len(ws) - 1:
        res = minimize_scalar(lambda w: -_sigma_max(a, b, c, float(w)),
                              bounds=(float(ws[k - 1]), float(ws[k + 1])), method="bounded",
                              options={"xatol": 1e-10 * max(1.0, float(ws[k + 1]))})
        if -float(res.fun) > best:
            best, w_best = -float(res.fun), float(res.x)
    return best, w_best


def minimal_balanced_realization(
    A: ArrayLike, B: ArrayLike, C: ArrayLike, rel_tol: float = 1e-10
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """A balanced minimal realization of a stable (A, B, C) (square-root balanced truncation).

    States whose Hankel singular value is below ``rel_tol`` times the largest (uncontrollable
    or unobservable ones, such as the estimator states when 𝓜_v = 𝓜) are removed; the H∞ norm
    changes by at most twice the sum of the removed values. In the result both Gramians equal
    diag(hsv), which keeps LMIs on it well scaled.

    Returns:
        (A_r, B_r, C_r, hsv) with hsv the (n,) Hankel singular values of the full system.
    """
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float)
    c = np.asarray(C, dtype=float)
    a_b, scale = _balance(a, True)
    b_b = b / scale[:, None]
    c_b = c * scale[None, :]
    wc = solve_continuous_lyapunov(a_b, -b_b @ b_b.T)
    wo = solve_continuous_lyapunov(a_b.T, -c_b.T @ c_b)

    def sqrt_factor(w: FloatArray) -> FloatArray:
        vals, vecs = np.linalg.eigh(0.5 * (w + w.T))
        out: FloatArray = vecs * np.sqrt(np.clip(vals, 0.0, None))[None, :]
        return out

    lc, lo = sqrt_factor(wc), sqrt_factor(wo)
    u, hsv, vt = np.linalg.svd(lo.T @ lc)
    keep = hsv > rel_tol * hsv[0] if hsv[0] > 0 else np.zeros_like(hsv, dtype=bool)
    r = int(np.count_nonzero(keep))
    s_inv = 1.0 / np.sqrt(hsv[:r])
    t_right = lc @ vt[:r].T * s_inv[None, :]
    t_left = (s_inv[:, None] * u[:, :r].T) @ lo.T
    return t_left @ a_b @ t_right, t_left @ b_b, c_b @ t_right, np.asarray(hsv, dtype=float)


def l2_gain_lmi(
    A: ArrayLike, B: ArrayLike, C: ArrayLike, solver: str | None = None, *, reduce: bool = True
) -> L2GainResult:
    """The L2 gain of (A, B, C) by the bounded-real lemma (see :class:`L2GainResult`).

    For conditioning, the LMI is posed on the balanced minimal realization
    (:func:`minimal_balanced_realization`) divided by the largest Hankel singular value; γ is
    scaled back. The frequency sweep is done on the (A, B, C) given, so it checks the
    reduction as well.
    """
    cp = cvxpy_module()

    name = resolve_solver(solver)
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float)
    c = np.asarray(C, dtype=float)
    sweep, w_peak = hinf_norm_sweep(a, b, c)
    if not math.isfinite(sweep):
        return L2GainResult(name, "not_hurwitz", None, sweep, w_peak, False)
    if reduce:
        ab, bb, cb, hsv = minimal_balanced_realization(a, b, c)
        g0 = float(hsv[0]) if hsv[0] > 0 else 1.0
    else:
        ab, bb, cb, g0 = a, b, c, 1.0
    if ab.shape[0] == 0:
        return L2GainResult(name, "optimal", 0.0, sweep, w_peak, sweep <= 1e-12)
    cb = cb / g0
    n, m, p = ab.shape[0], bb.shape[1], cb.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    lmi = cp.bmat([
        [ab.T @ X + X @ ab, X @ bb, cb.T],
        [bb.T @ X, -g * np.eye(m), np.zeros((m, p))],
        [cb, np.zeros((p, m)), -g * np.eye(p)],
    ])
    prob = cp.Problem(cp.Minimize(g), [0.5 * (lmi + lmi.T) << 0, X >> 0])
    status = solve(prob, name)
    if status not in SOLVED or g.value is None:
        return L2GainResult(name, status, None, sweep, w_peak, False)
    gain = float(g.value) * g0
    agrees = abs(gain - sweep) <= 1e-4 * sweep
    return L2GainResult(name, status, gain, sweep, w_peak, bool(agrees))


@dataclass(frozen=True)
class LinearAnalysis:
    """The nominal linear error dynamics (19)-(20) of :func:`error_dynamics`.

    Attributes:
        A: (n, n) state matrix of (20).
        B: (n, 6) input matrix for τ_e = (f_e, m_e).
        C: (n_out, n) output matrix for the tracking error (r̃_s in m, φ̃ in rad).
        state_labels: names of the n states.
        eigenvalues: (n,) complex eigenvalues of A.
        hurwitz: all eigenvalues in the open left half-plane.
        spectral_abscissa: max Re λ(A) (1/s).
        lyapunov: the Lyapunov LMI.
        l2_gain: L2 gain from τ_e to the whole tracking error (mixed units): the larger of
            the two below, which is the optimum of the whole system's bounded-real LMI since
            the subsystems are decoupled; its ``gain_sweep`` sweeps the whole 6-input system.
        l2_gain_translation: from f_e (N) to r̃_s (m): m/N, or None without stiff axes.
        l2_gain_rotation: from m_e (N·m) to φ̃ (rad): rad/(N·m).
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    state_labels: tuple[str, ...]
    eigenvalues: NDArray[np.complex128]
    hurwitz: bool
    spectral_abscissa: float
    lyapunov: LyapunovResult
    l2_gain: L2GainResult
    l2_gain_translation: L2GainResult | None
    l2_gain_rotation: L2GainResult

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (eigenvalues as [re, im] pairs)."""
        return {
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "state_labels": list(self.state_labels),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in self.eigenvalues],
            "hurwitz": self.hurwitz,
            "spectral_abscissa": self.spectral_abscissa,
            "lyapunov": self.lyapunov.to_dict(),
            "l2_gain": self.l2_gain.to_dict(),
            "l2_gain_translation": None if self.l2_gain_translation is None
            else self.l2_gain_translation.to_dict(),
            "l2_gain_rotation": self.l2_gain_rotation.to_dict(),
        }

    @classmethod
    def _from_record(cls, rec: Record) -> LinearAnalysis:
        """The inverse of :meth:`to_dict`."""
        trans = rec.optional_sub("l2_gain_translation")
        return cls(
            A=rec.array("A", 2),
            B=rec.array("B", 2),
            C=rec.array("C", 2),
            state_labels=rec.texts("state_labels"),
            eigenvalues=rec.complex_array("eigenvalues"),
            hurwitz=rec.flag("hurwitz"),
            spectral_abscissa=rec.number("spectral_abscissa"),
            lyapunov=LyapunovResult._from_record(rec.sub("lyapunov")),
            l2_gain=L2GainResult._from_record(rec.sub("l2_gain")),
            l2_gain_translation=None if trans is None else L2GainResult._from_record(trans),
            l2_gain_rotation=L2GainResult._from_record(rec.sub("l2_gain_rotation")),
        )


def linear_analysis(
    gains: Gains, *, state: str = "auto", solver: str | None = None
) -> LinearAnalysis:
    """Hurwitz test, Lyapunov LMI and L2 gains of the linear error dynamics (19)-(20)."""
    dyn = error_dynamics(gains, state)
    A, B, C = dyn.A, dyn.B, dyn.C
    ev = np.linalg.eigvals(A)
    lyap = lyapunov_lmi(A, solver)
    trans = l2_gain_lmi(*dyn.translation(), solver) if dyn.n_position_outputs > 0 else None
    rot = l2_gain_lmi(*dyn.rotation(), solver)
    # translation and rotation are decoupled, so the bounded-real LMI of the whole system
    # splits into the two (X block-diagonal) and its optimum is the larger of theirs; the
    # frequency sweep is done on the whole 6-input system as an independent check
    parts = [r for r in (trans, rot) if r is not None]
    sweep, w_peak = hinf_norm_sweep(A, B, C)
    gains_ = [r.gain for r in parts]
    if all(v is not None for v in gains_):
        top = max(parts, key=lambda r: float(r.gain))  # type: ignore[arg-type]
        g_whole: float | None = top.gain
        status = top.status
    else:
        g_whole, status = None, next(r.status for r in parts if r.gain is None)
    whole = L2GainResult(
        solver=rot.solver,
        status=status,
        gain=g_whole,
        gain_sweep=sweep,
        peak_frequency=w_peak,
        agrees=bool(g_whole is not None and math.isfinite(sweep)
                    and abs(g_whole - sweep) <= 1e-4 * sweep),
    )
    return LinearAnalysis(
        A=A,
        B=B,
        C=C,
        state_labels=dyn.state_labels,
        eigenvalues=np.asarray(ev, dtype=complex),
        hurwitz=bool(np.max(ev.real) < 0),
        spectral_abscissa=float(np.max(ev.real)),
        lyapunov=lyap,
        l2_gain=whole,
        l2_gain_translation=trans,
        l2_gain_rotation=rot,
    )
