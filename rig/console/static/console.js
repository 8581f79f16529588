// The rig serve page: plain JS, no build step, no library. It draws what GET /api/state
// and WS /ws give, and sends every change to the API (docs/console.md).
"use strict";
const $ = (s) => document.querySelector(s);
const DOORS = ["x_min", "x_max", "y_min", "y_max"];
let token = sessionStorage.getItem("rig-token") || new URLSearchParams(location.search).get("token") || "";
let state = null, ws = null, built = "", logSeq = 0, latest = null, drawing = false;
const LOG_MS = 500;           // the log is fetched at most this often
let shown = { preview: -1, map: -1 };
const loading = { preview: false, map: false };
const active = new Set();          // inputs being dragged: not overwritten by pushes

// -- talking to the server ------------------------------------------------------------
function authed(url) {
  if (!token) return url;
  return url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token);
}
async function api(method, path, body) {
  const opt = { method, headers: {} };
  if (token) opt.headers["Authorization"] = "Bearer " + token;
  if (body !== undefined) { opt.headers["Content-Type"] = "application/json"; opt.body = JSON.stringify(body); }
  const r = await fetch(path, opt);
  if (r.status === 401) { askToken("the token was refused"); throw new Error("401"); }
  const data = await r.json().catch(() => ({}));
  if (!r.ok) { toast(data.detail || (r.status + " " + r.statusText)); throw new Error(data.detail); }
  return data;
}
function toast(text) {
  const t = $("#error"); t.textContent = text; t.hidden = false;
  clearTimeout(toast.timer); toast.timer = setTimeout(() => (t.hidden = true), 6000);
}
function askToken(note) {
  $("#token-note").textContent = note || "";
  const d = $("#token-dialog"); if (!d.open) d.showModal();
}
$("#token-form").addEventListener("submit", () => {
  token = $("#token-input").value.trim(); sessionStorage.setItem("rig-token", token); connect();
});

// One request in flight per key, the newest value wins (a fader drag never queues).
// settled(): once every fader change sent so far has been answered, so that a cue recorded
// right after a fader move records the moved fader (the record request must not overtake it).
const senders = {};
function send(key, path, body) {
  const s = senders[key] || (senders[key] = { busy: false, next: null, running: Promise.resolve() });
  s.next = { path, body };
  if (s.busy) return;
  s.busy = true;
  s.running = (async () => {
    while (s.next) {
      const job = s.next; s.next = null;
      try { await api("POST", job.path, job.body); } catch (e) { /* shown by api() */ }
    }
    s.busy = false;
  })();
}
function settled() { return Promise.all(Object.values(senders).map((s) => s.running)); }

function connect() {
  if (ws) { ws.onclose = null; ws.close(); }
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(authed(proto + "//" + location.host + "/ws"));
  ws.onopen = () => { $("#conn").textContent = "live"; $("#conn").className = "pill ok"; };
  ws.onmessage = (ev) => {   // only the newest state is drawn, once per animation frame
    latest = ev.data;
    if (!drawing) { drawing = true; requestAnimationFrame(() => { drawing = false; render(JSON.parse(latest)); }); }
  };
  ws.onclose = () => {
    $("#conn").textContent = "disconnected"; $("#conn").className = "pill bad";
    fetch(authed("/api/state")).then((r) => {
      if (r.status === 401) askToken(token ? "the token was refused" : "");
      else setTimeout(connect, 1000);
    }).catch(() => setTimeout(connect, 1000));
  };
}

// -- lamps ----------------------------------------------------------------------------
function slider(cls, min, max, step, onInput) {
  const i = document.createElement("input");
  Object.assign(i, { type: "range", min, max, step }); i.className = cls;
  i.addEventListener("pointerdown", () => active.add(i));
  i.addEventListener("pointerup", () => active.delete(i));
  i.addEventListener("blur", () => active.delete(i));
  i.addEventListener("input", () => onInput(parseFloat(i.value)));
  return i;
}
function lampPath(name) {
  return state.blind ? `/api/cues/${encodeURIComponent(state.blind.cue)}/lamps/${encodeURIComponent(name)}`
                     : `/api/lamps/${encodeURIComponent(name)}`;
}
function buildLamp(name, L) {
  const div = document.createElement("div");
  div.className = "lamp"; div.id = "lamp-" + name; div.dataset.lamp = name;
  const patched = !!L.device || !state.patched;
  const level = slider("level", 0, 1, 0.001, (v) => {
    div.querySelector(".level-value").textContent = v.toFixed(3);
    send("lamp:" + name, lampPath(name), { level: v });
  });
  level.disabled = !patched; level.title = patched ? "level" : "not patched to any device";
  const park = document.createElement("button"); park.className = "park"; park.textContent = "park";
  park.addEventListener("click", () => {
    const L2 = state.lamps[name];
    if (L2.parked !== null) api("DELETE", `/api/lamps/${encodeURIComponent(name)}/park`).catch(() => {});
    else api("POST", `/api/lamps/${encodeURIComponent(name)}/park`, { level: L2.level }).catch(() => {});
  });
  div.innerHTML = `<span class="name">${name}</span>`;
  div.append(level);
  const val = document.createElement("span"); val.className = "level-value"; div.append(val);
  const sub = document.createElement("span"); sub.className = "sub reported"; div.append(sub);
  div.append(park);
  const dev = L.device || {};
  if (L.cone_deg !== null && (dev.cone_range_deg || !state.patched)) {
    const [lo, hi] = dev.cone_range_deg || [1, 60];
    div.append(control(name, "cone", "cone °", lo, hi, 0.1, (v) => ({ cone_deg: v })));
  }
  if (L.doors_deg !== null && (dev.doors_range_deg || !state.patched)) {
    const [lo, hi] = dev.doors_range_deg || [-90, 90];
    for (const d of DOORS)
      div.append(control(name, "door-" + d, "door " + d, lo, hi, 0.1, (v) => ({ doors_deg: { [d]: v } })));
  }
  return div;
}
function control(name, cls, label, lo, hi, step, body) {
  const row = document.createElement("div"); row.className = "ctl " + cls;
  const lab = document.createElement("label"); lab.textContent = label;
  const out = document.createElement("span"); out.className = "value";
  const s = slider(cls, lo, hi, step, (v) => { out.textContent = v.toFixed(1); send("lamp:" + name + ":" + cls, lampPath(name), body(v)); });
  row.append(lab, s, out); return row;
}
function setInput(el, v) { if (el && !active.has(el) && v !== null && v !== undefined) el.value = v; }
function reportedText(L) {
  if (!state.patched) return "twin only: nothing is sent";
  if (!L.device) return "not patched";
  const r = L.reported;
  if (!r) return L.online === false ? "offline" : `${L.device.kind}: nothing reported yet`;
  let t = `device ${r.level.toFixed(3)}`;
  if (r.cone_deg !== undefined) t += `, cone ${r.cone_deg.toFixed(1)}°`;
  if (r.doors_deg) t += `, doors ${DOORS.map((d) => r.doors_deg[d].toFixed(0)).join("/")}°`;
  t += r.moving ? " · moving" : " · settled";
  if (r.faults && r.faults.length) t += " · FAULT " + r.faults.join(", ");
  if (r.status && r.status.includes("watchdog_tripped")) t += " · WATCHDOG";
  t += L.online === false ? " · offline" : " · online";
  return t;
}
function renderLamps() {
  const names = Object.keys(state.lamps);
  const key = names.join(",") + "|" + state.patched;
  if (key !== built) {
    const box = $("#lamps"); box.textContent = "";
    for (const n of names) box.append(buildLamp(n, state.lamps[n]));
    built = key;
  }
  const blind = state.blind;
  for (const n of names) {
    const L = state.lamps[n], div = document.getElementById("lamp-" + n);
    const V = blind ? blind.lamps[n] : L;
    setInput(div.querySelector("input.level"), V.level);
    div.querySelector(".level-value").textContent = V.level.toFixed(3);
    if (V.cone_deg !== null) { setInput(div.querySelector("input.cone"), V.cone_deg);
      const o = div.querySelector(".ctl.cone .value"); if (o) o.textContent = V.cone_deg.toFixed(1); }
    if (V.doors_deg) for (const d of DOORS) {
      setInput(div.querySelector("input.door-" + d), V.doors_deg[d]);
      const o = div.querySelector(".ctl.door-" + d + " .value"); if (o) o.textContent = V.doors_deg[d].toFixed(1);
    }
    const out = L.parked !== null ? ` (parked ${L.parked.toFixed(3)})` : (L.output !== L.level ? ` → out ${L.output.toFixed(3)}` : "");
    div.querySelector(".reported").textContent = reportedText(L) + out;
    div.querySelector(".park").classList.toggle("on", L.parked !== null);
    div.classList.toggle("parked", L.parked !== null);
    div.classList.toggle("offline", L.online === false);
  }
  $("#lamps-mode").textContent = blind ? `BLIND: editing cue ${blind.cue}; the rig does not change` : "live";
}

// -- targets, pictures, cues, log ------------------------------------------------------
const fmt = (x) => (x === null || x === undefined ? "–" : x.toFixed(1));
// a sampled prediction's standard error [lx] (lux_err) to two significant digits; none when
// the prediction is exact (lux_err 0: direct, shadows) or unknown
const errText = (e) => (typeof e !== "number" || !(e > 0) ? "" :
  ` <span class="err">± ${e >= 100 ? e.toFixed(0) : e < 0.001 ? "<0.001" : e.toPrecision(2)} lx</span>`);
function renderTargets() {
  const body = $("#targets tbody"); const blind = state.blind;
  const rows = Object.entries(state.targets).map(([n, t]) => {
    const lux = blind ? blind.targets[n].lux : t.lux;
    const met = blind ? (t.wish === null || lux === null ? null : Math.abs(lux - t.wish) <= 0.01 * t.wish) : t.met;
    const m = met === null ? "–" : met ? "met" : "missed";
    return `<tr id="target-${n}"><td>${n}</td><td>${fmt(t.wish)}</td><td class="lux">${fmt(lux)}${errText(blind ? blind.targets[n].lux_err : t.lux_err)}</td>` +
           `<td class="measured">${blind ? "–" : fmt(t.measured)}</td><td class="met met-${met ? "yes" : "no"}">${m}</td></tr>`;
  });
  body.innerHTML = rows.join("");
  const tw = state.twin;
  $("#twin-note").textContent = (blind ? "BLIND · " : "") + `${tw.fidelity}${tw.coarse ? " (coarse)" : ""}` + (tw.problem ? " · " + tw.problem : "");
}
function refreshImage(kind) {
  const info = kind === "preview" ? state.preview : state.map;
  const version = info.serial;
  if (loading[kind] || version <= shown[kind] || (kind === "preview" && !info.camera) || (kind === "map" && !info.grid)) return;
  const img = document.getElementById(kind); loading[kind] = true;
  img.onload = img.onerror = () => { loading[kind] = false; shown[kind] = version; img.dataset.version = version; if (state) refreshImage(kind); };
  img.src = authed(`/api/${kind}.png?v=${version}`);
}
function renderPictures() {
  const p = state.preview, m = state.map, blind = !!state.blind;
  document.querySelectorAll(".stamp.blind").forEach((e) => (e.hidden = !blind));
  $("#preview-fig").hidden = !p.camera; $("#map-fig").hidden = !m.grid;
  fillSelect($("#camera"), p.cameras, p.camera); fillSelect($("#grid"), m.grids, m.grid);
  $("#preview-note").textContent = p.version < 0 ? "" : (p.coarse ? "coarse (dragging)" : "full");
  const s = m.stats;
  $("#map-note").textContent = s.e_avg === undefined ? "" :
    `0–${m.max_lux.toFixed(0)} lx · Emin ${s.e_min.toFixed(0)} · Eavg ${s.e_avg.toFixed(0)} · Emax ${s.e_max.toFixed(0)} · U0 ${s.u0.toFixed(2)}`;
  $("#picture-note").textContent = blind ? "BLIND: the cue being edited" : "live";
  refreshImage("preview"); refreshImage("map");
}
function fillSelect(sel, items, value) {
  const key = items.join(",");
  if (sel.dataset.items !== key) { sel.innerHTML = items.map((x) => `<option>${x}</option>`).join(""); sel.dataset.items = key; }
  if (value !== null) sel.value = value;
}
$("#camera").addEventListener("change", (e) => api("POST", "/api/view", { camera: e.target.value }).catch(() => {}));
$("#grid").addEventListener("change", (e) => api("POST", "/api/view", { grid: e.target.value }).catch(() => {}));

function renderCues() {
  const body = $("#cues tbody");
  const key = JSON.stringify([state.cues, state.cue, state.blind && state.blind.cue]);
  if (body.dataset.key === key) return;
  body.dataset.key = key; body.textContent = "";
  for (const c of state.cues) {
    const tr = document.createElement("tr"); tr.id = "cue-" + c.id;
    if (c.id === state.cue) tr.className = "current";
    if (state.blind && state.blind.cue === c.id) tr.classList.add("blinded");
    tr.innerHTML = `<td>${c.id}</td><td>${c.name}</td><td>${c.fade_s}</td><td></td>`;
    const go = document.createElement("button"); go.textContent = "GO"; go.className = "go";
    go.onclick = () => api("POST", `/api/cues/${encodeURIComponent(c.id)}/go`).catch(() => {});
    const bl = document.createElement("button"); bl.textContent = "blind"; bl.className = "blind-edit";
    bl.onclick = () => api("POST", "/api/blind", { cue: c.id }).catch(() => {});
    const del = document.createElement("button"); del.textContent = "✕"; del.title = "delete";
    del.onclick = () => confirm(`Delete cue ${c.id}?`) && api("DELETE", `/api/cues/${encodeURIComponent(c.id)}`).catch(() => {});
    tr.lastChild.append(go, bl, del); body.append(tr);
  }
}
$("#record").addEventListener("submit", (e) => {
  e.preventDefault();
  const body = { name: $("#record-name").value, fade_s: parseFloat($("#record-fade").value || "0") };
  if ($("#record-id").value.trim()) body.id = $("#record-id").value.trim();
  settled().then(() => api("POST", "/api/cues", body))
    .then(() => { $("#record-id").value = ""; $("#record-name").value = ""; }).catch(() => {});
});
$("#plan").addEventListener("click", () => {
  const wishes = {};
  document.querySelectorAll("#wishes input").forEach((i) => { if (i.value !== "") wishes[i.dataset.target] = parseFloat(i.value); });
  $("#plan-note").textContent = "planning…";
  api("POST", "/api/plan", { wishes, name: $("#plan-name").value, fade_s: parseFloat($("#plan-fade").value || "0") })
    .then((r) => ($("#plan-note").textContent = `cue ${r.cue.id}: ${r.plan.message}`))
    .catch(() => ($("#plan-note").textContent = ""));
});
async function loadBrief() {
  const b = await api("GET", "/api/brief");
  $("#wishes tbody").innerHTML = Object.entries(b.wishes).map(([n, w]) =>
    `<tr><td>${n}</td><td><input data-target="${n}" type="number" min="0" step="1" size="7" value="${w === null ? "" : w}"></td></tr>`).join("");
}
$("#live").addEventListener("click", () => api("POST", "/api/blind", { cue: null }).catch(() => {}));
$("#go").addEventListener("click", () => api("POST", "/api/go").catch(() => {}));
$("#back").addEventListener("click", () => api("POST", "/api/back").catch(() => {}));
$("#blackout").addEventListener("click", () => api("POST", "/api/blackout").catch(() => {}));
const gm = $("#gm");
gm.addEventListener("pointerdown", () => active.add(gm)); gm.addEventListener("pointerup", () => active.delete(gm));
gm.addEventListener("input", () => { $("#gm-value").textContent = Math.round(gm.value * 100) + " %"; send("gm", "/api/grand_master", { value: parseFloat(gm.value) }); });

async function renderLog() {
  if (state.log_seq <= logSeq || renderLog.busy) return;
  const wait = (renderLog.at || 0) + LOG_MS - performance.now();
  if (wait > 0) { if (!renderLog.timer) renderLog.timer = setTimeout(() => { renderLog.timer = null; renderLog(); }, wait); return; }
  renderLog.busy = true; renderLog.at = performance.now();
  try {
    const got = await api("GET", "/api/log?since=" + logSeq);
    const ol = $("#log");
    for (const e of got.entries) {
      const li = document.createElement("li"); li.className = e.kind;
      li.textContent = `${e.t.slice(11, 23)} ${e.kind.padEnd(5)} ${e.message}`;
      ol.prepend(li); logSeq = Math.max(logSeq, e.seq);
    }
    while (ol.children.length > 300) ol.lastChild.remove();
  } catch (e) { /* shown */ } finally { renderLog.busy = false; }
  if (state.log_seq > logSeq) renderLog();
}

function render(s) {
  const first = state === null; state = s;
  renderLamps(); renderTargets(); renderPictures(); renderCues(); renderLog();
  setInput(gm, s.grand_master); $("#gm-value").textContent = Math.round(s.grand_master * 100) + " %";
  $("#blackout").classList.toggle("on", s.blackout);
  $("#blind-banner").hidden = !s.blind; $("#blind-controls").hidden = !s.blind;
  if (s.blind) $("#blind-banner").textContent = "BLIND cue " + s.blind.cue;
  const f = $("#fade"); f.hidden = !s.fade;
  if (s.fade) { f.textContent = `fading to cue ${s.fade.cue}: ${Math.round(100 * s.fade.progress)} %`;
                document.body.dataset.fadeSeen = s.fade.cue; }
  document.body.dataset.version = s.version;
  document.body.dataset.twin = s.twin.version;
  if (first) loadBrief().catch(() => {});
}
connect();
