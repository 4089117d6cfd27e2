"""``wrenchid report``: sections, table numbers against the results, validity, bad input.

The result directories come from the real producers (see conftest). Table numbers are read
back from the ``data-value`` attribute each numeric cell carries and compared with the JSON,
CSV and parquet files they were drawn from; the rounded text must agree with that value to
the digits shown.
"""

from __future__ import annotations

import json
import math
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from htmlcheck import Cell, check_html, parse_tables, section_ids
from report_data import (
    NEW_KIND,
    ROTOR_K_T,
    SYN_DETECT,
    SYN_EST_NORMAL,
    SYN_EST_PLANE,
    SYN_EST_POINT,
    SYN_EXTRA_POINT,
    SYN_POINT,
    SYN_TRUE_ONSET,
    SYN_WALL_X,
    write_rotor_stand,
)

from wrenchid.cli import main
from wrenchid.detect import EVENT_KINDS
from wrenchid.errors import ConfigError, DataError
from wrenchid.report import build_report, write_report
from wrenchid.report.assets import SCRIPTS
from wrenchid.report.figures import event_color

Build = Callable[..., str]


def _table(html: str, prefix: str) -> tuple[list[str], list[list[Cell]]]:
    headers, tables = parse_tables(html)
    keys = [k for k in tables if k.startswith(prefix)]
    assert keys, f"no table with an id starting {prefix!r}; have {sorted(tables)}"
    return headers[keys[0]], tables[keys[0]]


def _col(headers: list[str], name: str) -> int:
    assert name in headers, f"column {name!r} not in {headers}"
    return headers.index(name)


def _shown_agrees(cell: Cell) -> None:
    """The rounded text is the exact value to the significant digits it shows."""
    v = cell.number
    assert v is not None, cell
    text = cell.text.rstrip("%")
    digits = len(text.lower().split("e")[0].replace("-", "").replace(".", "").lstrip("0"))
    shown = float(text)
    assert math.isclose(shown, v, rel_tol=10.0 ** (1 - max(digits, 1)), abs_tol=1e-300), \
        (cell.text, v)


# ---- structure -----------------------------------------------------------------------------


@pytest.mark.parametrize(("key", "expected"), [
    ("iss", ["overview", "iss", "provenance"]),
    ("replay", ["overview", "replay", "provenance"]),
    ("identify", ["overview", "identification", "provenance"]),
    ("all", ["overview", "identification", "replay", "iss", "provenance"]),
])
def test_each_section_appears_exactly_when_its_data_is_present(
        built: dict[str, str], key: str, expected: list[str]) -> None:
    assert section_ids(built[key]) == expected


def test_html_is_valid_and_self_contained(built: dict[str, str]) -> None:
    for key, html in built.items():
        rep = check_html(html)
        assert rep.errors == [], f"{key}: {rep.errors[:10]}"
        # the page's own scripts and the chart library, inlined, and one JSON document per
        # group of interactive figures
        data = html.count('<script type="application/json" class="wr-data" id=')
        assert rep.tags.get("script", 0) == 2 + len(SCRIPTS) + data
        assert data == {"iss": 0, "replay": 1}.get(key, data)
        assert key != "all" or data >= 2  # the two replays of the demo
        assert "http://" not in html.replace('xmlns="http://www.w3.org/2000/svg"', "") \
            .replace('xmlns:xlink="http://www.w3.org/1999/xlink"', "")


def test_a_static_report_has_no_interactive_figures(synthetic_shared: tuple[Path, str],
                                                    tmp_path: Path) -> None:
    d, interactive = synthetic_shared
    out = tmp_path / "static.html"
    assert main(["report", str(d), "-o", str(out), "--static"]) == 0
    static = out.read_text(encoding="utf-8")
    rep = check_html(static)
    assert rep.errors == []
    assert rep.tags.get("script", 0) == 1  # the one that opens details for printing
    assert "wr-data" not in static and 'class="plot live"' not in static
    assert "uPlot" not in static
    assert 'class="plot live"' in interactive
    assert "uPlot 1.6.32 (MIT licence)" in interactive  # provenance names what is inlined
    # the same static figures either way
    assert re.findall(r"<svg .*?</svg>", static, re.S) == re.findall(r"<svg .*?</svg>",
                                                                     interactive, re.S)


def test_an_event_kind_the_report_does_not_know_is_drawn_and_listed(
        new_kind_shared: tuple[Path, str]) -> None:
    """A kind that wrenchid.detect does not list (written by a newer detector) passes the
    readers and shows like the others: its row, its colour and legend entry, its marker."""
    d, html = new_kind_shared
    assert NEW_KIND not in EVENT_KINDS
    rep = check_html(html)
    assert rep.errors == []
    headers, rows = _table(html, "events-")
    kinds = {int(r[_col(headers, "id")].number or 0): r[_col(headers, "kind")].text for r in rows}
    assert kinds == {1: "takeoff", 2: "collision", 3: "wind", 4: "landing", 5: NEW_KIND}
    m = re.search(r'<script type="application/json" class="wr-data" id="[^"]*">(.*?)</script>',
                  html, re.S)
    assert m is not None
    data = json.loads(m.group(1))
    color = event_color(NEW_KIND)
    assert data["kinds"][NEW_KIND] == {"color": color, "instant": False}
    assert color not in {c["color"] for k, c in data["kinds"].items() if k != NEW_KIND}
    ev = next(e for e in data["events"] if e["kind"] == NEW_KIND)
    assert (ev["id"], ev["t0"], ev["t1"]) == (5, 7.5, 7.9)
    assert f'id="{ev["row"]}"' in html  # the marker leads to the row
    assert f"1 {NEW_KIND}" in html  # overview and facts: events by kind
    # replay isolated it (run.json names the kind): Table V, the hull and the 3D view show it
    th, trows = _table(html, "table-v-")
    assert [r[0].text.split()[-2:] for r in trows] == [["#2", "collision"], ["#5", NEW_KIND]]
    assert trows[1][_col(th, "n_z")].number == -1.0
    shown = {e["id"]: e for e in data["view3d"]["events"]}
    assert set(shown) == {2, 5} and shown[5]["kind"] == NEW_KIND
    assert shown[5]["point"] == list(SYN_EXTRA_POINT)
    static = build_report([d], interactive=False)
    assert check_html(static).errors == []
    assert _table(static, "events-")[1][4][1].text == NEW_KIND
    assert color in static  # the event's shading in the static figures


def test_detector_symbols_are_named_in_words(synthetic_shared: tuple[Path, str]) -> None:
    """The detection figure's caption and its interactive legend say what cd, cd0 and H(f̂_e)
    are, beside the symbols."""
    html = synthetic_shared[1]
    caption = re.search(r"<figcaption>Figure \d+\. (Collision detection: .*?)</figcaption>",
                        html, re.S)
    assert caption is not None
    for words in ("the high-pass force H(f̂_e) of (40)", "the force magnitude ‖f̂_e‖",
                  "collision flag cd (eq. 40)", "threshold flag cd0 (eq. 41)", "contact flag"):
        assert words in caption.group(1), words
    m = re.search(r'<script type="application/json" class="wr-data" id="[^"]*">(.*?)</script>',
                  html, re.S)
    assert m is not None
    data = json.loads(m.group(1))
    labels = [ln["label"] for p in data["charts"]["detection"]["panels"] for ln in p["lines"]]
    assert "high-pass force H(f̂_e,x) (40)" in labels  # the interactive legend
    assert [f["label"] for f in data["flags"].values()] == [
        "collision flag cd (eq. 40)", "threshold flag cd0 (eq. 41)",
        "contact flag (‖f̂_e‖ ≥ f_k for T_k)"]


def test_every_figure_is_an_inline_svg(built: dict[str, str]) -> None:
    html = built["all"]
    n_fig = html.count('<figure id="fig-')
    assert n_fig >= 12
    assert html.count("<svg ") == n_fig
    for k in range(1, n_fig + 1):
        assert f'<figcaption>Figure {k}. ' in html


@pytest.mark.parametrize("bad", [
    "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>x</title></head>"
    "<body><div></body></html>",
    "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>x</title></head>"
    "<body><p id='a'></p><p id='a'></p></body></html>",
    "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>x</title></head>"
    "<body><img src='https://example.com/a.png'></body></html>",
    "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>x</title>"
    "<style>body{background:url(http://x/y.png)}</style></head><body></body></html>",
    "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>x</title></head>"
    "<body><table><td>1</td></table></body></html>",
    "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>x</title></head>"
    "<body><svg><use xlink:href='#nothing'/></svg></body></html>",
    "<html><head><title>x</title></head><body></body></html>",
])
def test_the_checker_catches_broken_pages(bad: str) -> None:
    assert check_html(bad).errors


def test_reports_are_reproducible(synthetic_shared: tuple[Path, str],
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    d, first = synthetic_shared
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1513209600")
    assert "2017-12-14 00:00:00 UTC" in first
    assert build_report([d]) == first


# ---- numbers against their sources ---------------------------------------------------------


def test_iss_tables_match_iss_json(built: dict[str, str], iss_dir: Path) -> None:
    from wrenchid.report.iss import POINT_COLUMNS

    data = json.loads((iss_dir / "iss.json").read_text())
    _, rows = _table(built["iss"], "iss-points")
    points = [data["hand_picked"], data["lmi"]["point"], data["gamma_optimum"]["point"]]
    assert len(rows) == 3
    for row, pt in zip(rows, points, strict=True):
        for j, key in enumerate(POINT_COLUMNS, start=1):
            assert row[j].number == pt[key], (key, row[j])
            _shown_agrees(row[j])
    # the paper's Appendix: λmin(Q) = 0.59 at the hand-picked c1 = 0.1, c2 = 0.01
    assert rows[0][1].number == 0.1 and rows[0][2].number == 0.01
    assert round(rows[0][5].number or 0, 2) == 0.59
    _, q_rows = _table(built["iss"], "iss-q")
    q = np.array([[c.number for c in r[1:]] for r in q_rows])
    np.testing.assert_array_equal(q, np.array(data["hand_picked"]["Q"]))
    _, n_rows = _table(built["iss"], "iss-n")
    n = np.array([[c.number for c in r[1:]] for r in n_rows])
    np.testing.assert_array_equal(n, np.array(data["hand_picked"]["N"]))


def test_replay_tables_match_events_csv_and_run_json(built: dict[str, str],
                                                     replay_dir: Path) -> None:
    events = pd.read_csv(replay_dir / "events.csv")
    run = json.loads((replay_dir / "run.json").read_text())
    assert len(events) >= 2 and "collision" in set(events["kind"])
    headers, rows = _table(built["replay"], "events-")
    assert len(rows) == len(events)
    for row, (_, e) in zip(rows, events.iterrows(), strict=True):
        assert row[_col(headers, "id")].number == e["id"]
        assert row[_col(headers, "kind")].text == e["kind"]
        for h, c in (("t_start (s)", "t_start"), ("t_end (s)", "t_end"),
                     ("peak ‖f̂_e‖ (N)", "peak_force"), ("r_c,x (m)", "point_x"),
                     ("r_c,y (m)", "point_y"), ("r_c,z (m)", "point_z")):
            cell = row[_col(headers, h)]
            if np.isfinite(e[c]):
                assert cell.number == e[c], (h, cell, e[c])
                _shown_agrees(cell)
            else:
                assert cell.number is None
    # Table V layout: the plane point and normal of every isolated event
    th, trows = _table(built["replay"], "table-v-")
    iso = events[events["kind"].isin(["collision", "contact"])]
    assert len(trows) == len(iso)
    for row, (_, e) in zip(trows, iso.iterrows(), strict=True):
        for h, c in (("x (m)", "plane_x"), ("y (m)", "plane_y"), ("z (m)", "plane_z"),
                     ("n_x", "normal_x"), ("n_y", "normal_y"), ("n_z", "normal_z")):
            cell = row[_col(th, h)]
            assert cell.number == (e[c] if np.isfinite(e[c]) else None)
    # the free-flight bias recorded in run.json
    bh, brows = _table(built["replay"], "bias-")
    bias = run["free_flight_bias"]
    assert [r[0].text for r in brows] == ["fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z"]
    for r in brows:
        assert r[_col(bh, "mean")].number == bias["mean"][r[0].text]
        assert r[_col(bh, "std")].number == bias["std"][r[0].text]
        assert r[_col(bh, "95th percentile of |·|")].number == bias["p95_abs"][r[0].text]


def test_identify_tables_match_identify_json(built: dict[str, str], identify_dir: Path) -> None:
    manifest = json.loads((identify_dir / "identify.json").read_text())
    mode = manifest["modes"][0]
    params = mode["parameters"]
    headers, rows = _table(built["identify"], "params-")
    assert [r[0].text for r in rows] == [p["key"] for p in params]
    for row, p in zip(rows, params, strict=True):
        assert row[_col(headers, "value")].number == p["value"]
        assert row[_col(headers, "std error")].number == p["std_error"]
        assert row[_col(headers, "95 % low")].number == p["ci95"][0]
        assert row[_col(headers, "95 % high")].number == p["ci95"][1]
        assert row[_col(headers, "prior")].number == p.get("prior")
        _shown_agrees(row[_col(headers, "value")])
        if p.get("prior"):
            change = row[_col(headers, "change vs prior")].number
            assert change == pytest.approx(100 * (p["value"] - p["prior"]) / abs(p["prior"]),
                                           rel=1e-12)
    # Table IV: C_t per group side by side, the same values
    th, trows = _table(built["identify"], "table-iv")
    assert th[2:4] == ["upper", "lower"]
    ct = next(r for r in trows if r[1].text == "C_t")
    by_key = {p["key"]: p["value"] for p in params}
    assert ct[2].number == by_key["propulsion.upper.c_t"]
    assert ct[3].number == by_key["propulsion.lower.c_t"]
    # the simulated truth is Table IV's C_t = [5.1137, 7.8176]e-2: identified within 1 %
    assert ct[2].number == pytest.approx(5.1137e-2, rel=0.01)
    assert ct[3].number == pytest.approx(7.8176e-2, rel=0.01)
    # fit quality: R² per channel, fitted and held out
    qh, qrows = _table(built["identify"], "quality-")
    for r in qrows:
        fit = mode["fits"][r[0].text]
        ch = r[1].text
        assert r[_col(qh, "R² (fit)")].number == fit["fit"]["r2"][ch]
        assert r[_col(qh, "RMS (held out)")].number == fit["holdout"]["rms_residual"][ch]


def test_truth_comparison_against_known_contact(synthetic_shared: tuple[Path, str]) -> None:
    _, html = synthetic_shared
    assert check_html(html).errors == []
    headers, rows = _table(html, "events-")
    row = next(r for r in rows if r[1].text == "collision")
    assert row[_col(headers, "t_detect (s)")].number == SYN_DETECT
    assert row[_col(headers, "true onset (s)")].number == SYN_TRUE_ONSET
    assert row[_col(headers, "delay (ms)")].number == pytest.approx(
        1e3 * (SYN_DETECT - SYN_TRUE_ONSET), abs=1e-9)
    err = float(np.linalg.norm(np.subtract(SYN_EST_POINT, SYN_POINT)))
    assert row[_col(headers, "point error (mm)")].number == pytest.approx(1e3 * err, rel=1e-12)
    th, trows = _table(html, "table-v-")
    (tv,) = trows
    # Fig. 11's plane distance d = n_trueᵀ(r_p − p_true) with n_true = −x: |1.21 − 1.2| m
    assert tv[_col(th, "plane error d (mm)")].number == pytest.approx(
        1e3 * abs(SYN_EST_PLANE[0] - SYN_WALL_X), rel=1e-9)
    assert tv[_col(th, "normal error (°)")].number == pytest.approx(5.0, abs=1e-6)
    np.testing.assert_allclose([tv[_col(th, h)].number for h in ("n_x", "n_y", "n_z")],
                               SYN_EST_NORMAL, rtol=0, atol=0)
    assert "a warning recorded by replay" in html


def test_free_flight_bias_is_the_one_replay_recorded(synthetic_shared: tuple[Path, str],
                                                     synthetic_replay_dir: Path) -> None:
    """The bias table shows what run.json records (here the statistics over the known
    free-flight window, computed by numpy in the fixture); without a run.json the report says
    it is not recorded and computes none of its own."""
    from report_data import synthetic_free

    d, html = synthetic_shared
    est = pd.read_parquet(d / "estimate.parquet")
    free = synthetic_free(est["t"].to_numpy())
    expected = est.loc[free, ["fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z"]]
    bh, brows = _table(html, "bias-")
    for r in brows:
        col = expected[r[0].text].to_numpy()
        assert r[_col(bh, "mean")].number == pytest.approx(col.mean(), rel=1e-12, abs=1e-15)
        assert r[_col(bh, "std")].number == pytest.approx(col.std(), rel=1e-12)
    assert f"recorded by replay in run.json ({free.sum() / 200.0:.1f} s of free flight, " \
        f"{int(free.sum())} samples)" in html
    (synthetic_replay_dir / "run.json").unlink()
    html = build_report([synthetic_replay_dir])
    assert "Free-flight bias: not recorded (the directory has no run.json)." in html
    assert "run.json: absent, options and inputs unknown" in html


# ---- command line and bad input ------------------------------------------------------------


def test_cli_writes_the_report_and_a_summary(synthetic_shared: tuple[Path, str],
                                             tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sub" / "r.html"
    assert main(["report", str(synthetic_shared[0]), "-o", str(out), "--title",
                 "one run"]) == 0
    text = out.read_text(encoding="utf-8")
    assert "<title>one run</title>" in text
    printed = capsys.readouterr().out
    assert "1 collision, 1 landing, 1 takeoff, 1 wind" in printed and str(out) in printed
    assert [p.name for p in out.parent.iterdir()] == ["r.html"]


def test_directory_without_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "nothing"
    (empty / "deeper").mkdir(parents=True)
    (empty / "notes.txt").write_text("not a result")
    out = tmp_path / "r.html"
    with pytest.raises(DataError, match="no wrenchid results"):
        write_report([empty], out)
    assert main(["report", str(empty), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(empty) in err and "Traceback" not in err
    assert not out.exists()
    assert main(["report", str(tmp_path / "missing"), "-o", str(out)]) == 2
    assert main(["report", str(empty / "notes.txt"), "-o", str(out)]) == 2
    assert list(tmp_path.iterdir()) == [empty]


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_damaged_parquet_leaves_the_old_report_untouched(
        replay_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = _copy(replay_dir, tmp_path / "replay")
    raw = (d / "estimate.parquet").read_bytes()
    (d / "estimate.parquet").write_bytes(raw[: len(raw) // 2])
    out_dir = tmp_path / "reports"
    out_dir.mkdir()
    out = out_dir / "report.html"
    out.write_text("the previous report")
    with pytest.raises(DataError, match=r"estimate\.parquet"):
        write_report([d], out)
    assert main(["report", str(d), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "estimate.parquet" in err and err.count("\n") == 1
    assert out.read_text() == "the previous report"
    assert [p.name for p in out_dir.iterdir()] == ["report.html"]


def test_bad_result_files_give_one_clear_error(replay_dir: Path, iss_dir: Path,
                                               identify_dir: Path, tmp_path: Path) -> None:
    d = _copy(replay_dir, tmp_path / "cols")
    est = pd.read_parquet(d / "estimate.parquet").drop(columns=["fe_y"])
    est.to_parquet(d / "estimate.parquet")
    with pytest.raises(DataError, match=r"estimate.parquet: missing column\(s\) fe_y"):
        build_report([d])
    d = _copy(replay_dir, tmp_path / "backwards")
    est = pd.read_parquet(d / "estimate.parquet")
    est.loc[10, "t"] = -1.0
    est.to_parquet(d / "estimate.parquet")
    with pytest.raises(DataError, match="row 10: time t goes backwards"):
        build_report([d])
    s = _copy(iss_dir, tmp_path / "iss")
    (s / "iss.json").write_text('{"feasible": true,\n "gains": {')
    with pytest.raises(DataError, match=r"iss.json: line 2, column \d+: invalid JSON"):
        build_report([s])
    i = _copy(identify_dir, tmp_path / "ident")
    next(i.glob("*_wrench.parquet")).unlink()
    with pytest.raises(DataError, match=r"_wrench\.parquet, which is missing"):
        build_report([i])
    with pytest.raises(ConfigError, match="got a directory"):
        write_report([iss_dir], tmp_path)
    with pytest.raises(ConfigError, match=r"\.html"):
        write_report([iss_dir], tmp_path / "report.pdf")


def test_error_against_truth_is_exact_for_a_step(tmp_path: Path) -> None:
    """A constant true wrench from t = 0 through ẋ = K(u − x) is u(1 − e^{−Kt}) exactly; an
    estimate equal to that except for an offset δ on one axis has RMS error δ there, 0 else."""
    from report_data import write_synthetic_replay

    d = write_synthetic_replay(tmp_path)
    truth_path = tmp_path / "log" / "truth.parquet"
    truth = pd.read_parquet(truth_path)
    est = pd.read_parquet(d / "estimate.parquet")
    t = est["t"].to_numpy()
    u = {"fe_x": 2.0, "fe_y": -1.0, "fe_z": 0.5, "me_x": 0.01, "me_y": -0.02, "me_z": 0.03}
    delta = 0.125
    for c, val in u.items():
        k = 50.0 if c.startswith("fe") else 30.0
        truth[c] = val
        est[c] = val * (1.0 - np.exp(-k * t)) + (delta if c == "fe_y" else 0.0)
    truth.to_parquet(truth_path, index=False)
    est.to_parquet(d / "estimate.parquet", index=False)
    headers, rows = _table(build_report([d]), "truth-errors-")
    rms = {r[0].text: r[_col(headers, "RMS error")].number for r in rows}
    assert rms["fe_y"] == pytest.approx(delta, rel=1e-9)
    for c in ("fe_x", "fe_z", "me_x", "me_y", "me_z"):
        assert rms[c] == pytest.approx(0.0, abs=1e-12)
    largest = {r[0].text: r[_col(headers, "largest |reference|")].number for r in rows}
    assert largest["fe_x"] == pytest.approx(2.0 * (1.0 - np.exp(-50.0 * t[-1])), rel=1e-12)


def test_force_torque_sensor_is_the_reference_on_a_stand(sim_datasets: Path,
                                                         tmp_path: Path) -> None:
    """A stand log replayed without the simulator's truth: the F/T sensor's wrench, which
    replay wrote on the estimate's grid, is the reference; the estimate follows it."""
    from wrenchid.outputs import FT_COLUMNS, write_replay
    from wrenchid.replay import run_replay
    from wrenchid.vehicle import load_vehicle

    log_dir = tmp_path / "stand"
    log_dir.mkdir()
    for name in ("log.mcap", "vehicle.yaml"):
        shutil.copy(sim_datasets / "ft-stand" / name, log_dir / name)
    out = tmp_path / "replay"
    write_replay(run_replay(log_dir / "log.mcap", load_vehicle(log_dir / "vehicle.yaml")), out)
    est = pd.read_parquet(out / "estimate.parquet")
    assert set(FT_COLUMNS) <= set(est.columns)
    html = build_report([out])
    assert "F/T sensor of the log" in html and "F/T sensor through the estimator" in html
    headers, rows = _table(html, "truth-errors-")
    errors = {r[0].text: (r[_col(headers, "RMS error")].number,
                          r[_col(headers, "largest |reference|")].number) for r in rows}
    rms_z, peak_z = errors["fe_z"]
    assert peak_z is not None and peak_z > 10.0  # the thrust of the bolted-down hexacopter
    assert rms_z is not None and rms_z < 0.05 * peak_z
    # replay wrote the sensor's wrench beside the estimate: the report needs no log
    (log_dir / "log.mcap").unlink()
    again = build_report([out])
    _, rows_again = _table(again, "truth-errors-")
    assert [[c.number for c in r] for r in rows_again] == [[c.number for c in r] for r in rows]


def test_unrelated_identifications_get_one_table_iv_each(tmp_path: Path) -> None:
    """Two rotors identified on their own stands: each Table IV holds only its own rotor's
    values (the shown C_t is C_T = k_T (2π)² / (ρ D⁴) of that rotor's simulated k_T)."""
    sys_path = str(Path(__file__).resolve().parents[1] / "identify")
    import sys

    sys.path.insert(0, sys_path)
    try:
        from test_identify_rotor_stand import write_ramp_csv  # type: ignore[import-not-found]
    finally:
        sys.path.remove(sys_path)
    dirs, truth = [], {}
    for name, kt, diameter in (("rotor-a", 9.2e-6, 0.254), ("rotor-b", 2.1e-6, 0.178)):
        v = tmp_path / f"{name}.yaml"
        v.write_text(f"name: {name}\nmass: 0.1\ninertia: [1.0e-4, 1.0e-4, 1.0e-4]\nrotors:\n"
                     f"  - {{position: [0, 0, 0], spin: 1, diameter: {diameter}, group: main}}\n"
                     "propulsion: {main: {}}\n", encoding="utf-8")
        log = tmp_path / f"{name}.csv"
        write_ramp_csv(log, np.random.default_rng(5), kt, kt / 70, 4e-5, 0.017, 6e-4)
        rd = tmp_path / f"rd-{name}"
        assert main(["identify", str(log), "-v", str(v), "-o", str(tmp_path / f"{name}-p.yaml"),
                     "--report-data", str(rd)]) == 0
        dirs.append(rd)
        truth[name] = kt * (2 * math.pi) ** 2 / (1.225 * diameter**4)
    html = build_report(dirs)
    _, tables = parse_tables(html)
    keys = sorted(k for k in tables if k.startswith("table-iv"))
    assert len(keys) == 2
    for key, name in zip(keys, ("rotor-a", "rotor-b"), strict=True):
        ct = next(r for r in tables[key] if r[1].text == "C_t")
        assert ct[2].number == pytest.approx(truth[name], rel=0.01)
    assert "Identified parameters of rotor-b" in html


def test_table_iv_leaves_out_rejected_values(tmp_path: Path) -> None:
    from wrenchid.report.identify import table_iv
    from wrenchid.report.inputs import IdentifyData

    params = [
        {"key": "propulsion.main.k_t", "value": 3.7e-8, "unit": "N/(rad/s)²"},
        {"key": "propulsion.main.c_t", "value": 0.11, "unit": "1", "applied": False,
         "derived_from": "propulsion.main.k_t"},
        {"key": "inertia.xx", "value": 2.9e-5, "unit": "kg·m²"},
        {"key": "inertia.zz", "value": -1.2e-6, "unit": "kg·m²", "applied": False,
         "note": "not a physical inertia"},
    ]
    d = IdentifyData(tmp_path, "cf", {"vehicle": "cf", "modes": [{"parameters": params}]}, {})
    _, rows = table_iv([d])
    shown = {r[1]: r[2].value for r in rows}
    assert shown == {"k_T": 3.7e-8, "C_t": 0.11, "𝓘,xx": 2.9e-5}


def _figures(html: str) -> list[tuple[str, str]]:
    """(inline SVG, caption) of every figure."""
    return re.findall(r'<figure id="fig-\d+"[^>]*>(<svg .*?</svg>).*?<figcaption>(.*?)'
                      r"</figcaption>", html, re.S)


def _dashed(svg: str) -> int:
    return svg.count("stroke-dasharray")


def test_thrust_figure_captions_name_only_the_lines_drawn(tmp_path: Path,
                                                          built: dict[str, str]) -> None:
    """The dashed fitted lines of the thrust-against-ω² figure are what its caption says:
    one line T = k_T ω² for a rotor on a thrust stand, one per coaxial group on the F/T stand
    (each line is drawn twice in the SVG: in the axes and as its legend sample)."""
    html = build_report([write_rotor_stand(tmp_path)])
    svg, cap = next(f for f in _figures(html) if "against the squared rotor speed" in f[1])
    assert "dashed: the fitted line T = k_T ω²" in cap and "group" not in cap
    assert _dashed(svg) == 2
    _, rows = _table(html, "params-")
    k_t = next(r for r in rows if r[0].text == "propulsion.main.k_t")[1].number
    assert k_t == pytest.approx(ROTOR_K_T, rel=0.01)
    svg, cap = next(f for f in _figures(built["identify"])
                    if "against the sum of squared rotor speeds" in f[1])
    assert "dashed: T = k_T Σω² with each group" in cap
    assert _dashed(svg) == 4
