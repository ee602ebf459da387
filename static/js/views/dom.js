// Small DOM helpers the views share: element lookup, <option>s, drawing a plotly figure, the PNG/SVG
// buttons of a plot, and the ready signal every panel publishes.
/* global Plotly */
import { downloadPlot } from "../download.js";

export const $ = (id) => document.getElementById(id);

const PLOT_CONFIG = { displaylogo: false, responsive: true, modeBarButtonsToRemove: ["lasso2d", "select2d"] };

export function option(value, text, selected = false) {
  const o = document.createElement("option");
  o.value = value;
  o.textContent = text;
  o.selected = selected;
  return o;
}

/**
 * Draw a figure; resolves when plotly has drawn it. A figure sized for print (layout.width) is drawn to fit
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
  return Plotly.react(div, figure.data, layout, PLOT_CONFIG);
}

export function purge(target) {
  const div = typeof target === "string" ? $(target) : target;
  Plotly.purge(div);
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
