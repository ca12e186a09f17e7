// hsc-view, the driver's view: first person from the driver's seat, Canvas 2D. The road is
// the scene's centreline; each strip between two centreline points is projected through a
// pinhole camera (eye 1.2 m above the road on the vehicle's centre line, 1.2 m ahead of the
// rear axle, level) and filled as a polygon: asphalt, then lane markings (edges solid,
// dividers dashed), then obstacles as boxes (the convex hull of their 8 projected corners).
// The camera pose is interpolated between the received vehicle states, rendered a little
// behind the newest one (1.5 median state intervals) so there are states on both sides.
'use strict';

(async () => {
  const q = new URLSearchParams(location.search);
  const debug = q.get('debug') === '1';
  const showSpeed = q.get('speedometer') !== '0';
  const fovDeg = HSC.clamp(parseFloat(q.get('fov')) || 60, 20, 120);
  const VIEW_M = 300;
  const NEAR_M = 0.5;
  const EYE_H = 1.2;
  const EYE_FWD = 1.2;
  const MARK_W = 0.15;
  const SHOULDER = 0.4;
  const DASH = 3, GAP = 9;
  const OBST_H = 1.4;

  const canvas = document.getElementById('road');
  const g = canvas.getContext('2d', { alpha: false });
  const ds = document.body.dataset;
  ds.frames = '0';
  const scene = await HSC.scene();
  ds.scene = scene.name;

  const states = [];
  let showAuthority = false;
  let authority = null;
  let lastArrival = 0;
  const link = HSC.connect('driver', (h) => { showAuthority = !!h.authority; }, (m, at) => {
    if (m.a) authority = m.a;
    if (!m.v) return;
    const last = states[states.length - 1];
    if (last && m.v.u <= last.u) {
      if (m.v.u < last.u - 2e6) states.length = 0; // the world restarted
      else return;
    }
    states.push({ ...m.v, at });
    if (states.length > 64) states.shift();
    lastArrival = at;
  });
  const stats = new HSC.FrameStats(link);

  const resize = () => {
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.max(1, Math.round(window.innerWidth * dpr));
    canvas.height = Math.max(1, Math.round(window.innerHeight * dpr));
  };
  window.addEventListener('resize', resize);
  resize();

  const angleLerp = (a, b, t) => {
    let d = b - a;
    while (d > Math.PI) d -= 2 * Math.PI;
    while (d < -Math.PI) d += 2 * Math.PI;
    return a + d * t;
  };

  /** The camera pose at now (local µs): interpolated, or extrapolated at most 50 ms. */
  function pose(now) {
    if (!states.length) return null;
    let off = Infinity;
    for (const s of states) off = Math.min(off, s.at - s.u);
    const gaps = [];
    for (let i = 1; i < states.length; i++) gaps.push(states[i].u - states[i - 1].u);
    const delay = HSC.clamp(1.5 * (gaps.length ? HSC.pct(gaps, 0.5) : 0), 0, 100000);
    const t = now - off - delay;
    const newest = states[states.length - 1];
    let p;
    if (t >= newest.u) {
      const dt = Math.min(t - newest.u, 50000) / 1e6;
      const h = newest.h + newest.yr * dt / 2;
      p = { x: newest.x + Math.cos(h) * newest.sp * dt, y: newest.y + Math.sin(h) * newest.sp * dt,
        h: newest.h + newest.yr * dt, s: newest.s + newest.sp * dt, sp: newest.sp, t: newest.u + dt * 1e6 };
    } else if (t <= states[0].u) {
      p = { ...states[0], t: states[0].u };
    } else {
      let i = states.length - 2;
      while (i > 0 && states[i].u > t) i--;
      const a = states[i], b = states[i + 1];
      const f = (t - a.u) / Math.max(1, b.u - a.u);
      p = { x: a.x + (b.x - a.x) * f, y: a.y + (b.y - a.y) * f, h: angleLerp(a.h, b.h, f),
        s: a.s + (b.s - a.s) * f, sp: a.sp + (b.sp - a.sp) * f, t };
    }
    p.newest = newest.u;
    p.delayUs = now - off - p.t;
    return p;
  }

  /** Before any state: the scenario's start on the human path. */
  function startPose() {
    const i = Math.round(scene.start_s_m / scene.ds_m);
    const c = HSC.centre(scene, i) || HSC.centre(scene, 0);
    if (!c) return null;
    const lat = scene.human.lateral_m[c.i] || 0;
    return { x: c.x - lat * Math.sin(c.h), y: c.y + lat * Math.cos(c.h), h: c.h, s: c.i * scene.ds_m, sp: 0 };
  }

  function draw(p) {
    const W = canvas.width, H = canvas.height;
    const hy = Math.round(H * 0.45);
    const f = (W / 2) / Math.tan(fovDeg * Math.PI / 360);
    // Sky and ground.
    const sky = g.createLinearGradient(0, 0, 0, hy);
    sky.addColorStop(0, '#3d6fb0');
    sky.addColorStop(1, '#b9d3ea');
    g.fillStyle = sky;
    g.fillRect(0, 0, W, hy);
    const ground = g.createLinearGradient(0, hy, 0, H);
    ground.addColorStop(0, '#6f8f58');
    ground.addColorStop(1, '#3f6b2c');
    g.fillStyle = ground;
    g.fillRect(0, hy, W, H - hy);
    if (!p) return;
    const c = Math.cos(p.h), s = Math.sin(p.h);
    const ex = p.x + c * EYE_FWD, ey = p.y + s * EYE_FWD;
    const cam = (wx, wy) => {
      const dx = wx - ex, dy = wy - ey;
      return [dx * c + dy * s, -dx * s + dy * c];
    };
    const scr = (fwd, left, z) => [W / 2 - f * left / fwd, hy + f * (EYE_H - z) / fwd];

    // Centreline samples ahead, in camera space, near-clipped; coarser far away.
    const hw = scene.lanes.count * scene.lanes.width_m / 2;
    const n = scene.x.length;
    const i0 = Math.floor(p.s / scene.ds_m) - 3;
    const samples = [];
    let prev = null;
    let lastFwd = -Infinity;
    const maxI = i0 + Math.ceil((VIEW_M + 20) / scene.ds_m);
    for (let i = i0; i <= maxI; i++) {
      if (!scene.closed && i >= n) break;
      const cp = HSC.centre(scene, i);
      if (!cp) continue;
      const [fwd] = cam(cp.x, cp.y);
      const sArc = i * scene.ds_m;
      const cur = { x: cp.x, y: cp.y, h: cp.h, fwd, s: sArc, lat: scene.human.lateral_m[cp.i] };
      if (fwd > VIEW_M) { if (prev && prev.fwd <= VIEW_M) samples.push(cur); break; }
      if (fwd >= NEAR_M) {
        if (prev && prev.fwd < NEAR_M) {
          const t = (NEAR_M - prev.fwd) / (fwd - prev.fwd);
          samples.push({ x: prev.x + (cur.x - prev.x) * t, y: prev.y + (cur.y - prev.y) * t,
            h: angleLerp(prev.h, cur.h, t), fwd: NEAR_M, s: prev.s + (cur.s - prev.s) * t });
          lastFwd = NEAR_M;
        }
        const step = fwd < 60 ? 0 : fwd < 150 ? 2 : 4;
        if (fwd - lastFwd >= step * scene.ds_m * 0.9 || samples.length === 0) {
          samples.push(cur);
          lastFwd = fwd;
        }
      }
      prev = cur;
    }
    // Each sample's screen points at a lateral offset (metres, left positive).
    const at = (smp, lat, z = 0) => {
      const wx = smp.x - lat * Math.sin(smp.h), wy = smp.y + lat * Math.cos(smp.h);
      const [fwd, left] = cam(wx, wy);
      return fwd < 0.05 ? null : scr(fwd, left, z);
    };
    const strip = (path, a, b, l0, l1) => {
      const p0 = at(a, l0), p1 = at(a, l1), p2 = at(b, l1), p3 = at(b, l0);
      if (!p0 || !p1 || !p2 || !p3) return;
      path.moveTo(p0[0], p0[1]); path.lineTo(p1[0], p1[1]); path.lineTo(p2[0], p2[1]); path.lineTo(p3[0], p3[1]);
      path.closePath();
    };
    const road = new Path2D();
    const marks = new Path2D();
    const bounds = [];
    for (let k = 0; k <= scene.lanes.count; k++) bounds.push({ lat: -hw + k * scene.lanes.width_m, edge: k === 0 || k === scene.lanes.count });
    for (let k = 1; k < samples.length; k++) {
      const a = samples[k - 1], b = samples[k];
      strip(road, a, b, -hw - SHOULDER, hw + SHOULDER);
      for (const m of bounds) {
        if (!m.edge) {
          // Dashes by arc length: split the strip at dash boundaries only coarsely (1 m points).
          const mid = ((a.s + b.s) / 2) % (DASH + GAP);
          if (mid > DASH) continue;
        }
        strip(marks, a, b, m.lat - MARK_W / 2, m.lat + MARK_W / 2);
      }
    }
    g.fillStyle = '#4d4f52';
    g.fill(road);
    g.fillStyle = '#f2f2f2';
    g.fill(marks);

    // Obstacles the participant sees, far to near.
    const boxes = [];
    for (const o of scene.obstacles) {
      if (o.seen_by === 'automation') continue;
      const [cf] = cam(o.x, o.y);
      if (cf < NEAR_M || cf > VIEW_M) continue;
      const pts = [];
      let ok = true;
      for (const [wx, wy] of o.corners) {
        const [fwd, left] = cam(wx, wy);
        if (fwd < NEAR_M) { ok = false; break; }
        pts.push(scr(fwd, left, 0), scr(fwd, left, OBST_H));
      }
      if (ok) boxes.push({ d: cf, pts });
    }
    boxes.sort((a, b) => b.d - a.d);
    for (const b of boxes) {
      const hull = convexHull(b.pts);
      g.beginPath();
      hull.forEach(([x, y], i) => (i ? g.lineTo(x, y) : g.moveTo(x, y)));
      g.closePath();
      g.fillStyle = '#ff7a00';
      g.fill();
      g.lineWidth = Math.max(1, W / 800);
      g.strokeStyle = '#6b2f00';
      g.stroke();
    }
    ds.obstaclesDrawn = String(boxes.length);
  }

  function convexHull(pts) {
    const p = pts.slice().sort((a, b) => a[0] - b[0] || a[1] - b[1]);
    const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    const lower = [], upper = [];
    for (const q of p) { while (lower.length >= 2 && cross(lower[lower.length - 2], lower[lower.length - 1], q) <= 0) lower.pop(); lower.push(q); }
    for (let i = p.length - 1; i >= 0; i--) { const q = p[i]; while (upper.length >= 2 && cross(upper[upper.length - 2], upper[upper.length - 1], q) <= 0) upper.pop(); upper.push(q); }
    upper.pop(); lower.pop();
    return lower.concat(upper);
  }

  function overlay(p, now) {
    const W = canvas.width, H = canvas.height;
    const u = Math.max(1, Math.round(H / 540));
    if (showSpeed && p) {
      g.font = `600 ${22 * u}px system-ui, sans-serif`;
      g.textAlign = 'right';
      g.fillStyle = 'rgba(0,0,0,0.45)';
      g.fillRect(W - 150 * u, H - 52 * u, 138 * u, 40 * u);
      g.fillStyle = '#fff';
      g.fillText(`${Math.round(p.sp * 3.6)} km/h`, W - 22 * u, H - 24 * u);
    }
    if (showAuthority && authority) {
      const bw = 200 * u, bx = (W - bw) / 2, by = H - 30 * u;
      g.fillStyle = 'rgba(0,0,0,0.45)';
      g.fillRect(bx - 4 * u, by - 4 * u, bw + 8 * u, 18 * u);
      g.fillStyle = '#f59e0b';
      g.fillRect(bx, by, bw * HSC.clamp(authority.share, 0, 1), 10 * u);
    }
    const stale = !states.length || now - lastArrival > 2e6;
    if (stale || debug) {
      g.font = `${12 * u}px ui-monospace, monospace`;
      g.textAlign = 'left';
      g.fillStyle = 'rgba(0,0,0,0.55)';
      const lines = [];
      if (stale) lines.push(states.length ? 'vehicle state stale' : 'waiting for HSC_VEHICLE_STATE');
      if (debug) {
        const l = stats.last;
        lines.push(`fps ${l.fps.toFixed(1)}  frames ${stats.frames}  ws ${link.state()}`);
        lines.push(`frame age p50 ${fmt(l.age_p50_ms)} ms  p95 ${fmt(l.age_p95_ms)} ms`);
        lines.push(`display delay p50 ${fmt(l.delay_p50_ms)} ms  states ${states.length}`);
        if (p) lines.push(`s ${p.s.toFixed(1)} m  x ${p.x.toFixed(2)}  y ${p.y.toFixed(2)}`);
      }
      g.fillRect(8 * u, 8 * u, 380 * u, (lines.length * 16 + 8) * u);
      g.fillStyle = stale ? '#fbbf24' : '#e5e7eb';
      lines.forEach((t, i) => g.fillText(t, 14 * u, (24 + i * 16) * u));
    }
  }
  const fmt = (v) => (Number.isFinite(v) ? v.toFixed(1) : '–');

  // `hscDriver.hold` (set by the browser tests only) repeats the pose last drawn, so a
  // screenshot and the page's numbers describe the same pose on a loaded machine.
  window.hscDriver = { hold: false };
  let drawn = null;
  function frame() {
    const now = HSC.nowUs();
    const p = (window.hscDriver.hold && drawn) || pose(now) || startPose();
    drawn = p;
    draw(p);
    overlay(states.length ? p : null, now);
    const paint = HSC.nowUs();
    if (states.length && p && p.newest) {
      stats.paint((paint - p.newest) / 1000, (paint - now + p.delayUs) / 1000);
      ds.u = String(p.newest);
      ds.s = p.s.toFixed(2);
      ds.x = p.x.toFixed(3);
      ds.y = p.y.toFixed(3);
      ds.h = p.h.toFixed(4);
    } else {
      stats.paint(NaN, NaN);
    }
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
})();
