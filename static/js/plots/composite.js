// The Figure 2 composite: one heatmap per action in one print-sized figure. Pure.
import { axisRange, baseLayout, HEAT_SCALE, jointMax, massBox } from "./common.js";
import { actionTitle, expectedMarker, heatmapTrace } from "./heatmaps.js";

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

/** Axis ranges holding the mass: over both agents when comparing on the same grid, so the two line up. */
export function sharedBox(here, other) {
  const sameGrid =
    other && !other.error && other.axes[0].length === here.axes[0].length && other.axes[1].length === here.axes[1].length;
  return massBox(sameGrid ? [...here.actions, ...other.actions] : here.actions);
}
