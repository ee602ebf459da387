// Shared pieces of the figure builders: number formatting, the support's atoms, the mass box, the base layout.
// Pure: data in, values out; no DOM, no fetch, no Plotly calls.

export const ACTION_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"];
export const FONT = { family: "Inter, 'Segoe UI', Helvetica, Arial, sans-serif", size: 12, color: "#1d2433" };
export const HEAT_SCALE = "Viridis";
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

/** Atom values of every objective: support {v_min, v_max, n_atoms} -> [[values] per objective]. */
export function atomValues(support) {
  return support.n_atoms.map((n, k) => {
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
