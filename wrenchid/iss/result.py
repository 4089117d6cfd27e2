"""The whole ISS analysis (:func:`check_iss`) and its files, ``iss.json`` and
``iss_sweeps.parquet``, written and read by :class:`IssResult` itself.

``iss.json`` holds :meth:`IssResult.to_dict` (matrices as nested lists, NaN and infinities as
``null``) with a ``format_version``; files without one are version 1, the layout this version
writes. The Remark 3 sweep table goes to ``iss_sweeps.parquet`` next to it, described by the
``sweeps`` entry of ``iss.json``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args

import pandas as pd

from wrenchid import __version__
from wrenchid.errors import ConfigError, DataError, OutputError
from wrenchid.fileio import Transaction
from wrenchid.iss._record import Record
from wrenchid.iss.gains import Gains
from wrenchid.iss.linear import LinearAnalysis, linear_analysis
from wrenchid.iss.matrices import (
    IssPoint,
    QForm,
    StateConvention,
    check_theta,
    evaluate_point,
    resolve_convention,
)
from wrenchid.iss.sdp import GammaOptimum, LmiResult, maximise_lambda_min_q, minimise_gamma
from wrenchid.iss.sweeps import SWEEP_COLUMNS, remark3_sweeps

__all__ = ["ISS_FILE", "ISS_FORMAT_VERSION", "SWEEPS_FILE", "IssResult", "check_iss"]

ISS_FILE = "iss.json"
"""The result file :meth:`IssResult.write` writes (the marker of an ISS output directory)."""

SWEEPS_FILE = "iss_sweeps.parquet"
"""The Remark 3 sweep table next to :data:`ISS_FILE`."""

ISS_FORMAT_VERSION = 1
"""The layout of ``iss.json`` this version writes and the newest it reads."""


@dataclass(frozen=True)
class IssResult:
    """The complete ISS analysis of :func:`check_iss`.

    Attributes:
        gains: the gains analysed.
        convention: the state convention used.
        q_form: ``paper`` or ``conservative``.
        theta: θ of (33).
        hand_picked: the conditions at the given c1, c2, or None when none were given.
        lmi: the λmin(Q)-maximising SDP.
        gamma_optimum: the γ-minimising (c1, c2).
        linear: the linear error dynamics (Hurwitz, Lyapunov, L2 gain).
        sweeps: the Remark 3 sweep table (:data:`SWEEP_COLUMNS`), or None.
        wrenchid_version: the version that computed the result.
    """

    gains: Gains
    convention: str
    q_form: str
    theta: float
    hand_picked: IssPoint | None
    lmi: LmiResult
    gamma_optimum: GammaOptimum
    linear: LinearAnalysis
    sweeps: pd.DataFrame | None = None
    wrenchid_version: str = __version__

    @property
    def feasible(self) -> bool:
        """Some c1, c2 satisfy Proposition 3 (the SDP's answer, checked with numpy)."""
        return self.lmi.feasible

    @property
    def failing(self) -> tuple[str, ...]:
        """The blocks that fail: at the hand-picked c when given, else those of the SDP."""
        if not self.lmi.feasible:
            return self.lmi.failing
        return self.hand_picked.failing if self.hand_picked is not None else ()

    @property
    def points(self) -> list[tuple[str, IssPoint]]:
        """``(name, point)`` for the hand-picked (when given), SDP-optimal and γ-optimal (when
        feasible) points, in that order."""
        out: list[tuple[str, IssPoint]] = []
        if self.hand_picked is not None:
            out.append(("hand-picked", self.hand_picked))
        out.append((f"max λmin(Q), SDP {self.lmi.solver}", self.lmi.point))
        if self.gamma_optimum.point is not None:
            out.append(("min γ", self.gamma_optimum.point))
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values, the content of ``iss.json``; ``sweeps`` describes the table (its
        file, parameters, row count and columns), which is not itself included."""
        return {
            "format_version": ISS_FORMAT_VERSION,
            "wrenchid_version": self.wrenchid_version,
            "gains": self.gains.to_dict(),
            "convention": self.convention,
            "q_form": self.q_form,
            "theta": self.theta,
            "feasible": self.feasible,
            "failing": list(self.failing),
            "hand_picked": None if self.hand_picked is None else self.hand_picked.to_dict(),
            "lmi": self.lmi.to_dict(),
            "gamma_optimum": self.gamma_optimum.to_dict(),
            "linear": self.linear.to_dict(),
            "sweeps": None if self.sweeps is None else {
                "file": SWEEPS_FILE,
                "parameters": sorted(set(self.sweeps["parameter"])),
                "rows": len(self.sweeps),
                "columns": list(self.sweeps.columns),
            },
        }

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], sweeps: pd.DataFrame | None = None, *,
        source: str = ISS_FILE,
    ) -> IssResult:
        """The result of :meth:`to_dict`'s values (``iss.json`` as parsed), with the sweep
        table ``sweeps`` when there is one. Derived values (``feasible``, ``failing``, the
        λmin and λmax of each point, ``mu_bar``...) are recomputed, not read.

        Raises:
            DataError: a newer ``format_version`` than :data:`ISS_FORMAT_VERSION`, or a key
                missing or of the wrong type (the message names ``source`` and the key path).
        """
        rec = Record(data, source)
        _check_version(rec)
        return cls._from_record(rec, sweeps)

    @classmethod
    def _from_record(cls, rec: Record, sweeps: pd.DataFrame | None) -> IssResult:
        convention = rec.text("convention")
        if convention not in get_args(StateConvention) or convention == "auto":
            raise rec.fail("convention", "full, appendix or appendix-printed",
                           rec.value("convention"))
        q_form = rec.text("q_form")
        if q_form not in get_args(QForm):
            raise rec.fail("q_form", "paper or conservative", q_form)
        hand = rec.optional_sub("hand_picked")
        return cls(
            gains=Gains._from_record(rec.sub("gains")),
            convention=convention,
            q_form=q_form,
            theta=rec.number("theta"),
            hand_picked=None if hand is None else IssPoint._from_record(hand, convention, q_form),
            lmi=LmiResult._from_record(rec.sub("lmi"), convention, q_form),
            gamma_optimum=GammaOptimum._from_record(rec.sub("gamma_optimum"), convention,
                                                    q_form),
            linear=LinearAnalysis._from_record(rec.sub("linear")),
            sweeps=sweeps,
            wrenchid_version=rec.text("wrenchid_version"),
        )

    def write(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """Write ``iss.json`` and, when the sweeps were run, ``iss_sweeps.parquet`` into
        ``out_dir`` (created when missing): both files or neither.

        Returns:
            The files written, ``iss.json`` first.

        Raises:
            ConfigError: ``out_dir`` is an existing file.
            OutputError: a file cannot be written; ``out_dir`` is then as it was.
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ConfigError(f"`out_dir` {out}: expected a directory, got a file",
                              param="out_dir")
        written = [out / ISS_FILE]
        with Transaction() as tx:
            if self.sweeps is not None:
                target = out / SWEEPS_FILE
                try:
                    self.sweeps.to_parquet(tx.reserve(target), index=False)
                except OSError as err:
                    raise OutputError(f"{target}: cannot write ({err.strerror or err})") from None
                written.append(target)
            tx.write_json(out / ISS_FILE, self.to_dict(), indent=1)
        return written

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> IssResult:
        """Read what :meth:`write` wrote: ``path`` is the output directory or its ``iss.json``.

        The sweep table is read when ``iss.json`` names one and the file is there (an example
        directory may leave the table out; the result then has none).

        Raises:
            DataError: an unreadable or damaged file, a newer ``format_version``, or a key
                missing or of the wrong type; the message names the file and the key path.
        """
        p = Path(path)
        json_path = p / ISS_FILE if p.is_dir() else p
        rec = Record(_read_json(json_path), str(json_path))
        _check_version(rec)
        summary = rec.optional_sub("sweeps")
        table = None
        if summary is not None:
            table_path = json_path.parent / Path(summary.text("file")).name
            if table_path.is_file():
                table = _read_sweeps(table_path, summary.integer("rows"))
        return cls._from_record(rec, table)


def _check_version(rec: Record) -> None:
    """DataError unless ``format_version`` (1 when absent) is one this version reads."""
    if "format_version" not in rec.data:
        return
    version = rec.integer("format_version")
    if version > ISS_FORMAT_VERSION:
        raise DataError(
            f"{rec.source}: format_version {version}: written by a newer wrenchid (this is "
            f"{__version__}, which reads versions up to {ISS_FORMAT_VERSION}); update wrenchid")
    if version < 1:
        raise DataError(f"{rec.source}: format_version: expected 1 or more, got {version}")


def _read_json(path: Path) -> object:
    """The parsed JSON of ``path``; DataError naming the file and the place when it is bad."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise DataError(f"{path}: cannot read ({err.strerror or err})") from err
    except UnicodeDecodeError as err:
        raise DataError(f"{path}: not UTF-8 text (byte {err.start})") from err
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise DataError(f"{path}: line {err.lineno}, column {err.colno}: invalid JSON "
                        f"({err.msg})") from err


def _read_sweeps(path: Path, rows: int) -> pd.DataFrame:
    """The sweep table; DataError for a damaged file, missing columns or a wrong row count."""
    try:
        frame = pd.read_parquet(path)
    except OSError as err:
        raise DataError(f"{path}: cannot read ({err})") from err
    except Exception as err:  # pyarrow's ArrowInvalid and friends for damaged files
        raise DataError(f"{path}: not a readable parquet file ({err})") from err
    missing = [c for c in SWEEP_COLUMNS if c not in frame.columns]
    if missing:
        raise DataError(f"{path}: missing column(s) {', '.join(missing)}")
    if len(frame) != rows:
        raise DataError(f"{path}: expected the {rows} rows {ISS_FILE} lists, got {len(frame)}")
    return frame


def check_iss(
    gains: Gains,
    c1: float | None = None,
    c2: float | None = None,
    theta: float = 0.5,
    solver: str | None = None,
    *,
    state: str = "auto",
    q_form: str = "paper",
    sweeps: bool = True,
) -> IssResult:
    """Check the ISS conditions of Proposition 3 for ``gains``.

    Args:
        gains: the gains (:func:`~wrenchid.iss.load_gains`).
        c1: hand-picked c1; defaults to ``gains.c1``. Give both c1 and c2 or neither.
        c2: hand-picked c2; defaults to ``gains.c2``.
        theta: θ of (33), 0 < θ < 1.
        solver: cvxpy SDP solver (``CLARABEL``, ``SCS``, …); default
            :func:`~wrenchid.iss.default_solver`.
        state: state convention (:data:`~wrenchid.iss.StateConvention`).
        q_form: :data:`~wrenchid.iss.QForm`.
        sweeps: also compute the Remark 3 sweeps.

    Raises:
        ConfigError: inconsistent options. SolverError: the SDP solver failed.
    """
    c1 = gains.c1 if c1 is None else c1
    c2 = gains.c2 if c2 is None else c2
    if (c1 is None) != (c2 is None):
        raise ConfigError("`c1`, `c2`: give both hand-picked values or neither", param="c1")
    for label, v in (("c1", c1), ("c2", c2)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ConfigError(f"`{label}`: expected a positive number, got {v}", param=label)
    check_theta(theta)
    conv = resolve_convention(gains, state)
    hand = None
    if c1 is not None and c2 is not None:
        hand = evaluate_point(gains, c1, c2, theta, state=conv, q_form=q_form)
    lmi = maximise_lambda_min_q(gains, theta, state=conv, q_form=q_form, solver=solver)
    anchors = [(lmi.c1, lmi.c2)]
    if hand is not None:
        anchors.append((hand.c1, hand.c2))
    gopt = minimise_gamma(gains, theta, state=conv, q_form=q_form, anchors=anchors)
    lin = linear_analysis(gains, state=conv, solver=solver)
    table = None
    if sweeps:
        table = remark3_sweeps(gains, c1=c1, c2=c2, theta=theta, state=conv, q_form=q_form)
    return IssResult(
        gains=gains,
        convention=conv,
        q_form=q_form,
        theta=theta,
        hand_picked=hand,
        lmi=lmi,
        gamma_optimum=gopt,
        linear=lin,
        sweeps=table,
    )
