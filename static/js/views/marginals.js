// "Marginals" (#marginals-plot): every objective's marginal distribution, one bar series per action.
// Drawn from the latest answer's decision only (`settledDecision`), and only once the page has had no
// /distribution request on its way for QUIET_MS: a plotly chart is not one of the cheap panels (50-100 ms
// a drawing), and a dragged slider's answers keep coming (a drawing then would hold the next answer
// back). The marginals do not depend on the pair shown, so a new pair does not redraw them either.
import { marginalsFigure } from "../plots/index.js";
import { exportName } from "../download.js";
import { $, drawn, plotButtons, quietFor, react } from "./dom.js";

const QUIET_MS = 150;

export function mountMarginals(store, actions) {
  const plot = $("marginals-plot");
  const buttons = document.querySelector('.plot-buttons[data-for="marginals-plot"]');
  plotButtons(buttons, plot, { name: () => exportName(store.get(), "marginals"), scale: () => store.get("pngScale"),
    onError: (error) => actions.showError(error, "export") });

  let latest = 0;

  store.subscribe(["settledDecision"], ({ settledDecision: decision, agentInfo }, _changed, rev) => {
    if (!decision || decision.agent !== agentInfo?.id) return null;
    latest = rev;
    // QUIET_MS first, whatever: an answer that ends a request may be followed by the next input at once
    return drawn(plot, rev, quietFor(actions, QUIET_MS).then(() => (latest === rev ? react(plot, marginalsFigure(decision)) : null)));
  });
}
