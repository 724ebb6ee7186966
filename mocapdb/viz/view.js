// mocapdb session page: draws the embedded data (see mocapdb/viz/page.py). Written for
// this package, no third-party code. Swim frame: +X swimming direction, +Y up, metres.
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("mocapdb-data").textContent);
  const $ = (id) => document.getElementById(id);
  const N = D.frames, FPS = D.fps, T0 = D.t0;
  const R = D.report || {};
  const PARTS = ["l_arm", "r_arm", "l_leg", "r_leg"];
  const PART_NAME = { l_arm: "left arm", r_arm: "right arm", l_leg: "left leg", r_leg: "right leg" };
  const PART_COLOUR = { l_arm: "#1a73e8", r_arm: "#d93025", l_leg: "#12b5cb", r_leg: "#e37400" };

  function decode(b64, Type) {
    if (!b64) return null;
    const bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer);
  }
  const fmt = (v, d = 1) => (v === null || v === undefined || Number.isNaN(v) ? "–" : Number(v).toFixed(d));
  const el = (tag, attrs = {}, text = "") => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text !== "") e.textContent = text;
    return e;
  };

  // ---------------------------------------------------------------- bodies
  const bodies = D.bodies.map((b) => ({
    ...b,
    pts: decode(b.points, Int16Array), // frames × 14 bones × 2 ends × 3, mm from the root
    root: decode(b.root, Float32Array), // frames × 3, m (null: fixed root)
    covers: decode(b.covers, Uint8Array),
  }));
  const sideOf = D.bones.map(([, part]) => (part.startsWith("l_") ? "l" : part.startsWith("r_") ? "r" : ""));
  const headBone = D.bones.findIndex(([b]) => b === "head");

  // ---------------------------------------------------------------- state
  const state = { frame: 0, playing: false, speed: 1, last: null, clock: 0, follow: true,
    travel: !!D.travels, yaw: Math.PI / 2, pitch: 0.3, dist: 2.6, pan: [0, 0, 0], frames: 0 };
  window.mocapdbView = {
    get frame() { return state.frame; },
    get time() { return T0 + state.frame / FPS; },
    get playing() { return state.playing; },
    get drawn() { return state.frames; },
    seek: (t) => seek(t),
    play: () => setPlaying(true),
    pause: () => setPlaying(false),
    frames: N, fps: FPS, t0: T0,
  };

  // ---------------------------------------------------------------- header
  $("title").textContent = D.title || "mocapdb session";
  document.title = D.title || "mocapdb session";
  const facts = [];
  const fact = (k, v) => { if (v !== null && v !== undefined && v !== "") facts.push([k, v]); };
  if (R.recording) fact("recording", `${fmt(R.recording.seconds, 1)} s, ${(R.recording.sensors || []).length} sensors at ${fmt(R.recording.rate_hz, 0)} Hz`);
  else fact("length", `${fmt(D.t1 - D.t0, 1)} s`);
  fact("style", R.style);
  if (R.stroke_rate_spm) fact("stroke rate", `${fmt(R.stroke_rate_spm, 1)} strokes/min (${fmt(R.cycle_rate_cpm, 1)} cycles/min)`);
  if (R.kick_cycle_rate_cpm) fact("kick", `${fmt(R.kick_cycle_rate_cpm, 1)} cycles/min`);
  if (R.laps) fact("laps", R.laps.length);
  if (R.body_roll_deg && R.body_roll_deg.max_abs !== null && R.body_roll_deg.max_abs !== undefined) fact("body roll", `max ${fmt(R.body_roll_deg.max_abs, 0)}°`);
  if (R.library && typeof R.library === "object") fact("library", `${R.library.path} v${R.library.version}${R.library.subjects ? ` (${R.library.subjects.length} subjects)` : ""}`);
  else if (R.library) fact("library", `${R.library}${R.library_version !== undefined ? " v" + R.library_version : ""}`);
  if (R.rests_s !== undefined) fact("resting", `${fmt(R.rests_s, 1)} s`);
  if (R.methods && R.methods.method) fact("method", R.methods.method);
  for (const e of D.errors) fact(`${e.name} vs truth`, `${fmt(e.mean_deg, 1)}° mean bone direction error`);
  for (const [k, v] of facts) {
    const s = el("span"); s.append(el("b", {}, k + ": "), document.createTextNode(String(v))); $("facts").append(s);
  }
  for (const w of R.warnings || []) $("warnings").append(el("li", {}, "warning: " + w));
  $("footer").textContent = `made by mocapdb ${D.version}; ` + (D.bodies.length
    ? `bodies in the swim frame (+X swimming, +Y up), ${FPS} frames a second; confidence: the probability that a match's ` +
      "bones lie within 20° of the swimmer's. Grid: 1 m squares, lane lines every 2.5 m."
    : "laps, turns and rests from the wrist's signal; a lap's style with the probability the style model gives it.");

  // ---------------------------------------------------------------- 3D view
  const canvas = $("view"), ctx = canvas.getContext("2d");
  if (!bodies.length) {
    for (const id of ["view", "hint", "legend", "follow", "side", "top", "front"]) $(id).style.display = "none";
    $("follow").parentElement.style.display = "none";
    $("stage").style.background = "none";
  }
  for (const b of bodies) {
    const row = el("div"); const sw = el("span", { class: "sw" }); sw.style.background = b.colour;
    row.append(sw, document.createTextNode(b.name + (b.truth && b.name !== "truth" ? " (truth)" : ""))); $("legend").append(row);
  }
  if (!bodies.length || !bodies.every((b) => b.root)) $("travelBox").style.display = "none";
  $("travel").checked = state.travel;

  function resize() {
    const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    canvas.width = Math.max(1, Math.round(r.width * dpr)); canvas.height = Math.max(1, Math.round(r.height * dpr));
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    drawStrips(); draw();
  }

  function rootAt(b, f) {
    if (!state.travel || !b.root) return [0, 0, 0];
    return [b.root[f * 3], b.root[f * 3 + 1], b.root[f * 3 + 2]];
  }
  function camera() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    let c = [state.pan[0], state.pan[1], state.pan[2]];
    if (state.follow && bodies.length) {
      const r = rootAt(bodies[0], state.frame); c = [c[0] + r[0], c[1] + r[1], c[2] + r[2]];
    }
    const cp = Math.cos(state.pitch);
    const eye = [c[0] + state.dist * cp * Math.cos(state.yaw), c[1] + state.dist * Math.sin(state.pitch), c[2] + state.dist * cp * Math.sin(state.yaw)];
    const f = norm(sub(c, eye)); const r = norm(cross(f, [0, 1, 0])); const u = cross(r, f);
    return { eye, f, r, u, w, h, focal: 0.9 * Math.min(w, h * 1.6) };
  }
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; };
  const NEAR = 0.05; // m in front of the eye
  function toCamera(cam, p) { const v = sub(p, cam.eye); return [dot(v, cam.r), dot(v, cam.u), dot(v, cam.f)]; }
  function onScreen(cam, [x, y, z]) { return [cam.w / 2 + (cam.focal * x) / z, cam.h / 2 - (cam.focal * y) / z, z]; }
  function segment(cam, p, q) { // a line's ends on screen, cut at the near plane (null: behind the eye)
    let a = toCamera(cam, p), b = toCamera(cam, q);
    if (a[2] < NEAR && b[2] < NEAR) return null;
    if (a[2] < NEAR || b[2] < NEAR) {
      const k = (NEAR - a[2]) / (b[2] - a[2]), cut = [a[0] + k * (b[0] - a[0]), a[1] + k * (b[1] - a[1]), NEAR];
      if (a[2] < NEAR) a = cut; else b = cut;
    }
    return [onScreen(cam, a), onScreen(cam, b)];
  }
  function shade(hex, k) { // mix with white by k
    const n = parseInt(hex.slice(1), 16), r = n >> 16, g = (n >> 8) & 255, b = n & 255;
    const m = (c) => Math.round(c + (255 - c) * k);
    return `rgb(${m(r)},${m(g)},${m(b)})`;
  }
  function grid(cam) {
    const c = state.follow && bodies.length ? rootAt(bodies[0], state.frame) : [0, 0, 0];
    const y = -1.1, x0 = Math.floor(c[0]) - 12, z0 = -5, lines = [];
    for (let i = 0; i <= 24; i++) lines.push([[x0 + i, y, z0], [x0 + i, y, -z0], "#9fc0da", 1]);
    for (let z = -5; z <= 5; z += 0.5) {
      const lane = Math.abs(z / 2.5 - Math.round(z / 2.5)) < 1e-6;
      if (!lane && Math.abs(z - Math.round(z)) > 1e-6) continue;
      lines.push([[x0, y, z], [x0 + 24, y, z], lane ? "#3f76a6" : "#9fc0da", lane ? 2 : 1]);
    }
    for (const [a, b, col, wdt] of lines) {
      const s = segment(cam, a, b);
      if (!s) continue;
      const [pa, pb] = s;
      ctx.strokeStyle = col; ctx.lineWidth = wdt; ctx.beginPath(); ctx.moveTo(pa[0], pa[1]); ctx.lineTo(pb[0], pb[1]); ctx.stroke();
    }
  }
  function draw() {
    state.frames++;
    const w = canvas.clientWidth, h = canvas.clientHeight;
    ctx.clearRect(0, 0, w, h);
    if (!bodies.length) return;
    const cam = camera();
    grid(cam);
    const f = state.frame, segs = [];
    for (const b of bodies) {
      if (b.covers && !b.covers[f]) continue;
      const r = rootAt(b, f), base = f * 84;
      for (let k = 0; k < 14; k++) {
        const o = base + k * 6;
        const p0 = [r[0] + b.pts[o] / 1000, r[1] + b.pts[o + 1] / 1000, r[2] + b.pts[o + 2] / 1000];
        const p1 = [r[0] + b.pts[o + 3] / 1000, r[1] + b.pts[o + 4] / 1000, r[2] + b.pts[o + 5] / 1000];
        const ends = segment(cam, p0, p1);
        if (!ends) continue;
        const [a, c] = ends;
        const col = sideOf[k] === "l" ? shade(b.colour, 0.42) : b.colour;
        segs.push({ a, c, z: (a[2] + c[2]) / 2, col, head: k === headBone, alpha: b.truth ? 0.75 : 1 });
      }
    }
    segs.sort((s, t) => t.z - s.z);
    ctx.lineCap = "round";
    for (const s of segs) {
      ctx.globalAlpha = s.alpha;
      const width = Math.max(1.5, Math.min(14, (0.045 * cam.focal) / s.z));
      ctx.strokeStyle = s.col; ctx.lineWidth = width;
      ctx.beginPath(); ctx.moveTo(s.a[0], s.a[1]); ctx.lineTo(s.c[0], s.c[1]); ctx.stroke();
      if (s.head) {
        ctx.fillStyle = s.col; ctx.beginPath();
        ctx.arc(s.c[0], s.c[1], Math.max(3, (0.1 * cam.focal) / s.c[2]), 0, 2 * Math.PI); ctx.fill();
      }
    }
    ctx.globalAlpha = 1;
  }

  // orbit, zoom, pan
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 }; canvas.classList.add("dragging"); canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y; drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const cam = camera(), s = state.dist / cam.focal;
      for (let i = 0; i < 3; i++) state.pan[i] += -dx * s * cam.r[i] + dy * s * cam.u[i];
    } else {
      state.yaw += dx * 0.01; state.pitch = Math.max(-1.5, Math.min(1.5, state.pitch + dy * 0.01));
    }
    draw();
  });
  const endDrag = () => { drag = null; canvas.classList.remove("dragging"); };
  canvas.addEventListener("pointerup", endDrag); canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); state.dist = Math.max(0.8, Math.min(40, state.dist * Math.exp(e.deltaY * 0.001))); draw(); }, { passive: false });
  const viewAs = (yaw, pitch) => { state.yaw = yaw; state.pitch = pitch; state.pan = [0, 0, 0]; draw(); };
  $("side").onclick = () => viewAs(Math.PI / 2, 0.28);
  $("top").onclick = () => viewAs(Math.PI / 2, 1.45);
  $("front").onclick = () => viewAs(0, 0.2);
  $("follow").onchange = (e) => { state.follow = e.target.checked; draw(); };
  $("travel").onchange = (e) => { state.travel = e.target.checked; draw(); };

  // ---------------------------------------------------------------- playback
  const scrub = $("scrub");
  scrub.max = String(Math.max(0, N - 1));
  function setFrame(f) {
    state.frame = Math.max(0, Math.min(N - 1, Math.round(f)));
    scrub.value = String(state.frame);
    $("clock").textContent = `${(T0 + state.frame / FPS).toFixed(2)} s / ${(T0 + (N - 1) / FPS).toFixed(1)} s`;
    draw(); followStrips(); placePlayhead(); showNow();
  }
  function seek(t) { state.clock = (t - T0) * FPS; setFrame(state.clock); }
  function setPlaying(on) {
    state.playing = on && N > 1; state.last = null;
    $("play").textContent = state.playing ? "❚❚ Pause" : "▶ Play";
    if (state.playing) requestAnimationFrame(tick);
  }
  function tick(now) {
    if (!state.playing) return;
    if (state.last !== null) {
      state.clock += ((now - state.last) / 1000) * FPS * state.speed;
      if (state.clock > N - 1) state.clock = 0; // loop
      setFrame(Math.floor(state.clock));
    }
    state.last = now;
    requestAnimationFrame(tick);
  }
  $("play").onclick = () => setPlaying(!state.playing);
  scrub.addEventListener("input", () => { state.clock = Number(scrub.value); setFrame(state.clock); });
  $("speed").onchange = (e) => { state.speed = Number(e.target.value); };
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" || e.target.tagName === "SELECT") return;
    if (e.code === "Space") { e.preventDefault(); setPlaying(!state.playing); }
    if (e.code === "ArrowRight") seek(T0 + state.frame / FPS + 1 / FPS);
    if (e.code === "ArrowLeft") seek(T0 + state.frame / FPS - 1 / FPS);
  });

  // ---------------------------------------------------------------- strips
  const strips = [];
  const matches = {};
  for (const p of PARTS) {
    const info = (R.parts || {})[p];
    if (info && info.matches) matches[p] = info.matches.slice().sort((a, b) => a.t0 - b.t0);
  }
  const conf = {};
  for (const [p, b64] of Object.entries(D.confidence || {})) conf[p] = decode(b64, Uint8Array);
  function addStrip(id, title, sub, drawFn, tall = false) {
    const row = el("div", { class: "strip" + (tall ? " tall" : ""), id: "strip-" + id });
    const lab = el("div", { class: "label" }); lab.append(el("b", {}, title), document.createTextNode(sub));
    const c = el("canvas"); row.append(lab, c); $("strips").append(row);
    c.addEventListener("click", (e) => {
      const r = c.getBoundingClientRect(), [a, b] = span();
      seek(a + ((e.clientX - r.left) / r.width) * (b - a));
    });
    strips.push({ id, canvas: c, draw: drawFn });
  }
  function span() { // the strips' time range, s
    const s = Number($("span").value), end = T0 + (N - 1) / FPS;
    if (!s || s >= end - T0) return [T0, Math.max(end, T0 + 1e-3)];
    const now = T0 + state.frame / FPS;
    const a = Math.max(T0, Math.min(now - s / 2, end - s));
    return [a, a + s];
  }
  function xOf(t, w, [a, b]) { return ((t - a) / (b - a)) * w; }
  function prep(c) {
    const r = c.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    c.width = Math.max(1, Math.round(r.width * dpr)); c.height = Math.max(1, Math.round(r.height * dpr));
    const g = c.getContext("2d"); g.setTransform(dpr, 0, 0, dpr, 0, 0); g.clearRect(0, 0, r.width, r.height);
    return [g, r.width, r.height];
  }
  function series(g, w, h, values, range, colour, scale, top, lineWidth = 1.5, fill = null) {
    // values: a byte per animation frame (255: unknown), value = byte / scale, drawn 0..top;
    // with fill, the area under the line too (a gap where the value is unknown)
    const [a, b] = range, f0 = Math.max(0, Math.floor((a - T0) * FPS)), f1 = Math.min(N - 1, Math.ceil((b - T0) * FPS));
    const step = Math.max(1, Math.floor((f1 - f0) / (2 * w)));
    const runs = []; let run = null;
    for (let f = f0; f <= f1; f += step) {
      const v = values[f];
      if (v === 255) { run = null; continue; }
      const pt = [xOf(T0 + f / FPS, w, range), h - 2 - Math.min(1, (v / scale) / top) * (h - 4)];
      if (!run) { run = []; runs.push(run); }
      run.push(pt);
    }
    for (const r of runs) {
      if (fill) {
        g.fillStyle = fill; g.beginPath(); g.moveTo(r[0][0], h);
        for (const [x, y] of r) g.lineTo(x, y);
        g.lineTo(r[r.length - 1][0], h); g.closePath(); g.fill();
      }
      g.strokeStyle = colour; g.lineWidth = lineWidth; g.beginPath();
      r.forEach(([x, y], i) => (i ? g.lineTo(x, y) : g.moveTo(x, y)));
      g.stroke();
    }
  }
  function topOf(values) { // a round upper end for a series of degrees: at least 10
    let m = 0; for (const v of values) if (v !== 255 && v > m) m = v;
    return Math.max(10, Math.ceil(m / 10) * 10);
  }
  for (const p of PARTS) {
    if (!matches[p] && !conf[p]) continue;
    addStrip(p, PART_NAME[p], matches[p] ? ` · ${matches[p].length} segments` : "", (g, w, h, range) => {
      const ms = matches[p] || [];
      ms.forEach((m, i) => {
        if (m.t1 < range[0] || m.t0 > range[1]) return;
        const x0 = xOf(m.t0, w, range), x1 = xOf(m.t1, w, range);
        g.fillStyle = m.partial ? "#f1f3f4" : i % 2 ? "#e8eaed" : "#f8f9fa";
        g.fillRect(x0, 0, Math.max(1, x1 - x0), h);
        if (m.confidence !== null && m.confidence !== undefined && m.confidence < 0.5) {
          g.fillStyle = "rgba(217,48,37,.18)"; g.fillRect(x0, 0, Math.max(1, x1 - x0), h);
        }
        if (x1 - x0 > 3) { g.fillStyle = "#9aa0a6"; g.fillRect(x0, 0, 1, h); }
      });
      g.setLineDash([3, 3]); g.strokeStyle = "#bdc1c6"; g.lineWidth = 1;
      g.beginPath(); g.moveTo(0, h / 2); g.lineTo(w, h / 2); g.stroke(); g.setLineDash([]);
      if (conf[p]) series(g, w, h, conf[p], range, PART_COLOUR[p], 100, 1, 1.5, PART_COLOUR[p] + "22");
    });
  }
  const laps = R.laps || [], turns = R.turns || [], bouts = R.bouts || [];
  if (laps.length || turns.length || bouts.length) {
    const plural = (n, w) => `${n} ${w}${n === 1 ? "" : "s"}`;
    addStrip("laps", "laps", ` · ${plural(laps.length, "lap")}, ${plural(turns.length, "turn")}`, (g, w, h, range) => {
      // rests: the time outside every bout
      g.fillStyle = "#e8eaed"; g.fillRect(0, 0, w, h);
      for (const b of bouts) { const x0 = xOf(b.t0, w, range), x1 = xOf(b.t1, w, range); g.clearRect(x0, 0, x1 - x0, h); }
      laps.forEach((l, i) => {
        const x0 = xOf(l.t0, w, range), x1 = xOf(l.t1, w, range);
        g.fillStyle = i % 2 ? "#aecbfa" : "#d2e3fc"; g.fillRect(x0, 6, Math.max(1, x1 - x0), h - 12);
        const left = Math.max(x0, 0); // a lap begun before the strips' span is named at their left edge
        if (Math.min(x1, w) - left > 40) { g.fillStyle = "#174ea6"; g.font = "11px system-ui"; g.fillText(`lap ${i + 1}${l.style ? " " + l.style : ""}`, left + 4, h / 2 + 4); }
      });
      for (const t of turns) {
        const at = t.t !== undefined ? t.t : (t.t0 + t.t1) / 2, x = xOf(at, w, range);
        g.fillStyle = "#e37400"; g.fillRect(x - 1.5, 0, 3, h);
      }
      if (!bouts.length) return;
      g.fillStyle = "#5f6368"; g.font = "11px system-ui";
      let prev = T0;
      for (const b of bouts) {
        const x0 = xOf(prev, w, range), x1 = xOf(b.t0, w, range);
        if (x1 - x0 > 30) g.fillText("rest", x0 + 4, h / 2 + 4);
        prev = b.t1;
      }
      const x0 = xOf(prev, w, range), x1 = xOf(T0 + (N - 1) / FPS, w, range);
      if (x1 - x0 > 30) g.fillText("rest", x0 + 4, h / 2 + 4);
    });
  }
  for (const e of D.errors) {
    const s = {}; for (const [k, b64] of Object.entries(e.series)) s[k] = decode(b64, Uint8Array);
    const top = Math.max(...Object.values(s).map(topOf));
    addStrip("error-" + e.name, `${e.name} error`, ` · 0–${top}°; light: arms, yellow: legs`, (g, w, h, range) => {
      g.strokeStyle = "#dadce0"; g.lineWidth = 1;
      for (const v of [top / 3, (2 * top) / 3]) { const y = h - 2 - (v / top) * (h - 4); g.beginPath(); g.moveTo(0, y); g.lineTo(w, y); g.stroke(); }
      if (s.arms) series(g, w, h, s.arms, range, "#8ab4f8", 1, top, 1);
      if (s.legs) series(g, w, h, s.legs, range, "#f9ab00", 1, top, 1);
      series(g, w, h, s["all bones"], range, e.colour, 1, top, 1.8);
    }, true);
  }
  for (const sg of D.signals || []) {
    const v = decode(sg.values, Uint8Array);
    addStrip("signal-" + sg.name.replace(/[^a-z0-9]+/gi, "-"), sg.name, ` · 0–${fmt(sg.top, 0)} ${sg.unit}`, (g, w, h, range) => {
      series(g, w, h, v, range, "#5f6368", 254 / sg.top, sg.top, 1, "rgba(95,99,104,.12)");
    });
  }
  function drawStrips() {
    const range = span();
    for (const s of strips) { const [g, w, h] = prep(s.canvas); s.draw(g, w, h, range); }
    const [a, b] = range;
    $("spanText").textContent = `${a.toFixed(1)}–${b.toFixed(1)} s`;
    placePlayhead();
  }
  function placePlayhead() {
    const ph = $("playhead");
    if (!strips.length) { ph.style.display = "none"; return; }
    const c = strips[0].canvas, box = $("strips").getBoundingClientRect(), r = c.getBoundingClientRect();
    const range = span(), t = T0 + state.frame / FPS;
    ph.style.left = `${r.left - box.left + xOf(t, r.width, range) - 1}px`;
  }
  $("span").onchange = drawStrips;
  let lastSpanStart = null;
  function followStrips() { // strips that show less than the whole session follow the playhead
    if (!Number($("span").value)) return;
    const a = span()[0];
    if (a !== lastSpanStart) { lastSpanStart = a; drawStrips(); }
  }

  // ---------------------------------------------------------------- tables
  function matchAt(p, t) {
    const ms = matches[p]; if (!ms) return null;
    let lo = 0, hi = ms.length - 1, best = -1;
    while (lo <= hi) { const mid = (lo + hi) >> 1; if (ms[mid].t0 <= t) { best = mid; lo = mid + 1; } else hi = mid - 1; }
    // segments of a part may overlap at their ends: the latest one started that still runs
    for (let i = best; i >= 0 && i > best - 3; i--) if (ms[i].t1 > t) return [i, ms[i]];
    return null;
  }
  function shortId(id) { // "e5b181cfa2fd2a98:l_arm:003" → "e5b181cf…:003" (the whole id on hover)
    if (!id) return "–";
    const bits = String(id).split(":");
    return bits.length === 3 && bits[0].length > 8 ? `${bits[0].slice(0, 8)}…:${bits[2]}` : String(id);
  }
  const nowBody = $("now").querySelector("tbody");
  function showNow() {
    const t = T0 + state.frame / FPS;
    nowBody.textContent = "";
    for (const p of PARTS) {
      if (!matches[p]) continue;
      const hit = matchAt(p, t), tr = el("tr");
      if (!hit) {
        tr.append(el("td", { class: "l" }, PART_NAME[p]), el("td", { class: "l muted", colspan: "7" }, "no segment here"));
      } else {
        const [i, m] = hit;
        const c = el("td", {}, fmt(m.confidence, 2)); if (m.confidence !== null && m.confidence < 0.5) c.className = "low";
        tr.append(el("td", { class: "l" }, PART_NAME[p]), el("td", { class: "l" }, `${i + 1} of ${matches[p].length}${m.partial ? " (partial)" : ""}`),
          el("td", {}, `${fmt(m.t0, 2)}–${fmt(m.t1, 2)}`), el("td", { class: "l", title: m.segment_id || "" }, shortId(m.segment_id || m.clip_id)),
          el("td", { class: "l" }, m.subject || "–"), el("td", { class: "l" }, m.condition || "–"), el("td", {}, fmt(m.distance, 2)), c);
      }
      nowBody.append(tr);
    }
    let k = -1;
    laps.forEach((l, i) => { if (l.t0 <= t && t <= l.t1) k = i; });
    lapRows.forEach((r, i) => r.classList.toggle("current", i === k));
  }
  const lapRows = [];
  const lapBody = $("laps").querySelector("tbody");
  laps.forEach((l, i) => {
    const tr = el("tr");
    const sure = l.style && l.style_probability !== undefined && l.style_probability !== null ? ` (${fmt(l.style_probability, 2)})` : "";
    const why = l.unlike ? "unlike the library" : l.arms_disagree ? "the arms disagree" : "unsure";
    const style = (l.style && l.style + sure) || (l.candidates && l.candidates.length ? why + ": " + l.candidates.map((c) => `${c.style} ${fmt(c.probability, 2)}`).join(" or ") : R.style || "–");
    tr.append(el("td", {}, String(i + 1)), el("td", {}, `${fmt(l.t0, 1)}–${fmt(l.t1, 1)}`), el("td", { class: "l" }, style),
      el("td", {}, l.strokes === undefined ? "–" : String(l.strokes)), el("td", {}, fmt(l.cycle_rate_cpm, 1)),
      el("td", {}, fmt(l.stroke_rate_spm, 1)), el("td", {}, fmt(l.distance_per_stroke_m, 2)));
    tr.onclick = () => seek(l.t0);
    lapBody.append(tr); lapRows.push(tr);
  });
  if (!laps.length) {
    const tr = el("tr"); tr.append(el("td", { class: "l muted", colspan: "7" }, "no laps in the report")); lapBody.append(tr);
  }
  // stroke rate per lap
  (function ratePlot() {
    const svg = $("rates"), NS = "http://www.w3.org/2000/svg";
    const rates = laps.map((l) => l.stroke_rate_spm).filter((v) => v !== null && v !== undefined);
    if (!rates.length) { svg.style.display = "none"; return; }
    const W = 600, H = 150, top = Math.ceil((Math.max(...rates) * 1.15) / 10) * 10, bw = Math.min(60, (W - 50) / laps.length);
    svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    const mk = (tag, a, text) => { const e = document.createElementNS(NS, tag); for (const [k, v] of Object.entries(a)) e.setAttribute(k, v); if (text) e.textContent = text; svg.append(e); return e; };
    mk("text", { x: 2, y: 12 }, "strokes/min");
    for (const v of [0, top / 2, top]) { const y = H - 20 - (v / top) * (H - 40); mk("line", { x1: 40, x2: W, y1: y, y2: y, stroke: "#e8eaed" }); mk("text", { x: 34, y: y + 4, "text-anchor": "end" }, String(v)); }
    laps.forEach((l, i) => {
      const v = l.stroke_rate_spm; const x = 45 + i * bw;
      if (v !== null && v !== undefined) {
        const hgt = (v / top) * (H - 40);
        const r = mk("rect", { x: x + bw * 0.15, y: H - 20 - hgt, width: bw * 0.7, height: hgt, fill: "#1a73e8", rx: 2 });
        r.style.cursor = "pointer"; r.addEventListener("click", () => seek(l.t0));
        mk("title", {}, `lap ${i + 1}: ${fmt(v, 1)} strokes/min`); r.append(svg.lastChild);
      }
      if (laps.length <= 40 || i % Math.ceil(laps.length / 40) === 0) mk("text", { x: x + bw / 2, y: H - 6, "text-anchor": "middle" }, String(i + 1));
    });
  })();
  // every segment
  const allBody = document.querySelector("#allSegments tbody");
  let count = 0;
  for (const p of PARTS) {
    (matches[p] || []).forEach((m, i) => {
      const tr = el("tr");
      const c = el("td", {}, fmt(m.confidence, 2)); if (m.confidence !== null && m.confidence < 0.5) c.className = "low";
      tr.append(el("td", { class: "l" }, PART_NAME[p]), el("td", {}, String(i + 1)), el("td", {}, `${fmt(m.t0, 2)}–${fmt(m.t1, 2)}`),
        el("td", { class: "l" }, m.segment_id || "–"), el("td", { class: "l" }, m.subject || "–"), el("td", { class: "l" }, m.condition || "–"),
        el("td", { class: "l" }, m.stroke || "–"), el("td", {}, fmt(m.distance, 2)), c);
      tr.onclick = () => seek(Math.max(m.t0, T0));
      allBody.append(tr); count++;
    });
  }
  document.querySelector("#allSegments summary").textContent = `Every segment and its evidence (${count})`;
  if (!count) $("allSegments").style.display = "none";

  if (!Object.keys(matches).length) $("now").closest("section").style.display = "none";
  if (!Object.keys(R).length) $("laps").closest("section").style.display = "none"; // no report: no laps to say
  // the mean error per bone of each body scored against the truth
  if (D.errors.length) {
    const box = $("boneErrors"), head = box.querySelector("thead"), body = box.querySelector("tbody");
    const hr = el("tr"); hr.append(el("th", { class: "l" }, "bone"));
    for (const e of D.errors) hr.append(el("th", {}, e.name));
    head.append(hr);
    D.bones.forEach(([bone], k) => {
      const tr = el("tr"); tr.append(el("td", { class: "l" }, bone.replaceAll("_", " ")));
      for (const e of D.errors) tr.append(el("td", {}, fmt(e.per_bone_deg[k], 1)));
      body.append(tr);
    });
    const all = el("tr"); all.append(el("td", { class: "l" }, "all bones"));
    for (const e of D.errors) all.append(el("td", {}, fmt(e.mean_deg, 1)));
    body.append(all);
    box.hidden = false;
  }
  window.addEventListener("resize", resize);
  resize();
  setFrame(0);
})();
