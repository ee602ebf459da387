// Every change of the page's state: what a user's act (or the start-up) does to the store, and the
// requests it takes (through api.js). No DOM here: views read the store and call these.
import { ApiError } from "./api.js";
import { stateKey } from "./envview.js";
import { sweepKey, sweepParams, sweepValues } from "./sweepspec.js";

const DEBOUNCE_MS = 150;
// While a slider is dragged every answer is drawn, the cheap panels and the heatmap cards (the page's own
// SVG, a few ms) alike; an answer that arrives while the previous `dist` is still being drawn is held and
// drawn the moment that drawing finishes, or replaced by the next answer. The plotly panels (marginals,
// composite) wait until no request is on its way.
const INFO_MS = 6000;
// The timeline is asked again (for another learner or utility) only once the view has stayed put this long.
const TIMELINE_QUIET_MS = 500;

/** Equal utilities ({name, params}); key order does not matter. */
export function sameUtility(a, b) {
  if (a === b) return true;
  if (!a || !b || typeof a !== "object" || typeof b !== "object") return false;
  const canonical = (u) => JSON.stringify([u.name, Object.entries(u.params || {}).filter(([, v]) => v !== null && v !== undefined)
    .sort(([x], [y]) => (x < y ? -1 : x > y ? 1 : 0))]);
  return canonical(a) === canonical(b);
}

/**
 * A /distribution response without what depends on the pair shown (pair, axes, the joints, the utility
 * over the cells, the truth drawn on them) or only serves the 3-D view (probs): what the decision, the
 * marginals, the paths and the policy map are drawn from. The store keeps the previous one while this
 * stays the same, so a change of the pair redraws the heatmaps, not the summary.
 */
export function decisionPart(dist) {
  const { pair, axes, utility_map: _map, actions, ...rest } = dist;
  return { ...rest, truth: dist.truth ? { learner: dist.truth.learner, learner_utility: dist.truth.learner_utility } : null,
    actions: actions.map(({ joint: _joint, probs: _probs, ...action }) => action) };
}

/** The state every key of the store starts from; `view` is the one read off the URL (url.js). */
export function initialState(view) {
  return {
    // from the API at start-up
    config: null,
    utilities: [],
    environments: [], // what a run can train on, as each environment's folder declares it
    agents: [],
    // the view (url.js writes these to the address bar)
    ...view,
    // what the view refers to
    agentInfo: null, // AgentInfo of `agent`
    states: null, // GET /states of that agent
    stateById: new Map(),
    conditioningReset: 0, // bumped when a state's accrued and t are (re)applied, so the inputs show them
    // the utility: `utility` is what is asked (as typed, as the link carries it, or as the form edits it);
    // utilityParsed what the backend made of it ({name, params}, the form's sliders); utilitySpec the compact
    // text for the link and the spec field (the typed text, or the backend's utility_spec)
    utilityParsed: null,
    utilitySpec: typeof view.utility === "string" ? view.utility : null,
    // answers
    dist: null, // the /distribution response drawn
    drawnFor: null, // what `dist` was asked for: {agent, state, accrued, t, learner, utility} (views/stale.js compares)
    distError: null, // the latest /distribution request failed: {asked (as drawnFor), text}; null once another is asked
    decision: null, // decisionPart(dist), replaced only when it changed
    settledDecision: null, // `decision` of the latest answer (not one overtaken by then): the marginals draw it
    compareDist: null,
    busy: false,
    ready: null, // request sequence of the distribution drawn, or "error"
    timeline: null,
    timelineIndex: 0,
    sweepResult: null, // {sweep, key, param, param2}
    sweepRunning: false,
    policyMap: null, // {key, agent, map (null while in flight)}
    view3d: null, // {seq, action, ok}: the viser scene last drawn
    use3d: null, // "viser" | "plotly" | "projections"
    webgl: false,
    run: null, // {id, status, stepsDone, stepsTotal, error, following, cancelling, resumable, resumeStep}: the run shown
    runCurve: null, // {id, evaluations}: its learning curve
    messages: [], // [{id, text, kind, key}]
    pngScale: 2,
  };
}

export function createActions(store, api) {
  // Scheduling of the distribution requests (not state anyone draws): at most one in flight.
  const flight = { timer: null, armed: false, inFlight: false, pending: false, seq: 0 };
  // The answer whose `dist` is held back while the last `dist` set is still being drawn.
  const held = { patch: null, drawing: false, token: 0 };
  let messageId = 0;
  let typedTrial = null; // a typed spec not answered yet: {text, utility, utilitySpec} to go back to
  let timelineSeq = 0;
  let timelineTimer = null; // asks the timeline again once the view has stayed put
  let sweepSeq = 0;
  let view3dSeq = 0;
  let closeRun = null;

  // ------------------------------------------------------------------ messages

  /** Show a message; one with the same `key` (say "distribution") is replaced rather than stacked. */
  function showMessage(text, kind = "error", key = null) {
    const messages = store.get("messages");
    if (messages.some((m) => m.text === text)) return;
    const id = ++messageId;
    store.set({ messages: [...messages.filter((m) => !(key && m.key === key)), { id, text, kind, key }] });
    if (kind === "info") setTimeout(() => dismiss(id), INFO_MS);
  }

  const detailOf = (error) => (error instanceof ApiError ? error.detail : error?.message || String(error));

  /** An error banner; one per source: `key`, or the context ("timeline", "3-D view"), so the newest replaces the older. */
  function showError(error, context = "", key = null) {
    const detail = detailOf(error);
    showMessage(context ? `${context}: ${detail}` : detail, "error", key ?? (context || "error"));
  }

  /** A failed /distribution request (a refused spec, "utility", or any other failure): one banner for both. */
  function showDistributionError(error, context, key) {
    clearMessage(key === "utility" ? "distribution" : "utility");
    showError(error, context, key);
  }

  function clearMessage(key) {
    const messages = store.get("messages");
    if (messages.some((m) => m.key === key)) store.set({ messages: messages.filter((m) => m.key !== key) });
  }

  function dismiss(id) {
    const messages = store.get("messages");
    if (messages.some((m) => m.id === id)) store.set({ messages: messages.filter((m) => m.id !== id) });
  }

  // ------------------------------------------------------------------ helpers

  const currentState = (s = store.get()) => s.stateById.get(s.state) || null;

  function distributionBody(s = store.get(), learner = s.learner) {
    return {
      state: currentState(s).state,
      accrued: s.accrued,
      t: s.t ?? 0,
      utility: s.utility,
      learner: learner ?? null,
      objectives: s.pair,
      include_probs: s.use3d !== "viser" && s.agentInfo.objectives.length >= 3,
    };
  }

  // ------------------------------------------------------------------ start-up

  async function init() {
    try {
      const [config, utilities, environments, agents] = await Promise.all([api.getConfig(), api.getUtilities(),
        api.getEnvironments(), api.getAgents()]);
      store.set({ config, utilities, environments, agents });
    } catch (error) {
      showError(error, "start-up");
      return;
    }
    await store.idle(); // the views have set up (the 3-D view has chosen viser or plotly)
    followActiveRun();
    const { agents, agent: wanted } = store.get();
    if (!agents.length) {
      showMessage("no agents loaded: train one below or load a checkpoint", "info");
      return;
    }
    const fromUrl = Boolean(wanted && agents.some((a) => a.id === wanted));
    if (wanted && !fromUrl) showMessage(`agent ${wanted} from the link is not loaded; showing another`);
    const id = fromUrl ? wanted : (agents.find((a) => a.id === "dst-deadlines") || agents[0]).id;
    await selectAgent(id, { keepView: fromUrl });
    if (fromUrl) await restoreSweep();
  }

  // ------------------------------------------------------------------ agent, state, conditioning

  async function selectAgent(id, { keepView = false } = {}) {
    const s = store.get();
    const agent = s.agents.find((a) => a.id === id);
    if (!agent) {
      showMessage(`agent ${id}: not found; choose one of ${s.agents.map((a) => a.id).join(", ")}`);
      return;
    }
    const patch = { agentInfo: agent, agent: id, timeline: null, sweepResult: null, sweepRunning: false };
    sweepSeq += 1; // a sweep in flight answers for the agent left
    if (!keepView) {
      Object.assign(patch, { learner: null, state: null, accrued: null, t: null, pair: [0, 1], utility: null, action: null,
        compare: null, sweep: null });
    }
    const view = { ...s, ...patch };
    const d = agent.objectives.length;
    if (!view.pair || view.pair.some((k) => k >= d)) patch.pair = [0, 1];
    if (view.learner !== null && !(agent.learners || []).some((l) => l.index === view.learner)) patch.learner = null;
    // The utility is sent as it is: a typed or linked spec is parsed by the backend (utilityParsed comes
    // with the answer), the agent's own is known already; a link's learner without a utility: that learner's.
    const learner = patch.learner === null ? null : view.learner;
    const own = (agent.learners || []).find((l) => learner !== null && l.index === learner)?.utility;
    const utility = view.utility ?? own ?? agent.utility;
    patch.utility = utility;
    patch.utilityParsed = typeof utility === "string" ? null : utility;
    patch.utilitySpec = typeof utility === "string" ? utility : keepView ? s.utilitySpec : null;
    typedTrial = null;
    store.set(patch);
    let states;
    try {
      states = await api.getStates(id);
    } catch (error) {
      showError(error, `states of ${id}`);
      return;
    }
    if (store.get("agent") !== id) return; // another agent was chosen meanwhile
    const stateById = new Map(states.states.map((st) => [st.id, st]));
    store.set({ states, stateById });
    const wantedState = store.get("state");
    const known = Boolean(wantedState && stateById.has(wantedState));
    if (keepView && wantedState && !known) showMessage(`state ${wantedState} from the link is not a state of ${id}; showing the start`);
    const target = known ? wantedState : states.start;
    // A link's accrued and t belong to its state: kept with it, dropped with it.
    selectState(stateKey(target), { keepConditioning: keepView && known && store.get("accrued") !== null, keepAction: keepView && known,
      refresh: false });
    // The timeline after the first answer: it is scored with the utility that answer gives (asked before
    // it, it would be asked again then, a second large download and drawing on every first load); and
    // once that answer is drawn, so that reading and drawing it does not come between the heatmap cards.
    await refresh();
    await store.idle();
    if (store.get("agent") === id) loadTimeline();
  }

  function selectState(id, { keepConditioning = false, keepAction = false, refresh: doRefresh = true } = {}) {
    const s = store.get();
    const state = s.stateById.get(id);
    if (!state) return;
    const patch = { state: id, conditioningReset: s.conditioningReset + 1 };
    if (!keepConditioning || s.accrued === null) {
      patch.accrued = state.accrued.slice();
      patch.t = state.t;
    }
    if ((patch.t ?? s.t) === null) patch.t = state.t;
    if (!keepAction) patch.action = null;
    store.set(patch);
    if (doRefresh) refresh();
  }

  function resetConditioning() {
    selectState(store.get("state"), { keepAction: true });
  }

  function setAccrued(k, value) {
    const s = store.get();
    const accrued = (s.accrued || s.agentInfo.objectives.map(() => 0)).slice();
    accrued[k] = value;
    store.set({ accrued });
    scheduleRefresh();
  }

  function setT(t) {
    store.set({ t });
    scheduleRefresh();
  }

  /**
   * A learner picked: it answers under its own utility (the one it was trained for), which the utility
   * field then shows; "auto" (null) keeps the utility shown and lets the backend pick who answers it.
   */
  function setLearner(learner) {
    const own = (store.get("agentInfo")?.learners || []).find((l) => l.index === learner)?.utility;
    typedTrial = null;
    store.set(own ? { learner, utility: own, utilityParsed: own, utilitySpec: null } : { learner });
    loadTimeline();
    refresh();
  }

  function setPair(pair) {
    store.set({ pair });
    loadTimeline();
    refresh();
  }

  function setCompare(compare) {
    store.set({ compare });
    refresh();
  }

  function chooseAction(action) {
    store.set({ action });
  }

  /** contours / truth: how the heatmaps are drawn (nothing is asked again). */
  function setToggle(key, value) {
    store.set({ [key]: value });
  }

  function setPngScale(scale) {
    store.set({ pngScale: Number(scale) || 2 });
  }

  // ------------------------------------------------------------------ utility

  /**
   * An edit in the utility form ({name, params}). A slider's (`live`) is asked at once, or collapsed into
   * the follow-up of the request in flight; a typed number's after a short pause (not one per keystroke).
   */
  function editUtility(utility, { live = false } = {}) {
    typedTrial = null;
    store.set({ utility, utilityParsed: utility });
    if (live) refresh();
    else scheduleRefresh();
  }

  /** A compact spec (or JSON) typed by the user: sent as it is; the backend's answer fills the form. */
  function typeUtility(text) {
    const trimmed = String(text).trim();
    if (!trimmed) return;
    const s = store.get();
    // what to go back to if the backend refuses it (the last utility it accepted, not an earlier typo)
    typedTrial = typedTrial ? { ...typedTrial, text: trimmed } : { text: trimmed, utility: s.utility, utilitySpec: s.utilitySpec };
    store.set({ utility: trimmed, utilitySpec: trimmed });
    refresh();
  }

  function resetUtility() {
    const agent = store.get("agentInfo");
    typedTrial = null;
    store.set({ utility: agent.utility, utilityParsed: agent.utility });
    refresh();
  }

  // ------------------------------------------------------------------ the distribution

  function scheduleRefresh() {
    clearTimeout(flight.timer);
    flight.armed = true;
    flight.timer = setTimeout(() => {
      flight.armed = false;
      refresh();
    }, DEBOUNCE_MS);
  }

  /**
   * Ask for the distribution of the current view. At most one request is in flight: edits made meanwhile
   * (a slider dragged over many values) collapse into one follow-up request for the latest view, so the
   * server never works through a backlog of views nobody looks at any more. The follow-up leaves before
   * the answer in hand is drawn, so that the server computes it while the page draws.
   */
  async function refresh() {
    clearTimeout(flight.timer);
    flight.armed = false;
    if (flight.inFlight) {
      flight.pending = true;
      return;
    }
    flight.inFlight = true;
    let show = null;
    try {
      show = await fetchDistribution();
    } finally {
      flight.inFlight = false;
    }
    let followUp = null;
    if (flight.pending) {
      flight.pending = false;
      followUp = refresh();
    }
    show?.();
    await followUp;
  }

  const superseded = (seq) => seq !== flight.seq || flight.pending || flight.armed;

  /** Whether a /distribution request is on its way or due (a drag goes on): the slower panels wait. */
  function asking() {
    return flight.inFlight || flight.pending || flight.armed;
  }

  /** Set `dist` (and what goes with it): the heatmaps and the composite redraw. */
  function setDist(patch) {
    held.patch = null;
    held.drawing = true;
    const token = ++held.token;
    store.set(patch);
    // the heatmap cards draw in the store's flush (the page's own SVG); the frame after it they are on
    // screen (not store.idle(): that waits for the slower panels too, which wait for the drag to end)
    requestAnimationFrame(() => {
      if (token !== held.token) return;
      held.drawing = false;
      // an answer held back meanwhile: drawn now rather than at the next answer's arrival
      if (held.patch) setDist(held.patch);
    });
  }

  /** The answer held back, drawn after all: the latest request failed, and the panels must agree. */
  function releaseHeld() {
    if (held.patch) setDist(held.patch);
    store.set({ settledDecision: store.get("decision") });
  }

  async function fetchDistribution() {
    const s = store.get();
    if (!s.agentInfo || !currentState(s)) return;
    const seq = ++flight.seq;
    const agentId = s.agentInfo.id;
    const stateId = s.state;
    const sent = s.utility;
    const asked = { agent: agentId, state: stateId, accrued: s.accrued, t: s.t ?? 0, learner: s.learner ?? null, utility: sent };
    store.set({ busy: true, distError: null });
    clearTimeout(timelineTimer);
    const body = distributionBody(s);
    const comparePromise = s.compare ? fetchCompare(s, body) : Promise.resolve(null);
    let dist;
    try {
      dist = await api.postDistribution(agentId, body);
    } catch (error) {
      await comparePromise;
      const now = store.get();
      const typed = typedTrial && typedTrial.text === sent && now.utility === sent;
      if (typed && error instanceof ApiError && error.status === 422 && String(error.field || "").startsWith("utility")) {
        // A typed spec the backend refuses: say why, and keep the view (and the link) as it was.
        store.set({ utility: typedTrial.utility, utilitySpec: typedTrial.utilitySpec, distError: { asked, text: detailOf(error) } });
        typedTrial = null;
        if (!flight.pending) {
          releaseHeld();
          store.set({ busy: false, ready: "error" });
        }
        showDistributionError(error, "", "utility");
        return;
      }
      if (!flight.pending) {
        releaseHeld();
        store.set({ busy: false, ready: "error", distError: { asked, text: detailOf(error) } });
        showDistributionError(error, "distribution", "distribution");
      }
      return;
    }
    const compare = await comparePromise;
    return () => showDistribution(seq, asked, dist, compare);
  }

  /**
   * Draw an answer (refresh() calls this once the follow-up, if any, has left). Edits of the same view are
   * drawn as they come, for live feedback: the cheap panels (`decision`: the summary, its verdict, the
   * paths) and the heatmaps (`dist`) on every answer, an answer held while the previous one is drawn;
   * the marginals (`settledDecision`) on the latest one only.
   */
  function showDistribution(seq, asked, dist, compare) {
    const now = store.get();
    const sent = asked.utility;
    // Another agent or state was chosen meanwhile: this answer belongs to a view that is gone (the pending
    // follow-up draws the new one).
    if (now.agent !== asked.agent || now.state !== asked.state) {
      held.patch = null;
      return;
    }
    clearMessage("distribution");
    const decision = decisionPart(dist);
    const patch = {};
    if (!now.decision || JSON.stringify(now.decision) !== JSON.stringify(decision)) patch.decision = decision;
    if (now.utility === sent) {
      // The answer is for the utility asked now: the form shows what the backend parsed, the link its spec.
      if (typedTrial && typedTrial.text === sent) {
        typedTrial = null;
        clearMessage("utility");
      }
      if (!sameUtility(now.utilityParsed, dist.utility)) patch.utilityParsed = dist.utility;
      if (typeof sent !== "string") patch.utilitySpec = dist.utility_spec;
    }
    const distPatch = { dist, compareDist: compare, drawnFor: asked };
    const latest = !superseded(seq);
    if (latest) patch.settledDecision = patch.decision ?? now.decision;
    store.set(patch);
    if (latest || !held.drawing) setDist(distPatch);
    else held.patch = distPatch; // replaced by a newer answer, or drawn if the latest request fails
    if (!latest) return; // neither the timeline nor the ready signal for an answer already superseded
    // Published once every panel has drawn it, and only for the latest request: what is drawn is then
    // the view in the URL (tests and users may rely on it from here on). Not awaited: the next request
    // need not wait for plotly.
    store.idle().then(() => {
      if (superseded(seq)) return;
      store.set({ busy: false, ready: String(seq) });
      // The timeline scores its snapshots with the utility shown (it holds the start state's only: it says
      // so); asked once the panels are drawn, since its answer is large to read and draw.
      // Once the view has stayed put for TIMELINE_QUIET_MS: not in the middle of a drag (a request sent
      // meanwhile cancels it, and its own answer asks again).
      const tl = store.get().timeline;
      if (tl && !sameTimelineAsk(timelineWanted(store.get()), tl.asked)) {
        clearTimeout(timelineTimer);
        timelineTimer = setTimeout(() => {
          if (!store.get("busy")) loadTimeline();
        }, TIMELINE_QUIET_MS);
      }
    });
  }

  async function fetchCompare(s, body) {
    const { agent, learner } = s.compare;
    if (!s.agents.some((a) => a.id === agent)) return { error: `compare: agent ${agent} not found` };
    try {
      return await api.postDistribution(agent, { ...body, learner: learner ?? null, include_probs: false });
    } catch (error) {
      return { error: `compare with ${agent}: ${error.detail || error.message}` };
    }
  }

  // ------------------------------------------------------------------ policy map

  function setPolicy(on) {
    store.set({ policy: Boolean(on) });
    refreshPolicy();
  }

  /**
   * With "policy map" on: the greedy action at every listed state against the oracle (POST /policy), under
   * the utility the backend parsed for the distribution drawn; asked again only when the agent, that
   * utility or the learner changed.
   */
  async function refreshPolicy() {
    const s = store.get();
    if (!s.policy || !s.agentInfo) {
      if (s.policyMap) store.set({ policyMap: null });
      return;
    }
    if (!s.decision || s.decision.agent !== s.agentInfo.id) return; // asked once the distribution is drawn
    const body = { utility: s.decision.utility, learner: s.learner ?? null };
    const key = JSON.stringify([s.agentInfo.id, body]);
    if (s.policyMap?.key === key) return; // drawn, or on its way
    store.set({ policyMap: { key, agent: s.agentInfo.id, map: null } });
    let map;
    try {
      map = await api.postPolicy(s.agentInfo.id, body);
    } catch (error) {
      if (store.get("policyMap")?.key === key) store.set({ policyMap: null }); // asked again on the next change
      showError(error, "policy map", "policy");
      return;
    }
    if (store.get("policyMap")?.key !== key) return; // the view moved on meanwhile
    clearMessage("policy");
    store.set({ policyMap: { key, agent: s.agentInfo.id, map } });
  }

  store.subscribe(["decision", "learner"], () => {
    refreshPolicy(); // not part of the page's idle(): the map is asked for, not drawn, here
  });

  // ------------------------------------------------------------------ parameter sweep

  /** Run a sweep: {param, from, to, n, param2, from2, to2, n2} (param2 null: a line). */
  async function runSweep(wanted) {
    const values = sweepValues(wanted.from, wanted.to, wanted.n);
    const values2 = wanted.param2 ? sweepValues(wanted.from2, wanted.to2, wanted.n2) : null;
    if (!wanted.param || !values || (wanted.param2 && !values2)) {
      showMessage("sweep: give a parameter, finite from/to and 2..101 values (for each parameter of a map)", "error", "sweep");
      return;
    }
    const s = store.get();
    if (!s.agentInfo || !currentState(s)) return;
    const { param, param2 } = wanted;
    const body = { state: currentState(s).state, accrued: s.accrued, t: s.t ?? 0, utility: s.utility,
      learner: s.learner ?? null, param, values, ...(param2 ? { param2, values2 } : {}) };
    const key = sweepKey(s, param, param2);
    const seq = ++sweepSeq;
    store.set({ sweepRunning: true });
    try {
      const sweep = await api.postSweep(s.agentInfo.id, body);
      if (seq !== sweepSeq) return; // the agent changed, or a newer sweep was asked
      clearMessage("sweep");
      // in the link: opening it runs the same sweep again
      const sweepView = { param, from: wanted.from, to: wanted.to, n: values.length, param2: param2 || null,
        from2: param2 ? wanted.from2 : null, to2: param2 ? wanted.to2 : null, n2: param2 ? values2.length : null };
      store.set({ sweepResult: { sweep, key, param, param2: param2 || null }, sweep: sweepView });
    } catch (error) {
      if (seq === sweepSeq) showError(error, "sweep", "sweep");
    } finally {
      if (seq === sweepSeq) store.set({ sweepRunning: false });
    }
  }

  /** A link's sweep: run it again; a parameter the utility lacks is named and dropped. */
  async function restoreSweep() {
    const s = store.get();
    const wanted = s.sweep;
    if (!wanted) return;
    const names = sweepParams(s.utilityParsed, s.utilities, s.agentInfo?.support, s.agentInfo?.conditioning).map((row) => row.name);
    const missing = [wanted.param, wanted.param2].filter((name) => name && !names.includes(name));
    if (missing.length) {
      const spec = s.utilitySpec ?? s.dist?.utility_spec ?? "";
      showMessage(`sweep ${missing.join(", ")} from the link: not a scalar parameter of ${spec}; ` +
        `choose one of ${names.join(", ") || "(none)"}`, "error", "sweep");
      store.set({ sweep: null });
      return;
    }
    await runSweep(wanted);
  }

  // ------------------------------------------------------------------ timeline

  async function loadTimeline() {
    const s = store.get();
    const seq = ++timelineSeq;
    if (!s.agentInfo?.has_timeline) {
      store.set({ timeline: null });
      return;
    }
    let timeline;
    let asked;
    try {
      // the learner that answers the view, scored with the utility it shows (its own until the first answer)
      asked = timelineWanted(s);
      timeline = await api.getTimeline(s.agentInfo.id, s.pair, asked.learner, asked.utility);
    } catch (error) {
      if (seq !== timelineSeq) return;
      store.set({ timeline: null });
      showError(error, "timeline");
      return;
    }
    if (seq !== timelineSeq) return; // asked again for another pair, learner or agent meanwhile
    store.set({ timeline: { ...timeline, asked }, timelineIndex: timeline.snapshots.length - 1 });
    // the main card answered meanwhile with another learner or utility: ask again for those
    if (!sameTimelineAsk(timelineWanted(store.get()), asked)) loadTimeline();
  }

  /** What the timeline should be asked for: the learner that answers the main card and the utility it
   * shows (the selected learner and its own utility until the first answer). */
  function timelineWanted(s) {
    const answer = s.dist && s.dist.agent === s.agentInfo?.id ? s.dist : null;
    return { learner: answer?.learner ?? s.learner ?? 0, utility: answer?.utility_spec ?? null };
  }

  function sameTimelineAsk(a, b) {
    return a.learner === b.learner && a.utility === b.utility;
  }

  function setTimelineIndex(index) {
    store.set({ timelineIndex: index });
  }

  // ------------------------------------------------------------------ 3-D view (viser)

  /** Redraw the viser scene for the distribution drawn and the chosen action; resolves to {seq, ok}. */
  async function drawViser() {
    const s = store.get();
    const dist = s.decision;
    if (!dist || !s.agentInfo || dist.agent !== s.agentInfo.id) return null;
    const action = s.action ?? dist.greedy_action ?? 0; // no greedy action (an undefined E[u]): the first
    const seq = ++view3dSeq;
    try {
      await api.postView3d({ agent: s.agentInfo.id, state: dist.state, accrued: dist.accrued, t: dist.t, utility: dist.utility,
        learner: s.learner, action });
    } catch (error) {
      showError(error, "3-D view");
      if (seq === view3dSeq) store.set({ view3d: { seq, action, ok: false } });
      return { seq, ok: false };
    }
    if (seq === view3dSeq) store.set({ view3d: { seq, action, ok: true } }); // a newer one is on its way otherwise
    return { seq, ok: true };
  }

  function setUse3d(use3d, webgl) {
    store.set({ use3d, webgl });
  }

  // ------------------------------------------------------------------ training and loading

  async function startRun(body) {
    let run;
    try {
      run = await api.startRun(body);
    } catch (error) {
      showError(error, "train");
      return;
    }
    followRun(run);
  }

  function followRun(run) {
    closeRun?.();
    const patchRun = (changes) => {
      const current = store.get("run");
      if (current?.id === run.id) store.set({ run: { ...current, ...changes } });
    };
    const setCurve = (evaluations) => {
      if (store.get("run")?.id === run.id) store.set({ runCurve: { id: run.id, evaluations } });
    };
    store.set({
      run: { id: run.id, status: run.status, stepsDone: run.steps_done ?? 0, stepsTotal: run.steps_total ?? 1,
        error: run.error ?? null, following: true, cancelling: false, resumable: false, resumeStep: null },
      runCurve: { id: run.id, evaluations: [...(run.evaluations || [])] },
    });
    closeRun = api.followRun(run.id, {
      progress: (p) => {
        if (p) patchRun({ status: "running", stepsDone: p.steps_done, stepsTotal: p.steps_total, cancelling: false });
      },
      eval: (row) => {
        if (row) setCurve([...store.get("runCurve").evaluations, row]);
      },
      done: async (info) => {
        if (info) {
          patchRun({ status: info.status, stepsDone: info.steps_done ?? 0, stepsTotal: info.steps_total ?? 1, error: info.error ?? null,
            following: false, cancelling: false, resumable: Boolean(info.resumable), resumeStep: info.resume_step ?? null });
          if (info.evaluations?.length) setCurve(info.evaluations);
          if (info.status === "failed") showMessage(`run ${info.id} failed: ${info.error}`);
        } else {
          patchRun({ following: false });
        }
        await refreshAgents();
        if (info?.agent_id) showMessage(`run ${info.id} finished: agent ${info.agent_id} is in the agent list`, "info");
      },
      error: () => patchRun({ following: false }),
    });
  }

  /**
   * A run still going when the page (re)loads is followed again: its curve replays from the event log.
   * Otherwise the latest run, when it failed (say, its server stopped while it trained) and can be resumed,
   * is shown with its curve and a Resume button.
   */
  async function followActiveRun() {
    try {
      const runs = await api.getRuns();
      const active = runs.filter((r) => r.status === "running" || r.status === "queued");
      if (active.length) {
        followRun({ ...active[active.length - 1], evaluations: [] });
        return;
      }
      const latest = runs[runs.length - 1];
      if (latest?.status === "failed" && latest.resumable && !store.get("run")) {
        store.set({
          run: { id: latest.id, status: latest.status, stepsDone: latest.steps_done, stepsTotal: latest.steps_total,
            error: latest.error, following: false, cancelling: false, resumable: true, resumeStep: latest.resume_step },
          runCurve: { id: latest.id, evaluations: [...latest.evaluations] },
        });
      }
    } catch {
      // Listing runs is a convenience here; the form still works.
    }
  }

  /** Train the run shown (failed or cancelled) on from its last checkpoint; its event log replays the curve. */
  async function resumeRun() {
    const run = store.get("run");
    if (!run?.resumable || run.following) return;
    let info;
    try {
      info = await api.resumeRun(run.id);
    } catch (error) {
      showError(error, "resume");
      return;
    }
    followRun({ ...info, evaluations: [] });
  }

  async function cancelRun() {
    const run = store.get("run");
    if (!run) return;
    try {
      await api.cancelRun(run.id);
      const current = store.get("run");
      if (current?.id === run.id) store.set({ run: { ...current, cancelling: true } });
    } catch (error) {
      showError(error, "cancel");
    }
  }

  async function refreshAgents() {
    let agents;
    try {
      agents = await api.getAgents();
    } catch (error) {
      showError(error, "agents");
      return;
    }
    store.set({ agents });
  }

  async function loadCheckpoint(path) {
    try {
      const info = await api.loadAgent(path);
      await refreshAgents();
      showMessage(`loaded ${path} as agent ${info.id}`, "info");
      await selectAgent(info.id);
    } catch (error) {
      showError(error, `load ${path}`);
    }
  }

  // ------------------------------------------------------------------ exports

  /** POST /export for the view drawn: {blob, filename}, or null (nothing drawn, or an error shown). */
  async function exportDistribution(format) {
    const s = store.get();
    if (!s.dist || !currentState(s)) return null;
    try {
      return await api.exportDistribution(s.agentInfo.id, format, distributionBody(s));
    } catch (error) {
      showError(error, `export ${format}`);
      return null;
    }
  }

  return {
    init, selectAgent, selectState, resetConditioning, setAccrued, setT, setLearner, setPair, setCompare, chooseAction,
    setToggle, setPngScale, editUtility, typeUtility, resetUtility, refresh, setPolicy, runSweep, restoreSweep,
    setTimelineIndex, drawViser, setUse3d, startRun, cancelRun, resumeRun, loadCheckpoint, exportDistribution,
    showMessage, showError, clearMessage, dismiss, currentState, asking,
  };
}
