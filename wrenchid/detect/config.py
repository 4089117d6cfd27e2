"""The detector's settings (:class:`DetectorConfig`) and the names of the event kinds."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np
import scipy  # its submodules load on first use: readers of results never pay for them
from numpy.typing import NDArray

from wrenchid.errors import ConfigError
from wrenchid.frames import GRAVITY

if TYPE_CHECKING:
    from wrenchid.vehicle import DetectorSection, Vehicle

__all__ = [
    "EVENT_KINDS",
    "HIGHPASS_TYPES",
    "THRESHOLD_AUTOMATIC",
    "THRESHOLD_GIVEN",
    "THRESHOLD_OPTION",
    "THRESHOLD_VEHICLE",
    "DetectorConfig",
    "HighpassType",
    "with_vehicle_thresholds",
]

FloatArray = NDArray[np.float64]
ArrayLikeFloat = float | FloatArray

HighpassType = Literal["butter", "bessel"]
HIGHPASS_TYPES: tuple[str, ...] = get_args(HighpassType)
EVENT_KINDS: tuple[str, ...] = ("collision", "contact", "load", "wind", "takeoff", "landing")
"""Every event kind, in the order of the counts in ``run.json``."""

THRESHOLD_AUTOMATIC = "automatic from this flight"
"""Source of a threshold the detector took from the flight's own noise."""
THRESHOLD_GIVEN = "given"
"""Source of a threshold set in the :class:`DetectorConfig` (the caller says where from)."""
THRESHOLD_OPTION = "option"
"""Source of a threshold the user set for this run."""
THRESHOLD_VEHICLE = "vehicle file"
"""Source of a threshold from the vehicle file's ``detector:`` section."""


def _positive(name: str, value: object, unit: str, *, allow_zero: bool = False) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        v = float(value)  # type: ignore[arg-type]
        if v > 0 or (allow_zero and v == 0):
            return v
    what = "a non-negative" if allow_zero else "a positive"
    raise ConfigError(f"`detector` {name}: expected {what} number ({unit}), got {value!r}",
                      param="detector")


def _fail(name: str, expected: str, got: object) -> ConfigError:
    return ConfigError(f"`detector` {name}: expected {expected}, got {got!r}", param="detector")


@dataclass(frozen=True, eq=False)
class DetectorConfig:
    """Settings of the collision detector.

    Attributes:
        highpass: filter type H of (40): ``butter`` or ``bessel``.
        order: filter order (1-8).
        cutoff_hz: high-pass cutoff (Hz); must lie below the Nyquist frequency.
        f_c: per-axis CD thresholds f_c,i (N) of (40): one number for all axes, three numbers,
            or None to take k_σ times the free-flight noise.
        f_k: CD0/contact threshold on ‖f̂_e‖ (N) of (41), or None for the noise-based default.
        t_k: how long ‖f̂_e‖ must stay above f_k to be a contact, T_k (s); a step of the force
            held this long (after the estimator has settled) is a load.
        k_sigma: multiple of the noise spread used for thresholds left unset.
        floor_fraction: lowest automatic f_c as a fraction of the weight 𝓜g (f_k: twice it).
        noise_window: length (s) of the windows the noise statistics are taken in: the spread
            about each window's median, then the median over the windows, so that what the
            detector is to find (a load, a contact, an impact) cannot inflate its thresholds.
        release_ratio: an event ends when every signal drops below this fraction of its
            threshold (hysteresis), in (0, 1].
        min_separation: events closer than this are merged (s); inside an event, a new rise of
            the force at least this long after the previous onset starts a new collision.
        load_ratio: a step counts as held (a load) when the force it settles at is at least
            this fraction of its largest rise: an impact's force falls back, a load's stays.
        load_max_lean: largest angle (deg) of a load's force from the downward vertical (world,
            attitude known): a payload's weight pulls down, a surface that a vehicle is pressed
            against or held up by pushes sideways or up (a contact).
        landed_fraction: fraction of the weight the ground must carry to count as landed.
        landed_min_time: shortest landed or flying phase kept (s); shorter ones are merged.
        landed_max_speed: largest vertical speed while landed (m/s), when the velocity is known.
        landed_max_lean: largest angle (deg) of the external force from the vertical while
            landed: the ground pushes up, while a wall or an obstacle that holds up a vehicle
            pushes mostly sideways (friction carries at most μ times the normal force).
        ground_onset_fraction: a landed phase extends, on both sides, while the support force
            exceeds this fraction of the weight (or k_σ times its in-flight noise, if larger):
            its ends are the takeoff and landing times.
        aero_speed: a sustained force during which the vehicle moves against it faster than
            this (m/s, median; velocity known) is aerodynamic drag, ``wind``, not a contact.
        max_wind: with a drag model, a sustained force is aerodynamic only if the model's drag
            at the vehicle's speed plus this much wind (m/s) can be as large.
        touchdown_lookback: a landing is moved back to the earliest detector trigger up to
            this long before the ground phase (s) when the vehicle stays on the ground from
            then on: within ``touchdown_height`` (m) of its landed height when the position is
            known, vertically slower than ``landed_max_speed`` when only the velocity is, and
            at most 0.5 s back without either.
        settle_s: samples this long after the start and after each gap in the data cannot
            trigger events (s); None: five estimator time constants plus three high-pass time
            constants.
    """

    highpass: str = "butter"
    order: int = 2
    cutoff_hz: float = 2.0
    f_c: float | tuple[float, float, float] | None = None
    f_k: float | None = None
    t_k: float = 0.2
    k_sigma: float = 6.0
    floor_fraction: float = 0.02
    noise_window: float = 1.0
    release_ratio: float = 0.5
    min_separation: float = 0.25
    load_ratio: float = 0.7
    load_max_lean: float = 60.0
    landed_fraction: float = 0.3
    landed_min_time: float = 0.3
    landed_max_speed: float = 0.5
    landed_max_lean: float = 45.0
    ground_onset_fraction: float = 0.05
    aero_speed: float = 0.3
    max_wind: float = 10.0
    touchdown_lookback: float = 2.0
    touchdown_height: float = 0.05
    settle_s: float | None = None

    def __post_init__(self) -> None:
        if self.highpass not in HIGHPASS_TYPES:
            raise _fail("type", f"one of {', '.join(HIGHPASS_TYPES)}", self.highpass)
        if isinstance(self.order, bool) or not isinstance(self.order, int) or not (
                1 <= self.order <= 8):
            raise _fail("order", "an integer from 1 to 8", self.order)
        _positive("cutoff", self.cutoff_hz, "Hz")
        self._check_thresholds()
        _positive("t_k", self.t_k, "s", allow_zero=True)
        _positive("k_sigma", self.k_sigma, "multiples of the noise spread")
        _positive("floor_fraction", self.floor_fraction, "fraction of the weight",
                  allow_zero=True)
        _positive("noise_window", self.noise_window, "s")
        for name, value in (("release_ratio", self.release_ratio),
                            ("load_ratio", self.load_ratio)):
            if _positive(name, value, "fraction") > 1:
                raise _fail(name, "a number in (0, 1]", value)
        _positive("min_separation", self.min_separation, "s", allow_zero=True)
        lf = _positive("landed_fraction", self.landed_fraction, "fraction of the weight")
        if lf > 1:
            # the ground carries at most the weight: above it nothing would ever count as landed
            raise _fail("landed_fraction", "a fraction of the weight in (0, 1]", lf)
        _positive("landed_min_time", self.landed_min_time, "s", allow_zero=True)
        _positive("landed_max_speed", self.landed_max_speed, "m/s")
        g = _positive("ground_onset_fraction", self.ground_onset_fraction,
                      "fraction of the weight")
        _positive("aero_speed", self.aero_speed, "m/s")
        _positive("max_wind", self.max_wind, "m/s", allow_zero=True)
        lean = _positive("landed_max_lean", self.landed_max_lean, "deg")
        if lean >= 90.0:
            raise _fail("landed_max_lean", "an angle below 90 deg", lean)
        if _positive("load_max_lean", self.load_max_lean, "deg") > 180.0:
            raise _fail("load_max_lean", "an angle of at most 180 deg", self.load_max_lean)
        _positive("touchdown_lookback", self.touchdown_lookback, "s", allow_zero=True)
        _positive("touchdown_height", self.touchdown_height, "m")
        if g >= self.landed_fraction:
            raise _fail("ground_onset_fraction",
                        f"less than landed_fraction ({self.landed_fraction})", g)
        if self.settle_s is not None:
            _positive("settle_s", self.settle_s, "s", allow_zero=True)

    def _check_thresholds(self) -> None:
        if self.f_c is not None:
            vals = self.f_c if isinstance(self.f_c, tuple | list) else (self.f_c,) * 3
            if len(vals) != 3:
                raise _fail("f_c", "1 or 3 thresholds (N)", f"{len(vals)} values")
            object.__setattr__(self, "f_c", tuple(_positive("f_c", v, "N") for v in vals))
        if self.f_k is not None:
            object.__setattr__(self, "f_k", _positive("f_k", self.f_k, "N"))

    @classmethod
    def for_vehicle(cls, vehicle: Vehicle, fc_fraction: float = 0.1, fk_fraction: float = 0.2,
                    **kwargs: Any) -> DetectorConfig:
        """Explicit thresholds as fractions of the weight, for online use without a log.

        The defaults give f_c = 0.1 𝓜g per axis (the paper's Fig. 18 used 0.6 N on a 0.55 kg
        vehicle) and f_k = 0.2 𝓜g.
        """
        w = float(vehicle.mass) * GRAVITY
        return cls(f_c=(fc_fraction * w,) * 3, f_k=fk_fraction * w, **kwargs)

    @property
    def thresholds_set(self) -> bool:
        """Whether both f_c and f_k are explicit."""
        return self.f_c is not None and self.f_k is not None

    @property
    def f_c_vector(self) -> FloatArray | None:
        """(3,) f_c (N), or None."""
        return None if self.f_c is None else np.array(self.f_c, dtype=float)

    def highpass_coefficients(self, dt: float) -> tuple[FloatArray, FloatArray]:
        """``(b, a)`` of the discrete high-pass H for sample interval ``dt`` (s)."""
        fs = 1.0 / dt
        if self.cutoff_hz >= 0.5 * fs:
            raise _fail("cutoff", f"a cutoff below the Nyquist frequency ({0.5 * fs:g} Hz at "
                        "this sample rate)", f"{self.cutoff_hz:g} Hz")
        b, a = scipy.signal.iirfilter(self.order, self.cutoff_hz, btype="highpass",
                                      ftype=self.highpass, fs=fs, output="ba")
        b = np.asarray(b, dtype=float) / a[0]
        a = np.asarray(a, dtype=float) / a[0]
        return b, a

    def contact_samples(self, dt: float) -> int:
        """T_k in samples (at least 1)."""
        return max(1, round(self.t_k / dt))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings."""
        return {
            "highpass": self.highpass, "order": self.order, "cutoff_hz": self.cutoff_hz,
            "f_c": list(self.f_c) if isinstance(self.f_c, tuple) else self.f_c,
            "f_k": self.f_k, "t_k": self.t_k, "k_sigma": self.k_sigma,
            "floor_fraction": self.floor_fraction, "noise_window": self.noise_window,
            "release_ratio": self.release_ratio, "min_separation": self.min_separation,
            "load_ratio": self.load_ratio, "load_max_lean": self.load_max_lean,
            "landed_fraction": self.landed_fraction,
            "landed_min_time": self.landed_min_time, "landed_max_speed": self.landed_max_speed,
            "landed_max_lean": self.landed_max_lean,
            "ground_onset_fraction": self.ground_onset_fraction,
            "aero_speed": self.aero_speed, "max_wind": self.max_wind,
            "touchdown_lookback": self.touchdown_lookback,
            "touchdown_height": self.touchdown_height, "settle_s": self.settle_s,
        }


def _section_mismatch(cfg: DetectorConfig, section: DetectorSection,
                      k_force: NDArray[np.float64]) -> str | None:
    """What differs between the filter and gain a section was measured with and these."""
    if section.highpass is not None and section.highpass != cfg.highpass:
        return f"high-pass {section.highpass}, not {cfg.highpass}"
    if section.order is not None and section.order != cfg.order:
        return f"high-pass order {section.order}, not {cfg.order}"
    if section.cutoff_hz is not None and not math.isclose(section.cutoff_hz, cfg.cutoff_hz,
                                                          rel_tol=1e-6):
        return f"cutoff {section.cutoff_hz:g} Hz, not {cfg.cutoff_hz:g} Hz"
    if section.k_force is not None and not np.allclose(section.k_force, k_force, rtol=1e-6):
        return (f"K_I,f {[float(x) for x in section.k_force]} 1/s, not "
                f"{[float(x) for x in k_force]} 1/s")
    return None


def with_vehicle_thresholds(cfg: DetectorConfig, vehicle: Vehicle, k_force: ArrayLikeFloat
                            ) -> tuple[DetectorConfig, dict[str, str], list[str]]:
    """The thresholds a run uses: those set in ``cfg`` (``option``), else the vehicle file's
    ``detector:`` section (``vehicle file``) when it was measured with the same high-pass and
    force gain, else none (the detector takes them from the flight).

    Args:
        cfg: the run's settings.
        vehicle: the vehicle, with its ``detector`` section or None.
        k_force: (3,) the run's force-estimator gains K_I,f (1/s).

    Returns:
        ``(settings, {"f_c": source, "f_k": source} for the thresholds set, notes)``: the notes
        say why a section was not used.
    """
    sources = {k: THRESHOLD_OPTION for k in ("f_c", "f_k") if getattr(cfg, k) is not None}
    section = vehicle.detector
    if section is None or len(sources) == 2:
        return cfg, sources, []
    why = _section_mismatch(cfg, section, np.broadcast_to(np.asarray(k_force, float), (3,)))
    if why is not None:
        return cfg, sources, [
            f"the vehicle file's detector thresholds were measured with {why}: not used, "
            "thresholds from this flight instead (run wrenchid calibrate with these settings)"]
    kw: dict[str, Any] = {}
    if cfg.f_c is None and section.f_c is not None:
        kw["f_c"] = tuple(float(x) for x in section.f_c)
        sources["f_c"] = THRESHOLD_VEHICLE
    if cfg.f_k is None and section.f_k is not None:
        kw["f_k"] = float(section.f_k)
        sources["f_k"] = THRESHOLD_VEHICLE
    return (replace(cfg, **kw) if kw else cfg), sources, []
