// The policy map (POST /policy) as CSV. Pure.
import { csvText } from "./common.js";

/** The policy map as CSV (POST /policy): per state its conditioning, greedy and optimal actions, regret,
 * the critic's total variation on the greedy action, Q* of every action. */
export function policyCsv(map) {
  const names = map.action_names;
  const prefix = map.exact_model === false ? "learned_eu_" : "q_";   // no exact model: the learned E[u], not Q*
  const header = ["state", "accrued", "t", "greedy_action", "optimal", "optimal_actions", "regret", "critic_tv", ...names.map((n) => `${prefix}${n}`)];
  const rows = map.states.map((s) => [s.id, s.accrued.join(" "), s.t, names[s.greedy_action], s.optimal,
    (s.optimal_actions || []).map((a) => names[a]).join(" "), s.regret ?? "", s.critic_tv ?? "",
    ...(s.action_values || s.expected_utility || names.map(() => null)).map((v) => v ?? "")]);
  return csvText([header, ...rows]);
}
