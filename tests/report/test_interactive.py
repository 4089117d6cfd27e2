"""The data of the interactive figures: encoding, the samples kept, event neighbourhoods, label
placement, hull faces, data-driven event kinds, and the page size of a 1-hour replay.

References are independent: plain per-bin loops for the extremes, the raw samples for the
neighbourhoods, a decoder loop for the run-length coding, and geometry (box faces, overlap of
label boxes) for the rest. The page's own JavaScript decoder is checked against the same
encoder in test_browser.
"""

from __future__ import annotations

import fnmatch
import hashlib
import itertools
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from wrenchid.report import figures
from wrenchid.report.assets import SCRIPTS, VENDORED, asset
from wrenchid.report.decimate import bin_edges
from wrenchid.report.figures import KIND_COLORS, event_color, event_kinds
from wrenchid.report.hull import hull_faces, place_labels
from wrenchid.report.interactive import data_script
from wrenchid.report.replay_live import (
    FULL_MAX,
    FULL_RATE_BUDGET,
    OVERVIEW_BINS,
    event_windows,
    replay_group,
)
from wrenchid.report.replay_view import ReplayView
from wrenchid.report.series import (
    decode,
    display_indices,
    encode,
    intervals,
    thin_intervals,
    time_step,
    value_step,
)

# ---- encoding ------------------------------------------------------------------------------


def _decode_reference(enc: dict[str, object]) -> list[float | None]:
    """A plain reading of the format: tokens, ``a*k`` runs, empty fields for missing values."""
    q, out, acc = float(enc["q"]), [], 0  # type: ignore[arg-type]
    for tok in str(enc["d"]).split(",") if int(enc["n"]) else []:  # type: ignore[call-overload]
        if not tok:
            out.append(None)
            continue
        d, _, r = tok.partition("*")
        for _ in range(int(r or 1)):
            acc += int(d)
            out.append(acc * q)
    return out


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, st.integers(0, 300),
              elements=st.one_of(st.floats(-1e6, 1e6), st.just(np.nan), st.just(2.5))))
def test_encoding_returns_every_value_within_half_a_step(y: np.ndarray) -> None:
    enc = encode(y)
    back = decode(enc)
    ref = _decode_reference(enc)
    assert len(ref) == y.size == back.size
    assert np.array_equal(np.isnan(back), np.isnan(y))
    assert [v is None for v in ref] == np.isnan(y).tolist()
    ok = ~np.isnan(y)
    assert np.all(np.abs(back[ok] - y[ok]) <= 0.5 * enc["q"] * (1 + 1e-9) + 1e-9 * np.abs(y[ok]))


def test_value_and_time_steps() -> None:
    assert value_step([0.0, -38.2, 1.0]) == pytest.approx(1e-3)  # 5 digits of 38.2
    assert value_step([0.03]) == pytest.approx(1e-6)
    assert value_step([0.0, np.nan]) == 1.0
    assert time_step(np.arange(10) / 1000.0) == pytest.approx(1e-5)
    assert time_step(np.arange(10) / 400.0) == pytest.approx(1e-5)
    assert time_step([1.0]) == 1e-6


def test_a_uniform_grid_is_one_token_per_stretch() -> None:
    t = np.concatenate([np.arange(0, 1000) / 1000.0, 5.0 + np.arange(0, 500) / 1000.0])
    enc = encode(t, time_step(t))
    assert enc["d"].split(",") == ["0", "100*999", "400100", "100*499"]
    np.testing.assert_allclose(decode(enc), t, atol=5e-6)


# ---- the samples kept ----------------------------------------------------------------------


def test_display_indices_keep_extremes_neighbourhoods_and_gaps(
        rng: np.random.Generator) -> None:
    n = 200_000
    t = np.arange(n) / 1000.0
    y = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    y[rng.integers(0, n, 30), rng.integers(0, 3, 30)] += 400.0
    y[70_000:71_000, 2] = np.nan
    wins = [(12.3, 12.9), (150.0, 150.05)]
    idx = display_indices(t, y, 500, wins, full_max=10_000)
    assert np.all(np.diff(idx) > 0) and idx[0] == 0 and idx[-1] == n - 1
    kept = set(idx.tolist())
    for a, b in wins:  # every sample of each window
        inside = np.flatnonzero((t >= a) & (t <= b))
        assert set(inside.tolist()) <= kept
    edges = bin_edges(n, 500)
    for j in range(3):  # each bin's extremes, against a plain loop
        for a, b in itertools.pairwise(edges):
            seg = y[a:b, j]
            sel = [i for i in range(a, b) if i in kept]
            if np.isnan(seg).all():
                assert any(np.isnan(y[i, j]) for i in sel)  # the gap stays a gap
                continue
            shown = y[sel, j]
            assert np.nanmax(shown) == np.nanmax(seg) and np.nanmin(shown) == np.nanmin(seg)
    assert idx.size < 6 * 500 + 700
    assert display_indices(t[:5000], y[:5000], 100, (), 10_000).size == 5000


def test_flag_runs_and_their_thinning() -> None:
    t = np.arange(10) * 0.5
    f = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1], dtype=bool)
    assert intervals(t, f) == [(0.5, 1.0), (2.5, 2.5), (3.5, 4.5)]
    assert intervals(t, np.zeros(10, dtype=bool)) == []
    runs = [(float(k), k + 0.1) for k in range(100)]
    thin, gap = thin_intervals(runs, 10, 100.0)
    assert len(thin) <= 10 and gap > 0.9
    assert thin[0][0] == 0.0 and thin[-1][1] == pytest.approx(99.1)
    assert thin_intervals(runs, 200, 100.0) == (runs, 0.0)


def _events(spans: list[tuple[float, float]], kind: str = "collision") -> pd.DataFrame:
    return pd.DataFrame({"id": range(1, len(spans) + 1), "kind": kind,
                         "t_start": [a for a, _ in spans], "t_end": [b for _, b in spans],
                         "peak_force": np.linspace(5.0, 40.0, len(spans))})


def test_event_neighbourhoods_shrink_to_fit_the_budget() -> None:
    t = np.arange(3_600_000) / 1000.0
    few = _events([(100.0, 100.4), (2000.0, 2003.0)])
    wins, how = event_windows(t, few)
    assert wins == [(99.5, 100.9), (1999.5, 2003.5)] and "within 0.5 s of each event" in how
    many = _events([(10.0 + 40 * k, 10.4 + 40 * k) for k in range(60)]
                   + [(15.0 + 150 * k, 18.0 + 150 * k) for k in range(20)])
    wins, how = event_windows(t, many)
    kept = sum(round((b - a) * 1000) + 1 for a, b in wins)
    assert kept <= FULL_RATE_BUDGET * 1.01 and "start and end" in how
    crowd = _events([(1.0 + 3 * k, 2.9 + 3 * k) for k in range(1100)])
    wins, how = event_windows(t, crowd, budget=20_000)
    assert "strongest" in how and len(wins) < 1100


# ---- event kinds ---------------------------------------------------------------------------


def _view(n: int, events: pd.DataFrame, rate: float = 1000.0,
          rng: np.random.Generator | None = None) -> ReplayView:
    g = rng or np.random.default_rng(1)
    t = np.arange(n) / rate
    force = g.normal(0.0, 0.03, (n, 3))
    torque = g.normal(0.0, 0.0015, (n, 3))
    for a in events["t_start"]:
        i = int(a * rate)
        force[i:i + 2, 0] -= 30.0
    norm = np.linalg.norm(force, axis=1)
    return ReplayView(t, force, torque, force - np.median(force, axis=0),
                      {"cd": norm > 2.0, "cd0": norm > 1.0, "contact": np.zeros(n, dtype=bool)},
                      events, None, None, np.array([0.5, 0.5, 0.6]), 1.0, None, None, None,
                      0.55)


def test_a_new_event_kind_gets_its_own_colour(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(figures, "EVENT_KINDS", (*figures.EVENT_KINDS, "tether"))
    c = event_color("tether")
    assert c not in KIND_COLORS.values() and c != "#bbbbbb"
    assert event_kinds({"tether", "wind"}) == ["wind", "tether"]
    unheard = event_color("unheard-of")  # not listed: a palette colour, the same each time
    assert unheard not in KIND_COLORS.values() and unheard == event_color("unheard-of")
    v = _view(5000, _events([(1.0, 1.5)], kind="tether"))
    g = replay_group("r", v, "events-r")
    assert g.kinds == {"tether": {"color": c, "instant": False}}
    assert g.events[0]["kind"] == "tether" and g.events[0]["row"] == "events-r-ev1"


# ---- labels and faces ----------------------------------------------------------------------


def _boxes(labels: list[tuple[str, float, float, float, float]], scale: float
           ) -> list[tuple[float, float, float, float]]:
    out = []
    for text, x, y, dx, dy in labels:
        w, h = 0.62 * 7.5 * len(text), 1.25 * 7.5
        out.append((x * scale + dx, y * scale + dy, x * scale + dx + w, y * scale + dy + h))
    return out


def test_labels_of_close_points_are_shared_and_none_overlap() -> None:
    scale = 300.0  # points per metre
    xy = np.array([[0.0, 0.27], [0.001, 0.27], [0.03, 0.27], [-0.06, 0.27], [0.27, 0.0],
                   [0.27, 0.002], [0.0, -0.27]])
    ids = [2, 3, 4, 1, 5, 6, 7]
    labels = place_labels(xy, ids, scale)
    texts = [lab[0] for lab in labels]
    assert "#5, #6" in texts and "#1" in texts and "#7" in texts
    assert sorted(int(s) for t in texts for s in t.replace("#", "").split(", ")) == sorted(ids)
    boxes = _boxes(labels, scale)
    for a, b in itertools.combinations(boxes, 2):
        assert min(a[2], b[2]) <= max(a[0], b[0]) or min(a[3], b[3]) <= max(a[1], b[1])
    assert place_labels(np.zeros((0, 2)), [], scale) == []
    spread = np.column_stack([np.linspace(-1, 1, 30), np.zeros(30)])
    assert place_labels(spread, list(range(30)), scale, limit=20) == []


def test_hull_faces_of_a_box() -> None:
    verts = np.array([[sx * 0.2, sy * 0.1, sz * 0.05] for sx in (-1, 1) for sy in (-1, 1)
                      for sz in (-1, 1)])
    faces = hull_faces(verts)
    assert len(faces) == 6
    for f in faces:
        v, n = np.array(f["v"]), np.array(f["n"])
        assert v.shape == (4, 3) and np.isclose(np.linalg.norm(n), 1.0)
        assert np.count_nonzero(np.abs(n) > 0.999) == 1
        assert np.dot(v.mean(axis=0), n) > 0  # outward
        # the corners go round the face: consecutive corners share an edge of the box
        for a, b in itertools.pairwise([*v, v[0]]):
            assert np.count_nonzero(~np.isclose(a, b)) == 1
    assert hull_faces(np.zeros((3, 3))) == []


# ---- size ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_an_hour_at_1khz_fits_the_page(rng: np.random.Generator) -> None:
    """60 short collisions and 20 three-second gusts in an hour at 1 kHz: the interactive data
    stay a few megabytes (the static figures add about 1.4 MB whatever the log's length, see
    bench/bench_report.py), with every sample near each event."""
    n = 3_600_000
    hits = np.sort(rng.uniform(20.0, 3580.0, 60))
    gusts = np.sort(rng.uniform(20.0, 3580.0, 20))
    ev = _events([(a, a + 0.4) for a in hits] + [(g, g + 3.0) for g in gusts])
    ev = ev.sort_values("t_start").reset_index(drop=True)
    ev["id"] = range(1, len(ev) + 1)
    v = _view(n, ev, rng=rng)
    g = replay_group("r", v, "events-r")
    size = len(data_script(g).encode())
    assert size < 7_000_000, size
    kept = g.tables["est"]["t"]["n"]
    assert FULL_MAX < kept < FULL_RATE_BUDGET + 20 * OVERVIEW_BINS
    t_kept = decode(g.tables["est"]["t"])
    for a in hits:  # the onset of every collision at the full rate
        inside = v.t[(v.t >= a - 0.1) & (v.t <= a + 0.3)]
        assert np.isin(np.round(inside, 4), np.round(t_kept, 4)).all()
    assert math.isclose(t_kept[-1], v.t[-1], abs_tol=1e-5)


# ---- the vendored library ------------------------------------------------------------------


def test_the_vendored_library_is_the_named_release_and_ships_with_the_package() -> None:
    """The inlined files are byte for byte the ones vendor/README.md names (SHA-256), the
    version in their banner is the one the page's provenance states, the licence is there,
    and pyproject's package data covers every asset the page inlines."""
    pkg = Path(__file__).resolve().parents[2] / "wrenchid"
    readme = (pkg / "report" / "vendor" / "README.md").read_text(encoding="utf-8")
    for lib in VENDORED:
        for name in lib.files:
            digest = hashlib.sha256((pkg / "report" / name).read_bytes()).hexdigest()
            assert f"`{Path(name).name}` {digest}" in readme.replace("\n", " ")
        assert f"(v{lib.version})" in asset(lib.files[0])[:200]
        assert lib.version in readme and lib.licence in readme
    assert "MIT License" in (pkg / "report" / "vendor" / "uPlot.LICENSE").read_text()
    conf = tomllib.loads((pkg.parent / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = conf["tool"]["setuptools"]["package-data"]["wrenchid"]
    inlined = {*SCRIPTS, "static/boot.js", "static/print.js", "static/report.css",
               "static/interactive.css", "vendor/uPlot.min.css", "vendor/uPlot.LICENSE"}
    for name in inlined:
        assert any(fnmatch.fnmatch(f"report/{name}", p) for p in patterns), name
