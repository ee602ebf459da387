// The parameter sweep (POST /sweep): a line over one parameter, a map over two, and its CSV. Pure.
import { baseLayout, csvText, fmt, HEAT_SCALE } from "./common.js";

// One colour per outcome on the map (Tableau 10 and two more): neighbouring returns such as DST's treasures
// 20.3, 22.4 and 23.7 sit close on a continuous scale but are different outcomes, and must read apart.
export const OUTCOME_COLOURS = ["#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7",
  "#9c755f", "#bab0ac", "#1d2433", "#a0cbe8"];

/**
 * A stepped colour scale that gives each of the sorted distinct `values` its own colour of OUTCOME_COLOURS
 * over [zmin, zmax] = [first, last] (plotly interpolates within a step, never across one), or null when
 * there are more values than colours.
 */
export function outcomeScale(values) {
  if (values.length > OUTCOME_COLOURS.length) return null;
  const [lo, hi] = values.length > 1 ? [values[0], values[values.length - 1]] : [values[0] - 1, values[0] + 1];
  const at = values.map((v) => (v - lo) / (hi - lo));
  const scale = [[0, OUTCOME_COLOURS[0]]];
  for (let k = 1; k < values.length; k++) {
    const edge = (at[k - 1] + at[k]) / 2;
    scale.push([edge, OUTCOME_COLOURS[k - 1]], [edge, OUTCOME_COLOURS[k]]);
  }
  scale.push([1, OUTCOME_COLOURS[values.length - 1]]);
  return { colorscale: scale, zmin: lo, zmax: hi };
}

/**
 * A utility parameter swept at one decision point (POST /sweep): the greedy policy's exact E[u] and the
 * exact optimum per value, then, per shown objective, the return each rollout ends with. A cross marks a
 * value at which the greedy policy misses the optimum; the dashed line is the parameter's current value.
 */
export function sweepFigure(sweep, pair, current) {
  const xs = sweep.points.map((p) => p.value);
  const greedy = "#2563eb";
  const optimum = "#ea580c";
  const objectives = [...new Set(pair)];
  const rows = 1 + objectives.length;
  const missed = sweep.points.filter((p) => p.attains === false);
  const data = [
    { type: "scatter", mode: "lines+markers", name: "greedy policy", x: xs, y: sweep.points.map((p) => p.policy_value),
      line: { color: greedy, width: 2 }, marker: { size: 6 }, xaxis: "x", yaxis: "y",
      customdata: sweep.points.map((p) => [p.learner, p.answered_by, sweep.action_names[p.greedy_action] ?? "–"]),
      hovertemplate: "%{x}: E[u] = %{y:.4g}<br>learner #%{customdata[0]} (%{customdata[1]}), first %{customdata[2]}<extra></extra>" },
    { type: "scatter", mode: "lines", name: "exact optimum", x: xs, y: sweep.points.map((p) => p.optimum_value),
      line: { color: optimum, width: 2, dash: "dash" }, xaxis: "x", yaxis: "y" },
    { type: "scatter", mode: "markers", name: "misses the optimum", x: missed.map((p) => p.value), y: missed.map((p) => p.policy_value),
      marker: { symbol: "x", size: 11, color: "#d62728" }, xaxis: "x", yaxis: "y" },
  ];
  objectives.forEach((k, r) => {
    const axis = r + 2;
    data.push(
      { type: "scatter", mode: "lines+markers", name: `greedy: ${sweep.objective_names[k]}`, showlegend: false, x: xs,
        y: sweep.points.map((p) => p.rollout_return[k]), line: { color: greedy, width: 2, shape: "hv" }, marker: { size: 5 },
        xaxis: `x${axis}`, yaxis: `y${axis}` },
      { type: "scatter", mode: "lines", name: `optimum: ${sweep.objective_names[k]}`, showlegend: false, x: xs,
        y: sweep.points.map((p) => p.optimum_return[k]), line: { color: optimum, width: 2, dash: "dash", shape: "hv" },
        xaxis: `x${axis}`, yaxis: `y${axis}` },
    );
  });
  const gap = 0.08;
  const height = (1 - gap * (rows - 1)) / rows;
  const layout = baseLayout({
    title: { text: `Sweeping ${sweep.param} at state (${sweep.state.join(", ")}), t = ${sweep.t}`, x: 0.02, font: { size: 14 } },
    height: 200 + 170 * rows,
    legend: { orientation: "h", y: 1.06, x: 1, xanchor: "right" },
    shapes: current === undefined || current === null ? [] : [{ type: "line", xref: "x", x0: current, x1: current, yref: "paper", y0: 0, y1: 1,
      line: { color: "#9aa1ad", dash: "dot" } }],
  });
  for (let r = 0; r < rows; r++) {
    const suffix = r === 0 ? "" : String(r + 1);
    const top = 1 - r * (height + gap);
    layout[`xaxis${suffix}`] = { anchor: `y${suffix}`, matches: r === 0 ? undefined : "x", zeroline: false,
      title: { text: r === rows - 1 ? sweep.param : "" } };
    layout[`yaxis${suffix}`] = { domain: [top - height, top], anchor: `x${suffix}`, zeroline: false,
      title: { text: r === 0 ? "utility" : `return on ${sweep.objective_names[objectives[r - 1]]}` } };
  }
  return { data, layout };
}

/**
 * A map over two utility parameters (POST /sweep with param2): side by side, the return on the first
 * shown objective that the greedy rollout ends with and the one the exact optimum ends with, one
 * categorical colour per distinct return with a legend (a continuous scale when there are too many);
 * crosses mark the points where the greedy policy misses the optimum, a ring the current parameters.
 */
export function sweepMapFigure(sweep, pair, current = [null, null]) {
  const k = pair[0];
  const xs = sweep.values;
  const ys = sweep.values2;
  const grid = (f) => ys.map((_, r) => xs.map((_, c) => f(sweep.points[r * xs.length + c])));
  const greedyZ = grid((p) => p.rollout_return[k]);
  const optimumZ = grid((p) => p.optimum_return[k]);
  const all = [...greedyZ.flat(), ...optimumZ.flat()].filter(Number.isFinite);
  const outcomes = [...new Set(all)].sort((a, b) => a - b);
  const categorical = outcomes.length ? outcomeScale(outcomes) : null;
  const { colorscale, zmin, zmax } = categorical || { colorscale: HEAT_SCALE, zmin: Math.min(...all), zmax: Math.max(...all) };
  const name = sweep.objective_names[k];
  const heat = (z, axis, title, showscale) => ({
    type: "heatmap", x: xs, y: ys, z, zmin, zmax, colorscale, showscale: showscale && !categorical, name: title,
    xaxis: `x${axis}`, yaxis: `y${axis}`,
    colorbar: { title: { text: name, side: "right" }, thickness: 14 },
    hovertemplate: `${sweep.param} %{x}, ${sweep.param2} %{y}: ${name} %{z:.4g}<extra>${title}</extra>`,
  });
  const missed = sweep.points.filter((p) => p.attains === false);
  const data = [
    heat(greedyZ, "", "greedy rollout", false),
    heat(optimumZ, "2", "exact optimum", true),
    { type: "scatter", mode: "markers", name: "misses the optimum", x: missed.map((p) => p.value), y: missed.map((p) => p.value2),
      marker: { symbol: "x", size: 9, color: "#d62728" }, xaxis: "x", yaxis: "y" },
  ];
  if (categorical) {
    // the legend of the outcomes' colours: a square per distinct return, drawn nowhere on the axes
    outcomes.forEach((v, i) => data.push({ type: "scatter", mode: "markers", name: `${name} ${fmt(v)}`, x: [null], y: [null],
      marker: { symbol: "square", size: 12, color: OUTCOME_COLOURS[i], line: { width: 0.5, color: "#6b7280" } },
      legendgroup: "outcomes", hoverinfo: "skip", xaxis: "x", yaxis: "y" }));
  }
  if (current.every((v) => v !== null && v !== undefined)) {
    for (const axis of ["", "2"]) {
      data.push({ type: "scatter", mode: "markers", name: "current", showlegend: axis === "", x: [current[0]], y: [current[1]],
        marker: { symbol: "circle-open", size: 14, color: "#1d2433", line: { width: 2.5 } }, xaxis: `x${axis}`, yaxis: `y${axis}` });
    }
  }
  const layout = baseLayout({
    title: { text: `Return on ${name} over (${sweep.param}, ${sweep.param2}) at state (${sweep.state.join(", ")}), t = ${sweep.t}`,
      x: 0.02, font: { size: 14 } },
    height: 460,
    // the outcomes' legend is a column beside the maps (a row under them would cover the axis titles)
    legend: categorical ? { orientation: "v", x: 1.02, xanchor: "left", y: 1, yanchor: "top" } : { orientation: "h", y: -0.18 },
    xaxis: { domain: [0, 0.44], title: { text: `${sweep.param} (greedy rollout)` } },
    yaxis: { title: { text: sweep.param2 } },
    xaxis2: { domain: [0.52, 0.96], title: { text: `${sweep.param} (exact optimum)` } },
    yaxis2: { anchor: "x2", matches: "y" },
  });
  return { data, layout };
}

/** The sweep as CSV: one row per value (who answered, the greedy action, both utilities, both returns). */
export function sweepCsv(sweep) {
  const names = sweep.objective_names;
  const header = ["value", ...(sweep.param2 ? ["value2"] : []), "utility", "learner", "answered_by", "greedy_action", "policy_value", "rollout_utility", "optimum_value",
    "optimum_first_action", "attains", ...names.map((n) => `rollout_${n}`), ...names.map((n) => `optimum_${n}`), "caveats"];
  const rows = sweep.points.map((p) => [p.value, ...(sweep.param2 ? [p.value2] : []), p.utility_spec, p.learner, p.answered_by,
    sweep.action_names[p.greedy_action] ?? "", p.policy_value ?? "", p.rollout_utility ?? "", p.optimum_value ?? "",
    sweep.action_names[p.optimum_first_action] ?? "", p.attains ?? "", ...p.rollout_return, ...p.optimum_return,
    p.caveats.join(" | ")]);
  return csvText([header, ...rows]);
}
