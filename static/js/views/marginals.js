// "Marginals" (#marginals-plot): every objective's marginal distribution, one bar series per action.
// Drawn from the latest answer's decision only (`settledDecision`): during a drag `decision` follows every
// answer, and a plotly chart is not one of the cheap panels (50-100 ms a drawing). The marginals do not
// depend on the pair shown, so a new pair does not redraw them either.
import { marginalsFigure } from "../plots/index.js";
import { exportName } from "../download.js";
import { $, drawn, plotButtons, react } from "./dom.js";

export function mountMarginals(store, actions) {
  const plot = $("marginals-plot");
  const buttons = document.querySelector('.plot-buttons[data-for="marginals-plot"]');
  plotButtons(buttons, plot, { name: () => exportName(store.get(), "marginals"), scale: () => store.get("pngScale"),
    onError: (error) => actions.showError(error, "export") });

  store.subscribe(["settledDecision"], ({ settledDecision: decision, agentInfo }, _changed, rev) => {
    if (!decision || decision.agent !== agentInfo?.id) return null;
    return drawn(plot, rev, react(plot, marginalsFigure(decision)));
  });
}
