// Marginal return distributions, one subplot per objective. Pure.
import { ACTION_COLOURS, atomValues, baseLayout } from "./common.js";

/** Marginal distribution of every objective, one subplot per objective, one bar series per action. */
export function marginalsFigure(dist) {
  const values = atomValues(dist.support);
  const d = values.length;
  const data = [];
  dist.actions.forEach((action, a) => {
    if (action.legal === false) return;
    action.marginals.forEach((probs, k) => {
      data.push({
        type: "bar",
        x: values[k],
        y: probs,
        name: action.name,
        legendgroup: action.name,
        showlegend: k === 0,
        marker: { color: ACTION_COLOURS[a % ACTION_COLOURS.length] },
        xaxis: k === 0 ? "x" : `x${k + 1}`,
        yaxis: k === 0 ? "y" : `y${k + 1}`,
        hovertemplate: `${dist.objective_names[k]} = %{x}<br>P = %{y:.4f}<extra>${action.name}</extra>`,
      });
    });
  });
  const layout = baseLayout({
    title: { text: "Marginal return distributions", x: 0.02, font: { size: 14 } },
    grid: { rows: 1, columns: d, pattern: "independent", xgap: 0.12 },
    barmode: "group",
    bargap: 0.15,
    height: 300,
    legend: { orientation: "h", x: 1, xanchor: "right", y: 1.12, yanchor: "bottom" },
    margin: { l: 56, r: 16, t: 64, b: 52 },
  });
  for (let k = 0; k < d; k++) {
    const suffix = k === 0 ? "" : String(k + 1);
    layout[`xaxis${suffix}`] = { title: { text: dist.objective_names[k] } };
    layout[`yaxis${suffix}`] = { title: { text: k === 0 ? "P" : "" }, rangemode: "tozero" };
  }
  return { data, layout };
}
