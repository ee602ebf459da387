// "Training timeline" (#timeline-card): a snapshot's heatmaps and E[u] per action through training, with
// a slider to scrub the snapshots (GET /timeline).
import { stateKey } from "../envview.js";
import { compositeFigure, distributionFromSnapshot, massBox, timelineFigure } from "../plots/index.js";
import { exportName } from "../download.js";
import { $, drawn, plotButtons, react } from "./dom.js";

export function mountTimeline(store, actions) {
  const card = $("timeline-card");
  const slider = $("timeline-slider");

  store.subscribe(["timeline", "timelineIndex", "state", "t"], ({ timeline, timelineIndex, agentInfo, state, t }, changed, rev) => {
    card.hidden = !timeline;
    if (!timeline || !agentInfo) return drawn(card, rev);
    if (changed.has("timeline")) slider.max = String(timeline.snapshots.length - 1);
    slider.value = String(timelineIndex);
    const index = Math.min(Math.max(0, timelineIndex), timeline.snapshots.length - 1);
    const snapshot = timeline.snapshots[index];
    const base = {
      objective_names: agentInfo.objectives,
      action_names: agentInfo.action_names,
      support: agentInfo.support,
      actions: agentInfo.action_names.map((name, a) => ({ action: a, name, legal: true })),
    };
    const dist = distributionFromSnapshot(base, timeline, index);
    const here = stateKey(timeline.state);
    const elsewhere = state && (state !== here || (t ?? 0) !== timeline.t);
    const scored = timeline.scored_by === "given"
      ? `E[u] under ${timeline.utility_spec} (the snapshots re-scalarised)`
      : `E[u] under learner ${timeline.learner}'s own utility, ${timeline.utility_spec}`;
    $("timeline-label").textContent = `snapshot ${index + 1} of ${timeline.snapshots.length}: ${snapshot.steps} steps · ` +
      `state ${here}, t = ${timeline.t}` +
      (elsewhere ? ` (snapshots are kept for this decision point only, not for state ${state}, t = ${t ?? 0} shown above)` : "") +
      ` · ${scored}`;
    card.dataset.utility = timeline.utility_spec;
    card.dataset.state = here;
    return drawn(card, rev, [
      react("timeline-heatmaps", compositeFigure(dist, { box: massBox(dist.actions), title: `after ${snapshot.steps} steps` })),
      react("timeline-plot", timelineFigure(timeline, agentInfo.action_names, index)),
    ]);
  });

  slider.addEventListener("input", () => actions.setTimelineIndex(Number(slider.value)));

  // named after the decision point, learner and utility the snapshots hold, not the ones the page shows
  function name(panel) {
    const s = store.get();
    const tl = s.timeline;
    if (!tl) return exportName(s, panel);
    const index = Math.min(Math.max(0, s.timelineIndex), tl.snapshots.length - 1);
    const which = panel === "timeline" ? `timeline-${tl.snapshots[index].steps}steps` : "timeline-eu";
    return exportName(s, which, { state: tl.state, t: tl.t, accrued: tl.accrued, learner: tl.learner, utility: tl.utility_spec });
  }
  for (const [id, panel] of [["timeline-heatmaps", "timeline"], ["timeline-plot", "timeline-eu"]]) {
    plotButtons(document.querySelector(`.plot-buttons[data-for="${id}"]`), id, { name: () => name(panel),
      scale: () => store.get("pngScale"), onError: (error) => actions.showError(error, "export") });
  }
}
