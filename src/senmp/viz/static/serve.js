// senmp serve: the page. Server-sent events bring what each run appended; nothing polls files.
"use strict";
const SVGNS = "http://www.w3.org/2000/svg";
const LAYER_COLOURS = ["#e53935", "#1e88e5", "#43a047", "#8e24aa", "#fb8c00", "#00897b"];
const BASE = ["generation", "evaluations", "best_fitness", "mean_fitness", "min_fitness",
              "mean_diameter", "nonfinite"];
const state = { runs: new Map(), selected: null, tables: {} };

function el(tag, attrs, text) {
  const e = tag.startsWith("svg:") ? document.createElementNS(SVGNS, tag.slice(4))
                                   : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

function merge(u) {
  const run = state.runs.get(u.id) || { rows: [] };
  if (u.after === 0) run.rows = u.rows.slice();
  else if (u.after === run.rows.length) run.rows.push(...u.rows);
  else { refetch(u.id); }
  for (const k of ["id", "label", "path", "status", "problem", "epochs", "columns", "summary"])
    run[k] = u[k];
  if (u.distribution) run.distribution = u.distribution;
  state.runs.set(u.id, run);
  if (state.selected === null) state.selected = u.id;
}

async function refetch(id) {
  const r = await fetch(`/api/rows?run=${id}&after=0`);
  if (!r.ok) return;
  const body = await r.json();
  const run = state.runs.get(id);
  run.rows = body.rows;
  if (body.distribution) run.distribution = body.distribution;
  render();
}

function fmt(v) {
  if (v === undefined || v === null) return "-";
  return Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(4);
}

function renderRuns() {
  const body = document.querySelector("#runs tbody");
  body.replaceChildren();
  for (const run of state.runs.values()) {
    const last = run.rows[run.rows.length - 1] || {};
    const tr = el("tr", { class: "run" + (run.id === state.selected ? " selected" : ""),
                          "data-run": run.id, "data-status": run.status });
    tr.append(el("td", {}, run.label));
    const st = el("td");
    st.append(el("span", { class: `status status-${run.status}` }, run.status));
    if (run.problem) st.append(el("div", { class: "problem" }, run.problem));
    tr.append(st, el("td", {}, `${run.rows.length}${run.epochs ? " / " + run.epochs : ""}`),
              el("td", {}, fmt(last.best_fitness)));
    tr.addEventListener("click", () => { state.selected = run.id; render(); });
    body.append(tr);
  }
}

function curve(svg, rows, keys, colours, markers) {
  svg.replaceChildren();
  const [w, h] = svg.getAttribute("viewBox").split(" ").slice(2).map(Number);
  const pad = 30;
  const xs = rows.map(r => r.generation);
  const vals = rows.flatMap(r => keys.map(k => r[k]).filter(v => v !== undefined));
  svg.append(el("svg:line", { class: "axis", x1: pad, y1: h - pad, x2: w - 5, y2: h - pad }),
             el("svg:line", { class: "axis", x1: pad, y1: 5, x2: pad, y2: h - pad }));
  if (!rows.length || !vals.length) return;
  const x0 = Math.min(...xs), x1 = Math.max(...xs, x0 + 1);
  let y0 = Math.min(...vals), y1 = Math.max(...vals);
  if (y1 === y0) { y1 = y0 + 1; }
  const X = g => pad + (g - x0) / (x1 - x0) * (w - pad - 5);
  const Y = v => h - pad - (v - y0) / (y1 - y0) * (h - pad - 5);
  svg.append(el("svg:text", { x: 2, y: 12, "font-size": 10 }, fmt(y1)),
             el("svg:text", { x: 2, y: h - pad, "font-size": 10 }, fmt(y0)),
             el("svg:text", { x: w - 40, y: h - 8, "font-size": 10 }, `gen ${x1}`));
  keys.forEach((k, i) => {
    const pts = rows.filter(r => r[k] !== undefined).map(r => `${X(r.generation).toFixed(1)},${Y(r[k]).toFixed(1)}`);
    svg.append(el("svg:polyline", { points: pts.join(" "), fill: "none", stroke: colours[i],
                                    "stroke-width": 1.5, "data-key": k, "data-points": pts.length }));
  });
  for (const [g, label, colour] of markers || []) {
    svg.append(el("svg:line", { x1: X(g), x2: X(g), y1: 5, y2: h - pad, stroke: colour,
                                "stroke-dasharray": "4 3", "data-marker": label }),
               el("svg:text", { x: X(g) + 3, y: 14, "font-size": 10, fill: colour }, label));
  }
}

function markers(run) {
  const out = [];
  if (run.summary && run.summary.solved_generation)
    out.push([run.summary.solved_generation, "solved", "#d81b60"]);
  let world = null;
  for (const r of run.rows) {
    if (r.world !== undefined && world !== null && r.world !== world)
      out.push([r.generation, "world change", "#6d4c41"]);
    if (r.world !== undefined) world = r.world;
  }
  return out;
}

function renderDistribution(run) {
  const svg = document.getElementById("distribution");
  const d = run.distribution;
  document.getElementById("distgen").textContent = d ? d.generation : "-";
  if (!d || !d.x.length) { svg.replaceChildren(); return; }
  // the cloud's own box, one scale for both axes (a circle stays a circle)
  const lo = [Math.min(...d.x), Math.min(...d.y)], hi = [Math.max(...d.x), Math.max(...d.y)];
  const span = Math.max(1e-9, hi[0] - lo[0], hi[1] - lo[1]) * 1.08;
  const mid = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2];
  const existing = svg.querySelectorAll("circle");
  if (existing.length !== d.x.length) {
    svg.replaceChildren();
    for (let i = 0; i < d.x.length; i++) svg.append(el("svg:circle", { r: 3, "fill-opacity": 0.7 }));
  }
  const circles = svg.querySelectorAll("circle");
  d.x.forEach((x, i) => {
    const c = circles[i];
    c.setAttribute("cx", (200 + (x - mid[0]) / span * 390).toFixed(1));
    c.setAttribute("cy", (200 - (d.y[i] - mid[1]) / span * 390).toFixed(1));
    c.setAttribute("fill", LAYER_COLOURS[d.layer[i] % LAYER_COLOURS.length]);
  });
  svg.setAttribute("data-generation", d.generation);
}

function renderExtras(run) {
  const box = document.getElementById("extras");
  box.replaceChildren();
  for (const key of (run.columns || []).filter(k => !BASE.includes(k))) {
    box.append(el("div", {}, key));
    const svg = el("svg:svg", { viewBox: "0 0 600 110", "data-column": key });
    box.append(svg);
    curve(svg, run.rows, [key], ["#5e35b1"], markers(run));
  }
}

function renderTables() {
  const box = document.getElementById("tables");
  box.replaceChildren();
  for (const [label, t] of Object.entries(state.tables)) {
    const panel = el("div", { class: "panel" });
    panel.append(el("h2", {}, label || "tables"));
    if (t.table) panel.append(el("pre", {}, t.table));
    else if (t.runs) panel.append(el("p", {}, `${t.runs.length} runs in runs.csv`));
    box.append(panel);
  }
}

function render() {
  renderRuns();
  renderTables();
  const run = state.runs.get(state.selected);
  if (!run) return;
  document.getElementById("title").textContent = run.label;
  document.getElementById("generation").textContent = run.rows.length;
  document.getElementById("epochs").textContent = run.epochs || "?";
  const status = document.getElementById("status");
  status.textContent = run.status;
  status.setAttribute("data-status", run.status);
  document.getElementById("problem").textContent = run.problem || "";
  const s = run.summary;
  document.getElementById("solved").textContent =
    s && s.solved ? `· solved at generation ${s.solved_generation}` : "";
  curve(document.getElementById("fitness"), run.rows,
        ["best_fitness", "mean_fitness", "min_fitness"], ["#1e88e5", "#43a047", "#9e9e9e"],
        markers(run));
  curve(document.getElementById("diameter"), run.rows, ["mean_diameter"], ["#00897b"],
        markers(run));
  renderDistribution(run);
  renderExtras(run);
}

async function start() {
  try {
    const s = await (await fetch("/api/state")).json();
    document.getElementById("root").textContent = `${s.kind}: ${s.root}`;
  } catch (e) { /* the events bring everything */ }
  const events = new EventSource("/events");
  const conn = document.getElementById("connection");
  events.addEventListener("update", e => {
    conn.textContent = "";
    const d = JSON.parse(e.data);
    for (const u of d.runs) merge(u);
    if (d.tables) state.tables = d.tables;
    render();
  });
  events.onerror = () => { conn.textContent = "connection lost, retrying…"; };
}
start();
