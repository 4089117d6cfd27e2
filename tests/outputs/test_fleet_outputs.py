"""``fleet.parquet`` (with its views), ``failures.csv`` and ``batch.json`` through their types:
round trips, older files, newer versions refused, malformed content named."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from wrenchid.batch.fleet import fleet_table
from wrenchid.batch.runner import run_batch
from wrenchid.errors import DataError
from wrenchid.fileio import Transaction
from wrenchid.outputs import BatchManifest, FailuresTable, FleetTable, ManifestEntry

DAY_NS = 86_400 * 10**9


def _rows() -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    for day in range(6):
        rows.append({"name": f"a-{day}", "vehicle": "a", "start_ns": 1_700_000_000 * 10**9
                     + day * DAY_NS, "duration_s": 600.0, "flight_s": 500.0, "collisions": day % 2,
                     "contacts": 0, "peak_force_n": math.nan if day % 2 == 0 else 12.5,
                     "bias_force_n": 0.05 + 0.001 * day, "bias_torque_nm": 0.001,
                     "kt_ratio": 1.0 - 0.01 * day, "kt_ratio_se": 1e-3})
    rows.append({"name": "b-0", "vehicle": "b", "start_ns": 1_700_000_000 * 10**9,
                 "kt_ratio": 0.98})
    return rows


def _save(table: FleetTable, path: Path) -> Path:
    with Transaction() as tx:
        table.write(tx, path)
    return path


def test_fleet_round_trip_with_views(tmp_path: Path) -> None:
    a = fleet_table(_rows())
    assert a.views is not None
    # an exactly linear drift of one vehicle with zero scatter: t = ±inf survives the file
    a.views.trends.loc[0, "t"] = -math.inf
    b = FleetTable.read(_save(a, tmp_path / "fleet.parquet"))
    pd.testing.assert_frame_equal(b.frame, a.frame)
    assert b.views is not None and b.format_version == 1
    for name in ("vehicles", "trends", "rates", "outliers"):
        pd.testing.assert_frame_equal(getattr(b.views, name), getattr(a.views, name),
                                      check_dtype=False, obj=name)
    assert b.views.trends.loc[0, "t"] == -math.inf
    # the same table gives the same bytes (the pool and a Dask cluster must agree)
    assert _save(fleet_table(_rows()), tmp_path / "again.parquet").read_bytes() == \
        _save(fleet_table(_rows()), tmp_path / "again2.parquet").read_bytes()


def test_fleet_of_version_1_reads_without_views(tmp_path: Path) -> None:
    """A table written before format_version and the views existed; columns added later
    (kt_hover, kt_ratio_se) may be missing and are NaN."""
    arrow = fleet_table(_rows()).to_arrow()
    old = arrow.drop_columns(["kt_hover", "kt_ratio_se", "start_time"])
    meta = json.loads(arrow.schema.metadata[b"wrenchid.fleet"])
    del meta["format_version"], meta["views"]
    pq.write_table(old.replace_schema_metadata({"wrenchid.fleet": json.dumps(meta)}),
                   tmp_path / "fleet.parquet")
    t = FleetTable.read(tmp_path / "fleet.parquet")
    assert t.views is None and t.format_version == 1
    assert t.frame["kt_hover"].isna().all() and str(t.frame["start_time"].dtype) == \
        "datetime64[ns, UTC]"


def test_fleet_newer_and_malformed(tmp_path: Path) -> None:
    arrow = fleet_table(_rows()).to_arrow()
    meta = json.loads(arrow.schema.metadata[b"wrenchid.fleet"])
    p = tmp_path / "fleet.parquet"
    pq.write_table(arrow.replace_schema_metadata(
        {"wrenchid.fleet": json.dumps({**meta, "format_version": 2})}), p)
    with pytest.raises(DataError, match=rf"{p}: metadata: wrenchid.fleet.format_version: the "
                                        "file is of version 2"):
        FleetTable.read(p)
    bad = json.loads(json.dumps(meta))
    bad["views"]["trends"]["columns"][0] = "airframe"
    pq.write_table(arrow.replace_schema_metadata({"wrenchid.fleet": json.dumps(bad)}), p)
    with pytest.raises(DataError, match=rf"{p}: metadata: wrenchid.fleet.views.trends.columns: "
                                        "expected the columns vehicle, metric"):
        FleetTable.read(p)
    bad = json.loads(json.dumps(meta))
    bad["views"]["rates"]["rows"][0][1] = "many"
    pq.write_table(arrow.replace_schema_metadata({"wrenchid.fleet": json.dumps(bad)}), p)
    with pytest.raises(DataError, match=r"views.rates.rows\[0\]\[1\]: expected an integer"):
        FleetTable.read(p)
    pq.write_table(arrow.drop_columns(["flight_s"]), p)
    with pytest.raises(DataError, match=rf"{p}: missing column\(s\) flight_s"):
        FleetTable.read(p)


def test_failures_round_trip_and_older_files(tmp_path: Path) -> None:
    a = FailuresTable.from_rows([{"log": "/f/x.mcap", "name": "x", "vehicle_file": "v.yaml",
                                  "error": "LogError", "message": "/f/x.mcap: empty, \"odd\""}])
    p = tmp_path / "failures.csv"
    with Transaction() as tx:
        a.write(tx, p)
    assert FailuresTable.read(p).text() == p.read_text()
    p.write_text("log,error,message\n/f/y.mcap,LogError,bad\n")  # no name, vehicle_file
    old = FailuresTable.read(p)
    assert old.frame.iloc[0].to_dict() == {"log": "/f/y.mcap", "name": "", "vehicle_file": "",
                                           "error": "LogError", "message": "bad"}
    p.write_text("log,name\n/f/y.mcap,y\n")
    with pytest.raises(DataError, match=rf"{p}: missing column\(s\) error, message"):
        FailuresTable.read(p)


def _manifest() -> BatchManifest:
    return BatchManifest({
        "/l/b.mcap": ManifestEntry("b", "1" * 64, "1:2:3:4", 10, "/v.yaml", "2" * 64, "k",
                                   "failed", 0.5, error="LogError", message="empty",
                                   retry=False),
        "/l/a.mcap": ManifestEntry("a", "3" * 64, "5:6:7:8", 20, "/v.yaml", "2" * 64, "k", "ok",
                                   1.25, row={"name": "a", "kt_ratio": None, "collisions": 2}),
    })


def test_manifest_round_trip_and_version_1(tmp_path: Path) -> None:
    p = tmp_path / "batch.json"
    with Transaction() as tx:
        _manifest().write(tx, p)
    doc = json.loads(p.read_text())
    assert list(doc["logs"]) == ["/l/a.mcap", "/l/b.mcap"] and doc["format_version"] == 1
    back = BatchManifest.read(p)
    assert back == _manifest()
    # before format_version: the same number under "version"
    doc["version"] = doc.pop("format_version")
    p.write_text(json.dumps(doc))
    assert BatchManifest.read(p).logs == _manifest().logs


def test_manifest_newer_and_malformed(tmp_path: Path) -> None:
    p = tmp_path / "batch.json"
    doc = _manifest().to_dict()
    p.write_text(json.dumps({**doc, "format_version": 2}))
    with pytest.raises(DataError, match=rf"{p}: format_version: the file is of version 2"):
        BatchManifest.read(p)
    doc["logs"]["/l/a.mcap"]["status"] = "maybe"
    p.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"logs\./l/a\.mcap\.status: expected ok or failed"):
        BatchManifest.read(p)


def test_a_batch_refuses_a_newer_manifest_and_replays_over_a_broken_one(
        tmp_path: Path, hummingbird_path: Path) -> None:
    out = tmp_path / "batch"
    out.mkdir()
    log = tmp_path / "empty.mcap"
    log.write_bytes(b"")
    (out / "batch.json").write_text(json.dumps({"format": "wrenchid batch manifest",
                                                "format_version": 9, "logs": {}}))
    with pytest.raises(DataError, match="format_version: the file is of version 9"):
        run_batch([log], hummingbird_path, out, jobs=1)
    assert json.loads((out / "batch.json").read_text())["format_version"] == 9
    (out / "batch.json").write_text('{"format_version": 1, "logs": {"x": {"status": 1}}}')
    res = run_batch([log], hummingbird_path, out, jobs=1)
    assert any("logs.x.status: expected a text" in w and "every log is replayed" in w
               for w in res.warnings)
    assert [o.error for o in res.replayed] == ["LogError"]
    assert BatchManifest.read(out / "batch.json").format_version == 1
    assert np.isfinite(res.seconds)
