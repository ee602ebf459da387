// Comparing with another agent or learner: the "with" selector (#compare-panel) and the comparison card
// (#compare-card), laid out beside the composite (.content.comparing).
import { compositeFigure, fmt, sharedBox } from "../plots/index.js";
import { $, drawn, option, purge, react } from "./dom.js";
import { answeredByText, learnerSpecOf } from "./text.js";

export function mountCompare(store, actions) {
  const card = $("compare-card");

  store.subscribe(["agents", "agentInfo", "compare"], ({ agents, agentInfo, compare }) => {
    if (!agentInfo) return;
    const select = $("compare-select");
    select.replaceChildren(option("", "nothing"));
    for (const other of agents) {
      if (other.env !== agentInfo.env || other.objectives.length !== agentInfo.objectives.length || (other.map || "") !== (agentInfo.map || "")) continue;
      const learners = other.learners?.length ? other.learners : [{ index: null }];
      for (const l of learners) {
        const value = `${other.id}:${l.index ?? ""}`;
        const label = l.index === null || learners.length === 1 ? other.id : `${other.id} · #${l.index} ${l.spec}`;
        const chosen = Boolean(compare && compare.agent === other.id && (compare.learner ?? "") === (l.index ?? ""));
        select.append(option(value, label, chosen));
      }
    }
  });

  $("compare-select").addEventListener("change", (e) => {
    const value = e.target.value;
    if (!value) {
      actions.setCompare(null);
      return;
    }
    const colon = value.lastIndexOf(":");
    const learner = value.slice(colon + 1);
    actions.setCompare({ agent: value.slice(0, colon), learner: learner === "" ? null : Number(learner) });
  });

  // Registered before the other plots: the layout (side by side or not) is set before they draw.
  store.subscribe(["dist", "compareDist", "compare"], ({ dist, compareDist: c, compare, agentInfo }, _changed, rev) => {
    if (!dist || dist.agent !== agentInfo?.id) return null;
    const comparing = Boolean(compare && c);
    card.hidden = !comparing;
    document.querySelector(".content").classList.toggle("comparing", comparing);
    if (!comparing) return drawn(card, rev);
    const { agent, learner } = compare;
    const who = `${agent}${learner === null || learner === undefined ? "" : ` · learner #${learner}`}`;
    $("compare-label").textContent = `${who}, same state, accrued, t and utility`;
    const summary = $("compare-summary");
    if (c.error) {
      summary.className = "answered-by rescalarised";
      summary.textContent = c.error;
      purge("compare-plot");
      return drawn(card, rev);
    }
    summary.className = `answered-by ${c.answered_by}`;
    const spec = learnerSpecOf(store.get("agents"), c);
    summary.textContent =
      `${answeredByText(c, spec)} Greedy: ${c.action_names[c.greedy_action]} (here: ${dist.action_names[dist.greedy_action]}); ` +
      `E[u] ${c.actions.map((x) => `${x.name} ${fmt(x.expected_utility)}`).join(", ")}.`;
    const title = `${who}<br><sup>learner's utility ${spec ?? ""}</sup>`;
    return drawn(card, rev, react("compare-plot", compositeFigure(c, { box: sharedBox(dist, c), title, maxColumns: 2 })));
  });
}
