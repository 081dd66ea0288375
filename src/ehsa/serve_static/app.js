// The ehsa explorer's page: controls made from the scenario schema the server sends,
// runs on every change, and SVG plots drawn here (no library, nothing from a CDN).
"use strict";

const COLORS = ["#1f5fa8", "#d95f02", "#1b9e77", "#7570b3", "#e7298a", "#66a61e", "#a6761d"];
// The inputs every overlaid run shares with the first: drawn once, grey and dashed.
const INPUTS = new Set(["com", "fr", "force"]);
const LABELS = { com: "Com", xj: "XJ", dxj: "DXJ", xs: "XS", p12: "P12", p1: "P1", p2: "P2",
                 fatt: "Fatt", ff: "FF", fr: "FR", x: "x", v: "v", force: "force" };

// What the page drew and ran, for the tests that drive it and for a curious user.
const ehsa = (window.ehsa = { plotted: {}, lastRun: null, runs: 0, start: null, lastUpdateMs: null });

const SIGNAL_TABLES = ["command", "load", "force"];
const $ = (id) => document.getElementById(id);
const el = (tag, attrs = {}, ...children) => {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "text") node.textContent = v; else node.setAttribute(k, v);
  }
  node.append(...children);
  return node;
};
const svgEl = (tag, attrs = {}) => {
  const node = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  return node;
};

async function api(path, body) {
  const options = body === undefined ? {} : {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) };
  const response = await fetch(path, options);
  const kind = response.headers.get("Content-Type") || "";
  const data = kind.startsWith("application/json") ? await response.json() : await response.blob();
  if (!response.ok) throw new Error(data.error || response.statusText);
  return data;
}

// ---- state -----------------------------------------------------------------------

const state = {
  source: null,        // {preset}, {file} or {toml}
  loaded: {},          // key -> the value text of the scenario as loaded
  previous: null,      // the last good run of another scenario, for the overlay
  shown: null,         // the scenario (source and overrides) of the run shown
  asked: null,         // the last run asked for: the same again is not run
  timer: null,
  sequence: 0,         // answers to older requests are dropped
};

// The keys changed from the scenario as loaded; a signal whose shape changed sends all
// its keys (a new shape replaces the table). An empty field is not sent: the scenario's
// value (its placeholder) stands, or the server names the key as missing.
function overrides() {
  const changed = {}, inputs = [...document.querySelectorAll("#controls [data-key]")];
  const reshaped = new Set(inputs.filter((i) => i.dataset.key.endsWith(".kind") && i.value !== state.loaded[i.dataset.key])
    .map((i) => i.dataset.key.split(".")[0]));
  for (const input of inputs) {
    const key = input.dataset.key;
    if (input.value !== "" && (input.value !== state.loaded[key] || reshaped.has(key.split(".")[0]))) {
      changed[key] = input.value;
    }
  }
  return changed;
}

function chosenModels() {
  return [...document.querySelectorAll("#models input:checked")].map((box) => box.value);
}

// ---- controls from the schema ----------------------------------------------------

function control(spec) {
  const id = "key-" + spec.key.replace(/\W/g, "-");
  const input = spec.choices.length
    ? el("select", { id, "data-key": spec.key }, ...spec.choices.map((c) => el("option", { value: c, text: c })))
    : el("input", { id, type: "text", "data-key": spec.key, spellcheck: "false" });
  input.value = spec.value;
  if (!spec.choices.length) input.placeholder = state.loaded[spec.key] ?? "";
  const help = [spec.description, spec.allowed && "allowed: " + spec.allowed].filter(Boolean).join("; ");
  const short = spec.key.split(".")[1];
  const name = short + (spec.symbol && spec.symbol !== short ? ` (${spec.symbol})` : "");
  const row = el("div", { class: "control", "data-control": spec.key, title: help },
    el("label", { for: id, text: name }), input, el("span", { class: "unit", text: spec.unit }),
    el("span", { class: "message", "data-message": spec.key }));
  if (!spec.choices.length) input.addEventListener("input", () => changed(spec));
  input.addEventListener("change", () => changed(spec, 0));
  return row;
}

function showControls(tables) {
  const box = $("controls");
  box.replaceChildren();
  state.loaded = Object.fromEntries(tables.flatMap((t) => t.keys).filter((k) => k.value !== "").map((k) => [k.key, k.value]));
  for (const table of tables) {
    const details = el("details", { "data-table": table.name },
      el("summary", {}, `[${table.name}] `, el("small", { text: table.doc })));
    const shape = table.keys.find((k) => k.key === table.name + ".kind");
    if (SIGNAL_TABLES.includes(table.name) && shape) details.dataset.shape = shape.value;
    if (["solver", "command", "load", "friction", "force", "mechanism"].includes(table.name)) details.open = true;
    for (const spec of table.keys) details.append(control(spec));
    box.append(details);
  }
}

// A new signal shape: its keys, each with the value the server starts it from (the
// keys both shapes have keep theirs), asked with the scenario as the page shows it.
async function reshape(table, select) {
  const details = document.querySelector(`details[data-table="${table}"]`);
  const { [select.dataset.key]: _, ...others } = overrides();
  const shown = { [select.dataset.key]: details.dataset.shape, ...others };   // the shape before its keys
  try {
    const shape = await api("/api/shape", { source: state.source, overrides: shown, table, kind: select.value });
    for (const row of [...details.querySelectorAll(".control")]) row.remove();
    for (const key of shape.keys) details.append(control(key));
    details.querySelector("summary small").textContent = shape.doc;
    details.dataset.shape = select.value;
    return true;
  } catch (error) {
    select.value = details.dataset.shape;   // the table keeps the shape it shows
    showError(error.message);
    return false;
  }
}

async function changed(spec, delay = 250) {
  const [table, name] = spec.key.split(".");
  if (name === "kind" && SIGNAL_TABLES.includes(table)) {
    if (!(await reshape(table, document.querySelector(`[data-key="${spec.key}"]`)))) return;
  }
  clearTimeout(state.timer);
  state.timer = setTimeout(run, delay);
}

async function openSource(source) {
  try {
    const answer = await api("/api/scenario", { source, overrides: {} });
    state.source = source;       // only once it opened: a bad file leaves the last one
    state.previous = ehsa.lastRun = state.shown = state.asked = null;
    showControls(answer.tables);
    await run();
  } catch (error) {
    showError(error.message);
    $("source").value = sourceValue(state.source);   // the list shows what is open
  }
}

const sourceValue = (source) => (source?.preset ? "preset:" + source.preset : source?.file ? "file:" + source.file : "");

// ---- runs ------------------------------------------------------------------------

function showError(message) {
  for (const node of document.querySelectorAll("[data-message]")) node.textContent = "";
  for (const node of document.querySelectorAll(".control.invalid")) node.classList.remove("invalid");
  $("error").textContent = "";
  if (!message) return;
  const unplaced = [];
  let last = null;   // a clause that names no key goes on with the one before it
  for (const clause of message.split("; ")) {
    const key = clause.split(/[\s=:]/)[0];
    const where = document.querySelector(`[data-message="${CSS.escape(key)}"]`) || (key.includes(".") ? null : last);
    if (where) {
      where.textContent = where.textContent ? where.textContent + "; " + clause : clause;
      where.parentElement.classList.add("invalid");
      last = where;
    } else {
      unplaced.push(clause);
    }
  }
  $("error").textContent = unplaced.join("; ");
  $("status").textContent = ehsa.lastRun ? "invalid input: showing the last good run" : "invalid input";
}

// Run the scenario as the page shows it, unless that is the run last asked for (leaving
// a field after its edit ran changes nothing). The run shown becomes "the previous run"
// once a run of another scenario replaces it; another overlay of models does not.
async function run() {
  const body = { source: state.source, overrides: overrides(), models: chosenModels() };
  const asked = JSON.stringify(body), scenario = JSON.stringify([body.source, body.overrides]);
  if (asked === state.asked) return;
  state.asked = asked;
  const sequence = ++state.sequence;
  const began = performance.now();
  try {
    const answer = await api("/api/run", body);
    if (sequence !== state.sequence) return;
    showError("");
    if (ehsa.lastRun && scenario !== state.shown) state.previous = ehsa.lastRun;   // openSource clears both
    state.shown = scenario;
    ehsa.lastRun = answer;
    ehsa.runs += 1;
    draw(answer);
    const ms = (ehsa.lastUpdateMs = performance.now() - began);
    $("status").textContent = `ran in ${(answer.seconds * 1e3).toFixed(0)} ms, shown in ${ms.toFixed(0)} ms`;
  } catch (error) {
    if (sequence === state.sequence) showError(error.message);
  }
}

function draw(answer) {
  const runs = answer.runs.map((r, i) => ({ ...r, color: COLORS[i % COLORS.length], dash: "" }));
  if ($("previous").checked && state.previous) {
    runs.push({ ...state.previous.runs[0], label: "previous", color: "#999", dash: "4 3" });
  }
  showMetrics(runs, answer.metric_info);
  const plots = $("plots");
  plots.replaceChildren();
  ehsa.plotted = {};
  const several = runs.length > 1;
  for (const panel of answer.panels) {
    const series = [];
    for (const [i, r] of runs.entries()) {
      for (const [j, channel] of panel.channels.entries()) {
        if (!(channel in r.traces) || (i > 0 && INPUTS.has(channel))) continue;
        const input = INPUTS.has(channel);
        series.push({
          x: r.t, y: r.traces[channel].map((v) => v * panel.scale),
          label: several ? `${LABELS[channel]} ${input ? "" : r.label}`.trim() : LABELS[channel],
          color: input ? "#555" : several ? r.color : COLORS[j],
          dash: input ? "5 3" : r.dash, key: i === 0 ? channel : `${channel}:${r.label}`,
        });
      }
    }
    plots.append(figure(`${panel.title} [${panel.unit}]`, series, panel.title));
  }
  // The rest phase, where the friction models part ways: the error (servo) or the position.
  const zoom = [];
  for (const r of runs) {
    const keep = r.t.map((t, i) => (t >= answer.zoom_start ? i : -1)).filter((i) => i >= 0);
    const servo = answer.kind === "ehsa";
    const y = keep.map((i) => (servo ? r.traces.com[i] - r.traces.xj[i] : r.traces.x[i]) * (servo ? 1e6 : 1e3));
    zoom.push({ x: keep.map((i) => r.t[i]), y, label: r.label, color: r.color, dash: r.dash,
                key: r === runs[0] ? "error" : `error:${r.label}` });
  }
  const zoomTitle = answer.kind === "ehsa" ? "rest phase: error Com − XJ [µm]" : "rest phase: position [mm]";
  plots.append(figure(zoomTitle, zoom, "rest phase"));
}

// "name [unit]", or the name alone where it has no unit.
const labelled = (name, unit) => (unit ? `${name} [${unit}]` : name);

function showMetrics(runs, info) {
  const table = $("metrics");
  const names = Object.keys(runs[0].metrics);
  const format = (v) => {
    if (v === null) return "–";
    if (typeof v !== "number") return String(v);
    return v !== 0 && Math.abs(v) < 1e-3 ? v.toExponential(5).replace(/\.?0+e/, "e") : Number(v.toPrecision(6)).toString();
  };
  table.replaceChildren(
    el("tr", {}, el("th", { text: "metric" }), ...runs.map((r) => el("th", { text: r.label }))),
    ...names.map((name) => el("tr", { "data-metric": name, title: info[name].description },
      el("td", { text: labelled(name, info[name].unit) }),
      ...runs.map((r) => el("td", { text: format(r.metrics[name]) })))));
}

// ---- plots -----------------------------------------------------------------------

function ticks(low, high, count = 5) {
  const raw = (high - low) / count;
  const step = [1, 2, 5, 10].map((m) => m * 10 ** Math.floor(Math.log10(raw))).find((s) => s >= raw);
  const out = [];
  const first = Math.ceil(low / step);
  for (let k = 0; k <= count + 1; k++) {   // counted, not accumulated: no endless loop
    const v = (first + k) * step;
    if (v > high + step * 1e-9) break;
    out.push(+v.toPrecision(12));
  }
  return out;
}

// A tick's label: short, in exponent form for small and large magnitudes.
const tickText = (v) => (v !== 0 && (Math.abs(v) < 1e-3 || Math.abs(v) >= 1e5)
  ? Number(v.toPrecision(3)).toExponential() : Number(v.toPrecision(4)).toString());

// The range of `values`, widened where it is too narrow to draw (a constant, or a few ulps).
function extent(values) {
  let low = Infinity, high = -Infinity;
  for (const v of values) { if (v < low) low = v; if (v > high) high = v; }
  const least = 1e-9 * Math.max(Math.abs(low), Math.abs(high)) || 1e-12;
  if (high - low < least) { const middle = (low + high) / 2; low = middle - least; high = middle + least; }
  return [low, high];
}

// A line (or scatter) chart of `series` [{x, y, label, color, dash}] in an SVG.
function chart(series, { xlabel = "t [s]", points = false, onPick = null, selected = null } = {}) {
  const W = 460, H = 230, L = 58, R = 22, T = 8, B = 34;
  const svg = svgEl("svg", { viewBox: `0 0 ${W} ${H}`, width: "100%" });
  const xs = series.flatMap((s) => s.x), ys = series.flatMap((s) => s.y).filter(Number.isFinite);
  if (!xs.length) return svg;
  const [x0, x1] = extent(xs), [y0, y1] = extent(ys);
  const px = (x) => L + ((x - x0) / (x1 - x0)) * (W - L - R);
  const py = (y) => H - B - ((y - y0) / (y1 - y0)) * (H - T - B);
  svg.scale = { px, py };
  for (const v of ticks(y0, y1)) {
    svg.append(svgEl("line", { x1: L, x2: W - R, y1: py(v), y2: py(v), class: "axis" }));
    const label = svgEl("text", { x: L - 4, y: py(v) + 4, "text-anchor": "end" });
    label.textContent = tickText(v);
    svg.append(label);
  }
  for (const v of ticks(x0, x1)) {
    const label = svgEl("text", { x: px(v), y: H - B + 14, "text-anchor": "middle" });
    label.textContent = tickText(v);
    svg.append(label);
  }
  const caption = svgEl("text", { x: (L + W - R) / 2, y: H - 4, "text-anchor": "middle" });
  caption.textContent = xlabel;
  svg.append(caption);
  series.forEach((s, k) => {
    if (points) {
      s.x.forEach((x, i) => {
        if (!Number.isFinite(s.y[i])) return;
        const dot = svgEl("circle", { cx: px(x), cy: py(s.y[i]), r: 3.2, fill: s.color, class: "point",
                                      "data-index": i, "fill-opacity": 0.75 });
        if (selected === i) dot.classList.add("selected");
        if (onPick) dot.addEventListener("click", () => onPick(i));
        svg.append(dot);
      });
    } else {
      const line = svgEl("polyline", { fill: "none", stroke: s.color, "stroke-width": 1.4,
                                       "stroke-dasharray": s.dash || "", "data-series": s.label,
                                       points: s.x.map((x, i) => `${px(x).toFixed(2)},${py(s.y[i]).toFixed(2)}`).join(" ") });
      svg.append(line);
    }
    const legend = svgEl("text", { x: W - R - 4, y: T + 12 + 13 * k, "text-anchor": "end", fill: s.color });
    legend.textContent = s.label;
    legend.style.fill = s.color;   // the style sheet's text colour would win over the attribute
    svg.append(legend);
  });
  return svg;
}

function figure(title, series, name) {
  ehsa.plotted[name] = {};
  for (const s of series) if (s.key) ehsa.plotted[name][s.key] = { x: s.x, y: s.y };
  return el("figure", { "data-panel": name }, el("figcaption", { text: title }), chart(series));
}

// ---- results ---------------------------------------------------------------------

const results = { sweep: null, selected: null, sequence: 0 };

async function openFolder(value) {
  const sequence = ++results.sequence;
  results.sweep = results.selected = null;
  $("results-error").textContent = "";
  const out = $("results-output");
  out.replaceChildren();
  $("sweep-controls").hidden = true;
  if (!value) return;
  const [kind, path] = [value.slice(0, value.indexOf(":")), value.slice(value.indexOf(":") + 1)];
  try {
    if (kind === "sweep") {
      const sweep = await api(`/api/sweep?path=${encodeURIComponent(path)}`);
      if (sequence !== results.sequence) return;
      results.sweep = sweep;
      const fill = (select, names) => select.replaceChildren(...names.map((n) => el("option", { value: n, text: n })));
      fill($("metric"), results.sweep.metrics);
      fill($("parameter"), results.sweep.parameters);
      $("sweep-controls").hidden = false;
      drawSweep();
    } else if (kind === "diagnosis") {
      const found = await api(`/api/diagnosis?path=${encodeURIComponent(path)}`);
      if (sequence === results.sequence) drawDiagnosis(found);
    } else {
      const fit = await api(`/api/fit?path=${encodeURIComponent(path)}`);
      if (sequence === results.sequence) drawFit(fit);
    }
  } catch (error) {
    $("results-error").textContent = error.message;
  }
}

function drawSweep() {
  const sweep = results.sweep, out = $("results-output");
  const metric = $("metric").value, parameter = $("parameter").value;
  const named = (name) => labelled(name, sweep.units[name]);
  const values = sweep.columns[metric] || [];
  const ok = sweep.columns.status.map((s) => s === "ok");
  out.replaceChildren(el("p", { text: `${values.length} runs, ${ok.filter(Boolean).length} ok` }));
  // Histogram of the metric.
  const finite = values.filter((v, i) => ok[i] && Number.isFinite(v));
  if (finite.length) {
    const [low, high] = extent(finite), bins = Math.min(30, Math.max(5, Math.ceil(Math.sqrt(finite.length))));
    const counts = new Array(bins).fill(0);
    for (const v of finite) counts[Math.min(bins - 1, Math.floor(((v - low) / (high - low)) * bins))] += 1;
    const centres = counts.map((_, i) => low + ((i + 0.5) * (high - low)) / bins);
    out.append(el("figure", { "data-panel": "histogram" }, el("figcaption", { text: `histogram of ${named(metric)}` }),
      bars(centres, counts, named(metric))));
  }
  // Metric against the parameter; a click draws that run's kept traces.
  if (parameter) {
    const raw = sweep.columns[parameter], pick = sweep.columns.run;
    const words = [...new Set(raw.filter((v) => typeof v !== "number"))];   // a swept choice: by index
    const x = words.length ? raw.map((v) => words.indexOf(v)) : raw;
    const series = [{ x: x.filter((_, i) => ok[i]), y: values.filter((_, i) => ok[i]), label: named(metric), color: COLORS[0] }];
    const runsOk = pick.filter((_, i) => ok[i]);
    const choices = words.length ? ` (${words.map((w, i) => `${i} ${w}`).join(", ")})` : "";
    out.append(el("figure", { "data-panel": "scatter" },
      el("figcaption", { text: `${named(metric)} against ${named(parameter)}${choices}` }),
      chart(series, { xlabel: named(parameter), points: true, selected: results.selected?.index,
                      onPick: (i) => selectRun(runsOk[i], i) })));
  }
  if (sweep.axes.length >= 2) out.append(map(sweep, metric, sweep.axes[0], sweep.axes[1], ok, named));
  if (results.selected?.traces) out.append(results.selected.figure);
}

// A histogram: a bar per bin, on the axes of a chart of the bins' tops.
function bars(centres, counts, label) {
  const width = centres.length > 1 ? centres[1] - centres[0] : 1;
  const edges = [centres[0] - width / 2, centres.at(-1) + width / 2];
  const svg = chart([{ x: [edges[0], ...centres, edges[1]], y: [0, ...counts, 0], label: "runs", color: COLORS[0] }],
                    { xlabel: label });
  svg.querySelector("polyline").remove();
  const { px, py } = svg.scale;
  centres.forEach((c, i) => svg.append(svgEl("rect", {
    x: px(c - width / 2), width: Math.max(1, px(c + width / 2) - px(c - width / 2) - 1),
    y: py(counts[i]), height: py(0) - py(counts[i]), fill: COLORS[0], "fill-opacity": 0.7, "data-count": counts[i] })));
  return svg;
}

function map(sweep, metric, xKey, yKey, ok, named) {
  const cells = new Map();
  sweep.columns[metric].forEach((v, i) => {
    if (!ok[i] || !Number.isFinite(v)) return;
    const key = JSON.stringify([sweep.columns[xKey][i], sweep.columns[yKey][i]]);
    const cell = cells.get(key) || { sum: 0, n: 0 };
    cell.sum += v; cell.n += 1;
    cells.set(key, cell);
  });
  const xs = [...new Set(sweep.columns[xKey])].sort((a, b) => a - b);
  const ys = [...new Set(sweep.columns[yKey])].sort((a, b) => a - b);
  const means = [...cells.values()].map((c) => c.sum / c.n);
  const [low, high] = extent(means);
  const text = (v) => (typeof v === "number" ? tickText(v) : String(v));
  const L = Math.max(40, 10 + 6.5 * Math.max(...ys.map((y) => text(y).length)));   // room for the longest label
  const W = 460, H = 260, B = 36, cw = (W - L - 10) / xs.length, ch = (H - B - 8) / ys.length;
  const svg = svgEl("svg", { viewBox: `0 0 ${W} ${H}`, width: "100%" });
  for (const [key, cell] of cells) {
    const [x, y] = JSON.parse(key), mean = cell.sum / cell.n, f = (mean - low) / (high - low || 1);
    const rect = svgEl("rect", { x: L + xs.indexOf(x) * cw, y: 8 + (ys.length - 1 - ys.indexOf(y)) * ch,
                                 width: cw - 1, height: ch - 1, "data-mean": mean,
                                 fill: `hsl(${220 - 200 * f}, 70%, ${40 + 20 * f}%)` });
    const tip = svgEl("title"); tip.textContent = `${xKey} = ${x}, ${yKey} = ${y}: mean ${labelled(mean.toPrecision(4), sweep.units[metric])}`;
    rect.append(tip);
    svg.append(rect);
  }
  xs.forEach((x, i) => { const t = svgEl("text", { x: L + (i + 0.5) * cw, y: H - B + 14, "text-anchor": "middle" }); t.textContent = text(x); svg.append(t); });
  ys.forEach((y, i) => { const t = svgEl("text", { x: L - 4, y: 8 + (ys.length - 0.5 - i) * ch, "text-anchor": "end" }); t.textContent = text(y); svg.append(t); });
  const caption = svgEl("text", { x: (L + W) / 2, y: H - 4, "text-anchor": "middle" }); caption.textContent = named(xKey);
  svg.append(caption);
  const range = `${tickText(low)} (blue) … ${tickText(high)} (red)`;
  return el("figure", { "data-panel": "map" },
    el("figcaption", { text: `mean ${named(metric)} over ${named(xKey)} (across) and ${named(yKey)} (up): ${range}` }), svg);
}

async function selectRun(run, index) {
  const sweep = results.sweep, selected = (results.selected = { index, run });
  $("results-error").textContent = sweep.traces ? "" : `run ${run}: this sweep kept no traces (traces = {names = […]} in its file)`;
  if (sweep.traces) {
    try {
      const traces = await api(`/api/sweep/traces?path=${encodeURIComponent(sweep.path)}&run=${run}`);
      if (results.selected !== selected) return;   // another run was chosen meanwhile
      const series = Object.keys(traces).filter((k) => k !== "t").map((k, j) => ({
        x: traces.t, y: traces[k], label: labelled(k, sweep.units[k]), color: COLORS[j % COLORS.length], key: k }));
      results.selected.traces = traces;
      ehsa.plotted["run"] = Object.fromEntries(series.map((s) => [s.key, { x: s.x, y: s.y }]));
      results.selected.figure = el("figure", { "data-panel": "run" }, el("figcaption", { text: `run ${run}: kept traces` }), chart(series));
    } catch (error) {
      $("results-error").textContent = error.message;
    }
  }
  if (results.sweep === sweep) drawSweep();
}

function drawFit(answer) {
  const fit = answer.fit, out = $("results-output");
  const rows = Object.entries(fit.parameters || {}).map(([key, e]) => el("tr", { "data-parameter": key },
    el("td", { text: key }), el("td", { text: Number(e.value.toPrecision(6)).toString() }),
    el("td", { text: e.std === null ? "–" : Number(e.std.toPrecision(3)).toString() }),
    el("td", { text: e.ci95 ? `[${e.ci95.map((v) => Number(v.toPrecision(6))).join(", ")}]` : "–" }),
    el("td", { text: e.identifiable ? "yes" : "no" })));
  out.replaceChildren(
    el("h2", { text: `identification: ${fit.converged ? "converged" : "not converged"}` }),
    el("table", {}, el("tr", {}, ...["parameter", "value", "std", "95 % interval", "identifiable"].map((h) => el("th", { text: h }))), ...rows));
  for (const [key, d] of Object.entries(fit.diagnosis || {})) {
    const limit = `${d.direction} ${d.threshold}`;   // a verdict only on an identifiable estimate
    out.append(el("p", { text: d.verdict === "inconclusive" ? `${key}: inconclusive (${limit}: ${d.reason})`
      : `${key}: ${d.verdict === "fault" ? "FAULT" : d.verdict} (${limit}: probability ${d.probability.toFixed(3)})` }));
  }
  if (answer.figure) out.append(el("img", { class: "figure", alt: "the fit", src: `/api/image?path=${encodeURIComponent(answer.figure)}` }));
}

function drawDiagnosis(answer) {
  const d = answer.diagnosis, out = $("results-output");
  const number = (v, digits) => (v === null || v === undefined ? "–" : Number(v.toPrecision(digits)).toString());
  out.replaceChildren(
    el("h2", { text: `diagnosis: ${d.verdict}`, "data-verdict": d.verdict }),
    el("p", { text: d.explanation }));
  if (d.separating) out.append(el("p", { text: d.separating }));
  if (d.faults.length) {
    out.append(el("table", {},
      el("tr", {}, ...["fault", "value", "95 % interval", "probability beyond its limit"].map((h) => el("th", { text: h }))),
      ...d.faults.map((f) => el("tr", { "data-fault": f.key }, el("td", { text: f.key }), el("td", { text: number(f.value, 6) }),
        el("td", { text: `[${f.ci95.map((v) => number(v, 6)).join(", ")}]` }), el("td", { text: f.probability.toFixed(3) })))));
  }
  out.append(el("table", {},
    el("tr", {}, ...["model", "χ²/N", "Λ", "quantile", "adequate"].map((h) => el("th", { text: h }))),
    ...d.models.map((m) => el("tr", {}, el("td", { text: m.faults.join(" + ") || "healthy" }),
      el("td", { text: number(m.chi2_per_point, 4) }), el("td", { text: number(m.statistic, 4) }),
      el("td", { text: number(m.quantile, 3) }), el("td", { text: m.adequate ? "yes" : "no: " + m.reasons.join("; ") })))));
  if (answer.figure) out.append(el("img", { class: "figure", alt: "the diagnosis", src: `/api/image?path=${encodeURIComponent(answer.figure)}` }));
}

// ---- downloads and start ---------------------------------------------------------

async function download(what, name) {
  try {
    const blob = await api(`/api/download/${what}`, { source: state.source, overrides: overrides() });
    const link = el("a", { href: URL.createObjectURL(blob), download: name });
    document.body.append(link);
    link.click();
    link.remove();
    URL.revokeObjectURL(link.href);
  } catch (error) {
    showError(error.message);
  }
}

async function start() {
  const info = (ehsa.start = await api("/api/start"));
  const source = $("source");
  source.replaceChildren(
    el("optgroup", { label: "presets" }, ...info.presets.map((p) => el("option", { value: "preset:" + p, text: p }))),
    el("optgroup", { label: "files" }, ...info.files.map((f) => el("option", { value: "file:" + f, text: f }))));
  const first = info.start.preset ? "preset:" + info.start.preset : "file:" + info.start.file;
  source.value = first;
  source.addEventListener("change", () => {
    const [how, ...rest] = source.value.split(":");
    openSource({ [how]: rest.join(":") });
  });
  $("upload").addEventListener("change", async () => {
    const file = $("upload").files[0];
    if (file) openSource({ toml: await file.text() });
  });
  $("models").replaceChildren(...info.models.map((m) =>
    el("label", {}, el("input", { type: "checkbox", value: m, "data-model": m }), " " + m)));
  for (const box of document.querySelectorAll("#models input")) box.addEventListener("change", () => run());
  $("previous").addEventListener("change", () => ehsa.lastRun && draw(ehsa.lastRun));   // no new run
  $("download-toml").addEventListener("click", () => download("toml", "scenario.toml"));
  $("download-csv").addEventListener("click", () => download("csv", "traces.csv"));
  const folder = $("folder");
  folder.replaceChildren(el("option", { value: "", text: "(choose)" }),
    ...info.sweeps.map((p) => el("option", { value: "sweep:" + p, text: "sweep: " + p })),
    ...info.fits.map((p) => el("option", { value: "fit:" + p, text: "identification: " + p })),
    ...info.diagnoses.map((p) => el("option", { value: "diagnosis:" + p, text: "diagnosis: " + p })));
  folder.addEventListener("change", () => openFolder(folder.value));
  $("metric").addEventListener("change", drawSweep);
  $("parameter").addEventListener("change", drawSweep);
  for (const tab of document.querySelectorAll(".tab")) {
    tab.addEventListener("click", () => {
      for (const t of document.querySelectorAll(".tab")) t.classList.toggle("active", t === tab);
      for (const view of document.querySelectorAll(".view")) view.hidden = view.id !== "view-" + tab.dataset.view;
    });
  }
  await openSource(info.start);
}

start().catch((error) => showError(error.message));
