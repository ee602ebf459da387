// Controls for one utility: a family selector and one slider + number input per parameter, built from the
// schemas of GET /api/utilities. It only reports edits (onChange(utility)); the caller decides when to fetch.

/**
 * A slider step of 1, 2, 2.5 or 5 x 10^k: the coarsest that still gives at least 50 positions over the
 * range (a deadline over 10..25 steps by 0.25, so 14.5 and 17.5 are positions; a debt over 5..23.7 too).
 */
export function niceStep(lo, hi) {
  const span = Math.abs(hi - lo) || 1;
  const power = 10 ** Math.floor(Math.log10(span / 50));
  const steps = [5, 2.5, 2, 1, 0.5].map((m) => m * power);
  return steps.find((step) => span / step >= 50 - 1e-9) ?? power / 2;
}

/**
 * Per objective: whether its returns are whole numbers, as far as the page can tell. They are on an
 * undiscounted objective (gamma 1) whose accrued rewards at every listed state are whole (the DST's time,
 * -1 a step); not where one is not (the DST's treasures), nor before the states are known.
 */
export function wholeObjectives(agentInfo, states) {
  const listed = states?.states || [];
  return (agentInfo?.gamma || []).map((g, k) => g === 1 && listed.length > 0
    && listed.every((st) => Number.isFinite(st.accrued?.[k]) && Math.abs(st.accrued[k] - Math.round(st.accrued[k])) < 1e-6));
}

/**
 * The slider step of a scalar parameter: 1 for a threshold on whole returns (a deadline against the steps
 * taken: outcomes change sides only at whole values), else null (niceStep over the range).
 */
export function wholeStep(row, whole) {
  const th = row?.threshold;
  return th && Math.abs(th.sign) === 1 && whole?.[th.objective] ? 1 : null;
}

/** The value shown for a vector parameter the utility leaves at its d-dependent default. */
export function vectorGuess(row, d) {
  const doc = row.default_doc || "";
  if (Array.isArray(row.default) && row.default.length === d) return row.default.slice();
  if (/^w_j ~ 2\^/.test(doc)) {
    const raw = Array.from({ length: d }, (_, j) => 2 ** (d - 1 - j));
    const total = raw.reduce((a, b) => a + b, 0);
    return raw.map((x) => x / total);
  }
  if (/uniform/.test(doc)) return Array.from({ length: d }, () => 1 / d);
  const every = /^(-?[\d.]+) for every/.exec(doc);
  if (every) return Array.from({ length: d }, () => Number(every[1]));
  const [lo, hi] = row.range || [0, 1];
  return Array.from({ length: d }, () => (lo + hi) / 2);
}

/**
 * The range a control for a scalar parameter spans: for a conditioned agent's ranged parameter, exactly the
 * trained range; for a threshold, what the agent's support represents; else the schema's suggested range;
 * else one around the value.
 */
export function sliderRange(row, value, support, conditioning = null, name = row?.name) {
  return conditionedRange(conditioning, name) || thresholdSpan(row?.threshold, support) || row?.range
    || [Math.min(0, value), Math.max(1, 2 * Math.abs(value))];
}

/** [lo, hi] of parameter `name` in a conditioned agent's ranges (AgentInfo.conditioning), or null. */
export function conditionedRange(conditioning, name) {
  const range = conditioning?.ranges?.find((r) => r.name === name);
  if (!range) return null;
  return range.kind === "simplex" ? [0, 1] : [range.lo, range.hi];
}

/** "debt 5..23.7, deadline 10..25" for a conditioned agent's ranges. */
export function rangesText(conditioning) {
  return (conditioning?.ranges || []).map((r) => (r.kind === "simplex" ? `${r.name} on the simplex` : `${r.name} ${r.lo}..${r.hi}`)).join(", ");
}

/** The values of sign * r[objective] that a support {v_min, v_max} represents, or null. */
export function thresholdSpan(threshold, support) {
  if (!threshold || !support || !(threshold.objective < support.v_min.length)) return null;
  const a = threshold.sign * support.v_min[threshold.objective];
  const b = threshold.sign * support.v_max[threshold.objective];
  return [Math.min(a, b), Math.max(a, b)];
}

function node(tag, attrs = {}, text = null) {
  const element = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") element.className = v;
    else element.setAttribute(k, String(v));
  }
  if (text !== null) element.textContent = text;
  return element;
}

export class UtilityForm {
  /**
   * container: element to fill; utilities: GET /api/utilities rows; onChange(utility) on every edit.
   * objectiveNames labels vector entries; presets: {name: params} used when switching family
   * (the agent's own and its learners' parameters, so that switching back restores them).
   */
  constructor(container, { utilities, onChange }) {
    this.container = container;
    this.utilities = utilities;
    this.onChange = onChange;
    this.utility = null;
    this.objectiveNames = [];
    this.presets = {};
    this.whole = [];
    this.fine = false; // "fine steps": the sliders of whole-step parameters step as the others do
  }

  schemaOf(name) {
    return this.utilities.find((u) => u.name === name)?.params || [];
  }

  /**
   * Render the controls for `utility` ({name, params}); does not call onChange. `support`
   * ({v_min, v_max}, the agent's) bounds the sliders of threshold parameters (the DST debt and
   * deadline) to the returns the agent can represent; a typed value may still go beyond. `whole`
   * (wholeObjectives) gives a threshold on whole returns whole steps, and a "fine steps" box.
   */
  render(utility, objectiveNames, presets = {}, support = null, conditioning = null, whole = []) {
    this.utility = { name: utility.name, params: { ...(utility.params || {}) } };
    this.support = support;
    this.conditioning = conditioning;
    this.whole = whole;
    this.objectiveNames = objectiveNames;
    this.presets = presets;
    const d = objectiveNames.length;
    this.container.replaceChildren();

    const familyRow = node("label", { class: "field" });
    familyRow.append(node("span", { class: "field-label" }, "family"));
    const family = node("select", { id: "utility-family", "aria-label": "utility family" });
    for (const u of this.utilities) {
      const option = node("option", { value: u.name, title: u.doc || "" }, u.name);
      if (u.name === utility.name) option.selected = true;
      family.append(option);
    }
    family.addEventListener("change", () => this.switchFamily(family.value));
    familyRow.append(family);
    this.container.append(familyRow);
    const doc = this.utilities.find((u) => u.name === utility.name)?.doc;
    if (doc) this.container.append(node("p", { class: "hint" }, doc.split("\n")[0]));
    if (conditioning) {
      const inside = (conditioning.families || [conditioning.name]).includes(utility.name);
      this.container.append(node("p", { class: inside ? "hint conditioned-hint" : "hint conditioned-hint warning", id: "conditioned-ranges" },
        inside ? `Conditioned agent: every value of ${rangesText(conditioning)} is answered by the policy learned for it; the sliders span exactly these ranges.`
          : `This agent is conditioned on ${conditioning.spec}; a ${utility.name} utility is answered by re-scoring its policy at the ranges' centre.`));
    }

    for (const row of this.schemaOf(utility.name)) {
      if (row.kind === "expr") this.container.append(this.exprControl(row));
      else if (row.kind === "vector") {
        const value = this.utility.params[row.name] ?? vectorGuess(row, d);
        const group = node("fieldset", { class: "vector-param" });
        group.append(node("legend", { title: row.description }, `${row.name} — ${row.description}`));
        value.forEach((x, k) =>
          group.append(
            this.scalarControl({ ...row, rangeName: row.name }, x, objectiveNames[k] ?? `#${k}`, (v) => {
              const current = (this.utility.params[row.name] ?? vectorGuess(row, d)).slice();
              current[k] = v;
              this.utility.params[row.name] = current;
            }, `${row.name}-${k}`),
          ),
        );
        this.container.append(group);
      } else {
        const value = this.utility.params[row.name] ?? row.default ?? 0;
        this.container.append(
          this.scalarControl(row, value, row.name, (v) => {
            this.utility.params[row.name] = v;
          }, row.name),
        );
      }
    }
    if (utility.name === "expr") {
      this.container.append(this.namedNumbersControl());
      // a conditioned expr agent's ranged named numbers get sliders over their trained ranges
      const exprRanges = (conditioning?.families || []).includes("expr") ? conditioning.ranges.filter((r) => r.kind === "scalar") : [];
      for (const range of exprRanges) {
        const value = this.utility.params[range.name] ?? (range.lo + range.hi) / 2;
        this.container.append(this.scalarControl({ name: range.name, description: "named number (conditioned)", default_doc: "the range's centre" },
          value, range.name, (v) => { this.utility.params[range.name] = v; }, range.name));
      }
      // every other named number (a threshold, a deadline, a weight) gets a slider and a number field too,
      // kept in step with the named-numbers text
      const ranged = new Set(exprRanges.map((r) => r.name));
      for (const [name, value] of Object.entries(this.utility.params)) {
        if (name === "expr" || ranged.has(name) || typeof value !== "number") continue;
        this.container.append(this.scalarControl({ name, description: "named number of the expression", default_doc: String(value) },
          value, name, (v) => {
            this.utility.params[name] = v;
            const text = this.container.querySelector("#utility-named");
            if (text) text.value = Object.entries(this.utility.params).filter(([k]) => k !== "expr").map(([k, x]) => `${k}=${x}`).join(", ");
          }, name));
      }
    }
    if (this.container.querySelector("input[type=range][data-fine-step]")) this.container.append(this.fineControl());
  }

  /** "fine steps": whole-step sliders step as finely as the others (the number field takes any value). */
  fineControl() {
    const wrap = node("label", { class: "toggle", title: "the returns compared are whole numbers, so the slider steps by 1; " +
      "tick to step finer (the number field takes any value)" });
    const box = node("input", { type: "checkbox", id: "utility-fine", "aria-label": "fine slider steps" });
    box.checked = this.fine;
    box.addEventListener("change", () => {
      this.fine = box.checked;
      for (const slider of this.container.querySelectorAll("input[type=range][data-fine-step]")) {
        slider.step = this.fine ? slider.dataset.fineStep : slider.dataset.wholeStep;
      }
    });
    wrap.append(box, document.createTextNode(" fine steps"));
    return wrap;
  }

  switchFamily(name) {
    const params = { ...(this.presets[name] || {}) };
    if (name === "expr" && params.expr === undefined) params.expr = this.objectiveNames.map((_, k) => `r${k}`).join(" + ");
    this.render({ name, params }, this.objectiveNames, this.presets, this.support, this.conditioning);
    this.emit();
  }

  /** Report the edit; `live` (a slider moving) asks for it at once rather than after a pause. */
  emit({ live = false } = {}) {
    this.onChange({ name: this.utility.name, params: structuredClone(this.utility.params) }, { live });
  }

  scalarControl(row, value, label, set, key) {
    const wrap = node("div", { class: "param", title: `${row.description} (default ${row.default_doc})` });
    const [lo, hi] = sliderRange(row, value, this.support, this.conditioning, row.rangeName ?? row.name);
    wrap.append(node("span", { class: "param-name" }, label));
    const fine = niceStep(lo, hi);
    const whole = wholeStep(row, this.whole);
    // whole positions from a whole minimum (a range input counts its steps from min)
    const [min, max] = whole ? [Math.floor(Math.min(lo, value)), Math.ceil(Math.max(hi, value))] : [Math.min(lo, value), Math.max(hi, value)];
    const slider = node("input", {
      type: "range",
      min,
      max,
      step: whole && !this.fine ? whole : fine,
      value,
      "data-param": key,
      "aria-label": `${label} slider`,
      ...(whole ? { "data-whole-step": whole, "data-fine-step": fine } : {}),
    });
    const number = node("input", { type: "number", step: "any", value, "data-param": key, "aria-label": label, class: "param-number" });
    slider.addEventListener("input", () => {
      number.value = slider.value;
      set(Number(slider.value));
      this.emit({ live: true });
    });
    number.addEventListener("input", () => {
      if (number.value === "" || !Number.isFinite(Number(number.value))) return;
      const v = Number(number.value);
      if (v < Number(slider.min)) slider.min = v;
      if (v > Number(slider.max)) slider.max = v;
      slider.value = v;
      set(v);
      this.emit();
    });
    wrap.append(slider, number);
    return wrap;
  }

  exprControl(row) {
    const wrap = node("label", { class: "field" });
    wrap.append(node("span", { class: "field-label" }, "u(r) ="));
    const input = node("input", {
      type: "text",
      id: "utility-expr",
      value: this.utility.params.expr ?? "",
      spellcheck: "false",
      placeholder: "where(r1 >= 5, r0, 0)",
      title: row.description,
    });
    input.addEventListener("input", () => {
      this.utility.params.expr = input.value;
      this.emit();
    });
    wrap.append(input);
    wrap.append(node("span", { class: "hint" }, `${row.description}; objectives are r0..r${Math.max(0, this.objectiveNames.length - 1)} (${this.objectiveNames.join(", ")})`));
    return wrap;
  }

  namedNumbersControl() {
    const wrap = node("label", { class: "field" });
    wrap.append(node("span", { class: "field-label" }, "named numbers"));
    const named = Object.entries(this.utility.params).filter(([k]) => k !== "expr");
    const input = node("input", { type: "text", id: "utility-named", value: named.map(([k, v]) => `${k}=${v}`).join(", "), placeholder: "c=1, k=2" });
    input.addEventListener("input", () => {
      const params = { expr: this.utility.params.expr };
      for (const part of input.value.split(/[,;]/)) {
        const eq = part.indexOf("=");
        if (eq > 0 && Number.isFinite(Number(part.slice(eq + 1)))) params[part.slice(0, eq).trim()] = Number(part.slice(eq + 1));
      }
      this.utility.params = params;
      this.emit();
    });
    wrap.append(input);
    return wrap;
  }
}
