// The state panel (#state-panel): the selected state, its accrued return and time (editable), and the
// pair of objectives the heatmaps show.
import { $, option } from "./dom.js";

/** Put `value` in a number input, unless the user is typing in it (or it already reads as that number). */
function showNumber(input, value, force) {
  const typing = document.activeElement === input;
  if (force || (!typing && (input.value === "" || Number(input.value) !== Number(value)))) input.value = String(value);
}

export function mountConditioning(store, actions) {
  const panel = $("state-panel");

  // the accrued inputs, one per objective: built per agent, values kept in step with the store
  store.subscribe(["agentInfo", "accrued", "t", "conditioningReset"], ({ agentInfo, accrued, t }, changed, rev) => {
    if (!agentInfo) return;
    const box = $("accrued-inputs");
    if (changed.has("agentInfo") || box.children.length !== agentInfo.objectives.length) {
      box.replaceChildren();
      agentInfo.objectives.forEach((name, k) => {
        const label = document.createElement("label");
        label.className = "field";
        const span = document.createElement("span");
        span.className = "field-label";
        span.textContent = `accrued ${name}`;
        const input = document.createElement("input");
        input.type = "number";
        input.step = "any";
        input.id = `accrued-${k}`;
        input.setAttribute("aria-label", `accrued ${name}`);
        input.addEventListener("input", () => {
          if (!Number.isFinite(Number(input.value)) || input.value === "") return;
          actions.setAccrued(k, Number(input.value));
        });
        label.append(span, input);
        box.append(label);
      });
    }
    const force = changed.has("conditioningReset") || changed.has("agentInfo");
    agentInfo.objectives.forEach((_, k) => showNumber($(`accrued-${k}`), accrued?.[k] ?? 0, force));
    showNumber($("t-input"), t ?? 0, force);
    panel.dataset.rendered = String(rev);
  });

  store.subscribe(["states", "state", "stateById"], ({ state, stateById }, _changed, rev) => {
    const s = stateById.get(state);
    $("state-label").textContent = s ? `${s.label || s.id}${s.terminal ? " (terminal)" : ""}` : "–";
    panel.dataset.rendered = String(rev);
  });

  store.subscribe(["agentInfo", "pair"], ({ agentInfo, pair }, _changed, rev) => {
    if (!agentInfo) return;
    const names = agentInfo.objectives;
    const [i, j] = pair;
    $("pair-i").replaceChildren(...names.map((n, k) => option(String(k), n, k === i)));
    $("pair-j").replaceChildren(...names.map((n, k) => option(String(k), n, k === j)));
    $("pair-i").disabled = $("pair-j").disabled = names.length <= 2;
    panel.dataset.rendered = String(rev);
  });

  $("t-input").addEventListener("input", (e) => {
    const t = Number(e.target.value);
    if (!Number.isInteger(t) || t < 0) return;
    actions.setT(t);
  });
  $("reset-conditioning").addEventListener("click", () => actions.resetConditioning());
  const pairChanged = (which) => {
    const current = store.get("pair");
    let i = Number($("pair-i").value);
    let j = Number($("pair-j").value);
    if (i === j) {
      // Keep the two axes distinct: the other selector takes the value this one left.
      if (which === "i") j = current[0];
      else i = current[1];
    }
    actions.setPair([i, j]);
  };
  $("pair-i").addEventListener("change", () => pairChanged("i"));
  $("pair-j").addEventListener("change", () => pairChanged("j"));
}
