"""``run.json`` through :class:`wrenchid.outputs.RunRecord`: the text it writes reads back to
the same record and the same text, files written before ``format_version`` existed read as
version 1, a newer version and malformed keys are refused with one line naming the file and
the key."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wrenchid.cli import main
from wrenchid.errors import DataError
from wrenchid.fileio import dumps
from wrenchid.outputs import RUN_FORMAT_VERSION, ReplayOutputs, RunRecord, write_replay
from wrenchid.replay import ReplayResult, run_replay
from wrenchid.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[2]
DEMO_RUNS = sorted((Path(__file__).parent / "data" / "v1").glob("replay_*/run.json"))
"""run.json files of the demo as they were committed before format_version existed."""
TAKEOFF = ROOT / "datasets" / "takeoff_landing"


@pytest.fixture(scope="module")
def replayed() -> ReplayResult:
    return run_replay(TAKEOFF / "log.mcap", load_vehicle(TAKEOFF / "vehicle.yaml"))


@pytest.fixture(scope="module")
def out_dir(replayed: ReplayResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "out"
    write_replay(replayed, out)
    return out


def _doc(out_dir: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((out_dir / "run.json").read_text())
    return data


def _write(tmp_path: Path, doc: dict[str, Any]) -> Path:
    p = tmp_path / "run.json"
    p.write_text(json.dumps(doc))
    return p


def test_round_trip_is_exact(out_dir: Path, replayed: ReplayResult) -> None:
    text = (out_dir / "run.json").read_text()
    rec = RunRecord.read(out_dir / "run.json")
    assert rec.text() == text
    assert rec.format_version == RUN_FORMAT_VERSION == json.loads(text)["format_version"]
    # the record holds what the replay computed (not values copied from the file)
    assert [e.kind for e in rec.events] == [e.kind for e in replayed.detection.events]
    np.testing.assert_array_equal(rec.thresholds.f_c, replayed.detection.f_c)
    np.testing.assert_array_equal(rec.free_flight_bias.mean, replayed.bias.mean)
    assert rec.grid.n_samples == len(replayed.flight)
    assert rec.inputs.log.sha256 == replayed.log_sha256
    assert rec.vehicle is not None and rec.vehicle.mass == replayed.vehicle.mass
    both = ReplayOutputs.read(out_dir)
    assert both.run.text() == text and len(both.events) == len(replayed.detection.events)
    # which propulsion model made the control wrench, and from which parameters
    cw = rec.control_wrench
    assert cw.propulsion == replayed.control.propulsion == "rotor_speed"
    k_t = replayed.vehicle.propulsion["main"].k_t
    assert cw.propulsion_parameters["propulsion.main.k_t"] == k_t


@pytest.mark.parametrize("path", DEMO_RUNS, ids=[p.parent.name for p in DEMO_RUNS])
def test_files_of_version_1_read(path: Path) -> None:
    """The demo outputs as committed before format_version existed (kept under data/v1)."""
    raw = json.loads(path.read_text())
    assert "format_version" not in raw
    rec = RunRecord.read(path)
    assert rec.format_version == 1
    assert json.loads(dumps(rec.to_dict())) == {"format_version": 1, **raw}


def test_keys_added_later_may_be_absent(out_dir: Path, tmp_path: Path) -> None:
    """relative_path, latency_s and the events' onset came after the first run.json."""
    doc = _doc(out_dir)
    del doc["format_version"]
    for part in doc["inputs"].values():
        part.pop("relative_path", None)
    doc["options"].pop("latency_s")
    for e in doc["events"]:
        e.pop("onset", None)
    rec = RunRecord.read(_write(tmp_path, doc))
    assert rec.inputs.log.relative_path is None and rec.options.latency_s == {}
    assert all(e.onset is None for e in rec.events)


def test_a_newer_version_is_refused(out_dir: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    doc = _doc(out_dir)
    doc["format_version"] = RUN_FORMAT_VERSION + 1
    p = _write(tmp_path, doc)
    with pytest.raises(DataError, match=rf"{p}: format_version: the file is of version 2, "
                                        "newer than"):
        RunRecord.read(p)
    # the re-flight reads run.json through the same reader
    assert main(["simulate", "collision", "--from", str(tmp_path), "-o",
                 str(tmp_path / "never")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "format_version" in err and str(p) in err
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize(("edit", "key", "expected"), [
    (lambda d: d.pop("grid"), "grid", "expected an object, got nothing"),
    (lambda d: d["thresholds"].update(f_c="x"), "thresholds.f_c",
     "expected a list of 3 numbers, got 'x'"),
    (lambda d: d["events"][0].pop("t_start"), "events[0].t_start", "expected a number"),
    (lambda d: d["events"][0].update(kind=3), "events[0].kind", "expected a text, got 3"),
    (lambda d: d["options"]["gains"].update(k_force=[0, 0, 0]), "options.gains",
     "positive"),
    (lambda d: d["free_flight_bias"]["mean"].update(fe_x="a"), "free_flight_bias.mean.fe_x",
     "expected a number"),
    (lambda d: d["vehicle"]["hull"].update(box=[1, 2]), "vehicle.hull.box",
     "expected a list of 3 numbers"),
    (lambda d: d["warnings"].append({"message": "x"}), "warnings", "expected a list of texts"),
    (lambda d: d.update(format_version="1"), "format_version", "expected a positive integer"),
])
def test_malformed_keys_are_named(out_dir: Path, tmp_path: Path, edit: Any, key: str,
                                  expected: str) -> None:
    doc = _doc(out_dir)
    edit(doc)
    p = _write(tmp_path, doc)
    with pytest.raises(DataError) as info:
        RunRecord.read(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}: {key}") and expected in msg and "\n" not in msg, msg


def test_the_report_names_a_malformed_run_json(out_dir: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    import shutil

    d = tmp_path / "replay"
    shutil.copytree(out_dir, d)
    doc = _doc(d)
    doc["thresholds"]["f_k"] = "high"
    (d / "run.json").write_text(json.dumps(doc))
    assert main(["report", str(d), "-o", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{d / 'run.json'}: thresholds.f_k: expected a number" in err
    assert not (tmp_path / "r.html").exists()
