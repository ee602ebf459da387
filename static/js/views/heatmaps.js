// "Joint return distribution per action" (#heatmaps): one heatmap card per action on one colour scale,
// where the mass is or over the full support, linear or log, the utility's level sets and the true
// distribution as toggled; click a card (or Enter / Space on it) to choose its action.
import { fmt, heatmapFigure, massFloor, massScale, sharedLevels, shownBox } from "../plots/index.js";
import { $, plotButtons, drawn, startPlotly } from "./dom.js";
import { drawSvgFigure } from "./svgfigure.js";
import { exportName } from "../download.js";

export function mountHeatmaps(store, actions) {
  const container = $("heatmaps");

  function filename(a) {
    const s = store.get();
    const { dist } = s;
    return exportName(s, `heatmap-${dist.action_names[a]}-${dist.objective_names[dist.pair[0]]}-${dist.objective_names[dist.pair[1]]}`);
  }

  function cards(n) {
    if (container.children.length === n) return;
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
      card.tabIndex = 0;
      card.setAttribute("role", "button");
      card.addEventListener("click", () => actions.chooseAction(a));
      card.addEventListener("keydown", (e) => {
        if (e.target !== card || (e.key !== "Enter" && e.key !== " ")) return;
        e.preventDefault(); // Space would scroll the page
        actions.chooseAction(a);
      });
      container.append(card);
    }
  }

  store.subscribe(["dist", "contours", "truth", "heatmap"], ({ dist, agentInfo, contours, truth, heatmap, action }, _changed, rev) => {
    if (!dist || dist.agent !== agentInfo?.id || dist.error) return null;
    const scale = massScale(dist.actions, { log: Boolean(heatmap?.log) });
    const box = shownBox(dist, { scale, full: Boolean(heatmap?.full), truth: Boolean(truth) });
    cards(dist.actions.length);
    dist.actions.forEach((a, k) => {
      const card = container.children[k];
      card.classList.toggle("greedy", k === dist.greedy_action);
      card.classList.toggle("illegal", a.legal === false);
      card.classList.toggle("chosen", k === action);
      card.setAttribute("aria-label", `choose ${a.name}${a.legal === false ? " (illegal)" : ""}: E[u] = ${fmt(a.expected_utility)}` +
        (k === dist.greedy_action ? ", the greedy action" : ""));
      card.setAttribute("aria-pressed", String(k === action));
    });
    // drawn by the page's own SVG renderer (views/svgfigure.js), all cards in one task of a few ms: no
    // wait for plotly.js, and a dragged slider's every answer can be drawn
    const draw = () => {
      // one set of levels for every card (as heatmapFigure would find per card), computed once
      const levels = contours !== false ? sharedLevels(dist, box, massFloor(dist, scale)) : null;
      for (let k = 0; k < dist.actions.length; k++) {
        drawSvgFigure(container.children[k].querySelector(".heatmap-plot"),
          heatmapFigure(dist, k, { scale, box, levels, contours: contours !== false, truth: Boolean(truth) }));
      }
    };
    draw();
    // the rest of the page's plots need plotly.js: run it once these are on screen
    requestAnimationFrame(() => setTimeout(startPlotly, 0));
    return drawn(container, rev);
  });

  store.subscribe(["action"], ({ action }) => {
    for (const card of container.children) {
      card.classList.toggle("chosen", Number(card.dataset.action) === action);
      card.setAttribute("aria-pressed", String(Number(card.dataset.action) === action));
    }
  });

  // the card's toggles: how the heatmaps are drawn (as the link says from the start)
  const showToggles = ({ contours, truth, heatmap }) => {
    $("utility-contours").checked = contours !== false;
    $("truth").checked = Boolean(truth);
    $("heatmap-full").checked = Boolean(heatmap?.full);
    $("heatmap-log").checked = Boolean(heatmap?.log);
  };
  showToggles(store.get());
  store.subscribe(["contours", "truth", "heatmap"], showToggles);
  for (const [id, key] of [["utility-contours", "contours"], ["truth", "truth"]]) {
    $(id).addEventListener("change", () => actions.setToggle(key, $(id).checked));
  }
  for (const [id, flag] of [["heatmap-full", "full"], ["heatmap-log", "log"]]) {
    $(id).addEventListener("change", () => actions.setToggle("heatmap", { ...store.get("heatmap"), [flag]: $(id).checked }));
  }
}
