// Saving files from the page: API attachments (CSV/JSON) and plotly figures (PNG at a scale, SVG).
/* global Plotly */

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
 * SVG keeps vectors, so axes, titles and colour bars stay sharp at any size.
 */
export function downloadPlot(graphDiv, format, { scale = 2, filename = "figure" } = {}) {
  const layout = graphDiv.layout || {};
  // A print size set by the page (data-export-width) wins over the on-screen size.
  const width = Number(graphDiv.dataset.exportWidth) || layout.width || graphDiv.clientWidth || 700;
  const height = Number(graphDiv.dataset.exportHeight) || layout.height || graphDiv.clientHeight || 450;
  return Plotly.downloadImage(graphDiv, { format, scale: format === "png" ? scale : 1, width, height, filename });
}

export const safeName = (text) => String(text).replace(/[^A-Za-z0-9._-]+/g, "-").replace(/^-+|-+$/g, "");
