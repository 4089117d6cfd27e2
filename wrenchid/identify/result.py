"""What an identification returns: parameter estimates, fit records, data provenance.

:class:`IdentificationResult` holds the updated :class:`~wrenchid.vehicle.Vehicle` (identified
values filled in and an ``identification`` section), the per-mode results, and writes the
``--report-data`` directory (layout in docs/identify.md).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.digest import file_sha256
from wrenchid.identify.regression import FitQuality, LinearFit
from wrenchid.identify.signals import runs
from wrenchid.vehicle import Vehicle

if TYPE_CHECKING:
    from wrenchid.align import Flight

__all__ = [
    "DataUsed",
    "FitRecord",
    "IdentificationResult",
    "ModeResult",
    "ParameterEstimate",
    "file_sha256",
    "time_ranges",
]

FloatArray = NDArray[np.float64]

PROPULSION_UNITS = {"k_t": "N/(rad/s)²", "k_q": "N·m/(rad/s)²", "i_r": "kg·m²", "k_q0": "N·m/A",
                    "k_q1": "N·m/A²", "c_t": "1", "c_q": "1"}
"""Units of the per-group propulsion parameters, by key."""


def _num(x: float | None, digits: int = 8) -> float | None:
    """A plain float rounded to ``digits`` significant digits (None and non-finite kept)."""
    if x is None:
        return None
    v = float(x)
    if not math.isfinite(v) or v == 0.0:
        return v
    return float(f"{v:.{digits}g}")


@dataclass(frozen=True)
class ParameterEstimate:
    """One identified parameter.

    Attributes:
        key: where it goes in the vehicle file: ``propulsion.<group>.<k_t|k_q|c_t|c_q|i_r|k_q0|
            k_q1>``, ``inertia.<xx|yy|zz|xy|xz|yz>``, ``cog.<x|y|z>`` or ``mass``.
        value: the estimate (SI units, see ``unit``).
        std_error: standard error (autocorrelation-robust, see wrenchid.identify.regression).
        ci95: the 95 % confidence interval (low, high).
        unit: unit text.
        fit: name of the fit that produced it.
        std_error_naive: the textbook standard error ignoring autocorrelation.
        prior: the value in the input vehicle file, if any.
        derived_from: for C_T / C_Q, the k_T / k_Q key they were converted from.
        applied: whether the value was written into the vehicle.
        note: e.g. why a value was not applied, or that it is poorly excited.
    """

    key: str
    value: float
    std_error: float
    ci95: tuple[float, float]
    unit: str
    fit: str
    std_error_naive: float | None = None
    prior: float | None = None
    derived_from: str | None = None
    applied: bool = True
    note: str | None = None

    @property
    def relative_error(self) -> float:
        """std_error / |value| (inf for a zero value)."""
        return self.std_error / abs(self.value) if self.value != 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for YAML/JSON."""
        out: dict[str, Any] = {
            "value": _num(self.value),
            "unit": self.unit,
            "std_error": _num(self.std_error, 4),
            "ci95": [_num(self.ci95[0]), _num(self.ci95[1])],
            "fit": self.fit,
        }
        if self.std_error_naive is not None:
            out["std_error_naive"] = _num(self.std_error_naive, 4)
        if self.prior is not None:
            out["prior"] = _num(self.prior)
        if self.derived_from is not None:
            out["derived_from"] = self.derived_from
        if not self.applied:
            out["applied"] = False
        if self.note:
            out["note"] = self.note
        return out


@dataclass(frozen=True)
class FitRecord:
    """One regression: which parameters, on which data, how well.

    Attributes:
        name: e.g. ``stand.speed_accel``, ``rotor.thrust``, ``flight.inertia``.
        description: the model in words, e.g. ``wrench = B(k_T, k_Q) ω² + B_r(I_r) ω̇``.
        parameters: keys of the parameters it estimated.
        fit: quality on the fitted samples.
        holdout: quality on the held-out block, or None without one.
        method: loss, weights, blocks, degrees of freedom, filter, decimation...
        frame: name of the report table with its signals (``--report-data``), or None.
    """

    name: str
    description: str
    parameters: tuple[str, ...]
    fit: FitQuality
    holdout: FitQuality | None
    method: Mapping[str, Any]
    frame: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for YAML/JSON."""
        return {
            "model": self.description,
            "parameters": list(self.parameters),
            "fit": self.fit.to_dict(),
            "holdout": self.holdout.to_dict() if self.holdout is not None else None,
            "method": _plain(dict(self.method)),
        }


@dataclass(frozen=True)
class DataUsed:
    """Provenance of one input log.

    Attributes:
        path: the log.
        sha256: hash of the file (of every file, in name order, for a directory).
        format: reader format name.
        mode: the identification mode the log was used in.
        duration_s: length of the aligned data (s).
        fit_ranges_s: time ranges (s from log start) of the fitted samples.
        holdout_ranges_s: time ranges of the held-out block.
        samples_fit: number of fitted samples (after decimation).
        samples_holdout: number of held-out samples.
        excluded: samples excluded, by reason (e.g. ``motors_off``, ``glitch``, ``ground``).
    """

    path: str
    sha256: str
    format: str
    mode: str
    duration_s: float
    fit_ranges_s: tuple[tuple[float, float], ...]
    holdout_ranges_s: tuple[tuple[float, float], ...]
    samples_fit: int
    samples_holdout: int
    excluded: Mapping[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for YAML/JSON."""
        return {
            "path": self.path,
            "sha256": self.sha256,
            "format": self.format,
            "mode": self.mode,
            "duration_s": _num(self.duration_s, 6),
            "fit_ranges_s": [[_num(a, 6), _num(b, 6)] for a, b in self.fit_ranges_s],
            "holdout_ranges_s": [[_num(a, 6), _num(b, 6)] for a, b in self.holdout_ranges_s],
            "samples_fit": self.samples_fit,
            "samples_holdout": self.samples_holdout,
            "excluded": {k: int(v) for k, v in self.excluded.items()},
        }

    @classmethod
    def of_log(cls, flight: Flight, fmt: str, mode: str, t: FloatArray, fitted: NDArray[np.bool_],
               hold: NDArray[np.bool_], excluded: Mapping[str, int]) -> DataUsed:
        """Provenance of ``flight`` used in ``mode``: hash, duration, and the fitted and
        held-out samples given as masks over ``t`` (s, the samples the fit saw)."""
        path = flight.path
        return cls(
            path=str(path) if path else "",
            sha256=file_sha256(path) if path and path.exists() else "",
            format=fmt,
            mode=mode,
            duration_s=float(flight.t[-1] - flight.t[0]) if len(flight) else 0.0,
            fit_ranges_s=time_ranges(t, fitted),
            holdout_ranges_s=time_ranges(t, hold),
            samples_fit=int(np.count_nonzero(fitted)),
            samples_holdout=int(np.count_nonzero(hold)),
            excluded=excluded,
        )


@dataclass(frozen=True)
class ModeResult:
    """The outcome of one identification mode (stand, rotor-stand or flight).

    Attributes:
        mode: ``stand``, ``rotor-stand`` or ``flight``.
        parameters: the estimates.
        fits: the regressions.
        data: the logs used.
        frames: report tables by name (written as ``<name>.parquet`` by ``--report-data``).
        warnings: things the user should know (poor excitation, outliers, fallbacks).
        table: for multi-file rotor-stand runs, one row per file.
    """

    mode: str
    parameters: tuple[ParameterEstimate, ...]
    fits: tuple[FitRecord, ...]
    data: tuple[DataUsed, ...]
    frames: Mapping[str, pd.DataFrame] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    table: pd.DataFrame | None = None

    def parameter(self, key: str) -> ParameterEstimate:
        """The estimate with this key; KeyError when absent."""
        for p in self.parameters:
            if p.key == key:
                return p
        raise KeyError(key)


@dataclass(frozen=True)
class IdentificationResult:
    """Everything ``wrenchid identify`` produced.

    Attributes:
        vehicle: the input vehicle with the identified values filled in and the
            ``identification`` section set (save it with :meth:`save`).
        results: one ModeResult per mode that ran, in order.
    """

    vehicle: Vehicle
    results: tuple[ModeResult, ...]

    @property
    def parameters(self) -> tuple[ParameterEstimate, ...]:
        """Every estimate of every mode."""
        return tuple(p for r in self.results for p in r.parameters)

    @property
    def warnings(self) -> tuple[str, ...]:
        """Every warning of every mode."""
        return tuple(w for r in self.results for w in r.warnings)

    def parameter(self, key: str) -> ParameterEstimate:
        """The last estimate with this key (later modes refine earlier ones)."""
        found = [p for p in self.parameters if p.key == key]
        if not found:
            raise KeyError(key)
        return found[-1]

    def save(self, path: str | Path) -> None:
        """Write the vehicle file with the ``identification`` section (atomically)."""
        self.vehicle.save(path)

    def summary_rows(self) -> list[list[str]]:
        """Rows (key, value, std error, 95 % interval, unit, prior) for printing."""
        rows = []
        for p in self.parameters:
            rows.append([
                p.key,
                f"{p.value:.5g}",
                f"{p.std_error:.2g}",
                f"[{p.ci95[0]:.5g}, {p.ci95[1]:.5g}]",
                p.unit,
                "" if p.prior is None else f"{p.prior:.5g}",
            ])
        return rows

    def write_report_data(self, directory: str | Path) -> list[Path]:
        """Write ``identify.json`` and one parquet per report table into ``directory``.

        Every file is written under a temporary name and renamed when all are complete, so an
        error never leaves a half-written directory behind.

        Returns:
            The paths written.
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        pending: list[tuple[Path, Path]] = []
        try:
            manifest = self.report_manifest()
            for res in self.results:
                prefix = res.mode.replace("-", "_")
                for name, frame in res.frames.items():
                    target = d / f"{prefix}_{name}.parquet"
                    tmp = d / f".{target.name}.tmp"
                    frame.to_parquet(tmp, index=False)
                    pending.append((tmp, target))
                if res.table is not None:
                    for suffix in ("parquet", "csv"):
                        target = d / f"{prefix}_table.{suffix}"
                        tmp = d / f".{target.name}.tmp"
                        if suffix == "parquet":
                            res.table.to_parquet(tmp, index=False)
                        else:
                            res.table.to_csv(tmp, index=False)
                        pending.append((tmp, target))
            target = d / "identify.json"
            tmp = d / ".identify.json.tmp"
            tmp.write_text(json.dumps(manifest, indent=2, allow_nan=True), encoding="utf-8")
            pending.append((tmp, target))
        except BaseException:
            for tmp, _ in pending:
                tmp.unlink(missing_ok=True)
            raise
        for tmp, target in pending:
            os.replace(tmp, target)
        return [t for _, t in pending]

    def report_manifest(self) -> dict[str, Any]:
        """The content of ``identify.json``."""
        out: dict[str, Any] = {
            "schema": "wrenchid.identify/1",
            "vehicle": self.vehicle.name,
            "identification": self.vehicle.identification,
            "modes": [],
        }
        for res in self.results:
            prefix = res.mode.replace("-", "_")
            out["modes"].append({
                "mode": res.mode,
                "parameters": [{"key": p.key, **p.to_dict()} for p in res.parameters],
                "fits": {
                    f.name: {**f.to_dict(),
                             "table": f"{prefix}_{f.frame}.parquet" if f.frame else None}
                    for f in res.fits
                },
                "tables": {name: f"{prefix}_{name}.parquet" for name in res.frames},
                "file_table": f"{prefix}_table.parquet" if res.table is not None else None,
                "data": [dd.to_dict() for dd in res.data],
                "warnings": list(res.warnings),
            })
        plain: dict[str, Any] = _plain(out)
        return plain


def _plain(obj: Any) -> Any:
    """Recursively turn numpy scalars/arrays and tuples into plain Python for YAML/JSON."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_plain(v) for v in obj.tolist()]
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        return _num(float(obj))
    return obj


def time_ranges(
    t: FloatArray, mask: NDArray[np.bool_], merge_gap_s: float = 1.0, limit: int = 50
) -> tuple[tuple[float, float], ...]:
    """The time ranges (s) where ``mask`` is True, merging gaps shorter than ``merge_gap_s``."""
    out: list[list[float]] = []
    for a, b in runs(mask):
        lo, hi = float(t[a]), float(t[b - 1])
        if out and lo - out[-1][1] <= merge_gap_s:
            out[-1][1] = hi
        else:
            out.append([lo, hi])
    if len(out) > limit:
        out = [[out[0][0], out[-1][1]]]
    return tuple((a, b) for a, b in out)


def estimates_from_fit(
    fit: LinearFit,
    fit_name: str,
    keys: Sequence[str],
    units: Sequence[str],
    priors: Sequence[float | None],
) -> list[ParameterEstimate]:
    """ParameterEstimates for the columns of a fit (one key, unit and prior per column)."""
    lo, hi = fit.interval(0.95)
    se = fit.se
    se0 = fit.se_naive
    out = []
    for j, key in enumerate(keys):
        out.append(ParameterEstimate(
            key=key,
            value=float(fit.theta[j]),
            std_error=float(se[j]),
            ci95=(float(lo[j]), float(hi[j])),
            unit=units[j],
            fit=fit_name,
            std_error_naive=float(se0[j]),
            prior=priors[j],
        ))
    return out


def scaled(est: ParameterEstimate, factor: float, key: str, unit: str,
           prior: float | None = None) -> ParameterEstimate:
    """A derived estimate ``factor × est`` (exact for linear conversions such as k_T → C_T)."""
    lo, hi = sorted((est.ci95[0] * factor, est.ci95[1] * factor))
    return replace(
        est,
        key=key,
        value=est.value * factor,
        std_error=est.std_error * abs(factor),
        ci95=(lo, hi),
        unit=unit,
        std_error_naive=None if est.std_error_naive is None else est.std_error_naive * abs(factor),
        prior=prior,
        derived_from=est.key,
    )


def method_record(fit: LinearFit, **extra: Any) -> dict[str, Any]:
    """The ``method`` mapping of a FitRecord from a LinearFit plus mode-specific entries."""
    inflation = fit.se / np.where(fit.se_naive > 0, fit.se_naive, np.nan)
    out: dict[str, Any] = {
        "estimator": "weighted least squares" if fit.loss == "linear"
        else f"iteratively reweighted least squares ({fit.loss} loss)",
        "standard_errors": "batch means over contiguous time blocks (sandwich), Student t "
                           "with each parameter's effective degrees of freedom",
        "blocks": fit.n_blocks,
        "dof": fit.dof,
        "dof_effective": {} if fit.dof_parameters is None else {
            n: _num(float(v), 3) for n, v in zip(fit.names, fit.dof_parameters, strict=True)
            if not n.startswith("tare[")},
        "block_samples": round(fit.block_samples, 1),
        "correlation_samples": round(fit.correlation_samples, 2),
        "se_inflation_vs_naive": {n: _num(float(v), 3) for n, v in zip(fit.names, inflation,
                                                                      strict=True)},
        "channel_sigma": {k: _num(v, 4) for k, v in fit.sigma.items()},
        "outlier_rows": fit.outliers,
    }
    out.update(extra)
    return out
