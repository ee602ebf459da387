// "Figure 2 composite" (#composite-plot): every action's heatmap in one print-sized figure, and the
// "Figure 2 PNG/SVG" buttons of the export panel that save it.
import { compositeFigure, sharedBox } from "../plots/index.js";
import { downloadPlot, safeName } from "../download.js";
import { $, drawn, react } from "./dom.js";

export function mountComposite(store, actions) {
  const plot = $("composite-plot");

  store.subscribe(["dist", "compareDist", "compare"], (s, _changed, rev) => {
    const { dist, compareDist, agentInfo } = s;
    if (!dist || dist.agent !== agentInfo?.id) return null;
    const label = s.stateById.get(s.state)?.label || s.state;
    const title = `${agentInfo.id} · state ${label} · t = ${dist.t ?? s.t}<br><sup>${dist.utility_spec ?? ""}</sup>`;
    const maxColumns = s.compare && compareDist ? 2 : 4; // half the width when compared
    return drawn(plot, rev, react(plot, compositeFigure(dist, { box: sharedBox(dist, compareDist), title, maxColumns })));
  });

  const save = (format) => {
    const { dist, agentInfo, state, pngScale } = store.get();
    if (!dist) return;
    downloadPlot(plot, format, { scale: pngScale, filename: safeName(`${agentInfo.id}-${state}-figure2`) })
      .catch((error) => actions.showError(error, "export"));
  };
  $("composite-png").addEventListener("click", () => save("png"));
  $("composite-svg").addEventListener("click", () => save("svg"));
}
