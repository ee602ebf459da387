// Shared pieces of the figure builders: number formatting, the support's atoms, the mass box, the base layout.
// Pure: data in, values out; no DOM, no fetch, no Plotly calls.

export const ACTION_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"];
export const FONT = { family: "Inter, 'Segoe UI', Helvetica, Arial, sans-serif", size: 12, color: "#1d2433" };
export const HEAT_SCALE = "Viridis";
/**
 * Probability mass: a perceptual sequential scale (ColorBrewer Blues) from white at zero, so that a
 * cell holding all the mass is dark on a white support and an empty cell is indistinguishable from the
 * background. The log scale has no white: zero is left out of it (no colour), the smallest mass shown is
 * the palest blue.
 */
export const MASS_SCALE = [
  [0, "#ffffff"], [0.125, "#deebf7"], [0.25, "#c6dbef"], [0.375, "#9ecae1"], [0.5, "#6baed6"],
  [0.625, "#4292c6"], [0.75, "#2171b5"], [0.875, "#08519c"], [1, "#08306b"],
];
export const MASS_SCALE_LOG = [
  [0, "#deebf7"], [0.167, "#c6dbef"], [0.333, "#9ecae1"], [0.5, "#6baed6"], [0.667, "#4292c6"], [0.833, "#2171b5"], [1, "#08306b"],
];
/** Decades of probability below the peak the log scale shows (below: drawn as zero). */
export const LOG_DECADES = 3;
export const GREY_SCALE = [
  [0, "#f2f3f5"],
  [1, "#8a8f98"],
];

/** A number for a title or tooltip: at most 4 significant digits, no trailing zeros. */
export function fmt(x, digits = 4) {
  if (x === null || x === undefined || Number.isNaN(x)) return "–";
  if (!Number.isFinite(x)) return String(x);
  if (x !== 0 && Math.abs(x) < 1e-3) return x.toExponential(2);
  return String(Number(x.toPrecision(digits)));
}

export const fmtVector = (v) => "(" + (v || []).map((x) => fmt(x, 3)).join(", ") + ")";

/**
 * Atom values of every objective: support {v_min, v_max, n_atoms, values?} -> [[values] per objective]; an axis
 * whose atoms are given (values[k], not evenly spaced) has exactly those.
 */
export function atomValues(support) {
  return support.n_atoms.map((n, k) => {
    if (support.values?.[k]) return support.values[k];
    const lo = support.v_min[k];
    const hi = support.v_max[k];
    return Array.from({ length: n }, (_, m) => (n === 1 ? lo : lo + ((hi - lo) * m) / (n - 1)));
  });
}

export function baseLayout(extra = {}) {
  return {
    font: FONT,
    paper_bgcolor: "#ffffff",
    plot_bgcolor: "#ffffff",
    margin: { l: 64, r: 24, t: 48, b: 52 },
    ...extra,
  };
}

const jointMaxes = new WeakMap(); // actions array -> its jointMax (asked by every card of an answer)

/** Largest joint probability over all legal actions: one colour scale for the whole figure. */
export function jointMax(actions) {
  const known = jointMaxes.get(actions);
  if (known !== undefined) return known;
  const best = peakOf(actions);
  jointMaxes.set(actions, best);
  return best;
}

function peakOf(actions) {
  let best = 0;
  for (const action of actions) {
    if (action.legal === false) continue;
    for (const row of action.joint) for (const p of row) if (p > best) best = p;
  }
  return best > 0 ? best : 1;
}

/**
 * Index ranges [[i0, i1], [j0, j1]] holding all mass above `threshold` * max (over every action), padded by
 * `pad` atoms, so that a 25 x 51 DST grid with mass on a few cells is shown where the mass is.
 */
export function massBox(actions, threshold = 1e-3, pad = 1) {
  const peak = jointMax(actions);
  let [i0, i1, j0, j1] = [Infinity, -Infinity, Infinity, -Infinity];
  let nRows = 0;
  let nCols = 0;
  for (const action of actions) {
    nRows = action.joint.length;
    action.joint.forEach((row, i) => {
      nCols = row.length;
      row.forEach((p, j) => {
        if (p > threshold * peak) {
          i0 = Math.min(i0, i);
          i1 = Math.max(i1, i);
          j0 = Math.min(j0, j);
          j1 = Math.max(j1, j);
        }
      });
    });
  }
  if (!Number.isFinite(i0)) return [[0, nRows - 1], [0, nCols - 1]];
  return [
    [Math.max(0, i0 - pad), Math.min(nRows - 1, i1 + pad)],
    [Math.max(0, j0 - pad), Math.min(nCols - 1, j1 + pad)],
  ];
}

/** `box` grown to hold the true distributions' points too (each at its nearest atom), padded by `pad`. */
export function withTruth(box, dist, pad = 1) {
  const [i, j] = dist.pair;
  const [ys, xs] = dist.axes;
  const nearest = (axis, v) => axis.reduce((best, x, k) => (Math.abs(x - v) < Math.abs(axis[best] - v) ? k : best), 0);
  let [[i0, i1], [j0, j1]] = box;
  for (const truth of dist.truth?.actions || []) {
    for (const z of truth?.points || []) {
      const r = nearest(ys, z[i]);
      const c = nearest(xs, z[j]);
      [i0, i1, j0, j1] = [Math.min(i0, r - pad), Math.max(i1, r + pad), Math.min(j0, c - pad), Math.max(j1, c + pad)];
    }
  }
  return [[Math.max(0, i0), Math.min(ys.length - 1, i1)], [Math.max(0, j0), Math.min(xs.length - 1, j1)]];
}

/**
 * The colour scale of the joint distributions, one for the whole figure: linear from 0 (white) to the
 * largest joint probability, or log10 of P over LOG_DECADES decades below it, its colour bar ticked in
 * probabilities. `floor` is the smallest probability coloured (0 on the linear scale): a cell below it is
 * drawn as an empty one.
 */
export function massScale(actions, { log = false } = {}) {
  const peak = jointMax(actions);
  if (!log) {
    return { log, floor: 0, cmin: 0, cmax: peak, colorscale: MASS_SCALE, colorbar: { title: { text: "P", side: "right" } } };
  }
  // a peak just short of a decade (0.9999) ends the scale on that decade, so the bar is ticked up to it
  const top = Math.log10(peak);
  const cmax = Math.ceil(top) - top < 0.01 ? Math.ceil(top) : top;
  const cmin = Math.floor(cmax) - LOG_DECADES;
  const tickvals = [];
  for (let k = cmin; k <= Math.floor(cmax + 1e-9); k++) tickvals.push(k);
  const decade = (k) => (k >= 0 ? String(10 ** k) : `0.${"0".repeat(-k - 1)}1`); // 0.001, not 1.00e-3
  return {
    log, floor: 10 ** cmin, cmin, cmax, colorscale: MASS_SCALE_LOG,
    colorbar: { title: { text: "P (log)", side: "right" }, tickvals, ticktext: tickvals.map(decade) },
  };
}

/** The cells' z under `scale` (massScale): P itself, or log10 P with cells below the floor left empty (null). */
export function massValues(joint, scale) {
  if (!scale.log) return joint;
  return joint.map((row) => row.map((p) => (p >= scale.floor ? Math.log10(p) : null)));
}

/** n + 1 cell edges around n equally spaced cell centres (half an atom either side of each). */
export function cellEdges(centres) {
  const n = centres.length;
  if (n === 1) return [centres[0] - 0.5, centres[0] + 0.5];
  return Array.from({ length: n + 1 }, (_, k) => {
    if (k === 0) return centres[0] - (centres[1] - centres[0]) / 2;
    if (k === n) return centres[n - 1] + (centres[n - 1] - centres[n - 2]) / 2;
    return (centres[k - 1] + centres[k]) / 2;
  });
}

/** [[i0, i1], [j0, j1]]: every cell of a rows x columns grid. */
export const fullBox = (rows, columns) => [[0, rows - 1], [0, columns - 1]];

function parseColour(text) {
  const hex = /^#([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(text);
  if (hex) return hex.slice(1, 4).map((h) => parseInt(h, 16));
  const rgb = /rgba?\(([^)]+)\)/i.exec(text);
  if (rgb) return rgb[1].split(",").slice(0, 3).map(Number);
  throw new Error(`not a colour: ${text}`);
}

/** The colour of t in [0, 1] on a plotly colour scale [[position, colour]] (linear in RGB, as plotly's). */
export function colourAt(colorscale, t) {
  const x = Math.min(1, Math.max(0, t));
  let k = 1;
  while (k < colorscale.length - 1 && colorscale[k][0] < x) k++;
  const [p0, c0] = colorscale[k - 1];
  const [p1, c1] = colorscale[k];
  const f = p1 > p0 ? (x - p0) / (p1 - p0) : 0;
  const [a, b] = [parseColour(c0), parseColour(c1)];
  return "#" + a.map((v, m) => Math.round(v + (b[m] - v) * f).toString(16).padStart(2, "0")).join("");
}

/**
 * A heatmap trace as vector shapes, for an SVG export (plotly draws a heatmap as one raster <image>):
 * one scatter trace per colour bin, its cells null-separated rectangles filled "toself", and a marker
 * trace carrying the colour bar. `colour`: {colorscale (an array), cmin, cmax, coloraxis, showscale,
 * colorbar} as plotly resolved them. Cells without a value, or white on a white plot, are not drawn.
 */
export function vectorHeatmap(trace, colour, { bins = 64, background = "#ffffff" } = {}) {
  const z = trace.z;
  const xs = trace.x ?? z[0].map((_, j) => (trace.x0 ?? 0) + j * (trace.dx ?? 1));
  const ys = trace.y ?? z.map((_, i) => (trace.y0 ?? 0) + i * (trace.dy ?? 1));
  const [xe, ye] = [cellEdges(xs), cellEdges(ys)];
  const span = colour.cmax - colour.cmin || 1;
  const groups = new Map(); // bin -> {x, y}
  z.forEach((row, i) => row.forEach((v, j) => {
    if (v === null || v === undefined || !Number.isFinite(v)) return;
    const t = (v - colour.cmin) / span;
    const bin = t <= 0 ? -1 : Math.min(bins - 1, Math.floor(t * bins)); // -1: the scale's lowest colour exactly
    const group = groups.get(bin) || { x: [], y: [] };
    group.x.push(xe[j], xe[j + 1], xe[j + 1], xe[j], xe[j], null);
    group.y.push(ye[i], ye[i], ye[i + 1], ye[i + 1], ye[i], null);
    groups.set(bin, group);
  }));
  const common = { xaxis: trace.xaxis, yaxis: trace.yaxis, hoverinfo: "skip", showlegend: false };
  const out = [];
  for (const [bin, group] of [...groups].sort((p, q) => p[0] - q[0])) {
    const fill = colourAt(colour.colorscale, bin < 0 ? 0 : (bin + 0.5) / bins); // a bin's colour at its centre
    if (fill === background) continue;
    out.push({ ...common, type: "scatter", mode: "lines", fill: "toself", fillcolor: fill, line: { width: 0.3, color: fill },
      x: group.x, y: group.y, opacity: trace.opacity ?? 1, name: trace.name });
  }
  if (colour.showscale || colour.coloraxis) {
    const marker = colour.coloraxis
      ? { coloraxis: colour.coloraxis, color: [colour.cmin, colour.cmax], opacity: 0 }
      : { colorscale: colour.colorscale, cmin: colour.cmin, cmax: colour.cmax, color: [colour.cmin, colour.cmax], opacity: 0,
        showscale: true, colorbar: colour.colorbar };
    out.push({ ...common, type: "scatter", mode: "markers", x: [xs[0], xs[0]], y: [ys[0], ys[0]], marker });
  }
  return out;
}

export function axisRange(values, [lo, hi]) {
  const step = values.length > 1 ? values[1] - values[0] : 1;
  return [values[lo] - step / 2, values[hi] + step / 2];
}

/** Index tuple of atom `k` of a Cartesian support with `n` atoms per objective (C order). */
export function atomIndex(k, n) {
  const index = new Array(n.length);
  let rest = k;
  for (let m = n.length - 1; m >= 0; m--) {
    index[m] = rest % n[m];
    rest = Math.floor(rest / n[m]);
  }
  return index;
}

/** Rows of cells as CSV text (RFC 4180 quoting), one line each, ending with a newline. */
export function csvText(rows) {
  const quote = (x) => (/[",\n]/.test(String(x)) ? `"${String(x).replaceAll('"', '""')}"` : String(x));
  return rows.map((row) => row.map(quote).join(",")).join("\n") + "\n";
}
