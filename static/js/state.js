// The view state <-> the URL query string (docs/dashboard-api.md, "Page URL state").
// Pure functions: no DOM, no fetch. The utility travels as a compact spec ("dst-debt:debt=20,deadline=17")
// because it is what a person can read and edit in a shared link; JSON ({"name", "params"}) is accepted too.

/** The view with nothing chosen yet. */
export function emptyView() {
  return {
    agent: null,
    learner: null, // null: let the backend pick (trained / nearest / re-scalarised)
    state: null, // state id, "row,col"
    accrued: null, // null: the states endpoint's default for the state
    t: null,
    pair: [0, 1],
    utility: null, // {name, params}; null: the agent's own utility
    action: null,
    compare: null, // {agent, learner}
    sweep: null, // {param, from, to, n, param2, from2, to2, n2}: the parameter sweep last run (param2 null: a line)
    policy: false, // the policy map drawn on the environment
    contours: true, // the utility's level lines on the heatmaps
    truth: false, // the true distributions on the heatmaps
  };
}

function formatNumber(x) {
  // Shortest text that reads back to the same double.
  return Number.isInteger(x) ? String(x) : String(Number(x));
}

function formatValue(value) {
  if (Array.isArray(value)) return value.map(formatNumber).join(",");
  if (typeof value === "number") return formatNumber(value);
  return String(value);
}

/** {name, params} -> compact spec, the inverse of mocdqn.utilities' parser for what the page produces. */
export function toCompact(utility) {
  if (!utility) return "";
  const params = Object.entries(utility.params || {}).filter(([, v]) => v !== null && v !== undefined);
  if (utility.name === "expr") {
    const named = params.filter(([k]) => k !== "expr").map(([k, v]) => `${k}=${formatValue(v)}`);
    const source = (utility.params || {}).expr ?? "";
    return `expr:${source}` + (named.length ? `; ${named.join(", ")}` : "");
  }
  if (!params.length) return utility.name;
  return `${utility.name}:` + params.map(([k, v]) => `${k}=${formatValue(v)}`).join(",");
}

function parseNumberOrText(text) {
  const trimmed = text.trim();
  const x = Number(trimmed);
  return trimmed !== "" && Number.isFinite(x) ? x : trimmed;
}

/**
 * Compact spec -> {name, params}. "w=0.5,0.5,ideal=10,10": a token without "=" continues the previous
 * key's vector. A key with one value is a scalar; normaliseUtility() makes vector parameters lists.
 */
export function parseCompact(spec) {
  const text = String(spec).trim();
  const colon = text.indexOf(":");
  if (colon < 0) return { name: text, params: {} };
  const name = text.slice(0, colon).trim();
  const rest = text.slice(colon + 1);
  const params = {};
  if (name === "expr") {
    const semi = rest.indexOf(";");
    params.expr = (semi < 0 ? rest : rest.slice(0, semi)).trim();
    if (semi >= 0) {
      for (const part of rest.slice(semi + 1).split(/[;,]/)) {
        const eq = part.indexOf("=");
        if (eq > 0) params[part.slice(0, eq).trim()] = parseNumberOrText(part.slice(eq + 1));
      }
    }
    return { name, params };
  }
  let key = null;
  for (const token of rest.split(",")) {
    const eq = token.indexOf("=");
    if (eq > 0) {
      key = token.slice(0, eq).trim();
      params[key] = [parseNumberOrText(token.slice(eq + 1))];
    } else if (key !== null && token.trim() !== "") {
      params[key].push(parseNumberOrText(token));
    }
  }
  for (const [k, v] of Object.entries(params)) params[k] = v.length === 1 ? v[0] : v;
  return { name, params };
}

/** Make vector parameters (per the schema rows) lists of length d, scalars numbers. */
export function normaliseUtility(utility, schemaRows, d) {
  const params = { ...(utility.params || {}) };
  for (const row of schemaRows || []) {
    const value = params[row.name];
    if (row.kind === "vector" && value !== undefined && value !== null && !Array.isArray(value)) {
      params[row.name] = Array.from({ length: d }, () => Number(value));
    }
  }
  return { name: utility.name, params };
}

function parseUtility(text) {
  if (!text) return null;
  const trimmed = text.trim();
  if (trimmed.startsWith("{")) {
    try {
      const parsed = JSON.parse(trimmed);
      if (parsed && typeof parsed.name === "string") return { name: parsed.name, params: parsed.params || {} };
    } catch {
      return null;
    }
    return null;
  }
  return parseCompact(trimmed);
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
  if (view.utility) q.set("utility", toCompact(view.utility));
  if (view.action !== null && view.action !== undefined) q.set("action", String(view.action));
  if (view.compare && view.compare.agent) {
    const learner = view.compare.learner === null || view.compare.learner === undefined ? "" : view.compare.learner;
    q.set("compare", `${view.compare.agent}:${learner}`);
  }
  if (view.policy) q.set("policy", "1");
  if (view.contours === false) q.set("contours", "0");
  if (view.truth) q.set("truth", "1");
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
