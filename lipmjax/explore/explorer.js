// lipmjax map explorer: interactive push-recovery maps of one or more sweep folders.
// The data (lipmjax/explore/data.py) hold one entry per (method, cell); a map aggregates the
// cells over the axes it does not show, as the PNG maps do (lipmjax/scenarios/mapinfo.py).
"use strict";

const DATA = JSON.parse(document.getElementById("lipmjax-data").textContent);
const BOUNDARY = "50 % no-fall boundary (where the cells' fraction crosses 0.5)";
const REFERENCE = "reference (closed form, impulsive push, alternating legs): ";
const MAX_DISCRETE = 8;
const STRENGTHS = ["impulse", "magnitude"];
const COLORS = {com: "#1f77b4", zmp: "#d62728", left: "#2ca02c", right: "#9467bd", icp: "#ff7f0e"};
const RDYLGN = ["#a50026", "#d73027", "#f46d43", "#fdae61", "#fee08b", "#ffffbf", "#d9ef8b",
                "#a6d96a", "#66bd63", "#1a9850", "#006837"];
const PUOR = ["#7f3b08", "#b35806", "#e08214", "#fdb863", "#fee0b6", "#f7f7f7", "#d8daeb",
              "#b2abd2", "#8073ac", "#542788", "#2d004b"];
const AGREE = ["#b2182b", "#d6604d", "#f4a582", "#fddbc7", "#d1e5f0", "#92c5de", "#4393c3", "#2166ac"];
const N = DATA.sweeps.length;
const LINKED = Boolean(DATA.linked);  // the folders share their axes: one set of controls
const GAP = DATA.gap && DATA.gap.ok ? DATA.gap : null;
const SHARED = LINKED ? initialState(DATA.sweeps[0]) : null;
const state = DATA.sweeps.map((s) => SHARED || initialState(s));
const PLOT_CONFIG = {displaylogo: false, responsive: true};

function fmt(v, digits = 4) {
  if (v === null || v === undefined || Number.isNaN(v)) return "-";
  if (typeof v === "string" || typeof v === "boolean") return String(v);
  return Number(v.toPrecision(digits)).toString();
}

function axisIndex(sweep, name) { return sweep.axes.findIndex((a) => a.name === name); }

function initialState(sweep) {
  const names = sweep.axes.map((a) => a.name);
  const spec = sweep.maps[0] || {x: names[0], y: names[1] || names[0], where: {}};
  const fixed = {};
  for (const a of sweep.axes) {
    fixed[a.name] = -1;  // -1: averaged over
    const w = spec.where ? spec.where[a.name] : undefined;
    if (w !== undefined) {
      const i = a.values.findIndex((v) => (typeof v === "number" ? Math.abs(v - w) <= 1e-9 * Math.max(1, Math.abs(w)) : v === w));
      if (i >= 0) fixed[a.name] = i;
    }
  }
  return {x: spec.x, y: spec.y, fixed};
}

function valueText(axis, i) {
  const v = axis.values[i];
  if (axis.name === "direction" && v === "toward_swing") return "lateral, toward the swing foot";
  const unit = axis.unit && axis.unit !== "-" ? " " + axis.unit : "";
  return fmt(v) + unit;
}

function lerpColors(list, n) {
  if (n === 1) return [list[list.length - 1]];
  const out = [];
  for (let i = 0; i < n; i++) out.push(list[Math.round(i * (list.length - 1) / (n - 1))]);
  return out;
}

// discrete colour scale: one colour per possible value lo..hi in steps of 1/k
function discreteScale(list, lo, k) {
  const values = [];
  for (let j = lo; j <= k; j++) values.push(j / k);
  const colors = lerpColors(list, values.length);
  const scale = [];
  values.forEach((_, i) => {
    scale.push([i / values.length, colors[i]]);
    scale.push([(i + 1) / values.length, colors[i]]);
  });
  return {scale, values};
}

function continuousScale(list) { return list.map((c, i) => [i / (list.length - 1), c]); }

// every cell of `sweep` for `method` matching the sliders, aggregated on the (x, y) grid;
// `gapCounts` (the gap's four category counts per cell of the first folder): summed too
function grid(sweep, st, m, gapCounts = null) {
  const ax = sweep.axes, c = sweep.cells;
  const xa = ax[axisIndex(sweep, st.x)], ya = ax[axisIndex(sweep, st.y)];
  const nx = xa.values.length, ny = ya.values.length;
  const nf = new Float64Array(nx * ny), n = new Float64Array(nx * ny);
  const lim = new Float64Array(nx * ny), limN = new Float64Array(nx * ny);
  const share = new Float64Array(nx * ny);
  const rep = new Int32Array(nx * ny).fill(-1), repScore = new Float64Array(nx * ny).fill(Infinity);
  const gc = gapCounts ? Array.from({length: nx * ny}, () => [0, 0, 0, 0]) : null;
  const others = ax.filter((a) => a.name !== st.x && a.name !== st.y);
  const strength = STRENGTHS.find((s) => s === st.x || s === st.y);
  for (let k = 0; k < c.method.length; k++) {
    if (c.method[k] !== m) continue;
    let ok = true, score = 0;
    for (const a of others) {
      const f = st.fixed[a.name], v = c.axes[a.name][k];
      if (f >= 0 && v !== f) { ok = false; break; }
      if (f < 0) score += Math.abs(v - Math.floor((a.values.length - 1) / 2));
    }
    if (!ok) continue;
    const i = c.axes[st.y][k] * nx + c.axes[st.x][k];
    nf[i] += c.no_fall[k]; n[i] += c.n[k];
    if (c.limit_impulse && c.limit_impulse[k] !== null) {
      const l = c.limit_impulse[k];
      lim[i] += strength === "magnitude" ? l / c.duration[k] : l;
      limN[i] += 1;
      if (c.impulse && l > 0) share[i] += c.impulse[k] / l;
    }
    if (score < repScore[i]) { repScore[i] = score; rep[i] = k; }
    if (gc) for (let j = 0; j < 4; j++) gc[i][j] += gapCounts[k][j];
  }
  const z = [], count = [], limit = [], shares = [], reps = [], gaps = [];
  for (let iy = 0; iy < ny; iy++) {
    const zr = [], cr = [], lr = [], sr = [], rr = [], gr = [];
    for (let ix = 0; ix < nx; ix++) {
      const i = iy * nx + ix;
      zr.push(n[i] > 0 ? nf[i] / n[i] : null); cr.push([nf[i], n[i]]);
      lr.push(limN[i] > 0 ? lim[i] / limN[i] : null); sr.push(limN[i] > 0 ? share[i] / limN[i] : null);
      rr.push(rep[i]); if (gc) gr.push(gc[i]);
    }
    z.push(zr); count.push(cr); limit.push(lr); shares.push(sr); reps.push(rr); gaps.push(gr);
  }
  return {xa, ya, z, count, limit, shares, reps, others, strength, gaps};
}

function discreteCount(grids) {
  const seen = new Set();
  for (const g of grids) for (const row of g.count) for (const [, n] of row) if (n > 0) seen.add(n);
  if (seen.size === 1) { const k = [...seen][0]; if (k <= MAX_DISCRETE) return k; }
  return null;
}

function averagedText(sweep, st) {
  const parts = [], fixed = [];
  for (const a of sweep.axes) {
    if (a.name === st.x || a.name === st.y) continue;
    const f = st.fixed[a.name];
    if (f >= 0 || a.values.length === 1) fixed.push(`${a.short} ${valueText(a, Math.max(f, 0))}`);
    else parts.push(`${a.values.length} ${a.short}s (${fmt(a.values[0])} .. ${fmt(a.values[a.values.length - 1])}${a.unit && a.unit !== "-" ? " " + a.unit : ""})`);
  }
  let text = "each cell: the share of its pushes that did not fall";
  if (parts.length) text += ", averaged over " + parts.join(" x ");
  if (sweep.replicas > 1) text += `${parts.length ? " x " : ", over "}${sweep.replicas} jittered replicas`;
  if (!parts.length && sweep.replicas <= 1) text += " (one push per cell: 0 or 1)";
  if (fixed.length) text += "; at " + fixed.join(", ");
  return text;
}

function hoverText(sweep, g, m, diff) {
  const rows = [];
  for (let iy = 0; iy < g.ya.values.length; iy++) {
    const r = [];
    for (let ix = 0; ix < g.xa.values.length; ix++) {
      const [nf, n] = g.count[iy][ix];
      let t = `${g.xa.short} ${valueText(g.xa, ix)}, ${g.ya.short} ${valueText(g.ya, iy)}<br>`;
      if (diff) t += diff[iy][ix];
      else if (n === 0) t += "no pushes here";
      else t += `recovered ${nf} of ${n} pushes (${fmt(100 * nf / n, 3)} %)`;
      if (!diff && sweep.limit) {
        const l = g.limit[iy][ix];
        if (l !== null && g.strength) {
          const u = g.strength === "magnitude" ? "N" : "N s";
          t += `<br>${sweep.limit_label}: ${fmt(l, 3)} ${u}; this push: ${fmt(100 * g.shares[iy][ix], 3)} % of it`;
        } else if (l === null) t += `<br>${sweep.limit_label}: not in this cell's rows`;
      } else if (!diff) t += `<br>${sweep.limit_label}: not in this sweep's table`;
      t += `<br><i>click: ${sweep.replay ? "replay" : "the stored outcome of"} this cell's push${LINKED ? " in every folder" : ""}</i>`;
      r.push(t);
    }
    rows.push(r);
  }
  return rows;
}

// the map's range: from the first cell's lower edge to the last cell's upper edge
function edges(values) {
  if (values.length === 1) return [values[0] - 0.5, values[0] + 0.5];
  const n = values.length;
  return [values[0] - (values[1] - values[0]) / 2, values[n - 1] + (values[n - 1] - values[n - 2]) / 2];
}

function axisValues(axis) { return axis.values.map((v) => (typeof v === "number" ? v : String(v))); }

function heatTrace(g, z, scale, zmin, zmax, ticks, text, name, showscale) {
  const tr = {type: "heatmap", x: axisValues(g.xa), y: axisValues(g.ya), z, zmin, zmax,
              colorscale: scale, text, hoverinfo: "text", name, showscale, xgap: 0, ygap: 0,
              colorbar: {len: 0.9, thickness: 12}};
  if (ticks) { tr.colorbar.tickvals = ticks.values; tr.colorbar.ticktext = ticks.labels; }
  return tr;
}

function overlays(sweep, g, st, m, legendShown) {
  const out = [];
  const frac = g.z;
  const flat = frac.flat().filter((v) => v !== null);
  if (g.xa.values.length > 1 && g.ya.values.length > 1 && Math.min(...flat) < 0.5 && Math.max(...flat) > 0.5) {
    out.push({type: "contour", x: axisValues(g.xa), y: axisValues(g.ya), z: frac, showscale: false,
              contours: {start: 0.5, end: 0.5, size: 1, coloring: "none"}, line: {color: "black", width: 2},
              name: BOUNDARY, showlegend: !legendShown.has(BOUNDARY), hoverinfo: "skip"});
    legendShown.add(BOUNDARY);
  }
  if (sweep.limit && g.strength) {
    const along = g.strength === st.y ? "x" : "y";
    const axis = along === "x" ? g.xa : g.ya;
    const t = [], v = [];
    for (let i = 0; i < axis.values.length; i++) {
      let s = 0, k = 0;
      for (let j = 0; j < (along === "x" ? g.ya.values.length : g.xa.values.length); j++) {
        const l = along === "x" ? g.limit[j][i] : g.limit[i][j];
        if (l !== null) { s += l; k++; }
      }
      if (k) { t.push(axis.values[i]); v.push(s / k); }
    }
    out.push({type: "scatter", mode: "lines", x: along === "x" ? t : v, y: along === "x" ? v : t,
              line: {color: "#1f77b4", width: 3}, name: sweep.limit_label,
              showlegend: !legendShown.has(sweep.limit_label), hoverinfo: "skip"});
    legendShown.add(sweep.limit_label);
  }
  const ref = sweep.reference[sweep.methods[m]];
  const onset = [st.x, st.y].find((a) => a === "onset_phase" || a === "onset");
  const other = onset === st.x ? st.y : st.x;
  const line = (name, xs, ys, dash) => {
    out.push({type: "scatter", mode: "lines", x: xs, y: ys, line: {color: "#222", width: 1.3, dash},
              name, showlegend: !legendShown.has(name), hoverinfo: "skip"});
    legendShown.add(name);
  };
  const constant = ref && !(onset && ref.axis === onset && other === "impulse") ? [
    ["1-step capture limit, most permissive onset", Math.max(...ref.impulse_1step), "dot"],
    ["capture limit (any steps), most permissive onset", Math.max(...ref.impulse_inf), "dash"],
    ["capture limit (any steps), least permissive onset", Math.min(...ref.impulse_inf), "dashdot"]] : [];
  for (const [label, j, dash] of constant) {  // J = const: a line on an impulse axis, J / d on force x duration
    const name = `${REFERENCE}${label}: J = ${j.toFixed(2)} N s`;
    if (st.y === "impulse" || st.x === "impulse") {
      const span = (st.y === "impulse" ? g.xa : g.ya).values.filter((v) => typeof v === "number");
      const ends = [Math.min(...span), Math.max(...span)];
      if (st.y === "impulse") line(name, ends, [j, j], dash); else line(name, [j, j], ends, dash);
    } else if ((st.x === "magnitude" && st.y === "duration") || (st.x === "duration" && st.y === "magnitude")) {
      const durations = (st.y === "duration" ? g.ya : g.xa).values;
      const d0 = Math.max(Math.min(...durations), 1e-3), d1 = Math.max(...durations);
      const ds = Array.from({length: 100}, (_, i) => d0 + (d1 - d0) * i / 99);
      const ms = ds.map((d) => j / d);
      if (st.y === "duration") line(name, ms, ds, dash); else line(name, ds, ms, dash);
    }
  }
  if (ref && onset && ref.axis === onset && other === "impulse") {
    for (const [key, label, dash] of [["impulse_1step", "1-step capture limit of each onset", "dot"],
                                      ["impulse_inf", "capture limit of each onset (any number of steps)", "dash"]]) {
      const name = REFERENCE + label;
      const xs = onset === st.x ? ref[onset] : ref[key], ys = onset === st.x ? ref[key] : ref[onset];
      out.push({type: "scatter", mode: "lines", x: xs, y: ys, line: {color: "#222", width: 1.3, dash},
                name, showlegend: !legendShown.has(name), hoverinfo: "skip"});
      legendShown.add(name);
    }
  }
  // long legend entries wrap (plotly's legend does not): none runs past its map
  // (`meta` keeps the entry's one-line name for the checks below and the tests)
  for (const t of out) { t.meta = t.name; t.name = wrapLegend(t.name); }
  return out;
}

const LEGEND_LINE = 62;  // characters per legend line at the maps' 10 px legend font
function wrapLegend(text) {
  const lines = [];
  let line = "";
  // a value and its unit stay on one line ("J = 5.42 N s")
  const words = String(text).replace(/J = ([-\d.]+) N s/g, "J\u00a0=\u00a0$1\u00a0N\u00a0s").split(" ");
  for (const word of words) {
    if (line && line.length + 1 + word.length > LEGEND_LINE) { lines.push(line); line = word; }
    else line = line ? `${line} ${word}` : word;
  }
  lines.push(line);
  return lines.join("<br>");
}

function layoutFor(g, title) {
  // side by side: a bottom margin that holds the legend, so that every map of a row (the gap's
  // too, which has no legend) gets the same plot area
  return {title: {text: title, font: {size: 13}}, margin: {l: 70, r: 10, t: 50, b: N > 1 ? 200 : 130},
          xaxis: {title: {text: g.xa.label, font: {size: 11}}, automargin: true},
          yaxis: {title: {text: g.ya.label, font: {size: 11}}, automargin: true},
          showlegend: true, legend: {orientation: "h", x: 0, y: -0.25, yanchor: "top", font: {size: 10}},
          height: 500};
}


function drawSweep(si, grids, k) {
  const sweep = DATA.sweeps[si], st = state[si];
  const root = document.getElementById(`sweep-${si}`);
  root.querySelector(".caption").textContent = averagedText(sweep, st);
  const notes = [];
  if (!sweep.limit) notes.push(`${sweep.limit_label}: not drawn, the table has no limit_impulse column`);
  else if (!grids[0].strength) notes.push(`${sweep.limit_label}: not drawn, neither map axis is a push strength (impulse or force)`);
  const noteBox = root.querySelector(".notes");
  let scale, ticks = null;
  if (k) {
    const d = discreteScale(RDYLGN, 0, k);
    scale = d.scale;
    ticks = {values: d.values.map((v, i) => (i + 0.5) / d.values.length), labels: k === 1 ? ["falls", "recovers"] : d.values.map((v) => `${Math.round(v * k)}/${k}`)};
  } else scale = continuousScale(RDYLGN);
  let referenceDrawn = false;
  grids.forEach((g, m) => {
    const div = root.querySelector(`.map-${m}`);
    const recovered = g.z.flat().filter((v) => v !== null);
    const mean = recovered.reduce((a, b) => a + b, 0) / Math.max(recovered.length, 1);
    const traces = [heatTrace(g, g.z, scale, 0, 1, ticks, hoverText(sweep, g, m), sweep.methods[m], true),
                    ...overlays(sweep, g, st, m, new Set())];
    referenceDrawn = referenceDrawn || traces.some((t) => String(t.meta ?? t.name).startsWith(REFERENCE));
    const who = N > 1 ? `${sweep.label}, ` : "";
    const layout = layoutFor(g, `${who}${sweep.methods[m]}: recovers ${fmt(100 * mean, 2)} % of these pushes`);
    // the panel's own x range: a reference line must not stretch the map
    if (g.xa.values.every((v) => typeof v === "number")) layout.xaxis.range = edges(g.xa.values);
    if (g.ya.values.every((v) => typeof v === "number")) layout.yaxis.range = edges(g.ya.values);
    Plotly.react(div, traces, layout, PLOT_CONFIG);
    bindClick(div, si, m);
  });
  if (referenceDrawn && sweep.reference_text) notes.push(sweep.reference_text);
  else if (Object.keys(sweep.reference).length) notes.push("Reference capture limits (closed form, impulsive push): not drawn, they need an impulse axis, or a force x duration map");
  noteBox.textContent = notes.join(" ");
  if (grids.length === 2) {
    const [a, b] = grids;
    const z = a.z.map((row, iy) => row.map((v, ix) => (v === null || b.z[iy][ix] === null ? null : b.z[iy][ix] - v)));
    const words = z.map((row) => row.map((v) => (v === null ? "no pushes here" : v > 0 ? `only ${sweep.methods[1]} recovers (${fmt(100 * v, 3)} % more)` : v < 0 ? `only ${sweep.methods[0]} recovers (${fmt(-100 * v, 3)} % more)` : "both or neither recover")));
    let dscale, dticks = null;
    if (k) {
      const d = discreteScale(PUOR, -k, k);
      dscale = d.scale;
      dticks = {values: d.values.map((v, i) => -1 + 2 * (i + 0.5) / d.values.length),
                labels: k === 1 ? [`only ${sweep.methods[0]}`, "both or neither", `only ${sweep.methods[1]}`] : d.values.map((v) => fmt(v, 2))};
    } else dscale = continuousScale(PUOR);
    const div = root.querySelector(".map-diff");
    const who = N > 1 ? `${sweep.label}, ` : "";
    Plotly.react(div, [heatTrace(a, z, dscale, -1, 1, dticks, hoverText(sweep, a, 0, words), "difference", true)],
                 layoutFor(a, `${who}difference: ${sweep.methods[1]} - ${sweep.methods[0]} (+: only ${sweep.methods[1]} recovers)`), PLOT_CONFIG);
    bindClick(div, si, 0);
  }
}

// the gap map (lipmjax gap's definition, lipmjax/sweep/gap.py): per method and cell, the share
// of the cell's pushes whose labels (fell or not) agree in the two folders
function drawGap() {
  if (!GAP) return;
  const A = DATA.sweeps[0], [la, lb] = GAP.labels, cat = GAP.categories;
  const grids = A.methods.map((_, m) => grid(A, state[0], m, GAP.counts));
  const totals = new Set();
  for (const g of grids) for (const row of g.gaps) for (const c of row) { const n = c[0] + c[1] + c[2] + c[3]; if (n > 0) totals.add(n); }
  const k = totals.size === 1 && [...totals][0] <= MAX_DISCRETE ? [...totals][0] : null;
  let scale, ticks = null;
  if (k) {
    const d = discreteScale(AGREE, 0, k);
    scale = d.scale;
    ticks = {values: d.values.map((v, i) => (i + 0.5) / d.values.length),
             labels: k === 1 ? ["disagree", "agree"] : d.values.map((v) => `${Math.round(v * k)}/${k} agree`)};
  } else scale = continuousScale(AGREE);
  grids.forEach((g, m) => {
    let agree = 0, total = 0;
    const z = g.gaps.map((row) => row.map((c) => {
      const n = c[0] + c[1] + c[2] + c[3];
      agree += c[0] + c[3]; total += n;
      return n > 0 ? (c[0] + c[3]) / n : null;
    }));
    const words = g.gaps.map((row) => row.map((c) => {
      const n = c[0] + c[1] + c[2] + c[3];
      if (n === 0) return "no pushes here";
      return `labels agree on ${c[0] + c[3]} of ${n} pushes<br>` + cat.map((name, j) => `${name}: ${c[j]}`).join(", ");
    }));
    const div = document.querySelector(`#gap .gap-${m}`);
    const tr = heatTrace(g, z, scale, 0, 1, ticks, hoverText(A, g, m, words), A.methods[m], true);
    const share = total ? agree / total : null;
    div.dataset.agree = String(share);
    div.dataset.pushes = String(total);
    const layout = layoutFor(g, `gap, ${A.methods[m]}: the labels of ${la} and ${lb} agree on ${fmt(100 * share, 3)} % of these pushes`);
    if (g.xa.values.every((v) => typeof v === "number")) layout.xaxis.range = edges(g.xa.values);
    if (g.ya.values.every((v) => typeof v === "number")) layout.yaxis.range = edges(g.ya.values);
    Plotly.react(div, [tr], layout, PLOT_CONFIG);
    bindClick(div, 0, m);
  });
}

function bindClick(div, si, m) {
  div.removeAllListeners && div.removeAllListeners("plotly_click");
  div.on("plotly_click", (ev) => {
    const p = ev.points.find((q) => q.data.type === "heatmap");
    if (!p) return;
    const [iy, ix] = Array.isArray(p.pointIndex) ? p.pointIndex : [p.pointNumber[0], p.pointNumber[1]];
    // the cell's representative push in every linked folder (the same cell: same axes)
    const targets = (LINKED ? DATA.sweeps.map((_, j) => j) : [si]).map((j) => {
      const g = grid(DATA.sweeps[j], state[j], m);
      return {si: j, k: g.reps[iy][ix], where: `${g.xa.short} ${valueText(g.xa, ix)}, ${g.ya.short} ${valueText(g.ya, iy)}`};
    }).filter((t) => t.k >= 0);
    if (targets.length) replayCells(targets);
  });
}

function cellWords(sweep, k) {
  return sweep.axes.map((a) => `${a.short} ${valueText(a, sweep.cells.axes[a.name][k])}`).join(", ");
}

function column(si) { return document.getElementById(`replay-${si}`); }

async function replayCells(targets) {
  const status = document.getElementById("replay-status");
  const first = DATA.sweeps[targets[0].si];
  document.getElementById("replay-title").textContent =
    `${targets.length > 1 ? "The same cell in every folder" : first.label}: ${cellWords(first, targets[0].k)}`;
  for (let j = 0; j < N; j++) {
    const col = column(j);
    if (targets.some((t) => t.si === j)) continue;
    col.querySelector(".replay-status").textContent = "not replayed: this folder's axes differ from the clicked one's; click one of its own maps";
    col.querySelector(".outcome").innerHTML = "";
    col.dataset.state = "idle";
  }
  status.dataset.state = "running";
  delete status.dataset.equal;
  if (!DATA.replay) {
    for (const t of targets) showStored(t.si, t.k);
    status.textContent = "stored outcome of this push (a replay needs the server: lipmjax explore " + DATA.sweeps.map((s) => s.folder).join(" ") + ")";
    status.dataset.state = "stored";
    return;
  }
  status.textContent = `replaying every method${targets.length > 1 ? ` in ${targets.length} folders` : ""}...`;
  const t0 = performance.now();
  const results = [];
  for (const t of targets) {
    const sweep = DATA.sweeps[t.si], col = column(t.si);
    const scenario = sweep.cells.scenario[t.k];
    col.dataset.state = "running";
    col.querySelector(".replay-status").textContent = `scenario ${scenario}: replaying...`;
    const t1 = performance.now();
    let res;
    try {
      const r = await fetch("api/replay", {method: "POST", headers: {"Content-Type": "application/json"},
                                            body: JSON.stringify({sweep: t.si, scenario})});
      res = await r.json();
      if (!r.ok) throw new Error(res.error || r.statusText);
    } catch (err) {
      col.querySelector(".replay-status").textContent = `replay failed: ${err.message}`;
      col.dataset.state = "failed";
      status.textContent = `replay failed (${sweep.label}): ${err.message}`;
      status.dataset.state = "failed";
      return;
    }
    res.secs = (performance.now() - t1) / 1000;
    results.push({si: t.si, res});
    showOutcome(t.si, res, scenario);
    drawTraces(t.si, res);
  }
  const equal = results.map((r) => r.res.equal);
  const verdict = equal.includes(false) ? "false" : equal.every((e) => e === null) ? "n/a" : "true";
  status.textContent = `replayed in ${fmt((performance.now() - t0) / 1000, 3)} s through each sweep's own chunk function (lipmjax replay); ` +
    (verdict === "true" ? "every outcome compared equals the stored one, bit for bit" : verdict === "false" ? "a replay DIFFERS from the stored outcome" :
      "cells mode: the stored data are the cell's counts, the replayed label is checked against them");
  status.dataset.state = "done";
  status.dataset.equal = verdict;
  status.dataset.scenario = String(results[0].res.scenario);
  startAnimation(results);
  document.getElementById("replay").scrollIntoView({block: "nearest"});
}

function showStored(si, k) {
  const sweep = DATA.sweeps[si], col = column(si);
  const scenario = sweep.cells.scenario[k];
  const rows = [];
  for (let j = 0; j < sweep.cells.scenario.length; j++) {
    if (sweep.cells.scenario[j] !== scenario) continue;
    const m = sweep.methods[sweep.cells.method[j]];
    rows.push(`<tr data-method="${m}"><td>${m}</td><td class="stored-fell">${sweep.cells.no_fall[j] < sweep.cells.n[j]}</td><td>recovered ${sweep.cells.no_fall[j]} of ${sweep.cells.n[j]}</td></tr>`);
  }
  col.querySelector(".outcome").innerHTML = `<tr><th>method</th><th>fell (stored)</th><th>stored counts</th></tr>` + rows.join("");
  col.querySelector(".replay-status").textContent = `scenario ${scenario}: the stored outcome`;
  col.dataset.state = "stored";
}

const SHOWN = ["fell", "criterion", "fall_time", "steps", "regained", "peak_icp_out", "zmp_sat_time"];

function checkText(res, r) {
  if (res.mode === "cells") {
    const c = r.cell;
    const label = `replica 0 ${r.fell ? "fell" : "recovered"}; the cell: ${c.no_fall} of ${c.n} recovered`;
    if (r.equal === true) return `yes: ${label}`;
    if (r.equal === false) return `NO: ${label}`;
    return `${r.consistent ? "consistent" : "INCONSISTENT"} with the counts: ${label}`;
  }
  return r.equal ? "yes, bit for bit" : "NO: " + Object.keys(r.differences).join(", ");
}

function showOutcome(si, res, scenario) {
  const col = column(si);
  const head = res.mode === "cells" ? "the cell's stored counts (cells mode)" : "equal to the stored row";
  const rows = Object.entries(res.methods).map(([m, r]) => {
    const cells = SHOWN.map((c) => `<td class="replayed-${c}" data-value="${r.replayed[c]}">${fmt(r.replayed[c])}${r.stored[c] !== undefined && String(r.stored[c]) !== String(r.replayed[c]) ? ` (stored ${fmt(r.stored[c])})` : ""}</td>`).join("");
    const why = r.fell ? `fell: ${r.replayed.criterion} at ${fmt(r.replayed.fall_time, 3)} s` : "no fall";
    return `<tr data-method="${m}" data-equal="${r.equal === null ? "n/a" : r.equal}"${res.mode === "cells" ? ` data-consistent="${r.consistent}"` : ""}><td>${m}<br><small>${why}</small></td>${cells}<td>${checkText(res, r)}</td></tr>`;
  });
  col.querySelector(".outcome").innerHTML = `<tr><th>method</th>${SHOWN.map((c) => `<th>${c}</th>`).join("")}<th>${head}</th></tr>` + rows.join("");
  col.querySelector(".criteria").textContent = res.criteria || "";
  const what = res.mode === "cells" ? "its replica 0 (a representative push of the cell)" : "replica 0";
  col.querySelector(".replay-status").textContent = `scenario ${scenario}, ${what}: replayed in ${fmt(res.secs, 3)} s (server: ${fmt(res.replay_s, 3)} s)` +
    (res.equal === true ? "; equal to the stored outcome" : res.equal === false ? "; DIFFERS from the stored outcome" : "");
  col.dataset.state = "done";
  col.dataset.scenario = String(scenario);
  col.dataset.equal = res.equal === null ? "n/a" : String(res.equal);
}

function drawTraces(si, res) {
  const col = column(si);
  const methods = Object.keys(res.methods);
  const time = [], loci = [];
  methods.forEach((m, c) => {
    const f = res.methods[m].frame;
    const axes = [1, 2, 3].map((r) => c * 3 + r);
    const ax = (i) => (axes[i] === 1 ? "" : String(axes[i]));
    const show = c === 0;
    for (const [i, axis] of [[0, "y"], [1, "x"]]) {
      for (const [name, key, color, width] of [["COM", "com", COLORS.com, 2], ["ZMP", "zmp", COLORS.zmp, 1], ["ICP", "icp", COLORS.icp, 1], ["left foot", "left", COLORS.left, 1.3], ["right foot", "right", COLORS.right, 1.3]]) {
        time.push({type: "scatter", mode: "lines", x: f.t, y: f[`${key}_${axis}`], name, legendgroup: name,
                   showlegend: show && i === 0, line: {color, width}, xaxis: "x" + ax(i), yaxis: "y" + ax(i)});
      }
    }
    for (const [name, key, color] of [["left foot", "left", COLORS.left], ["right foot", "right", COLORS.right]]) {
      time.push({type: "scatter", mode: "lines", x: f.t, y: f[`${key}_z`], name, legendgroup: name, showlegend: false,
                 line: {color}, xaxis: "x" + ax(2), yaxis: "y" + ax(2)});
    }
    for (const [name, key, color, width] of [["COM", "com", COLORS.com, 2], ["ZMP", "zmp", COLORS.zmp, 1], ["ICP", "icp", COLORS.icp, 1]]) {
      loci.push({type: "scatter", mode: "lines", x: f[`${key}_y`], y: f[`${key}_x`], name, legendgroup: name,
                 showlegend: c === 0, line: {color, width}, xaxis: c ? "x2" : "x", yaxis: c ? "y2" : "y"});
    }
    for (const [name, key, color] of [["left foot", "left", COLORS.left], ["right foot", "right", COLORS.right]]) {
      const xs = [], ys = [];
      for (let i = 0; i < f.t.length; i++) if (f[`${key}_z`][i] <= 1e-6) { xs.push(f[`${key}_y`][i]); ys.push(f[`${key}_x`][i]); }
      loci.push({type: "scatter", mode: "markers", x: xs, y: ys, name: name + " on the floor", legendgroup: name + "f",
                 showlegend: c === 0, marker: {color, size: 4}, xaxis: c ? "x2" : "x", yaxis: c ? "y2" : "y"});
    }
  });
  const who = N > 1 ? `${DATA.sweeps[si].label}: ` : "";
  const layout = {height: 600, margin: {l: 60, r: 10, t: 40, b: 90}, legend: {orientation: "h", y: -0.1, yanchor: "top"},
                  title: {text: `${who}loci over time (as the paper's Figs. 10-11): COM, ZMP, ICP and feet; grey: the push`, font: {size: 13}}, shapes: []};
  const cols = methods.length;
  methods.forEach((m, c) => {
    const f = res.methods[m].frame;
    const x0 = c / cols + 0.04, x1 = (c + 1) / cols - 0.02;
    const labels = ["lateral y [m]", "sagittal x [m]", "foot height z [m]"];
    const rows = [[0.58, 1.0], [0.24, 0.54], [0.0, 0.2]];
    [0, 1, 2].forEach((r) => {
      const n = c * 3 + r + 1, sfx = n === 1 ? "" : String(n);
      layout["xaxis" + sfx] = {domain: [x0, x1], anchor: "y" + sfx, matches: "x", showticklabels: r === 2,
                               title: r === 2 ? {text: `${m}: time [s]`} : undefined};
      layout["yaxis" + sfx] = {domain: rows[r], anchor: "x" + sfx, title: {text: labels[r], font: {size: 10}}};
      const on = f.force_y.map((v, i) => Math.hypot(v, f.force_x[i]) > 0);
      const first = on.indexOf(true), last = on.lastIndexOf(true);
      if (first >= 0) layout.shapes.push({type: "rect", xref: "x" + sfx, yref: `y${sfx} domain`, x0: f.t[first], x1: f.t[last] + (f.t[1] - f.t[0]), y0: 0, y1: 1, fillcolor: "#ccc", opacity: 0.5, line: {width: 0}, layer: "below"});
    });
  });
  Plotly.react(col.querySelector(".time-plot"), time, layout, PLOT_CONFIG);
  const ll = {height: 420, margin: {l: 60, r: 10, t: 40, b: 50}, grid: {rows: 1, columns: cols, pattern: "independent"},
              title: {text: `${who}top view: COM, ZMP and ICP paths and the footholds`, font: {size: 13}}, legend: {orientation: "h", y: -0.15}};
  methods.forEach((m, c) => {
    const sfx = c ? String(c + 1) : "";
    ll["xaxis" + sfx] = {title: {text: `${m}: lateral y [m]`}};
    ll["yaxis" + sfx] = {title: {text: "sagittal x [m]"}};
  });
  Plotly.react(col.querySelector(".loci-plot"), loci, ll, PLOT_CONFIG);
}

// the step sequence of the point mass, seen from the front (lateral y, height z): legs, feet,
// COM, ZMP, ICP and the push
function pointMassDrawer(canvas, res) {
  const ctx = canvas.getContext("2d");
  const methods = Object.keys(res.methods);
  const frames = methods.map((m) => res.methods[m].frame);
  let lo = Infinity, hi = -Infinity;
  for (const f of frames) for (const key of ["left_y", "right_y", "com_y", "zmp_y"]) for (const v of f[key]) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  const z0 = res.z0 || 0.25, pad = 0.05;
  lo -= pad; hi += pad;
  const w = canvas.width / methods.length, h = canvas.height;
  const scale = Math.min((w - 20) / (hi - lo), (h - 50) / (z0 + 0.05));
  canvas.dataset.frames = String(frames[0].t.length);
  return (i) => {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    methods.forEach((m, c) => {
      const f = frames[c], ox = c * w + 10;
      const X = (y) => ox + (y - lo) * scale, Y = (z) => h - 25 - z * scale;
      ctx.strokeStyle = "#555"; ctx.lineWidth = 1; ctx.beginPath(); ctx.moveTo(ox, Y(0)); ctx.lineTo(ox + w - 20, Y(0)); ctx.stroke();
      const fi = Math.min(i, f.t.length - 1);
      const com = [f.com_y[fi], z0];
      for (const [foot, color] of [["left", COLORS.left], ["right", COLORS.right]]) {
        const fy = f[`${foot}_y`][fi], fz = f[`${foot}_z`][fi];
        ctx.strokeStyle = "#888"; ctx.lineWidth = 3; ctx.beginPath(); ctx.moveTo(X(com[0]), Y(com[1])); ctx.lineTo(X(fy), Y(fz)); ctx.stroke();
        ctx.strokeStyle = color; ctx.lineWidth = 7; ctx.beginPath(); ctx.moveTo(X(fy - 0.03), Y(fz)); ctx.lineTo(X(fy + 0.03), Y(fz)); ctx.stroke();
      }
      ctx.lineWidth = 1;
      ctx.fillStyle = COLORS.zmp; ctx.beginPath(); ctx.arc(X(f.zmp_y[fi]), Y(0), 4, 0, 7); ctx.fill();
      ctx.strokeStyle = COLORS.icp; ctx.lineWidth = 2; const ix = X(f.icp_y[fi]), iy = Y(0) - 8;
      ctx.beginPath(); ctx.moveTo(ix - 5, iy - 5); ctx.lineTo(ix + 5, iy + 5); ctx.moveTo(ix - 5, iy + 5); ctx.lineTo(ix + 5, iy - 5); ctx.stroke();
      ctx.fillStyle = COLORS.com; ctx.beginPath(); ctx.arc(X(com[0]), Y(com[1]), 9, 0, 7); ctx.fill();
      const fy = f.force_y[fi];
      if (Math.abs(fy) > 0) {
        ctx.strokeStyle = "#000"; ctx.lineWidth = 3; ctx.beginPath(); ctx.moveTo(X(com[0]) - Math.sign(fy) * 45, Y(com[1])); ctx.lineTo(X(com[0]) - Math.sign(fy) * 12, Y(com[1])); ctx.stroke();
      }
      ctx.lineWidth = 1;
      ctx.fillStyle = "#000"; ctx.font = "13px sans-serif";
      ctx.fillText(`${m}: t = ${f.t[fi].toFixed(2)} s${f.fell[fi] ? " FELL" : ""}`, ox, 16);
      ctx.font = "11px sans-serif"; ctx.fillStyle = "#444";
      ctx.fillText("point mass, front view (y, z): blue COM, red ZMP, orange x ICP, arrow: push", ox, 32);
    });
  };
}

// the rigid robot (MJX): a stick figure of the trunk and legs from the body positions of the
// replayed rollout (lipmjax/explore/rigid.py), per method a side view (x, z) and a front view (y, z)
function rigidDrawer(canvas, res) {
  const ctx = canvas.getContext("2d");
  const methods = Object.keys(res.methods);
  const figs = methods.map((m) => res.methods[m].rigid);
  const frames = methods.map((m) => res.methods[m].frame);
  // the side view is seen from the robot's right (x forward to the right), the front view from
  // its front (its left, +y, to the right), as MuJoCo's rendering below (lipmjax/backends/mjx/render.py)
  const views = [["side (from its right)", 0, "force_x"], ["front (its left to the right)", 1, "force_y"]];
  const panels = methods.length * views.length;
  const w = canvas.width / panels, h = canvas.height;
  // one scale for every panel (equal aspect), from the extent of all points over time
  const range = views.map(([, axis]) => {
    let lo = Infinity, hi = -Infinity;
    for (const fig of figs) for (const pts of Object.values(fig.points)) for (const p of pts) { lo = Math.min(lo, p[axis]); hi = Math.max(hi, p[axis]); }
    return [lo - 0.03, hi + 0.03];
  });
  let top = 0, bottom = 0;
  for (const fig of figs) for (const pts of Object.values(fig.points)) for (const p of pts) { top = Math.max(top, p[2]); bottom = Math.min(bottom, p[2]); }
  const scale = Math.min(...range.map(([lo, hi]) => (w - 20) / (hi - lo)), (h - 60) / (top - bottom + 0.02));
  const color = (a) => (a.startsWith("left") ? COLORS.left : a.startsWith("right") ? COLORS.right : "#555");
  canvas.dataset.frames = String(figs[0].points.pelvis.length);
  canvas.dataset.links = String(figs[0].links.length);
  return (i) => {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    methods.forEach((m, c) => {
      const fig = figs[c], f = frames[c];
      const fi = Math.min(i, fig.points.pelvis.length - 1);
      views.forEach(([label, axis, force], v) => {
        const ox = (c * views.length + v) * w + 10, [lo] = range[v];
        const X = (p) => ox + (p[axis] - lo) * scale, Y = (p) => h - 20 - (p[2] - bottom) * scale;
        ctx.strokeStyle = "#555"; ctx.lineWidth = 1; ctx.beginPath(); ctx.moveTo(ox, Y([0, 0, 0])); ctx.lineTo(ox + w - 20, Y([0, 0, 0])); ctx.stroke();
        for (const [a, b] of fig.links) {
          const pa = fig.points[a][fi], pb = fig.points[b][fi];
          ctx.strokeStyle = color(a); ctx.lineWidth = a === "head" ? 6 : 3;
          ctx.beginPath(); ctx.moveTo(X(pa), Y(pa)); ctx.lineTo(X(pb), Y(pb)); ctx.stroke();
        }
        const com = fig.points.com[fi];
        ctx.fillStyle = COLORS.com; ctx.beginPath(); ctx.arc(X(com), Y(com), 6, 0, 7); ctx.fill();
        const push = f[force][Math.min(fi, f[force].length - 1)];
        if (Math.abs(push) > 0) {
          const s = Math.sign(push);  // both views draw their axis growing to the right
          ctx.strokeStyle = "#000"; ctx.lineWidth = 3; ctx.beginPath(); ctx.moveTo(X(com) - s * 40, Y(com)); ctx.lineTo(X(com) - s * 10, Y(com)); ctx.stroke();
        }
        ctx.fillStyle = "#000"; ctx.font = "13px sans-serif";
        ctx.fillText(`${m}: t = ${f.t[Math.min(fi, f.t.length - 1)].toFixed(2)} s${f.fell[Math.min(fi, f.fell.length - 1)] ? " FELL" : ""}`, ox, 16);
        ctx.font = "11px sans-serif"; ctx.fillStyle = "#444";
        ctx.fillText(label, ox, 32);
      });
    });
  };
}

// the rigid robot as MuJoCo renders it (lipmjax/explore/rigid.py rendered_frames): one picture
// per method every `stride` ticks, the one nearest the slider's tick shown
function renderedDrawer(box, res) {
  const r = res.rendered;
  const methods = Object.keys(r.frames);
  box.innerHTML = methods.map((m) => `<figure><img class="rendered-frame" data-method="${m}" width="${r.size[0]}" height="${r.size[1]}" alt="${m}"><figcaption>${m}</figcaption></figure>`).join("");
  const imgs = Array.from(box.querySelectorAll("img"));
  box.dataset.frames = String(r.frames[methods[0]].length);
  return (i) => {
    imgs.forEach((img, c) => {
      const frames = r.frames[methods[c]];
      const k = Math.min(Math.floor(i / r.stride), frames.length - 1);
      if (img.dataset.k !== String(k)) { img.src = frames[k]; img.dataset.k = String(k); }
    });
  };
}

// one play / pause and one time slider for every replayed folder's animations
let anim = null;
function startAnimation(results) {
  const slider = document.getElementById("anim-time");
  const drawers = [];
  let n = 0;
  for (const {si, res} of results) {
    const col = column(si);
    const pm = col.querySelector("canvas.anim"), rb = col.querySelector("canvas.rigid");
    pm.style.display = "";
    pm.width = Math.max(col.clientWidth - 10, 400);
    drawers.push(pointMassDrawer(pm, res));
    const rigid = Object.values(res.methods).every((r) => r.rigid);
    rb.style.display = rigid ? "" : "none";
    col.querySelector(".rigid-note").style.display = rigid ? "" : "none";
    if (rigid) { rb.width = pm.width; drawers.push(rigidDrawer(rb, res)); }
    const rbox = col.querySelector(".rendered"), rnote = col.querySelector(".rendered-note");
    const frames = rigid && res.rendered && res.rendered.frames;
    rbox.style.display = frames ? "" : "none";
    rnote.style.display = rigid && res.rendered ? "" : "none";
    if (frames) {
      drawers.push(renderedDrawer(rbox, res));
      rnote.textContent = `MuJoCo's rendering of the same states (MUJOCO_GL=${res.rendered.gl}), every ${res.rendered.stride} ticks, seen from the front (looking along -x: the robot's left, +y, on the right); rendered in ${fmt(res.rendered.render_s, 3)} s.`;
    } else if (rigid && res.rendered) {
      rnote.textContent = res.rendered.note;
    }
    for (const r of Object.values(res.methods)) n = Math.max(n, r.frame.t.length);
  }
  slider.max = String(n - 1);
  if (anim) cancelAnimationFrame(anim.id);
  anim = {i: 0, playing: true, id: 0, last: 0};
  const draw = (i) => { for (const d of drawers) d(i); slider.value = String(i); };
  const step = (ts) => {
    if (anim.playing && ts - anim.last > 20) { anim.i = (anim.i + 2) % n; anim.last = ts; draw(anim.i); }
    anim.id = requestAnimationFrame(step);
  };
  slider.oninput = () => { anim.playing = false; anim.i = Number(slider.value); draw(anim.i); };
  document.getElementById("anim-play").onclick = () => { anim.playing = !anim.playing; };
  draw(0);
  anim.id = requestAnimationFrame(step);
}

function buildControls(si, box) {
  const sweep = DATA.sweeps[si], st = state[si];
  const names = sweep.axes.map((a) => a.name);
  const option = (n, sel) => `<option value="${n}" ${n === sel ? "selected" : ""}>${sweep.axes[axisIndex(sweep, n)].label}</option>`;
  const shared = LINKED ? "<p class=\"shared-note\">The folders share their axes: these controls drive every folder's maps" + (GAP ? " and the gap" : "") + "; a click on a cell replays that cell in every folder.</p>" : "";
  box.innerHTML = shared + `<label>x: <select class="pick-x">${names.map((n) => option(n, st.x)).join("")}</select></label> ` +
                  `<label>y: <select class="pick-y">${names.map((n) => option(n, st.y)).join("")}</select></label><div class="sliders"></div>`;
  const sliders = box.querySelector(".sliders");
  for (const a of sweep.axes) {
    if (a.name === st.x || a.name === st.y) continue;
    const row = document.createElement("div");
    row.className = "slider";
    const f = st.fixed[a.name];
    row.innerHTML = `<label>${a.label}: <input type="range" min="-1" max="${a.values.length - 1}" step="1" value="${f}" data-axis="${a.name}"> <span></span></label>`;
    const input = row.querySelector("input"), out = row.querySelector("span");
    const show = () => { const v = Number(input.value); out.textContent = v < 0 ? "all values (averaged)" : valueText(a, v); };
    show();
    input.addEventListener("input", () => { st.fixed[a.name] = Number(input.value); show(); drawAll(); });
    sliders.appendChild(row);
  }
  const pick = (axis) => (e) => {
    const other = axis === "x" ? "y" : "x";
    if (e.target.value === st[other]) st[other] = st[axis];
    st[axis] = e.target.value;
    buildControls(si, box);
    drawAll();
  };
  box.querySelector(".pick-x").addEventListener("change", pick("x"));
  box.querySelector(".pick-y").addEventListener("change", pick("y"));
}

function drawAll() {
  const grids = DATA.sweeps.map((s, si) => s.methods.map((_, m) => grid(s, state[si], m)));
  // linked folders share their colour scales: discrete only where every folder's cells hold
  // the same number of pushes
  const common = LINKED ? discreteCount(grids.flat()) : null;
  DATA.sweeps.forEach((_, si) => drawSweep(si, grids[si], LINKED ? common : discreteCount(grids[si])));
  drawGap();
}

function place(el, col, row, span = 1) {
  el.style.gridColumn = span === -1 ? "1 / -1" : `${col} / span ${span}`;
  el.style.gridRow = String(row);
  return el;
}

function main() {
  const root = document.getElementById("sweeps");
  const side = N > 1;
  const columns = N + (GAP ? 1 : 0);
  if (side) {
    root.className = "side";
    root.style.gridTemplateColumns = `repeat(${columns}, minmax(0, 1fr))`;
  }
  const methods = Math.max(...DATA.sweeps.map((s) => s.methods.length));
  DATA.sweeps.forEach((sweep, si) => {
    const sec = document.createElement("section");
    sec.id = `sweep-${si}`;
    sec.className = "sweep";
    const maps = sweep.methods.map((m, i) => `<div class="map map-${i}" data-method="${m}"></div>`).join("") +
                 (sweep.methods.length === 2 ? `<div class="map map-diff"></div>` : "");
    const controls = !side || !LINKED || si === 0 ? `<div class="controls"></div>` : "";
    sec.innerHTML = `<h2>${sweep.title} <small>${sweep.folder}</small></h2>${controls}` +
                    `<p class="caption"></p>${side ? maps : `<div class="maps">${maps}</div>`}<p class="notes"></p>`;
    root.appendChild(sec);
    if (side) {
      const c = si + 1;
      place(sec.querySelector("h2"), c, 1);
      if (sec.querySelector(".controls")) place(sec.querySelector(".controls"), c, 2, LINKED ? -1 : 1);
      place(sec.querySelector(".caption"), c, 3);
      sec.querySelectorAll(".map").forEach((div, i) => place(div, c, 4 + i));
      place(sec.querySelector(".notes"), c, 4 + methods + 1);
    }
    const box = sec.querySelector(".controls");
    if (box) buildControls(si, box);
  });
  if (side) {
    const sec = document.createElement("section");
    sec.id = "gap";
    const reason = DATA.gap && !DATA.gap.ok ? DATA.gap.reason : "";
    if (GAP) {
      const [la, lb] = GAP.labels;
      const whole = DATA.sweeps[0].methods.map((m) => `${m} ${fmt(100 * GAP.summary[m].agree, 4)} % of ${GAP.summary[m].n}`).join(", ");
      sec.innerHTML = `<h2>The gap: ${la} vs ${lb} <small>(lipmjax gap's label agreement)</small></h2>` +
        `<p id="gap-note" class="caption">each push's label (fell or not) in the two folders, paired on method, scenario and replica; ` +
        `a cell's colour: the share of its pushes on which the two labels agree (both fall or both recover), the hover: ${GAP.categories.join(", ")}. ` +
        `Over every push of the sweeps, as lipmjax gap's gap_summary.json: ${whole}.</p>` +
        DATA.sweeps[0].methods.map((m, i) => `<div class="map gap-map gap-${i}" data-method="${m}"></div>`).join("");
      root.appendChild(sec);
      const c = N + 1;
      place(sec.querySelector("h2"), c, 1);
      place(sec.querySelector("#gap-note"), c, 3);
      sec.querySelectorAll(".gap-map").forEach((div, i) => place(div, c, 4 + i));
      const note = sec.querySelector("#gap-note");
      for (const m of DATA.sweeps[0].methods) note.dataset[`agree_${m}`] = String(GAP.summary[m].agree);
    } else {
      sec.innerHTML = `<p id="gap-note">${reason}</p>`;
      root.appendChild(sec);
      place(sec.querySelector("#gap-note"), 1, 4 + methods + 2, -1);
    }
  }
  const box = document.getElementById("replays");
  box.style.gridTemplateColumns = `repeat(${N}, minmax(0, 1fr))`;
  if (N > 1) box.classList.add("linked");
  DATA.sweeps.forEach((sweep, si) => {
    const col = document.createElement("div");
    col.id = `replay-${si}`;
    col.className = "replay-col";
    col.dataset.state = "idle";
    col.innerHTML = (N > 1 ? `<h3>${sweep.label} <small>${sweep.backend === "mjx" ? "rigid body (MJX)" : "point mass"}</small></h3>` : "") +
      `<p class="replay-status"></p><table class="outcome"></table><p class="criteria"></p>` +
      `<div class="time-plot"></div><div class="loci-plot"></div><canvas class="anim" width="1100" height="300" style="display: none"></canvas>` +
      `<p class="rigid-note notes" style="display: none">The rigid robot (MJX) as a stick figure of its trunk and legs (body positions of the replayed rollout, MuJoCo's forward kinematics of its recorded states), per method seen from its right (x forward to the right, z up) and from its front (its left, +y, to the right); blue dot: its centre of mass; arrow: the push.</p>` +
      `<canvas class="rigid" width="1100" height="320" style="display: none"></canvas>` +
      `<div class="rendered" style="display: none"></div><p class="rendered-note notes" style="display: none"></p>`;
    box.appendChild(col);
  });
  drawAll();
  document.getElementById("mode").textContent = DATA.replay ?
    `Click a cell: both methods take that push again (the sweep's own code, as lipmjax replay)${LINKED ? ", in every folder" : ""}, and it is drawn below.` :
    "Static export: hover a cell for its numbers; clicking shows the stored outcome (replays need lipmjax explore).";
  if (!DATA.replay) {
    document.getElementById("anim-controls").style.display = "none";
  }
  document.body.dataset.ready = "true";
}

main();
