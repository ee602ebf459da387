// The joint return distribution per action (Figure 2): heatmap, mass outlines, the utility's level sets, E[Z]
// marker, truth marks.
// Pure: a /distribution response in, a plotly {data, layout} out.
import {
  baseLayout, axisRange, cellEdges, colourAt, fmt, fmtVector, fullBox, jointMax, massBox, massScale, massValues, withTruth, GREY_SCALE,
} from "./common.js";

export function actionTitle(dist, a) {
  const action = dist.actions[a];
  const greedy = dist.greedy_action === a;
  if (action.legal === false) return `${action.name} (illegal)`;
  return `${action.name}${greedy ? " ★ greedy" : ""}  ·  E[u] = ${fmt(action.expected_utility)}`;
}

/**
 * The utility over action a's heatmap cells (GET /distribution's utility_map): u(accrued + gamma^t z) with
 * two objectives, E[u | the cell] under the action's distribution with more; null without one.
 */
export function cellUtility(dist, a) {
  const map = dist.utility_map;
  if (!map) return null;
  return map.kind === "exact" ? map.grid : map.per_action?.[a] ?? null;
}

/**
 * Action a's joint distribution as a heatmap trace on `scale` (massScale: linear from white, or log10 P),
 * or on a figure's shared colour axis (`coloraxis`). No gaps between cells: the mass cells are outlined
 * instead (massOutlineTrace). The hover gives P and the cell's utility.
 */
export function heatmapTrace(dist, a, { scale, showScale = true, coloraxis = null, xaxis = "x", yaxis = "y" }) {
  const action = dist.actions[a];
  const [i, j] = dist.pair;
  const names = dist.objective_names;
  const legal = action.legal !== false;
  const utility = cellUtility(dist, a);
  const uLabel = dist.utility_map?.kind === "conditional" ? "E[u | cell]" : "u";
  const trace = {
    type: "heatmap",
    x: dist.axes[1],
    y: dist.axes[0],
    z: massValues(action.joint, scale),
    xaxis,
    yaxis,
    hovertemplate: `${names[j]} = %{x}<br>${names[i]} = %{y}<br>P = ${scale.log ? "%{text:.4g}" : "%{z:.4f}"}` +
      (utility ? `<br>${uLabel} = %{customdata:.4g}` : "") + `<extra>${action.name}</extra>`,
  };
  if (scale.log) trace.text = action.joint;
  if (utility) trace.customdata = utility;
  if (coloraxis) trace.coloraxis = coloraxis;
  else {
    trace.colorscale = legal ? scale.colorscale : GREY_SCALE;
    trace.zmin = scale.cmin;
    trace.zmax = scale.cmax;
    trace.showscale = showScale;
    trace.colorbar = { ...scale.colorbar, thickness: 12, len: 0.9 };
  }
  if (!legal) trace.opacity = 0.35;
  return trace;
}

/** Share of the peak probability above which a cell counts as holding mass (massBox's default). */
export const MASS_SHARE = 1e-3;

/** The smallest probability a cell holds to count as mass under `scale` (the log floor, or MASS_SHARE of the peak). */
export const massFloor = (dist, scale) => (scale.log ? scale.floor : MASS_SHARE * jointMax(dist.actions));

/**
 * Line segments along the cell edges of `box` ([[i0, i1], [j0, j1]]) of a grid with cell centres xs, ys:
 * owner(cell, other) names the segment's group (or null: no line), a cell being [i, j], or null beyond the
 * box. Collinear neighbours of one group are joined; groups come back as {x, y} with null breaks.
 */
export function edgeSegments(box, xs, ys, owner) {
  const [[i0, i1], [j0, j1]] = box;
  const [xe, ye] = [cellEdges(xs), cellEdges(ys)];
  const groups = new Map();
  const add = (key, xa, ya, xb, yb) => {
    const g = groups.get(key) || { x: [], y: [] };
    g.x.push(xa, xb, null);
    g.y.push(ya, yb, null);
    groups.set(key, g);
  };
  const inside = (i, j) => (i >= i0 && i <= i1 && j >= j0 && j <= j1 ? [i, j] : null);
  // vertical edges (between columns c - 1 and c), joined along the rows
  for (let c = j0; c <= j1 + 1; c++) {
    let run = null; // {key, from}
    for (let i = i0; i <= i1 + 1; i++) {
      const key = i <= i1 ? owner(inside(i, c - 1), inside(i, c)) : null;
      if (run && run.key !== key) {
        add(run.key, xe[c], ye[run.from], xe[c], ye[i]);
        run = null;
      }
      if (!run && key !== null) run = { key, from: i };
    }
  }
  // horizontal edges (between rows r - 1 and r), joined along the columns
  for (let r = i0; r <= i1 + 1; r++) {
    let run = null;
    for (let j = j0; j <= j1 + 1; j++) {
      const key = j <= j1 ? owner(inside(r - 1, j), inside(r, j)) : null;
      if (run && run.key !== key) {
        add(run.key, xe[run.from], ye[r], xe[j], ye[r]);
        run = null;
      }
      if (!run && key !== null) run = { key, from: j };
    }
  }
  return groups;
}

/**
 * A thin outline around each cell of action a holding mass (massFloor), so that a single cell of small
 * probability is found on the white support; null when none does.
 */
export function massOutlineTrace(dist, a, { scale, box, xaxis = "x", yaxis = "y" }) {
  const action = dist.actions[a];
  if (action.legal === false) return null;
  const floor = massFloor(dist, scale);
  const mass = (cell) => cell !== null && action.joint[cell[0]][cell[1]] >= floor && action.joint[cell[0]][cell[1]] > 0;
  const g = edgeSegments(box, dist.axes[1], dist.axes[0], (p, q) => (mass(p) || mass(q) ? "mass" : null)).get("mass");
  if (!g) return null;
  return { type: "scatter", mode: "lines", name: "cells with mass", x: g.x, y: g.y, xaxis, yaxis,
    line: { width: 0.75, color: "rgba(8, 48, 107, 0.45)" }, hoverinfo: "skip", showlegend: false };
}

/** 1, 2 or 5 times a power of ten, the first at least x. */
export function niceStep(x) {
  const p = 10 ** Math.floor(Math.log10(x));
  return [1, 2, 5, 10].map((m) => m * p).find((s) => s >= x * (1 - 1e-9));
}

const round12 = (x) => Number(x.toPrecision(12));
const same = (x, y) => Math.abs(x - y) <= 1e-9 * Math.max(1, Math.abs(x), Math.abs(y));

/**
 * The utility's levels over some cells' values: the level sets the boundaries are drawn for.
 * {kind: "distinct" | "nice", bins: [{lo, hi, floor, label}], floorTop, start, size}:
 * - "distinct": at most `few` distinct values, each its own level (lo = hi = the value);
 * - "nice": evenly spaced bins [lo, hi) of a 1-2-5 size over about `count` steps.
 * A floor far below the rest (DST's penalty of -100 below the debt) is its own level either way (floor:
 * true), so it does not take every bin, and nothing is suggested between the floor and the rest. Null
 * when the utility is (nearly) constant over the cells.
 */
export function utilityLevels(values, { few = 8, count = 5 } = {}) {
  const distinct = [...new Set(values.filter((x) => x !== null && Number.isFinite(x)))].sort((x, y) => x - y);
  if (distinct.length < 2) return null;
  const hi = distinct[distinct.length - 1];
  let widest = 0;
  for (let k = 1; k < distinct.length - 1; k++) {
    if (distinct[k + 1] - distinct[k] > distinct[widest + 1] - distinct[widest]) widest = k;
  }
  // a floor: the values below the widest gap, close together, the gap wider than all the values above it or
  // ten times the median step between the others (DST's penalty over the full support: -100, then -65..3.7)
  const gap = distinct[widest + 1] - distinct[widest];
  const steps = distinct.slice(1).map((v, k) => v - distinct[k]).filter((_, k) => k !== widest).sort((x, y) => x - y);
  const median = steps.length ? steps[Math.floor(steps.length / 2)] : Infinity;
  const floorTop = widest + 1 < distinct.length - 1 && distinct[widest] - distinct[0] < gap / 10 &&
    (gap > hi - distinct[widest + 1] || gap > 10 * median) ? distinct[widest] : null;
  const isFloor = (v) => floorTop !== null && v <= floorTop;
  if (distinct.length <= few) {
    const bins = distinct.map((v) => ({ lo: v, hi: v, floor: isFloor(v), label: `u = ${fmt(v)}${isFloor(v) ? " (floor)" : ""}` }));
    return { kind: "distinct", bins, floorTop, start: null, size: null };
  }
  const bins = [];
  if (floorTop !== null) {
    const single = distinct[0] === floorTop;
    bins.push({ lo: distinct[0], hi: floorTop, floor: true, label: single ? `u = ${fmt(floorTop)} (floor)` : `u ≤ ${fmt(floorTop)} (floor)` });
  }
  const lo = distinct.find((v) => !isFloor(v));
  if (!(hi - lo > 1e-9 * Math.max(1, Math.abs(hi)))) {
    bins.push({ lo, hi, floor: false, label: `u = ${fmt(lo)}` });
    return { kind: "nice", bins, floorTop, start: lo, size: Infinity };
  }
  const size = niceStep((hi - lo) / count);
  const start = round12(Math.floor(lo / size + 1e-9) * size);
  for (let k = 0; round12(start + k * size) <= hi; k++) {
    const [a, b] = [round12(start + k * size), round12(start + (k + 1) * size)];
    bins.push({ lo: a, hi: b, floor: false, label: `${fmt(a)} ≤ u < ${fmt(b)}` });
  }
  return { kind: "nice", bins, floorTop, start, size };
}

/** The index of u's level in `levels` (utilityLevels), or -1 for a cell without a utility. */
export function levelIndex(levels, u) {
  if (u === null || u === undefined || !Number.isFinite(u)) return -1;
  if (levels.kind === "distinct") return levels.bins.findIndex((b) => same(b.lo, u));
  const offset = levels.floorTop === null ? 0 : 1;
  if (offset && u <= levels.floorTop) return 0;
  const k = Number.isFinite(levels.size) ? Math.floor((u - levels.start) / levels.size + 1e-9) : 0;
  return offset + Math.min(levels.bins.length - 1 - offset, Math.max(0, k));
}

/** cellUtility, with a conditional E[u | cell] left out (null) where the action holds less than `mass`. */
function maskedUtility(dist, a, mass) {
  const z = cellUtility(dist, a);
  if (!z || dist.utility_map.kind !== "conditional" || !(mass > 0)) return z;
  const joint = dist.actions[a].joint;
  return z.map((row, i) => row.map((u, j) => (joint[i][j] >= mass ? u : null)));
}

/** The utility's values over action a's cells in `box` (null without a utility map; maskedUtility's `mass`). */
export function boxValues(dist, a, box, mass = 0) {
  const z = maskedUtility(dist, a, mass);
  if (!z) return null;
  const [[i0, i1], [j0, j1]] = box;
  return z.slice(i0, i1 + 1).flatMap((row) => row.slice(j0, j1 + 1));
}

// the floor's edge black and dashed (with DST, the debt line), the levels above it from purple to orange
const LEVEL_SCALE = [[0, "#57106e"], [0.5, "#bc3754"], [1, "#f98e09"]]; // inferno 0.3..0.8 (its ends: too dark, too light)
const FLOOR_COLOUR = "#111827";

export function levelColour(levels, k) {
  if (levels.bins[k].floor) return FLOOR_COLOUR;
  const offset = levels.floorTop === null ? 0 : 1;
  const n = levels.bins.length - offset;
  const position = n <= 1 ? 0 : (k - offset) / (n - 1);
  return colourAt(LEVEL_SCALE, position);
}

/**
 * The utility's level sets over action a's cells, drawn as their boundaries along the cell edges: one
 * line trace per level, holding each edge between a cell of that level and a neighbour of a higher one
 * (the level set's upper edge), named by the level in the legend. The utility is known per cell, so a
 * jump (the penalty at the debt) is one edge, never a run of interpolated levels. `levels` (utilityLevels)
 * defaults to the levels of the cells in `box`; `legend`: which levels' entries to show (a Set of labels
 * not yet shown, emptied as it goes), or true for all. E[u | cell] (more than two objectives) is drawn
 * only over the cells holding at least `mass`: elsewhere it is the mean of almost nothing.
 */
export function levelSetTraces(dist, a, { box, levels = null, legend = true, mass = 0, xaxis = "x", yaxis = "y" }) {
  const z = maskedUtility(dist, a, mass);
  if (!z || dist.actions[a].legal === false) return [];
  const lv = levels ?? utilityLevels(boxValues(dist, a, box, mass));
  if (!lv) return [];
  const index = z.map((row) => row.map((u) => levelIndex(lv, u)));
  const owner = (p, q) => {
    if (!p || !q) return null;
    const [s, t] = [index[p[0]][p[1]], index[q[0]][q[1]]];
    return s < 0 || t < 0 || s === t ? null : Math.min(s, t);
  };
  const groups = edgeSegments(box, dist.axes[1], dist.axes[0], owner);
  return [...groups].sort((p, q) => p[0] - q[0]).map(([k, g]) => {
    const bin = lv.bins[k];
    const shown = legend === true || (legend instanceof Set && legend.delete(bin.label));
    return {
      type: "scatter", mode: "lines", name: bin.label, legendgroup: bin.label, showlegend: shown,
      x: g.x, y: g.y, xaxis, yaxis,
      line: { width: bin.floor ? 2 : 1.5, color: levelColour(lv, k), dash: bin.floor ? "dash" : "solid" },
      meta: { level: { lo: bin.lo, hi: bin.hi, floor: bin.floor, kind: lv.kind } },
      hovertemplate: `upper edge of ${bin.label}<extra>utility</extra>`,
    };
  });
}

export function expectedMarker(dist, a, xaxis = "x", yaxis = "y") {
  const action = dist.actions[a];
  const [i, j] = dist.pair;
  const er = action.expected_return;
  if (!er || action.legal === false) return null;
  return {
    type: "scatter",
    mode: "markers",
    x: [er[j]],
    y: [er[i]],
    xaxis,
    yaxis,
    // dark with a white rim: seen on the white support and on the darkest cell alike
    marker: { symbol: "x", size: 10, color: "#111827", line: { width: 1, color: "#ffffff" } },
    hovertemplate: `E[Z] = ${fmtVector(er)}<extra>${action.name}</extra>`,
    showlegend: false,
  };
}

/** The legend under a heatmap: the level sets whose upper edges are drawn. */
export const LEVEL_LEGEND = {
  orientation: "h", x: 0, xanchor: "left", y: -0.2, yanchor: "top", font: { size: 10 }, entrywidth: 0.32, entrywidthmode: "fraction",
  itemclick: "toggle", itemdoubleclick: "toggleothers",
};

/**
 * One set of levels for every legal action's cells in `box` (utilityLevels), so that a level has one
 * colour and one name in every card: E[u | cell] differs by action, the exact utility does not.
 */
export function sharedLevels(dist, box, mass = 0) {
  const values = dist.actions.flatMap((action, a) => (action.legal === false ? [] : boxValues(dist, a, box, mass) ?? []));
  return utilityLevels(values);
}

/**
 * The true distribution of action a's future return (GET /distribution's truth: take a, then the
 * learner's own greedy policy through the exact model) over the shown pair, as open circles whose area
 * is the probability; null without one.
 */
export function truthTrace(dist, a, xaxis = "x", yaxis = "y") {
  const truth = dist.truth?.actions?.[a];
  if (!truth) return null;
  const [i, j] = dist.pair;
  const merged = new Map();
  truth.points.forEach((z, n) => {
    const key = `${z[i]},${z[j]}`;
    const hit = merged.get(key) || { x: z[j], y: z[i], p: 0 };
    hit.p += truth.probs[n];
    merged.set(key, hit);
  });
  const rows = [...merged.values()];
  // a true return beyond the support is drawn on its edge (where the projection puts its mass) as a
  // diamond; the hover gives where it really is
  const [ys, xs] = dist.axes;
  const clip = (v, axis) => Math.min(Math.max(v, Math.min(...axis)), Math.max(...axis));
  const outside = rows.map((r) => clip(r.x, xs) !== r.x || clip(r.y, ys) !== r.y);
  return {
    type: "scatter",
    mode: "markers",
    name: "true distribution",
    x: rows.map((r) => clip(r.x, xs)),
    y: rows.map((r) => clip(r.y, ys)),
    customdata: rows.map((r, n) => [r.p, r.y, r.x, outside[n] ? " (beyond the support: drawn on its edge)" : ""]),
    xaxis,
    yaxis,
    marker: { symbol: outside.map((o) => (o ? "diamond-open" : "circle-open")), size: rows.map((r) => 8 + 18 * Math.sqrt(r.p)),
      color: "#f97316", line: { width: 2 } },
    hovertemplate: `true P = %{customdata[0]:.4f} at (%{customdata[1]}, %{customdata[2]})%{customdata[3]}<extra>truth</extra>`,
    showlegend: false,
  };
}

/**
 * The cells a heatmap shows: where the mass is (massBox over every action, at the mass floor of the colour
 * scale, grown to hold the truth when drawn), or the full support.
 */
export function shownBox(dist, { scale, full = false, truth = false } = {}) {
  if (full) return fullBox(dist.axes[0].length, dist.axes[1].length);
  const box = massBox(dist.actions, massFloor(dist, scale) / jointMax(dist.actions));
  return truth ? withTruth(box, dist) : box;
}

/**
 * One action's joint return distribution over the chosen pair, as in Figure 2.
 * options: scale (massScale, shared by the cards; default: this distribution's, linear or `log`), box
 * (index ranges shown, shownBox; null: the full support), showScale, contours (the utility's level sets,
 * levelSetTraces, on `levels`: default sharedLevels), truth (truthTrace).
 */
export function heatmapFigure(dist, a, { scale = null, log = false, box = null, levels = null, showScale = true, subtitle = "", contours = false,
  truth = false } = {}) {
  const [i, j] = dist.pair;
  const names = dist.objective_names;
  const colour = scale ?? massScale(dist.actions, { log });
  const cells = box ?? fullBox(dist.axes[0].length, dist.axes[1].length);
  const data = [heatmapTrace(dist, a, { scale: colour, showScale })];
  const outline = massOutlineTrace(dist, a, { scale: colour, box: cells });
  if (outline) data.push(outline);
  const mass = massFloor(dist, colour);
  const lines = contours ? levelSetTraces(dist, a, { box: cells, mass, levels: levels ?? sharedLevels(dist, cells, mass) }) : [];
  data.push(...lines);
  const marker = expectedMarker(dist, a);
  if (marker) data.push(marker);
  const truthMarks = truth ? truthTrace(dist, a) : null;
  if (truthMarks) {
    data.push(truthMarks);
    subtitle = [subtitle, `total variation to the truth ${fmt(dist.truth.actions[a].tv, 3)}`].filter(Boolean).join(" · ");
  }
  const legal = dist.actions[a].legal !== false;
  const layout = baseLayout({
    title: { text: actionTitle(dist, a) + (subtitle ? `<br><sup>${subtitle}</sup>` : ""), x: 0.02, font: { size: 14 } },
    xaxis: { title: { text: `return on ${names[j]}` }, range: axisRange(dist.axes[1], cells[1]), zeroline: false, showgrid: false },
    yaxis: { title: { text: `return on ${names[i]}` }, range: axisRange(dist.axes[0], cells[0]), zeroline: false, showgrid: false },
    showlegend: lines.length > 0,
    legend: LEVEL_LEGEND,
    height: lines.length > 0 ? 410 : 340,
  });
  if (lines.length > 0) layout.margin = { ...layout.margin, b: 120 };
  if (!legal) {
    layout.annotations = [
      { text: "illegal in this state", xref: "paper", yref: "paper", x: 0.5, y: 0.5, showarrow: false, font: { size: 16, color: "#6b7280" } },
    ];
  }
  return { data, layout };
}
