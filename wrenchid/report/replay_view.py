"""The arrays of one replay as the report draws them: the estimate, the detector's signals, the
events with what run.json records about them, and the reference wrench on the estimate's clock.

The reference (the simulator's truth, or the F/T sensor's wrench that replay wrote beside the
estimate) is passed through the first-order dynamics ẋ = K(u − x) with the gains K_I,f, K_I,m of
``run.json`` before it is drawn, because that is what a perfect estimator returns (eq. (11)).
That filter is a comparison transform of the reference with the recorded gains and nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from wrenchid.estimate import first_order_lowpass
from wrenchid.outputs import EventsTable, RunRecord
from wrenchid.report.inputs import ReplayData, finite

__all__ = ["ISOLATED_KINDS", "ReplayView", "events_frame", "isolated_kinds", "replay_view",
           "window"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

ISOLATED_KINDS = ("collision", "contact")
"""Event kinds that carry a contact point and plane when ``run.json`` does not say which kinds
replay isolated."""

_WRENCH = ("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z")
_XYZ = ("x", "y", "z")


@dataclass(frozen=True, eq=False)
class ReplayView:
    """The arrays of one replay, ready to draw.

    Attributes:
        t: (n,) time (s from log start).
        force: (n, 3) f̂_e (N, body FRD).
        torque: (n, 3) m̂_e (N·m, body FRD).
        hp: (n, 3) high-pass force, or None.
        flags: name → (n,) bool for ``cd``, ``cd0``, ``contact`` when present.
        events: the events table.
        k_force, k_torque: estimator gains (1/s) from run.json, or None.
        f_c: (3,) CD thresholds (N), or None; f_k: CD0 threshold (N), or None.
        truth_t: (m,) truth time on the estimate's clock, or None.
        truth_wrench: (m, 6) true external wrench passed through the estimator dynamics.
        truth_raw: (m, 6) true external wrench as simulated (or measured by the F/T sensor).
        mass: vehicle mass (kg) from run.json, or None.
        truth_label: ``simulated truth`` or ``F/T sensor``.
        isolated: the event kinds replay isolated (``options.isolation.kinds`` of run.json,
            else :data:`ISOLATED_KINDS`).
    """

    t: FloatArray
    force: FloatArray
    torque: FloatArray
    hp: FloatArray | None
    flags: dict[str, BoolArray]
    events: pd.DataFrame
    k_force: FloatArray | None
    k_torque: FloatArray | None
    f_c: FloatArray | None
    f_k: float | None
    truth_t: FloatArray | None
    truth_wrench: FloatArray | None
    truth_raw: FloatArray | None
    mass: float | None
    truth_label: str = "simulated truth"
    isolated: tuple[str, ...] = ISOLATED_KINDS

    @property
    def duration(self) -> float:
        """Length of the estimate (s)."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    @property
    def dt(self) -> float:
        """Median sample interval (s)."""
        return float(np.median(np.diff(self.t))) if self.t.size > 1 else 0.0

    def spans(self) -> list[tuple[float, float, str]]:
        """``(t_start, t_end, kind)`` of every event."""
        ev = self.events
        return [(float(a), float(b), str(k)) for a, b, k in
                zip(ev["t_start"], ev["t_end"], ev["kind"], strict=True)]


def events_frame(events: EventsTable, run: RunRecord | None) -> pd.DataFrame:
    """The events table to show: ``events.csv`` with the ``t_detect`` and the isolation
    ``flags`` that ``run.json`` records per event (columns added only when recorded)."""
    frame = events.to_frame()
    if run is None or not len(frame):
        return frame
    t_detect = {e.id: e.t_detect for e in run.events if math.isfinite(e.t_detect)}
    flags = {e.id: ", ".join(e.isolation.flags) for e in run.events
             if e.isolation is not None and e.isolation.flags}
    ids = frame["id"].to_numpy()
    if t_detect:
        frame["t_detect"] = [t_detect.get(int(i), np.nan) for i in ids]
    if flags:
        frame["flags"] = [flags.get(int(i), "") for i in ids]
    return frame


def isolated_kinds(run: RunRecord | None) -> tuple[str, ...]:
    """The event kinds the replay of ``run`` isolated (:data:`ISOLATED_KINDS` without one)."""
    return run.options.isolation.kinds if run is not None else ISOLATED_KINDS


def _reference(d: ReplayData) -> tuple[FloatArray | None, FloatArray | None, str]:
    """(time on the estimate's clock, (m, 6) wrench, label) of the reference: the simulated
    truth, else the F/T sensor's wrench that replay wrote on the estimate's grid."""
    est, tr = d.estimate, d.truth
    if tr is not None:
        if "t_ns" in tr.columns and est.t_ns is not None:
            t0_est = int(est.t_ns[0]) - round(float(est.t[0]) * 1e9)
            tt = (tr["t_ns"].to_numpy(dtype=np.int64) - t0_est) / 1e9
        else:
            tt = tr["t"].to_numpy(dtype=float)
        return tt, tr[list(_WRENCH)].to_numpy(dtype=float), "simulated truth"
    if est.ft is not None:
        ok = np.all(np.isfinite(est.ft), axis=1)
        if ok.any():
            return est.t[ok], est.ft[ok], "F/T sensor"
    return None, None, "simulated truth"


def replay_view(d: ReplayData) -> ReplayView:
    """Arrays, thresholds, gains and the aligned reference of one replay."""
    est, run = d.estimate, d.run
    kf = km = f_c = None
    f_k = mass = None
    if run is not None:
        kf = run.options.gains.k_force
        km = run.options.gains.k_torque
        f_c = run.thresholds.f_c if np.all(np.isfinite(run.thresholds.f_c)) else None
        f_k = finite(run.thresholds.f_k)
        mass = finite(run.vehicle.mass) if run.vehicle is not None else None
    truth_t, truth_raw, label = _reference(d)
    truth_w = truth_raw
    if truth_t is not None and truth_raw is not None and kf is not None and km is not None \
            and truth_t.size > 1:
        dt = float(np.median(np.diff(truth_t)))
        truth_w = first_order_lowpass(truth_raw, np.concatenate([kf, km]), dt)
    return ReplayView(est.t, est.force, est.torque, est.hp, est.flags,
                      events_frame(d.events, run), kf, km, f_c, f_k, truth_t, truth_w,
                      truth_raw, mass, label, isolated_kinds(run))


def window(t: FloatArray, lo: float, hi: float) -> slice:
    """The samples of the sorted times ``t`` within [lo, hi], as a slice."""
    return slice(int(np.searchsorted(t, lo, "left")), int(np.searchsorted(t, hi, "right")))
