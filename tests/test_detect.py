"""Collision detection (40)-(41), contact, takeoff/landing and event segmentation."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _wrench_truth import simulate

from wrenchid.detect import DetectorConfig, StreamingDetector, detect, detector_signals
from wrenchid.errors import ConfigError
from wrenchid.estimate import (
    EstimatorGains,
    EstimatorInput,
    WrenchEstimate,
    estimate,
    first_order_lowpass,
)
from wrenchid.frames import quat_rotate
from wrenchid.isolate import isolate
from wrenchid.vehicle import Vehicle, load_vehicle

VEHICLES = Path(__file__).resolve().parents[1] / "datasets" / "vehicles"
DT = 1e-3
GAINS = EstimatorGains(50.0, 30.0)


@pytest.fixture(scope="module")
def hummingbird() -> Vehicle:
    return load_vehicle(VEHICLES / "hummingbird.yaml")


def synthetic(force: np.ndarray, torque: np.ndarray | None = None) -> WrenchEstimate:
    n = force.shape[0]
    return WrenchEstimate(np.arange(n) * DT, force, np.zeros((n, 3)) if torque is None else torque,
                          "hybrid", GAINS)


def half_sine(t: np.ndarray, t0: float, width: float, peak: float) -> np.ndarray:
    s = (t - t0) / width
    return np.where((s >= 0) & (s <= 1), peak * np.sin(np.pi * np.clip(s, 0, 1)), 0.0)


def test_streaming_matches_vectorised(rng: np.random.Generator) -> None:
    """StreamingDetector and the vectorised signals: same hp to 1e-9, same booleans, across the
    block boundaries of the vectorised code (70 000 samples)."""
    n = 70_000
    t = np.arange(n) * DT
    force = 0.05 * rng.normal(size=(n, 3)) + 0.4 * np.sin(2 * np.pi * 0.3 * t)[:, None]
    for t0, peak in ((3.0, 4.0), (7.5, -2.5), (12.0, 1.5)):
        force[:, 0] += half_sine(t, t0, 0.02, peak)
    force[14000:16000, 1] += 1.2  # a sustained contact
    force[32000:33500, 2] += 1.5  # one across a block boundary
    for kind, order, cutoff in (("butter", 2, 2.0), ("bessel", 4, 5.0), ("butter", 1, 0.5)):
        cfg = DetectorConfig(highpass=kind, order=order, cutoff_hz=cutoff, f_c=(0.5, 0.6, 0.7),
                             f_k=0.9, t_k=0.15)
        hp, cd, cd0, contact, _ = detector_signals(force, DT, cfg, np.array(cfg.f_c), 0.9)
        det = StreamingDetector(cfg, DT)
        out = [det.step(f) for f in force]
        hp_s = np.array([o.hp for o in out])
        assert np.abs(hp_s - hp).max() <= 1e-9 * np.abs(hp).max()
        np.testing.assert_array_equal([o.cd for o in out], cd)
        np.testing.assert_array_equal([o.cd0 for o in out], cd0)
        np.testing.assert_array_equal([o.contact for o in out], contact)
        assert cd.any() and contact.any() and not contact.all()
        # the vectorised detect() with the same explicit thresholds gives the same signals
        d = detect(synthetic(force), cfg)
        np.testing.assert_array_equal(d.cd, cd)
        np.testing.assert_array_equal(d.contact, contact)


@pytest.mark.parametrize(("kind", "order"), [("butter", 2), ("butter", 4)])
def test_highpass_is_a_butterworth(kind: str, order: int) -> None:
    """Steady-state gain of H against the Butterworth magnitude 1/sqrt(1 + (f_c/f)^(2N)):
    −3 dB at the cutoff, (f/f_c)^N well below it, 1 well above (within 1 %; the bilinear
    transform warps frequencies by less than that at f << f_s)."""
    cfg = DetectorConfig(highpass=kind, order=order, cutoff_hz=2.0, f_c=1.0, f_k=1.0)
    t = np.arange(40_000) * DT
    for f in (0.5, 2.0, 8.0, 50.0):
        x = np.sin(2 * np.pi * f * t)
        hp, *_ = detector_signals(np.stack([x, x, x], axis=1), DT, cfg, np.ones(3), 1.0)
        tail = hp[20_000:, 0]
        gain = np.sqrt(2.0) * tail.std()
        expected = 1.0 / np.sqrt(1.0 + (2.0 / f) ** (2 * order))
        assert gain == pytest.approx(expected, rel=0.01), f


def test_collision_detected_within_20ms_under_wind(hummingbird: Vehicle,
                                                   rng: np.random.Generator) -> None:
    """A 15 ms, 6 N impact during a 0.8 N, 0.4 Hz wind-like force, with accelerometer noise.

    The hybrid estimate of the solve_ivp truth goes through the default detector (thresholds
    from the free-flight noise and the weight): exactly one collision, detected within 20 ms of
    the true onset; the wind alone is never a collision.
    """
    t_hit = 1.5

    def wrench(t: float) -> np.ndarray:
        f = np.zeros(6)
        f[1] = 0.8 * np.sin(2 * np.pi * 0.4 * t)
        f[0] = -float(half_sine(np.array([t]), t_hit, 0.015, 6.0)[0])
        f[3:] = np.cross([0.27, 0.02, 0.0], f[:3])
        return f

    tr = simulate(hummingbird, 3.0, DT, wrench, breaks=[t_hit], rtol=1e-9, atol=1e-10)
    accel = tr.accel + rng.normal(scale=0.05, size=tr.accel.shape)
    inp = EstimatorInput(tr.t, accel, tr.gyro, tr.attitude, tr.tau, tr.velocity)
    est = estimate(inp, hummingbird, GAINS)
    det = detect(est, mass=hummingbird.mass, attitude=tr.attitude, velocity=tr.velocity)
    collisions = [e for e in det.events if e.kind == "collision"]
    assert len(collisions) == 1
    ev = collisions[0]
    assert 0.0 <= ev.t_detect - t_hit <= 0.020
    assert abs(ev.t_start - t_hit) <= 0.020
    assert ev.peak_force > 1.0
    assert not any(e.kind in ("takeoff", "landing") for e in det.events)
    assert det.flying.all()


def test_slow_push_is_a_contact_not_a_collision() -> None:
    """A 2 N push ramped over 1 s and held: CD stays low, CD0 and the contact signal fire: kind
    ``contact``. (A second-order Butterworth high-pass answers a ramp of slope S with
    S/(s² + √2 ω_c s + ω_c²), whose peak is 0.456 S/ω_c ≈ 0.073 N for 2 N/s at 2 Hz.)"""
    n = 6000
    t = np.arange(n) * DT
    push = np.clip(t - 2.0, 0.0, 1.0) * 2.0 - np.clip(t - 4.0, 0.0, 1.0) * 2.0
    force = np.zeros((n, 3))
    force[:, 0] = push
    cfg = DetectorConfig(f_c=0.3, f_k=0.5, t_k=0.2)
    det = detect(synthetic(force), cfg)
    assert np.abs(det.hp).max() == pytest.approx(0.456 * 2.0 / (2 * np.pi * 2.0), rel=0.01)
    kinds = [e.kind for e in det.events]
    assert kinds == ["contact"]
    ev = det.events[0]
    # the event spans the time the force is above the release level (half of f_k = 0.25 N)
    assert ev.t_start == pytest.approx(2.125, abs=2e-3)
    assert ev.t_end == pytest.approx(4.875, abs=2e-3)


def test_low_frequency_disturbance_is_wind() -> None:
    """A brief (100 ms) gust above f_k but shorter than T_k and too slow for the high-pass
    threshold: a low-frequency disturbance, kind ``wind``."""
    n = 8000
    t = np.arange(n) * DT
    force = np.zeros((n, 3))
    force[:, 1] = 1.0 * np.exp(-((t - 4.0) / 0.05) ** 2)  # 100 ms gust, slow against 20 Hz
    cfg = DetectorConfig(f_c=2.0, f_k=0.6, t_k=0.5, cutoff_hz=1.0)
    det = detect(synthetic(force), cfg)
    assert [e.kind for e in det.events] == ["wind"]


def test_takeoff_and_landing_from_the_weight(hummingbird: Vehicle) -> None:
    """§VI-D: landed while the ground carries the weight. Support force W on the ground, falling
    to 0 over 0.3 s at takeoff (true takeoff: 2.3 s, when it reaches 0), rising again from 6.0 s
    (true touchdown) over 0.5 s; tilted 5 degrees so the vertical is taken in the world frame."""
    n = 9000
    t = np.arange(n) * DT
    w = hummingbird.mass * 9.81
    support = np.where(t < 2.0, w, np.clip(1 - (t - 2.0) / 0.3, 0, 1) * w)
    support = np.where(t >= 6.0, np.clip((t - 6.0) / 0.5, 0, 1) * w, support)
    half = np.radians(5.0) / 2
    q = np.tile([np.cos(half), 0.0, np.sin(half), 0.0], (n, 1))
    world = np.zeros((n, 3))
    world[:, 2] = -support  # the ground pushes up (−z in NED)
    body = quat_rotate(q * [1, -1, -1, -1], world)
    det = detect(synthetic(body), mass=hummingbird.mass, attitude=q)
    kinds = [(e.kind, e.t_start) for e in det.events if e.kind in ("takeoff", "landing")]
    assert [k for k, _ in kinds] == ["takeoff", "landing"]
    assert kinds[0][1] == pytest.approx(2.3, abs=0.2)
    assert kinds[1][1] == pytest.approx(6.0, abs=0.2)
    assert not det.flying[:1900].any() and det.flying[2500:5900].all()
    assert not any(e.kind == "collision" for e in det.events)


@pytest.mark.parametrize(("sideways", "landed"), [(0.3, True), (0.9, True), (1.1, False),
                                                  (2.0, False)])
def test_a_support_leaning_past_45_degrees_is_not_the_ground(
        hummingbird: Vehicle, sideways: float, landed: bool) -> None:
    """A vehicle held up by a wall (pressed against it, friction carrying its weight) feels a
    force that is mostly horizontal; the ground's is mostly vertical. The weight carried from
    3 s to 6 s with a horizontal part of ``sideways`` times the vertical one: landed only within
    45° of the vertical (a ratio up to tan 45° = 1)."""
    n = 9000
    t = np.arange(n) * DT
    w = hummingbird.mass * 9.81
    ramp = np.clip((t - 3.0) / 0.1, 0, 1) * np.clip((6.0 - t) / 0.1, 0, 1)
    world = np.zeros((n, 3))
    world[:, 2] = -w * ramp
    world[:, 0] = sideways * w * ramp
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    det = detect(synthetic(world), mass=hummingbird.mass, attitude=q)
    kinds = [e.kind for e in det.events]
    if landed:
        assert kinds == ["landing", "takeoff"], kinds
    else:
        assert "landing" not in kinds and "takeoff" not in kinds and det.flying.all(), kinds
        assert "collision" in kinds or "contact" in kinds


def test_default_thresholds_follow_the_noise(rng: np.random.Generator) -> None:
    """White noise σ through a 2 Hz high-pass at 1 kHz keeps ~99.5 % of its variance, so
    f_c,i = k σ within 5 %; with the mass given, the floor 0.02 𝓜g applies to quiet data."""
    n = 30_000
    sigma = np.array([0.2, 0.3, 0.4])
    force = rng.normal(size=(n, 3)) * sigma
    det = detect(synthetic(force), DetectorConfig(k_sigma=6.0))
    np.testing.assert_allclose(det.f_c, 6.0 * sigma, rtol=0.05)
    quiet = detect(synthetic(1e-4 * force), DetectorConfig(), mass=0.55)
    np.testing.assert_allclose(quiet.f_c, 0.02 * 0.55 * 9.81)
    assert quiet.f_k == pytest.approx(0.04 * 0.55 * 9.81)
    assert quiet.events == ()


def test_separation_merges_close_events() -> None:
    """Two impacts 150 ms apart are one event with the default 0.25 s separation (which also
    absorbs the high-pass rebound after each impact); without merging each impact and each
    rebound of the high-pass (its output integrates to zero) is an event of its own."""
    n = 6000
    t = np.arange(n) * DT
    force = np.zeros((n, 3))
    for t0 in (1.0, 1.15, 4.0):
        force[:, 0] += half_sine(t, t0, 0.02, 3.0)
    cfg = DetectorConfig(f_c=0.5, f_k=5.0, min_separation=0.25)
    det = detect(synthetic(force), cfg)
    assert [e.kind for e in det.events] == ["collision", "collision"]
    assert det.events[0].t_start < 1.01 < 1.15 < det.events[0].t_end < 1.5
    assert [e.id for e in det.events] == [1, 2]
    split = detect(synthetic(force), DetectorConfig(f_c=0.5, f_k=5.0, min_separation=0.0))
    starts = [e.t_start for e in split.events]
    assert len(starts) == 6
    assert any(abs(s - 1.0) < 0.01 for s in starts) and any(abs(s - 1.15) < 0.01 for s in starts)


def test_gaps_cannot_trigger() -> None:
    n = 5000
    force = np.zeros((n, 3))
    force[2000:, 0] = 3.0  # a jump where the data were missing
    valid = np.ones(n, dtype=bool)
    valid[1990:2010] = False
    cfg = DetectorConfig(f_c=0.5, f_k=5.0, settle_s=0.6)
    assert detect(synthetic(force), cfg).events
    det = detect(synthetic(force), cfg, valid=valid)
    assert det.events == ()
    assert not det.usable[1990:2610].any() and det.usable[2620:].all()


def test_config_errors() -> None:
    with pytest.raises(ConfigError, match="order"):
        DetectorConfig(order=0)
    with pytest.raises(ConfigError, match="type"):
        DetectorConfig(highpass="cheby3")
    with pytest.raises(ConfigError, match="f_c"):
        DetectorConfig(f_c=-1.0)
    with pytest.raises(ConfigError, match="Nyquist"):
        DetectorConfig(cutoff_hz=600.0, f_c=1.0, f_k=1.0).highpass_coefficients(DT)
    with pytest.raises(ConfigError, match=r"landed_fraction: .*\(0, 1\], got 5"):
        DetectorConfig(landed_fraction=5.0)
    with pytest.raises(ConfigError, match="explicit thresholds"):
        StreamingDetector(DetectorConfig(), DT)
    cfg = DetectorConfig.for_vehicle(load_vehicle(VEHICLES / "hummingbird.yaml"))
    assert cfg.f_c == pytest.approx((0.1 * 0.55 * 9.81,) * 3)


# ---- impact sequences, loads, thresholds that what is detected cannot corrupt ---------------

BOUNCES = (2.5, 3.1, 3.7)  # s: a vehicle that bounces off a wall and hits it again, twice


def _estimate(vehicle: Vehicle, tr: object, rng: np.random.Generator) -> WrenchEstimate:
    accel = tr.accel + rng.normal(scale=0.05, size=tr.accel.shape)  # type: ignore[attr-defined]
    inp = EstimatorInput(tr.t, accel, tr.gyro, tr.attitude, tr.tau,  # type: ignore[attr-defined]
                         tr.velocity)  # type: ignore[attr-defined]
    return estimate(inp, vehicle, GAINS)


def test_a_bounce_sequence_is_one_collision_per_impact(hummingbird: Vehicle,
                                                       rng: np.random.Generator) -> None:
    """Three impacts on the front of the hull, 0.6 s apart, each a 6 ms half-sine of
    150 N (0.57 N·s, a bounce of a 0.55 kg vehicle at 0.5 m/s; the estimate peaks near 28 N,
    like the stock wall's hits in the multi-collision flight). The high-pass rings for about
    half a second after each (its rebound lobe stays above the release level), so hysteresis
    alone merges all three into one event; each new rise of the force starts a collision of
    its own: three collisions, onsets within 10 ms of the truth, each isolated on its own window
    at the true contact point (the front face, x = 0.27 m, 2 cm off centre) with the force's
    direction in the body (the vehicle yaws between the hits)."""
    def wrench(t: float) -> np.ndarray:
        f = np.zeros(6)
        f[0] = -sum(float(half_sine(np.array([t]), h, 0.006, 150.0)[0]) for h in BOUNCES)
        f[1] = 0.05 * f[0]  # a little friction sideways, so that the point is not on an axis
        f[3:] = np.cross([0.27, 0.02, 0.0], f[:3])
        return f

    tr = simulate(hummingbird, 7.0, DT, wrench, breaks=[*BOUNCES, *(h + 0.006 for h in BOUNCES)],
                  rtol=1e-7, atol=1e-8, max_step=0.02)
    est = _estimate(hummingbird, tr, rng)
    det = detect(est, mass=hummingbird.mass, attitude=tr.attitude, velocity=tr.velocity)
    from wrenchid.detect.segment import hysteresis
    from wrenchid.detect.signals import over

    keep = over(det.hp, 0.5 * det.f_c) | det.cd
    merged = hysteresis(det.cd, keep, round(0.25 / DT))
    assert len(merged) == 1  # what grouping by the high-pass alone gives
    hits = [e for e in det.events if e.kind == "collision"]
    assert [e.kind for e in det.events] == ["collision"] * 3
    for e, h in zip(hits, BOUNCES, strict=True):
        assert abs(e.t_start - h) <= 0.010, (e.t_start, h)
        assert e.t_start < e.t_end < h + 0.6
    iso = isolate(det, est, hummingbird, attitude=tr.attitude, position=tr.position)
    for e in hits:
        c = iso.by_event()[e.id]
        np.testing.assert_allclose(c.point[:2], [0.27, 0.02], atol=0.005)
        true_dir = np.array([-1.0, -0.05, 0.0]) / np.hypot(1.0, 0.05)
        assert np.degrees(np.arccos(np.clip(c.normal_body @ true_dir, -1, 1))) < 1.0
        assert not c.flags


LOAD_ON = (2.0, 4.4)  # s: the payload hangs on between these


@pytest.fixture(scope="module")
def payload_flights(hummingbird: Vehicle) -> dict[str, object]:
    """Hover 6 s at 500 Hz; a payload of 0.5 N or 1 N (a weight: vertical in the world) hung
    from 2 s to 4.4 s, under the body origin or 8 cm forward and 5 cm to the right of it (a CoG
    offset, which tilts the vehicle under it)."""
    from _wrench_truth import payload_wrench

    kw = {"rtol": 1e-7, "atol": 1e-8, "max_step": 0.02}
    out: dict[str, object] = {"free": simulate(hummingbird, 6.0, 2 * DT, **kw)}
    for weight in (0.5, 1.0):
        for name, point in (("centre", (0.0, 0.0, 0.03)), ("offset", (0.08, 0.05, 0.03))):
            out[f"{weight}-{name}"] = simulate(
                hummingbird, 6.0, 2 * DT, state_wrench=payload_wrench(weight, *LOAD_ON, point),
                breaks=list(LOAD_ON), **kw)
    return out


@pytest.mark.parametrize("weight", [0.5, 1.0])
@pytest.mark.parametrize("where", ["centre", "offset"])
def test_a_payload_is_one_load_event(hummingbird: Vehicle, payload_flights: dict[str, object],
                                     weight: float, where: str) -> None:
    """A payload attached in hover and released 4 s later: one ``load`` event from the step to
    the release (within 20 ms of each), no collision, no contact; its force (world: straight
    down, the weight, within 3 %) and its attachment point on the hull's bottom face (the line of
    action through the torque, within 1 cm of the truth)."""
    tr = payload_flights[f"{weight}-{where}"]
    est = _estimate(hummingbird, tr, np.random.default_rng(7))
    det = detect(est, mass=hummingbird.mass, attitude=tr.attitude,  # type: ignore[attr-defined]
                 velocity=tr.velocity)  # type: ignore[attr-defined]
    assert [e.kind for e in det.events] == ["load"], [(e.kind, e.t_start) for e in det.events]
    ev = det.events[0]
    assert abs(ev.t_start - LOAD_ON[0]) <= 0.02 and abs(ev.t_end - LOAD_ON[1]) <= 0.02
    assert ev.peak_force == pytest.approx(weight, rel=0.03)
    c = isolate(det, est, hummingbird, attitude=tr.attitude).by_event()[ev.id]  # type: ignore[attr-defined]
    np.testing.assert_allclose(c.force_world, [0.0, 0.0, weight], atol=0.03 * weight)
    point = (0.0, 0.0, 0.03) if where == "centre" else (0.08, 0.05, 0.03)
    np.testing.assert_allclose(c.point, point, atol=0.01)
    assert np.all(np.isnan(c.normal)) and np.all(np.isnan(c.plane_point))


@pytest.mark.parametrize("weight", [0.5, 1.0])
def test_a_payload_does_not_raise_the_thresholds(hummingbird: Vehicle,
                                                 payload_flights: dict[str, object],
                                                 weight: float) -> None:
    """Without floors, f_k and f_c are pure noise statistics: with the payload on for 40 % of
    the flight they stay within 20 % of the same flight without it (a spread pooled over the
    flight would put f_k above the payload's weight: the 1 N load raised it fivefold)."""
    cfg = DetectorConfig(floor_fraction=0.0)
    dets = {}
    for name in ("free", f"{weight}-centre"):
        tr = payload_flights[name]
        est = _estimate(hummingbird, tr, np.random.default_rng(7))
        dets[name] = detect(est, cfg, mass=hummingbird.mass,
                            attitude=tr.attitude)  # type: ignore[attr-defined]
    free, loaded = dets["free"], dets[f"{weight}-centre"]
    assert loaded.f_k == pytest.approx(free.f_k, rel=0.2)
    np.testing.assert_allclose(loaded.f_c, free.f_c, rtol=0.2)
    assert loaded.f_k < 0.2 * weight


def test_a_collision_on_top_of_a_load_is_found(hummingbird: Vehicle) -> None:
    """A 1 N load from 2 s to 6 s and a 6 N, 15 ms impact at 4 s while it hangs: one load and one
    collision (onset within 10 ms); the release is part of the load, not a collision."""
    from _wrench_truth import payload_wrench

    def impact(t: float) -> np.ndarray:
        f = np.zeros(6)
        f[1] = float(half_sine(np.array([t]), 4.0, 0.015, 6.0)[0])
        f[3:] = np.cross([0.0, -0.27, 0.0], f[:3])
        return f

    tr = simulate(hummingbird, 7.0, DT, impact, breaks=[2.0, 4.0, 4.015, 6.0], rtol=1e-7,
                  atol=1e-8, max_step=0.02,
                  state_wrench=payload_wrench(1.0, 2.0, 6.0, (0.0, 0.0, 0.03)))
    est = _estimate(hummingbird, tr, np.random.default_rng(3))
    det = detect(est, mass=hummingbird.mass, attitude=tr.attitude)
    kinds = [(e.kind, round(e.t_start, 3)) for e in det.events]
    assert [k for k, _ in kinds] == ["load", "collision"], kinds
    assert abs(det.events[1].t_start - 4.0) <= 0.010
    assert abs(det.events[0].t_end - 6.0) <= 0.02


def test_a_held_push_sideways_is_a_contact_not_a_load() -> None:
    """A 2 N step pushing the vehicle sideways and held 2 s: a surface, not a weight (a load pulls
    within 60° of straight down): a collision at the onset and a contact, no load."""
    n = 6000
    t = np.arange(n) * DT
    force = np.zeros((n, 3))
    force[(t >= 2.0) & (t < 4.0), 1] = 2.0
    force = first_order_lowpass(force, 50.0, DT)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    det = detect(synthetic(force), DetectorConfig(f_c=0.3, f_k=0.5), attitude=q)
    assert [e.kind for e in det.events] == ["collision", "contact"], det.events
    down = detect(synthetic(force[:, [2, 0, 1]]), DetectorConfig(f_c=0.3, f_k=0.5), attitude=q)
    assert [e.kind for e in down.events] == ["load"]


def test_thresholds_say_where_they_came_from(hummingbird: Vehicle) -> None:
    """Detection.sources: ``given`` for thresholds in the config, ``automatic from this flight``
    for the others; with_vehicle_thresholds takes the vehicle file's detector section when it
    was measured with the same high-pass and K_I,f, and says why not otherwise."""
    from wrenchid.detect import with_vehicle_thresholds
    from wrenchid.vehicle import DetectorSection

    force = 0.01 * np.random.default_rng(1).normal(size=(5000, 3))
    det = detect(synthetic(force), DetectorConfig(f_c=0.3))
    assert det.sources == {"f_c": "given", "f_k": "automatic from this flight"}
    section = DetectorSection(f_c=np.array([0.1, 0.2, 0.3]), f_k=0.4, k_sigma=6.0,
                              highpass="butter", order=2, cutoff_hz=2.0,
                              k_force=np.array([50.0, 50.0, 50.0]))
    veh = replace(hummingbird, detector=section)
    cfg, sources, notes = with_vehicle_thresholds(DetectorConfig(f_k=0.9), veh, 50.0)
    assert cfg.f_c == (0.1, 0.2, 0.3) and cfg.f_k == 0.9 and not notes
    assert sources == {"f_c": "vehicle file", "f_k": "option"}
    cfg, sources, notes = with_vehicle_thresholds(DetectorConfig(cutoff_hz=5.0), veh, 50.0)
    assert cfg.f_c is None and sources == {} and "cutoff 2 Hz, not 5 Hz" in notes[0]
    cfg, _, notes = with_vehicle_thresholds(DetectorConfig(), veh, 40.0)
    assert cfg.f_c is None and "K_I,f" in notes[0]
