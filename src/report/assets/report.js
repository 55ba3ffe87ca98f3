// stepwise walk report. Plain script, no libraries, no network.
// Geometry (design notes §2): angles from the vertical, x downhill, y up;
// ramp point at distance s: (s cos γ, −s sin γ); hip = toe + l (sin θst, cos θst);
// swing toe = hip − l (sin θsw, cos θsw).
// The SLIP runner's page (model.kind = "slip"): flat ground, x forward, z up;
// the body at (x_m, z_m), the leg drawn from it at leg_angle_rad from the
// vertical (foot ahead > 0) with length leg_length_m; only the drawing of the
// walker, the frame interpolation and the text differ (drawHopper).
(function () {
  'use strict';

  var T0 = performance.now();
  var DATA = JSON.parse(document.getElementById('report-data').textContent);
  var model = DATA.model;
  var SLIP = model.kind === 'slip';
  var PHASES = ['descending flight', 'compression', 'extension', 'ascending flight'];
  var L = SLIP ? model.rest_length_m : model.leg_length_m;
  var B = model.leg_mass_from_hip_m;
  var COS_G = SLIP ? 1 : Math.cos(model.slope_rad);
  var SIN_G = SLIP ? 0 : Math.sin(model.slope_rad);
  var RUN_COLORS = ['#2563eb', '#d97706', '#7c3aed', '#059669', '#db2777', '#0891b2'];
  var KIND_COLORS = { push: '#dc2626', slip: '#0d9488', obstacle: '#9333ea' };
  var FLASH_S = 0.6;
  var BG = '#ffffff';
  var runs = DATA.runs;

  // ---------- helpers ----------
  function el(tag, cls, text) {
    var e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function runColor(i) { return RUN_COLORS[i % RUN_COLORS.length]; }
  function kindColor(kind) { return KIND_COLORS[kind] || '#ea580c'; }
  function fmt(v, digits) {
    if (!isFinite(v)) return String(v);
    if (Math.abs(v) < 1e-12) v = 0; // round-off (e.g. -6.8e-81) reads 0
    var a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(2);
    var out = v.toFixed(digits === undefined ? 2 : digits);
    return /^-0(\.0*)?$/.test(out) ? out.slice(1) : out;
  }
  // LAYOUT-BEGIN (pure; tools/browser-check/layout-test.js runs it in node)
  // Places text boxes {x, y, w, h} (x = centre, y = baseline) so that none
  // overlaps another or a reserved rectangle {x0, y0, x1, y1}: each box keeps
  // its x and moves up (then, if it would leave the top, down) in steps of its
  // height until it is free. Returns the boxes with their new y, in order.
  function layoutLabels(boxes, reserved, top) {
    var placed = [];
    function rect(b, y) { return { x0: b.x - b.w / 2, y0: y - b.h, x1: b.x + b.w / 2, y1: y + 3 }; }
    function hits(r) {
      var all = reserved.concat(placed.map(function (p) { return p.r; }));
      for (var k = 0; k < all.length; k++) {
        var o = all[k];
        if (r.x0 < o.x1 && o.x0 < r.x1 && r.y0 < o.y1 && o.y0 < r.y1) return true;
      }
      return false;
    }
    return boxes.map(function (b) {
      var y = b.y, step = b.h + 4, tries = 0;
      while (hits(rect(b, y)) && tries < 60) {
        y -= step;
        if (y - b.h < (top || 0)) { y = b.y + step * (tries + 1); }
        tries++;
      }
      var out = { x: b.x, y: y, w: b.w, h: b.h, r: rect(b, y) };
      placed.push(out);
      return { x: b.x, y: y, w: b.w, h: b.h };
    });
  }
  // LAYOUT-END
  function ground(s) { return { x: s * COS_G, y: -s * SIN_G }; }
  function setupCanvas(canvas) {
    var dpr = window.devicePixelRatio || 1;
    var w = Math.max(1, canvas.clientWidth), h = Math.max(1, canvas.clientHeight);
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
    }
    var ctx = canvas.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return { ctx: ctx, w: w, h: h };
  }

  // ---------- cost colour scale (green = cheap → yellow → red = expensive) ----------
  var COST_STOPS = [[26, 152, 80], [145, 207, 96], [254, 224, 139], [252, 141, 89], [215, 48, 39]];
  var cMin = Infinity, cMax = -Infinity;
  DATA.terrain.cost.forEach(function (c) { cMin = Math.min(cMin, c); cMax = Math.max(cMax, c); });
  runs.forEach(function (r) {
    r.footholds.forEach(function (f) { cMin = Math.min(cMin, f.cost); cMax = Math.max(cMax, f.cost); });
  });
  if (!isFinite(cMin)) { cMin = 0; cMax = 1; }
  // Costs are >= 0: a round-off minimum (-6.8e-81) or any minimum below 1 %
  // of the maximum starts the scale at 0.
  if (cMin > -1e-9 * (1 + Math.abs(cMax)) && cMin < 0.01 * Math.abs(cMax)) cMin = 0;
  if (cMax - cMin < 1e-12) cMax = cMin + 1;
  function costColor(c, alpha) {
    var u = Math.min(1, Math.max(0, (c - cMin) / (cMax - cMin))) * (COST_STOPS.length - 1);
    var i = Math.min(COST_STOPS.length - 2, Math.floor(u)), f = u - i;
    var a = COST_STOPS[i], b = COST_STOPS[i + 1];
    var rgb = [0, 1, 2].map(function (k) { return Math.round(a[k] + (b[k] - a[k]) * f); });
    return 'rgba(' + rgb.join(',') + ',' + (alpha === undefined ? 1 : alpha) + ')';
  }

  // ---------- time ----------
  var tStart = Infinity, tEnd = -Infinity;
  runs.forEach(function (r) {
    tStart = Math.min(tStart, r.frames[0].t);
    tEnd = Math.max(tEnd, r.frames[r.frames.length - 1].t);
  });
  if (!(tEnd - tStart >= 0.05)) tEnd = tStart + 1; // a (nearly) single-frame walk still gets an axis

  // Frame at time t: linear interpolation within a step, never across an impact.
  function frameAt(run, t) {
    var fr = run.frames, lo = 0, hi = fr.length - 1;
    if (t <= fr[0].t) return fr[0];
    if (t >= fr[hi].t) return fr[hi];
    while (hi - lo > 1) {
      var mid = (lo + hi) >> 1;
      if (fr[mid].t <= t) lo = mid; else hi = mid;
    }
    var a = fr[lo], b = fr[hi];
    if (a.step !== b.step || b.t <= a.t) return a;
    var u = (t - a.t) / (b.t - a.t);
    if (SLIP) return a.phase === b.phase ? lerpSlip(a, b, u, t) : a;
    return {
      t: t, step: a.step,
      stance_toe_s: a.stance_toe_s + u * (b.stance_toe_s - a.stance_toe_s),
      theta_st: a.theta_st + u * (b.theta_st - a.theta_st),
      theta_sw: a.theta_sw + u * (b.theta_sw - a.theta_sw)
    };
  }
  var SLIP_KEYS = ['x_m', 'z_m', 'xdot_m_per_s', 'zdot_m_per_s', 'foot_x_m', 'foot_z_m',
    'leg_angle_rad', 'leg_length_m'];
  function lerpSlip(a, b, u, t) {
    var f = { t: t, step: a.step, phase: a.phase };
    SLIP_KEYS.forEach(function (k) { f[k] = a[k] + u * (b[k] - a[k]); });
    return f;
  }
  // The hopper's pose in the compass gait's terms: hip = body, toe = sw = foot.
  function slipPose(f) {
    var body = { x: f.x_m, y: f.z_m };
    var foot = {
      x: body.x + f.leg_length_m * Math.sin(f.leg_angle_rad),
      y: body.y - f.leg_length_m * Math.cos(f.leg_angle_rad)
    };
    return { toe: foot, hip: body, sw: foot };
  }
  // Foothold n of the hopper is drawn from its touchdown (step n, phase 1) on.
  function landed(fh, f) {
    return SLIP ? fh.step < f.step || (fh.step === f.step && f.phase >= 1) : fh.step <= f.step;
  }
  function pose(f) {
    if (SLIP) return slipPose(f);
    var toe = ground(f.stance_toe_s);
    var hip = { x: toe.x + L * Math.sin(f.theta_st), y: toe.y + L * Math.cos(f.theta_st) };
    var sw = { x: hip.x - L * Math.sin(f.theta_sw), y: hip.y - L * Math.cos(f.theta_sw) };
    return { toe: toe, hip: hip, sw: sw };
  }
  function stepStartTime(run, step) {
    var fr = run.frames;
    for (var i = 0; i < fr.length; i++) if (fr[i].step >= step) return fr[i].t;
    return fr[fr.length - 1].t;
  }

  // Per run: plans sorted by step, the s-range it covers.
  var sLo = Infinity, sHi = -Infinity;
  DATA.terrain.s.forEach(function (s) { sLo = Math.min(sLo, s); sHi = Math.max(sHi, s); });
  runs.forEach(function (r) {
    r._plans = r.plans.slice().sort(function (a, b) { return a.step - b.step; });
    r.frames.forEach(function (f) {
      var p = pose(f);
      [SLIP ? f.x_m : f.stance_toe_s, p.sw.x / COS_G].forEach(function (s) { sLo = Math.min(sLo, s); sHi = Math.max(sHi, s); });
    });
    r.footholds.forEach(function (f) { sLo = Math.min(sLo, f.s); sHi = Math.max(sHi, f.s); });
  });
  function planFor(run, step) {
    var best = null;
    for (var i = 0; i < run._plans.length; i++) if (run._plans[i].step <= step) best = run._plans[i];
    return best;
  }

  // ---------- state ----------
  var state = { t: tStart, playing: false, speed: 1, last: null };

  // ---------- header, controls ----------
  var totalSteps = runs.map(function (r) { return r.frames[r.frames.length - 1].step + 1; });
  var stepsText = runs.length + (runs.length === 1 ? ' run' : ' runs') + ', ' + fmt(tEnd - tStart, 1) +
    ' s, up to ' + Math.max.apply(null, totalSteps) + (Math.max.apply(null, totalSteps) === 1 ? ' step' : ' steps');
  document.getElementById('model-line').textContent = SLIP ?
    'SLIP runner: rest length r0 = ' + fmt(L) + ' m, body mass ' + fmt(model.mass_kg, 1) +
    ' kg, leg stiffness k = ' + fmt(model.stiffness_N_per_m, 0) + ' N/m, flat ground \u00b7 ' + stepsText :
    'compass gait: l = ' + fmt(L) + ' m, slope \u03b3 = ' + fmt(model.slope_rad * 180 / Math.PI) +
    '\u00b0 (' + fmt(model.slope_rad, 4) + ' rad), hip mass ' + fmt(model.hip_mass_kg, 1) +
    ' kg, leg mass ' + fmt(model.leg_mass_kg, 1) + ' kg at b = ' + fmt(B) + ' m from the hip \u00b7 ' +
    runs.length + (runs.length === 1 ? ' run' : ' runs') + ', ' + fmt(tEnd - tStart, 1) + ' s, up to ' +
    Math.max.apply(null, totalSteps) + (Math.max.apply(null, totalSteps) === 1 ? ' step' : ' steps');
  var playBtn = document.getElementById('play');
  var scrub = document.getElementById('scrub');
  var clock = document.getElementById('clock');
  var speedSel = document.getElementById('speed');
  scrub.min = String(tStart);
  scrub.max = String(tEnd);
  scrub.step = String(Math.max(1e-3, (tEnd - tStart) / 5000));

  // ---------- run panels ----------
  var runsBox = document.getElementById('runs');
  var panels = runs.map(function (r, i) {
    var sec = el('section', 'run');
    var head = el('div', 'run-head');
    var sw = el('span', 'swatch');
    sw.style.background = runColor(i);
    head.appendChild(sw);
    head.appendChild(el('h2', null, r.name));
    head.appendChild(el('span', 'outcome ' + (r.fell ? 'fell' : 'ok'), r.outcome));
    var st = el('span', 'run-state mono');
    head.appendChild(st);
    sec.appendChild(head);
    var cv = el('canvas', 'walker');
    cv.setAttribute('data-role', 'walker');
    cv.setAttribute('aria-label', 'walker animation: ' + r.name);
    sec.appendChild(cv);
    runsBox.appendChild(sec);
    return { canvas: cv, stateLabel: st };
  });

  function drawWalker(i) {
    var run = runs[i], panel = panels[i];
    var c = setupCanvas(panel.canvas), ctx = c.ctx, W = c.w, H = c.h;
    var stripH = 30, viewH = H - stripH;
    var f = frameAt(run, state.t), p = pose(f);
    // Camera: follows the hip along the ramp (walker at ~30 % of the width) and
    // is fixed relative to the ground, so the hip's bobbing is visible. The
    // scale leaves room above the hip and for the ground's drop across the view.
    // Vertical budget: margin, hip 1.15 l above the ground at the centre, the
    // ramp's drop to the right edge, metre labels 0.42 l below the ground.
    var top = 34, bottom = 6, tanG = Math.abs(SIN_G / COS_G);
    var scale = Math.max(30, (viewH - top - bottom - 0.5 * W * tanG) / (1.57 * L)); // px per metre
    var camX = p.hip.x + 0.25 * W / scale - 0.6 * L;
    var camY = ground(camX / COS_G).y + (top + 1.15 * L * scale - viewH / 2) / scale;
    function X(x) { return W / 2 + (x - camX) * scale; }
    function Y(y) { return viewH / 2 - (y - camY) * scale; }
    var sViewLo = (camX - W / 2 / scale) / COS_G - 1, sViewHi = (camX + W / 2 / scale) / COS_G + 1;

    ctx.fillStyle = BG;
    ctx.fillRect(0, 0, W, H);
    ctx.save();
    ctx.beginPath();
    ctx.rect(0, 0, W, viewH);
    ctx.clip();
    // sky gradient
    var sky = ctx.createLinearGradient(0, 0, 0, viewH);
    sky.addColorStop(0, '#eef4fb');
    sky.addColorStop(1, '#ffffff');
    ctx.fillStyle = sky;
    ctx.fillRect(0, 0, W, viewH);
    // earth below the ramp
    var g0 = ground(sViewLo), g1 = ground(sViewHi);
    ctx.fillStyle = '#eeeae4';
    ctx.beginPath();
    ctx.moveTo(X(g0.x), Y(g0.y));
    ctx.lineTo(X(g1.x), Y(g1.y));
    ctx.lineTo(X(g1.x), viewH + 10);
    ctx.lineTo(X(g0.x), viewH + 10);
    ctx.closePath();
    ctx.fill();
    // terrain cost: coloured band under the surface and a profile curve below it
    var ts = DATA.terrain.s, tc = DATA.terrain.cost, band = 0.07 * L, depth = 0.22 * L;
    var nx = -SIN_G, ny = -COS_G;                         // unit normal pointing into the ground
    for (var k = 0; k + 1 < ts.length; k++) {
      if (ts[k + 1] < sViewLo || ts[k] > sViewHi) continue;
      var a = ground(ts[k]), b = ground(ts[k + 1]);
      ctx.fillStyle = costColor(0.5 * (tc[k] + tc[k + 1]));
      ctx.beginPath();
      ctx.moveTo(X(a.x) - 0.5, Y(a.y));
      ctx.lineTo(X(b.x) + 0.5, Y(b.y));
      ctx.lineTo(X(b.x + nx * band) + 0.5, Y(b.y + ny * band));
      ctx.lineTo(X(a.x + nx * band) - 0.5, Y(a.y + ny * band));
      ctx.closePath();
      ctx.fill();
    }
    if (ts.length > 1) {
      ctx.strokeStyle = 'rgba(120, 53, 15, 0.55)';
      ctx.lineWidth = 1.2;
      ctx.beginPath();
      var started = false;
      for (k = 0; k < ts.length; k++) {
        if (ts[k] < sViewLo - 1 || ts[k] > sViewHi + 1) continue;
        var d = band + 0.02 * L + depth * (tc[k] - cMin) / (cMax - cMin);
        var q = ground(ts[k]);
        var px = X(q.x + nx * d), py = Y(q.y + ny * d);
        if (started) ctx.lineTo(px, py); else { ctx.moveTo(px, py); started = true; }
      }
      ctx.stroke();
    }
    // ramp surface and metre ticks
    ctx.strokeStyle = '#57534e';
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(X(g0.x), Y(g0.y));
    ctx.lineTo(X(g1.x), Y(g1.y));
    ctx.stroke();
    ctx.fillStyle = '#78716c';
    ctx.font = '11px system-ui, sans-serif';
    ctx.textAlign = 'center';
    for (var m = Math.ceil(sViewLo); m <= sViewHi; m++) {
      var gm = ground(m), off = band + depth + 0.08 * L;
      ctx.fillText(m + ' m', X(gm.x + nx * off), Y(gm.y + ny * off) + 4);
    }
    // landed footholds
    run.footholds.forEach(function (fh) {
      if (!landed(fh, f)) return;
      var q = ground(fh.s);
      ctx.fillStyle = costColor(fh.cost);
      ctx.strokeStyle = '#1f2937';
      ctx.lineWidth = 1.5;
      ctx.beginPath();
      ctx.arc(X(q.x), Y(q.y), 6, 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
    });
    // ghosts: the current replan's predicted footholds
    var plan = planFor(run, f.step);
    if (plan) {
      ctx.save();
      ctx.setLineDash([3, 3]);
      ctx.strokeStyle = runColor(i);
      ctx.lineWidth = 1.6;
      plan.footholds.forEach(function (s, j) {
        var q = ground(s);
        ctx.globalAlpha = Math.max(0.35, 0.95 - 0.06 * j);
        ctx.beginPath();
        ctx.arc(X(q.x), Y(q.y) - 12, 6, 0, 2 * Math.PI);
        ctx.stroke();
        ctx.beginPath();
        ctx.moveTo(X(q.x), Y(q.y) - 6);
        ctx.lineTo(X(q.x), Y(q.y));
        ctx.stroke();
      });
      ctx.restore();
    }
    // the walker
    if (SLIP) drawHopper(ctx, run, i, f, p, X, Y);
    else drawCompassGait();
    function drawCompassGait() {
      function legMass(from, to) {
        var u = B / L;
        return { x: from.x + (to.x - from.x) * u, y: from.y + (to.y - from.y) * u };
      }
      ctx.lineCap = 'round';
      ctx.strokeStyle = runColor(i);
      ctx.lineWidth = 5;
      ctx.beginPath();
      ctx.moveTo(X(p.hip.x), Y(p.hip.y));
      ctx.lineTo(X(p.sw.x), Y(p.sw.y));
      ctx.stroke();
      ctx.strokeStyle = '#1f2937';
      ctx.beginPath();
      ctx.moveTo(X(p.hip.x), Y(p.hip.y));
      ctx.lineTo(X(p.toe.x), Y(p.toe.y));
      ctx.stroke();
      [[legMass(p.hip, p.toe), '#1f2937'], [legMass(p.hip, p.sw), runColor(i)]].forEach(function (mc) {
        ctx.fillStyle = mc[1];
        ctx.beginPath();
        ctx.arc(X(mc[0].x), Y(mc[0].y), 5, 0, 2 * Math.PI);
        ctx.fill();
      });
      ctx.fillStyle = runColor(i);
      ctx.strokeStyle = '#111827';
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.arc(X(p.hip.x), Y(p.hip.y), 10, 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
    }
    // disturbance flashes
    var flashing = 0, labels = [];
    run.disturbances.forEach(function (d) {
      var age = state.t - d.t;
      if (age < 0 || age > FLASH_S) return;
      var alpha = 1 - age / FLASH_S, col = kindColor(d.kind);
      flashing = Math.max(flashing, alpha);
      ctx.save();
      ctx.globalAlpha = alpha;
      ctx.strokeStyle = col;
      ctx.fillStyle = col;
      ctx.lineWidth = 3;
      // An obstacle is drawn where the updated feature lies along the ground
      // (d.s), a slip at the stance toe, anything else at the hip.
      var at = d.kind === 'obstacle' && typeof d.s === 'number' ? ground(d.s)
        : d.kind === 'slip' || d.kind === 'obstacle' ? p.toe : p.hip;
      var dir = d.magnitude < 0 ? -1 : 1, len = 0.45 * L * scale;
      var ax = X(at.x), ay = Y(at.y) - (at === p.hip ? 0 : 8);
      if (d.kind === 'push' || d.kind === 'slip') {
        var x0 = ax - dir * (len + 14), x1 = ax - dir * 14;
        ctx.beginPath();
        ctx.moveTo(x0, ay);
        ctx.lineTo(x1, ay);
        ctx.stroke();
        ctx.beginPath();
        ctx.moveTo(x1 + dir * 4, ay);
        ctx.lineTo(x1 - dir * 8, ay - 7);
        ctx.lineTo(x1 - dir * 8, ay + 7);
        ctx.closePath();
        ctx.fill();
      } else {
        ctx.beginPath();
        ctx.arc(ax, ay, 16 + 20 * age / FLASH_S, 0, 2 * Math.PI);
        ctx.stroke();
      }
      ctx.restore();
      ctx.font = 'bold 13px system-ui, sans-serif';
      var tw = ctx.measureText(d.label).width;
      // keep the label inside the canvas horizontally
      var lx = Math.min(W - 6 - tw / 2, Math.max(6 + tw / 2, ax));
      labels.push({ x: lx, y: ay - 22, w: tw + 6, h: 15, text: d.label, col: col, alpha: alpha });
    });
    // overlay text
    ctx.fillStyle = '#374151';
    ctx.font = '12px system-ui, sans-serif';
    ctx.textAlign = 'left';
    var readout = SLIP ?
      't = ' + fmt(state.t - tStart) + ' s   ' + PHASES[f.phase] + '   z = ' + fmt(f.z_m, 3) +
        ' m   \u1e8b = ' + fmt(f.xdot_m_per_s, 2) + ' m/s   leg ' + fmt(f.leg_length_m, 3) + ' m' :
      't = ' + fmt(state.t - tStart) + ' s   \u03b8st = ' +
      fmt(f.theta_st, 3) + '   \u03b8sw = ' + fmt(f.theta_sw, 3) + ' rad';
    ctx.fillText(readout, 10, 18);
    // disturbance labels: never over each other or the readout
    var reserved = [{ x0: 4, y0: 0, x1: 16 + ctx.measureText(readout).width, y1: 24 }];
    layoutLabels(labels, reserved, 26).forEach(function (b, k) {
      var lb = labels[k];
      ctx.save();
      ctx.globalAlpha = lb.alpha;
      ctx.font = 'bold 13px system-ui, sans-serif';
      ctx.textAlign = 'center';
      ctx.fillStyle = 'rgba(255,255,255,0.85)';
      ctx.fillRect(b.x - b.w / 2, b.y - 12, b.w, 15);
      ctx.fillStyle = lb.col;
      ctx.fillText(lb.text, b.x, b.y);
      ctx.restore();
    });
    // The hopper's outcome (a fall) shows from its last frame on.
    var tLast = run.frames[run.frames.length - 1].t;
    var ended = SLIP ? state.t >= tLast - 1e-9 : state.t > tLast + 1e-9;
    if (ended) {
      ctx.font = 'bold 15px system-ui, sans-serif';
      ctx.fillStyle = run.fell ? '#b91c1c' : '#166534';
      ctx.textAlign = 'right';
      ctx.fillText((run.fell ? 'FELL \u2014 ' : 'done \u2014 ') + run.outcome, W - 12, 20);
    }
    ctx.restore();
    if (flashing > 0) {
      ctx.save();
      ctx.globalAlpha = flashing * 0.8;
      ctx.strokeStyle = '#dc2626';
      ctx.lineWidth = 4;
      ctx.strokeRect(2, 2, W - 4, viewH - 4);
      ctx.restore();
    }
    drawStrip(ctx, run, i, f, p, 0, viewH, W, stripH, sViewLo + 1, sViewHi - 1);
    panel.stateLabel.textContent = 'step ' + f.step + ' \u00b7 ' +
      (SLIP ? 'x = ' + fmt(f.x_m) : 's = ' + fmt(f.stance_toe_s)) + ' m';
  }

  // The hopper: the body's path so far, the spring leg (its coils close up as
  // it compresses in stance; at rest length in flight), the foot, the body.
  function drawHopper(ctx, run, i, f, p, X, Y) {
    var fr = run.frames, body = p.hip, foot = p.toe;
    ctx.save();
    ctx.strokeStyle = 'rgba(55, 65, 81, 0.35)';
    ctx.lineWidth = 1.2;
    ctx.setLineDash([2, 3]);
    ctx.beginPath();
    var started = false;
    for (var k = 0; k < fr.length && fr[k].t <= state.t; k++) {
      if (fr[k].x_m < f.x_m - 6 * L) continue;
      if (started) ctx.lineTo(X(fr[k].x_m), Y(fr[k].z_m));
      else { ctx.moveTo(X(fr[k].x_m), Y(fr[k].z_m)); started = true; }
    }
    if (started) { ctx.lineTo(X(body.x), Y(body.y)); ctx.stroke(); }
    ctx.restore();
    var stance = f.phase === 1 || f.phase === 2;
    var dx = body.x - foot.x, dy = body.y - foot.y, len = Math.sqrt(dx * dx + dy * dy) || 1e-9;
    var ux = dx / len, uy = dy / len, nxp = -uy, nyp = ux;       // along the leg, across it
    var rod = 0.18 * L, coils = 9, half = 0.045 * L;
    function at(d, w) { return { x: foot.x + ux * d + nxp * w, y: foot.y + uy * d + nyp * w }; }
    ctx.lineCap = 'round';
    ctx.lineJoin = 'round';
    ctx.strokeStyle = stance ? '#1f2937' : runColor(i);
    ctx.lineWidth = 3;
    ctx.beginPath();
    var q0 = at(0, 0), q1 = at(rod, 0);
    ctx.moveTo(X(q0.x), Y(q0.y));
    ctx.lineTo(X(q1.x), Y(q1.y));
    var spring = Math.max(0, len - 2 * rod);
    for (var c = 1; c <= 2 * coils; c++) {
      var q = at(rod + spring * (c - 0.5) / (2 * coils), c % 2 ? half : -half);
      ctx.lineTo(X(q.x), Y(q.y));
    }
    var q2 = at(len - rod, 0), q3 = at(len, 0);
    ctx.lineTo(X(q2.x), Y(q2.y));
    ctx.lineTo(X(q3.x), Y(q3.y));
    ctx.stroke();
    ctx.fillStyle = '#1f2937';
    ctx.beginPath();
    ctx.arc(X(foot.x), Y(foot.y), stance ? 4 : 3, 0, 2 * Math.PI);
    ctx.fill();
    var fallen = run.fell && state.t >= fr[fr.length - 1].t - 1e-9;
    ctx.fillStyle = fallen ? '#b91c1c' : runColor(i);
    ctx.strokeStyle = '#111827';
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(X(body.x), Y(body.y), 12, 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
    if (fallen) {
      ctx.strokeStyle = '#b91c1c';
      ctx.lineWidth = 4;
      ctx.beginPath();
      ctx.moveTo(X(body.x) - 18, Y(body.y) - 18); ctx.lineTo(X(body.x) + 18, Y(body.y) + 18);
      ctx.moveTo(X(body.x) + 18, Y(body.y) - 18); ctx.lineTo(X(body.x) - 18, Y(body.y) + 18);
      ctx.stroke();
    }
  }

  // Overview of the whole walk: cost band, footholds, the window shown above.
  function drawStrip(ctx, run, i, f, p, y0, top, W, h, vLo, vHi) {
    var pad = 10, span = Math.max(1e-6, sHi - sLo);
    function S(s) { return pad + (s - sLo) / span * (W - 2 * pad); }
    ctx.fillStyle = '#f3f4f6';
    ctx.fillRect(0, top, W, h);
    var ts = DATA.terrain.s, tc = DATA.terrain.cost, by = top + 9, bh = 8;
    for (var k = 0; k + 1 < ts.length; k++) {
      ctx.fillStyle = costColor(0.5 * (tc[k] + tc[k + 1]));
      ctx.fillRect(S(ts[k]), by, Math.max(1, S(ts[k + 1]) - S(ts[k]) + 0.5), bh);
    }
    ctx.strokeStyle = '#1f2937';
    ctx.lineWidth = 1;
    run.footholds.forEach(function (fh) {
      ctx.globalAlpha = landed(fh, f) ? 1 : 0.25;
      ctx.beginPath();
      ctx.moveTo(S(fh.s), by - 3);
      ctx.lineTo(S(fh.s), by + bh + 3);
      ctx.stroke();
    });
    ctx.globalAlpha = 1;
    ctx.strokeStyle = 'rgba(37, 99, 235, 0.9)';
    ctx.strokeRect(S(vLo), top + 3, Math.max(2, S(vHi) - S(vLo)), h - 6);
    ctx.fillStyle = runColor(i);
    var hx = S(p.hip.x / COS_G);
    ctx.beginPath();
    ctx.moveTo(hx, by - 1);
    ctx.lineTo(hx - 5, top + 1);
    ctx.lineTo(hx + 5, top + 1);
    ctx.closePath();
    ctx.fill();
    ctx.fillStyle = '#6b7280';
    ctx.font = '10px system-ui, sans-serif';
    ctx.textAlign = 'left';
    ctx.fillText(fmt(sLo, 1) + ' m', pad, top + h - 2);
    ctx.textAlign = 'right';
    ctx.fillText(fmt(sHi, 1) + ' m', W - pad, top + h - 2);
  }

  // ---------- timeline ----------
  var timeline = document.getElementById('timeline');
  var TL_PAD = 14, TL_ROW = 16;
  timeline.style.height = (22 + TL_ROW * runs.length) + 'px';
  function tlX(t, W) { return TL_PAD + (t - tStart) / (tEnd - tStart) * (W - 2 * TL_PAD); }
  function drawTimeline() {
    var c = setupCanvas(timeline), ctx = c.ctx, W = c.w, H = c.h;
    ctx.fillStyle = BG;
    ctx.fillRect(0, 0, W, H);
    // seconds axis
    ctx.fillStyle = '#6b7280';
    ctx.strokeStyle = '#d1d5db';
    ctx.font = '10px system-ui, sans-serif';
    ctx.textAlign = 'center';
    var every = niceStep((tEnd - tStart) / 12);
    for (var s = Math.ceil(tStart / every) * every; s <= tEnd + 1e-9; s += every) {
      ctx.fillRect(tlX(s, W), H - 16, 1, 4);
      ctx.fillText(fmt(s, every < 1 ? 1 : 0) + ' s', tlX(s, W), H - 2);
    }
    runs.forEach(function (r, i) {
      var y = 4 + i * TL_ROW, fr = r.frames;
      ctx.fillStyle = runColor(i);
      ctx.globalAlpha = 0.18;
      ctx.fillRect(tlX(fr[0].t, W), y, tlX(fr[fr.length - 1].t, W) - tlX(fr[0].t, W), TL_ROW - 4);
      ctx.globalAlpha = 0.6;
      for (var k = 1; k < fr.length; k++) {
        if (fr[k].step !== fr[k - 1].step) ctx.fillRect(tlX(fr[k].t, W), y, 1, TL_ROW - 4);
      }
      ctx.globalAlpha = 1;
      ctx.fillStyle = '#374151';
      ctx.font = '10px system-ui, sans-serif';
      ctx.textAlign = 'left';
      ctx.fillText(r.name, tlX(fr[0].t, W) + 4, y + TL_ROW - 6);
      if (r.fell) {
        var xe = tlX(fr[fr.length - 1].t, W);
        ctx.strokeStyle = '#b91c1c';
        ctx.lineWidth = 2;
        ctx.beginPath();
        ctx.moveTo(xe - 4, y); ctx.lineTo(xe + 4, y + TL_ROW - 4);
        ctx.moveTo(xe + 4, y); ctx.lineTo(xe - 4, y + TL_ROW - 4);
        ctx.stroke();
      }
      r.disturbances.forEach(function (d) {
        var x = tlX(d.t, W);
        ctx.fillStyle = kindColor(d.kind);
        ctx.beginPath();
        ctx.moveTo(x, y + TL_ROW - 4);
        ctx.lineTo(x - 6, y - 2);
        ctx.lineTo(x + 6, y - 2);
        ctx.closePath();
        ctx.fill();
      });
    });
    var xc = tlX(state.t, W);
    ctx.fillStyle = '#111827';
    ctx.fillRect(xc - 1, 0, 2, H - 15);
  }
  function niceStep(raw) {
    var p = Math.pow(10, Math.floor(Math.log10(Math.max(raw, 1e-9)))), m = raw / p;
    return (m <= 1 ? 1 : m <= 2 ? 2 : m <= 5 ? 5 : 10) * p;
  }
  function seekFromTimeline(ev) {
    var rect = timeline.getBoundingClientRect();
    var u = (ev.clientX - rect.left - TL_PAD) / Math.max(1, rect.width - 2 * TL_PAD);
    seek(tStart + Math.min(1, Math.max(0, u)) * (tEnd - tStart));
  }
  var dragging = false;
  timeline.addEventListener('mousedown', function (ev) { dragging = true; seekFromTimeline(ev); });
  window.addEventListener('mousemove', function (ev) { if (dragging) seekFromTimeline(ev); });
  window.addEventListener('mouseup', function () { dragging = false; });

  // event list (click to jump just before the disturbance)
  var events = document.getElementById('events');
  runs.forEach(function (r, i) {
    r.disturbances.forEach(function (d) {
      var li = el('li'), b = el('button', null, '\u25bc ' + fmt(d.t) + ' s \u00b7 ' +
        (runs.length > 1 ? r.name + ': ' : '') + (d.label || d.kind) + ' (step ' + d.step + ')');
      b.style.borderColor = kindColor(d.kind);
      b.type = 'button';
      b.addEventListener('click', function () { seek(Math.max(tStart, d.t - 0.3)); });
      li.appendChild(b);
      events.appendChild(li);
    });
  });

  // ---------- per-step plots ----------
  var plotsBox = document.getElementById('plots');
  var plotNames = [];
  runs.forEach(function (r) {
    r.series.forEach(function (s) { if (plotNames.indexOf(s.name) < 0) plotNames.push(s.name); });
  });
  var plots = plotNames.map(function (name) {
    var members = [];
    runs.forEach(function (r, i) {
      r.series.forEach(function (s) { if (s.name === name) members.push({ run: i, s: s }); });
    });
    var box = el('div', 'plot');
    var unit = members[0].s.unit;
    box.appendChild(el('h3', null, name + (unit ? ' [' + unit + ']' : '')));
    var cv = el('canvas');
    cv.setAttribute('data-role', 'plot');
    box.appendChild(cv);
    plotsBox.appendChild(box);
    return { name: name, members: members, canvas: cv };
  });
  if (plots.length === 0) document.getElementById('plots-box').style.display = 'none';

  function drawPlot(pl, steps) {
    var c = setupCanvas(pl.canvas), ctx = c.ctx, W = c.w, H = c.h;
    var left = 54, right = 10, top = 8, bottom = 24;
    ctx.fillStyle = BG;
    ctx.fillRect(0, 0, W, H);
    var x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    pl.members.forEach(function (m) {
      m.s.x.forEach(function (v) { x0 = Math.min(x0, v); x1 = Math.max(x1, v); });
      m.s.y.forEach(function (v) { y0 = Math.min(y0, v); y1 = Math.max(y1, v); });
      if (typeof m.s.reference === 'number') { y0 = Math.min(y0, m.s.reference); y1 = Math.max(y1, m.s.reference); }
    });
    if (!isFinite(x0)) { x0 = 0; x1 = 1; y0 = 0; y1 = 1; }
    if (x1 - x0 < 1e-12) { x0 -= 0.5; x1 += 0.5; }
    if (y1 - y0 < 1e-12) { y0 -= 0.5; y1 += 0.5; }
    var ypad = 0.06 * (y1 - y0);
    y0 -= ypad; y1 += ypad;
    function PX(x) { return left + (x - x0) / (x1 - x0) * (W - left - right); }
    function PY(y) { return top + (y1 - y) / (y1 - y0) * (H - top - bottom); }
    // grid + ticks
    ctx.font = '10px system-ui, sans-serif';
    ctx.strokeStyle = '#eef0f3';
    ctx.fillStyle = '#6b7280';
    ctx.lineWidth = 1;
    var ys = niceStep((y1 - y0) / 5);
    ctx.textAlign = 'right';
    for (var y = Math.ceil(y0 / ys) * ys; y <= y1; y += ys) {
      ctx.beginPath(); ctx.moveTo(left, PY(y)); ctx.lineTo(W - right, PY(y)); ctx.stroke();
      ctx.fillText(fmt(Math.abs(y) < ys * 1e-6 ? 0 : y, ys < 0.01 ? 3 : ys < 1 ? 2 : 0), left - 5, PY(y) + 3);
    }
    var xs = Math.max(1, niceStep((x1 - x0) / 8));
    ctx.textAlign = 'center';
    for (var x = Math.ceil(x0 / xs) * xs; x <= x1; x += xs) {
      ctx.beginPath(); ctx.moveTo(PX(x), top); ctx.lineTo(PX(x), H - bottom); ctx.stroke();
      ctx.fillText(fmt(x, 0), PX(x), H - bottom + 12);
    }
    ctx.fillText('step', W - right - 12, H - 2);
    ctx.strokeStyle = '#9ca3af';
    ctx.strokeRect(left, top, W - left - right, H - top - bottom);
    // references (the SLIP's gait values): dashed grey lines
    pl.members.forEach(function (m) {
      if (typeof m.s.reference !== 'number') return;
      ctx.save();
      ctx.setLineDash([6, 4]);
      ctx.strokeStyle = '#6b7280';
      ctx.lineWidth = 1.2;
      ctx.beginPath();
      ctx.moveTo(left, PY(m.s.reference));
      ctx.lineTo(W - right, PY(m.s.reference));
      ctx.stroke();
      ctx.fillStyle = '#6b7280';
      ctx.textAlign = 'right';
      ctx.fillText('reference ' + fmt(m.s.reference, 3), W - right - 4, PY(m.s.reference) - 4);
      ctx.restore();
    });
    // lines
    pl.members.forEach(function (m) {
      var col = runColor(m.run), sx = m.s.x, sy = m.s.y;
      ctx.strokeStyle = col;
      ctx.fillStyle = col;
      ctx.lineWidth = 1.8;
      ctx.beginPath();
      for (var k = 0; k < sx.length; k++) {
        if (k === 0) ctx.moveTo(PX(sx[k]), PY(sy[k])); else ctx.lineTo(PX(sx[k]), PY(sy[k]));
      }
      ctx.stroke();
      for (k = 0; k < sx.length; k++) {
        ctx.beginPath();
        ctx.arc(PX(sx[k]), PY(sy[k]), 2.2, 0, 2 * Math.PI);
        ctx.fill();
      }
      // cursor: the run's current step
      var cur = steps[m.run];
      ctx.save();
      ctx.setLineDash([4, 3]);
      ctx.globalAlpha = 0.7;
      ctx.beginPath();
      ctx.moveTo(PX(cur), top);
      ctx.lineTo(PX(cur), H - bottom);
      ctx.lineWidth = 1;
      if (cur >= x0 && cur <= x1) ctx.stroke();
      ctx.restore();
      for (k = 0; k < sx.length; k++) {
        if (sx[k] === cur) {
          ctx.beginPath();
          ctx.arc(PX(sx[k]), PY(sy[k]), 5, 0, 2 * Math.PI);
          ctx.fill();
        }
      }
    });
    // legend
    if (pl.members.length > 1) {
      ctx.textAlign = 'left';
      ctx.font = '11px system-ui, sans-serif';
      var lx = left + 8;
      pl.members.forEach(function (m) {
        var label = runs[m.run].name;
        ctx.fillStyle = runColor(m.run);
        ctx.fillRect(lx, top + 6, 10, 3);
        ctx.fillStyle = '#374151';
        ctx.fillText(label, lx + 14, top + 11);
        lx += 24 + ctx.measureText(label).width;
      });
    }
  }

  // ---------- summary table ----------
  (function buildSummary() {
    var table = document.getElementById('summary');
    var keys = [];
    runs.forEach(function (r) {
      r.summary.forEach(function (row) { if (keys.indexOf(row[0]) < 0) keys.push(row[0]); });
    });
    var head = el('tr');
    head.appendChild(el('th', null, ''));
    runs.forEach(function (r, i) {
      var th = el('th');
      var sw = el('span', 'swatch');
      sw.style.background = runColor(i);
      sw.style.marginRight = '6px';
      th.appendChild(sw);
      th.appendChild(document.createTextNode(r.name));
      head.appendChild(th);
    });
    table.appendChild(head);
    var outcome = el('tr');
    outcome.appendChild(el('td', null, 'outcome'));
    runs.forEach(function (r) { outcome.appendChild(el('td', null, r.outcome)); });
    table.appendChild(outcome);
    keys.forEach(function (key) {
      var tr = el('tr');
      tr.appendChild(el('td', null, key));
      runs.forEach(function (r) {
        var v = '\u2014';
        r.summary.forEach(function (row) { if (row[0] === key) v = row[1]; });
        tr.appendChild(el('td', 'num', v));
      });
      table.appendChild(tr);
    });
  })();

  // cost colour bar in the legend
  (function drawCostBar() {
    var cv = document.getElementById('costbar'), ctx = cv.getContext('2d');
    for (var x = 0; x < cv.width; x++) {
      ctx.fillStyle = costColor(cMin + (cMax - cMin) * x / (cv.width - 1));
      ctx.fillRect(x, 0, 1, cv.height);
    }
    document.getElementById('cost-min').textContent = fmt(cMin);
    document.getElementById('cost-max').textContent = fmt(cMax);
  })();

  // ---------- drawing, playback ----------
  var lastSteps = null;
  function draw() {
    for (var i = 0; i < runs.length; i++) drawWalker(i);
    drawTimeline();
    var steps = runs.map(function (r) { return frameAt(r, state.t).step; });
    var key = steps.join(',') + '|' + (plotsBox.clientWidth || 0);
    if (key !== lastSteps) {
      plots.forEach(function (pl) { drawPlot(pl, steps); });
      lastSteps = key;
    }
    scrub.value = String(state.t);
    clock.textContent = 't = ' + fmt(state.t - tStart) + ' / ' + fmt(tEnd - tStart) + ' s';
    playBtn.innerHTML = state.playing ? '&#10074;&#10074; Pause' : '&#9654; Play';
  }
  function seek(t) {
    state.t = Math.min(tEnd, Math.max(tStart, t));
    draw();
  }
  function tick(ts) {
    if (!state.playing) return;
    if (state.last !== null) state.t += (ts - state.last) / 1000 * state.speed;
    state.last = ts;
    if (state.t >= tEnd) { state.t = tEnd; state.playing = false; }
    draw();
    if (state.playing) requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    if (on && state.t >= tEnd) state.t = tStart;
    state.playing = on;
    state.last = null;
    draw();
    if (on) requestAnimationFrame(tick);
  }
  playBtn.addEventListener('click', function () { setPlaying(!state.playing); });
  scrub.addEventListener('input', function () {
    // The slider snaps to its step, short of tEnd: the hopper's last frame (a
    // fall) is reached by the slider's last position.
    var v = parseFloat(scrub.value);
    seek(SLIP && v > tEnd - parseFloat(scrub.step) ? tEnd : v);
  });
  speedSel.addEventListener('change', function () { state.speed = parseFloat(speedSel.value) || 1; });
  window.addEventListener('keydown', function (ev) {
    if (ev.target && (ev.target.tagName === 'SELECT' || ev.target.tagName === 'INPUT')) {
      if (ev.key !== ' ') return;
    }
    if (ev.key === ' ') { ev.preventDefault(); setPlaying(!state.playing); }
    else if (ev.key === 'ArrowRight' || ev.key === 'ArrowLeft') {
      ev.preventDefault();
      var dir = ev.key === 'ArrowRight' ? 1 : -1;
      if (ev.shiftKey) {
        // jump to the start of the next / previous step of the first run
        var cur = frameAt(runs[0], state.t).step;
        seek(stepStartTime(runs[0], Math.max(0, cur + dir)) + (dir < 0 && cur === 0 ? 0 : 1e-9));
      } else {
        seek(state.t + 0.1 * dir);
      }
    }
  });
  window.addEventListener('resize', function () { lastSteps = null; draw(); });

  draw();
  document.body.setAttribute('data-ready', '1');
  window.__stepwiseReport = { readyMs: performance.now(), scriptMs: performance.now() - T0, tStart: tStart, tEnd: tEnd, runs: runs.length };
})();
