// The utility panel (#utility-panel): the family and parameter controls (utilform.js), the compact spec
// field and "Back to the agent's utility". The controls show the utility as the backend parsed it
// (utilityParsed); a typed spec is sent as it is, never parsed here.
import { UtilityForm, wholeObjectives } from "../utilform.js";
import { sameUtility } from "../actions.js";
import { $ } from "./dom.js";

function presetsOf(agent) {
  const presets = {};
  const add = (u) => {
    if (u && typeof u === "object" && !(u.name in presets)) presets[u.name] = u.params || {};
  };
  add(agent.utility);
  for (const l of agent.learners || []) add(l.utility);
  return presets;
}

export function mountUtility(store, actions) {
  const panel = $("utility-panel");
  const container = $("utility-form");
  let form = null;
  let shownFor = null; // the AgentInfo the controls were built for

  // the states tell which objectives' returns are whole (the sliders of thresholds on them step by 1)
  store.subscribe(["utilities", "agentInfo", "utilityParsed", "states"], ({ utilities, agentInfo, utilityParsed, states }, changed, rev) => {
    if (!agentInfo || !utilityParsed) return;
    if (!form || changed.has("utilities")) form = new UtilityForm(container, { utilities, onChange: (u, how) => actions.editUtility(u, how) });
    const fresh = shownFor !== agentInfo || changed.has("utilities") || changed.has("states") || !form.utility;
    // The user's own edit (or the backend's reading of it, while a control has the focus) is shown already.
    const editing = container.contains(document.activeElement);
    if (!fresh && (sameUtility(form.utility, utilityParsed) || editing)) return;
    form.render(utilityParsed, agentInfo.objectives, presetsOf(agentInfo), agentInfo.support, agentInfo.conditioning,
      wholeObjectives(agentInfo, states));
    shownFor = agentInfo;
    panel.dataset.rendered = String(rev);
  });

  store.subscribe(["utilitySpec"], ({ utilitySpec }, _changed, rev) => {
    const input = $("utility-spec");
    // not while the user types in it (a refused spec stays there to be corrected)
    if (document.activeElement !== input) input.value = utilitySpec ?? "";
    panel.dataset.rendered = String(rev);
  });

  $("utility-spec").addEventListener("change", (e) => actions.typeUtility(e.target.value));
  $("reset-utility").addEventListener("click", () => actions.resetUtility());
}
