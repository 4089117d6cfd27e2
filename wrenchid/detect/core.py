""":func:`detect`: the per-sample signals of a whole flight and its events."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from wrenchid.detect.config import DetectorConfig
from wrenchid.detect.events import Detection, Event
from wrenchid.detect.ground import GroundPhase, ground_events, ground_phase, refine_touchdown
from wrenchid.detect.noise import thresholds
from wrenchid.detect.runs import settle_mask
from wrenchid.detect.segment import Aero, FlightSignals, flight_events
from wrenchid.detect.signals import highpass_norm, threshold_flags
from wrenchid.errors import DataError
from wrenchid.frames import GRAVITY

if TYPE_CHECKING:
    from wrenchid.estimate import WrenchEstimate

__all__ = ["detect"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def _shaped(name: str, arr: FloatArray | None, n: int, width: int) -> FloatArray | None:
    if arr is None:
        return None
    out = np.asarray(arr, dtype=float)
    if out.shape != (n, width):
        raise DataError(f"detect: `{name}`: expected shape ({n}, {width}), got {out.shape}",
                        param=name)
    return out


def detect(
    est: WrenchEstimate,
    config: DetectorConfig | None = None,
    *,
    mass: float | None = None,
    attitude: FloatArray | None = None,
    velocity: FloatArray | None = None,
    position: FloatArray | None = None,
    valid: BoolArray | None = None,
    drag_rate: FloatArray | None = None,
) -> Detection:
    """Detect collisions, loads, contacts, wind, takeoff and landing in an estimate.

    Args:
        est: the external-wrench estimate (with any modelled drag already removed from its
            force, see :mod:`wrenchid.estimate.drag`).
        config: settings (default :class:`DetectorConfig`).
        mass: vehicle mass (kg): enables takeoff/landing and the threshold floors.
        attitude: (n, 4) quaternions (w, x, y, z), body to world NED; needed with ``mass`` for
            takeoff and landing.
        velocity: (n, 3) velocity (m/s, world NED), optional: landed requires a small vertical
            speed, and a sustained force the vehicle moves against can be drag (``wind``).
        position: (n, 3) position (m, world NED), optional: a touchdown is accepted only where
            the vehicle is already at the height it lands at.
        valid: (n,) False where the input data were not trustworthy (gaps).
        drag_rate: (n, 3) drag per unit air speed along each body axis (N·s/m) of the drag
            model removed from the estimate, optional: a sustained force larger than that drag
            could be at the vehicle's speed plus ``max_wind`` is a contact, not wind.

    Returns:
        The per-sample signals (identical to :class:`StreamingDetector` with the thresholds
        found here) and the events.
    """
    cfg = config if config is not None else DetectorConfig()
    n = len(est)
    dt = est.dt
    force = np.asarray(est.force, dtype=float)
    q = _shaped("attitude", attitude, n, 4)
    vel = _shaped("velocity", velocity, n, 3)
    pos = _shaped("position", position, n, 3)
    rate = _shaped("drag_rate", drag_rate, n, 3)
    settle_s = cfg.settle_s
    if settle_s is None:
        settle_s = (5.0 / float(min(est.gains.k_force.min(), est.gains.k_torque.min()))
                    + 3.0 / (2.0 * math.pi * cfg.cutoff_hz))
    settle_n = round(settle_s / dt)
    usable = settle_mask(n, valid, settle_n)
    weight = float(mass) * GRAVITY if mass is not None else None
    phase: GroundPhase | None = None
    if weight is not None and q is not None:
        phase = ground_phase(force, q, vel, weight, dt, cfg, settle_n, usable)
    hp, norm = highpass_norm(force, dt, cfg)
    flying = np.ones(n, dtype=bool) if phase is None else phase.flying
    quiet = flying & usable if phase is None else flying & usable & ~phase.quarantine
    th = thresholds(cfg, force, hp, norm, quiet, dt, weight)
    resolved = replace(cfg, f_c=(float(th.f_c[0]), float(th.f_c[1]), float(th.f_c[2])),
                       f_k=th.f_k)
    cd, cd0, contact = threshold_flags(hp, norm, th.f_c, th.f_k, resolved.contact_samples(dt))
    if phase is not None:
        phase = refine_touchdown(phase, (cd | cd0) & usable, resolved, dt, vel, pos, settle_n)
        flying = phase.flying
        quiet = flying & usable & ~phase.quarantine
    sig = FlightSignals(est.t, force, hp, norm, cd, quiet, th.f_c, th.f_k,
                        np.asarray(est.gains.k_force, dtype=float), dt, q, th.level_norm)
    aero = Aero(vel, q, rate) if vel is not None and q is not None else None
    events: list[Event] = flight_events(sig, resolved, aero)
    if phase is not None:
        events.extend(ground_events(est.t, phase.support, flying))
    events.sort(key=lambda e: (e.t_start, e.kind))
    numbered = tuple(replace(e, id=i + 1) for i, e in enumerate(events))
    return Detection(est.t, hp, cd, cd0, contact, flying, usable, th.f_c, th.f_k, th.sigma_hp,
                     resolved, numbered, sources=th.sources, noise=th.noise())
