// What a parameter sweep asks and what it depends on. Pure: no DOM, no fetch.
import { sliderRange } from "./utilform.js";

/**
 * The scalar parameters of `utility` ({name, params}, as the backend parsed it), with the range a sweep
 * over each starts from (its slider's): [{name, value, span: [lo, hi]}].
 */
export function sweepParams(utility, utilities, support, conditioning = null) {
  if (!utility) return [];
  const schema = (utilities || []).find((x) => x.name === utility.name)?.params || [];
  const rows = schema.filter((row) => row.kind === "scalar").map((row) => {
    const value = utility.params?.[row.name] ?? row.default ?? 0;
    return { name: row.name, value, span: sliderRange(row, value, support, conditioning) };
  });
  if (utility.name === "expr") {
    for (const [name, value] of Object.entries(utility.params || {})) {
      if (name !== "expr" && typeof value === "number") rows.push({ name, value, span: sliderRange(null, value, null, conditioning, name) });
    }
  }
  return rows;
}

/**
 * What a sweep depends on besides the swept parameters (the store's view and the parsed utility): when it
 * changes, the plot is stale.
 */
export function sweepKey(state, param, param2 = null) {
  const u = state.utilityParsed || state.agentInfo?.utility || { name: null, params: {} };
  const others = { ...(u.params || {}) };
  delete others[param];
  if (param2) delete others[param2];
  return JSON.stringify([state.agent, state.state, state.accrued, state.t, state.learner, u.name, others]);
}

/** n values from lo to hi, or null when they are not finite or n is not 2..101 (as the API asks). */
export function sweepValues(lo, hi, n) {
  n = Math.round(n);
  if (![lo, hi].every(Number.isFinite) || !(n >= 2 && n <= 101)) return null;
  // rounded to 12 significant digits: 0.1 steps read back as 0.1, not 0.30000000000000004
  return Array.from({ length: n }, (_, i) => Number((lo + ((hi - lo) * i) / (n - 1)).toPrecision(12)));
}
