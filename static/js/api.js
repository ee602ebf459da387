// Every HTTP call of the dashboard (docs/dashboard-api.md). Nothing here touches the DOM.

/** An API error carrying the backend's `detail` (and `field`) so the page can show it verbatim. */
export class ApiError extends Error {
  constructor(status, detail, field = null) {
    super(detail);
    this.name = "ApiError";
    this.status = status;
    this.detail = detail;
    this.field = field;
  }
}

async function errorFrom(response) {
  let detail = `${response.status} ${response.statusText}`;
  let field = null;
  try {
    const body = await response.json();
    if (typeof body.detail === "string") detail = body.detail;
    else if (body.detail !== undefined) detail = JSON.stringify(body.detail);
    field = body.field ?? null;
  } catch {
    // Not JSON (a proxy page, say): keep the status line.
  }
  return new ApiError(response.status, detail, field);
}

async function request(method, path, body = undefined) {
  const init = { method, headers: { Accept: "application/json" } };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, init);
  } catch (error) {
    throw new ApiError(0, `network: ${error.message} (is the server running?)`);
  }
  if (!response.ok) throw await errorFrom(response);
  if (response.status === 204) return null;
  return response.json();
}

const enc = encodeURIComponent;

export const getConfig = () => request("GET", "/api/config");
export const getUtilities = () => request("GET", "/api/utilities");
export const getEnvironments = () => request("GET", "/api/environments");
export const getAgents = () => request("GET", "/api/agents");
export const loadAgent = (path) => request("POST", "/api/agents/load", { path });
export const getStates = (agentId) => request("GET", `/api/agents/${enc(agentId)}/states`);
export const postDistribution = (agentId, body) => request("POST", `/api/agents/${enc(agentId)}/distribution`, body);
export const postSweep = (agentId, body) => request("POST", `/api/agents/${enc(agentId)}/sweep`, body);
export const postPolicy = (agentId, body) => request("POST", `/api/agents/${enc(agentId)}/policy`, body);
export const postView3d = (body) => request("POST", "/api/view3d", body);
export const startRun = (body) => request("POST", "/api/runs", body);
export const getRuns = () => request("GET", "/api/runs");
export const getRun = (runId) => request("GET", `/api/runs/${enc(runId)}`);
export const cancelRun = (runId) => request("DELETE", `/api/runs/${enc(runId)}`);
export const resumeRun = (runId) => request("POST", `/api/runs/${enc(runId)}/resume`);

export function getTimeline(agentId, pair, learner, utility = null) {
  const query = new URLSearchParams({ objectives: pair.join(",") });
  if (learner !== null && learner !== undefined) query.set("learner", String(learner));
  if (utility) query.set("utility", utility);
  return request("GET", `/api/agents/${enc(agentId)}/timeline?${query}`);
}

/** POST /export; resolves to {blob, filename} (filename from Content-Disposition when given). */
export async function exportDistribution(agentId, format, body) {
  let response;
  try {
    response = await fetch(`/api/agents/${enc(agentId)}/export?format=${enc(format)}`, {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify(body),
    });
  } catch (error) {
    throw new ApiError(0, `network: ${error.message}`);
  }
  if (!response.ok) throw await errorFrom(response);
  const disposition = response.headers.get("Content-Disposition") || "";
  const match = /filename\*?=(?:UTF-8'')?"?([^";]+)"?/i.exec(disposition);
  const filename = match ? decodeURIComponent(match[1]) : `${agentId}-distribution.${format}`;
  return { blob: await response.blob(), filename };
}

/**
 * Follow a run's server-sent events. handlers: {progress, eval, done, error}; returns a close().
 * EventSource reconnects by itself after a network blip; a `done` event closes it for good.
 */
export function followRun(runId, handlers) {
  const source = new EventSource(`/api/runs/${enc(runId)}/events`);
  const parse = (event) => {
    try {
      return JSON.parse(event.data);
    } catch {
      return null;
    }
  };
  source.addEventListener("progress", (e) => handlers.progress?.(parse(e)));
  source.addEventListener("eval", (e) => handlers.eval?.(parse(e)));
  source.addEventListener("done", (e) => {
    source.close();
    handlers.done?.(parse(e));
  });
  source.onerror = () => {
    if (source.readyState === EventSource.CLOSED) handlers.error?.(new ApiError(0, "event stream closed"));
  };
  return () => source.close();
}
