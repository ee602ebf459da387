// The joint return distribution per action (Figure 2): heatmap, E[Z] marker, utility contours, truth marks.
// Pure: a /distribution response in, a plotly {data, layout} out.
import { baseLayout, axisRange, fmt, fmtVector, jointMax, GREY_SCALE, HEAT_SCALE } from "./common.js";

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

export function heatmapTrace(dist, a, { zmax, showScale, coloraxis = null, xaxis = "x", yaxis = "y" }) {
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
    z: action.joint,
    xaxis,
    yaxis,
    hovertemplate: `${names[j]} = %{x}<br>${names[i]} = %{y}<br>P = %{z:.4f}` +
      (utility ? `<br>${uLabel} = %{customdata:.4g}` : "") + `<extra>${action.name}</extra>`,
    xgap: 0.5,
    ygap: 0.5,
  };
  if (utility) trace.customdata = utility;
  if (coloraxis) trace.coloraxis = coloraxis;
  else {
    trace.colorscale = legal ? HEAT_SCALE : GREY_SCALE;
    trace.zmin = 0;
    trace.zmax = zmax;
    trace.showscale = showScale;
    trace.colorbar = { title: { text: "P", side: "right" }, thickness: 12, len: 0.9 };
  }
  if (!legal) trace.opacity = 0.35;
  return trace;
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
    marker: { symbol: "x-thin", size: 11, line: { width: 2, color: "#ffffff" } },
    hovertemplate: `E[Z] = ${fmtVector(er)}<extra>${action.name}</extra>`,
    showlegend: false,
  };
}

/** 1, 2 or 5 times a power of ten, the first at least x. */
function niceStep(x) {
  const p = 10 ** Math.floor(Math.log10(x));
  return [1, 2, 5, 10].map((m) => m * p).find((s) => s >= x * (1 - 1e-9));
}

/**
 * Evenly spaced levels {start, end, size} over the utility values. A floor far below the rest (DST's
 * penalty of -100 below the debt: a gap wider than all the values above it) is left out of the range,
 * or it would take every level; its edge is still a line, since every level crosses it. Null when the
 * utility is (nearly) constant over the cells.
 */
export function contourLevels(values, count = 6) {
  const distinct = [...new Set(values.filter((x) => x !== null && Number.isFinite(x)))].sort((x, y) => x - y);
  if (distinct.length < 2) return null;
  const hi = distinct[distinct.length - 1];
  let lo = distinct[0];
  let widest = 0;
  for (let k = 1; k < distinct.length; k++) {
    if (distinct[k] - distinct[k - 1] > distinct[widest + 1] - distinct[widest]) widest = k - 1;
  }
  if (widest + 1 < distinct.length - 1 && distinct[widest + 1] - distinct[widest] > hi - distinct[widest + 1]) {
    lo = distinct[widest + 1];
  }
  if (!(hi - lo > 1e-9 * Math.max(1, Math.abs(hi)))) return null;
  const size = niceStep((hi - lo) / count);
  return { start: Math.ceil(lo / size) * size, end: Math.floor(hi / size) * size, size };
}

/**
 * Lines of equal utility over action a's heatmap (labelled), so one sees which part of the mass the
 * utility rewards: with the DST debt utility, the debt and deadline lines and the penalty beyond them.
 */
export function utilityContourTrace(dist, a, { box = null, xaxis = "x", yaxis = "y" } = {}) {
  const z = cellUtility(dist, a);
  if (!z || dist.actions[a].legal === false || z.length < 2 || z[0].length < 2) return null;
  // levels over the cells shown (box: massBox index ranges), where one reads them
  const [[i0, i1], [j0, j1]] = box || [[0, z.length - 1], [0, z[0].length - 1]];
  const levels = contourLevels(z.slice(i0, i1 + 1).flatMap((row) => row.slice(j0, j1 + 1)));
  if (!levels) return null;
  return {
    type: "contour",
    name: "utility",
    x: dist.axes[1],
    y: dist.axes[0],
    z,
    xaxis,
    yaxis,
    autocontour: false,
    contours: { coloring: "none", showlabels: true, labelfont: { size: 10, color: "#ffffff" }, ...levels },
    line: { width: 1, color: "rgba(255,255,255,0.7)", smoothing: 0 },
    connectgaps: false,
    showscale: false,
    hoverinfo: "skip",
  };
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
 * One action's joint return distribution over the chosen pair, as in Figure 2.
 * options: zmax (shared colour scale), box (massBox ranges; null shows the whole support), showScale,
 * contours (draw the utility's level lines, utilityContourTrace).
 */
export function heatmapFigure(dist, a, { zmax = null, box = null, showScale = true, subtitle = "", contours = false, truth = false } = {}) {
  const [i, j] = dist.pair;
  const names = dist.objective_names;
  const data = [heatmapTrace(dist, a, { zmax: zmax ?? jointMax(dist.actions), showScale })];
  const lines = contours ? utilityContourTrace(dist, a, { box }) : null;
  if (lines) data.push(lines);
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
    xaxis: { title: { text: `return on ${names[j]}` }, range: box ? axisRange(dist.axes[1], box[1]) : undefined, zeroline: false },
    yaxis: { title: { text: `return on ${names[i]}` }, range: box ? axisRange(dist.axes[0], box[0]) : undefined, zeroline: false },
    showlegend: false,
    height: 340,
  });
  if (!legal) {
    layout.annotations = [
      { text: "illegal in this state", xref: "paper", yref: "paper", x: 0.5, y: 0.5, showarrow: false, font: { size: 16, color: "#6b7280" } },
    ];
  }
  return { data, layout };
}
