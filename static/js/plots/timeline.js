// The training timeline: E[u] per action through the snapshots, and a snapshot as a distribution. Pure.
import { ACTION_COLOURS, baseLayout } from "./common.js";

/** Expected utility per action through the training snapshots, with the shown snapshot marked. */
export function timelineFigure(timeline, actionNames, current) {
  const data = actionNames.map((name, a) => ({
    type: "scatter",
    mode: "lines+markers",
    name,
    x: timeline.snapshots.map((s) => s.steps),
    y: timeline.snapshots.map((s) => s.actions[a]?.expected_utility ?? null),
    line: { color: ACTION_COLOURS[a % ACTION_COLOURS.length] },
    marker: { size: 4 },
  }));
  const steps = timeline.snapshots[current]?.steps;
  const layout = baseLayout({
    title: { text: "E[u] per action through training", x: 0.02, font: { size: 14 } },
    xaxis: { title: { text: "environment steps" } },
    yaxis: { title: { text: "E[u]" } },
    shapes: steps === undefined ? [] : [{ type: "line", x0: steps, x1: steps, yref: "paper", y0: 0, y1: 1, line: { color: "#d62728", dash: "dash" } }],
    height: 260,
    legend: { orientation: "h", y: -0.3 },
  });
  return { data, layout };
}

/**
 * A snapshot action's joint as rows x columns over the timeline's axes, from its cells holding mass
 * (GET /timeline's `mass`: {index: [row * columns + column], p: [P]}; every other cell 0).
 */
export function snapshotJoint(mass, rows, columns) {
  const joint = Array.from({ length: rows }, () => new Array(columns).fill(0));
  mass.index.forEach((k, n) => {
    joint[Math.floor(k / columns)][k % columns] = mass.p[n];
  });
  return joint;
}

/**
 * A timeline snapshot rendered through the same heatmap builders: a distribution-shaped object whose
 * actions carry the snapshot's joints (marginals are not part of a snapshot).
 */
export function distributionFromSnapshot(dist, timeline, index) {
  const snapshot = timeline.snapshots[index];
  const [rows, columns] = [timeline.axes[0].length, timeline.axes[1].length];
  return {
    ...dist,
    pair: timeline.pair,
    axes: timeline.axes,
    greedy_action: snapshot.greedy_action,
    actions: dist.actions.map((action, a) => ({
      ...action,
      joint: snapshotJoint(snapshot.actions[a].mass, rows, columns),
      expected_return: snapshot.actions[a].expected_return,
      expected_utility: snapshot.actions[a].expected_utility,
    })),
  };
}
