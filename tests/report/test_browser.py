"""The report in a real browser: headless Chromium, driven through the DevTools pipe.

Static checks: no console errors or uncaught exceptions, every figure rendered with a non-zero
size (the rasterised points inside the SVGs included), every interactive view drawn, no request
leaving the file (also with the network switched off), no table wider than the page, and the
page prints with the static figures; saves a screenshot.

Interactions, with trusted mouse events: a drag zooms every chart of the group to the dragged
range; the cursor is shared; an event marker brings its table row into view and highlights it,
a click on a row shows the event's neighbourhood in the charts and the event in the 3D view.
The page's decoder and 3D projection are checked against independent references. Skipped, with
the reason, where Chromium is not installed (``.ci/run`` installs Debian's ``chromium``).
"""

from __future__ import annotations

import base64
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cdp import Browser, CdpError, chromium_path, evaluate
from report_data import NEW_KIND

from wrenchid.report.series import encode

ROOT = Path(__file__).resolve().parents[2]
DEMO_REPORT = ROOT / "reports" / "demo" / "report.html"

pytestmark = pytest.mark.browser

CHROMIUM = chromium_path()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium is not installed (/usr/bin/chromium); .ci/run installs "
    "Debian's chromium package")

FIGURES_JS = """(() => {
  const out = [];
  document.querySelectorAll('figure.plot').forEach((f) => {
    const live = f.classList.contains('live');
    const view = live ? f.querySelector('.iplot') : f.querySelector('svg');
    const r = view.getBoundingClientRect();
    const images = live ? [] : Array.from(f.querySelectorAll('svg image')).map((im) => {
      const b = im.getBoundingClientRect(); return [b.width, b.height];
    });
    const svg = f.querySelector('svg');
    out.push({id: f.id, live: live, w: r.width, h: r.height, images: images,
              canvases: f.querySelectorAll('.iplot canvas').length,
              svgShown: getComputedStyle(svg).display !== 'none'});
  });
  return out;
})()"""

GROUP_JS = "Object.values(wrenchid.groups).find(g => g.figures.length)"


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Browser]:
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (/usr/bin/chromium); .ci/run installs Debian's "
                    "chromium package")
    with Browser(CHROMIUM, tmp_path_factory.mktemp("chromium-profile")) as b:
        try:  # a browser that starts but cannot open a tab (no usable display stack) is absent
            b.send("Target.getTargets")
            blank = b.send("Target.createTarget", {"url": "about:blank"})["targetId"]
            b.send("Target.closeTarget", {"targetId": blank})
        except CdpError as err:
            pytest.skip(f"Chromium could not open a page here: {err}")
        yield b


@pytest.fixture(scope="module")
def replay_page(built: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay-page") / "replay.html"
    path.write_text(built["replay"], encoding="utf-8")
    return path


def _open(browser: Browser, path: Path, offline: bool = False,
          scripts: bool = True) -> str:
    """A new tab with the page loaded and its interactive figures drawn; its session id."""
    target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = browser.send("Target.attachToTarget", {"targetId": target, "flatten": True})[
        "sessionId"]
    for domain in ("Page", "Runtime", "Log", "Network"):
        browser.send(f"{domain}.enable", session=session)
    browser.send("Emulation.setDeviceMetricsOverride",
                 {"width": 1280, "height": 900, "deviceScaleFactor": 1, "mobile": False},
                 session=session)
    if offline:
        browser.send("Network.emulateNetworkConditions",
                     {"offline": True, "latency": 0, "downloadThroughput": -1,
                      "uploadThroughput": -1}, session=session)
    if not scripts:
        browser.send("Emulation.setScriptExecutionDisabled", {"value": True}, session=session)
    browser.send("Page.navigate", {"url": path.resolve().as_uri()}, session=session)
    browser.wait_for(lambda e: e.get("method") == "Page.loadEventFired"
                     and e.get("sessionId") == session)
    if scripts and evaluate(browser, session, "!!document.querySelector('figure.live')"):
        ready = evaluate(browser, session, "new Promise(r => { const w = () => "
                         "window.wrenchid && (wrenchid.ready || wrenchid.error) ? "
                         "r(wrenchid.error || true) : setTimeout(w, 20); w(); })")
        assert ready is True, ready
    return session


def _problems(browser: Browser, session: str) -> list[str]:
    out = []
    for ev in browser.events:
        if ev.get("sessionId") != session:
            continue
        m, p = ev.get("method"), ev.get("params", {})
        if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert", "warning"):
            out.append(f"console.{p['type']}: {p.get('args')}")
        elif m == "Runtime.exceptionThrown":
            out.append(f"exception: {p.get('exceptionDetails', {}).get('text')}")
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            out.append(f"log: {p['entry'].get('text')} {p['entry'].get('url', '')}")
        elif m == "Network.loadingFailed":
            out.append(f"failed request: {p.get('errorText')}")
    return out


def _requests(browser: Browser, session: str) -> list[str]:
    return [ev["params"]["request"]["url"] for ev in browser.events
            if ev.get("sessionId") == session and ev.get("method") == "Network.requestWillBeSent"]


def _assert_self_contained(browser: Browser, session: str, url: str) -> int:
    assert _problems(browser, session) == []
    requests = _requests(browser, session)
    assert requests and requests[0] == url
    leaving = [u for u in requests if u != url and not u.startswith(("data:", "blob:"))]
    assert leaving == []
    return len(requests)


def _mouse(browser: Browser, session: str, kind: str, x: float, y: float,
           buttons: int = 1, modifiers: int = 0) -> None:
    browser.send("Input.dispatchMouseEvent",
                 {"type": kind, "x": x, "y": y, "button": "left", "buttons": buttons,
                  "clickCount": 1, "modifiers": modifiers}, session=session)


def _click(browser: Browser, session: str, x: float, y: float) -> None:
    _mouse(browser, session, "mouseMoved", x, y, 0)
    _mouse(browser, session, "mousePressed", x, y)
    _mouse(browser, session, "mouseReleased", x, y, 0)


def _frames(browser: Browser, session: str, n: int = 2) -> None:
    """Let the page draw (uPlot applies a new range in the next task)."""
    evaluate(browser, session, "new Promise(r => { let k = " + str(n) + "; const f = () => "
             "--k ? requestAnimationFrame(f) : r(true); requestAnimationFrame(f); })")


def _check_page(browser: Browser, html_path: Path, shots: Path) -> dict[str, int]:
    url = html_path.resolve().as_uri()
    session = _open(browser, html_path)
    figures = evaluate(browser, session, FIGURES_JS)
    n_html = html_path.read_text(encoding="utf-8").count('<figure id="fig-')
    assert len(figures) == n_html and n_html > 0
    for f in figures:
        assert f["w"] > 100 and f["h"] > 50, f
        assert f["svgShown"] != f["live"], f  # on screen: the interactive view or the SVG
        assert not f["live"] or f["canvases"] >= 1, f
        for w, h in f["images"]:
            assert w > 0 and h > 0, f
    overflow = evaluate(browser, session, "Array.from(document.querySelectorAll('.table-wrap'))"
                        ".filter(w => w.scrollWidth > w.clientWidth + 1)"
                        ".map(w => w.querySelector('table').id)")
    assert overflow == []
    # printing: every <details> opens, the static SVG replaces each interactive view
    evaluate(browser, session, "window.dispatchEvent(new Event('beforeprint'))")
    closed = evaluate(browser, session, "Array.from(document.querySelectorAll('details'))"
                      ".filter(d => !d.open).length")
    assert closed == 0
    browser.send("Emulation.setEmulatedMedia", {"media": "print"}, session=session)
    printed = evaluate(browser, session, FIGURES_JS)
    assert all(f["svgShown"] for f in printed)
    assert evaluate(browser, session, "Array.from(document.querySelectorAll('.iplot'))"
                    ".every(e => getComputedStyle(e).display === 'none')")
    pdf = browser.send("Page.printToPDF", {"printBackground": False}, session=session)
    assert base64.b64decode(pdf["data"])[:5] == b"%PDF-"
    browser.send("Emulation.setEmulatedMedia", {"media": ""}, session=session)
    shot = browser.send("Page.captureScreenshot",
                        {"format": "png", "captureBeyondViewport": True}, session=session)
    png = base64.b64decode(shot["data"])
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    target = shots / f"{html_path.stem}.png"
    target.write_bytes(png)
    extra = os.environ.get("WRENCHID_SCREENSHOT_DIR")
    if extra:
        Path(extra).mkdir(parents=True, exist_ok=True)
        (Path(extra) / target.name).write_bytes(png)
    requests = _assert_self_contained(browser, session, url)
    return {"figures": len(figures), "live": sum(f["live"] for f in figures),
            "requests": requests}


def test_report_renders_in_chromium(browser: Browser, built: dict[str, str],
                                    tmp_path: Path) -> None:
    html = tmp_path / "report.html"
    html.write_text(built["all"], encoding="utf-8")
    stats = _check_page(browser, html, tmp_path)
    assert stats["figures"] >= 12
    assert stats["live"] >= 4  # force, torque, detection, 3D view of the replay
    assert (tmp_path / "report.png").stat().st_size > 20_000


@pytest.mark.skipif(not DEMO_REPORT.is_file(), reason=f"{DEMO_REPORT} has not been generated "
                    "(wrenchid demo writes it)")
def test_committed_demo_report_renders_in_chromium(browser: Browser, tmp_path: Path) -> None:
    stats = _check_page(browser, DEMO_REPORT, tmp_path)
    assert stats["figures"] >= 12 and stats["live"] >= 8


def test_the_page_works_offline(browser: Browser, replay_page: Path) -> None:
    session = _open(browser, replay_page, offline=True)
    n = evaluate(browser, session, GROUP_JS + ".charts.length")
    assert n >= 7
    _assert_self_contained(browser, session, replay_page.resolve().as_uri())


def test_without_javascript_the_static_figures_show(browser: Browser,
                                                    replay_page: Path) -> None:
    session = _open(browser, replay_page, scripts=False)
    figures = evaluate(browser, session, FIGURES_JS)
    assert figures and all(f["svgShown"] and f["canvases"] == 0 for f in figures)
    assert evaluate(browser, session, "Array.from(document.querySelectorAll('.iplot'))"
                    ".every(e => getComputedStyle(e).display === 'none')")


def _panel_box(browser: Browser, session: str, fig: int, panel: int) -> dict[str, float]:
    """The plot area (page coordinates) of a panel of the group's fig-th figure."""
    box: dict[str, float] = evaluate(browser, session, f"""(() => {{
      const f = {GROUP_JS}.figures[{fig}];
      f.fig.scrollIntoView({{block: 'start'}});
      const r = f.panels[{panel}].over.getBoundingClientRect();
      return {{x: r.x, y: r.y, w: r.width, h: r.height}};
    }})()""")
    return box


def _ranges(browser: Browser, session: str) -> list[list[float]]:
    out: list[list[float]] = evaluate(browser, session, GROUP_JS + ".charts.map(u => "
                                      "[u.scales.x.min, u.scales.x.max])")
    return out


def test_a_drag_zooms_every_chart_of_the_group(browser: Browser, replay_page: Path) -> None:
    session = _open(browser, replay_page)
    full = evaluate(browser, session, GROUP_JS + ".full")
    box = _panel_box(browser, session, 0, 1)
    x0, x1, y = box["x"] + 0.25 * box["w"], box["x"] + 0.5 * box["w"], box["y"] + 0.6 * box["h"]
    expect = evaluate(browser, session, f"(() => {{ const u = {GROUP_JS}.figures[0].panels[1];"
                      f" return [u.posToVal({0.25 * box['w']}, 'x'), "
                      f"u.posToVal({0.5 * box['w']}, 'x')]; }})()")
    _mouse(browser, session, "mouseMoved", x0, y, 0)
    _mouse(browser, session, "mousePressed", x0, y)
    for k in range(1, 6):
        _mouse(browser, session, "mouseMoved", x0 + k * (x1 - x0) / 5, y)
    _mouse(browser, session, "mouseReleased", x1, y, 0)
    _frames(browser, session)
    ranges = _ranges(browser, session)
    assert len(ranges) >= 7
    span = full[1] - full[0]
    for lo, hi in ranges:  # every chart of the group shows the dragged range
        assert lo == pytest.approx(expect[0], abs=0.01 * span)
        assert hi == pytest.approx(expect[1], abs=0.01 * span)
    assert ranges[0][1] - ranges[0][0] < 0.3 * span
    # double-click: the whole log again
    _mouse(browser, session, "mousePressed", x0, y)
    _mouse(browser, session, "mouseReleased", x0, y, 0)
    browser.send("Input.dispatchMouseEvent", {"type": "mousePressed", "x": x0, "y": y,
                                              "button": "left", "clickCount": 2},
                 session=session)
    browser.send("Input.dispatchMouseEvent", {"type": "mouseReleased", "x": x0, "y": y,
                                              "button": "left", "clickCount": 2},
                 session=session)
    _frames(browser, session)
    for lo, hi in _ranges(browser, session):
        assert (lo, hi) == pytest.approx(tuple(full))
    assert _problems(browser, session) == []


def test_the_cursor_is_shared(browser: Browser, replay_page: Path) -> None:
    session = _open(browser, replay_page)
    box = _panel_box(browser, session, 0, 0)
    _mouse(browser, session, "mouseMoved", box["x"] + 0.4 * box["w"], box["y"] + 20, 0)
    _frames(browser, session)
    idx = evaluate(browser, session, GROUP_JS + ".charts.map(u => u.cursor.left)")
    assert idx[0] == pytest.approx(0.4 * box["w"], abs=2)
    assert all(v == pytest.approx(idx[0], abs=2) for v in idx)  # the same time everywhere


def _marker(browser: Browser, session: str, kind: str) -> dict[str, Any]:
    m: dict[str, Any] = evaluate(browser, session, f"""(() => {{
      const g = {GROUP_JS};
      const ev = g.events.find(e => e.kind === {json.dumps(kind)});
      const b = g.figures[0].markers.find(m => m.ev.id === ev.id).el;
      b.scrollIntoView({{block: 'center'}});
      const r = b.getBoundingClientRect();
      return {{id: ev.id, row: ev.row, t0: ev.t0, t1: ev.t1, x: r.x + r.width / 2,
               y: r.y + r.height / 2}};
    }})()""")
    return m


@pytest.fixture(scope="module")
def new_kind_page(new_kind_shared: tuple[Path, str],
                  tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("new-kind-page") / "new_kind.html"
    path.write_text(new_kind_shared[1], encoding="utf-8")
    return path


@pytest.mark.parametrize("kind", ["collision", NEW_KIND])
def test_an_event_marker_shows_its_row(browser: Browser, replay_page: Path,
                                       new_kind_page: Path, kind: str) -> None:
    """Also for a kind the report does not know (a newer detector's)."""
    page = replay_page if kind == "collision" else new_kind_page
    session = _open(browser, page)
    m = _marker(browser, session, kind)
    _click(browser, session, m["x"], m["y"])
    _frames(browser, session)
    row = evaluate(browser, session, f"""(() => {{
      const tr = document.getElementById({json.dumps(m["row"])});
      const r = tr.getBoundingClientRect();
      return {{hl: tr.classList.contains('wr-hl'), top: r.top, bottom: r.bottom,
               h: innerHeight, n: document.querySelectorAll('tr.wr-hl').length,
               id: tr.dataset.event, first: tr.cells[0].textContent}};
    }})()""")
    assert row["hl"] and row["n"] == 1
    assert row["top"] >= 0 and row["bottom"] <= row["h"]  # scrolled into view
    assert row["id"] == row["first"] == str(m["id"])
    assert _problems(browser, session) == []


def test_a_row_shows_its_event_in_the_charts_and_the_3d_view(browser: Browser,
                                                             replay_page: Path) -> None:
    session = _open(browser, replay_page)
    info = evaluate(browser, session, f"""(() => {{
      const g = {GROUP_JS};
      const ev = g.events.filter(e => e.kind === 'collision').slice(-1)[0];
      const tr = document.getElementById(ev.row);
      tr.scrollIntoView({{block: 'center'}});
      const r = tr.getBoundingClientRect();
      return {{id: ev.id, t0: ev.t0, t1: ev.t1, x: r.x + 20, y: r.y + r.height / 2,
               has3d: !!g.view3d, full: g.full}};
    }})()""")
    _click(browser, session, info["x"], info["y"])
    _frames(browser, session)
    for lo, hi in _ranges(browser, session):
        assert lo < info["t0"] and hi > info["t1"]
        assert hi - lo < 0.5 * (info["full"][1] - info["full"][0])
    top = evaluate(browser, session, GROUP_JS + ".figures[0].fig.getBoundingClientRect().top")
    assert abs(top) < 5  # the first chart of the group scrolled to
    assert info["has3d"]
    assert evaluate(browser, session, GROUP_JS + ".view3d.selected") == info["id"]
    assert evaluate(browser, session, GROUP_JS + ".figures[0].markers.filter(m => "
                    "m.el.classList.contains('sel')).map(m => m.ev.id)") == [info["id"]]


def test_the_page_decoder_returns_what_was_encoded(browser: Browser,
                                                   replay_page: Path) -> None:
    session = _open(browser, replay_page)
    rng = np.random.default_rng(5)
    y = np.cumsum(rng.normal(0, 1, 3000))
    y[100:140] = np.nan
    y[2000:2500] = 3.25
    y[0] = np.nan
    enc = encode(y)
    got = evaluate(browser, session, f"wrenchid.decode({json.dumps(enc)})")
    out = np.array([np.nan if v is None else v for v in got])
    assert np.array_equal(np.isnan(out), np.isnan(y))
    ok = ~np.isnan(y)
    assert np.max(np.abs(out[ok] - y[ok])) <= 0.5 * enc["q"] * (1 + 1e-9)


def test_the_3d_projection_matches_the_static_views(browser: Browser,
                                                    replay_page: Path) -> None:
    """The named views put the body axes where the static figure's views put them (top: y
    right, x up; side from the right: x right, up = −z up; front: y to the left), and every
    view is a proper rotation (lengths kept, no mirror)."""
    session = _open(browser, replay_page)
    views = evaluate(browser, session, "wrenchid3d.VIEWS")
    pts = np.eye(3).tolist()

    def proj(name: str) -> np.ndarray:
        az, el = views[name]
        return np.array(evaluate(browser, session, "(() => " + json.dumps(pts) +
                                 f".map(p => wrenchid3d.project({az}, {el}, p)))()"))

    top, side, front = proj("top"), proj("side"), proj("front")
    np.testing.assert_allclose(top[:, :2], [[0, 1], [1, 0], [0, 0]], atol=1e-12)
    np.testing.assert_allclose(side[:, :2], [[1, 0], [0, 0], [0, -1]], atol=1e-12)
    np.testing.assert_allclose(front[:, :2], [[0, 0], [-1, 0], [0, -1]], atol=1e-12)
    for name in views:
        m = proj(name)  # rows: images of the body axes x, y, z (FRD: right-handed)
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(m) == pytest.approx(1.0)
