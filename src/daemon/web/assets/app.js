// The buyofu console: one WebSocket speaking the daemon's JSON lines (docs/PROTOCOL.md),
// a 2D-canvas figure of the 15 sites, and the views Rig, Takes, Take, Search, Dictionary.
// Text from the daemon is only ever set as textContent.
"use strict";

const SITES = ["head", "chest", "waist", "right_upper_arm", "right_forearm", "right_hand",
  "left_upper_arm", "left_forearm", "left_hand", "right_thigh", "right_shin", "right_foot",
  "left_thigh", "left_shin", "left_foot"];
const PARTS = ["head", "right_arm", "left_arm", "trunk", "legs"];
const LEG_SITES = new Set(["right_thigh", "right_shin", "right_foot", "left_thigh", "left_shin", "left_foot"]);
const BONES = [["head", "chest"], ["chest", "waist"], ["chest", "right_upper_arm"],
  ["right_upper_arm", "right_forearm"], ["right_forearm", "right_hand"], ["chest", "left_upper_arm"],
  ["left_upper_arm", "left_forearm"], ["left_forearm", "left_hand"], ["waist", "right_thigh"],
  ["right_thigh", "right_shin"], ["right_shin", "right_foot"], ["waist", "left_thigh"],
  ["left_thigh", "left_shin"], ["left_shin", "left_foot"]];
const FPS = 30;

const $ = (id) => document.getElementById(id);
function el(tag, text, cls) {
  const e = document.createElement(tag);
  if (text !== undefined && text !== null) e.textContent = String(text);
  if (cls) e.className = cls;
  return e;
}
function say(id, text, bad) {
  const m = $(id);
  m.textContent = text;
  m.classList.toggle("bad", !!bad);
}

// ---------------------------------------------------------------- connection

const conn = {
  ws: null, nextId: 1, pending: new Map(), control: false, open: false,
  token: null, onPush: [], onOpen: [],
};

function takeToken() {
  const m = location.hash.match(/token=([0-9a-fA-F]+)/);
  if (m) {
    sessionStorage.setItem("buyofu-token", m[1]);
    history.replaceState(null, "", location.pathname + location.search);
  }
  conn.token = sessionStorage.getItem("buyofu-token");
}

function connect() {
  const url = "ws://" + location.host + "/ws" + (conn.token ? "?token=" + encodeURIComponent(conn.token) : "");
  const ws = new WebSocket(url);
  conn.ws = ws;
  ws.onmessage = (ev) => {
    let v;
    try { v = JSON.parse(ev.data); } catch (e) { return; }
    if (v.class === "VERSION") {
      conn.open = true;
      conn.control = v.control === true;
      showConn();
      for (const f of conn.onOpen) f();
      return;
    }
    if (v.id !== undefined && conn.pending.has(v.id) && v.class !== "PROGRESS") {
      const p = conn.pending.get(v.id);
      conn.pending.delete(v.id);
      if (v.class === "ERROR") p.reject(v); else p.resolve(v);
      return;
    }
    if (v.class === "ERROR" && v.code === "unauthorized" && v.id === undefined) {
      sessionStorage.removeItem("buyofu-token");
      conn.token = null;
      showConn("the token is not this daemon's");
      return;
    }
    for (const f of conn.onPush) f(v);
  };
  ws.onclose = () => {
    conn.open = false;
    for (const p of conn.pending.values()) p.reject({ code: "closed", message: "the connection closed" });
    conn.pending.clear();
    showConn();
    setTimeout(connect, 1000);
  };
  ws.onerror = () => {};
}

function showConn(note) {
  const c = $("conn");
  if (!conn.open) {
    c.textContent = "not connected: retrying";
    c.className = "bad";
  } else {
    c.textContent = conn.control ? "connected · control" : "connected · query only" + (note ? " (" + note + ")" : "");
    c.className = conn.control ? "ok" : "";
  }
  $("token-form").hidden = !conn.open || conn.control;
  document.body.classList.toggle("no-control", !conn.control);
}

/** Sends a request; resolves with its reply, rejects with its ERROR. */
function call(cmd, args) {
  return new Promise((resolve, reject) => {
    if (!conn.open) { reject({ code: "closed", message: "not connected" }); return; }
    const id = conn.nextId++;
    conn.pending.set(id, { resolve, reject });
    conn.ws.send(JSON.stringify(Object.assign({ cmd, id }, args || {})));
  });
}

function errText(e) {
  return e && e.message ? (e.code ? e.code + ": " : "") + e.message : String(e);
}

// ---------------------------------------------------------------- figure

/** A 2D-canvas view of the 15 sites, orbiting about their centre. */
class Figure {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.reset();
    this.sites = null;
    this.dirty = true;
    this.centre = null;
    let drag = null;
    canvas.addEventListener("pointerdown", (e) => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener("pointerup", () => { drag = null; });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      this.orbit((e.clientX - drag[0]) * 0.01, (e.clientY - drag[1]) * 0.01);
      drag = [e.clientX, e.clientY];
    });
    canvas.addEventListener("wheel", (e) => { e.preventDefault(); this.zoom(e.deltaY > 0 ? 1.1 : 1 / 1.1); }, { passive: false });
    canvas.addEventListener("keydown", (e) => {
      const k = { ArrowLeft: [-0.1, 0], ArrowRight: [0.1, 0], ArrowUp: [0, -0.1], ArrowDown: [0, 0.1] }[e.key];
      if (k) { this.orbit(k[0], k[1]); e.preventDefault(); }
      else if (e.key === "+" || e.key === "=") this.zoom(1 / 1.1);
      else if (e.key === "-") this.zoom(1.1);
      else if (e.key === "0") { this.reset(); this.dirty = true; }
    });
  }
  reset() { this.yaw = -2.2; this.pitch = 0.25; this.dist = 3.2; }
  orbit(dy, dp) {
    this.yaw += dy;
    this.pitch = Math.max(-1.4, Math.min(1.4, this.pitch + dp));
    this.dirty = true;
  }
  zoom(f) { this.dist = Math.max(0.8, Math.min(20, this.dist * f)); this.dirty = true; }

  /** Takes one frame's samples (as in FRAME and in a motion's frames) into world
   *  coordinates: x forward, y left, z up. */
  set(sensors, kind) {
    if (!sensors) { this.sites = null; this.dirty = true; return; }
    const pts = [];
    let lift = 0;
    if (kind === "standardized") {
      // Head, arms and trunk are relative to the waist sensor, legs to the floor below it:
      // the upper body is lifted to the thighs' height to draw one figure.
      const th = sensors.filter((s) => s.valid && (s.site === "right_thigh" || s.site === "left_thigh"));
      lift = th.length ? th.reduce((a, s) => a + s.pos[2], 0) / th.length + 0.08 : 0.9;
    }
    for (const s of sensors) {
      const p = s.pos || [0, 0, 0];
      let w;
      if (kind === "standardized") w = [p[0], p[1], p[2] + (LEG_SITES.has(s.site) ? 0 : lift)];
      else w = [p[0], -p[1], -p[2]];
      pts.push({ site: s.site, valid: !!s.valid && !!s.pos, saturated: !!s.saturated, w });
    }
    this.sites = pts;
    const v = pts.filter((p) => p.valid);
    if (v.length) {
      const c = [0, 1, 2].map((i) => v.reduce((a, p) => a + p.w[i], 0) / v.length);
      this.centre = this.centre ? this.centre.map((x, i) => x + 0.1 * (c[i] - x)) : c;
      this.floor = Math.min(...v.map((p) => p.w[2]));
    }
    this.dirty = true;
  }

  project(w) {
    const c = this.centre || [0, 0, 0];
    const cp = Math.cos(this.pitch), sp = Math.sin(this.pitch), cy = Math.cos(this.yaw), sy = Math.sin(this.yaw);
    const eye = [c[0] + this.dist * cp * cy, c[1] + this.dist * cp * sy, c[2] + this.dist * sp];
    const f = [-cp * cy, -cp * sy, -sp];
    const r = [f[1], -f[0], 0].map((x) => x / Math.hypot(f[0], f[1]));
    const u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]];
    const d = [w[0] - eye[0], w[1] - eye[1], w[2] - eye[2]];
    const z = d[0] * f[0] + d[1] * f[1] + d[2] * f[2];
    if (z < 0.05) return null;
    const F = this.canvas.height * 1.2;
    return [this.canvas.width / 2 + F * (d[0] * r[0] + d[1] * r[1] + d[2] * r[2]) / z,
      this.canvas.height / 2 - F * (d[0] * u[0] + d[1] * u[1] + d[2] * u[2]) / z, z];
  }

  draw() {
    if (!this.dirty) return;
    this.dirty = false;
    const g = this.ctx, W = this.canvas.width, H = this.canvas.height;
    g.fillStyle = "#101418";
    g.fillRect(0, 0, W, H);
    if (!this.sites) {
      g.fillStyle = "#9aa5b1";
      g.font = "20px sans-serif";
      g.fillText("no frame yet", 20, 36);
      return;
    }
    const c = this.centre || [0, 0, 0];
    g.strokeStyle = "#2a333c";
    g.lineWidth = 1;
    for (let i = -5; i <= 5; i++) {
      for (const [a, b] of [[[i / 2, -2.5], [i / 2, 2.5]], [[-2.5, i / 2], [2.5, i / 2]]]) {
        const p = this.project([c[0] + a[0], c[1] + a[1], this.floor]);
        const q = this.project([c[0] + b[0], c[1] + b[1], this.floor]);
        if (p && q) { g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke(); }
      }
    }
    const by = new Map(this.sites.map((s) => [s.site, s]));
    g.lineWidth = 4;
    for (const [a, b] of BONES) {
      const sa = by.get(a), sb = by.get(b);
      if (!sa || !sb || !sa.valid || !sb.valid) continue;
      const p = this.project(sa.w), q = this.project(sb.w);
      if (!p || !q) continue;
      g.strokeStyle = "#c8d1da";
      g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke();
    }
    for (const s of this.sites) {
      const p = this.project(s.valid ? s.w : c);
      if (!p) continue;
      g.fillStyle = !s.valid ? "#e5484d" : s.saturated ? "#f5a524" : "#46a758";
      g.beginPath();
      g.arc(p[0], p[1], Math.max(4, 40 / p[2]), 0, 2 * Math.PI);
      g.fill();
    }
  }
}

// ---------------------------------------------------------------- player

/** Plays stored frames on a figure, with a slider to scrub. */
class Player {
  constructor(box) {
    this.box = box;
    const canvas = el("canvas");
    canvas.width = 560; canvas.height = 420; canvas.tabIndex = 0;
    canvas.setAttribute("aria-label", "Playback: space plays or pauses, arrows orbit, , and . step");
    this.figure = new Figure(canvas);
    this.title = el("p", "nothing to play", "player-title");
    this.slider = el("input"); this.slider.type = "range"; this.slider.min = 0; this.slider.max = 0; this.slider.value = 0;
    this.slider.setAttribute("aria-label", "Frame");
    this.btn = el("button", "Play"); this.btn.type = "button";
    this.label = el("span", "", "player-frame");
    const row = el("div", null, "row");
    row.append(this.btn, this.slider, this.label);
    box.append(this.title, canvas, row);
    this.frames = []; this.kind = "raw"; this.i = 0; this.playing = false; this.last = 0;
    this.btn.addEventListener("click", () => this.toggle());
    this.slider.addEventListener("input", () => { this.playing = false; this.show(Number(this.slider.value)); });
    canvas.addEventListener("keydown", (e) => {
      if (e.key === " ") { this.toggle(); e.preventDefault(); }
      else if (e.key === ",") { this.playing = false; this.show(this.i - 1); }
      else if (e.key === ".") { this.playing = false; this.show(this.i + 1); }
    });
    players.push(this);
  }
  load(title, frames, kind) {
    this.title.textContent = title;
    this.frames = frames; this.kind = kind; this.figure.centre = null;
    this.slider.max = Math.max(0, frames.length - 1);
    this.box.dataset.first = frames.length ? frames[0].seq : "";
    this.box.dataset.last = frames.length ? frames[frames.length - 1].seq : "";
    this.show(0);
    this.playing = frames.length > 1; this.btn.textContent = this.playing ? "Pause" : "Play";
  }
  toggle() {
    if (this.i >= this.frames.length - 1) this.show(0);
    this.playing = !this.playing; this.btn.textContent = this.playing ? "Pause" : "Play";
  }
  show(i) {
    if (!this.frames.length) return;
    this.i = Math.max(0, Math.min(this.frames.length - 1, i));
    const f = this.frames[this.i];
    this.figure.set(f.sensors, this.kind);
    this.slider.value = this.i;
    this.label.textContent = "frame " + f.seq + " (" + (this.i + 1) + " of " + this.frames.length + ")";
    this.box.dataset.seq = f.seq;
  }
  tick(now) {
    if (this.playing && now - this.last >= 1000 / FPS) {
      this.last = now;
      if (this.i >= this.frames.length - 1) { this.playing = false; this.btn.textContent = "Play"; }
      else this.show(this.i + 1);
    }
    this.figure.draw();
  }
}
const players = [];

/** The frames of a CSV export (README, Files from other tools) as motion frames. */
function framesOfCsv(text) {
  const out = [];
  for (const line of text.split("\n")) {
    if (!line || line[0] === "#" || line.startsWith("seq,")) continue;
    const f = line.split(",");
    const sensors = SITES.map((site, k) => {
      const o = 2 + 7 * k;
      if (f[o] === "" || f[o] === undefined) return { site, valid: false };
      return { site, valid: true, pos: [Number(f[o]), Number(f[o + 1]), Number(f[o + 2])] };
    });
    out.push({ seq: Number(f[0]), sensors });
  }
  return out;
}

/** Frames [from, to) of a take, raw, through `export` (in pages). */
async function takeFrames(take, from, to) {
  let text = "", offset = 0;
  for (;;) {
    const args = { take, format: "csv", frame: "raw", offset };
    if (from !== undefined) { args.from = from; args.to = to; }
    const r = await call("export", args);
    const f = r.files[0];
    text += f.text;
    if (f.next === null) break;
    offset = f.next;
  }
  return framesOfCsv(text);
}

/** A basic motion's own frames, raw. */
async function motionFrames(id) {
  const r = await call("motion", { motion: id, frames: "raw" });
  return { motion: r.motion, frames: r.frames };
}

function download(file, text) {
  const a = el("a");
  a.href = URL.createObjectURL(new Blob([text], { type: "text/plain" }));
  a.download = file;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 1000);
}

// ---------------------------------------------------------------- views

const views = ["rig", "takes", "take", "search", "dictionary"];
let current = "rig";
function showView(name) {
  current = name;
  for (const v of views) $("view-" + v).hidden = v !== name;
  for (const b of document.querySelectorAll("nav button")) b.setAttribute("aria-current", b.dataset.view === name ? "page" : "false");
  if (!conn.open) return;
  if (name === "takes") refreshTakes();
  if (name === "take") refreshTakeSelect();
  if (name === "dictionary") refreshDictionary();
  if (name === "search") refreshWords();
}

// Rig: the live figure, the link and the notices.
const rig = { figure: null, count: 0, kind: "raw" };

function watch() {
  call("watch", { frames: rig.kind, motions: true }).catch((e) => notice("watch: " + errText(e), true));
}

function onFrame(v) {
  rig.count++;
  rig.figure.set(v.sensors, v.kind);
  rig.figure.canvas.dataset.kind = v.kind;
  $("rig-frame").textContent = String(rig.count);
  $("rig-take").textContent = v.take === null ? "between takes" : v.take + ", frame " + v.seq;
  const s = v.sensors || [];
  $("rig-valid").textContent = s.filter((x) => x.valid).length + " of " + s.length;
}

function notice(text, bad) {
  const li = el("li", new Date().toLocaleTimeString() + " " + text, bad ? "bad" : "");
  const log = $("notices");
  log.prepend(li);
  while (log.children.length > 50) log.lastChild.remove();
}

async function refreshDevices() {
  if (!conn.open) return;
  try {
    const d = (await call("devices")).devices[0];
    if (!d) return;
    $("link-device").textContent = d.protocol + " on " + d.port + (d.connected ? ", connected" : ", not connected");
    $("link-device").className = d.connected ? "" : "bad";
    $("link-rate").textContent = d.frame_rate.toFixed(1) + " fps (configured " + d.configured_fps + ")";
    $("link-util").textContent = (100 * d.link_utilization).toFixed(1) + " %";
    $("link-discarded").textContent = String(d.discarded_bytes);
    $("link-rejected").textContent = String(d.rejected_records);
    $("link-reconnects").textContent = String(d.reconnects);
  } catch (e) { /* the next poll tries again */ }
}

// Takes: the list and the operator's commands.
let latestMotion = null;

async function refreshTakes() {
  try {
    const r = await call("takes");
    const body = $("takes-body");
    body.replaceChildren();
    for (const t of r.takes.slice().reverse()) {
      const tr = el("tr");
      tr.dataset.take = t.id;
      for (const x of [t.id, t.actor, t.label || "", t.state, t.frames, t.started, t.calibrated ? "yes" : "no"]) tr.append(el("td", x));
      const td = el("td");
      const open = el("button", "Open"); open.type = "button";
      open.addEventListener("click", () => { takeView.take = t.id; showView("take"); });
      td.append(open);
      if (t.state !== "discarded") {
        const dis = el("button", "Discard", "control"); dis.type = "button";
        dis.addEventListener("click", () => control("take.discard", { take: t.id }, "discarded take " + t.id));
        td.append(dis);
      }
      tr.append(td);
      body.append(tr);
    }
  } catch (e) { say("takes-msg", errText(e), true); }
}

async function control(cmd, args, done) {
  try {
    const r = await call(cmd, args);
    say("takes-msg", typeof done === "function" ? done(r) : done);
    refreshTakes();
    return r;
  } catch (e) {
    say("takes-msg", errText(e), true);
    return null;
  }
}

function mark() {
  return control("mark", {}, (r) => "boundary at frame " + r.seq + " of take " + r.take + ": motions " + r.motions.join(", "));
}

function onMotion(m) {
  latestMotion = m;
  $("latest-motion").textContent = "#" + m.id + " " + m.part + " frames " + m.frames[0] + "–" + m.frames[1] + (m.name ? " “" + m.name + "”" : "");
  if (current === "take" && takeView.take === m.take) loadTake();
}

// Take: the timeline of basic motions, naming, playback.
const takeView = { take: null, motions: [], selected: null, player: null, frames: 0 };

async function refreshTakeSelect() {
  try {
    const r = await call("takes");
    const sel = $("take-select");
    sel.replaceChildren();
    for (const t of r.takes) {
      const o = el("option", "take " + t.id + " · " + t.actor + (t.label ? " · " + t.label : "") + " · " + t.state);
      o.value = t.id;
      sel.append(o);
    }
    if (takeView.take === null && r.takes.length) takeView.take = r.takes[r.takes.length - 1].id;
    if (takeView.take !== null) sel.value = String(takeView.take);
    const t = r.takes.find((x) => x.id === takeView.take);
    takeView.frames = t ? t.frames : 0;
    $("take-info").textContent = t ? t.frames + " frames, " + t.state : "no takes yet";
    loadTake();
  } catch (e) { say("take-msg", errText(e), true); }
}

async function loadTake() {
  if (takeView.take === null) return;
  const all = [];
  let cursor = null;
  try {
    for (;;) {
      const args = { take: takeView.take, limit: 1000 };
      if (cursor !== null) args.cursor = cursor;
      const r = await call("motions", args);
      all.push(...r.motions);
      if (r.next === null) break;
      cursor = r.next;
    }
  } catch (e) { say("take-msg", errText(e), true); return; }
  takeView.motions = all;
  const end = Math.max(takeView.frames, ...all.map((m) => m.frames[1]), 1);
  const tl = $("timeline");
  tl.replaceChildren();
  for (const part of PARTS) {
    const row = el("div", null, "lane");
    row.append(el("span", part, "lane-name"));
    const track = el("div", null, "track");
    for (const m of all.filter((x) => x.part === part)) {
      const b = el("button", m.name || "#" + m.id, "motion " + m.source);
      b.type = "button";
      b.dataset.motion = m.id;
      b.title = "#" + m.id + " frames " + m.frames[0] + "–" + m.frames[1] + " (" + m.source + ")" + (m.name ? ": " + m.name : "");
      b.style.left = (100 * m.frames[0] / end) + "%";
      b.style.width = Math.max(0.5, 100 * (m.frames[1] - m.frames[0]) / end) + "%";
      if (takeView.selected && takeView.selected.id === m.id) b.classList.add("selected");
      b.addEventListener("click", () => selectMotion(m));
      track.append(b);
    }
    row.append(track);
    tl.append(row);
  }
  const legend = el("p", "sources: ", "legend");
  for (const s of ["supplied", "detected", "label"]) legend.append(el("span", s, "motion " + s));
  tl.append(legend);
}

async function selectMotion(m) {
  takeView.selected = m;
  for (const b of document.querySelectorAll("#timeline .motion")) b.classList.toggle("selected", b.dataset.motion === String(m.id));
  $("motion-info").textContent = "#" + m.id + " " + m.part + " frames " + m.frames[0] + "–" + m.frames[1] + " (" + m.source + ")";
  $("motion-name").value = m.name || "";
  $("motion-name").focus();
  try {
    const r = await motionFrames(m.id);
    takeView.player.load("motion #" + m.id + ": frames " + m.frames[0] + "–" + m.frames[1], r.frames, "raw");
  } catch (e) { say("take-msg", errText(e), true); }
}

// Search: completion, hits, playback, export.
let words = [];
async function refreshWords() {
  try { words = (await call("words")).words.map((w) => w.word); } catch (e) { words = []; }
  complete();
}

function complete() {
  const v = $("search-name").value;
  const m = v.match(/^(.*?)([A-Za-z]*)$/);
  const stem = m[1], part = m[2].toLowerCase();
  const list = $("search-words");
  list.replaceChildren();
  for (const w of words.filter((x) => x.startsWith(part)).slice(0, 30)) {
    const o = el("option"); o.value = stem + w.charAt(0).toUpperCase() + w.slice(1); list.append(o);
  }
}

let searchPlayer = null;
async function search() {
  const name = $("search-name").value.trim();
  if (!name) return;
  const args = { name, part: $("search-part").value, mode: $("search-mode").value.trim() || "nearest" };
  const body = $("hits-body");
  body.replaceChildren();
  say("search-msg", "searching…");
  try {
    const r = await call("search", args);
    say("search-msg", r.hits.length + " hits for “" + r.name + "” (" + r.part + ", " + r.mode + ")" + (r.truncated ? ", more not shown" : ""));
    r.hits.forEach((h, i) => {
      const tr = el("tr");
      const ids = h.motion !== undefined ? [h.motion] : Array.isArray(h.motions) ? h.motions : Object.values(h.motions || {});
      tr.dataset.take = h.take; tr.dataset.from = h.frames[0]; tr.dataset.to = h.frames[1];
      tr.dataset.motion = h.motion !== undefined ? h.motion : "";
      const cells = [i + 1, h.motion !== undefined ? "#" + h.motion : ids.map((x) => "#" + x).join(" "),
        h.take, h.frames[0] + "–" + h.frames[1], h.distance, h.name || ""];
      for (const x of cells) tr.append(el("td", x));
      const td = el("td");
      const play = el("button", "Play"); play.type = "button";
      play.addEventListener("click", () => playHit(h));
      const exp = el("button", "Export BVH"); exp.type = "button";
      exp.addEventListener("click", () => exportHit(h, ids));
      td.append(play, exp);
      tr.append(td);
      body.append(tr);
    });
    if (r.hits.length) body.querySelector("button").focus();
  } catch (e) { say("search-msg", errText(e), true); }
}

async function playHit(h) {
  try {
    const frames = h.motion !== undefined ? (await motionFrames(h.motion)).frames : await takeFrames(h.take, h.frames[0], h.frames[1]);
    searchPlayer.load("take " + h.take + ", frames " + h.frames[0] + "–" + h.frames[1] + (h.name ? ": " + h.name : ""), frames, "raw");
  } catch (e) { say("search-msg", errText(e), true); }
}

async function exportHit(h, ids) {
  try {
    const args = h.motion !== undefined ? { motion: h.motion } : { take: h.take, from: h.frames[0], to: h.frames[1] };
    const r = await call("export", Object.assign({ format: "bvh" }, args));
    let text = r.files[0].text, next = r.files[0].next;
    while (next !== null) {
      const p = await call("export", Object.assign({ format: "bvh", offset: next }, args));
      text += p.files[0].text; next = p.files[0].next;
    }
    download(r.files[0].file, text);
    say("search-msg", "exported " + r.files[0].file + " (" + r.files[0].bytes + " bytes, motions " + ids.join(", ") + ")");
  } catch (e) { say("search-msg", errText(e), true); }
}

// Dictionary.
async function refreshDictionary() {
  const part = $("dict-part").value;
  try {
    const r = await call("dictionary", part ? { part } : {});
    $("dict-info").textContent = r.entries.length + " entries, threshold " + r.threshold + " levels²";
    const body = $("dict-body");
    body.replaceChildren();
    for (const e of r.entries) {
      const tr = el("tr");
      for (const x of [e.part, e.words.join(" + "), e.count, e.formed]) tr.append(el("td", x));
      tr.append(el("td", e.partial, "key"));
      body.append(tr);
    }
  } catch (e) { $("dict-info").textContent = errText(e); }
}

// ---------------------------------------------------------------- wiring

function typing(e) {
  const t = e.target;
  return t instanceof HTMLInputElement || t instanceof HTMLSelectElement || t instanceof HTMLTextAreaElement;
}

function start() {
  takeToken();
  rig.figure = new Figure($("rig-canvas"));
  players.push({ tick: () => rig.figure.draw() });
  takeView.player = new Player($("take-player"));
  searchPlayer = new Player($("search-player"));

  for (const b of document.querySelectorAll("nav button")) b.addEventListener("click", () => showView(b.dataset.view));
  document.addEventListener("keydown", (e) => {
    if (typing(e) || e.ctrlKey || e.metaKey || e.altKey) return;
    const n = "12345".indexOf(e.key);
    if (n >= 0) { showView(views[n]); e.preventDefault(); }
    else if (e.key === "m" && conn.control) { mark(); e.preventDefault(); }
  });
  $("token-form").addEventListener("submit", (e) => {
    e.preventDefault();
    const t = $("token-input").value.trim();
    if (!t) return;
    sessionStorage.setItem("buyofu-token", t);
    conn.token = t;
    $("token-input").value = "";
    conn.ws.close();
  });
  $("rig-kind").addEventListener("change", () => { rig.kind = $("rig-kind").value; rig.figure.centre = null; watch(); });

  const actor = () => ({ actor: $("take-actor").value.trim() });
  $("btn-calibrate").addEventListener("click", () => {
    say("takes-msg", "calibrating: the performer stands still…");
    control("calibrate", actor(), (r) => "calibrated " + r.actor + " at " + r.calibrated);
  });
  $("take-form").addEventListener("submit", (e) => {
    e.preventDefault();
    const args = actor();
    const label = $("take-label").value.trim();
    if (label) args.label = label;
    control("take.start", args, (r) => "take " + r.take + " started" + (r.warning ? ": " + r.warning : ""));
  });
  $("btn-stop").addEventListener("click", () => control("take.stop", {}, (r) => "take " + r.take + " stopped: " + r.frames + " frames, " + r.motions + " motions"));
  $("btn-mark").addEventListener("click", mark);
  $("latest-form").addEventListener("submit", (e) => {
    e.preventDefault();
    if (!latestMotion) { say("takes-msg", "no motion stored since the page opened", true); return; }
    const id = latestMotion.id;
    control("name", { motion: id, name: $("latest-name").value.trim() }, (r) => "motion " + id + " named “" + r.name + "”");
  });

  $("take-select").addEventListener("change", () => { takeView.take = Number($("take-select").value); takeView.selected = null; refreshTakeSelect(); });
  $("btn-play-take").addEventListener("click", async () => {
    if (takeView.take === null || !takeView.frames) return;
    say("take-msg", "loading the take's frames…");
    try {
      const frames = await takeFrames(takeView.take);
      takeView.player.load("take " + takeView.take + ": all " + frames.length + " frames", frames, "raw");
      say("take-msg", "");
    } catch (e) { say("take-msg", errText(e), true); }
  });
  $("motion-form").addEventListener("submit", async (e) => {
    e.preventDefault();
    const m = takeView.selected;
    if (!m) return;
    try {
      const r = await call("name", { motion: m.id, name: $("motion-name").value.trim() });
      say("take-msg", "motion " + m.id + " named “" + r.name + "”");
      loadTake();
    } catch (err) { say("take-msg", errText(err), true); }
  });

  $("search-name").addEventListener("input", complete);
  $("search-form").addEventListener("submit", (e) => { e.preventDefault(); search(); });
  $("dict-part").addEventListener("change", refreshDictionary);

  conn.onOpen.push(() => { watch(); refreshDevices(); showView(current); });
  conn.onPush.push((v) => {
    if (v.class === "FRAME") onFrame(v);
    else if (v.class === "MOTION" && v.motion) onMotion(v.motion);
    else if (v.class === "DEVICE") {
      notice("device " + v.event + " (" + v.port + ")" + (v.reason ? ": " + v.reason : v.detail ? ": " + v.detail : ""), v.event === "lost");
      refreshDevices();
    } else if (v.class === "LAG") notice("the page fell behind: " + v.dropped + " events skipped", true);
  });
  setInterval(refreshDevices, 1000);
  setInterval(() => { if (conn.open && current === "takes") refreshTakes(); }, 3000);
  const frame = (now) => { for (const p of players) p.tick(now); requestAnimationFrame(frame); };
  requestAnimationFrame(frame);
  showView("rig");
  showConn();
  connect();
}

document.addEventListener("DOMContentLoaded", start);
