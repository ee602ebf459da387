// "Marginals" (#marginals-plot): every objective's marginal distribution, one bar series per action.
import { marginalsFigure } from "../plots/index.js";
import { exportName } from "../download.js";
import { $, drawn, plotButtons, react } from "./dom.js";

export function mountMarginals(store, actions) {
  const plot = $("marginals-plot");
  const buttons = document.querySelector('.plot-buttons[data-for="marginals-plot"]');
  plotButtons(buttons, plot, { name: () => exportName(store.get(), "marginals"), scale: () => store.get("pngScale"),
    onError: (error) => actions.showError(error, "export") });

  store.subscribe(["decision"], ({ decision: dist, agentInfo }, _changed, rev) => {
    if (!dist || dist.agent !== agentInfo?.id) return null;
    return drawn(plot, rev, react(plot, marginalsFigure(dist)));
  });
}
