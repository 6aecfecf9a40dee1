"use strict";
// The profile designer: the problem is held as a TOML-shaped object (doc), written as TOML and
// planned by the server on each edit (debounced); the server checks every value with the same
// rules and messages as the command line, shown beside the field that holds the value.

const AXES = ["gx", "gy", "gz"];
const COLORS = { gx: "#1f77b4", gy: "#2ca02c", gz: "#d62728", g: "#9467bd", demanded: "#999" };
const DEG = 180 / Math.PI;
const DEBOUNCE_MS = 150;
const client = Math.random().toString(36).slice(2) + Date.now().toString(36);
const $ = (id) => document.getElementById(id);

let doc = newDoc();
let file = "new-profile.toml";
let settingsForm = [];
let last = null;      // the last plan shown (the server's JSON)
let timer = null;
let sequence = 0;     // edits sent; a reply to an older one is dropped
let cursorT = 0;
let playing = null;
let updates = 0;

function newDoc() {
  return {
    name: "new-profile", machine: "HTC-07", rate_hz: 200,
    demand: {
      start_g: [0, 0, 1.4], seat_back_deg: 0,
      gz: [{ level_g: 1.4, hold_s: 5 }, { level_g: 4, onset_g_per_s: 1, hold_s: 10 },
           { level_g: 1.4, onset_g_per_s: 1, hold_s: 5 }],
    },
    planner: {},
  };
}

// --- TOML ------------------------------------------------------------------------------------
function isTable(v) { return v !== null && typeof v === "object" && !Array.isArray(v); }
function isTableArray(v) { return Array.isArray(v) && v.length > 0 && v.every(isTable); }
function tomlValue(v) {
  if (typeof v === "string") return JSON.stringify(v);
  if (typeof v === "boolean") return v ? "true" : "false";
  if (Array.isArray(v)) return "[" + v.map(tomlValue).join(", ") + "]";
  if (typeof v === "number") return Number.isFinite(v) ? String(v) : JSON.stringify(String(v));
  return JSON.stringify(String(v));
}
function writeTable(t, path, lines) {
  for (const [k, v] of Object.entries(t)) {
    if (v === undefined || v === null || v === "" || isTable(v) || isTableArray(v)) continue;
    if (Array.isArray(v) && v.length === 0) continue;
    lines.push(`${k} = ${tomlValue(v)}`);
  }
  for (const [k, v] of Object.entries(t)) {
    if (!isTable(v)) continue;
    lines.push("", `[${[...path, k].join(".")}]`);
    writeTable(v, [...path, k], lines);
  }
  for (const [k, v] of Object.entries(t)) {
    if (!isTableArray(v)) continue;
    for (const item of v) { lines.push("", `[[${[...path, k].join(".")}]]`); writeTable(item, [...path, k], lines); }
  }
}
function toToml(d) { const lines = []; writeTable(d, [], lines); return lines.join("\n") + "\n"; }

// A field's text as the value written: a number where it reads as one, else the text itself
// (the server then says what the value must be).
function parsed(text) {
  const s = String(text).trim();
  if (s === "") return undefined;
  const x = Number(s);
  return Number.isFinite(x) && /^[-+]?[0-9.]/.test(s) ? x : s;
}

// --- the editor --------------------------------------------------------------------------------
function segmentTimes(axis) {
  // [start of hold, end of hold, level] of each segment, as model/demand.axis_knots builds them
  const start = Number((doc.demand.start_g || [0, 0, 1])[AXES.indexOf(axis)]) || 0;
  let t = 0, v = start;
  return (doc.demand[axis] || []).map((s) => {
    const level = Number(s.level_g), onset = Number(s.onset_g_per_s);
    if (Number.isFinite(level) && level !== v && onset > 0) t += Math.abs(level - v) / onset;
    const begin = t;
    t += Math.max(Number(s.hold_s) || 0, 0);
    v = Number.isFinite(level) ? level : v;
    return [begin, t, level];
  });
}

function renderSegments() {
  const box = $("segments");
  box.innerHTML = "";
  for (const axis of AXES) {
    const segs = doc.demand[axis] || [];
    const table = document.createElement("table");
    table.className = "segtable";
    table.dataset.axis = axis;
    table.innerHTML = `<caption>${axis} segments</caption><tr><th>level g</th><th>onset g/s</th><th>hold s</th><th></th></tr>`;
    segs.forEach((s, i) => {
      const tr = document.createElement("tr");
      for (const key of ["level_g", "onset_g_per_s", "hold_s"]) {
        const td = document.createElement("td");
        const input = document.createElement("input");
        input.value = s[key] === undefined ? "" : s[key];
        input.dataset.key = `demand.${axis}[${i}].${key}`;
        input.addEventListener("input", () => { setOrDelete(s, key, parsed(input.value)); edited(); });
        td.appendChild(input);
        tr.appendChild(td);
      }
      const td = document.createElement("td");
      const del = document.createElement("button");
      del.textContent = "×";
      del.title = "remove this segment";
      del.addEventListener("click", () => { segs.splice(i, 1); renderSegments(); edited(); });
      td.appendChild(del);
      tr.appendChild(td);
      const msg = document.createElement("tr");
      msg.innerHTML = `<td colspan="4" class="msg" data-msg-prefix="demand.${axis}[${i}]"></td>`;
      table.appendChild(tr);
      table.appendChild(msg);
    });
    const add = document.createElement("button");
    add.textContent = `+ ${axis} segment`;
    add.addEventListener("click", () => {
      const prev = segs.length ? segs[segs.length - 1] : null;
      (doc.demand[axis] = segs).push({ level_g: prev ? prev.level_g : (axis === "gz" ? 1 : 0), onset_g_per_s: 1, hold_s: 5 });
      renderSegments(); edited();
    });
    box.appendChild(table);
    box.appendChild(add);
  }
}

function setOrDelete(obj, key, value) { if (value === undefined) delete obj[key]; else obj[key] = value; }

function renderSettings() {
  const box = $("settings");
  box.innerHTML = "";
  for (const s of settingsForm) {
    const row = document.createElement("div");
    row.className = "row";
    const label = document.createElement("label");
    label.textContent = `${s.key}${s.unit ? " (" + s.unit + ")" : ""} `;
    label.title = s.help;
    let input;
    if (s.kind === "choice") {
      input = document.createElement("select");
      input.innerHTML = `<option value="">(default: ${s.default})</option>` + s.choices.map((c) => `<option>${c}</option>`).join("");
    } else {
      input = document.createElement("input");
      input.placeholder = s.default === null ? "none" : String(s.default);
    }
    const current = (doc.planner || {})[s.key];
    input.value = current === undefined ? "" : Array.isArray(current) ? current.join(", ") : current;
    input.dataset.key = `planner.${s.key}`;
    input.addEventListener("input", () => {
      doc.planner = doc.planner || {};
      let v = s.kind === "choice" ? (input.value || undefined) : parsed(input.value);
      if (s.kind === "weights" && typeof v === "string") {
        const parts = v.split(",").map(parsed);
        v = parts.length === 3 && parts.every((p) => typeof p === "number") ? parts : v;
      }
      setOrDelete(doc.planner, s.key, v);
      edited();
    });
    label.appendChild(input);
    row.appendChild(label);
    const msg = document.createElement("span");
    msg.className = "msg";
    msg.dataset.msg = `planner.${s.key}`;
    row.appendChild(msg);
    box.appendChild(row);
  }
}

function bindTopFields() {
  $("name").addEventListener("input", (e) => { doc.name = e.target.value; edited(); });
  $("rate_hz").addEventListener("input", (e) => { doc.rate_hz = parsed(e.target.value); edited(); });
  $("machine").addEventListener("change", (e) => { doc.machine = e.target.value; edited(); });
  $("point").addEventListener("change", (e) => { doc.demand.point = e.target.value; edited(); });
  $("seat_back_deg").addEventListener("input", (e) => { setOrDelete(doc.demand, "seat_back_deg", parsed(e.target.value)); edited(); });
  $("start_g").addEventListener("input", (e) => {
    const parts = e.target.value.split(",").map(parsed);
    doc.demand.start_g = parts.every((p) => typeof p === "number") ? parts : e.target.value;
    edited();
  });
  $("machine-limit").addEventListener("input", edited);
}

function showDoc() {
  $("name").value = doc.name || "";
  $("rate_hz").value = doc.rate_hz === undefined ? 200 : doc.rate_hz;
  $("start_g").value = (doc.demand.start_g || [0, 0, 1]).join(", ");
  $("seat_back_deg").value = doc.demand.seat_back_deg || 0;
  $("save-name").value = file.replace(/\.toml$/, "");
  const m = $("machine");
  if (doc.machine && ![...m.options].some((o) => o.value === doc.machine)) m.add(new Option(doc.machine, doc.machine));
  m.value = doc.machine || "HTC-07";
  renderSegments();
  renderSettings();
}

function limitsOf(text) { return text.split(",").map((s) => s.trim()).filter(Boolean); }

// --- planning ------------------------------------------------------------------------------------
let editedAt = 0;  // when the edit being planned was made (ms, performance.now)
function edited() { editedAt = performance.now(); clearTimeout(timer); timer = setTimeout(plan, DEBOUNCE_MS); drawDemandPreview(); }

function clearMessages() {
  document.querySelectorAll(".msg").forEach((m) => { if (m.id !== "save-msg") m.textContent = ""; });
  document.querySelectorAll(".invalid").forEach((e) => e.classList.remove("invalid"));
  $("error").hidden = true;
}

function showProblem(err) {
  // the server's one-line message beside the field that holds the value, else above the charts
  const key = err.key || "";
  const field = document.querySelector(`[data-key="${CSS.escape(key)}"]`) ||
    document.querySelector(`[data-field="${CSS.escape(key)}"]`);
  const msg = document.querySelector(`[data-msg="${CSS.escape(key)}"]`) ||
    [...document.querySelectorAll("[data-msg-prefix]")].find((m) => key.startsWith(m.dataset.msgPrefix));
  if (field) field.classList.add("invalid");
  if (msg) msg.textContent = err.error;
  else { $("error").textContent = err.error; $("error").hidden = false; }
  const v = $("verdict");
  v.textContent = "not planned: " + err.error;
  v.className = "verdict bad";
}

async function plan() {
  const mine = ++sequence;
  const started = performance.now(), madeAt = editedAt || started;
  let polling = null;
  const busy = setTimeout(() => {
    $("status").textContent = "planning…";
    $("verdict").classList.add("busy");
    polling = setInterval(() => showProgress(mine), 250);  // a long profile: the solver's progress
  }, 300);
  const params = new URLSearchParams({ client, name: file });
  for (const l of limitsOf($("machine-limit").value)) params.append("machine_limit", l);
  let reply, data;
  try {
    reply = await fetch(`/api/plan?${params}`, { method: "POST", body: toToml(doc), headers: { "Content-Type": "text/plain" } });
    data = await reply.json();
  } catch (e) {
    clearTimeout(busy); clearInterval(polling);
    if (mine === sequence) { $("error").textContent = `the server did not answer: ${e}`; $("error").hidden = false; }
    return;
  }
  clearTimeout(busy); clearInterval(polling);
  if (reply.status === 409 || mine !== sequence) return;  // a newer edit is on its way
  $("verdict").classList.remove("busy");
  clearMessages();
  if (!reply.ok) { showProblem(data); $("status").textContent = ""; return; }
  last = data;
  render(data);
  updates += 1;
  document.body.dataset.latencyMs = String(Math.round(performance.now() - madeAt));  // edit to updated page
  document.body.dataset.bytes = String(JSON.stringify(data).length);
  document.body.dataset.updates = String(updates);
  $("status").textContent = `planned in ${((performance.now() - started) / 1000).toFixed(2)} s`;
}

async function showProgress(mine) {
  let now;
  try { now = await (await fetch(`/api/progress?${new URLSearchParams({ client })}`)).json(); } catch (e) { return; }
  if (mine !== sequence || !now.planning) return;
  $("status").textContent = now.waiting ? `waiting for the planner (${now.elapsed_s.toFixed(1)} s)`
    : now.iteration < 0 ? `planning… setting up (${now.elapsed_s.toFixed(1)} s)`
    : `planning… solver iteration ${now.iteration}, objective ${now.objective.toPrecision(4)} (${now.elapsed_s.toFixed(1)} s)`;
  $("status").dataset.iteration = String(now.iteration);
}

// --- the results -------------------------------------------------------------------------------------
const CHART = { displaylogo: false, responsive: true, edits: { shapePosition: true } };

function rows(n, gap = 0.04) {
  const h = (1 - gap * (n - 1)) / n;
  return Array.from({ length: n }, (_, i) => [1 - (i + 1) * h - i * gap, 1 - i * h - i * gap]);
}

function cursorShape(n) {
  return { type: "line", xref: "x", yref: "paper", x0: cursorT, x1: cursorT, y0: 0, y1: 1,
           line: { color: "#555", width: 1, dash: "dot" }, editable: false, name: "cursor" };
}

function gChart(data) {
  const s = data.samples, doms = rows(5);
  const traces = [], layout = { height: 560, margin: { l: 60, r: 10, t: 20, b: 30 }, showlegend: false, hovermode: "x" };
  const names = ["gx", "gy", "gz", "g"];
  names.forEach((a, i) => {
    const ax = i === 0 ? "" : String(i + 1);
    layout[`yaxis${ax}`] = { domain: doms[i], title: { text: a === "g" ? "|G| g" : `${a} g` } };
    layout[`xaxis${ax}`] = { anchor: `y${ax}`, matches: i ? "x" : undefined, showticklabels: false };
    traces.push({ x: s.t, y: s[`${a}_ref`], name: `${a} demanded`, xaxis: `x${ax}`, yaxis: `y${ax}`,
                  line: { color: COLORS.demanded, dash: "dash", width: 1 } });
    traces.push({ x: s.t, y: s[a], name: `${a} achieved`, xaxis: `x${ax}`, yaxis: `y${ax}`, line: { color: COLORS[a], width: 1.5 } });
  });
  layout.yaxis5 = { domain: doms[4], title: { text: "error g" } };
  layout.xaxis5 = { anchor: "y5", matches: "x", title: { text: "t s" } };
  traces.push({ x: s.t, y: s.error, name: "|G - demand|", xaxis: "x5", yaxis: "y5", line: { color: "#111", width: 1 } });
  layout.shapes = holdShapes().concat([cursorShape()]);
  return [traces, layout];
}

function holdShapes() {
  // each segment's hold, draggable: up and down changes its level, its end changes its length
  const shapes = [];
  AXES.forEach((axis, i) => {
    segmentTimes(axis).forEach(([a, b, level], k) => {
      if (!Number.isFinite(level)) return;
      shapes.push({ type: "line", xref: i ? `x${i + 1}` : "x", yref: i ? `y${i + 1}` : "y", x0: a, x1: Math.max(b, a + 1e-3),
                    y0: level, y1: level, line: { color: COLORS[axis], width: 6 }, opacity: 0.35,
                    name: `${axis}:${k}` });
    });
  });
  return shapes;
}

function onRelayout(ev) {
  const byShape = {};
  for (const [k, v] of Object.entries(ev)) {
    const m = k.match(/^shapes\[(\d+)\]\.(x0|x1|y0|y1)$/);
    if (m) (byShape[m[1]] = byShape[m[1]] || {})[m[2]] = v;
  }
  const shapes = $("g-chart").layout.shapes;
  let changed = false;
  for (const [i, e] of Object.entries(byShape)) {
    const shape = shapes[Number(i)];
    if (!shape || !shape.name || !shape.name.includes(":")) continue;
    const [axis, k] = shape.name.split(":");
    const seg = doc.demand[axis][Number(k)];
    const y = e.y0 !== undefined && e.y1 !== undefined ? (e.y0 + e.y1) / 2 : e.y1 !== undefined ? e.y1 : e.y0;
    if (y !== undefined) seg.level_g = Math.round(y * 100) / 100;
    const x0 = e.x0 !== undefined ? e.x0 : shape.x0, x1 = e.x1 !== undefined ? e.x1 : shape.x1;
    if (e.x1 !== undefined || e.x0 !== undefined) seg.hold_s = Math.max(0, Math.round((x1 - x0) * 100) / 100);
    changed = true;
  }
  if (changed) { renderSegments(); edited(); }
}

function drawDemandPreview() {
  // the holds move with the table at once; the plan follows when the server answers
  const el = $("g-chart");
  if (el.layout) Plotly.relayout(el, { shapes: holdShapes().concat([cursorShape()]) });
}

function jointsChart(data) {
  const s = data.samples, L = data.joint_limits, doms = rows(5);
  const spec = [["psi_d", "arm ψ̇ rad/s", L.psi.rate], ["psi_dd", "arm ψ̈ rad/s²", L.psi.acceleration],
                ["phi_dd", "roll φ̈ rad/s²", L.phi.acceleration], ["theta_dd", "pitch θ̈ rad/s²", L.theta.acceleration]];
  const traces = [], shapes = [];
  const layout = { height: 520, margin: { l: 60, r: 10, t: 20, b: 30 }, showlegend: false, hovermode: "x" };
  spec.forEach(([col, title, lim], i) => {
    const ax = i === 0 ? "" : String(i + 1);
    layout[`yaxis${ax}`] = { domain: doms[i], title: { text: title } };
    layout[`xaxis${ax}`] = { anchor: `y${ax}`, matches: i ? "x" : undefined, showticklabels: false };
    traces.push({ x: s.t, y: s[col], name: title, xaxis: `x${ax}`, yaxis: `y${ax}`, line: { width: 1.4 } });
    if (lim) for (const y of [lim, -lim]) shapes.push({ type: "line", xref: "paper", yref: `y${ax}`, x0: 0, x1: 1, y0: y, y1: y, line: { color: "#b91c1c", dash: "dot", width: 1 } });
  });
  layout.yaxis5 = { domain: doms[4], title: { text: "roll, pitch °" } };
  layout.xaxis5 = { anchor: "y5", matches: "x", title: { text: "t s" } };
  traces.push({ x: s.t, y: s.phi.map((v) => v * DEG), name: "roll φ °", xaxis: "x5", yaxis: "y5" });
  traces.push({ x: s.t, y: s.theta.map((v) => v * DEG), name: "pitch θ °", xaxis: "x5", yaxis: "y5" });
  layout.shapes = shapes;
  return [traces, layout];
}

function limitsChart(data) {
  const traces = [];
  for (const c of data.limits) {
    for (const [a, b] of c.binding_windows) traces.push({ x: [a, b], y: [c.name, c.name], mode: "lines", line: { color: "#f59e0b", width: 10 }, name: `${c.name} binding`, hoverinfo: "name+x" });
    for (const [a, b] of c.windows) traces.push({ x: [a, b], y: [c.name, c.name], mode: "lines", line: { color: "#dc2626", width: 10 }, name: `${c.name} broken`, hoverinfo: "name+x" });
  }
  const names = [...new Set(traces.map((t) => t.y[0]))];
  const layout = { height: 60 + 24 * Math.max(names.length, 1), margin: { l: 140, r: 10, t: 10, b: 30 }, showlegend: false,
                   xaxis: { title: { text: "t s" }, range: [0, data.demand.duration_s] },
                   yaxis: { type: "category", categoryarray: names } };
  if (!traces.length) layout.annotations = [{ text: "no limit binds or breaks", showarrow: false, xref: "paper", yref: "paper", x: 0.5, y: 0.5 }];
  return [traces, layout];
}

function fmt(x, d = 3) { return Number(x).toPrecision(d); }

function renderLists(data) {
  const v = $("verdict");
  v.textContent = data.verdict;
  v.className = "verdict " + (data.exit_code === 0 ? "ok" : "bad");
  const table = data.limits.map((c) => {
    const st = c.violated ? "violated" : c.binding ? "binding" : "ok";
    return `<tr class="${st === "ok" ? "" : st}"><td>${c.name}</td><td>${fmt(c.peak, 4)}</td><td>${fmt(c.margin, 3)}</td><td>${c.unit}</td><td>${st}</td></tr>`;
  }).join("");
  $("limits-table").innerHTML = `<table><tr><th>limit</th><th>peak</th><th>margin</th><th>unit</th><th>status</th></tr>${table}</table>`;
  const f = data.demand.findings;
  $("findings").innerHTML = `<h2>The demand</h2>` + (f.length ? "<ul>" + f.map((x) =>
    `<li><b>${x.kind}</b> on ${x.axis}: worst ${fmt(x.worst, 4)} ${x.unit} against ${fmt(x.limit, 4)} ${x.unit}, during ${x.windows.slice(0, 3).map((w) => w[0].toFixed(2) + "-" + w[1].toFixed(2) + " s").join(", ")}. <i>${x.advice}</i></li>`).join("") + "</ul>"
    : "<p>nothing in the demand is infeasible</p>");
  const d = data.deviations;
  $("departures").innerHTML = `<h2>Departures from the demand</h2>` + (d.length ? "<ul>" + d.slice(0, 12).map((x) =>
    `<li>${x.start_s.toFixed(2)}-${x.end_s.toFixed(2)} s: up to ${fmt(x.max_error[x.worst_axis])} g on ${x.worst_axis}; because ${x.cause}</li>`).join("") + "</ul>"
    : "<p>the plan follows the demand within 0.05 g throughout</p>");
  const m = data.vestibular.measures, th = data.vestibular.thresholds;
  const line = (key, label, unit, limit) => { const x = m[key]; return `<li>${label}: peak ${fmt(x.peak * DEG)} ${unit} at ${x.peak_time_s.toFixed(2)} s, RMS ${fmt(x.rms * DEG)} ${unit}, above ${limit} ${unit} for ${x.time_above_s.toFixed(1)} s</li>`; };
  $("trainee").innerHTML = "<h2>The trainee's load (head)</h2><ul>" +
    line("|omega|", "angular rate", "°/s", th.rate_deg_per_s) + line("|alpha|", "angular acceleration", "°/s²", th.acceleration_deg_per_s2) +
    line("|coupled|", "of it cross-coupled", "°/s²", th.acceleration_deg_per_s2) + "</ul>";
  $("text").textContent = data.text;
  $("downloads").innerHTML = "files of this plan: " + Object.entries(data.links).map(([n, u]) => `<a href="${u}" download>${n}</a>`).join(" · ");
}

function render(data) {
  const [gt, gl] = gChart(data);
  Plotly.react("g-chart", gt, gl, CHART);
  const [jt, jl] = jointsChart(data);
  Plotly.react("joints-chart", jt, jl, { displaylogo: false, responsive: true });
  const [lt, ll] = limitsChart(data);
  if (!$("limits-chart")) $("limits").innerHTML = `<h2>Limits: when each binds (amber) or breaks (red)</h2><div id="limits-chart"></div><div id="limits-table"></div>`;
  Plotly.react("limits-chart", lt, ll, { displaylogo: false, responsive: true });
  renderLists(data);
  $("cursor").max = String(data.pose.t.length - 1);
  drawMachine(nearestFrame(cursorT));
}

// --- the machine in 3-D ----------------------------------------------------------------------------
function nearestFrame(t) {
  if (!last) return 0;
  const ts = last.pose.t;
  let lo = 0, hi = ts.length - 1;
  while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (ts[mid] <= t) lo = mid; else hi = mid; }
  return Math.abs(ts[hi] - t) < Math.abs(ts[lo] - t) ? hi : lo;
}

function machineTraces(i) {
  const p = last.pose, c = p.centre[i], ring = p.ring[i], cabin = p.cabin[i], g = p.g[i];
  const r = 1.6, box = [0.9, 0.7, 1.0];
  const circle = Array.from({ length: 41 }, (_, k) => {
    const a = (2 * Math.PI * k) / 40;
    return [0, 1, 2].map((j) => c[j] + r * (Math.cos(a) * ring[1][j] + Math.sin(a) * ring[2][j]));
  });
  const corners = [];
  for (const sx of [-1, 1]) for (const sy of [-1, 1]) for (const sz of [-1, 1])
    corners.push([0, 1, 2].map((j) => c[j] + sx * box[0] * cabin[0][j] + sy * box[1] * cabin[1][j] + sz * box[2] * cabin[2][j]));
  const edges = [[0, 1], [1, 3], [3, 2], [2, 0], [4, 5], [5, 7], [7, 6], [6, 4], [0, 4], [1, 5], [2, 6], [3, 7]];
  const ex = [], ey = [], ez = [];
  for (const [a, b] of edges) { ex.push(corners[a][0], corners[b][0], null); ey.push(corners[a][1], corners[b][1], null); ez.push(corners[a][2], corners[b][2], null); }
  const s = 0.35;  // m per g of the G arrow at the head
  return [
    { type: "scatter3d", mode: "lines", x: [0, c[0]], y: [0, c[1]], z: [0, c[2]], line: { width: 8, color: "#555" }, name: "arm" },
    { type: "scatter3d", mode: "lines", x: circle.map((q) => q[0]), y: circle.map((q) => q[1]), z: circle.map((q) => q[2]), line: { width: 5, color: "#2563eb" }, name: "roll ring" },
    { type: "scatter3d", mode: "lines", x: ex, y: ey, z: ez, line: { width: 4, color: "#16a34a" }, name: "cabin" },
    { type: "scatter3d", mode: "lines+markers", x: [c[0], c[0] + s * g[0]], y: [c[1], c[1] + s * g[1]], z: [c[2], c[2] + s * g[2]],
      line: { width: 7, color: "#dc2626" }, marker: { size: [2, 5], color: "#dc2626" }, name: "G at the head" },
  ];
}

function drawMachine(i) {
  if (!last) return;
  const L = last.pose.arm_length_m + 2;
  const layout = { height: 380, margin: { l: 0, r: 0, t: 0, b: 0 }, showlegend: false, uirevision: "keep",
                   scene: { aspectmode: "cube", xaxis: { range: [-L, L] }, yaxis: { range: [-L, L] }, zaxis: { range: [-L, L] } } };
  Plotly.react("machine-3d", machineTraces(i), layout, { displaylogo: false, responsive: true });
  $("cursor").value = String(i);
  $("cursor-time").textContent = `${last.pose.t[i].toFixed(2)} s`;
}

function setCursor(t, fromChart) {
  cursorT = t;
  drawMachine(nearestFrame(t));
  if (!fromChart && $("g-chart").layout) {
    const shapes = $("g-chart").layout.shapes.slice(0, -1).concat([cursorShape()]);
    Plotly.relayout("g-chart", { shapes });
  }
}

function play() {
  if (playing) { cancelAnimationFrame(playing); playing = null; $("play").textContent = "play 1×"; return; }
  if (!last) return;
  const end = last.pose.t[last.pose.t.length - 1];
  const wall0 = performance.now(), t0 = cursorT >= end ? 0 : cursorT;
  $("play").textContent = "pause";
  const step = () => {
    const t = t0 + (performance.now() - wall0) / 1000;
    setCursor(Math.min(t, end), true);
    if (t < end) playing = requestAnimationFrame(step);
    else { playing = null; $("play").textContent = "play 1×"; }
  };
  playing = requestAnimationFrame(step);
}

// --- compare and what-if ----------------------------------------------------------------------------
async function planOnce(method, limits, machine) {
  const d = JSON.parse(JSON.stringify(doc));
  if (machine) d.machine = machine;
  const params = new URLSearchParams({ client: `${client}-${method || "ab"}-${machine || ""}-${limits.join(";")}`, name: file });
  if (method) params.set("method", method);
  for (const l of limits) params.append("machine_limit", l);
  const r = await fetch(`/api/plan?${params}`, { method: "POST", body: toToml(d) });
  return [r.ok, await r.json()];
}

function compareRow(label, ok, data) {
  if (!ok) return `<tr><td>${label}</td><td colspan="4">${data.error || "abandoned"}</td></tr>`;
  const e = data.tracking["|g|"];
  return `<tr><td>${label}</td><td>${fmt(e.max)}</td><td>${fmt(e.rms)}</td><td class="${data.violated.length ? "violated" : ""}">${data.violated.join(", ") || "none"}</td><td class="${data.binding.length ? "binding" : ""}">${data.binding.join(", ") || "none"}</td><td>exit ${data.exit_code}</td></tr>`;
}

async function compare() {
  $("compare-table").textContent = "planning analytic, limited, optimal…";
  const rowsOut = [];
  for (const m of ["analytic", "limited", "optimal"]) rowsOut.push(compareRow(m, ...(await planOnce(m, limitsOf($("machine-limit").value)))));
  $("compare-table").innerHTML = `<table data-testid="compare-rows"><tr><th>plan</th><th>max |G| error g</th><th>RMS g</th><th>violates</th><th>binding</th><th></th></tr>${rowsOut.join("")}</table>`;
}

async function ab() {
  $("compare-table").textContent = "planning A and B…";
  const a = await planOnce(null, limitsOf($("machine-limit").value));
  const b = await planOnce(null, limitsOf($("limit-b").value), $("machine-b").value || null);
  let diff = "";
  if (a[0] && b[0]) {
    const da = a[1].tracking["|g|"].max, db = b[1].tracking["|g|"].max;
    const only = (x, y) => x.binding.filter((n) => !y.binding.includes(n));
    diff = `<p>B − A: max |G| error ${(db - da >= 0 ? "+" : "") + fmt(db - da)} g; binds only in A: ${only(a[1], b[1]).join(", ") || "none"}; only in B: ${only(b[1], a[1]).join(", ") || "none"}</p>`;
  }
  const bLabel = `B: ${$("machine-b").value || doc.machine} ${$("limit-b").value}`;
  $("compare-table").innerHTML = `<table data-testid="ab-rows"><tr><th>plan</th><th>max |G| error g</th><th>RMS g</th><th>violates</th><th>binding</th><th></th></tr>${compareRow("A", ...a)}${compareRow(bLabel, ...b)}</table>${diff}`;
}

// --- open and save --------------------------------------------------------------------------------
async function openProblem(name) {
  if (!name) { doc = newDoc(); file = "new-profile.toml"; showDoc(); edited(); return; }
  const r = await fetch(`/api/problems/${encodeURIComponent(name)}`);
  const data = await r.json();
  if (!r.ok) { $("error").textContent = data.error; $("error").hidden = false; return; }
  doc = data.doc;
  doc.demand = doc.demand || {};
  doc.planner = doc.planner || {};
  file = data.file;
  showDoc();
  edited();
}

async function save(overwrite = false) {
  const name = $("save-name").value.trim();
  const body = JSON.stringify({ name, toml: toToml(doc), plan_id: last ? last.links["plan.csv"].split("/")[3] : null,
    machine_limit: limitsOf($("machine-limit").value), overwrite });
  const r = await fetch("/api/save", { method: "POST", body, headers: { "Content-Type": "application/json" } });
  const data = await r.json();
  if (r.status === 409 && !overwrite) {
    if (confirm(`${data.error}\nReplace it?`)) return save(true);
    $("save-msg").textContent = "not saved";
    return;
  }
  $("save-msg").textContent = r.ok ? `saved ${data.saved.join(", ")}` : data.error;
  if (r.ok) { file = name.endsWith(".toml") ? name : `${name}.toml`; await listProblems(); }
}

async function listProblems() {
  const list = await (await fetch("/api/problems")).json();
  const sel = $("problem-list"), keep = sel.value;
  sel.innerHTML = `<option value="">(a new problem)</option>` + list.map((p) => `<option value="${p.file}" title="${p.description}">${p.name} (${p.file})</option>`).join("");
  sel.value = keep;
}

async function start() {
  settingsForm = await (await fetch("/api/settings")).json();
  const machines = await (await fetch("/api/machines")).json();
  for (const id of ["machine", "machine-b"]) {
    const sel = $(id);
    if (id === "machine-b") sel.add(new Option("(same as A)", ""));
    for (const m of machines) sel.add(new Option(m.name + (m.file === "HTC-07" ? "" : ` (${m.file})`), m.file));
  }
  await listProblems();
  bindTopFields();
  $("problem-list").addEventListener("change", (e) => openProblem(e.target.value));
  $("new").addEventListener("click", () => { $("problem-list").value = ""; openProblem(""); });
  $("save").addEventListener("click", () => save(false));
  $("compare").addEventListener("click", compare);
  $("ab").addEventListener("click", ab);
  $("play").addEventListener("click", play);
  $("cursor").addEventListener("input", (e) => { if (last) setCursor(last.pose.t[Number(e.target.value)], false); });
  const g = $("g-chart");
  for (const id of ["g-chart", "joints-chart"]) Plotly.newPlot(id, [], { height: 200 }, { displaylogo: false });
  showDoc();
  await plan();
  g.on("plotly_relayout", onRelayout);
  for (const id of ["g-chart", "joints-chart"]) $(id).on("plotly_hover", (ev) => setCursor(ev.points[0].x, true));
}

start();
