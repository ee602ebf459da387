// Training and loading (#train-panel, #load-panel) and the run's live learning curve (#curve-card).
import { learningCurveFigure } from "../plots/index.js";
import { $, drawn, plotButtons, react } from "./dom.js";

const SUGGESTED_UTILITY = { dst: "dst-debt:debt=20,deadline=19", toy: "product", "fruit-tree": "product" };

function parseObjectives(text) {
  const trimmed = text.trim();
  if (!trimmed) return null;
  return trimmed.split(",").map((x) => Number(x.trim()));
}

/** The POST /runs body the train form asks for (a spec with a range or alternatives is a family). */
function runBody() {
  const spec = $("train-utility").value.trim();
  const isFamily = /\.\.|\|/.test(spec);
  const env = $("train-env").value;
  return {
    env,
    objectives: env === "fruit-tree" ? parseObjectives($("train-objectives").value) : null,
    map: env === "dst" && $("train-map").value ? $("train-map").value : null,
    utility: isFamily || !spec ? null : spec,
    utilities: null,
    family: isFamily ? spec : null,
    algo: isFamily ? "distributed" : $("train-algo").value,
    steps: Number($("train-steps").value),
    seed: Number($("train-seed").value),
  };
}

export function mountRuns(store, actions) {
  const curve = $("curve-plot");

  store.subscribe(["run"], ({ run }, _changed, rev) => {
    if (!run) return null;
    const status = $("run-status");
    const going = run.status === "running" || run.status === "queued";
    status.textContent = run.cancelling && going ? `run ${run.id}: cancelling…`
      : `run ${run.id}: ${run.status}${going ? ` · ${run.stepsDone} / ${run.stepsTotal} steps` : ""}${run.error ? ` · ${run.error}` : ""}`;
    const progress = $("run-progress");
    progress.hidden = false;
    progress.max = run.stepsTotal;
    progress.value = run.stepsDone;
    $("train-cancel").disabled = !run.following;
    $("train-start").disabled = Boolean(run.following);
    $("curve-card").hidden = false;
    $("train-panel").dataset.rendered = String(rev);
  });

  // the curve: redrawn per evaluation, not per progress event
  store.subscribe(["runCurve"], ({ run, runCurve }, _changed, rev) => {
    if (!runCurve) return null;
    $("curve-card").hidden = false;
    return drawn(curve, rev, react(curve, learningCurveFigure(runCurve.evaluations, { stepsTotal: run?.stepsTotal ?? null })));
  });

  $("train-form").addEventListener("submit", (event) => {
    event.preventDefault();
    actions.startRun(runBody());
  });
  $("train-cancel").addEventListener("click", () => actions.cancelRun());
  $("train-env").addEventListener("change", (e) => {
    // Only DST has maps and only Fruit-Tree a choice of objectives; suggest a utility that fits.
    const env = e.target.value;
    $("train-map").disabled = env !== "dst";
    $("train-objectives").disabled = env !== "fruit-tree";
    $("train-utility").value = SUGGESTED_UTILITY[env];
  });
  $("train-objectives").disabled = $("train-env").value !== "fruit-tree";
  $("load-form").addEventListener("submit", (event) => {
    event.preventDefault();
    actions.loadCheckpoint($("load-path").value.trim());
  });
  plotButtons(document.querySelector('.plot-buttons[data-for="curve-plot"]'), curve, {
    name: () => `${store.get("agentInfo")?.id || "mocdqn"}-curve`, scale: () => store.get("pngScale"),
    onError: (error) => actions.showError(error, "export") });
}
