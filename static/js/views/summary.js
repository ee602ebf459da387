// "Decision at this state" (.summary-card): who answered, caveats, the table of actions (click a row, or
// focus it and press Enter or Space, to choose the action), the greedy action and rollout, the oracle's
// optimum and the verdict. An undefined E[u] is explained in its cell, and no greedy action, rollout or
// verdict is claimed from it. Also mounts the stale marks of every panel drawn from the answer (stale.js),
// whose banner is this card's.
import { optimumPath, pathFromSteps } from "../envview.js";
import { fmt, fmtVector } from "../plots/index.js";
import { $ } from "./dom.js";
import { mountStale } from "./stale.js";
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

/** The E[u] cell: the value, or why it is undefined (the API's explanation; its region in short). */
function utilityCell(td, action) {
  if (action.legal === false) {
    td.textContent = "–";
  } else if (action.undefined) {
    const u = action.undefined;
    td.textContent = u.where ? `undefined: ${u.where}, p = ${fmt(u.mass, 3)}` : "undefined (overflow)";
    td.title = u.text;
    td.className = "undefined-utility";
    td.dataset.undefined = u.text;
  } else {
    td.textContent = fmt(action.expected_utility);
  }
}

export function mountSummary(store, actions) {
  const card = $("actions-table").closest(".card");
  const banner = Object.assign(document.createElement("p"), { id: "stale-banner", className: "stale-banner", hidden: true });
  banner.setAttribute("role", "status");
  card.querySelector(".card-head").after(banner);
  mountStale(store);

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
    // a row with the keyboard focus keeps it across the redraw (a new answer replaces the rows)
    const focused = tbody.contains(document.activeElement) ? document.activeElement.dataset.action : null;
    tbody.replaceChildren();
    dist.actions.forEach((action, a) => {
      const tr = document.createElement("tr");
      tr.dataset.action = String(a);
      if (a === dist.greedy_action) tr.classList.add("greedy");
      if (action.legal === false) tr.classList.add("illegal");
      if (a === s.action) tr.classList.add("chosen");
      const cells = [action.name, action.legal === false ? "illegal" : fmtVector(action.expected_return), null,
        ...thresholds.map((th) => odds(th, a))];
      for (const text of cells) {
        const td = document.createElement("td");
        if (text === null) utilityCell(td, action);
        else td.textContent = text;
        tr.append(td);
      }
      // reachable by keyboard: Tab to a row, Enter or Space chooses its action
      tr.tabIndex = 0;
      tr.addEventListener("click", () => actions.chooseAction(a));
      tr.addEventListener("keydown", (e) => {
        if (e.key !== "Enter" && e.key !== " ") return;
        e.preventDefault(); // Space would scroll the page
        actions.chooseAction(a);
      });
      tbody.append(tr);
      if (focused === String(a)) tr.focus({ preventScroll: true });
    });
    const undefinedEverywhere = !dist.terminal && (dist.greedy_action === null || dist.greedy_action === undefined);

    const greedy = $("greedy-action");
    greedy.textContent = dist.terminal
      ? `none: terminal state (the learned values here are never used)`
      : undefinedEverywhere
        ? `none: ${dist.greedy_undefined || "no legal action has a defined E[u] here"}`
        : `${dist.action_names[dist.greedy_action]} (action ${dist.greedy_action})`;
    greedy.dataset.action = String(dist.greedy_action ?? "");
    greedy.dataset.undefined = undefinedEverywhere ? "true" : "false";

    const greedyIds = pathFromSteps(states.layout, dist.rollout?.steps || [], agentInfo.action_names);
    const optimumIds = optimumPath(states.layout, dist.optimum, agentInfo.action_names);
    const names = dist.objective_names;
    const rollout = dist.rollout || {};
    const greedyPath = $("greedy-path");
    greedyPath.textContent = rollout.undefined && !(rollout.steps || []).length
      ? `none: ${rollout.undefined}` // no rollout is claimed as the greedy one
      : `${pathText(greedyIds, (rollout.steps || []).length, stateById)}; return ${fmtVector(rollout.return)} ` +
        `(${names.join(", ")}), u = ${fmt(rollout.utility)}`;
    greedyPath.dataset.path = greedyIds.join(" ");
    greedyPath.dataset.actions = (rollout.steps || []).map((step) => step.action).join(",");
    const optimum = dist.optimum || {};
    $("optimum").textContent = optimum.no_exact_model
      ? `no exact model: ${dist.rollout?.note || "the environment has no model to solve"}`
      : optimum.first_action === null || optimum.first_action === undefined
        ? `u(accrued) = ${fmt(optimum.value)}: nothing left to decide`
        : `E[u] = ${fmt(optimum.value)}, first action ${dist.action_names[optimum.first_action]}, return ${fmtVector(optimum.final_return)}`;
    $("optimum").dataset.exact = optimum.no_exact_model ? "false" : "true";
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
    if (dist.greedy_undefined) {
      // no verdict drawn from an undefined E[u]: say so plainly
      attains.textContent = undefinedEverywhere
        ? "No verdict: the utility is undefined here, so there is no greedy policy to compare with the optimum."
        : `No verdict: the utility is undefined further on (${dist.greedy_undefined}).`;
      attains.className = "verdict-undefined";
    } else if (optimum.no_exact_model) {
      attains.textContent = "No verdict: this environment has no exact model (its ESR is Monte-Carlo: mocdqn evaluate).";
      attains.className = "";
    } else if (dist.attains === null || dist.attains === undefined || !Number.isFinite(policyValue)) {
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
