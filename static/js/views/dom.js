// Small DOM helpers the views share: element lookup, <option>s, drawing a plotly figure, the PNG/SVG
// buttons of a plot, and the ready signal every panel publishes.
/* global Plotly */
import { downloadPlot } from "../download.js";

export const $ = (id) => document.getElementById(id);

const PLOT_CONFIG = { displaylogo: false, responsive: true, modeBarButtonsToRemove: ["lasso2d", "select2d"] };

const PLOTLY_SRC = "/vendor/plotly.min.js";
/** How long after the page's modules start plotly.js is run anyway, when no heatmap card has been drawn (ms). */
const PLOTLY_FALLBACK_MS = 2500;
let runPlotly = null;

/**
 * Resolves once plotly.js has loaded. index.html only preloads it (fetched, not run): running its 4.8 MB
 * takes 1 to 2 s of the main thread, which would hold back the first heatmaps (drawn without plotly, as
 * SVG). startPlotly() runs it: the heatmap view calls it once its cards are drawn, and it runs anyway
 * PLOTLY_FALLBACK_MS after start. Rejects when the script failed to load.
 */
export const plotlyReady = new Promise((resolve, reject) => {
  if (typeof Plotly !== "undefined") {
    resolve();
    return;
  }
  runPlotly = () => {
    runPlotly = null;
    const script = document.createElement("script");
    script.id = "plotly-js";
    script.src = PLOTLY_SRC;
    script.addEventListener("load", () => (typeof Plotly !== "undefined" ? resolve() : reject(new Error("plotly.js did not define Plotly"))));
    script.addEventListener("error", () => reject(new Error(`plotly.js did not load from ${PLOTLY_SRC}`)));
    document.head.append(script);
  };
  setTimeout(() => runPlotly?.(), PLOTLY_FALLBACK_MS);
});

/** Run plotly.js now (once; the first heatmaps are drawn, or a plot is asked for that cannot wait). */
export function startPlotly() {
  runPlotly?.();
}

export function option(value, text, selected = false) {
  const o = document.createElement("option");
  o.value = value;
  o.textContent = text;
  o.selected = selected;
  return o;
}

/**
 * Draw a figure (once plotly.js is loaded); resolves when plotly has drawn it. A figure sized for print (layout.width) is drawn to fit
 * its card on screen; the print size is kept on the element for the PNG/SVG export.
 */
export function react(target, figure) {
  const div = typeof target === "string" ? $(target) : target;
  const layout = { ...figure.layout };
  if (layout.width) {
    div.dataset.exportWidth = String(layout.width);
    div.dataset.exportHeight = String(layout.height);
    delete layout.width;
  }
  if (typeof Plotly === "undefined") return plotlyReady.then(() => Plotly.react(div, figure.data, layout, PLOT_CONFIG));
  return Plotly.react(div, figure.data, layout, PLOT_CONFIG);
}

export function purge(target) {
  const div = typeof target === "string" ? $(target) : target;
  if (typeof Plotly !== "undefined") Plotly.purge(div);
}

/**
 * The ready signal of a panel: while a drawing started at store revision `rev` is under way the element
 * carries data-pending="<rev>"; once it (and no newer one) is done, data-rendered="<rev>". Tests and
 * scripts wait on these rather than on time. Returns a promise for the store's idle().
 */
export function drawn(element, rev, work = null) {
  const mark = String(rev);
  element.dataset.pending = mark;
  const finish = () => {
    if (element.dataset.pending !== mark) return; // a newer drawing owns the signal
    delete element.dataset.pending;
    element.dataset.rendered = mark;
  };
  if (!work) {
    finish();
    return null;
  }
  return Promise.allSettled([].concat(work)).then((results) => {
    finish();
    const failed = results.find((r) => r.status === "rejected");
    if (failed) throw failed.reason;
  });
}

/**
 * Resolves once no /distribution request has been on its way or due for `ms` on end (looked at every 25 ms;
 * the requests end on their own, so this never waits on the store's idle(), which waits on the panels): the
 * plotly panels drawn from the settled decision (marginals, all objectives) wait on it.
 */
export function quietFor(actions, ms) {
  return new Promise((resolve) => {
    let since = performance.now();
    const tick = () => {
      if (actions.asking()) since = performance.now();
      if (performance.now() - since >= ms) resolve();
      else setTimeout(tick, 25);
    };
    setTimeout(tick, 25);
  });
}

/** PNG/SVG buttons for a plot; name() gives the file name (download.js exportName), scale() the PNG scale; onError(error). */
export function plotButtons(container, plotDiv, { name, scale, onError }) {
  container.replaceChildren();
  for (const format of ["png", "svg"]) {
    const b = document.createElement("button");
    b.type = "button";
    b.textContent = format.toUpperCase();
    b.dataset.export = format;
    b.title = `save this plot as ${format.toUpperCase()}`;
    b.addEventListener("click", (e) => {
      e.stopPropagation();
      const target = typeof plotDiv === "string" ? $(plotDiv) : plotDiv;
      downloadPlot(target, format, { scale: scale(), filename: name() }).catch(onError);
    });
    container.append(b);
  }
}
