"""What the detector returns: the events (:class:`Event`) and the signals (:class:`Detection`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.detect.config import (
    THRESHOLD_AUTOMATIC,
    THRESHOLD_GIVEN,
    THRESHOLD_OPTION,
    THRESHOLD_VEHICLE,
    DetectorConfig,
)

__all__ = ["THRESHOLD_AUTOMATIC", "THRESHOLD_GIVEN", "THRESHOLD_OPTION", "THRESHOLD_VEHICLE",
           "Detection", "Event"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]



@dataclass(frozen=True)
class Event:
    """One detected event.

    Attributes:
        id: 1-based number in time order.
        kind: one of :data:`~wrenchid.detect.EVENT_KINDS`: ``collision``, ``contact``,
            ``load``, ``wind``, ``takeoff`` or ``landing``.
        t_start: onset (s from log start): the first sample above the release level of the run
            that triggered the detection (for a collision split off inside an event, of its own
            rise); the transition time for takeoff/landing.
        t_end: last sample of the event (s); equal to ``t_start`` for takeoff/landing; for a
            load, the release (or the end of the flight it stays attached to).
        t_detect: first sample at which the detector fired (s).
        peak_force: largest ‖f̂_e‖ in the event (N); for a load the magnitude of the held force
            (the step); for takeoff/landing the largest support force of the adjacent landed
            phase.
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
        sigma: (3,) robust noise spread of hp per axis in free flight (N), from locally
            stationary windows (see :mod:`wrenchid.detect.noise`).
        config: the settings, with the thresholds that were used filled in.
        events: the events, in time order.
        sources: where each threshold came from, ``{"f_c": ..., "f_k": ...}``:
            :data:`THRESHOLD_AUTOMATIC`, or :data:`THRESHOLD_GIVEN` (which a pipeline replaces by
            what gave it, e.g. ``vehicle file`` or ``option``).
        noise: the noise statistics of this flight the automatic thresholds are (or would be)
            made of: ``sigma_hp`` (3,), ``level_norm`` and ``sigma_norm`` (N), ``windows``.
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
    sources: Mapping[str, str] = field(default_factory=dict)
    noise: Mapping[str, Any] = field(default_factory=dict)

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

    def events_to_pandas(self) -> pd.DataFrame:
        """The events as a DataFrame (id, kind, t_start, t_end, t_detect, peak_force)."""
        return pd.DataFrame(
            [{"id": e.id, "kind": e.kind, "t_start": e.t_start, "t_end": e.t_end,
              "t_detect": e.t_detect, "peak_force": e.peak_force} for e in self.events],
            columns=["id", "kind", "t_start", "t_end", "t_detect", "peak_force"],
        )

    def to_pandas(self) -> pd.DataFrame:
        """Per-sample signals: t, cd, cd0, contact, hp_x, hp_y, hp_z, flying."""
        return pd.DataFrame({
            "t": self.t, "cd": self.cd, "cd0": self.cd0, "contact": self.contact,
            "hp_x": self.hp[:, 0], "hp_y": self.hp[:, 1], "hp_z": self.hp[:, 2],
            "flying": self.flying,
        })
