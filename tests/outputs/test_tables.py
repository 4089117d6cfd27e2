"""``estimate.parquet`` and ``events.csv`` through their types: round trips, files of older
versions, newer versions refused, malformed files named with the column (and line)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from wrenchid.errors import DataError
from wrenchid.fileio import Transaction
from wrenchid.outputs import (
    ESTIMATE_COLUMNS,
    EVENT_COLUMNS,
    FT_COLUMNS,
    EstimateTable,
    EventsTable,
)
from wrenchid.outputs.tables import EstimateMeta

ROOT = Path(__file__).resolve().parents[2]
DEMO_EVENTS = sorted((ROOT / "reports" / "demo").glob("replay_*/events.csv"))


def _table(n: int = 50, ft: bool = True) -> EstimateTable:
    rng = np.random.default_rng(3)
    t = np.arange(n) / 100.0
    f = rng.normal(size=(n, 3))
    cd = rng.random(n) > 0.5
    wrench = rng.normal(size=(n, 6)) if ft else None
    if wrench is not None:
        wrench[:5] = np.nan  # before the sensor's first sample
    meta = EstimateMeta("x", "hybrid", {"k_force": [50.0] * 3, "k_torque": [30.0] * 3},
                        "speed", "body FRD", {"fe": "N"})
    return EstimateTable(t, f, rng.normal(size=(n, 3)), (10**18 + t * 1e9).astype(np.int64),
                         cd, ~cd, np.zeros(n, dtype=bool), f - 0.1, wrench, meta)


def _save(table: EstimateTable, path: Path) -> Path:
    with Transaction() as tx:
        table.write(tx, path)
    return path


def test_estimate_round_trip(tmp_path: Path) -> None:
    a = _table()
    b = EstimateTable.read(_save(a, tmp_path / "estimate.parquet"))
    for name in ("t", "force", "torque", "t_ns", "cd", "cd0", "contact", "hp", "ft"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    assert b.meta is not None and b.meta.format_version == 1 and b.meta.gains == a.meta.gains
    cols = pq.read_schema(tmp_path / "estimate.parquet").names
    assert tuple(cols) == ESTIMATE_COLUMNS + FT_COLUMNS
    c = EstimateTable.read(_save(_table(ft=False), tmp_path / "no_ft.parquet"))
    assert c.ft is None
    assert tuple(pq.read_schema(tmp_path / "no_ft.parquet").names) == ESTIMATE_COLUMNS


def test_estimate_of_older_layouts(tmp_path: Path) -> None:
    """A table without metadata (written by other means), and metadata without
    format_version (written before it existed), read as version 1."""
    path = _save(_table(), tmp_path / "estimate.parquet")
    frame = pd.read_parquet(path)
    frame.to_parquet(tmp_path / "plain.parquet", index=False)
    plain = EstimateTable.read(tmp_path / "plain.parquet")
    assert plain.meta is None
    np.testing.assert_array_equal(plain.force, _table().force)
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"wrenchid.replay"])
    del meta["format_version"]
    pq.write_table(table.replace_schema_metadata({"wrenchid.replay": json.dumps(meta)}),
                   tmp_path / "v1.parquet")
    old = EstimateTable.read(tmp_path / "v1.parquet")
    assert old.meta is not None and old.meta.format_version == 1


def test_estimate_newer_and_malformed(tmp_path: Path) -> None:
    path = _save(_table(), tmp_path / "estimate.parquet")
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"wrenchid.replay"])
    meta["format_version"] = 2
    newer = tmp_path / "newer.parquet"
    pq.write_table(table.replace_schema_metadata({"wrenchid.replay": json.dumps(meta)}), newer)
    with pytest.raises(DataError, match=rf"{newer}: metadata: wrenchid.replay.format_version: "
                                        "the file is of version 2, newer than"):
        EstimateTable.read(newer)
    frame = pd.read_parquet(path)
    cases = {
        "missing column\\(s\\) fe_y": frame.drop(columns=["fe_y"]),
        "column me_x: expected numbers, got (large_)?string": frame.assign(me_x="a"),
        "row 3: time t goes backwards": frame.assign(t=np.r_[0.0, 1.0, 2.0, 1.5,
                                                             np.arange(4, len(frame))]),
        "missing column\\(s\\) ft_mz beside": frame.drop(columns=["ft_mz"]),
        "column cd: expected true/false": frame.assign(cd=0.5),
    }
    for needle, bad in cases.items():
        p = tmp_path / "bad.parquet"
        bad.to_parquet(p, index=False)
        with pytest.raises(DataError, match=rf"^{p}: {needle}"):
            EstimateTable.read(p)
    (tmp_path / "cut.parquet").write_bytes(path.read_bytes()[:100])
    with pytest.raises(DataError, match="not a readable parquet file"):
        EstimateTable.read(tmp_path / "cut.parquet")


def _events() -> EventsTable:
    return EventsTable.from_rows([
        {"id": 1, "kind": "takeoff", "t_start": 1.0, "t_end": 1.0, "peak_force": 5.5},
        {"id": 2, "kind": "collision", "t_start": 3.125, "t_end": 3.5, "peak_force": 20.0 / 3,
         "point_x": 0.17, "point_y": -0.0, "point_z": 1e-17, "plane_x": 1.0, "plane_y": 0.0,
         "plane_z": -1.0, "normal_x": -1.0, "normal_y": 0.0, "normal_z": 0.0}])


def test_events_round_trip(tmp_path: Path) -> None:
    a = _events()
    with Transaction() as tx:
        a.write(tx, tmp_path / "events.csv")
    text = (tmp_path / "events.csv").read_text()
    assert text.splitlines()[0] == ",".join(EVENT_COLUMNS)
    assert text.splitlines()[1] == "1,takeoff,1.0,1.0,5.5,,,,,,,,,"
    b = EventsTable.read(tmp_path / "events.csv")
    assert b.text() == text and b.kind == a.kind
    np.testing.assert_array_equal(b.point, a.point)
    assert b.peak_force[1] == 20.0 / 3  # shortest repr reads back exactly
    empty = tmp_path / "empty.csv"
    empty.write_text(EventsTable.empty().text())
    assert len(EventsTable.read(empty)) == 0


@pytest.mark.parametrize("path", DEMO_EVENTS, ids=[p.parent.name for p in DEMO_EVENTS])
def test_events_of_version_1_read(path: Path) -> None:
    events = EventsTable.read(path)
    assert len(events) > 0 and events.text() == path.read_text()


def test_events_newer_and_malformed(tmp_path: Path) -> None:
    p = tmp_path / "events.csv"
    p.write_text(_events().text())
    with pytest.raises(DataError, match=rf"{p}: format_version: the file is of version 2"):
        EventsTable.read(p, format_version=2)
    lines = p.read_text().splitlines()
    bad = [*lines[:2], lines[2].replace("3.125", "soon")]
    p.write_text("\n".join(bad) + "\n")
    with pytest.raises(DataError, match=rf"^{p}: line 3: column t_start: expected a number, "
                                        "got 'soon'"):
        EventsTable.read(p)
    p.write_text("id,t_start,t_end,peak_force\n1,1,1,1\n")
    with pytest.raises(DataError, match=rf"^{p}: missing column\(s\) kind"):
        EventsTable.read(p)
    p.write_text("id,kind,t_start,t_end,peak_force\n1.5,wind,1,2,1\n")
    with pytest.raises(DataError, match=rf"^{p}: line 2: column id: expected an integer"):
        EventsTable.read(p)
