"""Speed and size of the report on a 1-hour 1 kHz replay: the page opening in a browser, and
the drawing of its figures.

Run: ``.venv/bin/python bench/bench_report.py [--minutes 60] [--rate 1000] [--opens 3]``.

Writes a replay result of the given length into a temporary directory through the writers of
wrenchid.outputs (estimate.parquet with noise, 60 collision spikes of one to three samples, 20
gusts, a take-off and a landing; events.csv; run.json), then

- builds the report twice from it, interactive (the default) and static (``interactive=False``,
  the baseline), and prints build times and page sizes;
- opens each page ``--opens`` times in headless Chromium (a fresh tab each time) and prints the
  median time from the start of navigation to the last figure drawn: for the interactive page
  the moment its script has drawn every chart (``wrenchid.tReady``, after the next animation
  frame), for the static page the first animation frame after the load event; the ratio of the
  two; and checks the page makes no request but the file itself;
- unless ``--skip-baseline``: the replay section's static figures with the min/max display
  decimation and drawing every sample, and their ratio;
- checks that the decimated figures keep every peak: for every bin the largest and smallest
  value of the displayed line equal those of the raw signal.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from wrenchid.estimate import BiasReport
from wrenchid.fileio import Transaction
from wrenchid.outputs import (
    ControlRecord,
    EstimateTable,
    EventRecord,
    EventsTable,
    GridRecord,
    InputRecord,
    OptionsRecord,
    RunInputs,
    RunRecord,
    ThresholdsRecord,
    VehicleRecord,
)
from wrenchid.replay import ReplayOptions
from wrenchid.report import build_report
from wrenchid.report.decimate import display_line, envelope
from wrenchid.report.figures import Context
from wrenchid.report.inputs import load_replay
from wrenchid.report.replay import replay_section

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "report"))
from cdp import Browser, chromium_path, evaluate  # the tests' DevTools client

DRAWN_JS = """addEventListener('load', () => requestAnimationFrame(() => {
  window.__loaded = performance.now(); }));"""
"""Injected before each page: the first animation frame after the load event."""


def _run(t: np.ndarray, ev: EventsTable) -> RunRecord:
    """A run record for the made-up estimate (what the section reads of run.json)."""
    nan = float("nan")
    return RunRecord(
        inputs=RunInputs(InputRecord("bench.mcap", "0" * 64, format="mcap", size_bytes=0)),
        vehicle=VehicleRecord.from_dict({"name": "bench", "mass": 0.55,
                                         "hull": {"box": [0.34, 0.34, 0.1]}}),
        options=OptionsRecord.from_options(ReplayOptions()),
        grid=GridRecord(1.0 / float(t[1] - t[0]), int(t.size), float(t[0]), float(t[-1]), 0),
        streams={},
        control_wrench=ControlRecord("rotor_speed", ("rotor_speed",), "speed"),
        thresholds=ThresholdsRecord(np.array([0.5, 0.5, 0.6]), 1.0, np.full(3, 0.05), 0.2,
                                    "butter", 2, 2.0),
        free_flight_bias=BiasReport(np.full(6, nan), np.full(6, nan), np.full(6, nan), 0, 0.0),
        events=tuple(EventRecord(int(i), k, float(a), float(b), nan, float(p)) for i, k, a, b, p
                     in zip(ev.id, ev.kind, ev.t_start, ev.t_end, ev.peak_force, strict=True)),
        counts={}, packages={"wrenchid": "bench"})


def write_estimate(d: Path, minutes: float, rate: float, seed: int = 1) -> dict[str, float]:
    """A long replay result written through the writers of wrenchid.outputs; returns the
    injected peak values."""
    rng = np.random.default_rng(seed)
    n = int(minutes * 60 * rate)
    t = np.arange(n) / rate
    fe = rng.normal(0.0, 0.03, (n, 3)).astype(np.float64)
    me = rng.normal(0.0, 0.0015, (n, 3))
    take, land = 5.0, t[-1] - 5.0
    fe[t < take, 2] = -5.4
    fe[t > land, 2] = -5.4
    events = [{"id": 1, "kind": "takeoff", "t_start": take, "t_end": take, "peak_force": 5.4}]
    hits = np.sort(rng.uniform(take + 10, land - 10, 60))
    peaks = {}
    for k, th in enumerate(hits):
        i = int(th * rate)
        width = int(rng.integers(1, 4))
        amp = float(rng.uniform(5.0, 40.0))
        fe[i:i + width, 0] -= amp
        me[i:i + width, 1] += 0.02 * amp
        peaks[f"hit{k}"] = amp
        events.append({"id": len(events) + 1, "kind": "collision", "t_start": th,
                       "t_end": th + 0.4, "peak_force": amp,
                       "point_x": 0.17, "point_y": 0.0, "point_z": 0.0,
                       "plane_x": 1.0, "plane_y": 0.0, "plane_z": -1.0,
                       "normal_x": -1.0, "normal_y": 0.0, "normal_z": 0.0})
    for g in rng.uniform(take + 10, land - 10, 20):
        sel = (t >= g) & (t < g + 3.0)
        fe[sel, 1] += 1.2 * np.sin(np.pi * (t[sel] - g) / 3.0)
        events.append({"id": len(events) + 1, "kind": "wind", "t_start": g, "t_end": g + 3.0,
                       "peak_force": 1.2})
    events.append({"id": len(events) + 1, "kind": "landing", "t_start": land, "t_end": land,
                   "peak_force": 5.4})
    events.sort(key=lambda e: float(e["t_start"]))
    for i, e in enumerate(events):
        e["id"] = i + 1
    ev = EventsTable.from_rows(events)
    norm = np.linalg.norm(fe, axis=1)
    est = EstimateTable(t, fe, me, np.round(t * 1e9).astype(np.int64), norm > 2.0, norm > 1.0,
                        np.zeros(n, dtype=bool), fe - np.median(fe, axis=0))
    with Transaction() as tx:
        est.write(tx, d / "estimate.parquet")
        ev.write(tx, d / "events.csv")
        _run(t, ev).write(tx, d / "run.json")
    return {"max_abs_fe_x": float(np.abs(fe[:, 0]).max()), "n": float(n)}


def section_time(d: Path, max_points: int | None) -> tuple[float, float, int, int]:
    """(wall s, CPU s, HTML bytes, figures) of the replay section of ``d``, static figures only
    (the decimation of the SVG figures)."""
    data = load_replay(d, d.name)
    ctx = Context(max_points=max_points, interactive=False)
    t0, c0 = time.perf_counter(), time.process_time()
    sec = replay_section(ctx, [data])
    html = sec.html()
    return time.perf_counter() - t0, time.process_time() - c0, len(html), ctx.figures


def check_peaks(d: Path, max_points: int = 1600) -> tuple[int, int]:
    """(bins checked, bins whose displayed extremes differ from the raw ones)."""
    est = pd.read_parquet(d / "estimate.parquet")
    t = est["t"].to_numpy()
    bad = checked = 0
    for c in ("fe_x", "fe_y", "fe_z", "me_x", "me_y", "me_z", "hp_x", "hp_y", "hp_z"):
        y = est[c].to_numpy()
        env = envelope(t, y, max_points // 2)
        tt, yy = display_line(t, y, max_points)
        # the displayed points of bin j are points 2j and 2j+1
        shown_hi = np.maximum(yy[0::2], yy[1::2])
        shown_lo = np.minimum(yy[0::2], yy[1::2])
        raw_hi = np.array([y[a:b].max() for a, b in zip(env.edges[:-1], env.edges[1:],
                                                           strict=True)])
        raw_lo = np.array([y[a:b].min() for a, b in zip(env.edges[:-1], env.edges[1:],
                                                           strict=True)])
        checked += raw_hi.size
        bad += int(np.count_nonzero(shown_hi != raw_hi) + np.count_nonzero(shown_lo != raw_lo))
        del tt
    return checked, bad


def open_time(browser: Browser, page: Path) -> tuple[float, int]:
    """(ms from navigation start to the last figure drawn, requests leaving the file) for one
    fresh tab of ``page``."""
    target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
    s = browser.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
    for domain in ("Page", "Runtime", "Network"):
        browser.send(f"{domain}.enable", session=s)
    browser.send("Emulation.setDeviceMetricsOverride",
                 {"width": 1280, "height": 900, "deviceScaleFactor": 1, "mobile": False},
                 session=s)
    browser.send("Page.addScriptToEvaluateOnNewDocument", {"source": DRAWN_JS}, session=s)
    url = page.resolve().as_uri()
    browser.send("Page.navigate", {"url": url}, session=s)
    browser.wait_for(lambda e: e.get("method") == "Page.loadEventFired"
                     and e.get("sessionId") == s, timeout=120)
    ms = float(evaluate(browser, s, """new Promise(r => { const w = () => {
      const live = document.querySelector('script.wr-data');
      const done = window.__loaded !== undefined && (!live || (window.wrenchid &&
        (wrenchid.ready || wrenchid.error)));
      if (!done) { setTimeout(w, 10); return; }
      if (window.wrenchid && wrenchid.error) { r(-1); return; }
      r(Math.max(window.__loaded, live ? wrenchid.tReady : 0)); }; w(); })"""))
    if ms < 0:
        raise RuntimeError(f"{page}: the interactive figures failed")
    leaving = [e["params"]["request"]["url"] for e in browser.events
               if e.get("sessionId") == s and e.get("method") == "Network.requestWillBeSent"
               and e["params"]["request"]["url"] != url
               and not e["params"]["request"]["url"].startswith(("data:", "blob:"))]
    browser.send("Target.closeTarget", {"targetId": target})
    return ms, len(leaving)


def pages(d: Path, tmp: Path, opens: int) -> None:
    """Build the interactive and the static report of ``d`` and time their opening."""
    out = {}
    for name, interactive in (("interactive", True), ("static", False)):
        t0, c0 = time.perf_counter(), time.process_time()
        html = build_report([d], title="bench", interactive=interactive)
        page = tmp / f"{name}.html"
        page.write_text(html, encoding="utf-8")
        out[name] = page
        print(f"{name + ' page:':<18}{time.perf_counter() - t0:7.2f} s wall, "
              f"{time.process_time() - c0:6.2f} s CPU to build, "
              f"{page.stat().st_size / 1e6:.2f} MB")
    exe = chromium_path()
    if exe is None:
        print("open:             skipped (no Chromium)")
        return
    profile = tmp / "profile"
    profile.mkdir()
    with Browser(exe, profile, timeout=120) as browser:
        times = {}
        for name, page in out.items():
            runs = [open_time(browser, page) for _ in range(opens)]
            times[name] = statistics.median(r[0] for r in runs)
            print(f"{'open ' + name + ':':<18}{times[name] / 1e3:7.2f} s to the last figure "
                  f"drawn (median of {opens}; runs {', '.join(f'{r[0] / 1e3:.2f}' for r in runs)}"
                  f" s), {max(r[1] for r in runs)} requests leaving the file")
    print(f"{'open ratio:':<18}{times['interactive'] / times['static']:7.2f}x "
          "(interactive / static)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=60.0)
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--opens", type=int, default=3, help="page openings to time per page")
    p.add_argument("--skip-baseline", action="store_true",
                   help="do not draw the replay section's figures with every sample (slow)")
    a = p.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {os.cpu_count()} cores (load average {load:.1f}); estimate {a.minutes:g} "
          f"min at {a.rate:g} Hz")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "replay"
        t0 = time.perf_counter()
        info = write_estimate(d, a.minutes, a.rate)
        print(f"write:            {time.perf_counter() - t0:7.2f} s for {int(info['n']):,} "
              f"samples ({(d / 'estimate.parquet').stat().st_size / 1e6:.1f} MB parquet)")
        t0 = time.perf_counter()
        load_replay(d, "replay")
        print(f"read:             {time.perf_counter() - t0:7.2f} s")
        # warm-up: fonts, glyph and mathtext caches are built on the first figure
        w = Path(tmp) / "warmup"
        write_estimate(w, 1.0, 100.0)
        section_time(w, 1600)
        pages(d, Path(tmp), a.opens)
        if not a.skip_baseline:
            t_dec, c_dec, size_dec, n_fig = section_time(d, 1600)
            print(f"figures decimated:{t_dec:7.2f} s wall, {c_dec:7.2f} s CPU for {n_fig} "
                  f"static figures, {size_dec / 1e6:.2f} MB of HTML")
            t_raw, c_raw, size_raw, _ = section_time(d, None)
            print(f"every sample:     {t_raw:7.2f} s wall, {c_raw:7.2f} s CPU, "
                  f"{size_raw / 1e6:.2f} MB of HTML")
            print(f"ratio:            {t_raw / t_dec:7.1f}x (wall), {c_raw / c_dec:.1f}x (CPU) "
                  f"faster with decimation, {size_raw / size_dec:.1f}x smaller")
        checked, bad = check_peaks(d)
        print(f"peaks:            {checked} bins of 9 signals checked, {bad} with a displayed "
              f"extreme different from the raw one")


if __name__ == "__main__":
    main()
