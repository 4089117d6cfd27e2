"""``wrenchid simulate collision``: a collision found by ``replay`` re-flown with another reaction.

The truth is the simulator itself: a wall hit logged without reaction is replayed, and re-flying
the replayed event with a reflex must give what simulating that reflex on the same wall directly
gives. What the replay records of the onset (position, approach velocity) is checked against the
logged run's true state.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from test_figures import HB_PATH, wall_outcome

from wrenchid.outputs import write_replay
from wrenchid.replay import run_replay
from wrenchid.sim.output import write_outputs
from wrenchid.sim.physics import OUT
from wrenchid.sim.runner import simulate
from wrenchid.sim.scenarios import build
from wrenchid.vehicle import load_vehicle

SPEED = 0.8


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """A 0.8 m/s wall hit without reaction: simulated, written as MCAP, replayed."""
    base = tmp_path_factory.mktemp("recollide")
    hb = load_vehicle(HB_PATH)
    logged = simulate(build("wall", vehicle=hb, reaction="none", speed=SPEED), seed=2)
    paths = write_outputs(logged, base / "log", "mcap")
    res = run_replay(paths["log"], load_vehicle(paths["vehicle"]))
    write_replay(res, base / "replay")
    return base / "replay", logged


def _event(replay_dir: Path) -> dict:
    run = json.loads((replay_dir / "run.json").read_text())
    return next(e for e in run["events"] if e["kind"] == "collision")


def test_the_replay_records_the_onset_state(replayed) -> None:
    """The onset position is the true position at the first touch (within 2 cm, the detector
    fires within a few ms and the mocap is noisy), the approach velocity the true one (3 %)."""
    replay_dir, logged = replayed
    ev = _event(replay_dir)
    on_wall = np.array([p >= 0 and logged.scenario.planes[p].name == "wall"
                        for p in logged.out[:, OUT.PLANE].astype(int)])
    i0 = int(np.flatnonzero(on_wall)[0])
    np.testing.assert_allclose(ev["onset"]["position"], logged.state[i0, 0:3], atol=0.02)
    v_true = logged.state[i0 - 30:i0, 3:6].mean(axis=0)
    np.testing.assert_allclose(ev["onset"]["velocity"], v_true, atol=0.03 * SPEED)
    assert abs(np.linalg.norm(ev["onset"]["attitude"]) - 1.0) < 1e-6


@pytest.mark.parametrize("reaction", ["none", "bounce", "admittance", "impedance"])
def test_re_flying_matches_simulating_the_reaction_directly(replayed, reaction: str) -> None:
    """The re-flown event with reaction R against ``simulate wall --reaction R`` at the logged
    speed: the same outcome (crash, or the number of contacts), settling within 0.3 s and
    retreat within 0.1 m (measured over logs at 0.3-2 m/s: 0.00-0.18 s, 0.00-0.10 m). The
    isolated plane is the force direction, which friction tilts 2.7° from the wall here, so
    two hull vertices meet it first instead of the front face's four and the peak force is
    lower (180 N against 224 N, tested within 30 %); with the wall's own normal given
    (``normal``) the impact is the direct run's (within 5 %)."""
    replay_dir, _ = replayed
    hb = load_vehicle(HB_PATH)
    ev = _event(replay_dir)
    again = wall_outcome(simulate(build("collision", vehicle=hb, reaction=reaction, event=ev),
                                  seed=3))
    direct = wall_outcome(simulate(build("wall", vehicle=hb, reaction=reaction, speed=SPEED),
                                   seed=3))
    assert again.crashed == direct.crashed
    assert again.wall_contacts == direct.wall_contacts
    assert abs(again.peak_force - direct.peak_force) < 0.3 * direct.peak_force
    assert math.isnan(again.wall_distance)
    if reaction == "none":
        return
    assert abs(again.settling_time - direct.settling_time) < 0.3
    assert abs(again.retreat - direct.retreat) < 0.1
    assert 0.0 <= again.detection_delay < 0.01
    level = wall_outcome(simulate(build("collision", vehicle=hb, reaction=reaction, event=ev,
                                        normal=(-1.0, 0.0, 0.0)), seed=3))
    assert abs(level.peak_force - direct.peak_force) < 0.05 * direct.peak_force


def test_the_command_and_its_refusals(replayed, tmp_path: Path, run) -> None:
    replay_dir, _ = replayed
    out = tmp_path / "again"
    events = json.loads((replay_dir / "run.json").read_text())["events"]
    # without a reaction the vehicle bounces off the wall and hits it again: one collision per
    # impact, and a contact while it stays pressed against it; the first hit is re-flown
    first = str(next(e["id"] for e in events if e["kind"] == "collision"))
    contact = str(next(e["id"] for e in events if e["kind"] == "contact"))
    assert "choose one with --event ID" in run(
        "simulate", "collision", "--from", str(replay_dir), "-o", str(tmp_path / "never")).stderr
    r = run("simulate", "collision", "--from", str(replay_dir), "--event", first, "--reaction",
            "stop", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "re-flown at 0.80 m/s into a polycarbonate plane, reaction stop" in r.stdout
    scen = json.loads((out / "scenario.json").read_text())
    assert scen["scenario"] == "collision"
    assert {p["name"] for p in scen["planes"]} == {"floor", "obstacle"}

    def refused(*args: str) -> str:
        r = run("simulate", "collision", "-o", str(tmp_path / "never"), *args)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        return lines[0]

    assert "expected --from REPLAY_DIR" in refused()
    assert "run.json" in refused("--from", str(tmp_path))
    assert "no such event" in refused("--from", str(replay_dir), "--event", "9")
    assert "expected a collision, got a contact event" in refused(
        "--from", str(replay_dir), "--event", contact)
    assert "--material: expected one of polycarbonate, polystyrene" in refused(
        "--from", str(replay_dir), "--event", first, "--material", "glass")
    assert "--speed: applies to the wall, block, bounce and fast scenarios, not collision" in \
        refused("--from", str(replay_dir), "--event", first, "--speed", "1")
    assert not (tmp_path / "never").exists()
    r = run("simulate", "wall", "-o", str(tmp_path / "never"), "--from", str(replay_dir))
    assert r.returncode == 2 and "--from: applies to the collision scenario, not wall" in r.stderr


def test_a_push_is_not_re_flown() -> None:
    """A push in hover (the multi-collision flight's human push: the vehicle at rest, the
    "plane" the push direction) has no approach into the plane and is refused by name."""
    from wrenchid.errors import ConfigError

    ev = {"kind": "collision", "id": 5,
          "onset": {"position": [0.0, 0.0, -1.0], "velocity": [0.01, 0.02, 0.0],
                    "attitude": [1.0, 0.0, 0.0, 0.0]},
          "isolation": {"plane_point": [0.0, 0.27, -1.0], "normal": [0.0, -1.0, 0.0]}}
    with pytest.raises(ConfigError, match=r"event 5: the vehicle was not flying into the "
                                          r"isolated plane \(approach speed along its normal "
                                          r"0\.020 m/s"):
        build("collision", vehicle=load_vehicle(HB_PATH), event=ev, where="event 5")
    del ev["onset"]["velocity"]
    with pytest.raises(ConfigError, match=r"onset\.velocity: expected 3 finite numbers"):
        build("collision", vehicle=load_vehicle(HB_PATH), event=ev, where="event 5")


def _edited(replay_dir: Path, tmp: Path, edit) -> Path:
    """A copy of the replay directory whose first collision event is changed by
    ``edit(event, run)``; the later collisions (the vehicle bouncing back into the wall) are
    left out, so that the copy has one collision to re-fly."""
    import shutil

    d = tmp / "edited"
    shutil.copytree(replay_dir, d)
    run = json.loads((d / "run.json").read_text())
    ev = next(e for e in run["events"] if e["kind"] == "collision")
    run["events"] = [e for e in run["events"] if e is ev or e["kind"] != "collision"]
    edit(ev, run)
    (d / "run.json").write_text(json.dumps(run))
    return d


@pytest.mark.parametrize(("edit", "needle"), [
    (lambda e, r: e["onset"].update(attitude=[0, 0, 0, 0]),
     "onset.attitude: expected a unit vector, got length 0"),
    (lambda e, r: e["isolation"].update(normal=[0, 0, 0]),
     "isolation.normal: expected a unit vector, got length 0"),
    (lambda e, r: e["isolation"].update(plane_point=[-5, 0, -1]),
     "m inside the obstacle, measured along the isolated plane's normal"),
    (lambda e, r: e["isolation"].update(plane_point=[20, 0, -1]), "m away from it"),
    (lambda e, r: e["onset"].update(position=[1e16, 0, -1]),
     "onset.position: expected numbers of at most 100000 in magnitude"),
    (lambda e, r: e["onset"].update(velocity=[1e308, 1e308, 0]),
     "onset.velocity: expected numbers of at most 100 in magnitude"),
    (lambda e, r: r.pop("vehicle"), "vehicle: missing; give the vehicle with --vehicle"),
    (lambda e, r: e.pop("onset"), "the replay has no onset state"),
    (lambda e, r: e.update(kind="contact"), "the replay found no collision to re-fly (its events: "
                                            "contact)"),
])
def test_inconsistent_events_are_refused(replayed, tmp_path: Path, run, edit,
                                         needle: str) -> None:
    replay_dir, _ = replayed
    d = _edited(replay_dir, tmp_path, edit)
    r = run("simulate", "collision", "--from", str(d), "-o", str(tmp_path / "never"))
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and needle in lines[0], r.stderr
    assert not (tmp_path / "never").exists()


def test_vehicle_and_normal_options(replayed, tmp_path: Path, run) -> None:
    """--vehicle replaces a broken vehicle of run.json; --normal replaces the isolated normal
    (a wall known to face -x: the plane in scenario.json is then exactly that)."""
    replay_dir, _ = replayed
    d = _edited(replay_dir, tmp_path, lambda e, r: r["vehicle"].update(mass=-1))
    r = run("simulate", "collision", "--from", str(d), "-o", str(tmp_path / "x"))
    assert r.returncode == 2 and "mass" in r.stderr and "--vehicle" in r.stderr
    out = tmp_path / "y"
    r = run("simulate", "collision", "--from", str(d), "--vehicle", str(HB_PATH),
            "--normal=-1,0,0", "--duration", "3", "-o", str(out))
    assert r.returncode == 0, r.stderr
    meta = json.loads((out / "scenario.json").read_text())
    assert meta["plane_normal"] == [-1.0, 0.0, 0.0]
    r = run("simulate", "collision", "--from", str(d), "--vehicle", str(HB_PATH),
            "--normal=-1,0", "-o", str(tmp_path / "z"))
    assert r.returncode == 2 and "--normal: expected 3 numbers X,Y,Z" in r.stderr
    r = run("simulate", "collision", "--from", str(d), "--vehicle", str(HB_PATH),
            "--normal=0,0,0", "-o", str(tmp_path / "z"))
    assert r.returncode == 2 and "--normal: expected a non-zero vector" in r.stderr


def test_the_approach_velocity_from_positions_alone(replayed) -> None:
    """A log without a velocity stream: the onset's approach velocity is differenced from the
    positions over the same 50 ms, and agrees with the velocity stream's mean to 3 %."""
    import dataclasses

    from wrenchid.replay import onset_state

    replay_dir, _ = replayed
    ev = _event(replay_dir)
    res = run_replay(replay_dir.parent / "log" / "log.mcap",
                     load_vehicle(replay_dir.parent / "log" / "vehicle.yaml"))
    fl = res.flight
    bare = dataclasses.replace(fl, data={k: v for k, v in fl.data.items() if k != "velocity"},
                               valid={k: v for k, v in fl.valid.items() if k != "velocity"})
    got = onset_state(bare, ev["t_start"])["velocity"]
    np.testing.assert_allclose(got, ev["onset"]["velocity"], atol=0.03 * SPEED)
