// The agent picker (#agent-panel): which agent, which learner, and a line about the agent.
import { $, option } from "./dom.js";

export function mountAgent(store, actions) {
  const panel = $("agent-panel");

  store.subscribe(["agents", "agentInfo"], ({ agents, agentInfo }, _changed, rev) => {
    $("agent-select").replaceChildren(...agents.map((a) => option(a.id, `${a.title || a.id}`, Boolean(agentInfo && a.id === agentInfo.id))));
    panel.dataset.rendered = String(rev);
  });

  store.subscribe(["agentInfo", "learner"], ({ agentInfo: a, learner }, changed, rev) => {
    if (!a) return;
    const select = $("learner-select");
    const learners = a.learners || [];
    // a learner picked scores with its own utility (actions.setLearner); auto keeps the utility shown
    select.replaceChildren(option("", "auto: the utility shown (trained, nearest, or re-scalarised)", learner === null));
    select.title = "a learner scores with its own utility, which the utility field then shows; auto answers the utility shown";
    for (const l of learners) select.append(option(String(l.index), `#${l.index}  ${l.spec}`, learner === l.index));
    select.disabled = learners.length <= 1 && learner === null;
    if (changed.has("agentInfo")) {
      const n = learners.length || 1;
      $("agent-info").textContent =
        `${a.env}${a.map ? ` (${a.map})` : ""} · objectives ${a.objectives.join(", ")} · ${a.algorithm}` +
        ` · ${n} learner${n > 1 ? "s" : ""} · ${a.steps ?? "?"} steps · ${a.source}`;
    }
    panel.dataset.rendered = String(rev);
  });

  $("agent-select").addEventListener("change", (e) => actions.selectAgent(e.target.value));
  $("learner-select").addEventListener("change", (e) => actions.setLearner(e.target.value === "" ? null : Number(e.target.value)));
}
