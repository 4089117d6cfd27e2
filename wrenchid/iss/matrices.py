"""The paper's matrices: P (28), N (31), Q (32), and the conditions of Proposition 3 at a point.

:func:`iss_matrices` builds P, N and Q exactly as printed, with the state
``x = [r̃, ṙ̃, f̃_e, ẽ, ω̃, m̃_e]`` and the inputs ``v = [‖f_e‖, ‖ḟ_e‖, ‖m_e‖, ‖ṁ_e‖]`` of
Proposition 3; :func:`evaluate_point` gives their eigenvalues, the ISS gain γ (36) and region
ρ (35) at given c1, c2, θ, and names the failing blocks of Remark 2. Where the paper's text is
ambiguous the choice made is stated in the docstring of the function that makes it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np

from wrenchid.errors import ConfigError
from wrenchid.iss._linalg import FloatArray, finite_or_none, pd_tol, sym_eigvals
from wrenchid.iss._record import Record
from wrenchid.iss.gains import Gains

__all__ = [
    "V_LABELS",
    "Y_LABELS",
    "IssMatrices",
    "IssPoint",
    "KimBlock",
    "QForm",
    "StateConvention",
    "axis_names",
    "check_theta",
    "conservative_form",
    "evaluate_point",
    "iss_matrices",
    "resolve_convention",
]

StateConvention = Literal["auto", "full", "appendix", "appendix-printed"]
"""Which state the Lyapunov function of (27) runs over.

- ``full``: the 3×3 blocks of (28): ``x = [r̃, ṙ̃, f̃_e, ẽ, ω̃, m̃_e] ∈ R¹⁸``; needs K1 ≻ 0.
- ``appendix``: the Appendix's text: position axes without stiffness (null space of K1) are
  omitted, all three velocities are kept (16 states for K1 = diag(0, 0, 2)).
- ``appendix-printed``: position *and* velocity of the axes without stiffness are omitted
  (14 states for K1 = diag(0, 0, 2)); this is the state whose eigenvalue count matches the
  printed eig(P) list of the Appendix.
- ``auto``: ``full`` when K1 ≻ 0, else ``appendix``.
"""

QForm = Literal["paper", "conservative"]
"""Which Q: ``paper`` is (32) as printed. ``conservative`` keeps its diagonal and replaces every
off-diagonal entry q_ij by −|q_ij|. Because y holds norms (y ≥ 0), the cross terms of V̇ can only be
bounded by −|coefficient|·y_i·y_j, so the conservative form is the one whose positive definiteness
implies V̇ < 0 for every sign of the cross terms; (32) prints some of them with the sign they have
before the bound is taken. Its λmin is never larger than that of (32)."""

KimBlock = Literal["inverse", "printed"]
"""Which block ends P: ``inverse`` is K_I,m⁻¹ as (28) says, ``printed`` the K_I,m of (45)."""

Y_LABELS: tuple[str, ...] = ("|r~|", "|dr~|", "|f~e|", "|eps~|", "|w~|", "|m~e|")
V_LABELS: tuple[str, ...] = ("|f_e|", "|df_e|", "|m_e|", "|dm_e|")
"""The norms in y (rows of Q and N) and in v (columns of N), as in Proposition 3."""


@dataclass(frozen=True)
class IssMatrices:
    """P, N and Q at one (c1, c2).

    Attributes:
        P: (n, n) Lyapunov matrix of (28) over the state named by ``state_labels``.
        N: (k, 4) input coupling of (31); rows ``y_labels``, columns ``v_labels``.
        Q: (k, k) dissipation matrix of (32) (or its conservative form), rows ``y_labels``.
        state_labels: names of the n states of x (``r_z``, ``dr_x``, ``fe_y``, ``e_x``, ``w_z``,
            ``me_y``, ...).
        y_labels: names of the k norms in y (k = 6, or 5 when no position axis is stiff).
        v_labels: names of the 4 input norms in v.
        convention: the state convention used (never ``auto``).
        q_form: ``paper`` or ``conservative``.
    """

    P: FloatArray
    N: FloatArray
    Q: FloatArray
    state_labels: tuple[str, ...]
    y_labels: tuple[str, ...]
    v_labels: tuple[str, ...]
    convention: str
    q_form: str

    @property
    def q_position(self) -> FloatArray:
        """Q_p of Remark 2: the rows of ‖r̃‖, ‖ṙ̃‖, ‖f̃_e‖."""
        k = self.Q.shape[0] - 3
        return self.Q[:k, :k]

    @property
    def q_attitude(self) -> FloatArray:
        """Q_a of Remark 2: the rows of ‖ε̃‖, ‖ω̃‖, ‖m̃_e‖."""
        return self.Q[-3:, -3:]


def resolve_convention(gains: Gains, state: str) -> str:
    """The concrete state convention for ``state`` (``auto`` resolved); raises ConfigError."""
    if state not in get_args(StateConvention):
        raise ConfigError(
            f"`state`: expected a state convention, one of "
            f"{', '.join(get_args(StateConvention))}, got {state!r}", param="state"
        )
    basis, _ = gains.stiff_axes()
    p = basis.shape[1]
    if state == "auto":
        return "full" if p == 3 else "appendix"
    if state == "full" and p < 3:
        raise ConfigError(
            f"{gains.source or '<gains>'}: K1: the full state of (28) needs K1 ≻ 0, got "
            f"{3 - p} position axes without stiffness (use the appendix convention)"
        )
    if state == "appendix-printed" and p == 0:
        raise ConfigError(
            f"{gains.source or '<gains>'}: K1: the appendix-printed convention needs at least "
            "one stiff position axis"
        )
    return state


def axis_names(basis: FloatArray) -> list[str]:
    """Names of the columns of a (3, p) stiff-axis basis: ``x``, ``y``, ``z`` for unit vectors,
    else ``s1``, ``s2``, ..."""
    names = []
    for i in range(basis.shape[1]):
        col = basis[:, i]
        j = int(np.argmax(np.abs(col)))
        names.append("xyz"[j] if abs(abs(col[j]) - 1.0) < 1e-12 else f"s{i + 1}")
    return names


def _position_part(
    gains: Gains, c1: float, convention: str
) -> tuple[FloatArray, list[str], float, float]:
    """P's (r̃, ṙ̃) block, its labels, and λmin{K1}, λmin{D1} as used in Q."""
    mv = gains.virtual_mass
    basis, stiff = gains.stiff_axes()
    p = basis.shape[1]
    xyz = ["x", "y", "z"]
    if convention == "full":
        k1 = gains.K1
        block = np.block([[k1, c1 * np.eye(3)], [c1 * np.eye(3), mv * np.eye(3)]])
        labels = [f"r_{a}" for a in xyz] + [f"dr_{a}" for a in xyz]
        return block, labels, float(sym_eigvals(k1)[0]), float(sym_eigvals(gains.D1)[0])
    names = axis_names(basis)
    lam_k = float(np.min(stiff)) if p else 0.0
    if convention == "appendix":
        block = np.zeros((p + 3, p + 3))
        block[:p, :p] = np.diag(stiff)
        block[:p, p:] = c1 * basis.T
        block[p:, :p] = c1 * basis
        block[p:, p:] = mv * np.eye(3)
        labels = [f"r_{a}" for a in names] + [f"dr_{a}" for a in xyz]
        return block, labels, lam_k, float(sym_eigvals(gains.D1)[0])
    # appendix-printed: velocities projected on the stiff axes as well
    block = np.block([[np.diag(stiff), c1 * np.eye(p)], [c1 * np.eye(p), mv * np.eye(p)]])
    labels = [f"r_{a}" for a in names] + [f"dr_{a}" for a in names]
    d1s = basis.T @ gains.D1 @ basis
    return block, labels, lam_k, float(sym_eigvals(d1s)[0])


def _block_diag(*blocks: FloatArray) -> FloatArray:
    n = sum(b.shape[0] for b in blocks)
    out = np.zeros((n, n))
    i = 0
    for b in blocks:
        k = b.shape[0]
        out[i : i + k, i : i + k] = b
        i += k
    return out


def conservative_form(q: FloatArray) -> FloatArray:
    """Q with its diagonal kept and every off-diagonal entry replaced by −|q_ij|."""
    off = q - np.diag(np.diag(q))
    out: FloatArray = np.diag(np.diag(q)) - np.abs(off)
    return out


def iss_matrices(
    gains: Gains,
    c1: float,
    c2: float,
    *,
    state: str = "auto",
    q_form: str = "paper",
    kim_block: str = "inverse",
) -> IssMatrices:
    """P (28), N (31) and Q (32) at (c1, c2), exactly as printed in the paper.

    Q uses c_𝓜 = c1/𝓜_v, c_𝓘 = c2/λmin{𝓘_v}, μ̄ = 𝓜_v/𝓜, λmin{Γ̄} (see :class:`Gains`),
    λmin{K1} over the stiff axes and λmin{D1}, λmin{D2}, λmin{K_I,f}, λmin{K_I,m}. When no
    position axis is stiff the ‖r̃‖ row and column of Q and N are absent and c1 has no effect.

    Args:
        gains: the gains.
        c1: cross-term weight between r̃ and ṙ̃ in (28) (kg/s).
        c2: cross-term weight between ẽ and ω̃ in (28) (kg·m²/s).
        state: the state convention (:data:`StateConvention`).
        q_form: ``paper`` for (32) as printed, ``conservative`` for :data:`QForm`'s sign-safe form.
        kim_block: ``inverse`` puts K_I,m⁻¹ in P's last block as (28) says; ``printed``
            reproduces the Appendix's (45), which prints K_I,m there (:data:`KimBlock`).
    """
    convention = resolve_convention(gains, state)
    if q_form not in get_args(QForm):
        raise ConfigError(f"`q_form`: expected one of {', '.join(get_args(QForm))}, "
                          f"got {q_form!r}", param="q_form")
    if kim_block not in get_args(KimBlock):
        raise ConfigError(f"`kim_block`: expected inverse or printed, got {kim_block!r}",
                          param="kim_block")
    pos_block, pos_labels, lam_k1, lam_d1 = _position_part(gains, c1, convention)
    has_position = any(lab.startswith("r_") for lab in pos_labels)
    kif_inv = np.linalg.inv(gains.K_I_f)
    kim_last = gains.K_I_m if kim_block == "printed" else np.linalg.inv(gains.K_I_m)
    att_block = np.block(
        [[gains.c_v * np.eye(3), c2 * np.eye(3)], [c2 * np.eye(3), gains.virtual_inertia]]
    )
    P = _block_diag(pos_block, 0.5 * (kif_inv + kif_inv.T), att_block,
                    0.5 * (kim_last + kim_last.T))
    xyz = ["x", "y", "z"]
    labels = (
        pos_labels
        + [f"fe_{a}" for a in xyz]
        + [f"e_{a}" for a in xyz]
        + [f"w_{a}" for a in xyz]
        + [f"me_{a}" for a in xyz]
    )
    Q, N = _q_and_n(gains, c1, c2, has_position, lam_k1, lam_d1)
    y_labels = Y_LABELS
    if not has_position:
        Q = Q[1:, 1:]
        N = N[1:]
        y_labels = Y_LABELS[1:]
    if q_form == "conservative":
        Q = conservative_form(Q)
    return IssMatrices(
        P=P,
        N=N,
        Q=Q,
        state_labels=tuple(labels),
        y_labels=y_labels,
        v_labels=V_LABELS,
        convention=convention,
        q_form=q_form,
    )


def _q_and_n(
    gains: Gains, c1: float, c2: float, has_position: bool, lam_k1: float, lam_d1: float
) -> tuple[FloatArray, FloatArray]:
    """Q (32) and N (31) with all six rows of y (the ‖r̃‖ row is dropped by the caller)."""
    mv = gains.virtual_mass
    c_m = c1 / mv if has_position else 0.0
    c_i = c2 / float(sym_eigvals(gains.virtual_inertia)[0])
    mb = gains.mu_bar
    gb = gains.gamma_bar_min
    t = gains.T_max
    d2 = float(sym_eigvals(gains.D2)[0])
    kf = float(sym_eigvals(gains.K_I_f)[0])
    km = float(sym_eigvals(gains.K_I_m)[0])
    c1_eff = c1 if has_position else 0.0
    Q = np.array(
        [
            [c_m * lam_k1, 0.5 * c_m * lam_d1, -0.5 * c_m * (mb - 1), c_m * mb * t, 0, 0],
            [0.5 * c_m * lam_d1, lam_d1 - c1_eff, -0.5 * (mb - 1), mb * t, 0, 0],
            [-0.5 * c_m * (mb - 1), -0.5 * (mb - 1), 1, 0, 0, 0],
            [c_m * mb * t, mb * t, 0, gains.c_v * c_i, 0.5 * c_i * d2, -0.5 * c_i * (gb - 1)],
            [0, 0, 0, 0.5 * c_i * d2, d2 - 0.5 * c2, 0.5 * (gb - 1)],
            [0, 0, 0, -0.5 * c_i * (gb - 1), 0.5 * (gb - 1), 1],
        ],
        dtype=float,
    )
    N = np.array(
        [
            [c_m, 0, 0, 0],
            [1, 0, 0, 0],
            [0, 1 / kf, 0, 0],
            [0, 0, c_i, 0],
            [0, 0, 1, 0],
            [0, 0, 0, 1 / km],
        ],
        dtype=float,
    )
    return Q, N



@dataclass(frozen=True)
class IssPoint:
    """The ISS conditions of Proposition 3 at one (c1, c2, θ).

    Attributes:
        c1: c1 of (28) (kg/s).
        c2: c2 of (28) (kg·m²/s).
        theta: θ of (33), 0 < θ < 1.
        matrices: P, N, Q.
        eig_p: (n,) eigenvalues of P, ascending.
        eig_q: (k,) eigenvalues of Q, ascending.
        eig_q_conservative: (k,) eigenvalues of the conservative form of Q (:data:`QForm`).
        singular_values_n: (4,) singular values of N, descending.
        norm_n: ‖N‖₂ = σmax(N), the constant that makes (34) a valid bound, used for γ and ρ.
        lambda_max_n_eig: the largest |eigenvalue| of N's leading 4×4 block, the reading of
            "λmax{N}" in Remark 3 (it equals c_𝓜); reported for comparison only.
        p_positive_definite: P ≻ 0.
        q_positive_definite: Q ≻ 0.
        q_conservative_positive_definite: the conservative Q ≻ 0.
        gamma: ISS gain of (36) per unit ‖v‖ (with ‖N‖₂), or None when P or Q is not ≻ 0.
        rho: ISS region radius of (35) per unit ‖v‖, or None.
        gamma_eig_reading: γ with λmax{N} read as in Remark 3, or None.
        block_lambda_min: λmin of the blocks: ``Q_p``, ``Q_a`` (Remark 2), ``P_position``
            ([K1, c1; c1, 𝓜_v]) and ``P_attitude`` ([c_v, c2; c2, 𝓘_v]).
        failing: names of the blocks that fail: ``P_position``, ``P_attitude``, ``Q_p``, ``Q_a``,
            ``coupling`` (Q_p ≻ 0 and Q_a ≻ 0 but Q not, Remark 2); empty when all hold.
    """

    c1: float
    c2: float
    theta: float
    matrices: IssMatrices
    eig_p: FloatArray
    eig_q: FloatArray
    eig_q_conservative: FloatArray
    singular_values_n: FloatArray
    norm_n: float
    lambda_max_n_eig: float
    p_positive_definite: bool
    q_positive_definite: bool
    q_conservative_positive_definite: bool
    gamma: float | None
    rho: float | None
    gamma_eig_reading: float | None
    block_lambda_min: Mapping[str, float]
    failing: tuple[str, ...]

    @property
    def feasible(self) -> bool:
        """P ≻ 0 and Q ≻ 0: the local ISS conditions of Proposition 3 hold."""
        return self.p_positive_definite and self.q_positive_definite

    @property
    def lambda_min_p(self) -> float:
        """λmin(P)."""
        return float(self.eig_p[0])

    @property
    def lambda_max_p(self) -> float:
        """λmax(P)."""
        return float(self.eig_p[-1])

    @property
    def lambda_min_q(self) -> float:
        """λmin(Q)."""
        return float(self.eig_q[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        m = self.matrices
        return {
            "c1": self.c1,
            "c2": self.c2,
            "theta": self.theta,
            "feasible": self.feasible,
            "P": m.P.tolist(),
            "N": m.N.tolist(),
            "Q": m.Q.tolist(),
            "state_labels": list(m.state_labels),
            "y_labels": list(m.y_labels),
            "v_labels": list(m.v_labels),
            "eig_P": self.eig_p.tolist(),
            "eig_Q": self.eig_q.tolist(),
            "eig_Q_conservative": self.eig_q_conservative.tolist(),
            "singular_values_N": self.singular_values_n.tolist(),
            "norm_N": self.norm_n,
            "lambda_max_N_eig": self.lambda_max_n_eig,
            "P_positive_definite": self.p_positive_definite,
            "Q_positive_definite": self.q_positive_definite,
            "Q_conservative_positive_definite": self.q_conservative_positive_definite,
            "lambda_min_P": self.lambda_min_p,
            "lambda_max_P": self.lambda_max_p,
            "lambda_min_Q": self.lambda_min_q,
            "gamma": finite_or_none(self.gamma),
            "rho": finite_or_none(self.rho),
            "gamma_eig_reading": finite_or_none(self.gamma_eig_reading),
            "block_lambda_min": dict(self.block_lambda_min),
            "failing": list(self.failing),
        }

    @classmethod
    def _from_record(cls, rec: Record, convention: str, q_form: str) -> IssPoint:
        """The inverse of :meth:`to_dict` (the derived entries are recomputed, not read)."""
        mats = IssMatrices(
            P=rec.array("P", 2),
            N=rec.array("N", 2),
            Q=rec.array("Q", 2),
            state_labels=rec.texts("state_labels"),
            y_labels=rec.texts("y_labels"),
            v_labels=rec.texts("v_labels"),
            convention=convention,
            q_form=q_form,
        )
        return cls(
            c1=rec.number("c1"),
            c2=rec.number("c2"),
            theta=rec.number("theta"),
            matrices=mats,
            eig_p=rec.array("eig_P", 1),
            eig_q=rec.array("eig_Q", 1),
            eig_q_conservative=rec.array("eig_Q_conservative", 1),
            singular_values_n=rec.array("singular_values_N", 1),
            norm_n=rec.number("norm_N"),
            lambda_max_n_eig=rec.number("lambda_max_N_eig"),
            p_positive_definite=rec.flag("P_positive_definite"),
            q_positive_definite=rec.flag("Q_positive_definite"),
            q_conservative_positive_definite=rec.flag("Q_conservative_positive_definite"),
            gamma=rec.optional_number("gamma"),
            rho=rec.optional_number("rho"),
            gamma_eig_reading=rec.optional_number("gamma_eig_reading"),
            block_lambda_min=rec.number_map("block_lambda_min"),
            failing=rec.texts("failing"),
        )


def check_theta(theta: float) -> None:
    """ConfigError unless 0 < θ < 1 (θ of (33))."""
    if not 0 < theta < 1:
        raise ConfigError(f"`theta`: expected 0 < θ < 1, got {theta}", param="theta")


def _gamma_rho(
    lam_min_p: float, lam_max_p: float, lam_min_q: float, norm_n: float, theta: float
) -> tuple[float, float]:
    rho = norm_n / (theta * lam_min_q)
    return rho * math.sqrt(lam_max_p / lam_min_p), rho


def evaluate_point(
    gains: Gains,
    c1: float,
    c2: float,
    theta: float = 0.5,
    *,
    state: str = "auto",
    q_form: str = "paper",
    kim_block: str = "inverse",
) -> IssPoint:
    """Eigenvalues, definiteness, γ (36) and ρ (35) of Proposition 3 at (c1, c2, θ).

    γ and ρ are given per unit ‖v‖ and use ‖N‖₂ (the largest singular value): (34) needs
    ``yᵀNv ≤ λ‖y‖‖v‖``, which holds for all y, v only with λ = ‖N‖₂. The paper's Remark 3 reads
    λmax{N} as an eigenvalue (then it is c_𝓜); that reading is in ``gamma_eig_reading``.
    ‖y‖ = ‖x‖ and ‖v‖ = ‖u‖, since y and v hold the norms of the blocks of x and u.
    """
    check_theta(theta)
    if c1 < 0 or c2 < 0:
        raise ConfigError(f"`c1`, `c2`: expected non-negative values, got c1={c1}, c2={c2}",
                          param="c1")
    mats = iss_matrices(gains, c1, c2, state=state, q_form=q_form, kim_block=kim_block)
    eig_p = sym_eigvals(mats.P)
    eig_q = sym_eigvals(mats.Q)
    q_paper = mats.Q if q_form == "paper" else iss_matrices(
        gains, c1, c2, state=state, q_form="paper", kim_block=kim_block).Q
    eig_qc = sym_eigvals(conservative_form(q_paper))
    sv = np.linalg.svd(mats.N, compute_uv=False)
    norm_n = float(sv[0])
    lead = mats.N[:4, :4]
    lam_n_eig = float(np.max(np.abs(np.linalg.eigvals(lead))))
    p_pd = bool(eig_p[0] > pd_tol(mats.P))
    q_pd = bool(eig_q[0] > pd_tol(mats.Q))
    qc_pd = bool(eig_qc[0] > pd_tol(mats.Q))
    gamma = rho = gamma_eig = None
    if p_pd and q_pd:
        gamma, rho = _gamma_rho(float(eig_p[0]), float(eig_p[-1]), float(eig_q[0]), norm_n, theta)
        gamma_eig = gamma * lam_n_eig / norm_n
    blocks, failing = _blocks(gains, mats, c1, c2, p_pd, q_pd)
    return IssPoint(
        c1=float(c1),
        c2=float(c2),
        theta=float(theta),
        matrices=mats,
        eig_p=eig_p,
        eig_q=eig_q,
        eig_q_conservative=eig_qc,
        singular_values_n=np.asarray(sv, dtype=float),
        norm_n=norm_n,
        lambda_max_n_eig=lam_n_eig,
        p_positive_definite=p_pd,
        q_positive_definite=q_pd,
        q_conservative_positive_definite=qc_pd,
        gamma=gamma,
        rho=rho,
        gamma_eig_reading=gamma_eig,
        block_lambda_min=blocks,
        failing=failing,
    )


def _blocks(
    gains: Gains, mats: IssMatrices, c1: float, c2: float, p_pd: bool, q_pd: bool
) -> tuple[dict[str, float], tuple[str, ...]]:
    n_pos = sum(1 for lab in mats.state_labels if lab.startswith(("r_", "dr_")))
    p_pos = mats.P[:n_pos, :n_pos]
    i0 = n_pos + 3
    p_att = mats.P[i0 : i0 + 6, i0 : i0 + 6]
    blocks = {
        "Q_p": float(sym_eigvals(mats.q_position)[0]),
        "Q_a": float(sym_eigvals(mats.q_attitude)[0]),
        "P_position": float(sym_eigvals(p_pos)[0]),
        "P_attitude": float(sym_eigvals(p_att)[0]),
    }
    failing: list[str] = []
    if not p_pd:
        failing += [k for k in ("P_position", "P_attitude") if blocks[k] <= pd_tol(mats.P)]
    if not q_pd:
        sub = [k for k in ("Q_p", "Q_a") if blocks[k] <= pd_tol(mats.Q)]
        failing += sub or ["coupling"]
    return blocks, tuple(failing)
