/* wrenchid report: the interactive figures.
 *
 * Each <script type="application/json" class="wr-data"> holds the data of one group of
 * figures (written by wrenchid/report/interactive.py). Each <figure class="live"> names its
 * group and chart (data-group, data-chart) and gets its interactive view drawn into its
 * <div class="iplot">: stacked uPlot panels over a shared time axis, or the 3D view
 * (view3d.js). The figures of a group share the cursor and the time range; event markers
 * above a chart lead to the event's row in the events table, and a click on a row shows the
 * event in every chart of its group and in the 3D view. If anything fails, the page falls back
 * to the static SVG figures.
 */
(function () {
  'use strict';

  var W = window.wrenchid = {groups: {}, ready: false, tReady: null, decode: decode,
                             timings: {start: performance.now(), data: 0, charts: 0}};
  var AXIS = 64;          // y-axis width (px), the same in every panel so the plots line up
  var MIN_MARK = 8;       // narrowest event marker (px)

  /* The values of one channel written by wrenchid.report.series.encode (null: missing):
   * comma-separated integer differences in units of q, "d*k" for d repeated k times, an empty
   * field for a missing value. Scanned character by character (no substrings). */
  function decode(enc) {
    var s = enc.d, n = enc.n, q = enc.q, out = new Array(n), i = 0, acc = 0, L = s.length;
    var p = 0, c, v, r, neg;
    if (n === 0) { return out; }
    while (p <= L) {
      c = p < L ? s.charCodeAt(p) : 44;
      if (c === 44) { out[i++] = null; p++; continue; }
      neg = c === 45;
      if (neg) { p++; }
      v = 0;
      while (p < L && (c = s.charCodeAt(p)) >= 48 && c <= 57) { v = v * 10 + c - 48; p++; }
      if (neg) { v = -v; }
      r = 1;
      if (p < L && s.charCodeAt(p) === 42) {
        p++;
        r = 0;
        while (p < L && (c = s.charCodeAt(p)) >= 48 && c <= 57) { r = r * 10 + c - 48; p++; }
      }
      for (var k = 0; k < r; k++) { acc += v; out[i++] = acc * q; }
      p++;
    }
    if (i !== n) { throw new Error('wrenchid: expected ' + n + ' values, got ' + i); }
    return out;
  }

  function fmt(v) {
    if (v === null || v === undefined || !isFinite(v)) { return '\u2013'; }
    return Math.abs(v) >= 1e5 || (v !== 0 && Math.abs(v) < 1e-3) ? v.toExponential(3)
      : String(+v.toPrecision(5));
  }

  function el(tag, cls, text) {
    var e = document.createElement(tag);
    if (cls) { e.className = cls; }
    if (text !== undefined) { e.textContent = text; }
    return e;
  }

  function button(text, title, onClick) {
    var b = el('button', null, text);
    b.type = 'button';
    b.title = title;
    b.setAttribute('aria-label', title);
    b.addEventListener('click', onClick);
    return b;
  }

  /* ---- a group: shared data, range, cursor, events --------------------------------------- */

  function Group(doc) {
    this.doc = doc;
    this.key = doc.key;
    this.charts = [];      // uPlot instances
    this.figures = [];     // {fig, panels: [uPlot], markers: [...], readout}
    this.events = doc.events;
    this.kinds = doc.kinds;
    this.view3d = null;
    this.selected = null;
    this.align();
  }

  /* One aligned table of every channel of every table (uPlot.join), and the derived ones. */
  Group.prototype.align = function () {
    var doc = this.doc, names = [], tables = [], self = this;
    this.dtMin = Infinity;
    Object.keys(doc.tables).forEach(function (tn) {
      var tab = doc.tables[tn], t = decode(tab.t), cols = [t];
      for (var i = 1; i < t.length; i++) {
        var dt = t[i] - t[i - 1];
        if (dt > 0 && dt < self.dtMin) { self.dtMin = dt; }
      }
      var decoded = {};
      Object.keys(tab.series).forEach(function (sn) { decoded[sn] = decode(tab.series[sn]); });
      Object.keys(doc.derived).forEach(function (dn) {
        var der = doc.derived[dn];
        if (der.table === tn) {
          decoded[dn] = norm(der.norm.map(function (p) { return decoded[p]; }));
        }
      });
      Object.keys(decoded).forEach(function (sn) {
        names.push(tn + ':' + sn);
        cols.push(decoded[sn]);
      });
      tables.push(cols);
    });
    var joined = tables.length === 1 ? tables[0] : uPlot.join(tables);
    this.x = joined[0];
    this.cols = {};
    for (var k = 0; k < names.length; k++) { this.cols[names[k]] = joined[k + 1]; }
    this.full = [this.x[0], this.x[this.x.length - 1]];
    this.shown = this.full.slice();
    if (!isFinite(this.dtMin)) { this.dtMin = 1e-3; }
  };

  function norm(parts) {
    var n = parts[0].length, out = new Array(n);
    for (var i = 0; i < n; i++) {
      var s = 0, ok = true;
      for (var j = 0; j < parts.length; j++) {
        var v = parts[j][i];
        if (v === null) { ok = false; break; }
        s += v * v;
      }
      out[i] = ok ? Math.sqrt(s) : null;
    }
    return out;
  }

  /* The time range shown (uPlot applies a new scale a moment later, so it is kept here). */
  Group.prototype.range = function () { return this.shown.slice(); };

  /* Show [a, b] (s) in every chart of the group, kept inside the log and at least 10 samples
   * wide. */
  Group.prototype.setRange = function (a, b) {
    var lo = this.full[0], hi = this.full[1], minw = Math.min(10 * this.dtMin, hi - lo);
    if (b - a < minw) { var m = 0.5 * (a + b); a = m - minw / 2; b = m + minw / 2; }
    if (b - a > hi - lo) { a = lo; b = hi; }
    if (a < lo) { b += lo - a; a = lo; }
    if (b > hi) { a -= b - hi; b = hi; }
    this.shown = [a, b];
    this.charts.forEach(function (u) { u.setScale('x', {min: a, max: b}); });
    this.figures.forEach(function (f) { showRange(f); });
  };

  Group.prototype.zoom = function (factor, at) {
    var r = this.range(), c = at === undefined ? 0.5 * (r[0] + r[1]) : at;
    this.setRange(c - (c - r[0]) * factor, c + (r[1] - c) * factor);
  };

  Group.prototype.pan = function (fraction) {
    var r = this.range(), d = (r[1] - r[0]) * fraction;
    this.setRange(r[0] + d, r[1] + d);
  };

  Group.prototype.reset = function () { this.setRange(this.full[0], this.full[1]); };

  Group.prototype.eventById = function (id) {
    return this.events.filter(function (e) { return e.id === id; })[0] || null;
  };

  /* Mark event id as the selected one: its markers, its row, the 3D view. */
  Group.prototype.select = function (id) {
    this.selected = id;
    this.figures.forEach(function (f) {
      f.markers.forEach(function (m) { m.el.classList.toggle('sel', m.ev.id === id); });
    });
    document.querySelectorAll('tr[data-group="' + this.key + '"]').forEach(function (tr) {
      tr.classList.toggle('wr-hl', +tr.dataset.event === id);
    });
    if (this.view3d) { this.view3d.select(id, false); }
    this.charts.forEach(function (u) { u.redraw(false, false); });
  };

  /* From a marker: select the event and bring its row into view. */
  Group.prototype.showRow = function (id) {
    var ev = this.eventById(id);
    this.select(id);
    var row = ev && document.getElementById(ev.row);
    if (row) {
      row.scrollIntoView({block: 'center'});
      row.classList.remove('wr-flash');
      void row.offsetWidth;
      row.classList.add('wr-flash');
    }
  };

  /* From a row: select the event, show its neighbourhood in every chart, scroll to the first. */
  Group.prototype.showEvent = function (id, scroll) {
    var ev = this.eventById(id);
    if (!ev) { return; }
    var span = Math.max(ev.t1 - ev.t0, 0), pad = Math.max(0.5, 0.6 * span);
    this.setRange(ev.t0 - pad, ev.t1 + pad);
    this.select(id);
    if (scroll !== false && this.figures.length) {
      this.figures[0].fig.scrollIntoView({block: 'start'});
    }
  };

  /* ---- drawing hooks --------------------------------------------------------------------- */

  function visibleEvents(g, u) {
    var a = u.scales.x.min, b = u.scales.x.max;
    return g.events.filter(function (e) { return e.t1 >= a && e.t0 <= b; });
  }

  function shadeEvents(g, u) {
    var ctx = u.ctx, bb = u.bbox;
    ctx.save();
    visibleEvents(g, u).forEach(function (e) {
      var kind = g.kinds[e.kind] || {color: '#bbbbbb', instant: false};
      var x0 = u.valToPos(e.t0, 'x', true), x1 = u.valToPos(e.t1, 'x', true);
      var sel = e.id === g.selected;
      if (kind.instant) {
        ctx.strokeStyle = kind.color;
        ctx.setLineDash([5, 4]);
        ctx.lineWidth = sel ? 2.5 : 1.2;
        ctx.beginPath();
        ctx.moveTo(x0, bb.top);
        ctx.lineTo(x0, bb.top + bb.height);
        ctx.stroke();
        ctx.setLineDash([]);
        return;
      }
      var w = Math.max(x1 - x0, 2 * (window.devicePixelRatio || 1));
      ctx.globalAlpha = sel ? 0.42 : 0.22;
      ctx.fillStyle = kind.color;
      ctx.fillRect(x0, bb.top, w, bb.height);
      ctx.globalAlpha = 1;
    });
    ctx.restore();
  }

  function drawHlines(panel, u) {
    var ctx = u.ctx, bb = u.bbox;
    ctx.save();
    ctx.setLineDash([6, 4]);
    ctx.lineWidth = 1;
    panel.hlines.forEach(function (h) {
      var y = u.valToPos(h.y, 'y', true);
      if (y < bb.top || y > bb.top + bb.height) { return; }
      ctx.strokeStyle = h.color;
      ctx.beginPath();
      ctx.moveTo(bb.left, y);
      ctx.lineTo(bb.left + bb.width, y);
      ctx.stroke();
    });
    ctx.restore();
  }

  /* The first run of a sorted list of [t0, t1] runs that ends at or after t. */
  function firstRun(runs, t) {
    var lo = 0, hi = runs.length;
    while (lo < hi) { var m = (lo + hi) >> 1; if (runs[m][1] < t) { lo = m + 1; } else { hi = m; } }
    return lo;
  }

  function drawFlags(g, panel, u) {
    var ctx = u.ctx, bb = u.bbox, a = u.scales.x.min, b = u.scales.x.max;
    var dpr = window.devicePixelRatio || 1;
    ctx.save();
    panel.flags.forEach(function (name, row) {
      var f = g.doc.flags[name], y0 = u.valToPos(row + 0.85, 'y', true);
      var y1 = u.valToPos(row + 0.15, 'y', true);
      ctx.fillStyle = '#1f4e79';
      for (var i = firstRun(f.runs, a - f.dt); i < f.runs.length && f.runs[i][0] <= b; i++) {
        var x0 = u.valToPos(f.runs[i][0], 'x', true);
        var x1 = u.valToPos(f.runs[i][1] + f.dt, 'x', true);
        ctx.fillRect(x0, y0, Math.max(x1 - x0, dpr), y1 - y0);
      }
      ctx.font = (11 * dpr) + 'px sans-serif';
      ctx.textAlign = 'left';
      ctx.textBaseline = 'middle';
      var text = f.label, tw = ctx.measureText(text).width;
      ctx.fillStyle = 'rgba(255,255,255,0.85)';
      ctx.fillRect(bb.left + 2 * dpr, (y0 + y1) / 2 - 7 * dpr, tw + 6 * dpr, 14 * dpr);
      ctx.fillStyle = '#1b1f24';
      ctx.fillText(text, bb.left + 5 * dpr, (y0 + y1) / 2);
    });
    ctx.restore();
  }

  function yRange(panel) {
    if (panel.flags.length) { return function () { return [0, panel.flags.length]; }; }
    return function (u, min, max) {
      panel.hlines.forEach(function (h) { min = Math.min(min, h.y); max = Math.max(max, h.y); });
      if (min === null || max === null || !isFinite(min) || !isFinite(max)) { return [-1, 1]; }
      var pad = (max - min) * 0.06 || Math.abs(max) * 0.1 || 1;
      return [min - pad, max + pad];
    };
  }

  /* ---- one panel ------------------------------------------------------------------------- */

  function blank(u, vals) { return vals.map(function () { return ''; }); }

  function panelOptions(g, panel, last, width) {
    var series = [{label: 't (s)', value: function (u, v) {
      return v === null || v === undefined ? '\u2013' : v.toFixed(4);
    }}];
    panel.lines.forEach(function (ln) {
      series.push({label: ln.label, stroke: ln.color, width: ln.width,
                   dash: ln.dash.length ? ln.dash : undefined, points: {show: false},
                   value: function (u, v) { return fmt(v); }});
    });
    if (panel.flags.length) {
      series.push({label: '', stroke: 'transparent', points: {show: false}});
    }
    var xAxis = {size: last ? 36 : 10, label: last ? 't (s)' : undefined, labelSize: last ? 16 : 0,
                 grid: {stroke: '#e6e9ed', width: 1}, ticks: {stroke: '#d0d7de', width: 1}};
    if (!last) { xAxis.values = blank; }
    var yAxis = {size: AXIS, label: panel.ylabel, labelSize: 16, labelFont: '12px sans-serif',
                 font: '11px sans-serif', grid: {stroke: '#e6e9ed', width: 1},
                 ticks: {stroke: '#d0d7de', width: 1}};
    if (panel.flags.length) { yAxis.values = blank; }
    return {
      width: width,
      height: (panel.flags.length ? 26 * panel.flags.length + 30 : 140) + (last ? 36 : 0),
      series: series, legend: {show: panel.lines.length > 0, live: true},
      scales: {x: {time: false}, y: {range: yRange(panel)}},
      axes: [xAxis, yAxis],
      cursor: {sync: {key: g.key, setSeries: false}, drag: {x: true, y: false, setScale: false},
               bind: {dblclick: function () { return function () { g.reset(); return null; }; }},
               points: {show: false}},
      select: {show: true},
      hooks: {
        drawAxes: [function (u) { shadeEvents(g, u); }],
        draw: [function (u) {
          drawHlines(panel, u);
          if (panel.flags.length) { drawFlags(g, panel, u); }
        }],
        setSelect: [function (u) { onSelect(g, u); }],
        setScale: [function (u, key) { if (key === 'x') { markersOf(g, u); } }],
        setSize: [function (u) { markersOf(g, u); }]
      }
    };
  }

  function onSelect(g, u) {
    var s = u.select;
    if (s.width > 3) {
      var a = u.posToVal(s.left, 'x'), b = u.posToVal(s.left + s.width, 'x');
      u.setSelect({left: 0, top: 0, width: 0, height: 0}, false);
      g.setRange(a, b);
    }
  }

  function panelData(g, panel) {
    var data = [g.x];
    if (panel.flags.length) {   // a flag panel draws its bars itself; this keeps its y scale
      data.push(new Array(g.x.length).fill(null));
    }
    panel.lines.forEach(function (ln) {
      var col = g.cols[ln.table + ':' + ln.series];
      if (!col) { throw new Error('wrenchid: no channel ' + ln.table + ':' + ln.series); }
      data.push(col);
    });
    return data;
  }

  /* Clicks, Shift+drag (pan) and Ctrl+wheel (zoom) on a panel's plot area. */
  function bindPanel(g, u) {
    var over = u.over, down = null, pan = null;
    over.addEventListener('mousedown', function (e) {
      down = [e.clientX, e.clientY];
      if (!e.shiftKey) { return; }
      e.stopImmediatePropagation();
      e.preventDefault();
      pan = {x: e.clientX, r: g.range(), w: over.clientWidth};
      var move = function (ev) {
        var dt = (pan.x - ev.clientX) / pan.w * (pan.r[1] - pan.r[0]);
        g.setRange(pan.r[0] + dt, pan.r[1] + dt);
      };
      var up = function () {
        document.removeEventListener('mousemove', move);
        document.removeEventListener('mouseup', up);
        pan = null;
      };
      document.addEventListener('mousemove', move);
      document.addEventListener('mouseup', up);
    }, true);
    over.addEventListener('click', function (e) {
      if (!down || Math.abs(e.clientX - down[0]) > 3 || Math.abs(e.clientY - down[1]) > 3) {
        return;
      }
      var t = u.posToVal(e.offsetX, 'x');
      var tol = 4 * (u.scales.x.max - u.scales.x.min) / over.clientWidth;
      var hit = g.events.filter(function (ev) { return t >= ev.t0 - tol && t <= ev.t1 + tol; });
      if (hit.length) { g.showRow(hit[0].id); }
    });
    over.addEventListener('wheel', function (e) {
      var t = u.posToVal(e.offsetX, 'x');
      if (e.ctrlKey || e.metaKey) {
        e.preventDefault();
        g.zoom(e.deltaY < 0 ? 0.8 : 1.25, t);
      } else if (e.shiftKey || Math.abs(e.deltaX) > Math.abs(e.deltaY)) {
        e.preventDefault();
        g.pan(((e.shiftKey ? e.deltaY : 0) + e.deltaX) > 0 ? 0.15 : -0.15);
      }
    }, {passive: false});
  }

  /* ---- event markers --------------------------------------------------------------------- */

  function addMarkers(g, f, u) {
    var rail = el('div', 'wr-rail');
    rail.setAttribute('aria-label', 'events');
    u.over.appendChild(rail);
    g.events.forEach(function (ev) {
      var kind = g.kinds[ev.kind] || {color: '#bbbbbb', instant: false};
      var b = button('#' + ev.id, '#' + ev.id + ' ' + ev.kind + ', ' + ev.t0.toFixed(3) +
                     (ev.t1 > ev.t0 ? '\u2013' + ev.t1.toFixed(3) : '') + ' s: show its row',
                     function (e) { e.stopPropagation(); g.showRow(ev.id); });
      b.className = 'wr-mark' + (kind.instant ? ' instant' : '');
      b.dataset.event = ev.id;
      b.style.setProperty('--kind', kind.color);
      b.addEventListener('mousedown', function (e) { e.stopPropagation(); });
      rail.appendChild(b);
      f.markers.push({el: b, ev: ev});
    });
    f.rail = u;
  }

  function markersOf(g, u) {
    g.figures.forEach(function (f) { if (f.rail === u) { placeMarkers(f); } });
  }

  function placeMarkers(f) {
    var u = f.rail;
    if (!u) { return; }
    var w = u.bbox.width / (window.devicePixelRatio || 1);   // no layout read
    f.markers.forEach(function (m) {
      var x0 = u.valToPos(m.ev.t0, 'x'), x1 = u.valToPos(m.ev.t1, 'x');
      var narrow = x1 - x0 < MIN_MARK, width = narrow ? MIN_MARK : x1 - x0;
      var left = narrow ? (x0 + x1 - MIN_MARK) / 2 : x0, shown = left + width >= 0 && left <= w;
      var st = m.el.style;
      if (!shown) { if (st.display !== 'none') { st.display = 'none'; } return; }
      st.display = '';
      st.left = left.toFixed(1) + 'px';
      st.width = width.toFixed(1) + 'px';
      if (m.narrow !== width < 22) {
        m.narrow = width < 22;
        m.el.classList.toggle('narrow', m.narrow);
      }
    });
  }

  /* ---- a figure -------------------------------------------------------------------------- */

  function toolbar(g, f, spec) {
    var bar = el('div', 'wr-bar');
    bar.append(button('\u2212', 'zoom out (\u2212)', function () { g.zoom(2); }),
               button('+', 'zoom in (+)', function () { g.zoom(0.5); }),
               button('\u25c0', 'earlier (\u2190)', function () { g.pan(-0.25); }),
               button('\u25b6', 'later (\u2192)', function () { g.pan(0.25); }),
               button('whole log', 'the whole log (0)', function () { g.reset(); }));
    (spec.presets || []).forEach(function (p) {
      bar.appendChild(button(p.label, 'show ' + p.label, function () {
        g.setRange(p.range[0], p.range[1]);
      }));
    });
    f.readout = el('span', 'wr-range');
    bar.appendChild(f.readout);
    var legend = el('span', 'wr-kinds');
    Object.keys(g.kinds).forEach(function (k) {
      var s = el('span', 'wr-kind' + (g.kinds[k].instant ? ' instant' : ''), k);
      s.style.setProperty('--kind', g.kinds[k].color);
      legend.appendChild(s);
    });
    bar.appendChild(legend);
    return bar;
  }

  function showRange(f) {
    var r = f.group.range(), full = f.group.full;
    f.readout.textContent = r[0].toFixed(3) + ' \u2013 ' + r[1].toFixed(3) + ' s of ' +
      full[0].toFixed(1) + ' \u2013 ' + full[1].toFixed(1) + ' s';
  }

  function keys(g, e) {
    var k = e.key;
    if (k === 'ArrowLeft') { g.pan(-0.25); } else if (k === 'ArrowRight') { g.pan(0.25); }
    else if (k === '+' || k === '=') { g.zoom(0.5); } else if (k === '-') { g.zoom(2); }
    else if (k === '0' || k === 'Home') { g.reset(); } else { return; }
    e.preventDefault();
  }

  function buildChart(g, fig, spec) {
    var box = fig.querySelector('.iplot'), f = {fig: fig, group: g, panels: [], markers: []};
    box.tabIndex = 0;
    box.setAttribute('aria-label', 'interactive figure: drag to zoom, arrow keys to move');
    box.addEventListener('keydown', function (e) { keys(g, e); });
    box.appendChild(toolbar(g, f, spec));
    var width = W.width || Math.max(320, box.clientWidth);
    spec.panels.forEach(function (panel, i) {
      var holder = el('div', 'wr-panel');
      box.appendChild(holder);
      var last = i === spec.panels.length - 1;
      var u = new uPlot(panelOptions(g, panel, last, width), panelData(g, panel), holder);
      if (i > 0) { u.root.classList.add('wr-follow'); }
      bindPanel(g, u);
      if (i === 0 && spec.markers && g.events.length) { addMarkers(g, f, u); }
      f.panels.push(u);
      g.charts.push(u);
    });
    var hint = el('p', 'wr-hint', 'Drag to zoom, double-click for the whole log, Shift + drag ' +
                  'or Shift + wheel to move, Ctrl + wheel to zoom' + (g.events.length ?
                  '; the markers above lead to the events table, and a row of the table back ' +
                  'to its time.' : '.'));
    box.appendChild(hint);
    if (g.doc.note) { box.appendChild(el('p', 'wr-note', g.doc.note)); }
    g.figures.push(f);
  }

  function buildView3d(g, fig) {
    var box = fig.querySelector('.iplot');
    g.view3d = new window.wrenchid3d.View(box, g.doc.view3d, function (id) {
      g.showEvent(id, false);
    }, W.width);
  }

  function linkRows(g) {
    document.querySelectorAll('tr[data-group="' + g.key + '"]').forEach(function (tr) {
      tr.tabIndex = 0;
      tr.title = 'show this event in the figures';
      var go = function () { g.showEvent(+tr.dataset.event, true); };
      tr.addEventListener('click', go);
      tr.addEventListener('keydown', function (e) {
        if (e.key === 'Enter') { e.preventDefault(); go(); }
      });
    });
  }

  function resize() {
    Object.keys(W.groups).forEach(function (k) {
      var g = W.groups[k];
      g.figures.forEach(function (f) {
        var w = Math.max(320, f.fig.querySelector('.iplot').clientWidth);
        f.panels.forEach(function (u) { u.setSize({width: w, height: u.height}); });
        placeMarkers(f);
      });
      if (g.view3d) { g.view3d.width = g.view3d.root.clientWidth; g.view3d.draw(); }
    });
  }

  function init() {
    var first = document.querySelector('figure.live .iplot');
    W.width = first ? Math.max(320, first.clientWidth) : 0;  // one layout, before any chart
    document.querySelectorAll('script.wr-data').forEach(function (s) {
      var t0 = performance.now(), doc = JSON.parse(s.textContent), g = new Group(doc);
      var t1 = performance.now();
      W.timings.data += t1 - t0;
      W.groups[g.key] = g;
      document.querySelectorAll('figure.live[data-group="' + g.key + '"]').forEach(function (fig) {
        var name = fig.dataset.chart;
        if (name === 'view3d' && doc.view3d) {
          buildView3d(g, fig);
        } else if (doc.charts[name]) {
          buildChart(g, fig, doc.charts[name]);
        }
      });
      g.figures.forEach(function (f) { showRange(f); });
      linkRows(g);
      W.timings.charts += performance.now() - t1;
    });
    var timer = null;
    window.addEventListener('resize', function () {
      clearTimeout(timer);
      timer = setTimeout(resize, 150);
    });
    var t2 = performance.now();
    requestAnimationFrame(function () {
      W.timings.frame = performance.now() - t2;
      W.ready = true;
      W.tReady = performance.now();
      document.documentElement.dataset.wrReady = '1';
    });
  }

  try {
    init();
  } catch (err) {
    document.documentElement.classList.remove('js');
    W.error = String(err && err.stack || err);
    console.error('wrenchid: interactive figures failed, showing the static ones: ' + W.error);
  }
})();
