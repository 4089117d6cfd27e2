"""Events in flight: collisions, loads, contacts and wind.

Hysteresis segmentation: an event is a run of samples above the *release* level
(``release_ratio`` × the threshold) that contains a sample above the threshold; runs closer
than ``min_separation`` are merged. ``collision`` events come from the high-pass signal (CD of
(40)); ``contact`` and ``wind`` events from the force magnitude (CD0 of (41)), separately, so
that a slow force does not swallow an impact during it.

**Onsets split events.** The high-pass answers an impact with a rebound lobe that lasts a few
tenths of a second, so a vehicle that bounces off a wall and hits it again 0.6 s later would
give one merged run for all its impacts. Inside a merged run, the force minus its running median
(over ``noise_window``/2, robust to the impacts themselves, and free of the high-pass's ringing)
is watched: each new rise of it above f_c (from below the release level) at least
``min_separation`` after the previous onset starts a new collision, with its own onset, its own
detection time and its own isolation window. Rises closer together than that (a scraping,
chattering touch) stay one collision.

**Loads.** A collision candidate whose force does not fall back is a load change: the force
settles within five estimator time constants at a level held for T_k, at least ``load_ratio``
of its largest rise (an impact's falls back; a pressed contact after an impact is much smaller
than the impact) and steady there, and the held step is at least f_k. The load event runs from
the step to its release: the force falling back below ``release_ratio`` of the load at a later
candidate (the release step is part of the load event, not a collision), or slowly, or the end
of the flying phase. A step to another level ends one load and starts the
next. Candidates that are not held steps stay collisions, also while a load is attached; and
the load's force (through the estimator dynamics) is removed before the contact/wind
segmentation, so that it is not also a contact and a contact on top of it is still found.
Likewise the candidate at the end of any held force (a push let go: ‖f̂_e‖ falls from at least
f_k to below the release level without first rising over it) is no impact and no collision.

**Contact or wind.** The force-magnitude runs are measured from the free-flight level of
‖f̂_e‖ (a steady wind, a bias): their release level lies ``release_ratio`` of the way from that
level to f_k. A CD0 run in which the contact signal fired (a force held above f_k for
T_k) is a ``contact``, a shorter one a low-frequency disturbance, ``wind`` (unless it is only
the magnitude of an impact already reported as a collision). A held run during which the
vehicle moves against the force faster than ``aero_speed`` is aerodynamic drag, ``wind``;
with a drag model (per-axis drag coefficients at each sample, air velocity taken equal to the
ground velocity), only if the model's drag at the vehicle's speed plus ``max_wind`` can be as
large as the force: a larger force is a contact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy  # its submodules load on first use: readers of results never pay for them
from numpy.typing import NDArray

from wrenchid.detect.config import DetectorConfig
from wrenchid.detect.events import Event
from wrenchid.detect.runs import runs
from wrenchid.detect.signals import over
from wrenchid.frames import quat_rotate

__all__ = ["Aero", "FlightSignals", "Group", "Load", "flight_events", "hysteresis"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

STEP_SETTLE_TIME_CONSTANTS = 5.0
"""A step has settled this many force-estimator time constants after its onset (99.3 %)."""
STEP_BASE_S = 0.1
"""The level before a step is the median over this long before its onset (s)."""


@dataclass(frozen=True, eq=False)
class FlightSignals:
    """The per-sample inputs of the flight segmentation.

    Attributes:
        t: (n,) time (s).
        force: (n, 3) f̂_e, drag model removed (N, body FRD).
        hp: (n, 3) high-pass force (N).
        norm: (n,) ‖f̂_e‖ (N).
        cd: (n,) CD of (40).
        quiet: (n,) samples in flight, usable and out of the ground quarantine.
        f_c: (3,) thresholds (N).
        f_k: threshold (N).
        k_force: (3,) force-estimator gains K_I,f (1/s).
        dt: sample interval (s).
        attitude: (n, 4) quaternions, body to world NED, or None.
        level: free-flight level of ‖f̂_e‖ (N): the force-magnitude events are measured from it
            (their release level is ``release_ratio`` of the way from it to f_k).
    """

    t: FloatArray
    force: FloatArray
    hp: FloatArray
    norm: FloatArray
    cd: BoolArray
    quiet: BoolArray
    f_c: FloatArray
    f_k: float
    k_force: FloatArray
    dt: float
    attitude: FloatArray | None = None
    level: float = 0.0

    @property
    def settle_n(self) -> int:
        """Samples for a step of the estimate to settle."""
        return max(1, round(STEP_SETTLE_TIME_CONSTANTS / float(np.min(self.k_force)) / self.dt))


@dataclass(frozen=True)
class Group:
    """A collision candidate: samples ``start..end`` (inclusive), first trigger ``detect``."""

    start: int
    end: int
    detect: int


@dataclass(frozen=True, eq=False)
class Load:
    """A load: samples ``start..end``; ``base`` the force before it (N, body FRD), ``delta``
    its force (N): in the world frame (NED) when ``world`` (a weight stays vertical while the
    vehicle tilts under it), else in the body frame (attitude unknown)."""

    start: int
    end: int
    detect: int
    base: FloatArray
    delta: FloatArray
    world: bool = False


@dataclass(frozen=True, eq=False)
class Aero:
    """What the wind classification knows of the air.

    Attributes:
        velocity: (n, 3) velocity (m/s, world NED), taken as the air velocity.
        attitude: (n, 4) quaternions, body to world.
        drag_rate: (n, 3) drag per unit air speed along each body axis (N·s/m) of the drag
            model, or None without one.
    """

    velocity: FloatArray
    attitude: FloatArray
    drag_rate: FloatArray | None = None

    def is_aerodynamic(self, sig: FlightSignals, force: FloatArray, s: int, e: int,
                       cfg: DetectorConfig) -> bool:
        """Whether the held force over samples s..e can be drag."""
        sl = slice(s, e + 1)
        fb = force[sl]
        fw = quat_rotate(self.attitude[sl], fb)
        mag = np.linalg.norm(fb, axis=1)
        vel = self.velocity[sl]
        with np.errstate(invalid="ignore", divide="ignore"):
            against = -np.einsum("ij,ij->i", vel, fw) / mag
        if float(np.median(np.nan_to_num(against, nan=0.0))) <= cfg.aero_speed:
            return False
        if self.drag_rate is None:
            return True
        # the model's drag at the vehicle's speed plus max_wind, along the force's direction
        with np.errstate(invalid="ignore", divide="ignore"):
            u2 = (fb / mag[:, None]) ** 2
        rate = np.nan_to_num(np.einsum("ij,ij->i", u2, self.drag_rate[sl]), nan=0.0)
        reach = rate * (np.linalg.norm(vel, axis=1) + cfg.max_wind)
        return float(np.median(mag)) <= float(np.median(reach))


def hysteresis(trig: BoolArray, keep: BoolArray, gap_n: int) -> list[tuple[int, int, int]]:
    """Runs of ``keep`` holding a ``trig`` sample, merged when closer than ``gap_n`` samples;
    ``(start, end, first trigger)`` each."""
    if not trig.any():
        return []
    starts, ends = runs(keep)
    count = np.concatenate([[0], np.cumsum(trig)])
    has = count[ends + 1] - count[starts] > 0
    merged: list[tuple[int, int]] = []
    for s, e in zip(starts[has].tolist(), ends[has].tolist(), strict=True):
        if merged and s - merged[-1][1] - 1 < gap_n:
            merged[-1] = (merged[-1][0], e)
        else:
            merged.append((s, e))
    return [(s, e, s + int(np.argmax(trig[s:e + 1]))) for s, e in merged]


def _rises(sig: FlightSignals, cfg: DetectorConfig, s: int, e: int) -> list[tuple[int, int]]:
    """``(onset, first trigger)`` of the rises of the force over its running median in s..e."""
    level_n = max(3, round(0.5 * cfg.noise_window / sig.dt)) | 1
    lo, hi = max(0, s - level_n), min(len(sig.t), e + level_n + 1)
    seg = sig.force[lo:hi]
    level = np.column_stack([scipy.ndimage.median_filter(seg[:, j], size=level_n, mode="nearest")
                             for j in range(3)])
    r = (seg - level)[s - lo:e - lo + 1]
    quiet = sig.quiet[s:e + 1]
    above = over(r, cfg.release_ratio * sig.f_c) & quiet
    trig = over(r, sig.f_c) & quiet
    starts, ends = runs(above)
    out = []
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        hit = np.flatnonzero(trig[a:b + 1])
        if hit.size:
            out.append((s + a, s + a + int(hit[0])))
    return out


def _split(sig: FlightSignals, cfg: DetectorConfig, keep: BoolArray, s: int, e: int,
           det: int) -> list[Group]:
    """One merged hysteresis run s..e split at the new rises of the force."""
    gap_n = round(cfg.min_separation / sig.dt)
    onsets = [(s, det)]
    for o, d in _rises(sig, cfg, s, e):
        if o >= onsets[-1][0] + max(gap_n, 1) and o > s:
            onsets.append((o, d))
    out = []
    for k, (o, d) in enumerate(onsets):
        if k + 1 < len(onsets):
            nxt = onsets[k + 1][0]
            kept = np.flatnonzero(keep[o:nxt])
            end = o + int(kept[-1]) if kept.size else nxt - 1
        else:
            end = e
        out.append(Group(o, max(end, d), d))
    return out


def collision_groups(sig: FlightSignals, cfg: DetectorConfig) -> list[Group]:
    """The collision candidates: hysteresis runs of the high-pass signal, split at onsets."""
    r = cfg.release_ratio
    gap_n = round(cfg.min_separation / sig.dt)
    trig = sig.cd & sig.quiet
    keep = (over(sig.hp, r * sig.f_c) & sig.quiet) | trig
    out: list[Group] = []
    for s, e, det in hysteresis(trig, keep, gap_n):
        out.extend(_split(sig, cfg, keep, s, e, det))
    return out


@dataclass(frozen=True, eq=False)
class _Step:
    base: FloatArray
    delta: FloatArray
    world: bool


def _relative(sig: FlightSignals, base: FloatArray, world: bool, lo: int, hi: int) -> FloatArray:
    """(hi − lo, 3) the force over ``base`` on samples lo..hi-1, in the world frame when
    ``world``."""
    g = sig.force[lo:hi] - base
    if world and sig.attitude is not None:
        out: FloatArray = quat_rotate(sig.attitude[lo:hi], g)
        return out
    return g


def _held_step(sig: FlightSignals, cfg: DetectorConfig, g: Group) -> _Step | None:
    """The step a candidate makes when its force settles and stays (a load change)."""
    n = len(sig.t)
    settle = sig.settle_n
    hold = cfg.contact_samples(sig.dt)
    p_hi = g.start + settle + hold
    if p_hi >= n or not sig.quiet[g.start:p_hi + 1].all():
        return None
    b_lo = max(0, g.start - max(1, round(STEP_BASE_S / sig.dt)))
    before = sig.force[b_lo:g.start][sig.quiet[b_lo:g.start]]
    base = np.median(before, axis=0) if before.shape[0] else sig.force[g.start]
    world = sig.attitude is not None
    rel = _relative(sig, base, world, g.start, p_hi + 1)
    delta = np.median(rel[settle:], axis=0)
    size = float(np.linalg.norm(delta))
    if size < sig.f_k:
        return None
    proj = rel @ (delta / size)
    if size < cfg.load_ratio * float(proj.max()):
        return None  # it fell back: an impact (and what pressed on after it)
    lo_q, hi_q = np.quantile(proj[settle:], [0.1, 0.9])
    if hi_q - lo_q > (1.0 - cfg.load_ratio) * size:
        return None  # still moving: a push rising or falling, not a held step
    if world and float(delta[2]) < math.cos(math.radians(cfg.load_max_lean)) * size:
        return None  # pushing sideways or up: a surface, not a weight hanging on
    return _Step(np.asarray(base, dtype=float), np.asarray(delta, dtype=float), world)


def _is_release(sig: FlightSignals, cfg: DetectorConfig, g: Group) -> bool:
    """Whether a candidate is the end of a held force (a push let go, a vehicle pulling away
    from what it leant on): ‖f̂‖ falls from a level of at least f_k to below the release
    level of it, without rising above that level by f_c first. That is no impact."""
    n = len(sig.t)
    b_lo = max(0, g.start - max(1, round(STEP_BASE_S / sig.dt)))
    before = sig.norm[b_lo:g.start][sig.quiet[b_lo:g.start]]
    a_lo = g.start + sig.settle_n
    a_hi = min(n, a_lo + cfg.contact_samples(sig.dt) + 1)
    if before.size == 0 or a_lo >= a_hi:
        return False
    level = float(np.median(before))
    after = float(np.median(sig.norm[a_lo:a_hi]))
    peak = float(sig.norm[g.start:a_lo + 1].max())
    return (level >= sig.f_k and after <= cfg.release_ratio * level
            and peak <= level + float(np.max(sig.f_c)))


def _level(sig: FlightSignals, cfg: DetectorConfig, load: Load, g: Group) -> FloatArray:
    """The force a candidate settles at, over a load's base, in the load's frame."""
    p_lo = g.start + sig.settle_n
    p_hi = min(len(sig.t), p_lo + cfg.contact_samples(sig.dt) + 1)
    out: FloatArray = np.median(_relative(sig, load.base, load.world, p_lo, p_hi), axis=0)
    return out


def _release_index(sig: FlightSignals, cfg: DetectorConfig, load: Load, lo: int, hi: int
                   ) -> int | None:
    """The last sample of ``load`` in lo..hi-1: before the flight pauses or where the force
    has fallen back below the release level (block medians, so that an impact does not end
    it); None when it holds to ``hi``."""
    size = float(np.linalg.norm(load.delta))
    level = cfg.release_ratio * size
    stop = hi
    paused = np.flatnonzero(~sig.quiet[lo:hi])
    if paused.size:
        stop = lo + int(paused[0])
    block = max(2, round(0.25 * cfg.noise_window / sig.dt))
    u = load.delta / size
    for b in range(lo, stop, block):
        proj = _relative(sig, load.base, load.world, b, min(b + block, stop)) @ u
        if float(np.median(proj)) < level:
            below = np.flatnonzero(proj < level)
            return max(lo, b + int(below[0]) - 1)
    return stop - 1 if stop < hi else None


def classify_steps(sig: FlightSignals, cfg: DetectorConfig, groups: list[Group]
                   ) -> tuple[list[Group], list[Load]]:
    """Split the candidates into collisions and loads (see the module docstring)."""
    collisions: list[Group] = []
    loads: list[Load] = []
    active: Load | None = None
    n = len(sig.t)
    held_n = sig.settle_n + cfg.contact_samples(sig.dt)
    for g in groups:
        if active is not None:  # did it end before this candidate (a slow release, a pause)?
            lo = min(active.start + held_n, g.start)
            end = _release_index(sig, cfg, active, lo, g.start)
            if end is not None:
                loads.append(_ended(active, end))
                active = None
        step = _held_step(sig, cfg, g)
        if active is None:
            if step is None:
                if not _is_release(sig, cfg, g):
                    collisions.append(g)
            else:
                active = Load(g.start, g.start, g.detect, step.base, step.delta, step.world)
            continue
        end = _release_index(sig, cfg, active, g.start, min(n, g.start + held_n + 1))
        if end is not None and end <= g.start + sig.settle_n:
            # the force falls back at this candidate: the load's release, part of the load
            loads.append(_ended(active, end))
            prev = active
            active = None
            rel = _level(sig, cfg, prev, g) if step is not None else None
            if rel is not None and float(np.linalg.norm(rel)) >= sig.f_k:
                active = Load(g.start, g.start, g.detect, prev.base, rel, prev.world)
        elif step is not None:  # a step to another level: this load ends, the next begins
            loads.append(_ended(active, g.start - 1))
            rel = _level(sig, cfg, active, g)
            active = Load(g.start, g.start, g.detect, active.base, rel, active.world)
        else:
            collisions.append(g)  # an impact while the load hangs on
    if active is not None:
        lo = min(active.start + held_n, n - 1)
        end = _release_index(sig, cfg, active, lo, n)
        loads.append(_ended(active, n - 1 if end is None else end))
    return collisions, loads


def _ended(load: Load, end: int) -> Load:
    return Load(load.start, max(end, load.detect), load.detect, load.base, load.delta,
                load.world)


def _without_loads(sig: FlightSignals, loads: list[Load]) -> FloatArray:
    """‖f̂_e − the loads' force‖: over each load (and a settling time on both sides), the part
    of the force along the load's direction, from its base up to its size, is removed, so that
    the step, the hold and the release (whatever their shape) go and a contact on top stays."""
    if not loads:
        return sig.norm
    n = len(sig.t)
    force = np.array(sig.force, dtype=float)
    pad = sig.settle_n
    for ld in loads:
        size = float(np.linalg.norm(ld.delta))
        u = ld.delta / size
        lo, hi = max(0, ld.start - pad), min(n, ld.end + pad + 1)
        along = np.clip(_relative(sig, ld.base, ld.world, lo, hi) @ u, 0.0, size)
        removed = along[:, None] * u
        if ld.world and sig.attitude is not None:  # back into the body axes of each sample
            removed = quat_rotate(sig.attitude[lo:hi] * np.array([1.0, -1.0, -1.0, -1.0]),
                                  removed)
        force[lo:hi] -= removed
    out: FloatArray = np.linalg.norm(force, axis=1)
    return out


def _slow_events(sig: FlightSignals, cfg: DetectorConfig, norm: FloatArray,
                 collisions: list[tuple[int, int]], aero: Aero | None) -> list[Event]:
    r = cfg.release_ratio
    gap_n = round(cfg.min_separation / sig.dt)
    cd0 = norm >= sig.f_k
    k = cfg.contact_samples(sig.dt)
    idx = np.arange(norm.shape[0])
    last_off = np.maximum.accumulate(np.where(cd0, -1, idx))
    contact = (idx - last_off) >= k
    quiet = sig.quiet
    out = []
    release = r * sig.f_k + (1.0 - r) * min(max(sig.level, 0.0), sig.f_k)
    for s, e, i_det in hysteresis(cd0 & quiet, ((norm >= release) | cd0) & quiet, gap_n):
        held = bool((contact[s:e + 1] & quiet[s:e + 1]).any())
        if not held and any(a <= e and s <= b for a, b in collisions):
            continue  # the magnitude of an impact's own force, already a collision
        kind = "contact" if held else "wind"
        if held and aero is not None and aero.is_aerodynamic(sig, sig.force, s, e, cfg):
            kind = "wind"  # drag: the vehicle moves against the force
        out.append(Event(0, kind, float(sig.t[s]), float(sig.t[e]), float(sig.t[i_det]),
                         float(norm[s:e + 1].max()), s, e, i_det))
    return out


def flight_events(sig: FlightSignals, cfg: DetectorConfig, aero: Aero | None = None
                  ) -> list[Event]:
    """Collisions, loads, contacts and wind in flight (see the module docstring)."""
    t = sig.t
    collisions, loads = classify_steps(sig, cfg, collision_groups(sig, cfg))
    out = [Event(0, "collision", float(t[g.start]), float(t[g.end]), float(t[g.detect]),
                 float(sig.norm[g.start:g.end + 1].max()), g.start, g.end, g.detect)
           for g in collisions]
    out.extend(Event(0, "load", float(t[ld.start]), float(t[ld.end]), float(t[ld.detect]),
                     float(np.linalg.norm(ld.delta)), ld.start, ld.end, ld.detect)
               for ld in loads)
    spans = [(g.start, g.end) for g in collisions]
    out.extend(_slow_events(sig, cfg, _without_loads(sig, loads), spans, aero))
    return out
