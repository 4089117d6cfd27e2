"""The last stage of every identification mode: what data went in, with which options.

:class:`DataUsed` records each log (its path and sha256, the time ranges fitted and held out,
the samples excluded and why); :func:`identification_section` is the ``identification``
mapping the vehicle file receives (tool, options, the method of the standard errors, every
estimate and fit, the data and the warnings).
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from wrenchid import __version__
from wrenchid.align import Flight
from wrenchid.digest import file_sha256
from wrenchid.identify.signals import runs

if TYPE_CHECKING:
    from wrenchid.identify.api import IdentifyOptions
    from wrenchid.identify.result import ModeResult

__all__ = [
    "STANDARD_ERRORS",
    "DataUsed",
    "UsedLog",
    "data_used",
    "identification_section",
    "mode_findings",
    "plain",
    "rounded",
    "time_ranges",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

STANDARD_ERRORS = (
    "standard errors from the residuals through the sandwich (XᵀWX)⁻¹ Ω (XᵀWX)⁻¹, with Ω the "
    "batch-means estimate over contiguous time blocks at least four integrated "
    "autocorrelation times long (autocorrelated residuals), never below the textbook "
    "σ²(XᵀWX)⁻¹; 95 % intervals from Student's t with each parameter's effective degrees of "
    "freedom (Satterthwaite over the blocks' contributions, at most blocks − 1); "
    "regressors built from noisy measurements are bias-compensated (errors in variables)"
)
"""How every standard error is obtained, in words (written into the vehicle file)."""


def rounded(x: float | None, digits: int = 8) -> float | None:
    """A plain float rounded to ``digits`` significant digits (None and non-finite kept)."""
    if x is None:
        return None
    v = float(x)
    if not math.isfinite(v) or v == 0.0:
        return v
    return float(f"{v:.{digits}g}")


def plain(obj: Any) -> Any:
    """Recursively turn numpy scalars/arrays and tuples into plain Python for YAML/JSON
    (floats rounded to 8 significant digits)."""
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [plain(v) for v in obj.tolist()]
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        return rounded(float(obj))
    return obj


def time_ranges(
    t: FloatArray, mask: BoolArray, merge_gap_s: float = 1.0, limit: int = 50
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
            "duration_s": rounded(self.duration_s, 6),
            "fit_ranges_s": [[rounded(a, 6), rounded(b, 6)] for a, b in self.fit_ranges_s],
            "holdout_ranges_s": [[rounded(a, 6), rounded(b, 6)]
                                 for a, b in self.holdout_ranges_s],
            "samples_fit": self.samples_fit,
            "samples_holdout": self.samples_holdout,
            "excluded": {k: int(v) for k, v in self.excluded.items()},
        }

    @classmethod
    def of_log(cls, flight: Flight, fmt: str, mode: str, t: FloatArray, fitted: BoolArray,
               hold: BoolArray, excluded: Mapping[str, int]) -> DataUsed:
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


class UsedLog(Protocol):
    """What the provenance stage needs of a prepared log."""

    @property
    def index(self) -> int:
        """Position of the log in the mode's input."""

    @property
    def flight(self) -> Flight:
        """The aligned log."""

    @property
    def t(self) -> FloatArray:
        """(n,) the samples the fits saw (s)."""

    @property
    def use(self) -> BoolArray:
        """(n,) usable samples (fitted or held out)."""

    @property
    def hold(self) -> BoolArray:
        """(n,) the held-out block."""

    @property
    def excluded(self) -> Mapping[str, int]:
        """Samples excluded, by reason."""


def data_used(logs: Sequence[UsedLog], formats: Sequence[str] | None,
              mode: str) -> tuple[DataUsed, ...]:
    """The provenance of each log of a mode (``formats``: the reader format of each log)."""
    return tuple(
        DataUsed.of_log(lg.flight, formats[lg.index] if formats is not None else "", mode,
                        lg.t, lg.use & ~lg.hold, lg.hold, lg.excluded)
        for lg in logs)


def mode_findings(res: ModeResult) -> dict[str, Any]:
    """The rotor effectiveness, hover check and other findings of a mode, for the
    identification section and identify.json (empty for modes without them)."""
    out: dict[str, Any] = dict(res.findings)
    if res.rotors:
        out["rotor_effectiveness"] = [r.to_dict() for r in res.rotors]
    if res.hover:
        out["hover"] = [h.to_dict() for h in res.hover]
    return out


def identification_section(results: Sequence[ModeResult], options: IdentifyOptions
                           ) -> dict[str, Any]:
    """The ``identification`` mapping written into the vehicle file."""
    params: dict[str, Any] = {}
    for r in results:
        for p in r.parameters:
            params[p.key] = p.to_dict()
    fits: dict[str, Any] = {}
    for r in results:
        for f in r.fits:
            fits[f.name] = f.to_dict()
    out = {
        "tool": f"wrenchid {__version__}",
        "created": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
        "modes": [r.mode for r in results],
        "options": {
            "holdout": options.holdout, "loss": options.loss, "cutoff_hz": options.cutoff_hz,
            "rotor_inertia": options.rotor_inertia, "tare": options.tare,
            "inertia": options.inertia, "hover": options.hover, "cog": options.cog,
            "cog_torque": options.cog_torque,
        },
        "standard_errors": STANDARD_ERRORS,
        "parameters": params,
        "fits": fits,
        "data": [d.to_dict() for r in results for d in r.data],
        "warnings": [w for r in results for w in r.warnings],
    }
    for r in results:
        found = mode_findings(r)
        if found:
            out[r.mode.replace("-", "_")] = found
    section: dict[str, Any] = plain(out)
    return section
