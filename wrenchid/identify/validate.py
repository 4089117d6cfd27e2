"""Stages 3 and 4 of every identification mode: the fit and its validation.

Every model is fitted by :func:`~wrenchid.identify.regression.fit_linear` (weighted least
squares, robust loss, sandwich standard errors, Student-t intervals) on everything outside the
held-out block, then judged on both parts: R², RMS residual and condition number on the fitted
rows, R² and RMS on the held-out block (:func:`fit_validated`). :func:`fit_record` turns that
into the :class:`~wrenchid.identify.result.FitRecord` the vehicle file and the report carry, and
:func:`channel_table` into the report table of the signals (measured, predicted, residual per
channel).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wrenchid.identify.provenance import rounded
from wrenchid.identify.regression import Design, FitQuality, LinearFit, fit_linear, quality
from wrenchid.identify.result import FitRecord

__all__ = ["Validated", "channel_table", "fit_record", "fit_validated", "method_record",
           "stack_logs", "validated"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Validated:
    """A fit with its quality on the fitted rows and on the held-out block.

    Attributes:
        fit: the LinearFit.
        fitted: quality on the fitted rows (with the fit's condition number).
        held_out: quality on the held-out rows, or None without any.
    """

    fit: LinearFit
    fitted: FitQuality
    held_out: FitQuality | None


def validated(fit: LinearFit, fitted: Design, held: Design) -> Validated:
    """``fit`` judged on the rows ``fitted`` and ``held`` (held out)."""
    return Validated(fit, quality(fitted, fit.theta, fit.condition_number),
                     quality(held, fit.theta) if held.n_rows else None)


def fit_validated(design: Design, hold: BoolArray, *, loss: str, context: str,
                  primary: int | None = None, upstream_cov: FloatArray | None = None,
                  scored: BoolArray | None = None) -> Validated:
    """Fit ``design`` outside the held-out rows ``hold`` and validate it.

    Args:
        design: the stacked equations of every log.
        hold: (m,) rows of the held-out block.
        loss, context, primary, upstream_cov: as for
            :func:`~wrenchid.identify.regression.fit_linear`.
        scored: (m,) the rows the qualities are computed on (default every row), e.g. only
            the channels and samples the model explains when nuisance rows are fitted too.
    """
    fit = fit_linear(design.subset(~hold), loss=loss, context=context, primary=primary,
                     upstream_cov=upstream_cov)
    rows = np.ones(design.n_rows, dtype=bool) if scored is None else scored
    return validated(fit, design.subset(rows & ~hold), design.subset(rows & hold))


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
            n: rounded(float(v), 3) for n, v in zip(fit.names, fit.dof_parameters, strict=True)
            if not n.startswith("tare[")},
        "block_samples": round(fit.block_samples, 1),
        "correlation_samples": round(fit.correlation_samples, 2),
        "se_inflation_vs_naive": {n: rounded(float(v), 3)
                                  for n, v in zip(fit.names, inflation, strict=True)},
        "channel_sigma": {k: rounded(v, 4) for k, v in fit.sigma.items()},
        "outlier_rows": fit.outliers,
    }
    out.update(extra)
    return out


def fit_record(name: str, description: str, parameters: Sequence[str], v: Validated,
               frame: str | None, **method: Any) -> FitRecord:
    """The FitRecord of a validated fit; ``method`` adds the mode's entries to its method."""
    return FitRecord(name=name, description=description, parameters=tuple(parameters),
                     fit=v.fitted, holdout=v.held_out, method=method_record(v.fit, **method),
                     frame=frame)


def channel_table(design: Design, measured: FloatArray, predicted: FloatArray,
                  per_row: Mapping[str, NDArray[Any]]) -> tuple[dict[str, object], int]:
    """The wide report table of a fit: one row per sample, ``t``, ``log``, the ``per_row``
    columns (values per design row, taken at each sample's first row), then per channel
    ``<ch>_measured``, ``<ch>_predicted``, ``<ch>_residual`` (NaN where a sample has no row of
    that channel). Returns the columns and the number of samples."""
    uniq, first = np.unique(design.sample, return_index=True)
    pos = np.searchsorted(uniq, design.sample)
    table: dict[str, object] = {"t": design.time[first], "log": design.log[first]}
    for name, values in per_row.items():
        table[name] = values[first]
    for c in np.unique(design.channel):
        name = design.channels[int(c)]
        sel = design.channel == c
        meas = np.full(uniq.size, np.nan)
        prd = np.full(uniq.size, np.nan)
        meas[pos[sel]] = measured[sel]
        prd[pos[sel]] = predicted[sel]
        table[f"{name}_measured"] = meas
        table[f"{name}_predicted"] = prd
        table[f"{name}_residual"] = meas - prd
    return table, int(uniq.size)


def stack_logs(parts: Sequence[tuple[Design, BoolArray]]) -> tuple[Design, BoolArray]:
    """The designs of several logs stacked, and the held-out flag of every row.

    Args:
        parts: per log, its design and the held-out flag of each of its samples (the design's
            rows are sample-major, the same number of channels per sample).
    """
    design = Design.stack([d for d, _ in parts])
    hold = np.concatenate([np.repeat(h, d.n_rows // h.size) for d, h in parts])
    return design, hold
