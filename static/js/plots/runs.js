// A training run's live learning curve. Pure.
import { ACTION_COLOURS, baseLayout } from "./common.js";

/**
 * Live learning curve: ESR as a fraction of the exact optimum, one line per learner; on an environment
 * without an exact model (every optimum null) the Monte-Carlo greedy ESR itself, with its 95 % interval.
 */
export function learningCurveFigure(evaluations, { stepsTotal = null } = {}) {
  const exact = !evaluations.some((row) => (row.learners || []).some((l) => l.optimum === null));
  const byLearner = new Map();
  for (const row of evaluations) {
    for (const learner of row.learners || []) {
      if (!byLearner.has(learner.learner)) byLearner.set(learner.learner, { x: [], y: [], ci: [], name: learner.utility });
      const series = byLearner.get(learner.learner);
      series.x.push(row.steps);
      series.y.push(exact ? learner.fraction : learner.esr);
      series.ci.push(learner.ci95 ?? 0);
    }
  }
  const data = [...byLearner.entries()].map(([index, s]) => ({
    type: "scatter",
    mode: "lines+markers",
    x: s.x,
    y: s.y,
    name: `#${index} ${typeof s.name === "string" ? s.name : JSON.stringify(s.name)}`,
    line: { color: ACTION_COLOURS[index % ACTION_COLOURS.length], width: 2 },
    marker: { size: 5 },
    ...(exact ? {} : { error_y: { type: "data", array: s.ci, visible: true, thickness: 1 } }),
  }));
  const layout = baseLayout({
    title: { text: exact ? "Learning curve: greedy ESR / exact optimum" : "Learning curve: greedy ESR (Monte-Carlo, 95 % interval; no exact model)",
      x: 0.02, font: { size: 14 } },
    xaxis: { title: { text: "environment steps" }, range: stepsTotal ? [0, stepsTotal] : undefined },
    yaxis: { title: { text: exact ? "fraction of optimum" : "greedy ESR" } },
    shapes: exact ? [{ type: "line", xref: "paper", x0: 0, x1: 1, y0: 1, y1: 1, line: { dash: "dot", color: "#9aa1ad" } }] : [],
    height: 300,
    legend: { orientation: "h", y: -0.25 },
  });
  return { data, layout };
}
