// "All objectives" (#allobjectives-plot): a scatter-plot matrix of every action's points over all objectives
// (the joint distribution the pair heatmaps slice), drawn, as the marginals are, from the settled decision
// once no /distribution request is on its way (a splom is not a cheap panel).
import { allObjectivesFigure } from "../plots/index.js";
import { exportName } from "../download.js";
import { $, drawn, plotButtons, quietFor, react } from "./dom.js";

const QUIET_MS = 150;

export function mountAllObjectives(store, actions) {
  const plot = $("allobjectives-plot");
  const card = $("allobjectives-card");
  const buttons = document.querySelector('.plot-buttons[data-for="allobjectives-plot"]');
  plotButtons(buttons, plot, { name: () => exportName(store.get(), "all-objectives"), scale: () => store.get("pngScale"),
    onError: (error) => actions.showError(error, "export") });

  let latest = 0;

  store.subscribe(["settledDecision"], ({ settledDecision: decision, agentInfo }, _changed, rev) => {
    if (!decision || decision.agent !== agentInfo?.id) return null;
    // two objectives are the heatmap itself: the card shows from three on
    const many = (decision.objective_names?.length ?? 0) >= 3;
    card.hidden = !many;
    if (!many) return drawn(plot, rev);
    latest = rev;
    return drawn(plot, rev, quietFor(actions, QUIET_MS).then(() => (latest === rev ? react(plot, allObjectivesFigure(decision)) : null)));
  });
}
