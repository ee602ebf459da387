// The policy bar under the environment (#policy-map, #policy-csv, #policy-summary): the toggle, the
// summary of POST /policy and its CSV. The marks themselves are drawn by the environment view.
import { downloadBlob, exportName } from "../download.js";
import { fmt, policyCsv } from "../plots/index.js";
import { $ } from "./dom.js";

export function mountPolicy(store, actions) {
  const summary = $("policy-summary");
  const hint = summary.textContent;

  store.subscribe(["policy", "policyMap", "agentInfo"], ({ policy, policyMap, agentInfo }, _changed, rev) => {
    $("policy-map").checked = Boolean(policy);
    const map = policy && policyMap?.agent === agentInfo?.id ? policyMap?.map : null;
    if (!policy || !policyMap) {
      $("policy-csv").disabled = true;
      summary.textContent = hint;
      delete summary.dataset.optimal;
      delete summary.dataset.states;
    }
    if (map) {
      $("policy-csv").disabled = false;
      const { states, optimal, worst_regret: worst, worst_state: where } = map.summary;
      const { median_critic_tv: medianTv, worst_critic_tv: worstTv, worst_critic_state: worstTvAt } = map.summary;
      summary.dataset.optimal = String(optimal);
      summary.dataset.states = String(states);
      if (map.exact_model === false) {
        summary.textContent = `Greedy action at ${states} visited states (a ring on each); no exact model to judge them by.`;
        summary.dataset.rendered = String(rev);
        return;
      }
      summary.textContent = `Greedy action optimal at ${optimal} of ${states} states (each with its listed accrued return and time)` +
        (where ? `; the largest regret, ${fmt(worst)}, at ${where}` : "") +
        (medianTv === null || medianTv === undefined ? "." : `. The critic's error on the greedy action (total variation to the true ` +
          `distribution): median ${fmt(medianTv, 2)}, largest ${fmt(worstTv, 2)} at ${worstTvAt}.`);
    }
    summary.dataset.rendered = String(rev);
  });

  $("policy-map").checked = Boolean(store.get("policy"));
  $("policy-map").addEventListener("change", () => actions.setPolicy($("policy-map").checked));
  $("policy-csv").addEventListener("click", () => {
    const s = store.get();
    const map = s.policyMap?.map;
    if (!map) return;
    const name = exportName(s, "policy", { learner: map.learner, utility: map.utility_spec });
    downloadBlob(new Blob([policyCsv(map)], { type: "text/csv" }), `${name}.csv`);
  });
}
