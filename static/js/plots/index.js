// Every figure builder in one namespace (pure: data in, plotly {data, layout} or text out; no DOM, no fetch).
export * from "./common.js";
export * from "./heatmaps.js";
export * from "./composite.js";
export * from "./marginals.js";
export * from "./sweep.js";
export * from "./policy.js";
export * from "./timeline.js";
export * from "./view3d.js";
export * from "./runs.js";
export * from "./allobjectives.js";
