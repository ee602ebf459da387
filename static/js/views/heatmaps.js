// "Joint return distribution per action" (#heatmaps): one heatmap card per action on one colour scale,
// the utility's contours and the true distribution as toggled; click a card to choose its action.
import { heatmapFigure, jointMax, massBox, withTruth } from "../plots/index.js";
import { $, plotButtons, purge, react, drawn } from "./dom.js";

export function mountHeatmaps(store, actions) {
  const container = $("heatmaps");

  function filename(a) {
    const { agentInfo, state, dist } = store.get();
    return `${agentInfo.id}-${state}-${dist.action_names[a]}-${dist.objective_names[dist.pair[0]]}-${dist.objective_names[dist.pair[1]]}`;
  }

  function cards(n) {
    if (container.children.length === n) return;
    for (const old of container.querySelectorAll(".js-plotly-plot")) purge(old);
    container.replaceChildren();
    container.style.gridTemplateColumns = `repeat(${n === 4 ? 2 : Math.min(n, 3)}, minmax(0, 1fr))`;
    for (let a = 0; a < n; a++) {
      const card = document.createElement("div");
      card.className = "heatmap-card";
      card.dataset.action = String(a);
      const plot = document.createElement("div");
      plot.className = "plot heatmap-plot";
      plot.id = `heatmap-${a}`;
      const buttons = document.createElement("span");
      buttons.className = "plot-buttons";
      plotButtons(buttons, plot, { name: () => filename(a), scale: () => store.get("pngScale"),
        onError: (error) => actions.showError(error, "export") });
      card.append(plot, buttons);
      card.addEventListener("click", () => actions.chooseAction(a));
      container.append(card);
    }
  }

  store.subscribe(["dist", "contours", "truth"], ({ dist, agentInfo, contours, truth, action }, _changed, rev) => {
    if (!dist || dist.agent !== agentInfo?.id || dist.error) return null;
    const zmax = jointMax(dist.actions);
    const box = truth ? withTruth(massBox(dist.actions), dist) : massBox(dist.actions);
    cards(dist.actions.length);
    const draws = dist.actions.map((a, k) => {
      const card = container.children[k];
      card.classList.toggle("greedy", k === dist.greedy_action);
      card.classList.toggle("illegal", a.legal === false);
      card.classList.toggle("chosen", k === action);
      return react(card.querySelector(".heatmap-plot"), heatmapFigure(dist, k, { zmax, box, contours: contours !== false, truth: Boolean(truth) }));
    });
    return drawn(container, rev, draws);
  });

  store.subscribe(["action"], ({ action }) => {
    for (const card of container.children) card.classList.toggle("chosen", Number(card.dataset.action) === action);
  });

  // the card's toggles: how the heatmaps are drawn (as the link says from the start)
  const showToggles = ({ contours, truth }) => {
    $("utility-contours").checked = contours !== false;
    $("truth").checked = Boolean(truth);
  };
  showToggles(store.get());
  store.subscribe(["contours", "truth"], showToggles);
  for (const [id, key] of [["utility-contours", "contours"], ["truth", "truth"]]) {
    $(id).addEventListener("change", () => actions.setToggle(key, $(id).checked));
  }
}
