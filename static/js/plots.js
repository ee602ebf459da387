// Pure plotly figure builders: response in, {data, layout} out. No DOM, no fetch, no Plotly calls.
// Heatmaps follow the paper's Figure 2: rows (Y) are returns on the pair's first objective, columns (X)
// on its second; a cell's colour is the probability of that joint return.

export const ACTION_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"];
const FONT = { family: "Inter, 'Segoe UI', Helvetica, Arial, sans-serif", size: 12, color: "#1d2433" };
const HEAT_SCALE = "Viridis";
const GREY_SCALE = [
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

/** Atom values of every objective: support {v_min, v_max, n_atoms} -> [[values] per objective]. */
export function atomValues(support) {
  return support.n_atoms.map((n, k) => {
    const lo = support.v_min[k];
    const hi = support.v_max[k];
    return Array.from({ length: n }, (_, m) => (n === 1 ? lo : lo + ((hi - lo) * m) / (n - 1)));
  });
}

function baseLayout(extra = {}) {
  return {
    font: FONT,
    paper_bgcolor: "#ffffff",
    plot_bgcolor: "#ffffff",
    margin: { l: 64, r: 24, t: 48, b: 52 },
    ...extra,
  };
}

/** Largest joint probability over all legal actions: one colour scale for the whole figure. */
export function jointMax(actions) {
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

function axisRange(values, [lo, hi]) {
  const step = values.length > 1 ? values[1] - values[0] : 1;
  return [values[lo] - step / 2, values[hi] + step / 2];
}

function actionTitle(dist, a) {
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

function heatmapTrace(dist, a, { zmax, showScale, coloraxis = null, xaxis = "x", yaxis = "y" }) {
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

function expectedMarker(dist, a, xaxis = "x", yaxis = "y") {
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

/** Marginal distribution of every objective, one subplot per objective, one bar series per action. */
export function marginalsFigure(dist) {
  const values = atomValues(dist.support);
  const d = values.length;
  const data = [];
  dist.actions.forEach((action, a) => {
    if (action.legal === false) return;
    action.marginals.forEach((probs, k) => {
      data.push({
        type: "bar",
        x: values[k],
        y: probs,
        name: action.name,
        legendgroup: action.name,
        showlegend: k === 0,
        marker: { color: ACTION_COLOURS[a % ACTION_COLOURS.length] },
        xaxis: k === 0 ? "x" : `x${k + 1}`,
        yaxis: k === 0 ? "y" : `y${k + 1}`,
        hovertemplate: `${dist.objective_names[k]} = %{x}<br>P = %{y:.4f}<extra>${action.name}</extra>`,
      });
    });
  });
  const layout = baseLayout({
    title: { text: "Marginal return distributions", x: 0.02, font: { size: 14 } },
    grid: { rows: 1, columns: d, pattern: "independent", xgap: 0.12 },
    barmode: "group",
    bargap: 0.15,
    height: 300,
    legend: { orientation: "h", x: 1, xanchor: "right", y: 1.12, yanchor: "bottom" },
    margin: { l: 56, r: 16, t: 64, b: 52 },
  });
  for (let k = 0; k < d; k++) {
    const suffix = k === 0 ? "" : String(k + 1);
    layout[`xaxis${suffix}`] = { title: { text: dist.objective_names[k] } };
    layout[`yaxis${suffix}`] = { title: { text: k === 0 ? "P" : "" }, rangemode: "tozero" };
  }
  return { data, layout };
}

/**
 * Figure-2-style composite: one heatmap per action in one figure, one shared colour bar, each subplot
 * titled with its action's name and E[u]. Sized for print.
 */
export function compositeFigure(dist, { box = null, title = "", maxColumns = 4 } = {}) {
  const n = dist.actions.length;
  const columns = Math.min(n, maxColumns);
  const rows = Math.ceil(n / columns);
  const [i, j] = dist.pair;
  const names = dist.objective_names;
  const zmax = jointMax(dist.actions);
  const data = [];
  const annotations = [];
  const layout = baseLayout({
    title: { text: title, x: 0.01, font: { size: 15 } },
    grid: { rows, columns, pattern: "independent", xgap: 0.14, ygap: 0.3 },
    coloraxis: { colorscale: HEAT_SCALE, cmin: 0, cmax: zmax, colorbar: { title: { text: "P" }, thickness: 14 } },
    showlegend: false,
    width: 300 * columns + 120,
    height: 300 * rows + 90,
    margin: { l: 64, r: 24, t: title ? 90 : 60, b: 56 },
  });
  dist.actions.forEach((action, a) => {
    const suffix = a === 0 ? "" : String(a + 1);
    const xaxis = `x${suffix}`;
    const yaxis = `y${suffix}`;
    data.push(heatmapTrace(dist, a, { coloraxis: "coloraxis", xaxis, yaxis }));
    const marker = expectedMarker(dist, a, xaxis, yaxis);
    if (marker) data.push(marker);
    layout[`xaxis${suffix}`] = { title: { text: names[j] }, range: box ? axisRange(dist.axes[1], box[1]) : undefined };
    // Y titles on the first column only: in a narrow grid they would run into the subplot to their left.
    layout[`yaxis${suffix}`] = { title: { text: a % columns === 0 ? names[i] : "" }, range: box ? axisRange(dist.axes[0], box[0]) : undefined };
    annotations.push({
      text: `<b>${actionTitle(dist, a)}</b>`,
      xref: `${xaxis} domain`,
      yref: `${yaxis} domain`,
      x: 0.5,
      y: 1.02,
      xanchor: "center",
      yanchor: "bottom",
      showarrow: false,
      font: { size: 12 },
    });
  });
  layout.annotations = annotations;
  return { data, layout };
}

/** Live learning curve: ESR as a fraction of the exact optimum, one line per learner. */
export function learningCurveFigure(evaluations, { stepsTotal = null } = {}) {
  const byLearner = new Map();
  for (const row of evaluations) {
    for (const learner of row.learners || []) {
      if (!byLearner.has(learner.learner)) byLearner.set(learner.learner, { x: [], y: [], name: learner.utility });
      const series = byLearner.get(learner.learner);
      series.x.push(row.steps);
      series.y.push(learner.fraction);
    }
  }
  const data = [...byLearner.entries()].map(([index, s]) => ({
    type: "scatter",
    mode: "lines+markers",
    x: s.x,
    y: s.y,
    name: `#${index} ${typeof s.name === "string" ? s.name : JSON.stringify(s.name)}`,
    line: { color: ACTION_COLOURS[index % ACTION_COLOURS.length], width: 2 },
    marker: { size: 5 },
  }));
  const layout = baseLayout({
    title: { text: "Learning curve: greedy ESR / exact optimum", x: 0.02, font: { size: 14 } },
    xaxis: { title: { text: "environment steps" }, range: stepsTotal ? [0, stepsTotal] : undefined },
    yaxis: { title: { text: "fraction of optimum" } },
    shapes: [{ type: "line", xref: "paper", x0: 0, x1: 1, y0: 1, y1: 1, line: { dash: "dot", color: "#9aa1ad" } }],
    height: 300,
    legend: { orientation: "h", y: -0.25 },
  });
  return { data, layout };
}

/** Expected utility per action through the training snapshots, with the shown snapshot marked. */
export function timelineFigure(timeline, actionNames, current) {
  const data = actionNames.map((name, a) => ({
    type: "scatter",
    mode: "lines+markers",
    name,
    x: timeline.snapshots.map((s) => s.steps),
    y: timeline.snapshots.map((s) => s.actions[a]?.expected_utility ?? null),
    line: { color: ACTION_COLOURS[a % ACTION_COLOURS.length] },
    marker: { size: 4 },
  }));
  const steps = timeline.snapshots[current]?.steps;
  const layout = baseLayout({
    title: { text: "E[u] per action through training", x: 0.02, font: { size: 14 } },
    xaxis: { title: { text: "environment steps" } },
    yaxis: { title: { text: "E[u]" } },
    shapes: steps === undefined ? [] : [{ type: "line", x0: steps, x1: steps, yref: "paper", y0: 0, y1: 1, line: { color: "#d62728", dash: "dash" } }],
    height: 260,
    legend: { orientation: "h", y: -0.3 },
  });
  return { data, layout };
}

/**
 * A timeline snapshot rendered through the same heatmap builders: a distribution-shaped object whose
 * actions carry the snapshot's joints (marginals are not part of a snapshot).
 */
export function distributionFromSnapshot(dist, timeline, index) {
  const snapshot = timeline.snapshots[index];
  return {
    ...dist,
    pair: timeline.pair,
    axes: timeline.axes,
    greedy_action: snapshot.greedy_action,
    actions: dist.actions.map((action, a) => ({
      ...action,
      joint: snapshot.actions[a].joint,
      expected_return: snapshot.actions[a].expected_return,
      expected_utility: snapshot.actions[a].expected_utility,
    })),
  };
}

/**
 * Plotly 3-D fallback when WebGL is missing for viser: 3 objectives -> atoms as points sized and coloured
 * by probability (needs `probs`, atoms in C order over the support); 2 objectives -> probability surface.
 */
export function view3dFigure(dist, a) {
  const action = dist.actions[a];
  const names = dist.objective_names;
  const title = { text: `3-D view: ${action.name}`, x: 0.02, font: { size: 14 } };
  if (names.length >= 3 && action.probs) {
    const values = atomValues(dist.support);
    const n = dist.support.n_atoms;
    const points = { x: [], y: [], z: [], p: [] };
    const peak = Math.max(...action.probs);
    action.probs.forEach((p, k) => {
      if (p <= 1e-4 * peak) return;
      const index = atomIndex(k, n); // C order: the last objective varies fastest
      points.x.push(values[0][index[0]]);
      points.y.push(values[1][index[1]]);
      points.z.push(values[2][index[2]]);
      points.p.push(p);
    });
    return {
      data: [
        {
          type: "scatter3d",
          mode: "markers",
          x: points.x,
          y: points.y,
          z: points.z,
          marker: {
            size: points.p.map((p) => 3 + 18 * Math.sqrt(p / peak)),
            color: points.p,
            colorscale: HEAT_SCALE,
            colorbar: { title: { text: "P" } },
            opacity: 0.85,
          },
          hovertemplate: `${names[0]} %{x}<br>${names[1]} %{y}<br>${names[2]} %{z}<br>P %{marker.color:.4f}<extra></extra>`,
        },
      ],
      layout: baseLayout({
        title,
        height: 420,
        scene: { xaxis: { title: { text: names[0] } }, yaxis: { title: { text: names[1] } }, zaxis: { title: { text: names[2] } } },
      }),
    };
  }
  const [i, j] = dist.pair;
  return {
    data: [
      {
        type: "surface",
        x: dist.axes[1],
        y: dist.axes[0],
        z: action.joint,
        colorscale: HEAT_SCALE,
        colorbar: { title: { text: "P" } },
      },
    ],
    layout: baseLayout({
      title,
      height: 420,
      scene: { xaxis: { title: { text: names[j] } }, yaxis: { title: { text: names[i] } }, zaxis: { title: { text: "P" } } },
    }),
  };
}

/** Index tuple of atom `k` of a Cartesian support with `n` atoms per objective (C order). */
function atomIndex(k, n) {
  const index = new Array(n.length);
  let rest = k;
  for (let m = n.length - 1; m >= 0; m--) {
    index[m] = rest % n[m];
    rest = Math.floor(rest / n[m]);
  }
  return index;
}

/**
 * Fallback without WebGL (no viser, no plotly 3-D): the distribution as bubbles in every pair of objectives
 * (SVG only). With all atom probabilities (`probs`, 3+ objectives) each pair is the exact 2-D marginal;
 * otherwise the one pair of the joint heatmap is shown.
 */
export function projectionsFigure(dist, a) {
  const action = dist.actions[a];
  const names = dist.objective_names;
  const panels = [];
  if (action.probs && names.length >= 3) {
    const values = atomValues(dist.support);
    const n = dist.support.n_atoms;
    for (let k = 0; k < names.length; k++) {
      for (let l = k + 1; l < names.length && panels.length < 3; l++) {
        const mass = new Map();
        action.probs.forEach((p, atom) => {
          if (p <= 0) return;
          const index = atomIndex(atom, n);
          const key = `${index[k]},${index[l]}`;
          mass.set(key, (mass.get(key) || 0) + p);
        });
        const points = [...mass.entries()].map(([key, p]) => {
          const [ik, il] = key.split(",").map(Number);
          return { x: values[l][il], y: values[k][ik], p };
        });
        panels.push({ xName: names[l], yName: names[k], points });
      }
    }
  } else {
    const points = [];
    action.joint.forEach((row, r) => row.forEach((p, c) => p > 0 && points.push({ x: dist.axes[1][c], y: dist.axes[0][r], p })));
    panels.push({ xName: names[dist.pair[1]], yName: names[dist.pair[0]], points });
  }
  const peak = Math.max(1e-12, ...panels.flatMap((panel) => panel.points.map((pt) => pt.p)));
  const data = panels.map((panel, m) => {
    const kept = panel.points.filter((pt) => pt.p > 1e-3 * peak);
    return {
      type: "scatter",
      mode: "markers",
      x: kept.map((pt) => pt.x),
      y: kept.map((pt) => pt.y),
      xaxis: m === 0 ? "x" : `x${m + 1}`,
      yaxis: m === 0 ? "y" : `y${m + 1}`,
      marker: {
        size: kept.map((pt) => 3 + 15 * Math.sqrt(pt.p / peak)),
        opacity: 0.85,
        color: kept.map((pt) => pt.p),
        colorscale: HEAT_SCALE,
        cmin: 0,
        cmax: peak,
        showscale: m === 0,
        colorbar: { title: { text: "P" }, thickness: 12 },
        line: { width: 0 },
      },
      hovertemplate: `${panel.xName} %{x}<br>${panel.yName} %{y}<br>P %{marker.color:.4f}<extra></extra>`,
      showlegend: false,
    };
  });
  const layout = baseLayout({
    title: { text: `${action.name}: probability mass in each pair of objectives`, x: 0.02, font: { size: 14 } },
    grid: { rows: 1, columns: panels.length, pattern: "independent", xgap: 0.15 },
    height: 360,
  });
  panels.forEach((panel, m) => {
    const suffix = m === 0 ? "" : String(m + 1);
    layout[`xaxis${suffix}`] = { title: { text: panel.xName } };
    layout[`yaxis${suffix}`] = { title: { text: panel.yName } };
  });
  return { data, layout };
}

/**
 * A utility parameter swept at one decision point (POST /sweep): the greedy policy's exact E[u] and the
 * exact optimum per value, then, per shown objective, the return each rollout ends with. A cross marks a
 * value at which the greedy policy misses the optimum; the dashed line is the parameter's current value.
 */
export function sweepFigure(sweep, pair, current) {
  const xs = sweep.points.map((p) => p.value);
  const greedy = "#2563eb";
  const optimum = "#ea580c";
  const objectives = [...new Set(pair)];
  const rows = 1 + objectives.length;
  const missed = sweep.points.filter((p) => p.attains === false);
  const data = [
    { type: "scatter", mode: "lines+markers", name: "greedy policy", x: xs, y: sweep.points.map((p) => p.policy_value),
      line: { color: greedy, width: 2 }, marker: { size: 6 }, xaxis: "x", yaxis: "y",
      customdata: sweep.points.map((p) => [p.learner, p.answered_by, sweep.action_names[p.greedy_action] ?? "–"]),
      hovertemplate: "%{x}: E[u] = %{y:.4g}<br>learner #%{customdata[0]} (%{customdata[1]}), first %{customdata[2]}<extra></extra>" },
    { type: "scatter", mode: "lines", name: "exact optimum", x: xs, y: sweep.points.map((p) => p.optimum_value),
      line: { color: optimum, width: 2, dash: "dash" }, xaxis: "x", yaxis: "y" },
    { type: "scatter", mode: "markers", name: "misses the optimum", x: missed.map((p) => p.value), y: missed.map((p) => p.policy_value),
      marker: { symbol: "x", size: 11, color: "#d62728" }, xaxis: "x", yaxis: "y" },
  ];
  objectives.forEach((k, r) => {
    const axis = r + 2;
    data.push(
      { type: "scatter", mode: "lines+markers", name: `greedy: ${sweep.objective_names[k]}`, showlegend: false, x: xs,
        y: sweep.points.map((p) => p.rollout_return[k]), line: { color: greedy, width: 2, shape: "hv" }, marker: { size: 5 },
        xaxis: `x${axis}`, yaxis: `y${axis}` },
      { type: "scatter", mode: "lines", name: `optimum: ${sweep.objective_names[k]}`, showlegend: false, x: xs,
        y: sweep.points.map((p) => p.optimum_return[k]), line: { color: optimum, width: 2, dash: "dash", shape: "hv" },
        xaxis: `x${axis}`, yaxis: `y${axis}` },
    );
  });
  const gap = 0.08;
  const height = (1 - gap * (rows - 1)) / rows;
  const layout = baseLayout({
    title: { text: `Sweeping ${sweep.param} at state (${sweep.state.join(", ")}), t = ${sweep.t}`, x: 0.02, font: { size: 14 } },
    height: 200 + 170 * rows,
    legend: { orientation: "h", y: 1.06, x: 1, xanchor: "right" },
    shapes: current === undefined || current === null ? [] : [{ type: "line", xref: "x", x0: current, x1: current, yref: "paper", y0: 0, y1: 1,
      line: { color: "#9aa1ad", dash: "dot" } }],
  });
  for (let r = 0; r < rows; r++) {
    const suffix = r === 0 ? "" : String(r + 1);
    const top = 1 - r * (height + gap);
    layout[`xaxis${suffix}`] = { anchor: `y${suffix}`, matches: r === 0 ? undefined : "x", zeroline: false,
      title: { text: r === rows - 1 ? sweep.param : "" } };
    layout[`yaxis${suffix}`] = { domain: [top - height, top], anchor: `x${suffix}`, zeroline: false,
      title: { text: r === 0 ? "utility" : `return on ${sweep.objective_names[objectives[r - 1]]}` } };
  }
  return { data, layout };
}

/**
 * A map over two utility parameters (POST /sweep with param2): side by side, the return on the first
 * shown objective that the greedy rollout ends with and the one the exact optimum ends with, on one
 * colour scale; crosses mark the points where the greedy policy misses the optimum, a ring the current
 * parameters.
 */
export function sweepMapFigure(sweep, pair, current = [null, null]) {
  const k = pair[0];
  const xs = sweep.values;
  const ys = sweep.values2;
  const grid = (f) => ys.map((_, r) => xs.map((_, c) => f(sweep.points[r * xs.length + c])));
  const greedyZ = grid((p) => p.rollout_return[k]);
  const optimumZ = grid((p) => p.optimum_return[k]);
  const all = [...greedyZ.flat(), ...optimumZ.flat()].filter(Number.isFinite);
  const [zmin, zmax] = [Math.min(...all), Math.max(...all)];
  const name = sweep.objective_names[k];
  const heat = (z, axis, title, showscale) => ({
    type: "heatmap", x: xs, y: ys, z, zmin, zmax, colorscale: HEAT_SCALE, showscale, name: title,
    xaxis: `x${axis}`, yaxis: `y${axis}`,
    colorbar: { title: { text: name, side: "right" }, thickness: 14 },
    hovertemplate: `${sweep.param} %{x}, ${sweep.param2} %{y}: ${name} %{z:.4g}<extra>${title}</extra>`,
  });
  const missed = sweep.points.filter((p) => p.attains === false);
  const data = [
    heat(greedyZ, "", "greedy rollout", false),
    heat(optimumZ, "2", "exact optimum", true),
    { type: "scatter", mode: "markers", name: "misses the optimum", x: missed.map((p) => p.value), y: missed.map((p) => p.value2),
      marker: { symbol: "x", size: 9, color: "#d62728" }, xaxis: "x", yaxis: "y" },
  ];
  if (current.every((v) => v !== null && v !== undefined)) {
    for (const axis of ["", "2"]) {
      data.push({ type: "scatter", mode: "markers", name: "current", showlegend: axis === "", x: [current[0]], y: [current[1]],
        marker: { symbol: "circle-open", size: 14, color: "#1d2433", line: { width: 2.5 } }, xaxis: `x${axis}`, yaxis: `y${axis}` });
    }
  }
  const layout = baseLayout({
    title: { text: `Return on ${name} over (${sweep.param}, ${sweep.param2}) at state (${sweep.state.join(", ")}), t = ${sweep.t}`,
      x: 0.02, font: { size: 14 } },
    height: 460,
    legend: { orientation: "h", y: -0.18 },
    xaxis: { domain: [0, 0.44], title: { text: `${sweep.param} (greedy rollout)` } },
    yaxis: { title: { text: sweep.param2 } },
    xaxis2: { domain: [0.52, 0.96], title: { text: `${sweep.param} (exact optimum)` } },
    yaxis2: { anchor: "x2", matches: "y" },
  });
  return { data, layout };
}

/** The sweep as CSV: one row per value (who answered, the greedy action, both utilities, both returns). */
export function sweepCsv(sweep) {
  const names = sweep.objective_names;
  const header = ["value", ...(sweep.param2 ? ["value2"] : []), "utility", "learner", "answered_by", "greedy_action", "policy_value", "rollout_utility", "optimum_value",
    "optimum_first_action", "attains", ...names.map((n) => `rollout_${n}`), ...names.map((n) => `optimum_${n}`), "caveats"];
  const quote = (x) => (/[",\n]/.test(String(x)) ? `"${String(x).replaceAll('"', '""')}"` : String(x));
  const rows = sweep.points.map((p) => [p.value, ...(sweep.param2 ? [p.value2] : []), p.utility_spec, p.learner, p.answered_by,
    sweep.action_names[p.greedy_action] ?? "", p.policy_value ?? "", p.rollout_utility ?? "", p.optimum_value ?? "",
    sweep.action_names[p.optimum_first_action] ?? "", p.attains ?? "", ...p.rollout_return, ...p.optimum_return,
    p.caveats.join(" | ")]);
  return [header, ...rows].map((row) => row.map(quote).join(",")).join("\n") + "\n";
}

/** The policy map as CSV (POST /policy): per state its conditioning, greedy and optimal actions, regret,
 * the critic's total variation on the greedy action, Q* of every action. */
export function policyCsv(map) {
  const names = map.action_names;
  const header = ["state", "accrued", "t", "greedy_action", "optimal", "optimal_actions", "regret", "critic_tv", ...names.map((n) => `q_${n}`)];
  const quote = (x) => (/[",\n]/.test(String(x)) ? `"${String(x).replaceAll('"', '""')}"` : String(x));
  const rows = map.states.map((s) => [s.id, s.accrued.join(" "), s.t, names[s.greedy_action], s.optimal,
    s.optimal_actions.map((a) => names[a]).join(" "), s.regret, s.critic_tv ?? "", ...s.action_values.map((v) => v ?? "")]);
  return [header, ...rows].map((row) => row.map(quote).join(",")).join("\n") + "\n";
}
