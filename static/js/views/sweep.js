// "Parameter sweep" (#sweep-card): the form (which parameter(s), from, to, how many values), the plot of
// POST /sweep (a line over one parameter, a map over two), its summary (stale once the view moved on),
// and its CSV.
import { downloadBlob, exportName } from "../download.js";
import { sweepCsv, sweepFigure, sweepMapFigure } from "../plots/index.js";
import { sweepKey, sweepParams } from "../sweepspec.js";
import { $, drawn, option, plotButtons, purge, react } from "./dom.js";

export function mountSweep(store, actions) {
  const plot = $("sweep-plot");
  const card = $("sweep-card");
  let applied = null; // the view's sweep (a link's, or the one last run) last put into the form

  function renderControls() {
    const s = store.get();
    if (!s.agentInfo || !s.utilityParsed) return; // a typed or linked spec: once the backend has parsed it
    const rows = sweepParams(s.utilityParsed, s.utilities, s.agentInfo.support, s.agentInfo.conditioning);
    const select = $("sweep-param");
    const select2 = $("sweep-param2");
    const wanted = s.sweep && s.sweep !== applied && rows.some((r) => r.name === s.sweep.param) ? s.sweep : null;
    const previous = wanted ? wanted.param : select.value;
    select.replaceChildren(...rows.map((row) => option(row.name, row.name, row.name === previous)));
    const previous2 = wanted ? wanted.param2 || "" : select2.value;
    select2.replaceChildren(option("", "none"), ...rows.filter((row) => row.name !== select.value)
      .map((row) => option(row.name, row.name, row.name === previous2)));
    $("sweep-form").classList.toggle("map", Boolean(select2.value));
    $("sweep-run").disabled = rows.length === 0 || s.sweepRunning;
    if (!rows.length) $("sweep-summary").textContent = "This utility has no scalar parameter to sweep.";
    if (wanted) {
      // the view's sweep fills the form (a link opened, or the sweep just run)
      applied = wanted;
      [$("sweep-from").value, $("sweep-to").value, $("sweep-n").value] = [wanted.from, wanted.to, wanted.n];
      if (wanted.param2) [$("sweep-from2").value, $("sweep-to2").value, $("sweep-n2").value] = [wanted.from2, wanted.to2, wanted.n2];
      for (const sel of [select, select2]) {
        sel.dataset.param = sel.value;
        sel.dataset.agent = s.agentInfo.id;
      }
    }
    // a parameter newly chosen (or a new agent) starts from its slider's range
    for (const [sel, from, to] of [[select, "sweep-from", "sweep-to"], [select2, "sweep-from2", "sweep-to2"]]) {
      const row = rows.find((r) => r.name === sel.value);
      if (row && (sel.dataset.param !== row.name || sel.dataset.agent !== s.agentInfo.id)) {
        [$(from).value, $(to).value] = row.span;
        sel.dataset.param = row.name;
        sel.dataset.agent = s.agentInfo.id;
      }
    }
  }

  store.subscribe(["agentInfo", "utilities", "utilityParsed", "sweep", "sweepRunning"], (_s, _changed, rev) => {
    renderControls();
    card.dataset.controls = String(rev);
  });

  function renderResult(s, rev) {
    const result = s.sweepResult;
    if (!result) {
      if (plot.dataset.points) {
        purge(plot);
        delete plot.dataset.points;
        delete plot.dataset.param;
      }
      $("sweep-csv").disabled = true;
      return drawn(plot, rev);
    }
    const { sweep, param, param2 } = result;
    const u = s.utilityParsed || s.agentInfo.utility;
    const number = (x) => (typeof x === "number" ? x : null);
    const current = number(u.params?.[param]);
    const current2 = param2 ? number(u.params?.[param2]) : null;
    const draw = react(plot, param2 ? sweepMapFigure(sweep, s.pair, [current, current2]) : sweepFigure(sweep, s.pair, current));
    plot.dataset.points = String(sweep.points.length);
    plot.dataset.param = param2 ? `${param},${param2}` : param;
    const hits = sweep.points.filter((p) => p.attains).length;
    const stale = result.key !== sweepKey(s, param, param2);
    const flagged = sweep.points.filter((p) => p.caveats.length).length;
    const outside = flagged ? `; ${flagged} point(s) lie outside what the agent's support represents` : "";
    const summary = $("sweep-summary");
    summary.dataset.stale = String(stale);
    $("sweep-csv").disabled = false;
    const prefix = stale ? "Stale (the view changed since; press Sweep). " : "";
    if (param2) {
      summary.textContent = `${prefix}The greedy policy attains the exact optimum at ${hits} of ${sweep.points.length} points of ` +
        `(${param}, ${param2})${outside}.`;
    } else {
      const switches = [];
      sweep.points.forEach((p, i) => {
        const before = sweep.points[i - 1];
        if (before && JSON.stringify(before.rollout_return) !== JSON.stringify(p.rollout_return)) switches.push(`${before.value}..${p.value}`);
      });
      summary.textContent =
        `${prefix}The greedy policy attains the exact optimum at ${hits} of ${sweep.points.length} values of ${param}; its return ` +
        `changes between ${switches.length ? switches.join(", ") : "no two neighbouring values"}${outside}.`;
    }
    return drawn(plot, rev, draw);
  }

  // The plot depends on the answer, the pair shown, the current parameter values (a marker) and, for its
  // staleness, on everything else the sweep was asked for.
  store.subscribe(["sweepResult", "pair", "utilityParsed", "agent", "state", "accrued", "t", "learner"], (s, _changed, rev) =>
    s.agentInfo ? renderResult(s, rev) : null);

  // the sweep's files are named after the decision point it was asked at, which may no longer be the view's
  function sweepName() {
    const result = store.get("sweepResult");
    if (!result) return exportName(store.get(), "sweep");
    const { sweep, param, param2 } = result;
    return exportName(store.get(), `sweep-${param2 ? `${param}-${param2}` : param}`,
      { state: sweep.state, t: sweep.t, accrued: sweep.accrued, utility: sweep.utility_spec });
  }

  $("sweep-form").addEventListener("submit", (event) => {
    event.preventDefault();
    const param2 = $("sweep-param2").value || null;
    const read = (id) => Number($(id).value);
    actions.runSweep({ param: $("sweep-param").value, from: read("sweep-from"), to: read("sweep-to"), n: read("sweep-n"),
      param2, from2: param2 ? read("sweep-from2") : null, to2: param2 ? read("sweep-to2") : null, n2: param2 ? read("sweep-n2") : null });
  });
  $("sweep-param").addEventListener("change", renderControls);
  $("sweep-param2").addEventListener("change", renderControls);
  $("sweep-csv").addEventListener("click", () => {
    const result = store.get("sweepResult");
    if (!result) return;
    downloadBlob(new Blob([sweepCsv(result.sweep)], { type: "text/csv" }), `${sweepName()}.csv`);
  });
  plotButtons(document.querySelector('.plot-buttons[data-for="sweep-plot"]'), plot, {
    name: sweepName, scale: () => store.get("pngScale"),
    onError: (error) => actions.showError(error, "export") });
}
