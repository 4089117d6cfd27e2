"""The fleet section of the report on fleet tables made up for the purpose: what it shows must
be what the table holds, and the statistics must flag what was put there."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from wrenchid.batch.fleet import fleet_table
from wrenchid.errors import DataError
from wrenchid.fileio import Transaction
from wrenchid.report.figures import Context
from wrenchid.report.fleet import find_fleets, fleet_sections

DAY_NS = 86_400 * 10**9
START = 1_700_000_000 * 10**9


def _row(vehicle: str, day: int, **kw: object) -> dict[str, object]:
    r: dict[str, object] = {
        "name": f"{vehicle}-d{day:02d}", "vehicle": vehicle, "start_ns": START + day * DAY_NS,
        "duration_s": 900.0, "flight_s": 800.0, "collisions": 0, "contacts": 0,
        "peak_force_n": math.nan, "bias_force_n": 0.05 + 0.001 * (day % 3),
        "bias_torque_nm": 0.002, "kt_ratio": 1.0 - 0.0001 * (day % 4), "kt_ratio_se": 2e-4}
    r.update(kw)
    return r


def _write(d: Path, rows: list[dict[str, object]], failures: str | None = None) -> Path:
    d.mkdir(parents=True)
    with Transaction() as tx:
        fleet_table(rows).write(tx, d / "fleet.parquet")
    if failures is not None:
        (d / "failures.csv").write_text(failures)
    return d


def _cells(html: str, table_id: str) -> list[list[str]]:
    m = re.search(f'<table id="{table_id}"[^>]*>(.*?)</table>', html, re.S)
    assert m is not None, table_id
    rows = []
    for tr in m.group(1).split("<tbody>")[1].split("<tr>")[1:]:
        cells = re.findall(r"<t[hd]([^>]*)>(.*?)</t[hd]>", tr)
        rows.append([(re.search(r'data-value="([^"]+)"', a) or re.search("(.*)", t, re.S))
                     .group(1) for a, t in cells])  # type: ignore[union-attr]
    return rows


def test_section_flags_the_drift_the_outlier_and_the_bumpy_airframe(tmp_path: Path) -> None:
    rows = [_row("hb-01", d, kt_ratio=1.0 - 0.003 * d) for d in range(10)]
    rows += [_row("hb-02", d, collisions=3, contacts=1, peak_force_n=20.0 + d)
             for d in range(10)]
    rows += [_row("hb-03", d) for d in range(9)] + [_row("hb-03", 9, bias_force_n=0.9)]
    _write(tmp_path / "batch", rows, "log,name,vehicle_file,error,message\n"
               "/f/x.mcap,x,v.yaml,LogError,/f/x.mcap: the file is empty\n")
    secs = fleet_sections(Context(), [tmp_path])
    assert len(secs) == 1
    html = secs[0].html()
    per = {r[0]: r for r in _cells(html, "fleet-vehicles-batch")}
    assert sorted(per) == ["hb-01", "hb-02", "hb-03"]
    assert per["hb-02"][3] == "30" and per["hb-02"][4] == "10"
    assert float(per["hb-02"][6]) == 29.0
    trends = {(r[0], r[1]): r for r in _cells(html, "fleet-trends-batch")}
    kt = trends[("hb-01", "k_T ratio")]
    assert float(kt[4]) == pytest.approx(-0.003, rel=1e-9)
    assert 'class="num bad"' in html  # the drift's t is marked
    rates = {r[0]: r for r in _cells(html, "fleet-rates-batch")}
    assert float(rates["hb-02"][6]) < 1e-10  # all 30 collisions on a third of the time
    assert float(rates["hb-01"][6]) == pytest.approx(1.0)
    outl = _cells(html, "fleet-outliers-batch")
    assert [(r[0], r[1]) for r in outl] == [("hb-03", "hb-03-d09")]
    fails = _cells(html, "fleet-failures-batch")
    assert fails == [["x", "LogError", "/f/x.mcap: the file is empty"]]
    assert html.count("<figure") == 2
    assert "before the year 2000" not in html


def test_boot_time_stamps_and_no_collisions(tmp_path: Path) -> None:
    rows = [_row("px4", d, start_ns=120 * 10**9 + d) for d in range(3)]
    _write(tmp_path / "a" / "ulogs", rows)
    html = fleet_sections(Context(), [tmp_path])[0].html()
    assert "3 log(s) start before the year 2000" in html
    assert html.count("<figure") == 1  # no rates figure without collisions or contacts
    assert "Every log of the batch was replayed." in html


def test_found_two_levels_down_and_not_deeper(tmp_path: Path) -> None:
    _write(tmp_path / "x" / "y", [_row("a", 0)])
    _write(tmp_path / "x" / "y" / "z" / "w", [_row("b", 0)])
    assert [label for _, label in find_fleets([tmp_path])] == ["x/y"]
    assert fleet_sections(Context(), [tmp_path / "x" / "y" / "z" / "w" / "nothing"]) == []


def test_a_table_without_views_is_drawn_without_them(tmp_path: Path) -> None:
    """A fleet.parquet written before the views were recorded: the totals, a note saying what
    is missing, and no statistics computed by the report."""
    d = tmp_path / "old"
    d.mkdir()
    pq.write_table(fleet_table([_row("a", day) for day in range(4)]).to_arrow()
                   .replace_schema_metadata({}), d / "fleet.parquet")
    html = fleet_sections(Context(), [tmp_path])[0].html()
    assert "was written without the per-vehicle summary" in html
    assert "fleet-trends-" not in html and "fleet-vehicles-" not in html
    assert "<figure" not in html


def test_damaged_fleet_table(tmp_path: Path) -> None:
    d = tmp_path / "b"
    d.mkdir()
    (d / "fleet.parquet").write_bytes(b"PAR1 not really")
    with pytest.raises(DataError, match=r"fleet\.parquet: not a readable parquet file"):
        fleet_sections(Context(), [tmp_path])
