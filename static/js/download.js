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

// Presentation properties an exported SVG needs inline: the page styles its SVG by class, which a
// stand-alone file does not carry.
const SVG_STYLE_PROPS = ["fill", "fill-opacity", "stroke", "stroke-width", "stroke-dasharray", "stroke-opacity", "opacity",
  "font-family", "font-size", "font-weight", "text-anchor", "dominant-baseline", "display", "visibility"];

/** A stand-alone copy of an on-page SVG element: computed styles inlined, size fixed, white background. */
export function standaloneSvg(svg) {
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
  copy.setAttribute("xmlns", "http://www.w3.org/2000/svg");
  copy.setAttribute("width", String(Math.round(box.width)));
  copy.setAttribute("height", String(Math.round(box.height)));
  const view = (svg.getAttribute("viewBox") || `0 0 ${box.width} ${box.height}`).split(/\s+/).map(Number);
  const background = document.createElementNS("http://www.w3.org/2000/svg", "rect");
  for (const [k, v] of Object.entries({ x: view[0], y: view[1], width: view[2], height: view[3], fill: "#ffffff" })) background.setAttribute(k, String(v));
  copy.insertBefore(background, copy.firstChild);
  return { text: new XMLSerializer().serializeToString(copy), width: box.width, height: box.height };
}

/** Save an on-page SVG element (say the environment view) as SVG, or as PNG at `scale` times its size. */
export async function downloadSvg(svg, format, { scale = 2, filename = "figure" } = {}) {
  const { text, width, height } = standaloneSvg(svg);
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
