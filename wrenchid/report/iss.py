"""The ISS section: P (28), N (31), Q (32), their eigenvalues, the LMI optimum, γ (36), the L2
gain of the linear error dynamics, and the Remark 3 sweeps, from ``iss.json`` and
``iss_sweeps.parquet`` as ``wrenchid iss`` writes them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.ticker import NullLocator
from numpy.typing import NDArray

from wrenchid.iss import Gains, IssPoint, IssResult, LinearAnalysis
from wrenchid.report.figures import Context, new_figure, style
from wrenchid.report.html import Block, Num, Raw, Section, definition_list, esc, note, table
from wrenchid.report.inputs import IssData, finite

__all__ = ["POINT_COLUMNS", "gains_rows", "iss_section", "point_values"]

FloatArray = NDArray[np.float64]

POINT_COLUMNS = ("c1", "c2", "lambda_min_P", "lambda_max_P", "lambda_min_Q", "norm_N", "gamma",
                 "rho")
"""The per-point quantities of the operating-point table, in order, by their keys in
``iss.json`` (:func:`point_values` gives them)."""

_POINT_HEADERS = ("point", "c1 (kg/s)", "c2 (kg·m²/s)", "λmin(P)", "λmax(P)", "λmin(Q)", "‖N‖",
                  "γ (36)", "ρ (35)", "P ≻ 0", "Q ≻ 0")

_GAIN_ROWS = (
    ("mass", "𝓜", "kg"), ("virtual_mass", "𝓜_v", "kg"), ("mu_bar", "μ̄ = 𝓜_v/𝓜", "1"),
    ("K1", "K1", "N/m"), ("D1", "D1", "N·s/m"), ("inertia", "𝓘", "kg·m²"),
    ("virtual_inertia", "𝓘_v", "kg·m²"), ("gamma_bar_min", "λmin(Γ̄)", "1"),
    ("c_v", "c_v", "N·m"), ("D2", "D2", "N·m·s/rad"), ("K_I_f", "K_I,f", "1/s"),
    ("K_I_m", "K_I,m", "1/s"), ("T_max", "T_max", "N"),
)


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _matrix_table(m: Any, rows: Sequence[str], cols: Sequence[str], caption: str,
                  table_id: str, digits: int = 4) -> str:
    arr = np.asarray(m, dtype=float)
    body = [[rows[i] if i < len(rows) else str(i)] +
            [Num(float(v), digits) for v in arr[i]] for i in range(arr.shape[0])]
    heads = [""] + [cols[j] if j < len(cols) else str(j) for j in range(arr.shape[1])]
    return table(heads, body, caption=caption, cls="matrix", row_headers=True, table_id=table_id)


def _gain_value(v: float | FloatArray | None) -> Num | str:
    """A gain as one number, three diagonal values, or 'matrix'."""
    if isinstance(v, np.ndarray):
        arr = np.asarray(v, dtype=float)
        if arr.ndim == 2 and np.allclose(arr, np.diag(np.diag(arr))):
            d = np.diag(arr)
            if np.allclose(d, d[0]):
                return Num(float(d[0]))
            return "diag(" + ", ".join(f"{x:.5g}" for x in d) + ")"
        return "matrix " + np.array2string(arr, precision=4, separator=", ")
    f = finite(v)
    return Num(f) if f is not None else "–"


def _eigs(values: FloatArray) -> str:
    vals = sorted((float(x) for x in values), reverse=True)
    return ", ".join(f"{v:.5g}" for v in vals) if vals else "–"


def _heatmap(ctx: Context, P: Any, labels: Sequence[str], title: str) -> str:
    arr = np.asarray(P, dtype=float)
    with style():
        fig, ax = new_figure(4.6, width=5.4)
        mag = np.abs(arr)
        vmax = float(mag.max()) if mag.size and mag.max() > 0 else 1.0
        shown = np.where(mag > 0, np.log10(np.maximum(mag, vmax * 1e-6)), np.nan)
        im = ax.imshow(shown, cmap="viridis", interpolation="nearest")
        n = arr.shape[0]
        ax.set_xticks(range(n), labels[:n], rotation=90, fontsize=6.5)
        ax.set_yticks(range(n), labels[:n], fontsize=6.5)
        ax.grid(False)
        neg = np.argwhere(arr < 0)
        if neg.size:
            ax.scatter(neg[:, 1], neg[:, 0], marker="_", color="white", s=20, linewidths=1.0)
        fig.colorbar(im, ax=ax, label="log10 |P_ij|", shrink=0.85)
        ax.set_title(title)
    return ctx.figure(fig, f"{title}: log-magnitude of every entry (blank: zero; white bars: "
                           "negative entries).")


def _sweep_figures(ctx: Context, sweeps: Any) -> list[str]:
    params = list(dict.fromkeys(sweeps["parameter"].tolist()))
    if not params:
        return []
    ncols = 4
    nrows = int(np.ceil(len(params) / ncols))
    out = []
    specs = (
        ("gamma", "γ (36) per unit ‖v‖", "hand_gamma", "opt_gamma", True),
        ("lambda_min_Q", "λmin(Q)", "hand_lambda_min_Q", "opt_lambda_min_Q", False),
    )
    for _, ylabel, hand_col, opt_col, logy in specs:
        if hand_col not in sweeps.columns and opt_col not in sweeps.columns:
            continue
        with style():
            fig, axes = new_figure(2.1 * nrows + 0.4, nrows, ncols)
            flat = np.atleast_1d(axes).ravel()
            for k, (ax, p) in enumerate(zip(flat, params, strict=False)):
                s = sweeps[sweeps["parameter"] == p].sort_values("value")
                x = s["value"].to_numpy(dtype=float)
                unit = str(s["unit"].iloc[0]) if "unit" in s.columns and len(s) else ""
                for col, lab, mk in ((hand_col, "hand-picked c1, c2", "o"),
                                     (opt_col, "optimised c1, c2", "s")):
                    if col not in s.columns:
                        continue
                    y = s[col].to_numpy(dtype=float)
                    ok = np.isfinite(y) & ((y > 0) if logy else np.ones_like(y, dtype=bool))
                    ax.plot(x[ok], y[ok], marker=mk, markersize=2.5, label=lab)
                if "factor" in s.columns:
                    nominal = s[np.isclose(s["factor"].to_numpy(dtype=float), 1.0)]
                    if len(nominal):
                        ax.axvline(float(nominal["value"].iloc[0]), color="#888888",
                                   linestyle=":", linewidth=0.8)
                feas_col = "opt_feasible" if "opt_feasible" in s.columns else "hand_feasible"
                if feas_col in s.columns:
                    infeasible = ~s[feas_col].fillna(False).to_numpy(dtype=bool)
                    for xv in x[infeasible]:
                        ax.axvspan(xv / 1.08, xv * 1.08, color="#e45756", alpha=0.15,
                                   linewidth=0)
                if np.all(x > 0):
                    ax.set_xscale("log")
                if logy:
                    ax.set_yscale("log")
                # minor ticks on log axes cost most of the drawing time
                ax.xaxis.set_minor_locator(NullLocator())
                ax.yaxis.set_minor_locator(NullLocator())
                ax.set_title(f"{p}" + (f" ({unit})" if unit else ""))
                ax.set_ylabel(ylabel if k % ncols == 0 else "")
            for ax in flat[len(params):]:
                ax.set_visible(False)
            flat[0].legend(loc="best")
        out.append(ctx.figure(
            fig, f"Remark 3 sweeps: {ylabel} against each gain, the others held at their "
                 "values (dotted: the given value; red bands: no c1, c2 make P ≻ 0 and Q ≻ 0)."))
    return out


def _block(ctx: Context, data: IssData) -> Block:
    r = data.result
    b = Block(f"ISS: {data.label}", ctx.anchor(f"iss-{data.label}"))
    b.body.append(definition_list(_facts(r)))
    if not r.feasible:
        b.body.append(note("No c1, c2 > 0 make both P (28) and Q (32) positive definite for "
                           f"these gains; failing: {', '.join(r.failing) or 'unknown'}.", "bad"))
    rows = [[gname, *gval] for gname, gval in gains_rows(r.gains)]
    b.body.append(table(["gain", "value", "unit"], rows, caption="Gains",
                        table_id=ctx.anchor(f"iss-gains-{data.label}"), row_headers=True))
    prow = [[name] + [Num(finite(v)) for v in point_values(pt)] +
            [_yes(pt.p_positive_definite), _yes(pt.q_positive_definite)]
            for name, pt in r.points]
    b.body.append(table(_POINT_HEADERS, prow,
                        caption="Operating points: c1, c2 of (28), eigenvalue bounds, the "
                                "ISS gain γ (36) and region ρ (35), per unit ‖v‖",
                        table_id=ctx.anchor(f"iss-points-{data.label}"), row_headers=True))
    lmi = r.lmi
    b.body.append(definition_list([
        ("SDP solver / status", f"{lmi.solver} / {lmi.status}"),
        ("λmin(Q): solver", Num(finite(lmi.lambda_min_q_solver), 6)),
        ("λmin(Q): numpy check", Num(finite(lmi.point.lambda_min_q), 6)),
        ("solver and numpy agree", _yes(lmi.agrees)),
        ("P ⪰ εI margin", Num(finite(lmi.margin_p))),
        ("ε", Num(finite(lmi.epsilon))),
    ]))
    ref_name, ref = r.points[0]
    b.body.extend(_matrices(ctx, data.label, ref_name, ref))
    b.body.extend(_linear(ctx, r.linear))
    if data.sweeps is not None and len(data.sweeps):
        b.body.extend(_sweep_figures(ctx, data.sweeps))
    return b


def _facts(r: IssResult) -> list[tuple[str, Any]]:
    badge = ('<span class="badge good">locally ISS (P ≻ 0, Q ≻ 0)</span>' if r.feasible else
             '<span class="badge bad">not provably ISS</span>')
    n_states = r.points[0][1].matrices.P.shape[0]
    return [
        ("gains file", str(r.gains.source or "–")),
        ("verdict", Raw(badge)),
        ("state convention", f"{r.convention}" + (f" ({n_states} states)" if n_states else "")),
        ("Q form", "(32) as printed" if r.q_form == "paper" else str(r.q_form)),
        ("θ of (33)", Num(finite(r.theta))),
        ("failing blocks (Remark 2)", ", ".join(r.failing) if r.failing else "none"),
    ]


def point_values(pt: IssPoint) -> list[float | None]:
    """The values of :data:`POINT_COLUMNS` at one operating point, in that order."""
    return [pt.c1, pt.c2, pt.lambda_min_p, pt.lambda_max_p, pt.lambda_min_q, pt.norm_n,
            pt.gamma, pt.rho]


def _matrices(ctx: Context, label: str, ref_name: str, ref: IssPoint) -> list[str]:
    """Eigenvalues, Q, N and P at the point ``ref``."""
    out = [f"<h4>Matrices at the {esc(ref_name)} point</h4>"]
    erows = [["eig(P) (28)", _eigs(ref.eig_p)],
             ["eig(Q) (32)", _eigs(ref.eig_q)],
             ["eig(Q), sign-safe off-diagonals", _eigs(ref.eig_q_conservative)],
             ["singular values of N (31)", _eigs(ref.singular_values_n)]]
    out.append(table(["matrix", "eigenvalues, largest first"], erows, row_headers=True,
                     table_id=ctx.anchor(f"iss-eigs-{label}")))
    m = ref.matrices
    ylab, vlab, xlab = list(m.y_labels), list(m.v_labels), list(m.state_labels)
    out.append(_matrix_table(m.Q, ylab, ylab, "Q (32)", ctx.anchor(f"iss-q-{label}")))
    out.append(_matrix_table(m.N, ylab, vlab, "N (31)", ctx.anchor(f"iss-n-{label}")))
    out.append(_heatmap(ctx, m.P, xlab, f"P (28), {ref_name}"))
    out.append("<details><summary>P (28) entries</summary>"
               + _matrix_table(m.P, xlab, xlab, "P (28)", ctx.anchor(f"iss-p-{label}"), 3)
               + "</details>")
    return out


def _linear(ctx: Context, lin: LinearAnalysis) -> list[str]:
    """The nominal linear error dynamics: Hurwitz, Lyapunov LMI, L2 gains, poles."""
    l2t = lin.l2_gain_translation
    out = ["<h4>Nominal linear error dynamics (19)-(20)</h4>", definition_list([
        ("Hurwitz", _yes(lin.hurwitz)),
        ("largest real part of eig(A) (1/s)", Num(finite(lin.spectral_abscissa))),
        ("Lyapunov LMI AᵀX + XA ≺ 0",
         f"{'feasible' if lin.lyapunov.feasible else 'infeasible'} ({lin.lyapunov.status})"),
        ("L2 gain τ_e → tracking error", Num(finite(lin.l2_gain.gain))),
        ("  translation (m/N)", Num(None if l2t is None else finite(l2t.gain))),
        ("  rotation (rad/(N·m))", Num(finite(lin.l2_gain_rotation.gain))),
        ("frequency-sweep check", Num(finite(lin.l2_gain.gain_sweep))),
        ("LMI and sweep agree", _yes(lin.l2_gain.agrees)),
    ])]
    if lin.eigenvalues.size:
        out.append(_poles(ctx, lin.eigenvalues))
    return out


def gains_rows(gains: Gains) -> list[tuple[str, list[Any]]]:
    """``(label, [value, unit])`` for each gain and the derived μ̄ and λmin(Γ̄)."""
    return [(label, [_gain_value(getattr(gains, key)), unit]) for key, label, unit in _GAIN_ROWS]


def _poles(ctx: Context, eig: NDArray[np.complex128]) -> str:
    re_, im_ = eig.real, eig.imag
    with style():
        fig, ax = new_figure(2.6, width=5.0)
        ax.axvline(0.0, color="#444444", linewidth=0.8)
        ax.scatter(re_, im_, marker="x", color="#1f77b4")
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlabel("Re λ (1/s, symmetric log scale)")
        ax.set_ylabel("Im λ (1/s)")
        ax.set_title("Eigenvalues of A (20)")
    return ctx.figure(fig, "Eigenvalues of the nominal error dynamics A of (20); all left of "
                           "the imaginary axis means Hurwitz.")


def iss_section(ctx: Context, items: Sequence[IssData]) -> Section:
    """The ISS section, one block per ``wrenchid iss`` output."""
    sec = Section("Input-to-state stability", ctx.anchor("iss"))
    sec.intro.append('<p class="lead">Local ISS of the impedance controller with the estimator '
                     "dynamics (Proposition 3): V = ½xᵀPx with P of (28) is an ISS Lyapunov "
                     "function when P ≻ 0 and Q (32) ≻ 0; γ (36) bounds the state by the "
                     "external wrench and its rate.</p>")
    for d in items:
        sec.blocks.append(_block(ctx, d))
    return sec
