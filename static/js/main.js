// Wiring: holds the view, calls api.js, hands responses to plots.js / envview.js, and keeps the URL in step.
/* global Plotly */
import * as api from "./api.js";
import * as plots from "./plots.js";
import { EnvView, pathFromSteps, stateKey, successor } from "./envview.js";
import { UtilityForm, sliderRange } from "./utilform.js";
import { normaliseUtility, parseCompact, toCompact, viewFromQuery, writeViewToUrl } from "./state.js";
import { downloadBlob, downloadPlot, downloadSvg, safeName } from "./download.js";

const $ = (id) => document.getElementById(id);
const DEBOUNCE_MS = 150;
const PLOT_CONFIG = { displaylogo: false, responsive: true, modeBarButtonsToRemove: ["lasso2d", "select2d"] };

const app = {
  config: null,
  utilities: [],
  agents: [],
  agent: null,
  states: null, // GET /states response
  stateById: new Map(),
  view: viewFromQuery(window.location.search),
  dist: null,
  compareDist: null,
  timeline: null,
  webgl: false,
  seq: 0,
  timer: null,
  run: null, // {id, evaluations, close}
  sweep: null, // {sweep (POST /sweep response), key (sweepKey when it ran), param}
  policy: null, // {key ([agent, utility, learner]), map (POST /policy response, null while in flight)}
};

// ---------------------------------------------------------------- messages

/** Show a message; one with the same `key` (say "distribution") is replaced rather than stacked. */
function showMessage(text, kind = "error", key = null) {
  const box = $("messages");
  for (const existing of [...box.children]) {
    if (existing.dataset.text === text) return;
    if (key && existing.dataset.key === key) existing.remove();
  }
  const div = document.createElement("div");
  div.className = `message ${kind}`;
  div.dataset.text = text;
  if (key) div.dataset.key = key;
  const span = document.createElement("span");
  span.textContent = text;
  const close = document.createElement("button");
  close.type = "button";
  close.textContent = "×";
  close.setAttribute("aria-label", "dismiss");
  close.addEventListener("click", () => div.remove());
  div.append(span, close);
  box.append(div);
  if (kind === "info") setTimeout(() => div.remove(), 6000);
}

function showError(error, context = "", key = null) {
  const detail = error instanceof api.ApiError ? error.detail : error?.message || String(error);
  showMessage(context ? `${context}: ${detail}` : detail, "error", key);
}

function clearMessage(key) {
  for (const node of [...$("messages").children]) if (node.dataset.key === key) node.remove();
}

// ---------------------------------------------------------------- helpers

function option(value, text, selected = false) {
  const o = document.createElement("option");
  o.value = value;
  o.textContent = text;
  o.selected = selected;
  return o;
}

const utilityText = (u) => (u === null || u === undefined ? "–" : typeof u === "string" ? u : toCompact(u));

function hasWebGL() {
  try {
    const canvas = document.createElement("canvas");
    return Boolean(canvas.getContext("webgl2") || canvas.getContext("webgl"));
  } catch {
    return false;
  }
}

function currentState() {
  return app.stateById.get(app.view.state) || null;
}

function distributionBody(learner = app.view.learner) {
  const state = currentState();
  return {
    state: state.state,
    accrued: app.view.accrued,
    t: app.view.t ?? 0,
    utility: app.view.utility,
    learner: learner ?? null,
    objectives: app.view.pair,
    include_probs: app.use3d !== "viser" && app.agent.objectives.length >= 3,
  };
}

/**
 * Draw a figure. A figure sized for print (layout.width) is drawn to fit its card on screen; the print size
 * is kept on the element for the PNG/SVG export.
 */
function react(target, figure) {
  const div = typeof target === "string" ? $(target) : target;
  const layout = { ...figure.layout };
  if (layout.width) {
    div.dataset.exportWidth = String(layout.width);
    div.dataset.exportHeight = String(layout.height);
    delete layout.width;
  }
  return Plotly.react(div, figure.data, layout, PLOT_CONFIG);
}

function pngScale() {
  return Number($("png-scale").value) || 2;
}

function plotButtons(container, plotDiv, name) {
  container.replaceChildren();
  for (const format of ["png", "svg"]) {
    const b = document.createElement("button");
    b.type = "button";
    b.textContent = format.toUpperCase();
    b.dataset.export = format;
    b.title = `save this plot as ${format.toUpperCase()}`;
    b.addEventListener("click", (e) => {
      e.stopPropagation();
      const target = typeof plotDiv === "string" ? $(plotDiv) : plotDiv;
      downloadPlot(target, format, { scale: pngScale(), filename: safeName(name()) }).catch((err) => showError(err, "export"));
    });
    container.append(b);
  }
}

// ---------------------------------------------------------------- agent, state, utility

function renderAgentSelect() {
  const select = $("agent-select");
  select.replaceChildren(...app.agents.map((a) => option(a.id, `${a.title || a.id}`, app.agent && a.id === app.agent.id)));
}

function renderLearnerSelect() {
  const select = $("learner-select");
  const learners = app.agent.learners || [];
  select.replaceChildren(option("", "auto (trained, nearest, or re-scalarised)", app.view.learner === null));
  for (const l of learners) select.append(option(String(l.index), `#${l.index}  ${l.spec || utilityText(l.utility)}`, app.view.learner === l.index));
  select.disabled = learners.length <= 1 && app.view.learner === null;
}

function renderAgentInfo() {
  const a = app.agent;
  const learners = a.learners?.length || 1;
  $("agent-info").textContent =
    `${a.env}${a.map ? ` (${a.map})` : ""} · objectives ${a.objectives.join(", ")} · ${a.algorithm}` +
    ` · ${learners} learner${learners > 1 ? "s" : ""} · ${a.steps ?? "?"} steps · ${a.source}`;
}

function renderPairSelects() {
  const names = app.agent.objectives;
  const [i, j] = app.view.pair;
  $("pair-i").replaceChildren(...names.map((n, k) => option(String(k), n, k === i)));
  $("pair-j").replaceChildren(...names.map((n, k) => option(String(k), n, k === j)));
  $("pair-i").disabled = $("pair-j").disabled = names.length <= 2;
}

function renderCompareSelect() {
  const select = $("compare-select");
  select.replaceChildren(option("", "nothing"));
  for (const other of app.agents) {
    if (other.env !== app.agent.env || other.objectives.length !== app.agent.objectives.length || (other.map || "") !== (app.agent.map || "")) continue;
    const learners = other.learners?.length ? other.learners : [{ index: null }];
    for (const l of learners) {
      const value = `${other.id}:${l.index ?? ""}`;
      const label = l.index === null || learners.length === 1 ? other.id : `${other.id} · #${l.index} ${l.spec || utilityText(l.utility)}`;
      const chosen = app.view.compare && app.view.compare.agent === other.id && (app.view.compare.learner ?? "") === (l.index ?? "");
      select.append(option(value, label, chosen));
    }
  }
}

function renderConditioning() {
  const state = currentState();
  $("state-label").textContent = state ? `${state.label || state.id}${state.terminal ? " (terminal)" : ""}` : "–";
  const box = $("accrued-inputs");
  box.replaceChildren();
  app.agent.objectives.forEach((name, k) => {
    const label = document.createElement("label");
    label.className = "field";
    const span = document.createElement("span");
    span.className = "field-label";
    span.textContent = `accrued ${name}`;
    const input = document.createElement("input");
    input.type = "number";
    input.step = "any";
    input.id = `accrued-${k}`;
    input.value = app.view.accrued?.[k] ?? 0;
    input.setAttribute("aria-label", `accrued ${name}`);
    input.addEventListener("input", () => {
      if (!Number.isFinite(Number(input.value)) || input.value === "") return;
      const accrued = (app.view.accrued || app.agent.objectives.map(() => 0)).slice();
      accrued[k] = Number(input.value);
      app.view.accrued = accrued;
      scheduleRefresh();
    });
    label.append(span, input);
    box.append(label);
  });
  $("t-input").value = app.view.t ?? 0;
}

function utilityPresets() {
  const presets = {};
  const add = (u) => {
    if (u && typeof u === "object" && !(u.name in presets)) presets[u.name] = u.params || {};
  };
  add(app.agent.utility);
  for (const l of app.agent.learners || []) add(l.utility);
  return presets;
}

function renderUtility() {
  const u = app.view.utility || app.agent.utility;
  app.utilityForm.render(u, app.agent.objectives, utilityPresets(), app.agent.support);
  $("utility-spec").value = toCompact(u);
  renderSweepControls();
}

// ---------------------------------------------------------------- policy map

/** With "policy map" on: the greedy action at every listed state against the oracle (POST /policy),
 * fetched again only when the agent, utility or learner changed. */
async function refreshPolicy() {
  if (!$("policy-map").checked || !app.agent) {
    app.policy = null;
    app.envView.setPolicy(null);
    $("policy-csv").disabled = true;
    const summary = $("policy-summary");
    summary.textContent = summary.dataset.hint ??= summary.textContent;
    delete summary.dataset.optimal;
    return;
  }
  $("policy-summary").dataset.hint ??= $("policy-summary").textContent;
  const body = { utility: app.view.utility, learner: app.view.learner ?? null };
  const key = JSON.stringify([app.agent.id, body]);
  if (app.policy?.key === key) {
    if (app.policy.map) app.envView.setPolicy(app.policy.map.states, app.policy.map.action_names);
    return;   // drawn, or on its way
  }
  app.policy = { key, map: null };
  let map;
  try {
    map = await api.postPolicy(app.agent.id, body);
  } catch (error) {
    if (app.policy?.key === key) app.policy = null;   // asked again on the next refresh
    showError(error, "policy map", "policy");
    return;
  }
  if (app.policy?.key !== key) return;   // the view moved on meanwhile
  clearMessage("policy");
  app.policy.map = map;
  app.envView.setPolicy(map.states, map.action_names);
  $("policy-csv").disabled = false;
  const { states, optimal, worst_regret: worst, worst_state: where } = map.summary;
  const { median_critic_tv: medianTv, worst_critic_tv: worstTv, worst_critic_state: worstTvAt } = map.summary;
  const summary = $("policy-summary");
  summary.dataset.optimal = String(optimal);
  summary.dataset.states = String(states);
  summary.textContent = `Greedy action optimal at ${optimal} of ${states} states (each with its listed accrued return and time)` +
    (where ? `; the largest regret, ${plots.fmt(worst)}, at ${where}` : "") +
    (medianTv === null || medianTv === undefined ? "." : `. The critic's error on the greedy action (total variation to the true ` +
      `distribution): median ${plots.fmt(medianTv, 2)}, largest ${plots.fmt(worstTv, 2)} at ${worstTvAt}.`);
}

function exportPolicyCsv() {
  const map = app.policy?.map;
  if (!map) return;
  const name = safeName(`${app.agent.id}-policy-${map.utility_spec}`);
  downloadBlob(new Blob([plots.policyCsv(map)], { type: "text/csv" }), `${name}.csv`);
}

// ---------------------------------------------------------------- parameter sweep

/** The scalar parameters of the shown utility, with the range a sweep over each starts from. */
function sweepParams() {
  const u = app.view.utility || app.agent.utility;
  const schema = app.utilities.find((x) => x.name === u.name)?.params || [];
  const rows = schema.filter((row) => row.kind === "scalar").map((row) => {
    const value = u.params?.[row.name] ?? row.default ?? 0;
    return { name: row.name, value, span: sliderRange(row, value, app.agent.support) };
  });
  if (u.name === "expr") {
    for (const [name, value] of Object.entries(u.params || {})) {
      if (name !== "expr" && typeof value === "number") rows.push({ name, value, span: sliderRange(null, value, null) });
    }
  }
  return rows;
}

function renderSweepControls() {
  const rows = sweepParams();
  const select = $("sweep-param");
  const previous = select.value;
  select.replaceChildren(...rows.map((row) => option(row.name, row.name, row.name === previous)));
  const select2 = $("sweep-param2");
  const previous2 = select2.value;
  select2.replaceChildren(option("", "none"), ...rows.filter((row) => row.name !== select.value)
    .map((row) => option(row.name, row.name, row.name === previous2)));
  $("sweep-form").classList.toggle("map", Boolean(select2.value));
  $("sweep-run").disabled = rows.length === 0;
  if (!rows.length) $("sweep-summary").textContent = "This utility has no scalar parameter to sweep.";
  // a parameter newly chosen (or a new agent) starts from its slider's range
  for (const [sel, from, to] of [[select, "sweep-from", "sweep-to"], [select2, "sweep-from2", "sweep-to2"]]) {
    const row = rows.find((r) => r.name === sel.value);
    if (row && (sel.dataset.param !== row.name || sel.dataset.agent !== app.agent.id)) {
      [$(from).value, $(to).value] = row.span;
      sel.dataset.param = row.name;
      sel.dataset.agent = app.agent.id;
    }
  }
}

/** What a sweep depends on besides the swept parameters: when it changes, the plot is stale. */
function sweepKey(param, param2 = null) {
  const u = app.view.utility || app.agent.utility;
  const others = { ...(u.params || {}) };
  delete others[param];
  if (param2) delete others[param2];
  return JSON.stringify([app.agent.id, app.view.state, app.view.accrued, app.view.t, app.view.learner, u.name, others]);
}

function sweepValues(suffix = "") {
  const lo = Number($(`sweep-from${suffix}`).value);
  const hi = Number($(`sweep-to${suffix}`).value);
  const n = Math.round(Number($(`sweep-n${suffix}`).value));
  if (![lo, hi].every(Number.isFinite) || !(n >= 2 && n <= 101)) return null;
  // rounded to 12 significant digits: 0.1 steps read back as 0.1, not 0.30000000000000004
  return Array.from({ length: n }, (_, i) => Number((lo + ((hi - lo) * i) / (n - 1)).toPrecision(12)));
}

async function runSweep(event) {
  event?.preventDefault();
  const param = $("sweep-param").value;
  const param2 = $("sweep-param2").value || null;
  const values = sweepValues();
  const values2 = param2 ? sweepValues("2") : null;
  if (!param || !values || (param2 && !values2)) {
    showMessage("sweep: give a parameter, finite from/to and 2..101 values (for each parameter of a map)", "error", "sweep");
    return;
  }
  const state = currentState();
  const body = { state: state.state, accrued: app.view.accrued, t: app.view.t ?? 0, utility: app.view.utility,
    learner: app.view.learner ?? null, param, values, ...(param2 ? { param2, values2 } : {}) };
  const key = sweepKey(param, param2);
  $("sweep-run").disabled = true;
  try {
    const sweep = await api.postSweep(app.agent.id, body);
    clearMessage("sweep");
    app.sweep = { sweep, key, param, param2 };
    // in the link: opening it runs the same sweep again
    const axis = (suffix) => [Number($(`sweep-from${suffix}`).value), Number($(`sweep-to${suffix}`).value)];
    const [from, to] = axis("");
    const [from2, to2] = param2 ? axis("2") : [null, null];
    app.view.sweep = { param, from, to, n: values.length, param2, from2, to2, n2: param2 ? values2.length : null };
    writeViewToUrl(app.view);
    renderSweep();
  } catch (error) {
    showError(error, "sweep", "sweep");
  } finally {
    $("sweep-run").disabled = false;
  }
}

function renderSweep() {
  if (!app.sweep) return;
  const { sweep, param, param2 } = app.sweep;
  const u = app.view.utility || app.agent.utility;
  const current = u.params?.[param];
  const current2 = param2 ? u.params?.[param2] : null;
  const number = (x) => (typeof x === "number" ? x : null);
  react("sweep-plot", param2
    ? plots.sweepMapFigure(sweep, app.view.pair, [number(current), number(current2)])
    : plots.sweepFigure(sweep, app.view.pair, number(current)));
  const plot = $("sweep-plot");
  plot.dataset.points = String(sweep.points.length);
  plot.dataset.param = param2 ? `${param},${param2}` : param;
  const hits = sweep.points.filter((p) => p.attains).length;
  const stale = app.sweep.key !== sweepKey(param, param2);
  const flagged = sweep.points.filter((p) => p.caveats.length).length;
  const outside = flagged ? `; ${flagged} point(s) lie outside what the agent's support represents` : "";
  $("sweep-summary").dataset.stale = String(stale);
  $("sweep-csv").disabled = false;
  if (param2) {
    $("sweep-summary").textContent = `${stale ? "Stale (the view changed since; press Sweep). " : ""}The greedy policy attains ` +
      `the exact optimum at ${hits} of ${sweep.points.length} points of (${param}, ${param2})${outside}.`;
    return;
  }
  const switches = [];
  sweep.points.forEach((p, i) => {
    const before = sweep.points[i - 1];
    if (before && JSON.stringify(before.rollout_return) !== JSON.stringify(p.rollout_return)) switches.push(`${before.value}..${p.value}`);
  });
  $("sweep-summary").textContent =
    `${stale ? "Stale (the view changed since; press Sweep). " : ""}The greedy policy attains the exact optimum at ${hits} of ` +
    `${sweep.points.length} values of ${param}; its return changes between ${switches.length ? switches.join(", ") : "no two neighbouring values"}` +
    `${outside}.`;
}

/** A link's sweep (view.sweep): fill the form with it and run it; a parameter the utility lacks is named and dropped. */
async function restoreSweep() {
  const wanted = app.view.sweep;
  if (!wanted) return;
  const names = sweepParams().map((row) => row.name);
  const missing = [wanted.param, wanted.param2].filter((name) => name && !names.includes(name));
  if (missing.length) {
    showMessage(`sweep ${missing.join(", ")} from the link: not a scalar parameter of ${utilityText(app.view.utility)}; ` +
      `choose one of ${names.join(", ") || "(none)"}`, "error", "sweep");
    app.view.sweep = null;
    writeViewToUrl(app.view);
    return;
  }
  $("sweep-param").value = wanted.param;
  renderSweepControls();
  $("sweep-param2").value = wanted.param2 || "";
  renderSweepControls();
  [$("sweep-from").value, $("sweep-to").value, $("sweep-n").value] = [wanted.from, wanted.to, wanted.n];
  if (wanted.param2) [$("sweep-from2").value, $("sweep-to2").value, $("sweep-n2").value] = [wanted.from2, wanted.to2, wanted.n2];
  await runSweep();
}

function exportSweepCsv() {
  if (!app.sweep) return;
  const params = app.sweep.param2 ? `${app.sweep.param}-${app.sweep.param2}` : app.sweep.param;
  const name = safeName(`${app.agent.id}-${app.view.state}-sweep-${params}`);
  downloadBlob(new Blob([plots.sweepCsv(app.sweep.sweep)], { type: "text/csv" }), `${name}.csv`);
}

async function selectAgent(id, { keepView = false } = {}) {
  const agent = app.agents.find((a) => a.id === id);
  if (!agent) {
    showMessage(`agent ${id}: not found; choose one of ${app.agents.map((a) => a.id).join(", ")}`);
    return;
  }
  app.agent = agent;
  app.timeline = null;
  if (app.sweep) {
    app.sweep = null;   // it answered for another agent
    Plotly.purge($("sweep-plot"));
    $("sweep-csv").disabled = true;
  }
  if (!keepView) {
    app.view = { ...app.view, agent: id, learner: null, state: null, accrued: null, t: null, pair: [0, 1], utility: null, action: null,
      compare: null, sweep: null };
  }
  app.view.agent = id;
  const d = agent.objectives.length;
  if (!app.view.pair || app.view.pair.some((k) => k >= d)) app.view.pair = [0, 1];
  if (app.view.learner !== null && !(agent.learners || []).some((l) => l.index === app.view.learner)) app.view.learner = null;
  const schema = app.utilities.find((u) => u.name === (app.view.utility || agent.utility).name)?.params;
  app.view.utility = normaliseUtility(app.view.utility || agent.utility, schema, d);
  renderAgentSelect();
  renderLearnerSelect();
  renderAgentInfo();
  renderPairSelects();
  renderCompareSelect();
  renderUtility();
  try {
    app.states = await api.getStates(id);
  } catch (error) {
    showError(error, `states of ${id}`);
    return;
  }
  app.stateById = new Map(app.states.states.map((s) => [s.id, s]));
  app.envView.setEnvironment(app.states.layout, app.states.states);
  const known = Boolean(app.view.state && app.stateById.has(app.view.state));
  if (keepView && app.view.state && !known) showMessage(`state ${app.view.state} from the link is not a state of ${id}; showing the start`);
  const wanted = known ? app.view.state : app.states.start;
  // A link's accrued and t belong to its state: kept with it, dropped with it.
  selectState(stateKey(wanted), { keepConditioning: keepView && known && app.view.accrued !== null, keepAction: keepView && known, refresh: false });
  loadTimeline();
  await refresh();
}

function selectState(id, { keepConditioning = false, keepAction = false, refresh: doRefresh = true } = {}) {
  const state = app.stateById.get(id);
  if (!state) return;
  app.view.state = id;
  if (!keepConditioning || app.view.accrued === null) {
    app.view.accrued = state.accrued.slice();
    app.view.t = state.t;
  }
  if (app.view.t === null) app.view.t = state.t;
  if (!keepAction) app.view.action = null;
  app.envView.setSelected(id);
  renderConditioning();
  if (doRefresh) refresh();
}

// ---------------------------------------------------------------- refresh

function scheduleRefresh() {
  clearTimeout(app.timer);
  writeViewToUrl(app.view);
  app.timer = setTimeout(() => refresh(), DEBOUNCE_MS);
}

/**
 * Ask for the distribution of the current view. At most one request is in flight: edits made meanwhile
 * (a slider dragged over many values) collapse into one follow-up request for the latest view, so the
 * server never works through a backlog of views nobody looks at any more.
 */
async function refresh() {
  clearTimeout(app.timer);
  if (app.inFlight) {
    app.pending = true;
    return;
  }
  app.inFlight = true;
  try {
    await fetchAndRender();
  } finally {
    app.inFlight = false;
  }
  if (app.pending) {
    app.pending = false;
    await refresh();
  }
}

async function fetchAndRender() {
  if (!app.agent || !currentState()) return;
  writeViewToUrl(app.view);
  const seq = ++app.seq;
  const agentId = app.agent.id;
  const stateId = app.view.state;
  $("busy").hidden = false;
  const body = distributionBody();
  const comparePromise = app.view.compare ? fetchCompare(body) : Promise.resolve(null);
  let dist;
  try {
    dist = await api.postDistribution(agentId, body);
  } catch (error) {
    if (!app.pending) {
      $("busy").hidden = true;
      showError(error, "distribution", "distribution");
      document.body.dataset.ready = "error";
    }
    return;
  }
  const compare = await comparePromise;
  // Another agent or state was chosen meanwhile: this answer belongs to a view that is gone (the pending
  // follow-up draws the new one). Edits of the same view are drawn as they come, for live feedback.
  if (app.agent.id !== agentId || app.view.state !== stateId) return;
  clearMessage("distribution");
  app.dist = dist;
  app.compareDist = compare;
  // Layout first (side by side or not), so that the plots are drawn at their final width.
  document.querySelector(".content").classList.toggle("comparing", Boolean(app.view.compare && compare));
  renderDistribution();
  renderCompare();
  renderSweep();
  refreshPolicy();
  update3d();
  app.observe3d?.();
  if (!app.pending) {
    // What is drawn is the view in the URL (tests and users may rely on it from here on).
    $("busy").hidden = true;
    document.body.dataset.ready = String(seq);
  }
}

async function fetchCompare(body) {
  const { agent, learner } = app.view.compare;
  if (!app.agents.some((a) => a.id === agent)) return { error: `compare: agent ${agent} not found` };
  try {
    return await api.postDistribution(agent, { ...body, learner: learner ?? null, include_probs: false });
  } catch (error) {
    return { error: `compare with ${agent}: ${error.detail || error.message}` };
  }
}

function answeredByText(dist) {
  const learnerUtility = utilityText(dist.learner_utility);
  switch (dist.answered_by) {
    case "learner":
      return `Learner trained for this utility (#${dist.learner}, ${learnerUtility}).`;
    case "nearest-learner":
      return `Nearest learner (#${dist.learner}, its utility ${learnerUtility}), re-scored by the asked utility.`;
    case "rescalarised":
      return `Re-scalarised learned distribution of learner #${dist.learner} (${learnerUtility}): one-step policy improvement; may miss the new optimum.`;
    default:
      return `answered by ${dist.answered_by}`;
  }
}

/** Optimal path ids from either trajectory shape: [{state, action}] or {states, actions}. */
function optimumPath(optimum) {
  const trajectory = optimum?.trajectory;
  if (!trajectory) return [];
  const layout = app.states.layout;
  if (Array.isArray(trajectory)) return pathFromSteps(layout, trajectory, app.agent.action_names);
  const states = (trajectory.states || []).map(stateKey);
  const actions = trajectory.actions || [];
  if (states.length && actions.length >= states.length) {
    const next = successor(layout, states[states.length - 1], actions[states.length - 1], app.agent.action_names);
    if (next !== null && next !== states[states.length - 1]) states.push(next);
  }
  return states;
}

/** "(0, 0) → (1, 0) ×3 → …": repeated states (bumping into a wall) run-length encoded, long paths elided. */
function pathText(ids, steps) {
  if (!ids.length) return "–";
  const runs = [];
  for (const id of ids) {
    const last = runs[runs.length - 1];
    if (last && last.id === id) last.n += 1;
    else runs.push({ id, n: 1 });
  }
  const label = (id) => app.stateById.get(id)?.label || id;
  let parts = runs.map((r) => (r.n > 1 ? `${label(r.id)} ×${r.n}` : label(r.id)));
  if (parts.length > 24) parts = [...parts.slice(0, 10), `… ${parts.length - 20} more …`, ...parts.slice(-10)];
  return `${parts.join(" → ")} (${steps} step${steps === 1 ? "" : "s"})`;
}

function renderSummary(dist) {
  const answered = $("answered-by");
  answered.className = `answered-by ${dist.answered_by}`;
  answered.textContent = answeredByText(dist);
  answered.dataset.answeredBy = dist.answered_by;
  const caveats = $("caveats");
  caveats.replaceChildren(...(dist.caveats || []).map((text) => Object.assign(document.createElement("li"), { textContent: text })));
  caveats.hidden = !(dist.caveats || []).length;

  // one column per threshold of the utility (the DST debt, the deadline): the chance of passing it,
  // learned (and true, from the exact model, in brackets)
  const thresholds = dist.thresholds || [];
  const head = $("actions-table").querySelector("thead tr");
  head.replaceChildren(...["action", "E[Z]", "E[u]", ...thresholds.map((th) => th.text)].map((text, k) => {
    const th = document.createElement("th");
    th.textContent = text;
    if (k >= 3) th.title = `probability that the episode's return passes ${thresholds[k - 3].param} = ${thresholds[k - 3].value}: ` +
      "under the learned distribution (and, in brackets, the true one)";
    return th;
  }));
  const odds = (th, a) => {
    if (th.learned[a] === null || th.learned[a] === undefined) return "–";
    const truth = th.true?.[a];
    return `${plots.fmt(th.learned[a], 3)}${truth === null || truth === undefined ? "" : ` (${plots.fmt(truth, 3)})`}`;
  };
  const tbody = $("actions-table").querySelector("tbody");
  tbody.replaceChildren();
  dist.actions.forEach((action, a) => {
    const tr = document.createElement("tr");
    tr.dataset.action = String(a);
    if (a === dist.greedy_action) tr.classList.add("greedy");
    if (action.legal === false) tr.classList.add("illegal");
    if (a === app.view.action) tr.classList.add("chosen");
    const cells = [action.name, action.legal === false ? "illegal" : plots.fmtVector(action.expected_return),
      action.legal === false ? "–" : plots.fmt(action.expected_utility), ...thresholds.map((th) => odds(th, a))];
    for (const text of cells) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.append(td);
    }
    tr.addEventListener("click", () => chooseAction(a));
    tbody.append(tr);
  });

  const greedy = $("greedy-action");
  greedy.textContent = dist.terminal
    ? `none: terminal state (the learned values here are never used)`
    : `${dist.action_names[dist.greedy_action]} (action ${dist.greedy_action})`;
  greedy.dataset.action = String(dist.greedy_action);

  const greedyIds = pathFromSteps(app.states.layout, dist.rollout?.steps || [], app.agent.action_names);
  const optimumIds = optimumPath(dist.optimum);
  const names = dist.objective_names;
  const rollout = dist.rollout || {};
  const greedyPath = $("greedy-path");
  greedyPath.textContent = `${pathText(greedyIds, (rollout.steps || []).length)}; return ${plots.fmtVector(rollout.return)} (${names.join(", ")}), u = ${plots.fmt(rollout.utility)}`;
  greedyPath.dataset.path = greedyIds.join(" ");
  greedyPath.dataset.actions = (rollout.steps || []).map((s) => s.action).join(",");
  const optimum = dist.optimum || {};
  $("optimum").textContent =
    optimum.first_action === null || optimum.first_action === undefined
      ? `u(accrued) = ${plots.fmt(optimum.value)}: nothing left to decide`
      : `E[u] = ${plots.fmt(optimum.value)}, first action ${dist.action_names[optimum.first_action]}, return ${plots.fmtVector(optimum.final_return)}`;
  $("optimum").dataset.value = String(optimum.value);
  const optimumPathNode = $("optimum-path");
  const trajectory = optimum.trajectory || [];
  optimumPathNode.textContent = pathText(optimumIds, (Array.isArray(trajectory) ? trajectory : trajectory.actions || []).length);
  optimumPathNode.dataset.path = optimumIds.join(" ");

  // The verdict is the API's: the greedy policy's exact E[u] over every outcome (rollout.policy_value)
  // against the optimum; the paths drawn follow the most probable outcome of each step.
  const attains = $("attains");
  const value = optimum.value;
  const policyValue = rollout.policy_value;
  const stochastic = (app.states.layout.edges || []).some((e) => e.prob !== undefined && e.prob < 1);
  const outcome = stochastic && Number.isFinite(rollout.utility) && rollout.utility !== policyValue
    ? ` (the path drawn is the most probable outcome, u = ${plots.fmt(rollout.utility)})` : "";
  if (dist.attains === null || dist.attains === undefined || !Number.isFinite(policyValue)) {
    attains.textContent = "–";
    attains.className = "";
  } else if (dist.attains) {
    attains.textContent = `The greedy policy attains the exact optimum, E[u] = ${plots.fmt(value)}${outcome}.`;
    attains.className = "verdict-ok";
  } else {
    attains.textContent = `The greedy policy misses the optimum by ${plots.fmt(value - policyValue)} ` +
      `(E[u] = ${plots.fmt(policyValue)} vs ${plots.fmt(value)})${outcome}.`;
    attains.className = "verdict-miss";
  }
  attains.dataset.attains = String(dist.attains);
  app.envView.setPaths({ greedy: greedyIds, optimum: optimumIds });
}

function heatmapFilename(dist, a) {
  return `${app.agent.id}-${app.view.state}-${dist.action_names[a]}-${dist.objective_names[dist.pair[0]]}-${dist.objective_names[dist.pair[1]]}`;
}

function renderHeatmaps(dist) {
  const container = $("heatmaps");
  const zmax = plots.jointMax(dist.actions);
  const box = $("truth").checked ? plots.withTruth(plots.massBox(dist.actions), dist) : plots.massBox(dist.actions);
  if (container.children.length !== dist.actions.length) {
    for (const old of container.querySelectorAll(".js-plotly-plot")) Plotly.purge(old);
    container.replaceChildren();
    const n = dist.actions.length;
    container.style.gridTemplateColumns = `repeat(${n === 4 ? 2 : Math.min(n, 3)}, minmax(0, 1fr))`;
    dist.actions.forEach((_, a) => {
      const card = document.createElement("div");
      card.className = "heatmap-card";
      card.dataset.action = String(a);
      const plot = document.createElement("div");
      plot.className = "plot heatmap-plot";
      plot.id = `heatmap-${a}`;
      const buttons = document.createElement("span");
      buttons.className = "plot-buttons";
      plotButtons(buttons, plot, () => heatmapFilename(app.dist, a));
      card.append(plot, buttons);
      card.addEventListener("click", () => chooseAction(a));
      container.append(card);
    });
  }
  dist.actions.forEach((action, a) => {
    const card = container.children[a];
    card.classList.toggle("greedy", a === dist.greedy_action);
    card.classList.toggle("illegal", action.legal === false);
    card.classList.toggle("chosen", a === app.view.action);
    react(card.querySelector(".heatmap-plot"), plots.heatmapFigure(dist, a, { zmax, box, contours: $("utility-contours").checked, truth: $("truth").checked }));
  });
}

/** Axis ranges holding the mass: over both agents when comparing on the same grid, so the two line up. */
function sharedBox() {
  const here = app.dist;
  const other = app.compareDist;
  const sameGrid =
    other && !other.error && other.axes[0].length === here.axes[0].length && other.axes[1].length === here.axes[1].length;
  return plots.massBox(sameGrid ? [...here.actions, ...other.actions] : here.actions);
}

function renderDistribution() {
  const dist = app.dist;
  renderSummary(dist);
  renderHeatmaps(dist);
  react("marginals-plot", plots.marginalsFigure(dist));
  const title = `${app.agent.id} · state ${currentState().label || app.view.state} · t = ${dist.t ?? app.view.t}<br><sup>${utilityText(dist.utility ?? app.view.utility)}</sup>`;
  const maxColumns = app.view.compare && app.compareDist ? 2 : 4; // half the width when compared
  react("composite-plot", plots.compositeFigure(dist, { box: sharedBox(), title, maxColumns }));
}

function chooseAction(a) {
  app.view.action = a;
  writeViewToUrl(app.view);
  for (const card of $("heatmaps").children) card.classList.toggle("chosen", Number(card.dataset.action) === a);
  for (const tr of $("actions-table").querySelectorAll("tbody tr")) tr.classList.toggle("chosen", Number(tr.dataset.action) === a);
  update3d();
}

// ---------------------------------------------------------------- compare

function renderCompare() {
  const card = $("compare-card");
  const c = app.compareDist;
  const comparing = Boolean(app.view.compare && c);
  card.hidden = !comparing;
  document.querySelector(".content").classList.toggle("comparing", comparing);
  if (!comparing) return;
  const { agent, learner } = app.view.compare;
  $("compare-label").textContent = `${agent}${learner === null || learner === undefined ? "" : ` · learner #${learner}`}, same state, accrued, t and utility`;
  const summary = $("compare-summary");
  if (c.error) {
    summary.className = "answered-by rescalarised";
    summary.textContent = c.error;
    Plotly.purge($("compare-plot"));
    return;
  }
  summary.className = `answered-by ${c.answered_by}`;
  const here = app.dist;
  summary.textContent =
    `${answeredByText(c)} Greedy: ${c.action_names[c.greedy_action]} (here: ${here.action_names[here.greedy_action]}); ` +
    `E[u] ${c.actions.map((x) => `${x.name} ${plots.fmt(x.expected_utility)}`).join(", ")}.`;
  const title = `${agent}${learner === null || learner === undefined ? "" : ` · learner #${learner}`}<br><sup>learner's utility ${utilityText(c.learner_utility)}</sup>`;
  react("compare-plot", plots.compositeFigure(c, { box: sharedBox(), title, maxColumns: 2 }));
}

// ---------------------------------------------------------------- 3-D

function setup3d() {
  app.webgl = hasWebGL();
  const container = $("view3d");
  const note = $("view3d-note");
  if (app.config?.viser_url && app.webgl) {
    const frame = document.createElement("iframe");
    frame.id = "viser-frame";
    frame.title = "viser 3-D view of the joint return distribution";
    container.replaceChildren(frame);
    // Loaded when scrolled near: a WebGL scene redraws continuously, which costs a CPU-rendered browser dearly.
    const observer = new IntersectionObserver(
      (entries) => {
        if (entries.some((e) => e.isIntersecting)) {
          frame.src = app.config.viser_url;
          observer.disconnect();
        }
      },
      { rootMargin: "300px" },
    );
    // Observed once the plots above it are drawn (before that, the empty page puts it in view).
    app.observe3d = () => {
      observer.observe(frame);
      app.observe3d = null;
    };
    note.textContent = "viser scene of the chosen action (click a heatmap or a table row to choose); redrawn on every change";
    app.use3d = "viser";
  } else {
    const div = document.createElement("div");
    div.id = "view3d-plot";
    div.className = "plot";
    container.replaceChildren(div);
    if (app.webgl) {
      note.textContent = "the viser server is not running: plotly 3-D view instead";
      app.use3d = "plotly";
    } else {
      // plotly's 3-D traces need WebGL as much as viser does: fall back to SVG projections.
      note.textContent =
        "WebGL is not available in this browser, so neither viser nor a 3-D plot can draw here: " +
        "showing the distribution's mass in each pair of objectives instead";
      app.use3d = "projections";
    }
  }
  document.body.dataset.webgl = String(app.webgl);
}

function update3d() {
  if (!app.dist) return;
  const action = app.view.action ?? app.dist.greedy_action;
  if (app.use3d === "viser") {
    api
      .postView3d({
        agent: app.agent.id,
        state: currentState().state,
        accrued: app.view.accrued,
        t: app.view.t ?? 0,
        utility: app.view.utility,
        learner: app.view.learner,
        action,
      })
      .catch((error) => showError(error, "3-D view"));
  } else {
    try {
      const figure = app.use3d === "plotly" ? plots.view3dFigure(app.dist, action) : plots.projectionsFigure(app.dist, action);
      react("view3d-plot", figure);
    } catch (error) {
      $("view3d-note").textContent += ` (plotly could not draw either: ${error.message})`;
    }
  }
}

// ---------------------------------------------------------------- timeline

async function loadTimeline() {
  const card = $("timeline-card");
  if (!app.agent.has_timeline) {
    card.hidden = true;
    return;
  }
  try {
    app.timeline = await api.getTimeline(app.agent.id, app.view.pair, app.view.learner ?? 0);
  } catch (error) {
    card.hidden = true;
    showError(error, "timeline");
    return;
  }
  card.hidden = false;
  const slider = $("timeline-slider");
  slider.max = String(app.timeline.snapshots.length - 1);
  slider.value = slider.max;
  renderTimeline();
}

function renderTimeline() {
  const timeline = app.timeline;
  if (!timeline) return;
  const index = Number($("timeline-slider").value);
  const snapshot = timeline.snapshots[index];
  const agent = app.agent;
  const base = {
    objective_names: agent.objectives,
    action_names: agent.action_names,
    support: agent.support,
    actions: agent.action_names.map((name, a) => ({ action: a, name, legal: true })),
  };
  const dist = plots.distributionFromSnapshot(base, timeline, index);
  $("timeline-label").textContent = `snapshot ${index + 1} of ${timeline.snapshots.length}: ${snapshot.steps} steps · state ${stateKey(timeline.state)}, t = ${timeline.t}`;
  react("timeline-heatmaps", plots.compositeFigure(dist, { box: plots.massBox(dist.actions), title: `after ${snapshot.steps} steps` }));
  react("timeline-plot", plots.timelineFigure(timeline, agent.action_names, index));
}

// ---------------------------------------------------------------- training and loading

function parseObjectives(text) {
  const trimmed = text.trim();
  if (!trimmed) return null;
  return trimmed.split(",").map((x) => Number(x.trim()));
}

async function startRun(event) {
  event.preventDefault();
  const spec = $("train-utility").value.trim();
  const isFamily = /\.\.|\|/.test(spec);
  const algo = $("train-algo").value;
  const env = $("train-env").value;
  const body = {
    env,
    objectives: env === "fruit-tree" ? parseObjectives($("train-objectives").value) : null,
    map: env === "dst" && $("train-map").value ? $("train-map").value : null,
    utility: isFamily || !spec ? null : spec,
    utilities: null,
    family: isFamily ? spec : null,
    algo: isFamily ? "distributed" : algo,
    steps: Number($("train-steps").value),
    seed: Number($("train-seed").value),
  };
  let run;
  try {
    run = await api.startRun(body);
  } catch (error) {
    showError(error, "train");
    return;
  }
  followRun(run);
}

function renderRunStatus(run, stepsDone, stepsTotal) {
  const status = $("run-status");
  const done = stepsDone ?? run.steps_done ?? 0;
  const total = stepsTotal ?? run.steps_total ?? 1;
  status.textContent = `run ${run.id}: ${run.status}${run.status === "running" || run.status === "queued" ? ` · ${done} / ${total} steps` : ""}${run.error ? ` · ${run.error}` : ""}`;
  const progress = $("run-progress");
  progress.hidden = false;
  progress.max = total;
  progress.value = done;
}

function followRun(run) {
  if (app.run) app.run.close();
  const state = { id: run.id, evaluations: [...(run.evaluations || [])], total: run.steps_total, close: () => {} };
  app.run = state;
  $("train-cancel").disabled = false;
  $("train-start").disabled = true;
  $("curve-card").hidden = false;
  renderRunStatus(run);
  const drawCurve = () => react("curve-plot", plots.learningCurveFigure(state.evaluations, { stepsTotal: state.total }));
  drawCurve();
  state.close = api.followRun(run.id, {
    progress: (p) => {
      if (!p) return;
      state.total = p.steps_total;
      renderRunStatus({ ...run, status: "running" }, p.steps_done, p.steps_total);
    },
    eval: (row) => {
      if (!row) return;
      state.evaluations.push(row);
      drawCurve();
    },
    done: async (info) => {
      $("train-cancel").disabled = true;
      $("train-start").disabled = false;
      if (info) {
        renderRunStatus(info, info.steps_done, info.steps_total);
        if (info.evaluations?.length) {
          state.evaluations = info.evaluations;
          drawCurve();
        }
        if (info.status === "failed") showMessage(`run ${info.id} failed: ${info.error}`);
      }
      await refreshAgents();
      if (info?.agent_id) showMessage(`run ${info.id} finished: agent ${info.agent_id} is in the agent list`, "info");
    },
    error: () => {
      $("train-cancel").disabled = true;
      $("train-start").disabled = false;
    },
  });
}

/** A run still going when the page (re)loads is followed again: its curve replays from the event log. */
async function resumeRun() {
  try {
    const active = (await api.getRuns()).filter((r) => r.status === "running" || r.status === "queued");
    if (active.length) followRun({ ...active[active.length - 1], evaluations: [] });
  } catch {
    // Listing runs is a convenience here; the form still works.
  }
}

async function cancelRun() {
  if (!app.run) return;
  try {
    await api.cancelRun(app.run.id);
    $("run-status").textContent = `run ${app.run.id}: cancelling…`;
  } catch (error) {
    showError(error, "cancel");
  }
}

async function refreshAgents() {
  try {
    app.agents = await api.getAgents();
  } catch (error) {
    showError(error, "agents");
    return;
  }
  renderAgentSelect();
  if (app.agent) renderCompareSelect();
}

async function loadCheckpoint(event) {
  event.preventDefault();
  const path = $("load-path").value.trim();
  try {
    const info = await api.loadAgent(path);
    await refreshAgents();
    showMessage(`loaded ${path} as agent ${info.id}`, "info");
    await selectAgent(info.id);
  } catch (error) {
    showError(error, `load ${path}`);
  }
}

// ---------------------------------------------------------------- exports

async function exportData(format) {
  if (!app.dist) return;
  try {
    const { blob, filename } = await api.exportDistribution(app.agent.id, format, distributionBody());
    downloadBlob(blob, filename);
  } catch (error) {
    showError(error, `export ${format}`);
  }
}

function exportComposite(format) {
  if (!app.dist) return;
  downloadPlot($("composite-plot"), format, { scale: pngScale(), filename: safeName(`${app.agent.id}-${app.view.state}-figure2`) }).catch((error) =>
    showError(error, "export"),
  );
}

// ---------------------------------------------------------------- wiring

function wire() {
  app.envView = new EnvView($("env-view"), { onSelect: (id) => selectState(id) });
  app.utilityForm = new UtilityForm($("utility-form"), {
    utilities: app.utilities,
    onChange: (u) => {
      app.view.utility = u;
      $("utility-spec").value = toCompact(u);
      renderSweepControls();
      scheduleRefresh();
    },
  });
  $("agent-select").addEventListener("change", (e) => selectAgent(e.target.value));
  $("learner-select").addEventListener("change", (e) => {
    app.view.learner = e.target.value === "" ? null : Number(e.target.value);
    loadTimeline();
    refresh();
  });
  $("t-input").addEventListener("input", (e) => {
    const t = Number(e.target.value);
    if (!Number.isInteger(t) || t < 0) return;
    app.view.t = t;
    scheduleRefresh();
  });
  $("reset-conditioning").addEventListener("click", () => selectState(app.view.state, { keepAction: true }));
  const pairChanged = (which) => {
    let i = Number($("pair-i").value);
    let j = Number($("pair-j").value);
    if (i === j) {
      // Keep the two axes distinct: the other selector takes the value this one left.
      if (which === "i") j = app.view.pair[0];
      else i = app.view.pair[1];
    }
    app.view.pair = [i, j];
    renderPairSelects();
    loadTimeline();
    refresh();
  };
  $("pair-i").addEventListener("change", () => pairChanged("i"));
  $("pair-j").addEventListener("change", () => pairChanged("j"));
  $("utility-spec").addEventListener("change", (e) => {
    const parsed = parseCompact(e.target.value);
    const schema = app.utilities.find((u) => u.name === parsed.name)?.params;
    if (!schema) {
      showMessage(`utility: unknown family ${JSON.stringify(parsed.name)}; choose one of ${app.utilities.map((u) => u.name).join(", ")}`);
      return;
    }
    app.view.utility = normaliseUtility(parsed, schema, app.agent.objectives.length);
    renderUtility();
    refresh();
  });
  $("reset-utility").addEventListener("click", () => {
    app.view.utility = app.agent.utility;
    renderUtility();
    refresh();
  });
  $("compare-select").addEventListener("change", (e) => {
    const value = e.target.value;
    if (!value) app.view.compare = null;
    else {
      const colon = value.lastIndexOf(":");
      const learner = value.slice(colon + 1);
      app.view.compare = { agent: value.slice(0, colon), learner: learner === "" ? null : Number(learner) };
    }
    refresh();
  });
  for (const button of document.querySelectorAll("#env-export button")) {
    button.addEventListener("click", () => {
      const svg = $("env-view").querySelector("svg");
      if (!svg) return;
      const name = safeName(`${app.agent?.id || "mocdqn"}-environment-${app.view.state || ""}${app.policy?.map ? "-policy" : ""}`);
      downloadSvg(svg, button.dataset.export, { scale: pngScale(), filename: name }).catch((error) => showError(error, "export"));
    });
  }
  $("policy-csv").addEventListener("click", exportPolicyCsv);
  $("policy-map").checked = Boolean(app.view.policy);
  $("policy-map").addEventListener("change", () => {
    app.view.policy = $("policy-map").checked;
    writeViewToUrl(app.view);
    refreshPolicy();
  });
  $("utility-contours").checked = app.view.contours !== false;
  $("truth").checked = Boolean(app.view.truth);
  for (const [id, key] of [["utility-contours", "contours"], ["truth", "truth"]]) {
    $(id).addEventListener("change", () => {
      app.view[key] = $(id).checked;
      writeViewToUrl(app.view);
      if (app.dist && !app.dist.error) renderHeatmaps(app.dist);
    });
  }
  $("sweep-form").addEventListener("submit", runSweep);
  $("sweep-param").addEventListener("change", renderSweepControls);
  $("sweep-param2").addEventListener("change", renderSweepControls);
  $("sweep-csv").addEventListener("click", exportSweepCsv);
  $("export-csv").addEventListener("click", () => exportData("csv"));
  $("export-json").addEventListener("click", () => exportData("json"));
  $("composite-png").addEventListener("click", () => exportComposite("png"));
  $("composite-svg").addEventListener("click", () => exportComposite("svg"));
  $("load-form").addEventListener("submit", loadCheckpoint);
  $("train-form").addEventListener("submit", startRun);
  $("train-env").addEventListener("change", (e) => {
    // Only DST has maps and only Fruit-Tree a choice of objectives; suggest a utility that fits.
    const env = e.target.value;
    $("train-map").disabled = env !== "dst";
    $("train-objectives").disabled = env !== "fruit-tree";
    $("train-utility").value = { dst: "dst-debt:debt=20,deadline=19", toy: "product", "fruit-tree": "product" }[env];
  });
  $("train-objectives").disabled = $("train-env").value !== "fruit-tree";
  $("train-cancel").addEventListener("click", cancelRun);
  $("timeline-slider").addEventListener("input", renderTimeline);
  $("copy-link").addEventListener("click", async () => {
    try {
      await navigator.clipboard.writeText(window.location.href);
      showMessage("link to this view copied", "info");
    } catch {
      showMessage(`link to this view: ${window.location.href}`, "info");
    }
  });
  for (const span of document.querySelectorAll(".card-head .plot-buttons[data-for]")) {
    plotButtons(span, span.dataset.for, () => `${app.agent?.id || "mocdqn"}-${span.dataset.for.replace(/-plot$/, "")}`);
  }
}

async function init() {
  if (typeof Plotly === "undefined") {
    showMessage("plotly.js did not load from /vendor/plotly.min.js; the plots cannot be drawn");
    return;
  }
  try {
    [app.config, app.utilities, app.agents] = await Promise.all([api.getConfig(), api.getUtilities(), api.getAgents()]);
  } catch (error) {
    showError(error, "start-up");
    return;
  }
  $("version").textContent = app.config.version ? `v${app.config.version}` : "";
  setup3d();
  wire();
  resumeRun();
  if (!app.agents.length) {
    showMessage("no agents loaded: train one below or load a checkpoint", "info");
    return;
  }
  const fromUrl = app.view.agent && app.agents.some((a) => a.id === app.view.agent);
  if (app.view.agent && !fromUrl) showMessage(`agent ${app.view.agent} from the link is not loaded; showing another`);
  const id = fromUrl ? app.view.agent : (app.agents.find((a) => a.id === "dst-deadlines") || app.agents[0]).id;
  await selectAgent(id, { keepView: fromUrl });
  if (fromUrl) await restoreSweep();
}

init();
