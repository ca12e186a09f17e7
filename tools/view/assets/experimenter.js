// hsc-view, the experimenter's view: a top-down map (road, both agents' paths, obstacles,
// the vehicle and its trail), strip charts of the last 10 s (authority share, differential
// torque d, θ_S/θ_H/θ_A, τ_V), the daemon's state, faults, loop timing and drops, the trial
// (participant, condition, id) and the events; an E-stop button (and the Space key) that
// POSTs /api/estop, which publishes HSC_ESTOP. Nothing else here writes anything.
'use strict';

(async () => {
  const ds = document.body.dataset;
  ds.frames = '0';
  const $ = (id) => document.getElementById(id);
  const scene = await HSC.scene();
  const WINDOW_US = 10e6;
  const TRAIL_US = 30e6;

  // --- E-stop -------------------------------------------------------------------------
  const fromHash = new URLSearchParams(location.hash.slice(1)).get('token');
  if (fromHash) {
    sessionStorage.setItem('hsc-view-token', fromHash);
    history.replaceState(null, '', location.pathname + location.search);
  }
  let tokenRequired = false;
  const tokenInput = $('token');
  const token = () => tokenInput.value || sessionStorage.getItem('hsc-view-token') || '';
  const msg = $('estop-msg');
  async function estop() {
    msg.textContent = 'sending E-stop…';
    const headers = { 'Content-Type': 'application/json' };
    if (token()) headers.Authorization = `Bearer ${token()}`;
    try {
      const r = await fetch('/api/estop', { method: 'POST', headers, body: JSON.stringify({ reason: 'experimenter pressed E-stop in hsc-view' }) });
      const body = await r.json().catch(() => ({}));
      if (r.ok) { msg.textContent = `E-stop sent (seq ${body.seq})`; ds.estop = 'sent'; }
      else { msg.textContent = `E-stop refused (${r.status}): ${body.error || ''}`; ds.estop = `refused ${r.status}`; tokenInput.hidden = false; }
    } catch (e) {
      msg.textContent = `E-stop failed: ${e}`; ds.estop = 'failed';
    }
  }
  $('estop').addEventListener('click', estop);
  window.addEventListener('keydown', (e) => {
    if (e.code === 'Space' && e.target !== tokenInput) { e.preventDefault(); estop(); }
  });

  // --- state ------------------------------------------------------------------------
  let vehicle = null, wheel = null, authority = null, status = null, trial = null;
  const trail = [];
  let chart = [];
  const events = [];
  let dirty = true;
  const link = HSC.connect('experimenter', (h) => {
    tokenRequired = !!h.token_required;
    tokenInput.hidden = !(tokenRequired && !token());
    chart = [];
  }, (m) => {
    // `hscMap.hold` (set by the browser tests only) keeps the map on the vehicle state it has,
    // so a screenshot and the page's numbers describe the same frame on a loaded machine.
    if (m.v && !window.hscMap?.hold) {
      vehicle = m.v;
      const last = trail[trail.length - 1];
      if (last && vehicle.u < last.u) trail.length = 0;
      trail.push({ u: vehicle.u, x: vehicle.x, y: vehicle.y });
      while (trail.length && trail[0].u < vehicle.u - TRAIL_US) trail.shift();
    }
    if (m.w) wheel = m.w;
    if (m.a) authority = m.a;
    if (m.st) status = m.st;
    if (m.tr) trial = m.tr;
    if (m.ev) { for (const e of m.ev) events.push(e); if (events.length > 200) events.splice(0, events.length - 200); }
    if (m.c) {
      for (const c of m.c) {
        if (chart.length && c.u < chart[chart.length - 1].u) chart = [];
        chart.push(c);
      }
      const newest = chart.length ? chart[chart.length - 1].u : 0;
      let drop = 0;
      while (drop < chart.length && chart[drop].u < newest - WINDOW_US - 1e6) drop++;
      if (drop) chart.splice(0, drop);
    }
    dirty = true;
  });
  const stats = new HSC.FrameStats(link);
  setInterval(() => { $('ws').textContent = `ws ${link.state()} · ${stats.last.fps.toFixed(0)} fps · age p50 ${fmt(stats.last.age_p50_ms, 1)} ms`; }, 500);

  // --- map ----------------------------------------------------------------------------
  const map = $('map');
  const mg = map.getContext('2d');
  let follow = false;
  $('follow').addEventListener('click', () => { follow = !follow; $('follow').textContent = follow ? 'whole track' : 'follow vehicle'; });
  const b = scene.bounds;
  let view = { cx: 0, cy: 0, k: 1, W: 1, H: 1, dpr: 1 };
  /** World (m) → canvas CSS pixels. */
  const toCss = (x, y) => [view.W / 2 + (x - view.cx) * view.k, view.H / 2 - (y - view.cy) * view.k];
  window.hscMap = { worldToCss: toCss, hold: false };

  function fit() {
    const dpr = window.devicePixelRatio || 1;
    const r = map.getBoundingClientRect();
    const W = Math.max(1, r.width), H = Math.max(1, r.height);
    if (map.width !== Math.round(W * dpr) || map.height !== Math.round(H * dpr)) {
      map.width = Math.round(W * dpr);
      map.height = Math.round(H * dpr);
    }
    let cx = (b.x_min + b.x_max) / 2, cy = (b.y_min + b.y_max) / 2;
    let k = 0.92 * Math.min(W / Math.max(1, b.x_max - b.x_min), H / Math.max(1, b.y_max - b.y_min));
    if (follow && vehicle) { cx = vehicle.x; cy = vehicle.y; k = Math.min(W, H) / 160; }
    view = { cx, cy, k, W, H, dpr };
  }

  function polyline(g, xs, ys, closed) {
    g.beginPath();
    for (let i = 0; i < xs.length; i++) {
      const [px, py] = toCss(xs[i], ys[i]);
      if (i) g.lineTo(px, py); else g.moveTo(px, py);
    }
    if (closed) g.closePath();
  }

  function drawMap() {
    fit();
    const g = mg;
    g.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
    g.fillStyle = '#0b0f14';
    g.fillRect(0, 0, view.W, view.H);
    g.lineJoin = 'round';
    g.lineCap = 'round';
    const roadW = scene.lanes.count * scene.lanes.width_m;
    polyline(g, scene.x, scene.y, scene.closed);
    g.strokeStyle = '#3a3d42';
    g.lineWidth = Math.max(3, roadW * view.k);
    g.stroke();
    if (scene.lanes.width_m * view.k > 6) {
      // Lane boundaries.
      for (let k = 0; k <= scene.lanes.count; k++) {
        const lat = -roadW / 2 + k * scene.lanes.width_m;
        const xs = scene.x.map((x, i) => x - lat * Math.sin(scene.h[i]));
        const ys = scene.y.map((y, i) => y + lat * Math.cos(scene.h[i]));
        polyline(g, xs, ys, scene.closed);
        g.strokeStyle = '#9ca3af';
        g.lineWidth = 1;
        g.setLineDash(k === 0 || k === scene.lanes.count ? [] : [6, 10]);
        g.stroke();
      }
      g.setLineDash([]);
    }
    for (const [p, colour] of [[scene.automation, '#f59e0b'], [scene.human, '#60a5fa']]) {
      polyline(g, p.x, p.y, scene.closed);
      g.strokeStyle = colour;
      g.lineWidth = 1.5;
      g.stroke();
    }
    for (const o of scene.obstacles) {
      g.beginPath();
      o.corners.forEach(([x, y], i) => { const [px, py] = toCss(x, y); if (i) g.lineTo(px, py); else g.moveTo(px, py); });
      g.closePath();
      g.fillStyle = o.seen_by === 'automation' ? 'rgba(239,68,68,0.35)' : '#ef4444';
      g.fill();
      g.strokeStyle = '#fecaca';
      g.lineWidth = 1;
      g.stroke();
      const [px, py] = toCss(o.x, o.y);
      if (view.k < 2) { g.beginPath(); g.arc(px, py, 4, 0, 2 * Math.PI); g.fillStyle = '#ef4444'; g.fill(); }
    }
    if (trail.length > 1) {
      polyline(g, trail.map((t) => t.x), trail.map((t) => t.y), false);
      g.strokeStyle = '#c084fc';
      g.lineWidth = 2;
      g.stroke();
    }
    if (vehicle) {
      const [px, py] = toCss(vehicle.x, vehicle.y);
      const c = Math.cos(vehicle.h), s = Math.sin(vehicle.h);
      // Body: 4.5 m × 1.8 m from 1 m behind the rear axle, drawn at least 14 px long.
      const L = Math.max(4.5, 14 / view.k), Wd = Math.max(1.8, 7 / view.k), back = L * 0.22;
      const corners = [[L - back, Wd / 2], [-back, Wd / 2], [-back, -Wd / 2], [L - back, -Wd / 2]]
        .map(([a, w]) => toCss(vehicle.x + a * c - w * s, vehicle.y + a * s + w * c));
      g.beginPath();
      corners.forEach(([x, y], i) => (i ? g.lineTo(x, y) : g.moveTo(x, y)));
      g.closePath();
      g.fillStyle = '#ff00cc';
      g.fill();
      g.strokeStyle = '#ffffff';
      g.lineWidth = 1;
      g.stroke();
      g.beginPath();
      g.arc(px, py, 3, 0, 2 * Math.PI);
      g.fillStyle = '#ff00cc';
      g.fill();
      map.dataset.vx = String(vehicle.x);
      map.dataset.vy = String(vehicle.y);
      map.dataset.vu = String(vehicle.u);
      map.dataset.px = px.toFixed(2);
      map.dataset.py = py.toFixed(2);
    }
  }

  // --- strip charts -------------------------------------------------------------------
  const charts = [
    { id: 'c-share', title: 'authority share K_A/(K_A+K_H)', fixed: [0, 1], series: [['share', '#f59e0b', 1]] },
    { id: 'c-d', title: 'differential torque d [N·m]', fixed: [0, null], series: [['d', '#f87171', 1]] },
    { id: 'c-theta', title: 'θ_S / θ_H / θ_A [deg]', series: [['ths', '#e5e7eb', 180 / Math.PI], ['thh', '#60a5fa', 180 / Math.PI], ['tha', '#f59e0b', 180 / Math.PI]] },
    { id: 'c-tv', title: 'τ_V [N·m]', series: [['tv', '#34d399', 1]] },
  ].map((c) => ({ ...c, canvas: $(c.id), g: $(c.id).getContext('2d') }));

  function drawChart(c) {
    const dpr = window.devicePixelRatio || 1;
    const r = c.canvas.getBoundingClientRect();
    const W = Math.max(1, r.width), H = Math.max(1, r.height);
    if (c.canvas.width !== Math.round(W * dpr)) c.canvas.width = Math.round(W * dpr);
    if (c.canvas.height !== Math.round(H * dpr)) c.canvas.height = Math.round(H * dpr);
    const g = c.g;
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = '#0b0f14';
    g.fillRect(0, 0, W, H);
    const L = 44, R = 6, T = 16, B = 4;
    const newest = chart.length ? chart[chart.length - 1].u : 0;
    const t0 = newest - WINDOW_US;
    let lo = Infinity, hi = -Infinity;
    for (const s of chart) {
      if (s.u < t0) continue;
      for (const [k, , sc] of c.series) { const v = s[k] * sc; if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }
    }
    if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
    if (c.fixed) { if (c.fixed[0] !== null) lo = Math.min(lo, c.fixed[0]); if (c.fixed[1] !== null) hi = Math.max(hi, c.fixed[1]); if (c.id === 'c-share') { lo = 0; hi = 1; } }
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const pad = (hi - lo) * 0.08;
    if (!c.fixed || c.id !== 'c-share') { hi += pad; lo -= c.fixed ? 0 : pad; }
    const X = (u) => L + (u - t0) / WINDOW_US * (W - L - R);
    const Y = (v) => T + (hi - v) / (hi - lo) * (H - T - B);
    g.strokeStyle = '#262b33';
    g.lineWidth = 1;
    g.beginPath();
    for (let s = 0; s <= 10; s += 2) { const x = X(t0 + s * 1e6); g.moveTo(x, T); g.lineTo(x, H - B); }
    g.moveTo(L, Y(lo)); g.lineTo(W - R, Y(lo)); g.moveTo(L, Y(hi)); g.lineTo(W - R, Y(hi));
    if (lo < 0 && hi > 0) { g.moveTo(L, Y(0)); g.lineTo(W - R, Y(0)); }
    g.stroke();
    g.fillStyle = '#9ca3af';
    g.font = '11px system-ui, sans-serif';
    g.textAlign = 'left';
    g.fillText(c.title, L, 12);
    g.textAlign = 'right';
    g.fillText(fmt(hi, 2), L - 4, T + 9);
    g.fillText(fmt(lo, 2), L - 4, H - B);
    for (const [k, colour, sc] of c.series) {
      g.beginPath();
      let pen = false;
      for (const s of chart) {
        if (s.u < t0) continue;
        const v = s[k] * sc;
        if (!Number.isFinite(v) || s[k] === null) { pen = false; continue; }
        if (pen) g.lineTo(X(s.u), Y(v)); else { g.moveTo(X(s.u), Y(v)); pen = true; }
      }
      g.strokeStyle = colour;
      g.lineWidth = 1.5;
      g.stroke();
    }
  }

  // --- panels -------------------------------------------------------------------------
  const fmt = (v, d) => (Number.isFinite(v) ? v.toFixed(d) : '–');
  const esc = (t) => String(t).replace(/[&<>"]/g, (ch) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[ch]));
  let lastEventShown = -1;
  function panels() {
    const stateName = status ? (HSC.STATES[status.state] || `state ${status.state}`) : (wheel ? HSC.STATES[wheel.st] : null);
    const badge = $('state');
    badge.textContent = stateName || 'no daemon';
    badge.className = `badge s-${stateName || 'none'}`;
    ds.daemonState = stateName || '';
    if (trial) {
      const cond = HSC.CONDITIONS[trial.cond] || '–';
      $('trial').innerHTML = `participant <b>${esc(trial.participant || '–')}</b> · condition <b>${esc(cond)}</b> · trial <b>${trial.tid >= 0 ? trial.tid : '–'}</b> ${trial.running ? '(running)' : '(not running)'}`;
    }
    const rows = [];
    const row = (k, v, bad) => rows.push(`<dt>${esc(k)}</dt><dd${bad ? ' class="bad"' : ''}>${esc(v)}</dd>`);
    if (status) {
      const faults = HSC.faultNames(status.ff);
      row('faults', faults.length ? faults.join(' ') : 'none', faults.length > 0);
      row('lateness p50/p99/max', `${fmt(status.late_p50_us, 0)}/${fmt(status.late_p99_us, 0)}/${fmt(status.late_max_us, 0)} µs`);
      row('overruns / late ticks', `${status.overruns} / ${status.late_ticks}`, status.overruns > 0);
      row('drops', status.dropped ? status.drops.map(([n, c]) => `${n} ${c}`).join(', ') : '0', status.dropped > 0);
      row('intent age H/A', `${fmt(status.human_age_ms, 1)} / ${fmt(status.automation_age_ms, 1)} ms`);
      row('road torque', status.road_stale ? `stale (${fmt(status.road_age_ms, 0)} ms)` : `${fmt(status.road_age_ms, 1)} ms old`, status.road_stale);
      row('rejected inputs', String(status.rejected), status.rejected > 0);
      row('driver / version', `${status.driver} / ${status.version}`);
    } else {
      row('daemon', 'no HSC_STATUS yet', true);
    }
    if (vehicle) {
      const flags = [];
      if (vehicle.f & 1) flags.push('COLLISION');
      if (vehicle.f & 2) flags.push('LANE_DEPARTURE');
      if (vehicle.f & 4) flags.push('OFF_ROAD');
      row('speed / s', `${fmt(vehicle.sp * 3.6, 1)} km/h / ${fmt(vehicle.s, 1)} m`);
      row('lane / offset', `${vehicle.lane} / ${fmt(vehicle.lo, 2)} m`, vehicle.lane < 0);
      row('vehicle flags', flags.join(' ') || 'none', flags.length > 0);
      row('obstacle clearance', vehicle.cl >= 1e8 ? 'no obstacle' : `${fmt(vehicle.cl, 2)} m`, vehicle.cl < 0.5);
    }
    if (authority) row('K_A / K_H', `${fmt(authority.ka, 2)} / ${fmt(authority.kh, 2)} N·m/rad`);
    $('status').innerHTML = rows.join('');
    const newest = events.length ? events[events.length - 1].n : -1;
    if (newest !== lastEventShown) {
      lastEventShown = newest;
      $('events').innerHTML = events.slice(-40).reverse().map((e) => {
        const t = new Date(e.u / 1000).toLocaleTimeString([], { hour12: false });
        const what = e.kind === 1 ? `${HSC.STATES[e.from]} → ${HSC.STATES[e.to]}` : '';
        return `<li class="k-${e.kind}">${esc(t)} ${esc(HSC.KINDS[e.kind] || e.kind)} ${esc(what)} ${esc(e.text)}${e.tid >= 0 ? ` trial ${e.tid}` : ''}</li>`;
      }).join('');
    }
  }
  setInterval(() => { if (dirty) { dirty = false; panels(); } }, 100);
  panels();

  function frame() {
    drawMap();
    for (const c of charts) drawChart(c);
    const paint = HSC.nowUs();
    stats.paint(vehicle ? (paint - vehicle.u) / 1000 : NaN, NaN);
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
})();
