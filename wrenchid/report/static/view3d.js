/* wrenchid report: the 3D view of a contact, drawn on a 2D canvas.
 *
 * A few dozen primitives (the hull's faces, the rotor discs, the body axes, the contact points,
 * one force arrow and one contact plane) need no 3D library: they are projected orthographically
 * and painted far to near. Everything is in the body frame FRD (x forward, y right, z down),
 * shown with up = -z.
 *
 * Camera: azimuth az and elevation el (radians). The camera sits in the direction
 * c = (cos el sin az, -cos el cos az, sin el) of the display frame (X = y right, Y = x forward,
 * Z = -z up); the screen's right is r = (cos az, sin az, 0) and its up u = c x r. So el = 90 deg
 * is the top view of the static figure (y right, x forward up), az = 90 deg, el = 0 its side
 * view from the right (x forward to the right, up = -z up).
 */
(function () {
  'use strict';

  function toDisplay(p) { return [p[1], p[0], -p[2]]; }

  function basis(az, el) {
    var ca = Math.cos(az), sa = Math.sin(az), ce = Math.cos(el), se = Math.sin(el);
    var c = [ce * sa, -ce * ca, se], r = [ca, sa, 0];
    var u = [c[1] * r[2] - c[2] * r[1], c[2] * r[0] - c[0] * r[2], c[0] * r[1] - c[1] * r[0]];
    return {r: r, u: u, c: c};
  }

  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

  /* [screen right, screen up, depth toward the camera] of the body-frame point p. */
  function project(az, el, p) {
    var b = basis(az, el), d = toDisplay(p);
    return [dot(d, b.r), dot(d, b.u), dot(d, b.c)];
  }

  function add(a, b, k) { return [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]]; }

  function unit(a) {
    var n = Math.sqrt(dot(a, a));
    return n > 0 ? [a[0] / n, a[1] / n, a[2] / n] : a;
  }

  function cross(a, b) {
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  }

  /* Two unit vectors spanning the plane normal to n. */
  function planeAxes(n) {
    var a = Math.abs(n[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
    var e1 = unit(cross(a, n));
    return [e1, cross(n, e1)];
  }

  var VIEWS = {
    '3D': [2.36, 0.52], top: [0, Math.PI / 2], side: [Math.PI / 2, 0], front: [Math.PI, 0]
  };

  /* The view of data in root, width px wide (given, so that building it forces no layout);
   * onSelect(id) is called when the reader picks an event here. */
  function View(root, data, onSelect, width) {
    this.root = root;
    this.width = width || 0;
    this.data = data;
    this.onSelect = onSelect;
    this.az = VIEWS['3D'][0];
    this.el = VIEWS['3D'][1];
    this.zoom = 1;
    this.selected = data.events.length ? data.events[0].id : null;
    this.build();
    this.draw();
  }

  View.prototype.build = function () {
    var self = this, bar = document.createElement('div');
    bar.className = 'wr-bar';
    var evs = document.createElement('span');
    evs.className = 'wr-evs';
    this.data.events.forEach(function (e) {
      var b = button('#' + e.id, e.kind + ' at ' + e.t0.toFixed(3) + ' s', function () {
        self.select(e.id, true);
      });
      b.dataset.event = e.id;
      b.style.borderColor = e.color;
      evs.appendChild(b);
    });
    bar.appendChild(evs);
    Object.keys(VIEWS).forEach(function (name) {
      bar.appendChild(button(name, name + ' view', function () { self.setView(name); }));
    });
    bar.appendChild(button('+', 'zoom in', function () { self.setZoom(self.zoom * 1.25); }));
    bar.appendChild(button('\u2212', 'zoom out', function () { self.setZoom(self.zoom / 1.25); }));
    this.canvas = document.createElement('canvas');
    this.canvas.className = 'wr-3d';
    this.canvas.setAttribute('role', 'img');
    this.canvas.setAttribute('aria-label', 'hull, contact point, force and contact plane');
    this.info = document.createElement('p');
    this.info.className = 'wr-note';
    var hint = document.createElement('p');
    hint.className = 'wr-hint';
    hint.textContent = 'Drag to turn, Ctrl + wheel to zoom; body frame FRD (x forward, ' +
      'y right, z down), shown with up = \u2212z. Arrow: the contact force, ending at the ' +
      'contact point; blue square: the contact plane; dashed: the line of action (42).';
    this.root.append(bar, this.canvas, this.info, hint);
    this.bindPointer();
  };

  function button(text, title, onClick) {
    var b = document.createElement('button');
    b.type = 'button';
    b.textContent = text;
    b.title = title;
    b.setAttribute('aria-label', title);
    b.addEventListener('click', onClick);
    return b;
  }

  View.prototype.bindPointer = function () {
    var self = this, last = null, c = this.canvas;
    c.addEventListener('pointerdown', function (e) {
      last = [e.clientX, e.clientY];
      if (c.setPointerCapture) { c.setPointerCapture(e.pointerId); }
    });
    c.addEventListener('pointermove', function (e) {
      if (!last) { return; }
      self.az -= (e.clientX - last[0]) * 0.01;
      self.el = Math.max(-1.55, Math.min(1.55, self.el + (e.clientY - last[1]) * 0.01));
      last = [e.clientX, e.clientY];
      self.draw();
    });
    c.addEventListener('pointerup', function () { last = null; });
    c.addEventListener('wheel', function (e) {
      if (!(e.ctrlKey || e.metaKey)) { return; }
      e.preventDefault();
      self.setZoom(self.zoom * (e.deltaY < 0 ? 1.15 : 1 / 1.15));
    }, {passive: false});
  };

  View.prototype.setView = function (name) {
    this.az = VIEWS[name][0];
    this.el = VIEWS[name][1];
    this.draw();
  };

  View.prototype.setZoom = function (z) {
    this.zoom = Math.max(0.3, Math.min(8, z));
    this.draw();
  };

  View.prototype.select = function (id, notify) {
    var known = this.data.events.some(function (e) { return e.id === id; });
    if (!known) { return false; }
    this.selected = id;
    this.draw();
    if (notify && this.onSelect) { this.onSelect(id); }
    return true;
  };

  View.prototype.event = function () {
    var id = this.selected;
    return this.data.events.filter(function (e) { return e.id === id; })[0] || null;
  };

  /* The display list: {depth, draw(ctx, P)} items, P mapping a body point to canvas pixels. */
  View.prototype.items = function () {
    var d = this.data, out = [], self = this;
    d.faces.forEach(function (f) { out.push(polygon(f.v, null, '#57606a', f.n)); });
    d.rotors.forEach(function (r) { if (r.r > 0) { out.push(disc(r.p, r.r)); } });
    [[[1, 0, 0], '#d62728', 'x'], [[0, 1, 0], '#2ca02c', 'y'], [[0, 0, 1], '#1f77b4', 'z']]
      .forEach(function (a) {
        out.push(segment([0, 0, 0], add([0, 0, 0], a[0], 0.5 * d.span), a[1], [], a[2]));
      });
    d.events.forEach(function (e) {
      if (e.id !== self.selected) { out.push(dotItem(e.point, 3, e.color)); }
    });
    var e = this.event();
    if (e) { out = out.concat(selectedItems(e, d.span)); }
    return out;
  };

  function selectedItems(e, span) {
    var out = [dotItem(e.point, 6, e.color)];
    if (e.truth) { out.push(crossItem(e.truth)); }
    if (!e.direction) { return out; }
    var n = unit(e.direction), ax = planeAxes(n), h = 0.45 * span, k = 4;
    for (var i = 0; i < k; i++) {
      for (var j = 0; j < k; j++) {
        var a = -h + 2 * h * i / k, b = -h + 2 * h * (i + 1) / k;
        var c = -h + 2 * h * j / k, dd = -h + 2 * h * (j + 1) / k;
        var q = [[a, c], [b, c], [b, dd], [a, dd]].map(function (s) {
          return add(add(e.point, ax[0], s[0]), ax[1], s[1]);
        });
        out.push(polygon(q, 'rgba(11,92,173,0.16)', null, null));
      }
    }
    out.push(segment(add(e.point, n, -1.2 * span), add(e.point, n, 1.2 * span), '#57606a',
                     [4, 4], null));
    out.push(arrow(add(e.point, n, -0.7 * span), e.point, e.color));
    return out;
  }

  function depthOf(pts, P) {
    var s = 0;
    pts.forEach(function (p) { s += P(p)[2]; });
    return s / pts.length;
  }

  /* A closed path through the projected points. */
  function path(ctx, pts, P) {
    ctx.beginPath();
    pts.forEach(function (p, i) {
      var q = P(p);
      if (i) { ctx.lineTo(q[0], q[1]); } else { ctx.moveTo(q[0], q[1]); }
    });
    ctx.closePath();
  }

  function polygon(pts, fill, stroke, normal) {
    return {pts: pts, draw: function (ctx, P, view) {
      path(ctx, pts, P);
      if (normal) {
        var lit = 0.10 + 0.25 * Math.abs(dot(toDisplay(normal), basis(view.az, view.el).c));
        ctx.fillStyle = 'rgba(120,132,145,' + lit.toFixed(3) + ')';
      } else {
        ctx.fillStyle = fill;
      }
      ctx.fill();
      if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = 1; ctx.stroke(); }
    }};
  }

  function disc(p, r) {
    var pts = [];
    for (var i = 0; i < 36; i++) {
      var a = 2 * Math.PI * i / 36;
      pts.push([p[0] + r * Math.cos(a), p[1] + r * Math.sin(a), p[2]]);
    }
    return {pts: pts, draw: function (ctx, P) {
      path(ctx, pts, P);
      ctx.setLineDash([3, 3]);
      ctx.strokeStyle = '#8c959f';
      ctx.stroke();
      ctx.setLineDash([]);
    }};
  }

  function segment(a, b, color, dash, label) {
    return {pts: [a, b], draw: function (ctx, P) {
      var s = P(a), t = P(b);
      ctx.beginPath();
      ctx.moveTo(s[0], s[1]);
      ctx.lineTo(t[0], t[1]);
      ctx.setLineDash(dash);
      ctx.strokeStyle = color;
      ctx.lineWidth = 1.5;
      ctx.stroke();
      ctx.setLineDash([]);
      if (label) {
        ctx.fillStyle = color;
        ctx.font = '12px sans-serif';
        ctx.fillText(label, t[0] + 3, t[1] - 3);
      }
    }};
  }

  function arrow(a, b, color) {
    return {pts: [a, b], draw: function (ctx, P) {
      var s = P(a), t = P(b), dx = t[0] - s[0], dy = t[1] - s[1], L = Math.hypot(dx, dy) || 1;
      var ux = dx / L, uy = dy / L, h = Math.min(12, 0.3 * L);
      ctx.strokeStyle = color;
      ctx.fillStyle = color;
      ctx.lineWidth = 2.5;
      ctx.beginPath();
      ctx.moveTo(s[0], s[1]);
      ctx.lineTo(t[0] - ux * h, t[1] - uy * h);
      ctx.stroke();
      ctx.beginPath();
      ctx.moveTo(t[0], t[1]);
      ctx.lineTo(t[0] - ux * h - uy * h * 0.45, t[1] - uy * h + ux * h * 0.45);
      ctx.lineTo(t[0] - ux * h + uy * h * 0.45, t[1] - uy * h - ux * h * 0.45);
      ctx.closePath();
      ctx.fill();
    }};
  }

  function dotItem(p, r, color) {
    return {pts: [p], draw: function (ctx, P) {
      var s = P(p);
      ctx.beginPath();
      ctx.arc(s[0], s[1], r, 0, 2 * Math.PI);
      ctx.fillStyle = color;
      ctx.fill();
      ctx.strokeStyle = '#000';
      ctx.lineWidth = 0.8;
      ctx.stroke();
    }};
  }

  function crossItem(p) {
    return {pts: [p], draw: function (ctx, P) {
      var s = P(p);
      ctx.strokeStyle = '#000';
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.moveTo(s[0] - 5, s[1] - 5); ctx.lineTo(s[0] + 5, s[1] + 5);
      ctx.moveTo(s[0] + 5, s[1] - 5); ctx.lineTo(s[0] - 5, s[1] + 5);
      ctx.stroke();
    }};
  }

  View.prototype.draw = function () {
    var c = this.canvas, dpr = window.devicePixelRatio || 1;
    var w = Math.max(200, this.width || this.root.clientWidth);
    var h = Math.round(Math.min(460, 0.62 * w));
    c.style.width = w + 'px';
    c.style.height = h + 'px';
    c.width = Math.round(w * dpr);
    c.height = Math.round(h * dpr);
    var ctx = c.getContext('2d'), self = this;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    var s = this.zoom * Math.min(w, h) / (2.8 * this.data.span);
    var P = function (p) {
      var q = project(self.az, self.el, p);
      return [w / 2 + s * q[0], h / 2 - s * q[1], q[2]];
    };
    var items = this.items();
    items.forEach(function (it) { it.depth = depthOf(it.pts, P); });
    items.sort(function (a, b) { return a.depth - b.depth; });
    items.forEach(function (it) { it.draw(ctx, P, self); });
    this.describe();
    this.root.querySelectorAll('.wr-evs button').forEach(function (b) {
      b.classList.toggle('on', +b.dataset.event === self.selected);
    });
  };

  function vec(v, digits) {
    return '(' + v.map(function (x) { return x.toFixed(digits); }).join(', ') + ')';
  }

  View.prototype.describe = function () {
    var e = this.event();
    if (!e) { this.info.textContent = ''; return; }
    var text = '#' + e.id + ' ' + e.kind + ' at ' + e.t0.toFixed(3) + ' s: contact point r_c = ' +
      vec(e.point, 3) + ' m';
    if (e.direction) {
      text += ', force direction ' + vec(e.direction, 3) +
        (e.source === 'isolation' ? ' (isolation, run.json)' : ' (largest force of the event)');
    } else {
      text += ', no force direction recorded';
    }
    if (e.peak !== null) { text += ', peak \u2016f\u0302_e\u2016 ' + e.peak.toPrecision(4) + ' N'; }
    if (e.truth) { text += '; true contact point ' + vec(e.truth, 3) + ' m (cross)'; }
    this.info.textContent = text + '.';
  };

  window.wrenchid3d = {View: View, project: project, VIEWS: VIEWS};
})();
