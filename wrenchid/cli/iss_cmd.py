"""``wrenchid iss GAINS.yaml -o DIR``: the ISS conditions of the paper's impedance controller."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from wrenchid.errors import ConfigError

if TYPE_CHECKING:
    from wrenchid.iss import IssPoint, IssResult

__all__ = ["format_eigenvalues", "format_summary", "register"]

def format_eigenvalues(values: Sequence[float], digits: int = 4) -> str:
    """Eigenvalues, largest first, equal ones grouped as the paper prints them: ``256^(3)``."""
    vals = sorted((float(v) for v in values), reverse=True)
    groups: list[list[float]] = []
    for v in vals:
        if groups and math.isclose(v, groups[-1][0], rel_tol=10.0 ** (-digits), abs_tol=1e-12):
            groups[-1].append(v)
        else:
            groups.append([v])
    parts = []
    for g in groups:
        text = f"{g[0]:.{digits}g}"
        parts.append(text if len(g) == 1 else f"{text}^({len(g)})")
    return ", ".join(parts)


def _num(x: float | None, digits: int = 4) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def format_summary(result: IssResult, written: Sequence[Path] = ()) -> str:
    """The one-screen text summary of an :class:`~wrenchid.iss.IssResult`."""
    lmi = result.lmi
    hand = result.hand_picked
    n_states = (hand or lmi.point).matrices.P.shape[0]
    q_name = "(32) as printed" if result.q_form == "paper" else "conservative (sign-safe)"
    out = [
        f"gains:     {result.gains.source or '<gains>'}",
        f"state:     {result.convention} ({n_states} states), Q {q_name}, θ = {result.theta:g}",
        f"verdict:   {_verdict(result)}",
        "",
        f"{'':30s}{'c1':>11s}{'c2':>11s}{'λmin(P)':>11s}{'λmin(Q)':>11s}{'γ':>11s}{'ρ':>11s}",
    ]
    out += [_point_row(name, pt) for name, pt in result.points]
    out += ["", *_matrix_lines(result), "", *_linear_lines(result)]
    if written:
        out += ["", "wrote " + ", ".join(str(p) for p in written)]
    return "\n".join(out)


def _verdict(result: IssResult) -> str:
    lmi, hand = result.lmi, result.hand_picked
    if not lmi.feasible:
        return ("NOT PROVABLY ISS: no c1, c2 > 0 make P ≻ 0 and Q ≻ 0; failing: "
                + ", ".join(lmi.failing))
    if hand is not None and not hand.feasible:
        return ("ISS for the optimised c1, c2 only; the hand-picked ones fail: "
                + ", ".join(hand.failing))
    return "locally ISS (P ≻ 0 and Q ≻ 0, Proposition 3)"


def _point_row(name: str, pt: IssPoint) -> str:
    return (f"{name:30s}{_num(pt.c1):>11s}{_num(pt.c2):>11s}{_num(pt.lambda_min_p):>11s}"
            f"{_num(pt.lambda_min_q):>11s}{_num(pt.gamma):>11s}{_num(pt.rho):>11s}")


def _matrix_lines(result: IssResult) -> list[str]:
    lmi, hand = result.lmi, result.hand_picked
    ref = hand if hand is not None else lmi.point
    label = "hand-picked" if hand is not None else "SDP optimum"
    return [
        f"eig(Q), {label}: {format_eigenvalues(ref.eig_q.tolist())}",
        f"eig(P), {label}: {format_eigenvalues(ref.eig_p.tolist())}",
        f"conservative Q, {label}: λmin = {_num(float(ref.eig_q_conservative[0]))} "
        f"({'≻ 0' if ref.q_conservative_positive_definite else 'not ≻ 0'})",
        f"SDP: status {lmi.status}, λmin(Q) solver {_num(lmi.lambda_min_q_solver, 6)} vs numpy "
        f"{_num(lmi.point.lambda_min_q, 6)} ({'agree' if lmi.agrees else 'DISAGREE'}), "
        f"P ⪰ εI margin {_num(lmi.margin_p)} (ε = {_num(lmi.epsilon)})",
        f"failing blocks: {', '.join(result.failing) if result.failing else 'none'}",
    ]


def _linear_lines(result: IssResult) -> list[str]:
    lin = result.linear
    hur = "Hurwitz" if lin.hurwitz else "NOT Hurwitz"
    lyap = "feasible" if lin.lyapunov.feasible else "infeasible"
    parts = []
    if lin.l2_gain_translation is not None:
        parts.append(f"translation {_num(lin.l2_gain_translation.gain)} m/N")
    parts.append(f"rotation {_num(lin.l2_gain_rotation.gain)} rad/(N·m)")
    check = "agrees with" if lin.l2_gain.agrees else "DIFFERS from"
    return [
        f"linear error dynamics (20): {hur} (max Re λ = {lin.spectral_abscissa:.4g} 1/s), "
        f"Lyapunov LMI {lyap} ({lin.lyapunov.status})",
        f"L2 gain τ_e → tracking error: {_num(lin.l2_gain.gain)} ({', '.join(parts)}); "
        f"{check} the frequency sweep {_num(lin.l2_gain.gain_sweep)}",
    ]


def register(app: typer.Typer) -> None:
    """Add the ``iss`` command."""

    @app.command("iss")
    def iss(
        gains_file: Annotated[
            Path, typer.Argument(metavar="GAINS.yaml", help="Gains file (YAML), see docs: iss.")
        ],
        output: Annotated[
            Path, typer.Option("--output", "-o", metavar="DIR", help="Directory for iss.json.")
        ],
        c1: Annotated[
            float | None, typer.Option("--c1", help="Hand-picked c1 of (28) (kg/s).")
        ] = None,
        c2: Annotated[
            float | None, typer.Option("--c2", help="Hand-picked c2 of (28) (kg·m²/s).")
        ] = None,
        theta: Annotated[
            float, typer.Option("--theta", help="θ of (33), 0 < θ < 1.")
        ] = 0.5,
        solver: Annotated[
            str | None,
            typer.Option("--solver", help="cvxpy SDP solver: CLARABEL (default) or SCS."),
        ] = None,
        state: Annotated[
            str,
            typer.Option("--state", help="State convention: auto, full, appendix, "
                         "appendix-printed (see docs)."),
        ] = "auto",
        q_form: Annotated[
            str,
            typer.Option("--q-form", help="Q of (32) as printed (paper) or with sign-safe "
                         "off-diagonals (conservative)."),
        ] = "paper",
        no_sweeps: Annotated[
            bool, typer.Option("--no-sweeps", help="Skip the Remark 3 sweeps.")
        ] = False,
    ) -> None:
        """Check the ISS conditions P ≻ 0, Q ≻ 0 of Proposition 3, optimise c1, c2 with cvxpy,
        and compute γ, the linear error dynamics' L2 gain and the Remark 3 sweeps."""
        from wrenchid.iss import check_iss, load_gains

        gains = load_gains(gains_file)
        if (c1 is None) != (c2 is None):
            raise ConfigError("--c1, --c2: give both or neither")
        result = check_iss(gains, c1, c2, theta, solver, state=state, q_form=q_form,
                           sweeps=not no_sweeps)
        written = result.write(output)
        typer.echo(format_summary(result, written))
