// Saving files from the page: API attachments (CSV/JSON) and plotly figures (PNG at a scale, SVG).
/* global Plotly */
import { vectorHeatmap } from "./plots/common.js";

/** Save a Blob under `filename` through a temporary link. */
export function downloadBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const link = document.createElement("a");
  link.href = url;
  link.download = filename;
  document.body.appendChild(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/**
 * Save a rendered plotly figure. PNG is rasterised at `scale` times the on-screen size (2x and up for print);
 * SVG keeps vectors, so axes, titles and colour bars stay sharp at any size. Plotly draws a heatmap trace
 * as one raster <image>, so for SVG each heatmap is redrawn as filled vector cells (vectorHeatmap) on the
 * colours plotly resolved for it, and the file holds no image.
 */
export function downloadPlot(graphDiv, format, { scale = 2, filename = "figure" } = {}) {
  // a figure the page drew itself as SVG (views/svgfigure.js: the heatmap cards) is its own vector export
  const own = graphDiv.dataset.renderer === "svg" ? graphDiv.querySelector("svg.svg-figure") : null;
  if (own) return downloadSvg(own, format, { scale, filename });
  const layout = graphDiv.layout || {};
  // A print size set by the page (data-export-width) wins over the on-screen size.
  const width = Number(graphDiv.dataset.exportWidth) || layout.width || graphDiv.clientWidth || 700;
  const height = Number(graphDiv.dataset.exportHeight) || layout.height || graphDiv.clientHeight || 450;
  const options = { format, scale: format === "png" ? scale : 1, width, height, filename };
  const heatmaps = (graphDiv._fullData || []).filter((t) => t.type === "heatmap" && t.visible === true);
  if (format !== "svg" || heatmaps.length === 0) return Plotly.downloadImage(graphDiv, options);
  const full = graphDiv._fullLayout;
  const vectors = new Map(heatmaps.map((t) => {
    const axis = t.coloraxis ? full[t.coloraxis] : null;
    const colour = axis
      ? { colorscale: axis.colorscale, cmin: axis.cmin, cmax: axis.cmax, coloraxis: t.coloraxis }
      : { colorscale: t.colorscale, cmin: t.zmin, cmax: t.zmax, showscale: t.showscale, colorbar: t._input.colorbar };
    return [t.index, vectorHeatmap(graphDiv.data[t.index], colour, { background: full.plot_bgcolor })];
  }));
  const data = graphDiv.data.flatMap((trace, k) => vectors.get(k) ?? [trace]);
  return Plotly.downloadImage({ data, layout: { ...layout, width, height } }, options);
}

export const safeName = (text) => String(text).replace(/[^A-Za-z0-9._-]+/g, "-").replace(/^-+|-+$/g, "");

// One file-name scheme for every export, the API's CSV/JSON attachment included (app/routers/exports.py
// `filename()` writes the same): agent, learner (where the agent has several), state, t, accrued return,
// utility spec, panel. Two exports of different views never share a name.
const number = (x) => String(Number(x));
const specPart = (spec) => String(spec).replace(/[^A-Za-z0-9.=,_-]+/g, "_").replace(/^_+|_+$/g, "").slice(0, 80);

/**
 * The file name (without extension) of an export of `panel` for the view in the store's state `s`, say
 * "dst-deadlines_state-0-0_t0_acc-0-0_dst-debt_debt=20,deadline=17_figure2". The answer drawn (s.dist)
 * names the state, t, accrued, learner and utility it shows; the store's own keys stand in before one.
 * `view` overrides any of {state, t, accrued, learner, utility} for a panel that shows another decision
 * point (the timeline).
 */
export function exportName(s, panel, view = {}) {
  const drawn = [s.dist, s.decision].find((d) => d && !d.error && d.agent === s.agentInfo?.id) || null;
  const agent = s.agentInfo?.id || s.agent || "mocdqn";
  const state = view.state ?? drawn?.state ?? s.stateById?.get(s.state)?.state ?? s.state;
  const t = view.t ?? drawn?.t ?? s.t ?? 0;
  const accrued = view.accrued ?? drawn?.accrued ?? s.accrued;
  const learner = view.learner ?? drawn?.learner ?? s.learner;
  const spec = view.utility ?? drawn?.utility_spec ?? s.utilitySpec;
  const parts = [agent];
  if ((s.agentInfo?.learners?.length ?? 0) > 1 && learner !== null && learner !== undefined) parts.push(`learner-${learner}`);
  if (state !== null && state !== undefined) parts.push(`state-${[].concat(state).join("-")}`);
  parts.push(`t${t}`);
  if (accrued) parts.push(`acc-${accrued.map(number).join("-")}`);
  if (spec) parts.push(specPart(spec));
  parts.push(panel);
  return parts.map((p) => String(p).replace(/[^A-Za-z0-9.=,_-]+/g, "-")).join("_");
}

// Presentation properties an exported SVG needs inline: the page styles its SVG by class, which a
// stand-alone file does not carry.
const SVG_STYLE_PROPS = ["fill", "fill-opacity", "stroke", "stroke-width", "stroke-dasharray", "stroke-opacity", "opacity",
  "font-family", "font-size", "font-weight", "text-anchor", "dominant-baseline", "display", "visibility", "paint-order",
  "stroke-linejoin", "stroke-linecap"];
const SVG_NS = "http://www.w3.org/2000/svg";
const LEGEND_FONT = 12; // px in the saved file
const TITLE_FONT = 13;

function svgNode(name, attrs, parent, text = null) {
  const node = document.createElementNS(SVG_NS, name);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null) node.setAttribute(k, String(v));
  if (text !== null) node.textContent = text;
  parent.appendChild(node);
  return node;
}

/** A legend item's key (`kind` line | ring | glyph | swatch, `colour`, `dash`, `glyph`) at (x, y) in units of `u`. */
function legendKey(item, x, y, u, parent) {
  const stroke = { stroke: item.colour, "stroke-dasharray": item.dash ? item.dash.split(" ").map((d) => d * u).join(" ") : null, fill: "none" };
  if (item.kind === "line") svgNode("line", { x1: x, y1: y, x2: x + 22 * u, y2: y, "stroke-width": 3 * u, ...stroke }, parent);
  else if (item.kind === "ring") svgNode("circle", { cx: x + 11 * u, cy: y, r: 6 * u, "stroke-width": 2 * u, ...stroke }, parent);
  else if (item.kind === "glyph") {
    svgNode("text", { x: x + 11 * u, y: y + 5 * u, fill: item.colour, "font-size": 15 * u, "font-weight": 700, "text-anchor": "middle",
      "font-family": "sans-serif" }, parent, item.glyph);
  } else svgNode("rect", { x: x + 4 * u, y: y - 6 * u, width: 14 * u, height: 12 * u, fill: item.colour, stroke: "#6b7280", "stroke-width": 0.5 * u }, parent);
}

/**
 * A stand-alone copy of an on-page SVG element: computed styles inlined, size fixed, white background; with
 * `title` (lines of text) above the drawing and `legend` ([{label, kind, colour, dash, glyph}]) below it,
 * so that the file says what it shows. The canvas widens when the title or the legend needs it.
 */
export function standaloneSvg(svg, { title = [], legend = [] } = {}) {
  const copy = svg.cloneNode(true);
  const from = [svg, ...svg.querySelectorAll("*")];
  const to = [copy, ...copy.querySelectorAll("*")];
  from.forEach((node, k) => {
    const style = getComputedStyle(node);
    const inline = SVG_STYLE_PROPS.map((p) => `${p}:${style.getPropertyValue(p)}`).join(";");
    to[k].setAttribute("style", inline);
    to[k].removeAttribute("class");
    to[k].removeAttribute("tabindex");
  });
  const box = svg.getBoundingClientRect();
  const view = (svg.getAttribute("viewBox") || `0 0 ${box.width} ${box.height}`).split(/\s+/).map(Number);
  // the drawing keeps its on-screen size; the title and legend are sized in screen pixels (u units each)
  const u = Math.max(view[2] / box.width, view[3] / box.height);
  const lines = [].concat(title).filter(Boolean);
  const itemWidth = (item) => 30 + item.label.length * 0.55 * LEGEND_FONT + 14; // px, an estimate (no layout off-page)
  const widthPx = Math.max(view[2] / u, ...lines.map((l) => l.length * 0.58 * TITLE_FONT + 20), ...legend.map(itemWidth));
  const rows = [];
  for (const item of legend) {
    const row = rows[rows.length - 1];
    if (row && row.width + itemWidth(item) <= widthPx - 16) {
      row.items.push(item);
      row.width += itemWidth(item);
    } else rows.push({ items: [item], width: itemWidth(item) + 8 });
  }
  const top = lines.length ? lines.length * (TITLE_FONT + 6) + 10 : 0;
  const bottom = rows.length ? rows.length * (LEGEND_FONT + 10) + 10 : 0;
  const [x0, y0, w, h] = [view[0], view[1] - top * u, widthPx * u, view[3] + (top + bottom) * u];
  copy.setAttribute("viewBox", `${x0} ${y0} ${w} ${h}`);
  copy.setAttribute("xmlns", SVG_NS);
  copy.setAttribute("width", String(Math.round(w / u)));
  copy.setAttribute("height", String(Math.round(h / u)));
  const background = document.createElementNS(SVG_NS, "rect");
  for (const [k, v] of Object.entries({ x: x0, y: y0, width: w, height: h, fill: "#ffffff" })) background.setAttribute(k, String(v));
  copy.insertBefore(background, copy.firstChild);
  const font = { "font-family": "Inter, 'Segoe UI', Helvetica, Arial, sans-serif", fill: "#1d2433" };
  lines.forEach((line, k) => svgNode("text", { x: x0 + 8 * u, y: y0 + (k + 1) * (TITLE_FONT + 6) * u, "font-size": TITLE_FONT * u,
    "font-weight": k === 0 ? 600 : 400, ...font }, copy, line));
  const legendGroup = rows.length ? svgNode("g", {}, copy) : null;
  rows.forEach((row, r) => {
    const y = view[1] + view[3] + (10 + r * (LEGEND_FONT + 10) + LEGEND_FONT / 2) * u;
    let x = x0 + 8 * u;
    for (const item of row.items) {
      legendKey(item, x, y, u, legendGroup);
      svgNode("text", { x: x + 28 * u, y: y + 4 * u, "font-size": LEGEND_FONT * u, ...font }, legendGroup, item.label);
      x += itemWidth(item) * u;
    }
  });
  return { text: new XMLSerializer().serializeToString(copy), width: w / u, height: h / u };
}

/** Save an on-page SVG element (say the environment view) as SVG, or as PNG at `scale` times its size;
 * `title` and `legend` as standaloneSvg takes them. */
export async function downloadSvg(svg, format, { scale = 2, filename = "figure", title = [], legend = [] } = {}) {
  const { text, width, height } = standaloneSvg(svg, { title, legend });
  const blob = new Blob([text], { type: "image/svg+xml" });
  if (format === "svg") {
    downloadBlob(blob, `${filename}.svg`);
    return;
  }
  const url = URL.createObjectURL(blob);
  try {
    const image = new Image();
    await new Promise((resolve, reject) => {
      image.onload = resolve;
      image.onerror = () => reject(new Error("the SVG could not be rasterised"));
      image.src = url;
    });
    const canvas = document.createElement("canvas");
    canvas.width = Math.round(width * scale);
    canvas.height = Math.round(height * scale);
    canvas.getContext("2d").drawImage(image, 0, 0, canvas.width, canvas.height);
    const png = await new Promise((resolve) => canvas.toBlob(resolve, "image/png"));
    downloadBlob(png, `${filename}.png`);
  } finally {
    URL.revokeObjectURL(url);
  }
}
