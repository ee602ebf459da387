// Every objective at once: the distribution's points (a particle agent's particles, a categorical agent's
// most probable atoms) as a scatter-plot matrix, one colour per action, each point's area its probability. Pure.
import { ACTION_COLOURS, baseLayout } from "./common.js";

/** Largest marker (px) of a point holding all of an action's mass; the smallest drawn is MIN_SIZE. */
const MAX_SIZE = 26;
const MIN_SIZE = 3;

/** A plotly splom of every legal action's points over all d objectives. */
export function allObjectivesFigure(dist) {
  const names = dist.objective_names;
  const d = names.length;
  const data = [];
  dist.actions.forEach((action, a) => {
    if (action.legal === false || !action.points) return;
    const { z, w, kind } = action.points;
    const top = Math.max(...w, 1e-12);
    data.push({
      type: "splom",
      name: `${action.name} (${kind === "particles" ? `${z.length} particles` : `${z.length} atoms, P = ${action.points.shown_mass.toFixed(3)}`})`,
      dimensions: names.map((label, k) => ({ label, values: z.map((p) => p[k]) })),
      text: w.map((p) => `P = ${p.toPrecision(3)}`),
      marker: {
        color: ACTION_COLOURS[a % ACTION_COLOURS.length],
        size: w.map((p) => Math.max(MIN_SIZE, MAX_SIZE * Math.sqrt(p / top) * (kind === "particles" ? 0.35 : 1))),
        opacity: 0.55,
        line: { width: 0 },
      },
      diagonal: { visible: false },
      showupperhalf: false,
      hovertemplate: `%{xaxis.title.text} = %{x:.3f}<br>%{yaxis.title.text} = %{y:.3f}<br>%{text}<extra>${action.name}</extra>`,
    });
  });
  const side = Math.max(260, Math.min(140 * (d - 1), 720));
  const layout = baseLayout({
    title: { text: `All ${d} objectives: the points of each action's return distribution Z`, x: 0.02, font: { size: 14 } },
    height: side + 110,
    dragmode: "select",
    legend: { orientation: "h", x: 1, xanchor: "right", y: 1.04, yanchor: "bottom" },
    margin: { l: 64, r: 16, t: 72, b: 56 },
  });
  // lower triangle only: axes x1..x(d-1) against y2..yd
  for (let k = 0; k < d; k++) {
    const suffix = k === 0 ? "" : String(k + 1);
    layout[`xaxis${suffix}`] = { title: { text: names[k], font: { size: 11 } }, zeroline: false, showgrid: true };
    layout[`yaxis${suffix}`] = { title: { text: names[k], font: { size: 11 } }, zeroline: false, showgrid: true };
  }
  return { data, layout };
}
