"""Collision detection, loads, contact, takeoff and landing: section VI-A and VI-D of the paper.

Per-sample signals, computed from the estimated external force f̂_e (body FRD), with any
modelled aerodynamic drag removed first (:mod:`wrenchid.estimate.drag`):

* ``hp``: the high-pass-filtered force H(f̂_e), a discrete IIR (Butterworth or Bessel, from
  :func:`scipy.signal.iirfilter`) started at rest.
* ``cd``: the collision-detection signal of (40), true when some axis has |H(f̂_e,i)| > f_c,i.
  The paper writes H(|f̂_e,i|); the magnitude is taken after the filter here, because filtering
  |f̂_e,i| rectifies a slowly reversing wind force into a spurious high-frequency edge.
* ``cd0``: the threshold signal of (41), ‖f̂_e‖ ≥ f_k.
* ``contact``: ‖f̂_e‖ ≥ f_k without interruption for at least T_k.

:class:`StreamingDetector` produces them one sample at a time (the simulator's reflexes);
:func:`detect` produces the same values vectorised (:func:`scipy.signal.lfilter`, the same
coefficients and initial state) and then segments the flight into events (the rules in detail
in the modules named):

* ``takeoff`` / ``landing`` (:mod:`~wrenchid.detect.ground`): the vehicle is on the ground while
  the ground carries a sizeable part of its weight, −(R f̂_e)_z > ``landed_fraction`` 𝓜g,
  leaning at most ``landed_max_lean`` from the vertical; the landing is moved back to the
  touch.
* in flight (:mod:`~wrenchid.detect.segment`), hysteresis segmentation of the high-pass signal
  gives the collision candidates. **Onsets split events**: inside a run of the high-pass signal
  (which rings for a few tenths of a second after an impact), each new rise of the force over
  its running median, at least ``min_separation`` after the previous onset, starts a new
  ``collision`` with its own onset and its own isolation window, so that a vehicle that
  bounces off a wall and hits it again 0.6 s later gives one collision per impact. A candidate
  whose force settles and stays (held for T_k at least ``load_ratio`` of its rise, at least
  f_k) is a ``load``: one event from the step to its release (the release step is part of
  it), not a collision; collisions on top of a load are still found, and the load's force is
  removed before the force-magnitude segmentation, which gives ``contact`` (held for T_k) and
  ``wind`` (shorter, or the vehicle moving against the force as against drag).
* thresholds left unset (:mod:`~wrenchid.detect.noise`) come from noise statistics that what is
  to be detected cannot corrupt: spreads about a piecewise-constant level in windows of
  ``noise_window`` seconds, the median over the windows (and the 25 % quantile of the window
  levels of ‖f̂_e‖ for f_k's level); ``Detection.sources`` says where each came from.

Modules: :mod:`~wrenchid.detect.config`, :mod:`~wrenchid.detect.signals`,
:mod:`~wrenchid.detect.noise`, :mod:`~wrenchid.detect.ground`,
:mod:`~wrenchid.detect.segment`, :mod:`~wrenchid.detect.events`, :mod:`~wrenchid.detect.core`.
"""

from __future__ import annotations

from wrenchid.detect.config import (
    EVENT_KINDS,
    HIGHPASS_TYPES,
    THRESHOLD_AUTOMATIC,
    THRESHOLD_GIVEN,
    THRESHOLD_OPTION,
    THRESHOLD_VEHICLE,
    DetectorConfig,
    HighpassType,
    with_vehicle_thresholds,
)
from wrenchid.detect.core import detect
from wrenchid.detect.events import Detection, Event
from wrenchid.detect.signals import DetectorSample, StreamingDetector, detector_signals

__all__ = [
    "EVENT_KINDS",
    "HIGHPASS_TYPES",
    "THRESHOLD_AUTOMATIC",
    "THRESHOLD_GIVEN",
    "THRESHOLD_OPTION",
    "THRESHOLD_VEHICLE",
    "Detection",
    "DetectorConfig",
    "DetectorSample",
    "Event",
    "HighpassType",
    "StreamingDetector",
    "detect",
    "detector_signals",
    "with_vehicle_thresholds",
]
