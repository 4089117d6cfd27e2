"""The simulator's detection scenarios replayed against their truth: a bounce sequence, payload
steps, a fast flight under drag (wrenchid.sim.detection_scenarios; real MCAP logs through the
simulator's writer, read back by wrenchid's reader)."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from wrenchid.calibrate import calibrate
from wrenchid.detect import DetectorConfig
from wrenchid.frames import quat_rotate
from wrenchid.replay import ReplayOptions, run_replay
from wrenchid.sim.detection_scenarios import PAYLOAD_WINDOW
from wrenchid.sim.output import write_outputs
from wrenchid.sim.runner import simulate
from wrenchid.sim.scenarios import build
from wrenchid.vehicle import load_vehicle

pytestmark = pytest.mark.slow


def _sim(root: Path, name: str, seed: int = 3, **options: Any) -> dict[str, Path]:
    tag = "-".join(f"{k}{v}" for k, v in options.items())
    return write_outputs(simulate(build(name, **options), seed=seed),
                         root / f"{name}-{seed}-{tag}", "mcap")


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("detection_scenarios")


def _wall_onsets(truth: pd.DataFrame) -> list[float]:
    """Onsets of the wall contact episodes (touches closer than 50 ms are one)."""
    t = truth.t.to_numpy()
    idx = np.flatnonzero((truth.contact_plane_name == "wall").to_numpy())
    starts = [int(idx[0])] + [int(b) for a, b in itertools.pairwise(idx) if b - a > 50]
    return [float(t[i]) for i in starts]


@pytest.mark.parametrize("seed", [3, 4])
def test_a_bounce_sequence_gives_one_collision_per_impact(root: Path, seed: int) -> None:
    """``wrenchid simulate bounce``: the vehicle bounces off the stock wall and hits it again,
    three times 0.6-0.8 s apart after the first hit: one collision per impact, onsets within
    10 ms of the truth, no other event; each isolated on its own window: the contact point on
    the hull's front face (x = 0.27 m), the contact plane within 2 cm of the wall (x = 1 m,
    Fig. 11's measure n·(r_p − o)) and its normal within 2° of the true contact impulse (the
    wall's friction, μ = 0.3, tilts the real force by up to 17° from the wall normal when the
    vehicle slides, and the normal is taken from the force, as in (42))."""
    paths = _sim(root, "bounce", seed)
    truth = pd.read_parquet(paths["truth"])
    onsets = _wall_onsets(truth)
    gaps = np.diff(onsets[1:])
    assert len(onsets) >= 4 and np.all((gaps >= 0.5) & (gaps <= 0.8)), (onsets, gaps)
    res = run_replay(paths["log"], load_vehicle(paths["vehicle"]))
    assert [e.kind for e in res.detection.events] == ["collision"] * len(onsets)
    contacts = res.isolation.by_event()
    tt = truth.t.to_numpy()
    touching = (truth.contact_plane_name == "wall").to_numpy()
    q = truth[["qw", "qx", "qy", "qz"]].to_numpy()
    f_contact = truth[["f_contact_x", "f_contact_y", "f_contact_z"]].to_numpy()
    for ev, onset in zip(res.detection.events, onsets, strict=True):
        assert abs(ev.t_start - onset) <= 0.010, (ev.t_start, onset)
        c = contacts[ev.id]
        assert c.point[0] > 0.255, c.point  # the front face (or its edge: the vehicle pitches)
        assert abs(c.plane_point[0] - 1.0) < 0.02, c.plane_point
        episode = (tt >= onset) & (tt <= onset + 0.05) & touching
        impulse = quat_rotate(q[episode], f_contact[episode]).sum(axis=0)
        true_dir = impulse / np.linalg.norm(impulse)
        assert np.degrees(np.arccos(np.clip(c.normal @ true_dir, -1.0, 1.0))) < 2.0


@pytest.fixture(scope="module")
def payloads(root: Path) -> dict[str, dict[str, Path]]:
    return {
        "free": _sim(root, "hover", duration=10.0),
        "1N": _sim(root, "payload"),
        "0.5N": _sim(root, "payload", load_mass=0.051),
        "1N-offset": _sim(root, "payload", attach=(0.08, 0.05, 0.03)),
        "0.5N-offset": _sim(root, "payload", load_mass=0.051, attach=(-0.06, 0.08, 0.03)),
    }


@pytest.mark.parametrize(("name", "mass", "point"), [
    ("1N", 0.102, (0.0, 0.0, 0.03)), ("0.5N", 0.051, (0.0, 0.0, 0.03)),
    ("1N-offset", 0.102, (0.08, 0.05, 0.03)), ("0.5N-offset", 0.051, (-0.06, 0.08, 0.03)),
])
def test_a_payload_step_is_one_load_event(payloads: dict[str, dict[str, Path]], name: str,
                                          mass: float, point: tuple[float, float, float]
                                          ) -> None:
    """``wrenchid simulate payload``: 0.5 and 1 N hung at hover for 4 s, under the body origin
    or off it (a CoG offset): one ``load`` event from the step to the release (within 20 ms), its
    force straight down within 2 %, its attachment point within 1 cm; no collision, no contact.
    Without floors (so that the thresholds are noise statistics), f_k is within 20 % of the same
    hover without the payload."""
    paths = payloads[name]
    veh = load_vehicle(paths["vehicle"])
    res = run_replay(paths["log"], veh)
    assert [e.kind for e in res.detection.events] == ["load"]
    ev = res.detection.events[0]
    assert abs(ev.t_start - PAYLOAD_WINDOW[0]) <= 0.02
    assert abs(ev.t_end - PAYLOAD_WINDOW[1]) <= 0.02
    c = res.isolation.by_event()[ev.id]
    weight = mass * 9.81
    np.testing.assert_allclose(c.force_world, [0.0, 0.0, weight], atol=0.02 * weight)
    np.testing.assert_allclose(c.point, point, atol=0.01)
    opts = ReplayOptions(detector=DetectorConfig(floor_fraction=0.0))
    loaded = run_replay(paths["log"], veh, opts).detection.f_k
    free = run_replay(payloads["free"]["log"], load_vehicle(payloads["free"]["vehicle"]),
                      opts).detection.f_k
    assert loaded == pytest.approx(free, rel=0.2)


def test_a_fast_flight_is_quiet_once_calibrated(root: Path) -> None:
    """``wrenchid simulate fast`` (dashes at 4 m/s, the Hummingbird's drag 0.1, 0.1, 0.15 N·s/m):
    replayed without a drag model it reports the drag as wind; calibrated on seed 3 (the
    coefficients within 1 % of the simulator's, the rotor drag it does not have reported as not
    determined and not written), seed 4 replays with no event."""
    a, b = _sim(root, "fast", 3), _sim(root, "fast", 4)
    truth = load_vehicle(a["vehicle"])
    speed = np.linalg.norm(pd.read_parquet(a["truth"])[["vx", "vy", "vz"]].to_numpy(), axis=1)
    assert speed.max() >= 3.0
    bare = replace(truth, drag=None, rotor_drag=None)
    before = run_replay(b["log"], bare)
    assert any(e.kind in ("wind", "contact", "collision") for e in before.detection.events)
    cal = calibrate([a["log"]], bare)
    assert truth.drag is not None and cal.vehicle.drag is not None
    np.testing.assert_allclose(cal.vehicle.drag, truth.drag, rtol=0.01)
    rotor = next(c for c in cal.coefficients if c.name == "rotor_drag")
    assert rotor.written is None and not rotor.determined
    after = run_replay(b["log"], cal.vehicle)
    assert after.detection.events == ()
