"""Collision detection, contact, takeoff and landing: section VI-A and VI-D of the paper.

Per-sample signals, computed from the estimated external force f̂_e (body FRD):

* ``hp``: the high-pass-filtered force H(f̂_e), a discrete IIR (Butterworth or Bessel, from
  :func:`scipy.signal.iirfilter`) started at rest.
* ``cd``: the collision-detection signal of (40), true when some axis has |H(f̂_e,i)| > f_c,i.
  The paper writes H(|f̂_e,i|); the magnitude is taken after the filter here, because filtering
  |f̂_e,i| rectifies a slowly reversing wind force into a spurious high-frequency edge.
* ``cd0``: the threshold signal of (41), ‖f̂_e‖ ≥ f_k.
* ``contact``: ‖f̂_e‖ ≥ f_k without interruption for at least T_k.

:class:`StreamingDetector` produces them one sample at a time (the simulator's reflexes);
:func:`detect` produces the same values vectorised (:func:`scipy.signal.lfilter`, the same
coefficients and initial state) and then segments the flight into events:

* ``takeoff`` / ``landing``: the vehicle is on the ground while the ground carries a sizeable part
  of its weight, i.e. the world-frame vertical estimated force −(R f̂_e)_z exceeds
  ``landed_fraction`` 𝓜g (§VI-D: "the steady-state external force acting on the robot is its
  weight"), sustained for ``landed_min_time`` and, when the velocity is known, with a small
  vertical speed; the phase then extends on both sides while the support force stays above an
  onset level (``ground_onset_fraction`` 𝓜g, or k_σ times its in-flight noise), and its ends are
  the landing and takeoff times. A vehicle that touches down at hover thrust loads the ground
  only when its motors slow down: the landing is moved back to the first detector trigger (the
  touch) after which the vehicle stays at its landed height. The touchdown impact and the
  filter transients after lift-off are part of the ground phase, not flight events.
* in flight, hysteresis segmentation: an event is a run of samples above the *release* level
  (``release_ratio`` × the threshold) that contains a sample above the threshold; events closer
  than ``min_separation`` are merged. ``collision`` events come from the high-pass signal (cd of
  (40): a high-frequency force onset); ``contact`` and ``wind`` events from the force magnitude
  (cd0 of (41)), separately, so that a slow force does not swallow an impact during it: a run
  in which the contact signal fired (a force held above f_k for T_k) is a ``contact``, a
  shorter one a low-frequency disturbance, ``wind``.

Thresholds left unset are taken from the free-flight noise: f_c,i = k_σ σ_i with σ_i the robust
(median absolute deviation) spread of hp_i in flight, and f_k = median‖f̂_e‖ + k_σ σ_‖f̂‖, each
at least ``floor_fraction`` (f_c) or twice that (f_k) of the weight when the mass is known.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import iirfilter, lfilter

from wrenchid.errors import ConfigError, DataError
from wrenchid.frames import GRAVITY, quat_rotate

if TYPE_CHECKING:
    from wrenchid.estimate import WrenchEstimate
    from wrenchid.vehicle import Vehicle

__all__ = [
    "EVENT_KINDS",
    "HIGHPASS_TYPES",
    "Detection",
    "DetectorConfig",
    "DetectorSample",
    "Event",
    "HighpassType",
    "StreamingDetector",
    "detect",
    "detector_signals",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

HighpassType = Literal["butter", "bessel"]
HIGHPASS_TYPES: tuple[str, ...] = get_args(HighpassType)
EVENT_KINDS: tuple[str, ...] = ("collision", "contact", "wind", "takeoff", "landing")

_MAD_TO_SIGMA = 1.482602218505602


def _positive(name: str, value: object, unit: str, *, allow_zero: bool = False) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        v = float(value)  # type: ignore[arg-type]
        if v > 0 or (allow_zero and v == 0):
            return v
    what = "a non-negative" if allow_zero else "a positive"
    raise ConfigError(f"detector {name}: expected {what} number ({unit}), got {value!r}")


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
        t_k: how long ‖f̂_e‖ must stay above f_k to be a contact, T_k (s).
        k_sigma: multiple of the noise spread used for thresholds left unset.
        floor_fraction: lowest automatic f_c as a fraction of the weight 𝓜g (f_k: twice it).
        release_ratio: an event ends when every signal drops below this fraction of its
            threshold (hysteresis), in (0, 1].
        min_separation: events closer than this are merged (s).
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
    release_ratio: float = 0.5
    min_separation: float = 0.25
    landed_fraction: float = 0.3
    landed_min_time: float = 0.3
    landed_max_speed: float = 0.5
    landed_max_lean: float = 45.0
    ground_onset_fraction: float = 0.05
    aero_speed: float = 0.3
    touchdown_lookback: float = 2.0
    touchdown_height: float = 0.05
    settle_s: float | None = None

    def __post_init__(self) -> None:
        if self.highpass not in HIGHPASS_TYPES:
            raise ConfigError(f"detector type: expected one of {', '.join(HIGHPASS_TYPES)}, "
                              f"got {self.highpass!r}")
        if isinstance(self.order, bool) or not isinstance(self.order, int) or not (
                1 <= self.order <= 8):
            raise ConfigError(f"detector order: expected an integer from 1 to 8, got "
                              f"{self.order!r}")
        _positive("cutoff", self.cutoff_hz, "Hz")
        if self.f_c is not None:
            vals = self.f_c if isinstance(self.f_c, tuple | list) else (self.f_c,) * 3
            if len(vals) != 3:
                raise ConfigError(f"detector f_c: expected 1 or 3 thresholds (N), got "
                                  f"{len(vals)}")
            object.__setattr__(self, "f_c", tuple(_positive("f_c", v, "N") for v in vals))
        if self.f_k is not None:
            object.__setattr__(self, "f_k", _positive("f_k", self.f_k, "N"))
        _positive("t_k", self.t_k, "s", allow_zero=True)
        _positive("k_sigma", self.k_sigma, "multiples of the noise spread")
        _positive("floor_fraction", self.floor_fraction, "fraction of the weight",
                  allow_zero=True)
        r = _positive("release_ratio", self.release_ratio, "fraction of the thresholds")
        if r > 1:
            raise ConfigError(f"detector release_ratio: expected a number in (0, 1], got {r}")
        _positive("min_separation", self.min_separation, "s", allow_zero=True)
        lf = _positive("landed_fraction", self.landed_fraction, "fraction of the weight")
        if lf > 1:
            # the ground carries at most the weight: above it nothing would ever count as landed
            raise ConfigError(f"detector landed_fraction: expected a fraction of the weight in "
                              f"(0, 1], got {lf}")
        _positive("landed_min_time", self.landed_min_time, "s", allow_zero=True)
        _positive("landed_max_speed", self.landed_max_speed, "m/s")
        g = _positive("ground_onset_fraction", self.ground_onset_fraction,
                      "fraction of the weight")
        _positive("aero_speed", self.aero_speed, "m/s")
        lean = _positive("landed_max_lean", self.landed_max_lean, "deg")
        if lean >= 90.0:
            raise ConfigError(f"detector landed_max_lean: expected an angle below 90 deg, got "
                              f"{lean}")
        _positive("touchdown_lookback", self.touchdown_lookback, "s", allow_zero=True)
        _positive("touchdown_height", self.touchdown_height, "m")
        if g >= self.landed_fraction:
            raise ConfigError(f"detector ground_onset_fraction: expected less than "
                              f"landed_fraction ({self.landed_fraction}), got {g}")
        if self.settle_s is not None:
            _positive("settle_s", self.settle_s, "s", allow_zero=True)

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
            raise ConfigError(
                f"detector cutoff: expected a cutoff below the Nyquist frequency "
                f"({0.5 * fs:g} Hz at this sample rate), got {self.cutoff_hz:g} Hz"
            )
        b, a = iirfilter(self.order, self.cutoff_hz, btype="highpass", ftype=self.highpass,
                         fs=fs, output="ba")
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
            "floor_fraction": self.floor_fraction, "release_ratio": self.release_ratio,
            "min_separation": self.min_separation, "landed_fraction": self.landed_fraction,
            "landed_min_time": self.landed_min_time, "landed_max_speed": self.landed_max_speed,
            "landed_max_lean": self.landed_max_lean,
            "ground_onset_fraction": self.ground_onset_fraction,
            "aero_speed": self.aero_speed, "touchdown_lookback": self.touchdown_lookback,
            "touchdown_height": self.touchdown_height, "settle_s": self.settle_s,
        }


@dataclass(frozen=True, slots=True, eq=False)
class DetectorSample:
    """The detector output at one sample.

    Attributes:
        hp: (3,) high-pass-filtered force H(f̂_e) (N, body FRD).
        cd: CD of (40).
        cd0: CD0 of (41).
        contact: ‖f̂_e‖ ≥ f_k for at least T_k.
    """

    hp: FloatArray
    cd: bool
    cd0: bool
    contact: bool


class StreamingDetector:
    """The detector run one sample at a time; the same signals as :func:`detect`.

    Args:
        config: settings with explicit ``f_c`` and ``f_k`` (see :meth:`DetectorConfig.for_vehicle`).
        dt: sample interval (s).
    """

    def __init__(self, config: DetectorConfig, dt: float) -> None:
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt: expected a positive sample interval (s), got {dt!r}")
        if config.f_c is None or config.f_k is None:
            raise ConfigError(
                "StreamingDetector: expected explicit thresholds f_c and f_k (N), got none; use "
                "DetectorConfig.for_vehicle(vehicle) or give f_c= and f_k="
            )
        self.config = config
        self.dt = float(dt)
        b, a = config.highpass_coefficients(self.dt)
        self._b = b.tolist()
        self._a = a.tolist()
        assert isinstance(config.f_c, tuple)
        self._fc = [float(x) for x in config.f_c]
        self._fk = float(config.f_k)
        self._nk = config.contact_samples(self.dt)
        self.reset()

    def reset(self) -> None:
        """Filter at rest, contact timer cleared."""
        n = len(self._a) - 1
        self._z = [[0.0] * n for _ in range(3)]
        self._count = 0

    def step(self, f_e_hat: ArrayLike) -> DetectorSample:
        """Advance by one sample of the estimated force (3,) (N, body FRD)."""
        f = [float(x) for x in np.asarray(f_e_hat, dtype=float).reshape(-1).tolist()] \
            if not isinstance(f_e_hat, list | tuple) else [float(x) for x in f_e_hat]
        if len(f) != 3:
            raise DataError(f"StreamingDetector.step: expected 3 force components, got {len(f)}")
        b, a = self._b, self._a
        n = len(a) - 1
        hp = [0.0, 0.0, 0.0]
        cd = False
        for i in range(3):
            x = f[i]
            z = self._z[i]
            y = b[0] * x + z[0]
            for j in range(n - 1):
                z[j] = b[j + 1] * x + z[j + 1] - a[j + 1] * y
            z[n - 1] = b[n] * x - a[n] * y
            hp[i] = y
            if abs(y) > self._fc[i]:
                cd = True
        norm = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        cd0 = norm >= self._fk
        self._count = self._count + 1 if cd0 else 0
        return DetectorSample(np.array(hp), cd, cd0, self._count >= self._nk)


@dataclass(frozen=True)
class Event:
    """One detected event.

    Attributes:
        id: 1-based number in time order.
        kind: ``collision``, ``contact``, ``wind``, ``takeoff`` or ``landing``.
        t_start: onset (s from log start): the first sample above the release level of the run
            that triggered the detection; the transition time for takeoff/landing.
        t_end: last sample of the event (s); equal to ``t_start`` for takeoff/landing.
        t_detect: first sample at which the detector fired (s).
        peak_force: largest ‖f̂_e‖ in the event (N); for takeoff/landing the largest support
            force of the adjacent landed phase.
        i_start: sample index of ``t_start``.
        i_end: sample index of ``t_end`` (inclusive).
        i_detect: sample index of ``t_detect``.
    """

    id: int
    kind: str
    t_start: float
    t_end: float
    t_detect: float
    peak_force: float
    i_start: int
    i_end: int
    i_detect: int


@dataclass(frozen=True, eq=False)
class Detection:
    """Per-sample detector signals and the events of a flight.

    Attributes:
        t: (n,) time (s).
        hp: (n, 3) high-pass force (N, body FRD).
        cd: (n,) CD of (40).
        cd0: (n,) CD0 of (41).
        contact: (n,) contact signal.
        flying: (n,) False while landed.
        usable: (n,) False during start-up, in data gaps and while settling after them.
        f_c: (3,) CD thresholds used (N).
        f_k: CD0/contact threshold used (N).
        sigma: (3,) robust noise spread of hp per axis in free flight (N).
        config: the settings, with the thresholds that were used filled in.
        events: the events, in time order.
    """

    t: FloatArray
    hp: FloatArray
    cd: BoolArray
    cd0: BoolArray
    contact: BoolArray
    flying: BoolArray
    usable: BoolArray
    f_c: FloatArray
    f_k: float
    sigma: FloatArray
    config: DetectorConfig
    events: tuple[Event, ...] = field(default=())

    def free_flight(self, margin_s: float = 0.5) -> BoolArray:
        """(n,) samples in flight, usable, and at least ``margin_s`` from any event."""
        free = self.flying & self.usable
        if len(self.t) < 2:
            return free
        dt = float(self.t[1] - self.t[0])
        m = round(margin_s / dt)
        for ev in self.events:
            lo = max(0, ev.i_start - m)
            hi = min(len(free), ev.i_end + m + 1)
            free[lo:hi] = False
        return free

    def events_to_pandas(self) -> Any:
        """The events as a DataFrame (id, kind, t_start, t_end, t_detect, peak_force)."""
        import pandas as pd

        return pd.DataFrame(
            [{"id": e.id, "kind": e.kind, "t_start": e.t_start, "t_end": e.t_end,
              "t_detect": e.t_detect, "peak_force": e.peak_force} for e in self.events],
            columns=["id", "kind", "t_start", "t_end", "t_detect", "peak_force"],
        )

    def to_pandas(self) -> Any:
        """Per-sample signals: t, cd, cd0, contact, hp_x, hp_y, hp_z, flying."""
        import pandas as pd

        return pd.DataFrame({
            "t": self.t, "cd": self.cd, "cd0": self.cd0, "contact": self.contact,
            "hp_x": self.hp[:, 0], "hp_y": self.hp[:, 1], "hp_z": self.hp[:, 2],
            "flying": self.flying,
        })


# ---- vectorised detector -------------------------------------------------------------------


_STAT_SAMPLES = 200_000
"""Robust statistics use at most this many evenly spaced samples (neighbours are correlated
through the estimator anyway); the spread of a median of 2e5 samples is 0.3 % of σ."""


def _subsample(x: FloatArray, mask: BoolArray | None = None) -> FloatArray:
    idx = np.flatnonzero(mask) if mask is not None else None
    count = x.shape[0] if idx is None else idx.size
    step = max(1, -(-count // _STAT_SAMPLES))
    if idx is None:
        return x[::step]
    return x[idx[::step]]


def _robust_sigma(x: FloatArray, mask: BoolArray | None = None) -> float:
    """1.4826 × the median absolute deviation of x (over ``mask``), from a subsample."""
    y = _subsample(x, mask)
    if y.size == 0:
        return 0.0
    med = np.median(y)
    return float(_MAD_TO_SIGMA * np.median(np.abs(y - med)))


def detector_signals(
    force: FloatArray, dt: float, config: DetectorConfig, f_c: FloatArray, f_k: float
) -> tuple[FloatArray, BoolArray, BoolArray, BoolArray, FloatArray]:
    """The per-sample signals of :class:`StreamingDetector`, vectorised.

    Args:
        force: (n, 3) f̂_e (N).
        dt: sample interval (s).
        config: filter settings and T_k.
        f_c: (3,) thresholds (N).
        f_k: threshold (N).

    Returns:
        ``(hp (n, 3), cd, cd0, contact, norm (n,))``.
    """
    hp, norm = _highpass_norm(force, dt, config)
    cd, cd0, contact = _flags(hp, norm, f_c, f_k, config.contact_samples(dt))
    return hp, cd, cd0, contact, norm


_BLOCK = 1 << 15  # samples per block: temporaries stay in cache and out of fresh memory


def _columns(x: FloatArray) -> list[FloatArray]:
    """The three columns of an (n, 3) array (contiguous when ``x`` is column-major)."""
    return [x[:, j] for j in range(x.shape[1])]


def _highpass_norm(force: FloatArray, dt: float, config: DetectorConfig
                   ) -> tuple[FloatArray, FloatArray]:
    """(n, 3) H(f) from rest (column-major) and (n,) ‖f‖, block by block."""
    b, a = config.highpass_coefficients(dt)
    n = force.shape[0]
    hp = np.empty((3, n))
    norm = np.empty(n)
    zi = [np.zeros(len(a) - 1) for _ in range(3)]
    for lo in range(0, n, _BLOCK):
        hi = min(n, lo + _BLOCK)
        blk = force[lo:hi]
        for j in range(3):
            hp[j, lo:hi], zi[j] = lfilter(b, a, blk[:, j], zi=zi[j])
        out = norm[lo:hi]
        np.multiply(blk[:, 0], blk[:, 0], out=out)
        out += blk[:, 1] * blk[:, 1]
        out += blk[:, 2] * blk[:, 2]
        np.sqrt(out, out=out)
    return hp.T, norm


def _flags(hp: FloatArray, norm: FloatArray, f_c: FloatArray, f_k: float, k: int
           ) -> tuple[BoolArray, BoolArray, BoolArray]:
    """CD (some |hp_i| > f_c,i), CD0 (‖f‖ ≥ f_k) and contact (CD0 for the last k samples)."""
    n = norm.shape[0]
    cd = np.empty(n, dtype=bool)
    cd0 = np.empty(n, dtype=bool)
    contact = np.empty(n, dtype=bool)
    last_false = -1  # index of the last sample with CD0 false, carried between blocks
    for lo in range(0, n, _BLOCK):
        hi = min(n, lo + _BLOCK)
        c = cd[lo:hi]
        np.greater(np.abs(hp[lo:hi, 0]), f_c[0], out=c)
        for j in (1, 2):
            c |= np.abs(hp[lo:hi, j]) > f_c[j]
        c0 = cd0[lo:hi]
        np.greater_equal(norm[lo:hi], f_k, out=c0)
        idx = np.arange(lo, hi)
        lf = np.where(c0, -1, idx)
        np.maximum.accumulate(lf, out=lf)
        np.maximum(lf, last_false, out=lf)
        np.greater_equal(idx - lf, k, out=contact[lo:hi])
        last_false = int(lf[-1])
    return cd, cd0, contact


def _over(x: FloatArray, limit: FloatArray) -> BoolArray:
    """(n,) whether some column has |x_j| > limit_j."""
    cols = _columns(x)
    out: BoolArray = np.abs(cols[0]) > limit[0]
    for j in range(1, len(cols)):
        out |= np.abs(cols[j]) > limit[j]
    return out


def _settle_mask(n: int, valid: BoolArray | None, settle_n: int) -> BoolArray:
    """False at the start, inside invalid runs, and ``settle_n`` samples after each."""
    idx = np.arange(n, dtype=np.int64)
    bad = np.zeros(n, dtype=bool) if valid is None else ~np.asarray(valid, dtype=bool)
    last_bad = np.where(bad, idx, -1)
    np.maximum.accumulate(last_bad, out=last_bad)
    out: BoolArray = (idx - last_bad > settle_n) & ~bad
    return out


def _runs(x: BoolArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Start and end (inclusive) indices of the runs of True."""
    d = np.diff(np.concatenate([[False], x, [False]]).astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return starts.astype(np.int64), ends.astype(np.int64)


def _fill_short(x: BoolArray, value: bool, min_n: int) -> BoolArray:
    """Flip runs of ``value`` shorter than ``min_n`` samples that lie between other runs."""
    out = x.copy()
    starts, ends = _runs(x if value else ~x)
    for s, e in zip(starts, ends, strict=True):
        if e - s + 1 < min_n and s > 0 and e < x.shape[0] - 1:
            out[s:e + 1] = not value
    return out


def _landed_mask(
    support: FloatArray, sideways: FloatArray, weight: float, dt: float,
    config: DetectorConfig, vz: FloatArray | None, settle_n: int,
) -> BoolArray:
    landed = support > config.landed_fraction * weight
    # a support leaning farther from the vertical is a wall holding the vehicle up
    landed &= sideways <= math.tan(math.radians(config.landed_max_lean)) * support
    if vz is not None:
        landed &= np.abs(vz) <= config.landed_max_speed
    n_min = max(1, round(config.landed_min_time / dt))
    # the estimate starts from zero: the state at the end of the start-up holds before it
    if 0 < settle_n < landed.shape[0]:
        landed[:settle_n] = landed[settle_n]
    landed = _fill_short(landed, False, n_min)  # brief lift-offs (bounces) stay landed
    return _fill_short(landed, True, n_min)  # brief support in flight is not a landing


def detect(
    est: WrenchEstimate,
    config: DetectorConfig | None = None,
    *,
    mass: float | None = None,
    attitude: FloatArray | None = None,
    velocity: FloatArray | None = None,
    position: FloatArray | None = None,
    valid: BoolArray | None = None,
) -> Detection:
    """Detect collisions, contacts, wind, takeoff and landing in an estimate.

    Args:
        est: the external-wrench estimate.
        config: settings (default :class:`DetectorConfig`).
        mass: vehicle mass (kg): enables takeoff/landing and the threshold floors.
        attitude: (n, 4) quaternions (w, x, y, z), body to world NED; needed with ``mass`` for
            takeoff and landing.
        velocity: (n, 3) velocity (m/s, world NED), optional: landed requires a small vertical
            speed.
        position: (n, 3) position (m, world NED), optional: a touchdown is accepted only where
            the vehicle is already at the height it lands at.
        valid: (n,) False where the input data were not trustworthy (gaps).

    Returns:
        The per-sample signals (identical to :class:`StreamingDetector` with the thresholds
        found here) and the events.
    """
    cfg = config if config is not None else DetectorConfig()
    n = len(est)
    dt = est.dt
    force = np.asarray(est.force, dtype=float)
    settle_s = cfg.settle_s
    if settle_s is None:
        settle_s = (5.0 / float(min(est.gains.k_force.min(), est.gains.k_torque.min()))
                    + 3.0 / (2.0 * math.pi * cfg.cutoff_hz))
    settle_n = round(settle_s / dt)
    usable = _settle_mask(n, valid, settle_n)

    flying = np.ones(n, dtype=bool)
    support: FloatArray | None = None
    onset = 0.0
    weight = float(mass) * GRAVITY if mass is not None else None
    quarantine = np.zeros(n, dtype=bool)
    if weight is not None and attitude is not None:
        q = np.asarray(attitude, dtype=float)
        if q.shape != (n, 4):
            raise DataError(f"detect: attitude: expected shape ({n}, 4), got {q.shape}")
        world = quat_rotate(q, force)  # R f̂ (N, NED)
        support = -world[:, 2]  # the vertical force the ground exerts upward
        sideways = np.hypot(world[:, 0], world[:, 1])
        vz = None if velocity is None else np.asarray(velocity, dtype=float)[:, 2]
        core = _landed_mask(support, sideways, weight, dt, cfg, vz, settle_n)
        air = ~core & usable
        onset = cfg.ground_onset_fraction * weight
        if air.any():
            onset = max(onset, cfg.k_sigma * _robust_sigma(support, air))
        onset = min(onset, 0.9 * cfg.landed_fraction * weight)
        ground = _extend_runs(core, support > onset)
        flying = ~ground
        quarantine = _quarantine(ground, round(cfg.min_separation / dt), settle_n)

    hp, norm = _highpass_norm(force, dt, cfg)
    quiet = flying & usable & ~quarantine
    sigma = np.array([_robust_sigma(hp[:, j], quiet) for j in range(3)])
    if cfg.f_c is not None:
        f_c = np.array(cfg.f_c, dtype=float)
    else:
        f_c = cfg.k_sigma * sigma
        if weight is not None:
            f_c = np.maximum(f_c, cfg.floor_fraction * weight)
        f_c = np.maximum(f_c, 1e-6)
    if cfg.f_k is not None:
        f_k = float(cfg.f_k)
    else:
        nq = _subsample(norm, quiet)
        base = float(np.median(nq)) if nq.size else 0.0
        f_k = base + cfg.k_sigma * _robust_sigma(nq)
        if weight is not None:
            f_k = max(f_k, 2.0 * cfg.floor_fraction * weight)
        f_k = max(f_k, 1e-6)
    resolved = replace(cfg, f_c=(float(f_c[0]), float(f_c[1]), float(f_c[2])), f_k=f_k)
    cd, cd0, contact = _flags(hp, norm, f_c, f_k, resolved.contact_samples(dt))
    if support is not None:
        ground = _touchdown(~flying, (cd | cd0) & usable, resolved, dt, velocity, position)
        flying = ~ground
        quarantine = _quarantine(ground, round(cfg.min_separation / dt), settle_n)
        quiet = flying & usable & ~quarantine

    against = None
    if velocity is not None and attitude is not None:
        vel = np.asarray(velocity, dtype=float)
        att = np.asarray(attitude, dtype=float)

        def against(s: int, e: int) -> float:
            """Median speed (m/s) at which the vehicle moves against the force over [s, e]."""
            fw = quat_rotate(att[s:e + 1], force[s:e + 1])
            with np.errstate(invalid="ignore", divide="ignore"):
                sp = -np.einsum("ij,ij->i", vel[s:e + 1], fw) / norm[s:e + 1]
            return float(np.median(np.nan_to_num(sp, nan=0.0)))

    events = _flight_events(est.t, hp, norm, cd, cd0, contact, quiet, f_c, f_k, resolved, dt,
                            against)
    if support is not None and weight is not None:
        events.extend(_ground_events(est.t, support, flying))
    events.sort(key=lambda e: (e.t_start, e.kind))
    numbered = tuple(replace(e, id=i + 1) for i, e in enumerate(events))
    return Detection(est.t, hp, cd, cd0, contact, flying, usable, f_c, f_k, sigma, resolved,
                     numbered)


def _flight_events(
    t: FloatArray, hp: FloatArray, norm: FloatArray, cd: BoolArray, cd0: BoolArray,
    contact: BoolArray, quiet: BoolArray, f_c: FloatArray, f_k: float,
    cfg: DetectorConfig, dt: float, against: Callable[[int, int], float] | None = None,
) -> list[Event]:
    """Collisions from the high-pass signal, contacts and wind from the force magnitude.

    The two are segmented separately, so that a slow force (drag in fast flight, wind, a lean
    against a wall) does not swallow an impact that happens during it. ``against(s, e)`` is the
    median speed (m/s) at which the vehicle moves against the estimated force over samples s..e,
    when the velocity is known.
    """
    r = cfg.release_ratio
    gap_n = round(cfg.min_separation / dt)
    out: list[Event] = []
    hp_keep = _over(hp, r * f_c)
    for s, e, i_det in _hysteresis(cd & quiet, (hp_keep & quiet) | (cd & quiet), gap_n):
        out.append(Event(0, "collision", float(t[s]), float(t[e]), float(t[i_det]),
                         float(norm[s:e + 1].max()), s, e, i_det))
    collisions = [(ev.i_start, ev.i_end) for ev in out]
    slow_keep = ((norm >= r * f_k) & quiet) | (cd0 & quiet)
    for s, e, i_det in _hysteresis(cd0 & quiet, slow_keep, gap_n):
        held = bool((contact[s:e + 1] & quiet[s:e + 1]).any())
        if not held and any(a <= e and s <= b for a, b in collisions):
            continue  # the magnitude of an impact's own force, already a collision
        kind = "contact" if held else "wind"
        if held and against is not None and against(s, e) > cfg.aero_speed:
            kind = "wind"  # moving against the force: aerodynamic drag, not a surface
        out.append(Event(0, kind, float(t[s]), float(t[e]), float(t[i_det]),
                         float(norm[s:e + 1].max()), s, e, i_det))
    return out


def _hysteresis(trig: BoolArray, keep: BoolArray, gap_n: int) -> list[tuple[int, int, int]]:
    """Runs of ``keep`` holding a ``trig`` sample, merged when closer than ``gap_n`` samples;
    ``(start, end, first trigger)`` each."""
    if not trig.any():
        return []
    starts, ends = _runs(keep)
    count = np.concatenate([[0], np.cumsum(trig)])
    has = count[ends + 1] - count[starts] > 0
    merged: list[tuple[int, int]] = []
    for s, e in zip(starts[has].tolist(), ends[has].tolist(), strict=True):
        if merged and s - merged[-1][1] - 1 < gap_n:
            merged[-1] = (merged[-1][0], e)
        else:
            merged.append((s, e))
    return [(s, e, s + int(np.argmax(trig[s:e + 1]))) for s, e in merged]


def _quarantine(ground: BoolArray, before: int, after: int) -> BoolArray:
    """Samples just before each ground phase (the touchdown impact) and just after it (the
    filters' transients after lift-off)."""
    n = ground.shape[0]
    out = np.zeros(n, dtype=bool)
    starts, ends = _runs(ground)
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        out[max(0, a - before):a] = True
        out[b + 1:min(n, b + 1 + after)] = True
    return out


def _touchdown(
    ground: BoolArray, trigger: BoolArray, cfg: DetectorConfig, dt: float,
    velocity: FloatArray | None, position: FloatArray | None,
) -> BoolArray:
    """Move each landing back to the touchdown: the earliest detector trigger within
    ``touchdown_lookback`` before the ground phase after which the vehicle stays at its landed
    height (position known) or vertically still (velocity known), followed back through
    further touches of the same kind (a vehicle skipping along the floor). A vehicle that
    touches down at hover thrust carries little weight until the motors slow down; the impact of
    the touch is the first evidence."""
    out = ground.copy()
    look = round(cfg.touchdown_lookback / dt)
    starts, ends = _runs(ground)
    z = None if position is None else np.asarray(position, dtype=float)[:, 2]
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        if s == 0:
            continue
        z_ground = None if z is None else \
            float(np.median(z[s:min(e + 1, s + max(1, round(0.2 / dt)))]))
        first = s
        # a vehicle that skips along the floor at hover thrust touches several times before
        # the ground takes its weight: follow the touches back while it stays at the ground
        while first > 0:
            lo = max(0, first - look)
            cand = np.flatnonzero(trigger[lo:first]) + lo
            if cand.size == 0:
                break
            if z is not None:
                off = np.abs(z[lo:first] - z_ground) > cfg.touchdown_height
            elif velocity is not None:
                off = np.abs(np.asarray(velocity, dtype=float)[lo:first, 2]) > \
                    cfg.landed_max_speed
            else:
                off = np.zeros(first - lo, dtype=bool)
                # no state: half a second at most, and no chaining
                off[: max(0, first - lo - round(0.5 / dt))] = True
            # the touchdown must be followed by samples that all stay at the ground
            bad = np.flatnonzero(off)
            first_ok = lo + (int(bad[-1]) + 1 if bad.size else 0)
            cand = cand[cand >= first_ok]
            if cand.size == 0 or int(cand[0]) >= first:
                break
            first = int(cand[0])
            if z is None and velocity is None:
                break
        out[first:s] = True
    return out


def _extend_runs(core: BoolArray, above: BoolArray) -> BoolArray:
    """The runs of ``above | core`` that contain at least one ``core`` sample."""
    x = above | core
    starts, ends = _runs(x)
    count = np.concatenate([[0], np.cumsum(core)])
    out = np.zeros_like(x)
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        if count[b + 1] - count[a] > 0:
            out[a:b + 1] = True
    return out


def _ground_events(t: FloatArray, support: FloatArray, flying: BoolArray) -> list[Event]:
    """A landing at the start and a takeoff after the end of every ground phase."""
    starts, ends = _runs(~flying)
    n = flying.shape[0]
    out: list[Event] = []
    for s, e in zip(starts.tolist(), ends.tolist(), strict=True):
        peak = float(support[s:e + 1].max())
        if s > 0:
            out.append(Event(0, "landing", float(t[s]), float(t[s]), float(t[s]), peak, s, s, s))
        if e < n - 1:
            i = e + 1
            out.append(Event(0, "takeoff", float(t[i]), float(t[i]), float(t[i]), peak, i, i, i))
    return out
