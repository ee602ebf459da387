// The heatmap cards' own renderer: a figure in plotly's {data, layout} format (plots/heatmaps.js builds
// it) drawn as one inline SVG, in a few milliseconds and without plotly.js. A plotly heatmap costs 35 to
// 110 ms per card on this project's machine and cannot start before plotly.js (1.2 to 2 s of script) has
// loaded; these cards are drawn as soon as the first answer arrives and keep up with a dragged slider.
// Drawn: heatmap traces (cells as vector <rect>s, a colour bar), line traces (null-broken), marker traces
// (x, circle, circle-open, diamond-open), the title (with a <sup> subtitle), axes with ticks and titles, a
// horizontal legend below (click: hide/show the entry, double-click: only it), paper annotations, and a
// tooltip from each trace's hovertemplate. The element keeps the figure as `data` and `layout` (as plotly's
// graph divs do), so tests and exports read what was drawn; the SVG itself is the vector export.
import { cellEdges, colourAt, FONT } from "../plots/common.js";
import { niceStep } from "../plots/heatmaps.js";

const NS = "http://www.w3.org/2000/svg";
const COLOURBAR_SPACE = 58; // px right of the plot area for a colour bar and its ticks
const LEGEND_ROW = 18;

const esc = (text) => String(text).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
const num = (x) => (Math.round(x * 100) / 100).toString();

/** Plotly's title markup (`<br>` line breaks, `<sup>` for a smaller line) as lines of {text, small}. */
function titleLines(text) {
  return String(text || "").split(/<br\s*\/?>/i).filter((l) => l !== "").map((line) => {
    const small = /<sup>/i.test(line);
    return { text: line.replace(/<[^>]+>/g, ""), small };
  });
}

/** About `count` round tick values (1, 2 or 5 times a power of ten apart) inside [lo, hi]. */
export function niceTicks(lo, hi, count = 5) {
  if (!(hi > lo)) return [lo];
  const step = niceStep((hi - lo) / Math.max(1, count));
  const out = [];
  for (let v = Math.ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) out.push(Number(v.toPrecision(12)));
  return out;
}

const tickLabel = (v) => String(Number(v.toPrecision(6)));

/** A number as a d3-style format in a hovertemplate says (".4f", ".4g", or none). */
function formatValue(v, spec) {
  if (v === null || v === undefined) return "";
  if (typeof v !== "number") return String(v);
  const m = /^\.(\d+)([fg])$/.exec(spec || "");
  if (!m) return String(Number(v.toPrecision(6)));
  const digits = Number(m[1]);
  return m[2] === "f" ? v.toFixed(digits) : String(Number(v.toPrecision(Math.max(1, digits))));
}

/** A hovertemplate filled in: %{x}, %{z:.4f}, %{customdata[1]}; <br> a new line; <extra>name</extra> appended. */
export function fillTemplate(template, values) {
  const extra = /<extra>(.*?)<\/extra>/.exec(template);
  const body = template.replace(/<extra>.*?<\/extra>/, "").replace(/%\{([a-z]+)(?:\[(\d+)\])?(?::([^}]*))?\}/g, (_, key, index, spec) => {
    let v = values[key];
    if (index !== undefined && Array.isArray(v)) v = v[Number(index)];
    return formatValue(v, spec);
  });
  const lines = body.split(/<br\s*\/?>/i).map((l) => l.replace(/<[^>]+>/g, ""));
  if (extra && extra[1]) lines.push(extra[1].replace(/<[^>]+>/g, ""));
  return lines;
}

/** A 256-colour lookup of a colour scale, from t = 0 to 1. */
const lutCache = new WeakMap();
function lookup(colorscale) {
  let lut = lutCache.get(colorscale);
  if (!lut) {
    lut = Array.from({ length: 256 }, (_, k) => colourAt(colorscale, k / 255));
    lutCache.set(colorscale, lut);
  }
  return lut;
}

function dashArray(dash) {
  if (!dash || dash === "solid") return null;
  return { dash: "6 4", dot: "2 3", dashdot: "6 3 2 3", longdash: "10 4" }[dash] ?? String(dash).replace(/px/g, "").replace(/,/g, " ");
}

const arrayOr = (value, k, fallback) => (Array.isArray(value) ? value[k] ?? fallback : value ?? fallback);

function markerMarkup(symbol, x, y, size, colour, line) {
  const r = size / 2;
  const rim = line?.color && line.color !== colour ? line.color : null;
  const lw = line?.width ?? 1;
  if (symbol === "x") {
    const d = `M${num(x - r)},${num(y - r)}L${num(x + r)},${num(y + r)}M${num(x - r)},${num(y + r)}L${num(x + r)},${num(y - r)}`;
    const under = rim ? `<path d="${d}" stroke="${rim}" stroke-width="${num(size / 3.2 + 2 * lw)}" stroke-linecap="round" fill="none"/>` : "";
    return under + `<path d="${d}" stroke="${colour}" stroke-width="${num(size / 3.2)}" stroke-linecap="round" fill="none"/>`;
  }
  if (symbol === "diamond-open" || symbol === "diamond") {
    const d = `M${num(x)},${num(y - r * 1.2)}L${num(x + r * 1.2)},${num(y)}L${num(x)},${num(y + r * 1.2)}L${num(x - r * 1.2)},${num(y)}Z`;
    return symbol === "diamond" ? `<path d="${d}" fill="${colour}"/>` : `<path d="${d}" fill="none" stroke="${colour}" stroke-width="${num(lw)}"/>`;
  }
  if (symbol === "circle-open") return `<circle cx="${num(x)}" cy="${num(y)}" r="${num(r)}" fill="none" stroke="${colour}" stroke-width="${num(lw)}"/>`;
  return `<circle cx="${num(x)}" cy="${num(y)}" r="${num(r)}" fill="${colour}"${rim ? ` stroke="${rim}" stroke-width="${num(lw)}"` : ""}/>`;
}

/** The data range of a figure's traces along "x" or "y" (heatmaps by their cell edges). */
function dataRange(data, key) {
  let [lo, hi] = [Infinity, -Infinity];
  for (const t of data) {
    const values = t.type === "heatmap" ? cellEdges(t[key]) : (t[key] || []).filter((v) => v !== null);
    for (const v of values) [lo, hi] = [Math.min(lo, v), Math.max(hi, v)];
  }
  return Number.isFinite(lo) ? [lo, hi] : [0, 1];
}

/** The legend's entries: line traces shown in it (showlegend, or a name and no showlegend: false), one per legendgroup. */
function legendEntries(data, layout) {
  if (layout.showlegend === false) return [];
  const seen = new Set();
  const out = [];
  data.forEach((t, k) => {
    if (t.type === "heatmap" || t.showlegend === false || (t.showlegend === undefined && !t.name) || !t.name) return;
    const group = t.legendgroup ?? `#${k}`;
    if (seen.has(group)) return;
    seen.add(group);
    out.push({ index: k, group, name: t.name, line: t.line || {}, hidden: t.visible === "legendonly" });
  });
  return out;
}

/**
 * The geometry and markup of `figure` at `width` px: {markup, geometry}; geometry maps data to pixels and
 * holds what the tooltip needs.
 */
export function figureMarkup(figure, width, id = "figure") {
  const { data, layout } = figure;
  const height = layout.height || 340;
  const margin = { l: 64, r: 24, t: 48, b: 52, ...(layout.margin || {}) };
  const font = { ...FONT, ...(layout.font || {}) };
  const heat = data.filter((t) => t.type === "heatmap" && t.visible !== false);
  const scaleTrace = heat.find((t) => t.showscale !== false && t.colorscale);
  const left = margin.l;
  const top = margin.t;
  const right = width - margin.r - (scaleTrace ? COLOURBAR_SPACE : 0);
  const bottom = height - margin.b;
  const pw = Math.max(10, right - left);
  const ph = Math.max(10, bottom - top);
  const [x0, x1] = layout.xaxis?.range ?? dataRange(data, "x");
  const [y0, y1] = layout.yaxis?.range ?? dataRange(data, "y");
  const sx = (v) => left + ((v - x0) / (x1 - x0 || 1)) * pw;
  const sy = (v) => top + ph - ((v - y0) / (y1 - y0 || 1)) * ph;
  const parts = [];
  const bg = layout.plot_bgcolor || "#ffffff";
  parts.push(`<rect class="paper" x="0" y="0" width="${width}" height="${height}" fill="${esc(layout.paper_bgcolor || "#ffffff")}"/>`);
  parts.push(`<defs><clipPath id="${id}-clip"><rect x="${num(left)}" y="${num(top)}" width="${num(pw)}" height="${num(ph)}"/></clipPath></defs>`);
  parts.push(`<rect class="plot-area" x="${num(left)}" y="${num(top)}" width="${num(pw)}" height="${num(ph)}" fill="${esc(bg)}"/>`);

  // heatmap cells, clipped to the plot area; a cell the colour of the background is not drawn
  const cellsDrawn = [];
  const edges = []; // per heatmap trace: [x edges, y edges], for the tooltip
  for (const t of heat) {
    const lut = lookup(t.colorscale);
    const [zmin, zmax] = [t.zmin ?? 0, t.zmax ?? 1];
    const span = zmax - zmin || 1;
    const [xe, ye] = [cellEdges(t.x), cellEdges(t.y)];
    edges.push([xe, ye]);
    const [xa, xb] = [Math.min(x0, x1), Math.max(x0, x1)];
    const [ya, yb] = [Math.min(y0, y1), Math.max(y0, y1)];
    const rects = [];
    t.z.forEach((row, i) => {
      if (ye[i + 1] <= ya || ye[i] >= yb) return;
      const [ry0, ry1] = [sy(ye[i + 1]), sy(ye[i])];
      row.forEach((v, j) => {
        if (v === null || v === undefined || !Number.isFinite(v) || xe[j + 1] <= xa || xe[j] >= xb) return;
        const fill = lut[Math.max(0, Math.min(255, Math.round(((v - zmin) / span) * 255)))];
        if (fill === bg) return;
        const rx0 = sx(xe[j]);
        rects.push(`<rect class="cell" x="${num(rx0)}" y="${num(ry0)}" width="${num(sx(xe[j + 1]) - rx0)}" height="${num(ry1 - ry0)}" fill="${fill}"/>`);
      });
    });
    cellsDrawn.push(rects.length);
    parts.push(`<g class="heatmap" clip-path="url(#${id}-clip)" shape-rendering="crispEdges"${t.opacity !== undefined ? ` opacity="${t.opacity}"` : ""}>${rects.join("")}</g>`);
  }

  // lines and markers, in trace order, clipped too
  const markers = []; // for the tooltip: [px, py, r, trace, point]
  const shapes = [];
  data.forEach((t, k) => {
    if (t.type !== "scatter" || t.visible === false || t.visible === "legendonly") return;
    const mode = t.mode || "lines";
    if (mode.includes("lines")) {
      let d = "";
      let pen = false;
      (t.x || []).forEach((x, n) => {
        const y = t.y[n];
        if (x === null || y === null || x === undefined || y === undefined) {
          pen = false;
          return;
        }
        d += `${pen ? "L" : "M"}${num(sx(x))},${num(sy(y))}`;
        pen = true;
      });
      const line = t.line || {};
      const dash = dashArray(line.dash);
      if (d) {
        shapes.push(`<path class="trace line" data-trace="${k}" d="${d}" fill="none" stroke="${esc(line.color || "#1f77b4")}" ` +
          `stroke-width="${line.width ?? 2}"${dash ? ` stroke-dasharray="${dash}"` : ""}${t.opacity !== undefined ? ` opacity="${t.opacity}"` : ""}/>`);
      }
    }
    if (mode.includes("markers")) {
      const m = t.marker || {};
      if (m.opacity === 0) return;
      const group = [];
      (t.x || []).forEach((x, n) => {
        const y = t.y[n];
        if (x === null || y === null) return;
        const [px, py] = [sx(x), sy(y)];
        const size = arrayOr(m.size, n, 6);
        group.push(markerMarkup(arrayOr(m.symbol, n, "circle"), px, py, size, esc(arrayOr(m.color, n, "#1f77b4")), m.line));
        markers.push([px, py, size / 2, k, n]);
      });
      shapes.push(`<g class="trace markers" data-trace="${k}">${group.join("")}</g>`);
    }
  });
  parts.push(`<g class="traces-drawn" clip-path="url(#${id}-clip)">${shapes.join("")}</g>`);

  // axes: ticks outside the plot area, titles
  const text = (x, y, content, attrs = "") => `<text x="${num(x)}" y="${num(y)}"${attrs}>${esc(content)}</text>`;
  const axis = [];
  axis.push(`<rect x="${num(left)}" y="${num(top)}" width="${num(pw)}" height="${num(ph)}" fill="none" stroke="#c9ced6" stroke-width="1"/>`);
  for (const v of niceTicks(Math.min(x0, x1), Math.max(x0, x1), Math.max(2, Math.round(pw / 70)))) {
    const x = sx(v);
    axis.push(`<line x1="${num(x)}" y1="${num(bottom)}" x2="${num(x)}" y2="${num(bottom + 5)}" stroke="#6b7280"/>`);
    axis.push(text(x, bottom + 18, tickLabel(v), ' text-anchor="middle" class="xtick"'));
  }
  for (const v of niceTicks(Math.min(y0, y1), Math.max(y0, y1), Math.max(2, Math.round(ph / 50)))) {
    const y = sy(v);
    axis.push(`<line x1="${num(left - 5)}" y1="${num(y)}" x2="${num(left)}" y2="${num(y)}" stroke="#6b7280"/>`);
    axis.push(text(left - 8, y + 4, tickLabel(v), ' text-anchor="end" class="ytick"'));
  }
  const xTitle = layout.xaxis?.title?.text;
  const yTitle = layout.yaxis?.title?.text;
  if (xTitle) axis.push(text(left + pw / 2, bottom + 38, xTitle, ' text-anchor="middle" class="xtitle"'));
  if (yTitle) axis.push(`<text class="ytitle" text-anchor="middle" transform="translate(${num(left - 46)},${num(top + ph / 2)}) rotate(-90)">${esc(yTitle)}</text>`);
  parts.push(`<g class="axes" font-size="${font.size - 1}" fill="${esc(font.color)}">${axis.join("")}</g>`);

  // the colour bar: a gradient along the scale, ticked (its own tickvals / ticktext where given)
  if (scaleTrace) {
    const bar = scaleTrace.colorbar || {};
    const len = (bar.len ?? 0.9) * ph;
    const [bx, by] = [right + 14, top + (ph - len) / 2];
    const bw = bar.thickness ?? 12;
    const [zmin, zmax] = [scaleTrace.zmin ?? 0, scaleTrace.zmax ?? 1];
    const stops = scaleTrace.colorscale.map(([p, c]) => `<stop offset="${p}" stop-color="${esc(c)}"/>`).join("");
    const items = [`<defs><linearGradient id="${id}-bar" x1="0" y1="1" x2="0" y2="0">${stops}</linearGradient></defs>`,
      `<rect x="${num(bx)}" y="${num(by)}" width="${bw}" height="${num(len)}" fill="url(#${id}-bar)" stroke="#9ca3af" stroke-width="0.5"/>`];
    const ticks = bar.tickvals ? bar.tickvals.map((v, n) => [v, bar.ticktext?.[n] ?? tickLabel(v)]) :
      niceTicks(zmin, zmax, Math.max(3, Math.round(len / 45))).map((v) => [v, tickLabel(v)]);
    for (const [v, label] of ticks) {
      if (v < Math.min(zmin, zmax) - 1e-12 || v > Math.max(zmin, zmax) + 1e-12) continue;
      const y = by + len - ((v - zmin) / (zmax - zmin || 1)) * len;
      items.push(`<line x1="${num(bx + bw)}" y1="${num(y)}" x2="${num(bx + bw + 4)}" y2="${num(y)}" stroke="#6b7280"/>`);
      items.push(text(bx + bw + 6, y + 3.5, label, ' font-size="10"'));
    }
    if (bar.title?.text) items.push(text(bx + bw / 2, by - 6, bar.title.text, ' text-anchor="middle" font-size="11" class="colorbar-title"'));
    parts.push(`<g class="colorbar" fill="${esc(font.color)}">${items.join("")}</g>`);
  }

  // the title (plotly's markup: <br> lines, a <sup> line smaller)
  if (layout.title?.text) {
    const size = layout.title.font?.size ?? 14;
    let y = 20;
    const lines = titleLines(layout.title.text).map((line, n) => {
      const s = line.small ? Math.round(size * 0.72) : size;
      if (n > 0) y += s + 4;
      return text((layout.title.x ?? 0.02) * width, y, line.text, ` font-size="${s}"${n === 0 ? ' font-weight="600"' : ""}`);
    });
    parts.push(`<g class="title" fill="${esc(font.color)}">${lines.join("")}</g>`);
  }

  // the legend: horizontal, under the x axis title, entries a fraction of the width each
  const entries = legendEntries(data, layout);
  if (entries.length) {
    const lg = layout.legend || {};
    const entryWidth = lg.entrywidthmode === "fraction" ? (lg.entrywidth ?? 0.32) * width : lg.entrywidth ?? 150;
    const perRow = Math.max(1, Math.floor((width - 8) / entryWidth));
    const ly = bottom + 54;
    const items = entries.map((e, n) => {
      const [x, y] = [8 + (n % perRow) * entryWidth, ly + Math.floor(n / perRow) * LEGEND_ROW];
      const dash = dashArray(e.line.dash);
      return `<g class="traces" data-trace="${e.index}" data-group="${esc(e.group)}" opacity="${e.hidden ? 0.4 : 1}" style="cursor:pointer">` +
        `<rect x="${num(x - 2)}" y="${num(y - 9)}" width="${num(entryWidth - 4)}" height="16" fill="#ffffff" fill-opacity="0"/>` +
        `<line x1="${num(x)}" y1="${num(y)}" x2="${num(x + 22)}" y2="${num(y)}" stroke="${esc(e.line.color || "#1f77b4")}" stroke-width="${e.line.width ?? 2}"` +
        `${dash ? ` stroke-dasharray="${dash}"` : ""}/>` + text(x + 27, y + 3.5, e.name, ` font-size="${lg.font?.size ?? 10}"`) + "</g>";
    });
    parts.push(`<g class="legend" fill="${esc(font.color)}">${items.join("")}</g>`);
  }

  // annotations in paper coordinates (the illegal action's note)
  for (const a of layout.annotations || []) {
    if (a.xref !== "paper" || a.yref !== "paper") continue;
    parts.push(text(left + a.x * pw, top + (1 - a.y) * ph, a.text, ` text-anchor="middle" class="annotation" font-size="${a.font?.size ?? 12}"` +
      ` fill="${esc(a.font?.color ?? font.color)}"`));
  }

  const markup = `<svg class="svg-figure" xmlns="${NS}" width="${width}" height="${height}" viewBox="0 0 ${width} ${height}" ` +
    `font-family="${esc(font.family)}" font-size="${font.size}">${parts.join("")}</svg>`;
  return { markup, geometry: { left, top, pw, ph, x0, x1, y0, y1, markers, heat, edges, cellsDrawn } };
}

/** What the pointer at (px, py) hovers: a marker within reach, else a heatmap cell; lines of text, or null. */
function hoverText(figure, geometry, px, py) {
  const { left, top, pw, ph, x0, x1, y0, y1, markers, heat, edges } = geometry;
  if (px < left || px > left + pw || py < top || py > top + ph) return null;
  let best = null;
  for (const [mx, my, r, k, n] of markers) {
    const d = Math.hypot(px - mx, py - my);
    if (d <= r + 1 && (!best || d < best.d)) best = { d, k, n };
  }
  if (best) {
    const t = figure.data[best.k];
    if (!t.hovertemplate || t.hoverinfo === "skip") return null;
    return fillTemplate(t.hovertemplate, { x: t.x[best.n], y: t.y[best.n], customdata: t.customdata?.[best.n], text: t.text?.[best.n] });
  }
  const x = x0 + ((px - left) / pw) * (x1 - x0);
  const y = y0 + ((top + ph - py) / ph) * (y1 - y0);
  for (const [n, t] of heat.entries()) {
    const [xe, ye] = edges[n];
    const j = xe.findIndex((e, m) => m < xe.length - 1 && x >= Math.min(e, xe[m + 1]) && x < Math.max(e, xe[m + 1]));
    const i = ye.findIndex((e, m) => m < ye.length - 1 && y >= Math.min(e, ye[m + 1]) && y < Math.max(e, ye[m + 1]));
    if (i < 0 || j < 0 || !t.hovertemplate) continue;
    return fillTemplate(t.hovertemplate, { x: t.x[j], y: t.y[i], z: t.z[i]?.[j], text: t.text?.[i]?.[j], customdata: t.customdata?.[i]?.[j] });
  }
  return null;
}

const states = new WeakMap(); // element -> {figure, width, geometry, tooltip}

function paint(div) {
  const state = states.get(div);
  // the width the ResizeObserver last saw (reading clientWidth after another card's redraw would force a
  // layout per card); the element's own before the first observation
  const width = Math.max(200, Math.round(state.observed || div.clientWidth || 400));
  const { markup, geometry } = figureMarkup(state.figure, width, div.id || "figure");
  state.width = width;
  state.geometry = geometry;
  div.innerHTML = markup;
  div.append(state.tooltip);
  state.tooltip.hidden = true;
}

function attach(div) {
  const tooltip = document.createElement("div");
  tooltip.className = "svg-tooltip";
  tooltip.hidden = true;
  const state = { figure: null, width: 0, observed: 0, geometry: null, tooltip };
  states.set(div, state);
  div.dataset.renderer = "svg";
  div.style.position = "relative";
  div.addEventListener("mousemove", (e) => {
    const svg = div.querySelector("svg.svg-figure");
    if (!svg || !state.geometry) return;
    const box = svg.getBoundingClientRect();
    const [px, py] = [e.clientX - box.left, e.clientY - box.top];
    const lines = hoverText(state.figure, state.geometry, px, py);
    if (!lines) {
      tooltip.hidden = true;
      return;
    }
    tooltip.replaceChildren(...lines.map((l) => Object.assign(document.createElement("div"), { textContent: l })));
    tooltip.hidden = false;
    const flip = px > box.width * 0.6;
    tooltip.style.left = flip ? "" : `${px + 14}px`;
    tooltip.style.right = flip ? `${box.width - px + 14}px` : "";
    tooltip.style.top = `${Math.max(0, py - 10)}px`;
  });
  div.addEventListener("mouseleave", () => {
    tooltip.hidden = true;
  });
  // the legend: a click hides or shows its entry's traces, a double click shows only it; the card's own
  // click (choose this action) is not triggered by it
  const toggle = (e, only) => {
    const entry = e.target.closest?.("g.traces");
    if (!entry) return false;
    e.stopPropagation();
    const group = entry.dataset.group;
    const key = (t, k) => t.legendgroup ?? `#${k}`;
    const inLegend = new Set(legendEntries(state.figure.data, {}).map((x) => x.group));
    const data = state.figure.data.map((t, k) => {
      const g = key(t, k);
      if (t.type === "heatmap" || !inLegend.has(g)) return t;
      const mine = g === group;
      const hidden = only ? !mine : mine ? t.visible !== "legendonly" : t.visible === "legendonly";
      return { ...t, visible: hidden ? "legendonly" : true };
    });
    state.figure = { ...state.figure, data };
    div.data = data;
    paint(div);
    return true;
  };
  div.addEventListener("click", (e) => toggle(e, false));
  div.addEventListener("dblclick", (e) => toggle(e, true));
  new ResizeObserver((entries) => {
    const width = Math.round(entries[entries.length - 1].contentRect.width);
    if (!(width > 0)) return;
    state.observed = width;
    if (state.figure && width !== state.width) paint(div);
  }).observe(div);
  return state;
}

/** Draw `figure` ({data, layout}, plotly's format) into `div` as SVG; resolves once drawn. */
export function drawSvgFigure(div, figure) {
  const state = states.get(div) ?? attach(div);
  state.figure = figure;
  div.data = figure.data;
  div.layout = figure.layout;
  paint(div);
  return Promise.resolve(div);
}
