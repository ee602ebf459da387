// Stale marks: the panels drawn from the /distribution answer (the decision summary and its verdict, the
// heatmaps, the environment's paths, the marginals, the Figure 2 composite) say so the moment the view the
// page asks for (agent, state, accrued, t, learner, utility) is not the one that answer was computed for:
// at once when the latest request was refused ("showing <old>; <new> is not valid: <reason>"), and after
// UPDATING_MS while a newer answer is outstanding ("updating…"), so a slider drag answered quickly does
// not flicker. Only the panels' roots are touched (data-stale, data-stale-text; CSS draws the caption).
import { sameUtility } from "../actions.js";
import { $ } from "./dom.js";

export const UPDATING_MS = 150;

/** The roots the marks go on (each panel's own ready-signal element). */
export const STALE_PANELS = [".summary-card", "#heatmaps", "#env-view", "#marginals-plot", "#composite-plot"];

/** A utility as the page holds it, in words: a typed spec as typed, a form edit as its family and parameters. */
export function utilityText(utility) {
  if (utility === null || utility === undefined) return "the learner's utility";
  if (typeof utility === "string") return utility;
  const params = Object.entries(utility.params || {}).filter(([, v]) => v !== null && v !== undefined);
  if (utility.name === "expr" && params.length === 1) return `expr:${utility.params.expr}`;
  return `${utility.name}(${params.map(([k, v]) => `${k}=${Array.isArray(v) ? `[${v.join(", ")}]` : v}`).join(", ")})`;
}

const sameUtilityAsked = (a, b) => (typeof a === "string" || typeof b === "string" ? a === b : sameUtility(a, b));

/** The view the page asks for now, in the shape of the store's `drawnFor`. */
export function askedView(s) {
  return { agent: s.agent, state: s.state, accrued: s.accrued, t: s.t ?? 0, learner: s.learner ?? null, utility: s.utility };
}

export function sameView(a, b) {
  return Boolean(a && b) && a.agent === b.agent && a.state === b.state && a.t === b.t && a.learner === b.learner &&
    JSON.stringify(a.accrued) === JSON.stringify(b.accrued) && sameUtilityAsked(a.utility, b.utility);
}

/**
 * Whether what is drawn answers what is asked: null (it does, or nothing is drawn yet), or
 * {kind: "invalid" | "updating", text}.
 */
export function staleness(s) {
  if (!s.dist) return null;
  const showing = s.dist.utility_spec ?? utilityText(s.drawnFor?.utility);
  if (s.distError) {
    return { kind: "invalid", text: `showing ${showing}; ${utilityText(s.distError.asked.utility)} is not valid: ${s.distError.text}` };
  }
  if (!sameView(askedView(s), s.drawnFor)) return { kind: "updating", text: `updating… (showing ${showing})` };
  return null;
}

export function mountStale(store) {
  let timer = null;
  const roots = () => STALE_PANELS.map((selector) => document.querySelector(selector)).filter(Boolean);

  function mark(stale) {
    for (const root of roots()) {
      if (stale) {
        root.dataset.stale = stale.kind;
        root.dataset.staleText = stale.text;
      } else {
        delete root.dataset.stale;
        delete root.dataset.staleText;
      }
    }
    const banner = $("stale-banner");
    if (banner) {
      banner.hidden = !stale;
      banner.textContent = stale ? stale.text : "";
      banner.dataset.kind = stale ? stale.kind : "";
    }
  }

  store.subscribe(["dist", "drawnFor", "distError", "agent", "agentInfo", "state", "accrued", "t", "learner", "utility"], (s) => {
    const stale = staleness(s);
    if (stale?.kind === "updating") {
      // shown only if the answer is still outstanding after UPDATING_MS (an invalid mark stays until then)
      if (document.querySelector("[data-stale='updating']")) mark(stale);
      else if (!timer) {
        timer = setTimeout(() => {
          timer = null;
          const now = staleness(store.get());
          if (now) mark(now);
        }, UPDATING_MS);
      }
      return;
    }
    clearTimeout(timer);
    timer = null;
    mark(stale);
  });
}
