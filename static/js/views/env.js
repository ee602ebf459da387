// The environment card's drawing (#env-view, envview.js): the states to click, the greedy rollout and the
// optimal path of the distribution drawn, the policy map's marks; and its PNG/SVG export.
import { EnvView, optimumPath, pathFromSteps } from "../envview.js";
import { downloadSvg, exportName } from "../download.js";
import { $ } from "./dom.js";

/** The saved drawing's title: whose view it is (agent, learner, state, t, accrued) and under which utility. */
function exportTitle(s) {
  const dist = [s.dist, s.decision].find((d) => d && !d.error && d.agent === s.agentInfo?.id);
  const label = s.stateById?.get(s.state)?.label || s.state;
  const learner = dist && (s.agentInfo?.learners?.length ?? 0) > 1 ? ` · learner #${dist.learner}` : "";
  const accrued = (dist?.accrued ?? s.accrued ?? []).map((x) => Number(x.toPrecision(4)));
  const names = s.agentInfo?.objectives ?? [];
  const acc = accrued.map((x, k) => `${names[k] ?? k} ${x}`).join(", ");
  return [
    `${s.agentInfo?.id ?? "environment"}${learner} · state ${label} · t = ${dist?.t ?? s.t ?? 0}${acc ? ` · accrued ${acc}` : ""}`,
    `utility ${dist?.utility_spec ?? s.utilitySpec ?? ""}`,
  ];
}

export function mountEnv(store, actions) {
  const root = $("env-view");
  const view = new EnvView(root, { onSelect: (id) => actions.selectState(id) });

  store.subscribe(["states", "state", "decision", "policyMap"], (s, changed, rev) => {
    const { states, agentInfo, decision: dist, policyMap } = s;
    if (!states || !agentInfo) return;
    const fresh = changed.has("states");
    if (fresh) view.setEnvironment(states.layout, states.states);
    if (fresh || changed.has("state")) view.setSelected(s.state);
    if ((fresh || changed.has("decision")) && dist && dist.agent === agentInfo.id) {
      view.setPaths({
        greedy: pathFromSteps(states.layout, dist.rollout?.steps || [], agentInfo.action_names),
        optimum: optimumPath(states.layout, dist.optimum, agentInfo.action_names),
      });
    }
    if (fresh || changed.has("policyMap")) {
      const map = policyMap?.agent === agentInfo.id ? policyMap.map : null;
      if (map) view.setPolicy(map.states, map.action_names);
      else if (!policyMap) view.setPolicy(null);
    }
    root.dataset.rendered = String(rev);
  });

  for (const button of document.querySelectorAll("#env-export button")) {
    button.addEventListener("click", () => {
      const svg = root.querySelector("svg");
      if (!svg) return;
      const s = store.get();
      const policy = Boolean(s.policyMap?.map && root.querySelector(".policy [data-state]"));
      downloadSvg(svg, button.dataset.export, { scale: s.pngScale, filename: exportName(s, policy ? "environment-policy" : "environment"),
        title: exportTitle(s), legend: view.legend() }).catch((error) => actions.showError(error, "export"));
    });
  }
}
