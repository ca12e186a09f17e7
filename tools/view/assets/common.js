// hsc-view: what both pages share — the WebSocket link (reconnecting), the scene, the
// frame statistics each page reports back once a second, and small helpers.
'use strict';

const HSC = (() => {
  /** Wall clock, µs since the epoch, with sub-millisecond resolution. */
  const nowUs = () => (performance.timeOrigin + performance.now()) * 1000;

  const pct = (a, p) => {
    if (!a.length) return NaN;
    const s = a.slice().sort((x, y) => x - y);
    return s[Math.min(s.length - 1, Math.floor(p * s.length))];
  };

  const clamp = (v, lo, hi) => Math.min(hi, Math.max(lo, v));

  /** Opens /ws?role=ROLE; calls onHello(hello) and onFrame(frame, arrivalUs); reconnects. */
  function connect(role, onHello, onFrame) {
    const ds = document.body.dataset;
    let ws = null;
    let retry = 0;
    const open = () => {
      ds.ws = 'connecting';
      ws = new WebSocket(`ws://${location.host}/ws?role=${role}`);
      ws.onopen = () => { ds.ws = 'open'; retry = 0; };
      ws.onmessage = (e) => {
        const at = nowUs();
        let m;
        try { m = JSON.parse(e.data); } catch (_) { return; }
        if (m.t === 'hello') {
          // The server now serves another scene (hsc-trial --view restarts hsc-view with
          // each trial's scenario): load the page again, with its scene.
          if (ds.scene_id && m.scene && m.scene !== ds.scene_id) { location.reload(); return; }
          if (m.scene) ds.scene_id = m.scene;
          onHello(m);
        }
        else if (m.t === 's') onFrame(m, at);
      };
      ws.onclose = () => {
        ds.ws = 'closed';
        retry += 1;
        setTimeout(open, Math.min(2000, 200 * retry));
      };
    };
    open();
    return {
      send(o) { if (ws && ws.readyState === 1) ws.send(JSON.stringify(o)); },
      state() { return ds.ws; },
    };
  }

  async function scene() {
    const r = await fetch('/api/scene', { cache: 'no-store' });
    if (!r.ok) throw new Error(`/api/scene: ${r.status}`);
    return r.json();
  }

  /** Frames painted, frame age (state utime → paint) and display delay, reported once a second. */
  class FrameStats {
    constructor(link) {
      this.link = link;
      this.frames = 0;
      this.ages = [];
      this.delays = [];
      this.last = { fps: 0, age_p50_ms: NaN, age_p95_ms: NaN, delay_p50_ms: NaN, n: 0 };
      this.t0 = performance.now();
      this.f0 = 0;
      setInterval(() => this.report(), 1000);
    }
    paint(ageMs, delayMs) {
      this.frames += 1;
      if (Number.isFinite(ageMs)) this.ages.push(ageMs);
      if (Number.isFinite(delayMs)) this.delays.push(delayMs);
      if (this.ages.length > 4000) this.ages.splice(0, 2000);
      if (this.delays.length > 4000) this.delays.splice(0, 2000);
      document.body.dataset.frames = String(this.frames);
    }
    report() {
      const t = performance.now();
      const fps = (this.frames - this.f0) * 1000 / Math.max(1, t - this.t0);
      this.t0 = t;
      this.f0 = this.frames;
      const r = (v) => (Number.isFinite(v) ? Math.round(v * 100) / 100 : 0);
      this.last = {
        fps: r(fps),
        age_p50_ms: pct(this.ages, 0.5),
        age_p95_ms: pct(this.ages, 0.95),
        delay_p50_ms: pct(this.delays, 0.5),
        n: this.ages.length,
      };
      const ds = document.body.dataset;
      ds.fps = String(r(fps));
      ds.ageP50 = String(r(this.last.age_p50_ms));
      ds.ageP95 = String(r(this.last.age_p95_ms));
      this.link.send({
        t: 'stats', frames: this.frames, fps: r(fps), age_p50_ms: r(this.last.age_p50_ms),
        age_p95_ms: r(this.last.age_p95_ms), delay_p50_ms: r(this.last.delay_p50_ms),
        n: this.ages.length, hidden: document.hidden,
      });
      this.ages = [];
      this.delays = [];
    }
  }

  /** Scene centreline point i (wrapping on a closed track), or null past an open track's end. */
  function centre(scene, i) {
    const n = scene.x.length;
    if (scene.closed) i = ((i % n) + n) % n;
    else if (i < 0 || i >= n) return null;
    return { i, x: scene.x[i], y: scene.y[i], h: scene.h[i] };
  }

  const STATES = ['INIT', 'IDLE', 'ARMED', 'RUNNING', 'FAULTED', 'ESTOP'];
  const FAULTS = ['ENCODER', 'MOTOR', 'GRIP', 'STALE_INTENT', 'NAN_INPUT', 'WATCHDOG', 'OVERRUN',
    'OVERSPEED', 'ANGLE_LIMIT', 'SOLVER', 'DRIVER'];
  const KINDS = { 1: 'TRANSITION', 2: 'FAULT', 3: 'ACCEPTED', 4: 'REJECTED', 5: 'TRIAL_START', 6: 'TRIAL_END', 7: 'WARNING' };
  const CONDITIONS = { 1: 'adaptive', 2: 'fixed' };
  const faultNames = (ff) => FAULTS.filter((_, b) => ff & (1 << b));

  return { nowUs, pct, clamp, connect, scene, FrameStats, centre, STATES, FAULTS, KINDS, CONDITIONS, faultNames };
})();
