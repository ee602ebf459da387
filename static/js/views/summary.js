// "Decision at this state" (.summary-card): who answered, caveats, the table of actions (click a row to
// choose the action), the greedy action and rollout, the oracle's optimum and the verdict.
import { optimumPath, pathFromSteps } from "../envview.js";
import { fmt, fmtVector } from "../plots/index.js";
import { $ } from "./dom.js";
import { answeredByText, learnerSpecOf } from "./text.js";

/** "(0, 0) → (1, 0) ×3 → …": repeated states (bumping into a wall) run-length encoded, long paths elided. */
function pathText(ids, steps, stateById) {
  if (!ids.length) return "–";
  const runs = [];
  for (const id of ids) {
    const last = runs[runs.length - 1];
    if (last && last.id === id) last.n += 1;
    else runs.push({ id, n: 1 });
  }
  const label = (id) => stateById.get(id)?.label || id;
  let parts = runs.map((r) => (r.n > 1 ? `${label(r.id)} ×${r.n}` : label(r.id)));
  if (parts.length > 24) parts = [...parts.slice(0, 10), `… ${parts.length - 20} more …`, ...parts.slice(-10)];
  return `${parts.join(" → ")} (${steps} step${steps === 1 ? "" : "s"})`;
}

export function mountSummary(store, actions) {
  const card = $("actions-table").closest(".card");

  function render(s) {
    const { decision: dist, states, stateById, agentInfo } = s;
    const answered = $("answered-by");
    answered.className = `answered-by ${dist.answered_by}`;
    answered.textContent = answeredByText(dist, learnerSpecOf(s.agents, dist));
    answered.dataset.answeredBy = dist.answered_by;
    const caveats = $("caveats");
    caveats.replaceChildren(...(dist.caveats || []).map((text) => Object.assign(document.createElement("li"), { textContent: text })));
    caveats.hidden = !(dist.caveats || []).length;

    // one column per threshold of the utility (the DST debt, the deadline): the chance of passing it,
    // learned (and true, from the exact model, in brackets)
    const thresholds = dist.thresholds || [];
    const head = $("actions-table").querySelector("thead tr");
    head.replaceChildren(...["action", "E[Z]", "E[u]", ...thresholds.map((th) => th.text)].map((text, k) => {
      const th = document.createElement("th");
      th.textContent = text;
      if (k >= 3) th.title = `probability that the episode's return passes ${thresholds[k - 3].param} = ${thresholds[k - 3].value}: ` +
        "under the learned distribution (and, in brackets, the true one)";
      return th;
    }));
    const odds = (th, a) => {
      if (th.learned[a] === null || th.learned[a] === undefined) return "–";
      const truth = th.true?.[a];
      return `${fmt(th.learned[a], 3)}${truth === null || truth === undefined ? "" : ` (${fmt(truth, 3)})`}`;
    };
    const tbody = $("actions-table").querySelector("tbody");
    tbody.replaceChildren();
    dist.actions.forEach((action, a) => {
      const tr = document.createElement("tr");
      tr.dataset.action = String(a);
      if (a === dist.greedy_action) tr.classList.add("greedy");
      if (action.legal === false) tr.classList.add("illegal");
      if (a === s.action) tr.classList.add("chosen");
      const cells = [action.name, action.legal === false ? "illegal" : fmtVector(action.expected_return),
        action.legal === false ? "–" : fmt(action.expected_utility), ...thresholds.map((th) => odds(th, a))];
      for (const text of cells) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.append(td);
      }
      tr.addEventListener("click", () => actions.chooseAction(a));
      tbody.append(tr);
    });

    const greedy = $("greedy-action");
    greedy.textContent = dist.terminal
      ? `none: terminal state (the learned values here are never used)`
      : `${dist.action_names[dist.greedy_action]} (action ${dist.greedy_action})`;
    greedy.dataset.action = String(dist.greedy_action);

    const greedyIds = pathFromSteps(states.layout, dist.rollout?.steps || [], agentInfo.action_names);
    const optimumIds = optimumPath(states.layout, dist.optimum, agentInfo.action_names);
    const names = dist.objective_names;
    const rollout = dist.rollout || {};
    const greedyPath = $("greedy-path");
    greedyPath.textContent = `${pathText(greedyIds, (rollout.steps || []).length, stateById)}; return ${fmtVector(rollout.return)} ` +
      `(${names.join(", ")}), u = ${fmt(rollout.utility)}`;
    greedyPath.dataset.path = greedyIds.join(" ");
    greedyPath.dataset.actions = (rollout.steps || []).map((step) => step.action).join(",");
    const optimum = dist.optimum || {};
    $("optimum").textContent =
      optimum.first_action === null || optimum.first_action === undefined
        ? `u(accrued) = ${fmt(optimum.value)}: nothing left to decide`
        : `E[u] = ${fmt(optimum.value)}, first action ${dist.action_names[optimum.first_action]}, return ${fmtVector(optimum.final_return)}`;
    $("optimum").dataset.value = String(optimum.value);
    const optimumPathNode = $("optimum-path");
    const trajectory = optimum.trajectory || [];
    optimumPathNode.textContent = pathText(optimumIds, (Array.isArray(trajectory) ? trajectory : trajectory.actions || []).length, stateById);
    optimumPathNode.dataset.path = optimumIds.join(" ");

    // The verdict is the API's: the greedy policy's exact E[u] over every outcome (rollout.policy_value)
    // against the optimum; the paths drawn follow the most probable outcome of each step.
    const attains = $("attains");
    const value = optimum.value;
    const policyValue = rollout.policy_value;
    const stochastic = (states.layout.edges || []).some((e) => e.prob !== undefined && e.prob < 1);
    const outcome = stochastic && Number.isFinite(rollout.utility) && rollout.utility !== policyValue
      ? ` (the path drawn is the most probable outcome, u = ${fmt(rollout.utility)})` : "";
    if (dist.attains === null || dist.attains === undefined || !Number.isFinite(policyValue)) {
      attains.textContent = "–";
      attains.className = "";
    } else if (dist.attains) {
      attains.textContent = `The greedy policy attains the exact optimum, E[u] = ${fmt(value)}${outcome}.`;
      attains.className = "verdict-ok";
    } else {
      attains.textContent = `The greedy policy misses the optimum by ${fmt(value - policyValue)} ` +
        `(E[u] = ${fmt(policyValue)} vs ${fmt(value)})${outcome}.`;
      attains.className = "verdict-miss";
    }
    attains.dataset.attains = String(dist.attains);
  }

  store.subscribe(["decision"], (s, _changed, rev) => {
    if (!s.decision || !s.states || s.decision.agent !== s.agentInfo?.id) return;
    render(s);
    card.dataset.rendered = String(rev);
  });

  store.subscribe(["action"], ({ action }) => {
    for (const tr of $("actions-table").querySelectorAll("tbody tr")) tr.classList.toggle("chosen", Number(tr.dataset.action) === action);
  });
}
