"""Takeoff and landing, section VI-D: "the steady-state external force acting on the robot is
its weight".

The vehicle is on the ground while the ground carries a sizeable part of its weight: the
world-frame vertical estimated force −(R f̂_e)_z exceeds ``landed_fraction`` 𝓜g, sustained for
``landed_min_time``, leaning at most ``landed_max_lean`` from the vertical (a wall that holds a
vehicle up pushes mostly sideways) and, when the velocity is known, with a small vertical speed.
The phase then extends on both sides while the support force stays above an onset level
(``ground_onset_fraction`` 𝓜g, or k_σ times its in-flight noise), and its ends are the landing
and takeoff times. A vehicle that touches down at hover thrust loads the ground only when its
motors slow down: the landing is moved back to the first detector trigger (the touch) after which
the vehicle stays at its landed height (:func:`touchdown`). The touchdown impact and the filter
transients after lift-off are part of the ground phase (:func:`quarantine`), not flight events.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wrenchid.detect.config import DetectorConfig
from wrenchid.detect.events import Event
from wrenchid.detect.noise import window_stats
from wrenchid.detect.runs import extend_runs, fill_short, runs
from wrenchid.frames import quat_rotate

__all__ = ["GroundPhase", "ground_events", "ground_phase", "quarantine", "refine_touchdown",
           "touchdown"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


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
    landed = fill_short(landed, False, n_min)  # brief lift-offs (bounces) stay landed
    return fill_short(landed, True, n_min)  # brief support in flight is not a landing




def quarantine(ground: BoolArray, before: int, after: int) -> BoolArray:
    """Samples just before each ground phase (the touchdown impact) and just after it (the
    filters' transients after lift-off)."""
    n = ground.shape[0]
    out = np.zeros(n, dtype=bool)
    starts, ends = runs(ground)
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        out[max(0, a - before):a] = True
        out[b + 1:min(n, b + 1 + after)] = True
    return out


def touchdown(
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
    starts, ends = runs(ground)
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



def ground_events(t: FloatArray, support: FloatArray, flying: BoolArray) -> list[Event]:
    """A landing at the start and a takeoff after the end of every ground phase."""
    starts, ends = runs(~flying)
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


@dataclass(frozen=True, eq=False)
class GroundPhase:
    """Where the vehicle is on the ground.

    Attributes:
        support: (n,) the vertical force the ground exerts upward, −(R f̂_e)_z (N).
        flying: (n,) False on the ground.
        quarantine: (n,) samples next to a ground phase (touchdown impact, filter transients
            after lift-off) that cannot be flight events.
    """

    support: FloatArray
    flying: BoolArray
    quarantine: BoolArray


def ground_phase(force: FloatArray, attitude: FloatArray, velocity: FloatArray | None,
                 weight: float, dt: float, cfg: DetectorConfig, settle_n: int,
                 usable: BoolArray) -> GroundPhase:
    """The ground phases from the support force (before the touchdown refinement).

    Args:
        force: (n, 3) f̂_e (N, body FRD).
        attitude: (n, 4) quaternions (w, x, y, z), body to world NED.
        velocity: (n, 3) velocity (m/s, world NED), or None.
        weight: 𝓜g (N).
        dt: sample interval (s).
        cfg: settings.
        settle_n: start-up samples.
        usable: (n,) samples out of gaps and settled.
    """
    world = quat_rotate(attitude, force)  # R f̂ (N, NED)
    support = -world[:, 2]
    sideways = np.hypot(world[:, 0], world[:, 1])
    vz = None if velocity is None else np.asarray(velocity, dtype=float)[:, 2]
    core = _landed_mask(support, sideways, weight, dt, cfg, vz, settle_n)
    air = ~core & usable
    onset = cfg.ground_onset_fraction * weight
    if air.any():
        spread = window_stats(support, air, max(20, round(cfg.noise_window / dt))).sigma
        onset = max(onset, cfg.k_sigma * spread)
    onset = min(onset, 0.9 * cfg.landed_fraction * weight)
    ground = extend_runs(core, support > onset)
    return GroundPhase(support, ~ground,
                       quarantine(ground, round(cfg.min_separation / dt), settle_n))


def refine_touchdown(phase: GroundPhase, trigger: BoolArray, cfg: DetectorConfig, dt: float,
                     velocity: FloatArray | None, position: FloatArray | None,
                     settle_n: int) -> GroundPhase:
    """:func:`touchdown` applied to ``phase`` with the detector's ``trigger`` (n,)."""
    ground = touchdown(~phase.flying, trigger, cfg, dt, velocity, position)
    return GroundPhase(phase.support, ~ground,
                       quarantine(ground, round(cfg.min_separation / dt), settle_n))
