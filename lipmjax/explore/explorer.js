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
const state = DATA.sweeps.map((s) => initialState(s));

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

// every cell of `sweep` for `method` matching the sliders, aggregated on the (x, y) grid
function grid(sweep, st, m) {
  const ax = sweep.axes, c = sweep.cells;
  const xa = ax[axisIndex(sweep, st.x)], ya = ax[axisIndex(sweep, st.y)];
  const nx = xa.values.length, ny = ya.values.length;
  const nf = new Float64Array(nx * ny), n = new Float64Array(nx * ny);
  const lim = new Float64Array(nx * ny), limN = new Float64Array(nx * ny);
  const share = new Float64Array(nx * ny);
  const rep = new Int32Array(nx * ny).fill(-1), repScore = new Float64Array(nx * ny).fill(Infinity);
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
  }
  const z = [], count = [], limit = [], shares = [], reps = [];
  for (let iy = 0; iy < ny; iy++) {
    const zr = [], cr = [], lr = [], sr = [], rr = [];
    for (let ix = 0; ix < nx; ix++) {
      const i = iy * nx + ix;
      zr.push(n[i] > 0 ? nf[i] / n[i] : null); cr.push([nf[i], n[i]]);
      lr.push(limN[i] > 0 ? lim[i] / limN[i] : null); sr.push(limN[i] > 0 ? share[i] / limN[i] : null);
      rr.push(rep[i]);
    }
    z.push(zr); count.push(cr); limit.push(lr); shares.push(sr); reps.push(rr);
  }
  return {xa, ya, z, count, limit, shares, reps, others, strength};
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
      t += `<br><i>click: replay ${sweep.replay ? "" : "(needs lipmjax explore) "}this cell's push</i>`;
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
  return out;
}

function layoutFor(g, title) {
  return {title: {text: title, font: {size: 13}}, margin: {l: 70, r: 10, t: 50, b: 130},
          xaxis: {title: {text: g.xa.label, font: {size: 11}}, automargin: true},
          yaxis: {title: {text: g.ya.label, font: {size: 11}}, automargin: true},
          showlegend: true, legend: {orientation: "h", x: 0, y: -0.25, yanchor: "top", font: {size: 10}},
          height: 500};
}

function drawSweep(si) {
  const sweep = DATA.sweeps[si], st = state[si];
  const root = document.getElementById(`sweep-${si}`);
  const grids = sweep.methods.map((_, m) => grid(sweep, st, m));
  const k = discreteCount(grids);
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
    referenceDrawn = referenceDrawn || traces.some((t) => String(t.name).startsWith(REFERENCE));
    // the panel's own x range: a reference line must not stretch the map
    const layout = layoutFor(g, `${sweep.methods[m]}: recovers ${fmt(100 * mean, 2)} % of these pushes`);
    if (g.xa.values.every((v) => typeof v === "number")) layout.xaxis.range = edges(g.xa.values);
    if (g.ya.values.every((v) => typeof v === "number")) layout.yaxis.range = edges(g.ya.values);
    Plotly.react(div, traces, layout, {displaylogo: false, responsive: true});
    bindClick(div, si, g);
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
    Plotly.react(div, [heatTrace(a, z, dscale, -1, 1, dticks, hoverText(sweep, a, 0, words), "difference", true)],
                 layoutFor(a, `difference: ${sweep.methods[1]} - ${sweep.methods[0]} (+: only ${sweep.methods[1]} recovers)`), {displaylogo: false, responsive: true});
    bindClick(div, si, a);
  }
  drawGap();
}

function drawGap() {
  const div = document.getElementById("gap");
  if (!div || DATA.sweeps.length < 2) return;
  const gap = DATA.gaps[0];
  const note = document.getElementById("gap-note");
  if (!gap.ok) { note.textContent = gap.reason; return; }
  const [A, B] = DATA.sweeps;
  state[1].x = state[0].x; state[1].y = state[0].y; state[1].fixed = {...state[0].fixed};
  const traces = [];
  A.methods.forEach((method, m) => {
    const ga = grid(A, state[0], m), gb = grid(B, state[0], m);
    const z = ga.z.map((row, iy) => row.map((v, ix) => (v === null || gb.z[iy][ix] === null ? null : gb.z[iy][ix] - v)));
    let agree = 0, total = 0;
    z.flat().forEach((v) => { if (v !== null) { total++; if (v === 0) agree++; } });
    const words = z.map((row) => row.map((v) => (v === null ? "no pushes here" : v > 0 ? `only ${B.label} recovers` : v < 0 ? `only ${A.label} recovers` : "the two agree")));
    const tr = heatTrace(ga, z, continuousScale(PUOR), -1, 1, null, hoverText(A, ga, m, words), method, m === 0);
    tr.xaxis = m ? "x2" : "x"; tr.yaxis = m ? "y2" : "y";
    tr.colorbar.title = {text: `no-fall fraction, ${B.label} - ${A.label}`, side: "right"};
    traces.push(tr);
    note.dataset[`agree${m}`] = String(agree / Math.max(total, 1));
  });
  const g = grid(A, state[0], 0);
  Plotly.react(div, traces, {
    title: {text: `gap: ${B.label} - ${A.label} (no-fall fraction per cell, same pushes)`, font: {size: 13}},
    grid: {rows: 1, columns: A.methods.length, pattern: "independent"}, height: 420,
    xaxis: {title: {text: `${A.methods[0]}: ${g.xa.label}`}}, yaxis: {title: {text: g.ya.label}},
    xaxis2: {title: {text: `${A.methods[1] || ""}: ${g.xa.label}`}}, yaxis2: {title: {text: g.ya.label}},
    margin: {l: 70, r: 10, t: 50, b: 70}}, {displaylogo: false, responsive: true});
  note.textContent = A.methods.map((m, i) => `${m}: the two folders agree on ${fmt(100 * Number(note.dataset[`agree${i}`]), 3)} % of the cells`).join("; ");
}

function bindClick(div, si, g) {
  div.removeAllListeners && div.removeAllListeners("plotly_click");
  div.on("plotly_click", (ev) => {
    const p = ev.points.find((q) => q.data.type === "heatmap");
    if (!p) return;
    const [iy, ix] = Array.isArray(p.pointIndex) ? p.pointIndex : [p.pointNumber[0], p.pointNumber[1]];
    const k = g.reps[iy][ix];
    if (k < 0) return;
    replay(si, k, `${g.xa.short} ${valueText(g.xa, ix)}, ${g.ya.short} ${valueText(g.ya, iy)}`);
  });
}

function cellWords(sweep, k) {
  return sweep.axes.map((a) => `${a.short} ${valueText(a, sweep.cells.axes[a.name][k])}`).join(", ");
}

async function replay(si, k, where) {
  const sweep = DATA.sweeps[si];
  const scenario = sweep.cells.scenario[k];
  const panel = document.getElementById("replay");
  const status = document.getElementById("replay-status");
  document.getElementById("replay-title").textContent = `${sweep.label}, scenario ${scenario}: ${cellWords(sweep, k)}`;
  status.dataset.state = "running";
  if (!DATA.replay) {
    status.textContent = `stored outcome of this push (a replay needs the server: lipmjax explore ${sweep.folder})`;
    showStored(sweep, scenario);
    status.dataset.state = "stored";
    return;
  }
  status.textContent = "replaying both methods...";
  const t0 = performance.now();
  let res;
  try {
    const r = await fetch("api/replay", {method: "POST", headers: {"Content-Type": "application/json"},
                                          body: JSON.stringify({sweep: si, scenario})});
    res = await r.json();
    if (!r.ok) throw new Error(res.error || r.statusText);
  } catch (err) {
    status.textContent = `replay failed: ${err.message}`;
    status.dataset.state = "failed";
    return;
  }
  const secs = (performance.now() - t0) / 1000;
  status.textContent = `replayed in ${fmt(secs, 3)} s through the sweep's own chunk function (lipmjax replay); ` +
    (res.equal ? "every outcome equals the stored row, bit for bit" : "DIFFERS from the stored row");
  status.dataset.state = "done";
  status.dataset.equal = String(res.equal);
  status.dataset.scenario = String(scenario);
  showOutcome(res);
  drawTraces(res);
  panel.scrollIntoView({block: "nearest"});
}

function showStored(sweep, scenario) {
  const rows = [];
  for (let k = 0; k < sweep.cells.scenario.length; k++) {
    if (sweep.cells.scenario[k] !== scenario) continue;
    const m = sweep.methods[sweep.cells.method[k]];
    rows.push(`<tr data-method="${m}"><td>${m}</td><td class="stored-fell">${sweep.cells.no_fall[k] < sweep.cells.n[k]}</td><td>recovered ${sweep.cells.no_fall[k]} of ${sweep.cells.n[k]}</td></tr>`);
  }
  document.getElementById("outcome").innerHTML = `<tr><th>method</th><th>fell (stored)</th><th>stored counts</th></tr>` + rows.join("");
}

const SHOWN = ["fell", "criterion", "fall_time", "steps", "regained", "peak_icp_out", "zmp_sat_time"];

function showOutcome(res) {
  const head = `<tr><th>method</th>${SHOWN.map((c) => `<th>${c}</th>`).join("")}<th>equal to the stored row</th></tr>`;
  const rows = Object.entries(res.methods).map(([m, r]) => {
    const cells = SHOWN.map((c) => `<td class="replayed-${c}" data-value="${r.replayed[c]}">${fmt(r.replayed[c])}${r.stored[c] !== undefined && String(r.stored[c]) !== String(r.replayed[c]) ? ` (stored ${fmt(r.stored[c])})` : ""}</td>`).join("");
    const why = r.fell ? `fell: ${r.replayed.criterion} at ${fmt(r.replayed.fall_time, 3)} s` : "no fall";
    return `<tr data-method="${m}" data-equal="${r.equal}"><td>${m}<br><small>${why}</small></td>${cells}<td>${r.equal ? "yes, bit for bit" : "NO: " + Object.keys(r.differences).join(", ")}</td></tr>`;
  });
  document.getElementById("outcome").innerHTML = head + rows.join("");
  document.getElementById("criteria").textContent = res.criteria || "";
}

function drawTraces(res) {
  const methods = Object.keys(res.methods);
  const time = [], loci = [];
  methods.forEach((m, col) => {
    const f = res.methods[m].frame;
    const xa = col ? `x${col * 3 + 1}` : "x";
    const axes = [1, 2, 3].map((r) => col * 3 + r);
    const ax = (i) => (axes[i] === 1 ? "" : String(axes[i]));
    const show = col === 0;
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
    void xa;
    for (const [name, key, color, width] of [["COM", "com", COLORS.com, 2], ["ZMP", "zmp", COLORS.zmp, 1], ["ICP", "icp", COLORS.icp, 1]]) {
      loci.push({type: "scatter", mode: "lines", x: f[`${key}_y`], y: f[`${key}_x`], name, legendgroup: name,
                 showlegend: col === 0, line: {color, width}, xaxis: col ? "x2" : "x", yaxis: col ? "y2" : "y"});
    }
    for (const [name, key, color] of [["left foot", "left", COLORS.left], ["right foot", "right", COLORS.right]]) {
      const xs = [], ys = [];
      for (let i = 0; i < f.t.length; i++) if (f[`${key}_z`][i] <= 1e-6) { xs.push(f[`${key}_y`][i]); ys.push(f[`${key}_x`][i]); }
      loci.push({type: "scatter", mode: "markers", x: xs, y: ys, name: name + " on the floor", legendgroup: name + "f",
                 showlegend: col === 0, marker: {color, size: 4}, xaxis: col ? "x2" : "x", yaxis: col ? "y2" : "y"});
    }
  });
  const layout = {height: 600, margin: {l: 60, r: 10, t: 40, b: 90}, legend: {orientation: "h", y: -0.1, yanchor: "top"},
                  title: {text: "loci over time (as the paper's Figs. 10-11): COM, ZMP, ICP and feet; grey: the push", font: {size: 13}}, shapes: []};
  const cols = methods.length;
  methods.forEach((m, col) => {
    const f = res.methods[m].frame;
    const x0 = col / cols + 0.04, x1 = (col + 1) / cols - 0.02;
    const labels = ["lateral y [m]", "sagittal x [m]", "foot height z [m]"];
    const rows = [[0.58, 1.0], [0.24, 0.54], [0.0, 0.2]];
    [0, 1, 2].forEach((r) => {
      const n = col * 3 + r + 1, sfx = n === 1 ? "" : String(n);
      layout["xaxis" + sfx] = {domain: [x0, x1], anchor: "y" + sfx, matches: "x", showticklabels: r === 2,
                               title: r === 2 ? {text: `${m}: time [s]`} : undefined};
      layout["yaxis" + sfx] = {domain: rows[r], anchor: "x" + sfx, title: {text: labels[r], font: {size: 10}}};
      const on = f.force_y.map((v, i) => Math.hypot(v, f.force_x[i]) > 0);
      const first = on.indexOf(true), last = on.lastIndexOf(true);
      if (first >= 0) layout.shapes.push({type: "rect", xref: "x" + sfx, yref: `y${sfx} domain`, x0: f.t[first], x1: f.t[last] + (f.t[1] - f.t[0]), y0: 0, y1: 1, fillcolor: "#ccc", opacity: 0.5, line: {width: 0}, layer: "below"});
    });
  });
  Plotly.react("time-plot", time, layout, {displaylogo: false, responsive: true});
  const ll = {height: 420, margin: {l: 60, r: 10, t: 40, b: 50}, grid: {rows: 1, columns: cols, pattern: "independent"},
              title: {text: "top view: COM, ZMP and ICP paths and the footholds", font: {size: 13}}, legend: {orientation: "h", y: -0.15}};
  methods.forEach((m, col) => {
    const sfx = col ? String(col + 1) : "";
    ll["xaxis" + sfx] = {title: {text: `${m}: lateral y [m]`}};
    ll["yaxis" + sfx] = {title: {text: "sagittal x [m]"}};
  });
  Plotly.react("loci-plot", loci, ll, {displaylogo: false, responsive: true});
  startAnimation(res);
}

// the step sequence, seen from the front (lateral y, height z): legs, feet, COM, ZMP, ICP
let anim = null;
function startAnimation(res) {
  const canvas = document.getElementById("anim");
  const ctx = canvas.getContext("2d");
  const methods = Object.keys(res.methods);
  const frames = methods.map((m) => res.methods[m].frame);
  const n = frames[0].t.length;
  const slider = document.getElementById("anim-time");
  slider.max = String(n - 1);
  let lo = Infinity, hi = -Infinity;
  for (const f of frames) for (const key of ["left_y", "right_y", "com_y", "zmp_y"]) for (const v of f[key]) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  const z0 = res.z0 || 0.25, pad = 0.05;
  lo -= pad; hi += pad;
  const w = canvas.width / methods.length, h = canvas.height;
  const scale = Math.min((w - 20) / (hi - lo), (h - 50) / (z0 + 0.05));
  if (anim) cancelAnimationFrame(anim.id);
  anim = {i: 0, playing: true, id: 0, last: 0};
  const draw = (i) => {
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    methods.forEach((m, c) => {
      const f = frames[c], ox = c * w + 10;
      const X = (y) => ox + (y - lo) * scale, Y = (z) => h - 25 - z * scale;
      ctx.strokeStyle = "#555"; ctx.beginPath(); ctx.moveTo(ox, Y(0)); ctx.lineTo(ox + w - 20, Y(0)); ctx.stroke();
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
      const fell = f.fell[fi] ? " FELL" : "";
      ctx.fillText(`${m}: t = ${f.t[fi].toFixed(2)} s${fell}`, ox, 16);
      ctx.font = "11px sans-serif"; ctx.fillStyle = "#444";
      ctx.fillText("front view: lateral y, height z; blue COM, red ZMP, orange x ICP, black arrow: push", ox, 32);
    });
    slider.value = String(i);
  };
  const step = (ts) => {
    if (anim.playing && ts - anim.last > 20) { anim.i = (anim.i + 2) % n; anim.last = ts; draw(anim.i); }
    anim.id = requestAnimationFrame(step);
  };
  slider.oninput = () => { anim.playing = false; anim.i = Number(slider.value); draw(anim.i); };
  document.getElementById("anim-play").onclick = () => { anim.playing = !anim.playing; };
  draw(0);
  anim.id = requestAnimationFrame(step);
  canvas.dataset.frames = String(n);
}

function buildControls(si) {
  const sweep = DATA.sweeps[si], st = state[si];
  const box = document.querySelector(`#sweep-${si} .controls`);
  if (si > 0 && DATA.gaps[si - 1] && DATA.gaps[si - 1].ok) {
    box.textContent = "same axes as the first folder: its controls drive this folder's maps and the gap";
    return;
  }
  const names = sweep.axes.map((a) => a.name);
  const option = (n, sel) => `<option value="${n}" ${n === sel ? "selected" : ""}>${sweep.axes[axisIndex(sweep, n)].label}</option>`;
  let html = `<label>x: <select class="pick-x">${names.map((n) => option(n, st.x)).join("")}</select></label> ` +
             `<label>y: <select class="pick-y">${names.map((n) => option(n, st.y)).join("")}</select></label><div class="sliders"></div>`;
  box.innerHTML = html;
  const sliders = box.querySelector(".sliders");
  const renderSliders = () => {
    sliders.innerHTML = "";
    for (const a of sweep.axes) {
      if (a.name === st.x || a.name === st.y) continue;
      const row = document.createElement("div");
      row.className = "slider";
      const f = st.fixed[a.name];
      row.innerHTML = `<label>${a.label}: <input type="range" min="-1" max="${a.values.length - 1}" step="1" value="${f}" data-axis="${a.name}"> <span></span></label>`;
      const input = row.querySelector("input"), out = row.querySelector("span");
      const show = () => { const v = Number(input.value); out.textContent = v < 0 ? "all values (averaged)" : valueText(a, v); };
      show();
      input.addEventListener("input", () => { st.fixed[a.name] = Number(input.value); show(); redraw(si); });
      sliders.appendChild(row);
    }
  };
  box.querySelector(".pick-x").addEventListener("change", (e) => { if (e.target.value === st.y) st.y = st.x; st.x = e.target.value; buildControls(si); redraw(si); });
  box.querySelector(".pick-y").addEventListener("change", (e) => { if (e.target.value === st.x) st.x = st.y; st.y = e.target.value; buildControls(si); redraw(si); });
  renderSliders();
}

function redraw(si) {
  drawSweep(si);
  if (si === 0) DATA.sweeps.forEach((_, j) => { if (j > 0 && DATA.gaps[j - 1].ok) { state[j] = {x: state[0].x, y: state[0].y, fixed: {...state[0].fixed}}; drawSweep(j); } });
}

function main() {
  const root = document.getElementById("sweeps");
  DATA.sweeps.forEach((sweep, si) => {
    const sec = document.createElement("section");
    sec.id = `sweep-${si}`;
    sec.className = "sweep";
    const maps = sweep.methods.map((m, i) => `<div class="map map-${i}" data-method="${m}"></div>`).join("") +
                 (sweep.methods.length === 2 ? `<div class="map map-diff"></div>` : "");
    sec.innerHTML = `<h2>${sweep.title} <small>${sweep.folder}</small></h2><div class="controls"></div>` +
                    `<p class="caption"></p><div class="maps">${maps}</div><p class="notes"></p>`;
    root.appendChild(sec);
    buildControls(si);
  });
  if (DATA.sweeps.length > 1) {
    const sec = document.createElement("section");
    sec.innerHTML = `<h2>The gap between the two folders</h2><p id="gap-note"></p><div id="gap"></div>`;
    root.appendChild(sec);
  }
  DATA.sweeps.forEach((_, si) => drawSweep(si));
  document.getElementById("mode").textContent = DATA.replay ?
    "Click a cell: both methods take that push again (the sweep's own code, as lipmjax replay), and it is drawn below." :
    "Static export: hover a cell for its numbers; clicking shows the stored outcome (replays need lipmjax explore).";
  if (!DATA.replay) for (const id of ["anim", "anim-play", "anim-time"]) document.getElementById(id).style.display = "none";
  document.body.dataset.ready = "true";
}

main();
