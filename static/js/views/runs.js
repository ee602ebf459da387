// Training and loading (#train-panel, #load-panel) and the run's live learning curve (#curve-card).
// The form offers what GET /api/environments lists: no environment is named here.
import { learningCurveFigure } from "../plots/index.js";
import { exportName } from "../download.js";
import { $, drawn, option, plotButtons, react } from "./dom.js";

/** The chosen environment's controls: its maps (if any), its objectives (if a subset may be kept), a utility. */
function applyEnvironment(env, { suggest = true } = {}) {
  const maps = $("train-map");
  maps.replaceChildren(...(env?.maps || []).map((m) => option(m === env.default_map ? "" : m, m, m === env.default_map)));
  maps.disabled = !env?.maps?.length;
  const objectives = $("train-objectives");
  objectives.disabled = !env?.any_objectives;
  objectives.placeholder = env ? `e.g. ${env.default_objectives.join(",")} of ${env.objective_names.join(", ")}` : "";
  if (!env?.any_objectives) objectives.value = "";
  if (env && suggest) $("train-utility").value = env.default_utility;
}

function parseObjectives(text) {
  const trimmed = text.trim();
  if (!trimmed) return null;
  return trimmed.split(",").map((x) => Number(x.trim()));
}

/**
 * The POST /runs body the train form asks for (a spec with a range or alternatives is a family; with the
 * algorithm "conditioned", its ranges are what one conditioned agent learns over).
 */
function runBody() {
  const spec = $("train-utility").value.trim();
  const conditioned = $("train-algo").value === "conditioned";
  const isFamily = !conditioned && /\.\.|\|/.test(spec);
  const env = $("train-env").value;
  if (conditioned) {
    return {
      env,
      objectives: $("train-objectives").disabled ? null : parseObjectives($("train-objectives").value),
      map: !$("train-map").disabled && $("train-map").value ? $("train-map").value : null,
      condition: spec || null,
      algo: "conditioned",
      steps: Number($("train-steps").value),
      seed: Number($("train-seed").value),
    };
  }
  return {
    env,
    objectives: $("train-objectives").disabled ? null : parseObjectives($("train-objectives").value),
    map: !$("train-map").disabled && $("train-map").value ? $("train-map").value : null,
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

  store.subscribe(["environments"], ({ environments }) => {
    const select = $("train-env");
    const first = environments.find((e) => e.maps.length) || environments[0];  // one with maps: the paper's DST
    select.replaceChildren(...environments.map((e) => option(e.name, e.aliases.length ? `${e.name} (${e.aliases[0]})` : e.name,
      e === first)));
    applyEnvironment(first, { suggest: false });
    $("train-panel").dataset.environments = String(environments.length);
  });

  store.subscribe(["run"], ({ run }, _changed, rev) => {
    if (!run) return null;
    const status = $("run-status");
    const going = run.status === "running" || run.status === "queued";
    const resumable = Boolean(run.resumable && !run.following);
    status.textContent = run.cancelling && going ? `run ${run.id}: cancelling…`
      : `run ${run.id}: ${run.status}${going ? ` · ${run.stepsDone} / ${run.stepsTotal} steps` : ""}${run.error ? ` · ${run.error}` : ""}`
        + (resumable ? ` · resumable from step ${run.resumeStep} of ${run.stepsTotal}` : "");
    const progress = $("run-progress");
    progress.hidden = false;
    progress.max = run.stepsTotal;
    progress.value = run.stepsDone;
    $("train-cancel").disabled = !run.following;
    $("train-resume").hidden = !resumable;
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
  $("train-resume").addEventListener("click", () => actions.resumeRun());
  $("train-env").addEventListener("change", (e) => {
    applyEnvironment(store.get("environments").find((env) => env.name === e.target.value));
  });
  $("load-form").addEventListener("submit", (event) => {
    event.preventDefault();
    actions.loadCheckpoint($("load-path").value.trim());
  });
  plotButtons(document.querySelector('.plot-buttons[data-for="curve-plot"]'), curve, {
    name: () => exportName(store.get(), `curve-run-${store.get("run")?.id ?? "none"}`), scale: () => store.get("pngScale"),
    onError: (error) => actions.showError(error, "export") });
}
