"""What an identification returns: parameter estimates, fit records, the per-mode results.

:class:`IdentificationResult` holds the updated :class:`~wrenchid.vehicle.Vehicle` (identified
values filled in and an ``identification`` section) and the per-mode results, and writes the
vehicle file and the report-data directory (layout in docs/identify.md) together.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.digest import file_sha256
from wrenchid.fileio import Transaction
from wrenchid.identify.provenance import DataUsed, mode_findings, plain, rounded, time_ranges
from wrenchid.identify.regression import FitQuality, LinearFit
from wrenchid.vehicle import Vehicle, k_q_to_c_q, k_t_to_c_t

__all__ = [
    "PROPULSION_UNITS",
    "DataUsed",
    "FitRecord",
    "HoverCheck",
    "IdentificationResult",
    "ModeResult",
    "ParameterEstimate",
    "RotorEffectiveness",
    "estimates_from_fit",
    "file_sha256",
    "group_diameter",
    "mode_findings",
    "nondimensional",
    "scaled",
    "time_ranges",
]

FloatArray = NDArray[np.float64]

PROPULSION_UNITS = {"k_t": "N/(rad/s)²", "k_q": "N·m/(rad/s)²", "i_r": "kg·m²", "k_q0": "N·m/A",
                    "k_q1": "N·m/A²", "c_t": "1", "c_q": "1"}
"""Units of the per-group propulsion parameters, by key."""


@dataclass(frozen=True)
class ParameterEstimate:
    """One identified parameter.

    Attributes:
        key: where it goes in the vehicle file: ``propulsion.<group>.<k_t|k_q|c_t|c_q|i_r|k_q0|
            k_q1>``, ``inertia.<xx|yy|zz|xy|xz|yz>``, ``cog.<x|y|z>``, ``drag.<x|y|z>``,
            ``rotor_drag`` or ``mass``.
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
            "value": rounded(self.value),
            "unit": self.unit,
            "std_error": rounded(self.std_error, 4),
            "ci95": [rounded(self.ci95[0]), rounded(self.ci95[1])],
            "fit": self.fit,
        }
        if self.std_error_naive is not None:
            out["std_error_naive"] = rounded(self.std_error_naive, 4)
        if self.prior is not None:
            out["prior"] = rounded(self.prior)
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
            "method": plain(dict(self.method)),
        }


@dataclass(frozen=True)
class RotorEffectiveness:
    """The relative thrust factor η_i of one rotor (mean 1 over the rotors).

    Attributes:
        rotor: index in the vehicle file (0-based).
        eta: η_i, the rotor's thrust over that of the mean rotor at the same command.
        std_error: its standard error.
        ci95: its 95 % interval.
        weakness: 1 − η_i / mean of the other rotors' η (positive: weaker than the others).
        weakness_ci95: the 95 % interval of the weakness.
        flagged: a likely propulsion fault: weaker than the others by more than the threshold,
            with an interval that excludes the threshold's half.
    """

    rotor: int
    eta: float
    std_error: float
    ci95: tuple[float, float]
    weakness: float
    weakness_ci95: tuple[float, float]
    flagged: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for YAML/JSON."""
        return {"rotor": self.rotor, "eta": rounded(self.eta, 6),
                "std_error": rounded(self.std_error, 4),
                "ci95": [rounded(self.ci95[0], 6), rounded(self.ci95[1], 6)],
                "weakness": rounded(self.weakness, 6),
                "weakness_ci95": [rounded(self.weakness_ci95[0], 6),
                                  rounded(self.weakness_ci95[1], 6)],
                "flagged": self.flagged}


@dataclass(frozen=True)
class HoverCheck:
    """The hover command the identified thrust model implies, against the autopilot's own.

    Attributes:
        log: the log.
        implied: the command at which the model's thrust carries the weight, in the units of
            the autopilot's estimate.
        autopilot: the autopilot's latest in-flight hover estimate (``hover_throttle``), or None.
        source: where ``autopilot`` comes from (e.g. ``hover_thrust_estimate``, ``CTUN.ThH``).
        parameter: the autopilot's hover parameter (name, value) from the log, or None.
        units: what the numbers are (e.g. normalised collective thrust).
        note: how the units were matched.
    """

    log: str
    implied: float
    autopilot: float | None
    source: str
    parameter: tuple[str, float] | None
    units: str
    note: str = ""

    @property
    def difference(self) -> float | None:
        """(implied − autopilot) / autopilot, or None without an autopilot estimate."""
        if self.autopilot is None or self.autopilot == 0:
            return None
        return (self.implied - self.autopilot) / self.autopilot

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for YAML/JSON."""
        return {"log": self.log, "implied": rounded(self.implied, 6),
                "autopilot": rounded(self.autopilot, 6), "source": self.source,
                "difference": rounded(self.difference, 4),
                "parameter": None if self.parameter is None else
                {"name": self.parameter[0], "value": rounded(self.parameter[1], 6)},
                "units": self.units, "note": self.note}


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
        rotors: flight with motor commands only: the per-rotor effectiveness η.
        hover: flight with motor commands only: the implied hover command per log.
        findings: other results for the identification section (e.g. the propulsion model
            of command-only flights, the rotor effectiveness summary).
    """

    mode: str
    parameters: tuple[ParameterEstimate, ...]
    fits: tuple[FitRecord, ...]
    data: tuple[DataUsed, ...]
    frames: Mapping[str, pd.DataFrame] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    table: pd.DataFrame | None = None
    rotors: tuple[RotorEffectiveness, ...] = ()
    hover: tuple[HoverCheck, ...] = ()
    findings: Mapping[str, Any] = field(default_factory=dict)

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
        self.write(path)

    def write(self, vehicle_path: str | Path, report_dir: str | Path | None = None
              ) -> list[Path]:
        """Write the vehicle file and, with ``report_dir``, the report data
        (:meth:`write_report_data`) as one transaction: every file or, on any failure, none.

        Returns:
            The paths written.

        Raises:
            OutputError: a file cannot be written (nothing is left behind).
        """
        with Transaction() as tx:
            tx.write_text(vehicle_path, self.vehicle.to_yaml())
            if report_dir is not None:
                self._report_files(tx, Path(report_dir))
        return tx.targets

    def summary_rows(self) -> list[list[str]]:
        """Rows (key, value, std error, 95 % interval, unit, prior) for printing. An estimate
        that was not written (and is not derived from one that was) shows ``kept prior`` as
        its value: what the vehicle file holds is the prior."""
        rows = []
        for p in self.parameters:
            kept = not p.applied and p.derived_from is None
            rows.append([
                p.key,
                "kept prior" if kept else f"{p.value:.5g}",
                f"{p.std_error:.2g}",
                f"[{p.ci95[0]:.5g}, {p.ci95[1]:.5g}]",
                p.unit,
                "" if p.prior is None else f"{p.prior:.5g}",
            ])
        return rows

    def write_report_data(self, directory: str | Path) -> list[Path]:
        """Write ``identify.json`` and one parquet per report table into ``directory`` (created
        when missing), as one transaction: every file or, on any failure, none.

        Returns:
            The paths written.

        Raises:
            OutputError: a file cannot be written (nothing is left behind).
        """
        with Transaction() as tx:
            self._report_files(tx, Path(directory))
        return tx.targets

    def _report_files(self, tx: Transaction, d: Path) -> None:
        """Add the report-data files to the transaction ``tx``."""
        manifest = self.report_manifest()
        for res in self.results:
            prefix = res.mode.replace("-", "_")
            for name, frame in res.frames.items():
                frame.to_parquet(tx.reserve(d / f"{prefix}_{name}.parquet"), index=False)
            if res.table is not None:
                res.table.to_parquet(tx.reserve(d / f"{prefix}_table.parquet"), index=False)
                res.table.to_csv(tx.reserve(d / f"{prefix}_table.csv"), index=False)
        tx.write_json(d / "identify.json", manifest)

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
                **mode_findings(res),
            })
        manifest: dict[str, Any] = plain(out)
        return manifest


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


def group_diameter(vehicle: Vehicle, group: str) -> float | None:
    """The propeller diameter (m) of a group, when all its rotors have the same one."""
    ds = {vehicle.rotors[i].diameter for i in vehicle.group_index(group)}
    if len(ds) != 1:
        return None
    d = next(iter(ds))
    return None if d is None else float(d)


def nondimensional(params: Sequence[ParameterEstimate], vehicle: Vehicle
                   ) -> list[ParameterEstimate]:
    """C_T and C_Q (rev/s convention, ``T = C_T ρ n² D⁴``) of every k_T and k_Q estimate among
    ``params`` whose group has one propeller diameter, in the order of ``params``."""
    out = []
    rho = vehicle.air_density
    for p in params:
        _, g, k = p.key.split(".") if p.key.count(".") == 2 else ("", "", "")
        if k not in ("k_t", "k_q"):
            continue
        dia = group_diameter(vehicle, g)
        if dia is None:
            continue
        conv = k_t_to_c_t if k == "k_t" else k_q_to_c_q
        prior = None if p.prior is None else conv(p.prior, rho, dia)
        key = f"propulsion.{g}.{'c_t' if k == 'k_t' else 'c_q'}"
        out.append(scaled(p, conv(1.0, rho, dia), key, "1", prior))
    return out
