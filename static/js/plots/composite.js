// The Figure 2 composite: one heatmap per action in one print-sized figure. Pure.
import { axisRange, baseLayout, fullBox, massScale } from "./common.js";
import {
  actionTitle, expectedMarker, heatmapTrace, LEVEL_LEGEND, levelSetTraces, massFloor, massOutlineTrace, sharedLevels, shownBox,
} from "./heatmaps.js";

/**
 * Figure-2-style composite: one heatmap per action in one figure, one shared colour bar (linear from white,
 * or `log`), each subplot titled with its action's name and E[u]. box: the cells shown (null: the full
 * support); contours: the utility's level sets, on one set of levels for every subplot and one legend.
 * Sized for print.
 */
export function compositeFigure(dist, { box = null, title = "", maxColumns = 4, log = false, contours = false } = {}) {
  const n = dist.actions.length;
  const columns = Math.min(n, maxColumns);
  const rows = Math.ceil(n / columns);
  const [i, j] = dist.pair;
  const names = dist.objective_names;
  const scale = massScale(dist.actions, { log });
  const cells = box ?? fullBox(dist.axes[0].length, dist.axes[1].length);
  const mass = massFloor(dist, scale);
  const levels = contours ? sharedLevels(dist, cells, mass) : null;
  const unshown = new Set(levels ? levels.bins.map((b) => b.label) : []);
  const data = [];
  const annotations = [];
  const layout = baseLayout({
    title: { text: title, x: 0.01, font: { size: 15 } },
    grid: { rows, columns, pattern: "independent", xgap: 0.14, ygap: 0.3 },
    coloraxis: { colorscale: scale.colorscale, cmin: scale.cmin, cmax: scale.cmax, colorbar: { ...scale.colorbar, thickness: 14 } },
    showlegend: false,
    width: 300 * columns + 120,
    height: 300 * rows + 90,
    margin: { l: 64, r: 24, t: title ? 90 : 60, b: 56 },
  });
  dist.actions.forEach((action, a) => {
    const suffix = a === 0 ? "" : String(a + 1);
    const xaxis = `x${suffix}`;
    const yaxis = `y${suffix}`;
    data.push(heatmapTrace(dist, a, { scale, coloraxis: "coloraxis", xaxis, yaxis }));
    const outline = massOutlineTrace(dist, a, { scale, box: cells, xaxis, yaxis });
    if (outline) data.push(outline);
    if (levels) data.push(...levelSetTraces(dist, a, { box: cells, levels, legend: unshown, mass, xaxis, yaxis }));
    const marker = expectedMarker(dist, a, xaxis, yaxis);
    if (marker) data.push(marker);
    layout[`xaxis${suffix}`] = { title: { text: names[j] }, range: axisRange(dist.axes[1], cells[1]), showgrid: false, zeroline: false };
    // Y titles on the first column only: in a narrow grid they would run into the subplot to their left.
    layout[`yaxis${suffix}`] = { title: { text: a % columns === 0 ? names[i] : "" }, range: axisRange(dist.axes[0], cells[0]),
      showgrid: false, zeroline: false };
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
  if (data.some((t) => t.showlegend)) {
    layout.showlegend = true;
    layout.legend = { ...LEVEL_LEGEND, y: -0.3 / rows, entrywidth: 0.16 };
    layout.height += 40;
    layout.margin.b = 110;
  }
  layout.annotations = annotations;
  return { data, layout };
}

/**
 * The cells shown when comparing on the same grid: over both agents, so the two line up (shownBox's
 * options: scale, full); one agent's own otherwise.
 */
export function sharedBox(here, other, options = {}) {
  const sameGrid =
    other && !other.error && other.axes[0].length === here.axes[0].length && other.axes[1].length === here.axes[1].length;
  const scale = options.scale ?? massScale(here.actions);
  return shownBox(sameGrid ? { ...here, actions: [...here.actions, ...other.actions] } : here, { ...options, scale });
}
