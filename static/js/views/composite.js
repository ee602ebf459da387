// "Figure 2 composite" (#composite-plot): every action's heatmap in one print-sized figure, drawn as the
// heatmap cards are (where the mass is or the full support, linear or log, the utility's level sets), and
// the "Figure 2 PNG/SVG" buttons of the export panel that save it.
import { compositeFigure, massScale, sharedBox } from "../plots/index.js";
import { downloadPlot, exportName } from "../download.js";
import { $, drawn, react } from "./dom.js";

export function mountComposite(store, actions) {
  const plot = $("composite-plot");

  let latest = 0;
  store.subscribe(["dist", "compareDist", "compare", "contours", "heatmap"], (s, _changed, rev) => {
    const { dist, compareDist, agentInfo, heatmap } = s;
    if (!dist || dist.agent !== agentInfo?.id) return null;
    latest = rev;
    const label = s.stateById.get(s.state)?.label || s.state;
    const title = `${agentInfo.id} · state ${label} · t = ${dist.t ?? s.t}<br><sup>${dist.utility_spec ?? ""}</sup>`;
    const maxColumns = s.compare && compareDist ? 2 : 4; // half the width when compared
    const log = Boolean(heatmap?.log);
    const scale = massScale(dist.actions, { log });
    const box = sharedBox(dist, compareDist, { scale, full: Boolean(heatmap?.full) });
    // in a task of its own, not in the one that draws the other panels
    const draw = new Promise((resolve) => setTimeout(resolve, 0)).then(() => (latest !== rev ? null
      : react(plot, compositeFigure(dist, { box, title, maxColumns, log, contours: s.contours !== false }))));
    return drawn(plot, rev, draw);
  });

  const save = (format) => {
    const s = store.get();
    if (!s.dist) return;
    downloadPlot(plot, format, { scale: s.pngScale, filename: exportName(s, "figure2") })
      .catch((error) => actions.showError(error, "export"));
  };
  $("composite-png").addEventListener("click", () => save("png"));
  $("composite-svg").addEventListener("click", () => save("svg"));
}
