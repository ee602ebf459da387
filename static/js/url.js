// The view state <-> the URL query string (docs/dashboard-api.md, "Page URL state").
// Pure functions (but writeViewToUrl): no fetch. The utility travels as a compact spec
// ("dst-debt:debt=20,deadline=17") because it is what a person can read and edit in a shared link; JSON
// ({"name", "params"}) is accepted too. The compact grammar lives in the backend only (mocdqn.utilities):
// the page sends the text as it is, and writes back the spec the backend answers with (`utility_spec`).

/** The view with nothing chosen yet. */
export function emptyView() {
  return {
    agent: null,
    learner: null, // null: let the backend pick (trained / nearest / re-scalarised)
    state: null, // state id, "row,col"
    accrued: null, // null: the states endpoint's default for the state
    t: null,
    pair: [0, 1],
    utility: null, // compact spec text or {name, params}, sent as it is; null: the agent's own utility
    action: null,
    compare: null, // {agent, learner}
    sweep: null, // {param, from, to, n, param2, from2, to2, n2}: the parameter sweep last run (param2 null: a line)
    policy: false, // the policy map drawn on the environment
    contours: true, // the utility's level lines on the heatmaps
    truth: false, // the true distributions on the heatmaps
    heatmap: { full: false, log: false }, // the heatmaps over the full support (not where the mass is), log colour scale
  };
}

function formatNumber(x) {
  // Shortest text that reads back to the same double.
  return Number.isInteger(x) ? String(x) : String(Number(x));
}

/**
 * The link's utility as it is: a compact spec ("dst-debt:debt=20,deadline=17") stays the text it is (the
 * backend parses it; the page never does), JSON ({"name", "params"}) becomes that object; malformed JSON
 * is dropped.
 */
function parseUtility(text) {
  if (!text) return null;
  const trimmed = text.trim();
  if (!trimmed) return null;
  if (!trimmed.startsWith("{")) return trimmed;
  try {
    const parsed = JSON.parse(trimmed);
    if (parsed && typeof parsed.name === "string") return { name: parsed.name, params: parsed.params || {} };
  } catch {
    // dropped below
  }
  return null;
}

function parseNumberList(text) {
  if (text === null || text === "") return null;
  const values = text.split(",").map(Number);
  return values.every(Number.isFinite) ? values : null;
}

function parseInteger(text) {
  if (text === null || text === "") return null;
  const x = Number(text);
  return Number.isInteger(x) ? x : null;
}

const IDENTIFIER = /^[A-Za-z_][A-Za-z0-9_]*$/;

/** "deadline:12:22:11" -> {param, from, to, n}, or null when it is not one (n must be 2..101, as the API asks). */
function parseSweepAxis(text) {
  if (!text) return null;
  const parts = text.split(":");
  if (parts.length !== 4 || !IDENTIFIER.test(parts[0])) return null;
  const [from, to, n] = parts.slice(1).map((x) => (x.trim() === "" ? NaN : Number(x)));
  if (!Number.isFinite(from) || !Number.isFinite(to) || !Number.isInteger(n) || n < 2 || n > 101) return null;
  return { param: parts[0], from, to, n };
}

function parseSweep(q) {
  const first = parseSweepAxis(q.get("sweep"));
  if (!first) return null;
  const second = parseSweepAxis(q.get("sweep2"));
  const sweep = { ...first, param2: null, from2: null, to2: null, n2: null };
  if (second && second.param !== first.param) {
    Object.assign(sweep, { param2: second.param, from2: second.from, to2: second.to, n2: second.n });
  }
  return sweep;
}

/** URL query string -> view (unknown or malformed entries are dropped, never thrown). */
export function viewFromQuery(search) {
  const q = new URLSearchParams(search);
  const view = emptyView();
  view.agent = q.get("agent") || null;
  view.learner = parseInteger(q.get("learner"));
  view.state = q.get("state") || null;
  view.accrued = parseNumberList(q.get("accrued"));
  view.t = parseInteger(q.get("t"));
  const pair = parseNumberList(q.get("pair"));
  if (pair && pair.length === 2 && pair.every(Number.isInteger) && pair[0] !== pair[1]) view.pair = pair;
  view.utility = parseUtility(q.get("utility"));
  view.action = parseInteger(q.get("action"));
  const compare = q.get("compare");
  if (compare) {
    const colon = compare.lastIndexOf(":");
    const agent = colon > 0 ? compare.slice(0, colon) : compare;
    const learner = colon > 0 ? parseInteger(compare.slice(colon + 1)) : null;
    view.compare = { agent, learner };
  }
  view.sweep = parseSweep(q);
  view.policy = q.get("policy") === "1";
  view.contours = q.get("contours") !== "0";
  view.truth = q.get("truth") === "1";
  const heatmap = (q.get("heatmap") || "").split(",");
  view.heatmap = { full: heatmap.includes("full"), log: heatmap.includes("log") };
  return view;
}

/** view -> URL query string (without "?"), in the contract's key order. */
export function queryFromView(view) {
  const q = new URLSearchParams();
  if (view.agent) q.set("agent", view.agent);
  if (view.learner !== null && view.learner !== undefined) q.set("learner", String(view.learner));
  if (view.state) q.set("state", view.state);
  if (view.accrued) q.set("accrued", view.accrued.map(formatNumber).join(","));
  if (view.t !== null && view.t !== undefined) q.set("t", String(view.t));
  if (view.pair) q.set("pair", view.pair.join(","));
  if (view.utility) q.set("utility", typeof view.utility === "string" ? view.utility : JSON.stringify(view.utility));
  if (view.action !== null && view.action !== undefined) q.set("action", String(view.action));
  if (view.compare && view.compare.agent) {
    const learner = view.compare.learner === null || view.compare.learner === undefined ? "" : view.compare.learner;
    q.set("compare", `${view.compare.agent}:${learner}`);
  }
  if (view.policy) q.set("policy", "1");
  if (view.contours === false) q.set("contours", "0");
  if (view.truth) q.set("truth", "1");
  const heatmap = ["full", "log"].filter((flag) => view.heatmap?.[flag]);
  if (heatmap.length) q.set("heatmap", heatmap.join(","));
  const sweep = view.sweep;
  if (sweep && sweep.param) {
    q.set("sweep", [sweep.param, formatNumber(sweep.from), formatNumber(sweep.to), sweep.n].join(":"));
    if (sweep.param2) q.set("sweep2", [sweep.param2, formatNumber(sweep.from2), formatNumber(sweep.to2), sweep.n2].join(":"));
  }
  return q.toString();
}

/** Write the view into the address bar without adding a history entry. */
export function writeViewToUrl(view, win = window) {
  const query = queryFromView(view);
  const url = `${win.location.pathname}${query ? "?" + query : ""}`;
  if (url !== `${win.location.pathname}${win.location.search}`) win.history.replaceState(null, "", url);
}

/** The store keys that make up the view in the address bar (utilitySpec stands for the utility). */
export const VIEW_KEYS = ["agent", "learner", "state", "accrued", "t", "pair", "utilitySpec", "action", "compare", "sweep", "policy",
  "contours", "truth", "heatmap"];

/** Keep the address bar in step with the store's view (the utility as its compact spec). */
export function syncUrl(store, win = window) {
  store.subscribe(VIEW_KEYS, (s) => {
    writeViewToUrl({ ...s, utility: s.utilitySpec }, win);
  });
}
