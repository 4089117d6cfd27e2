"""Identification of the propulsion and rigid-body model from stand and flight logs.

Public API::

    from wrenchid.identify import IdentifyOptions, identify
    result = identify(["stand.mcap", "flight.mcap"], vehicle, IdentifyOptions())
    result.write("params.yaml", "report_data/")   # both or, on a failure, neither

* :func:`identify` (log files) and :func:`identify_recordings` (Recordings already read) run
  the modes on the logs (each log's mode from its streams, or ``IdentifyOptions.mode``) and
  return an :class:`IdentificationResult`: the updated vehicle, one :class:`ModeResult` per
  mode (:class:`ParameterEstimate`, :class:`FitRecord`, :class:`DataUsed`), and
  ``write``/``save``/``write_report_data``.
* The modes, on aligned logs (``wrenchid identify --mode``):

  * :func:`identify_stand` (:class:`StandOptions`): the whole vehicle on a six-axis F/T sensor
    (paper Fig. 13): per-group k_T, k_Q, I_r (→ C_T, C_Q) through B of eq. (5) and (7), and
    K_q0, K_q1 of eq. (8).
  * :func:`identify_rotor_stand` (:class:`RotorStandOptions`): one motor-propeller on a thrust
    stand, one file or many.
  * :func:`identify_flight` (:class:`FlightOptions`): inertia and CoG from free flight
    through eq. (2), mass or k_T from the thrust balance.

* :func:`fit_linear` on a :class:`Design` gives a :class:`LinearFit` with a
  :class:`FitQuality`: the regression every mode uses.

Every mode runs the same stages, and keeps only its regressors and its own checks:

1. prepare (:mod:`~wrenchid.identify.prepare`): options checked; per log, samples screened,
   bridged, low-passed on both sides, kept clear of filter edges, held-out block, decimation,
   telemetry read with its delay and the search for that delay;
2. design (the mode's module): the regressors of its equations;
3. fit (:mod:`~wrenchid.identify.regression`): weighted least squares with a robust loss,
   sandwich (batch-means) standard errors and Student-t intervals;
4. validate (:mod:`~wrenchid.identify.validate`): R², RMS and condition number on the fitted
   rows and on the held-out block, the fit records and report tables;
5. provenance (:mod:`~wrenchid.identify.provenance`): the data used (sha256, time ranges,
   exclusions) and the options, written into the vehicle file.
"""

from __future__ import annotations

from wrenchid.identify.api import IdentifyOptions, identify, identify_recordings
from wrenchid.identify.flight import FlightOptions, identify_flight
from wrenchid.identify.regression import Design, FitQuality, LinearFit, fit_linear
from wrenchid.identify.result import (
    DataUsed,
    FitRecord,
    IdentificationResult,
    ModeResult,
    ParameterEstimate,
)
from wrenchid.identify.rotor_stand import RotorStandOptions, identify_rotor_stand
from wrenchid.identify.stand import StandOptions, identify_stand

__all__ = [
    "DataUsed",
    "Design",
    "FitQuality",
    "FitRecord",
    "FlightOptions",
    "IdentificationResult",
    "IdentifyOptions",
    "LinearFit",
    "ModeResult",
    "ParameterEstimate",
    "RotorStandOptions",
    "StandOptions",
    "fit_linear",
    "identify",
    "identify_flight",
    "identify_recordings",
    "identify_rotor_stand",
    "identify_stand",
]
