// The 3-D view without viser: a plotly 3-D figure, or SVG projections without WebGL. Pure.
import { atomIndex, atomValues, baseLayout, HEAT_SCALE } from "./common.js";

/**
 * Plotly 3-D fallback when WebGL is missing for viser: 3 objectives -> atoms as points sized and coloured
 * by probability (needs `probs`, atoms in C order over the support); 2 objectives -> probability surface.
 */
export function view3dFigure(dist, a) {
  const action = dist.actions[a];
  const names = dist.objective_names;
  const title = { text: `3-D view: ${action.name}`, x: 0.02, font: { size: 14 } };
  if (names.length >= 3 && action.probs) {
    const values = atomValues(dist.support);
    const n = dist.support.n_atoms;
    const points = { x: [], y: [], z: [], p: [] };
    const peak = Math.max(...action.probs);
    action.probs.forEach((p, k) => {
      if (p <= 1e-4 * peak) return;
      const index = atomIndex(k, n); // C order: the last objective varies fastest
      points.x.push(values[0][index[0]]);
      points.y.push(values[1][index[1]]);
      points.z.push(values[2][index[2]]);
      points.p.push(p);
    });
    return {
      data: [
        {
          type: "scatter3d",
          mode: "markers",
          x: points.x,
          y: points.y,
          z: points.z,
          marker: {
            size: points.p.map((p) => 3 + 18 * Math.sqrt(p / peak)),
            color: points.p,
            colorscale: HEAT_SCALE,
            colorbar: { title: { text: "P" } },
            opacity: 0.85,
          },
          hovertemplate: `${names[0]} %{x}<br>${names[1]} %{y}<br>${names[2]} %{z}<br>P %{marker.color:.4f}<extra></extra>`,
        },
      ],
      layout: baseLayout({
        title,
        height: 420,
        scene: { xaxis: { title: { text: names[0] } }, yaxis: { title: { text: names[1] } }, zaxis: { title: { text: names[2] } } },
      }),
    };
  }
  const [i, j] = dist.pair;
  return {
    data: [
      {
        type: "surface",
        x: dist.axes[1],
        y: dist.axes[0],
        z: action.joint,
        colorscale: HEAT_SCALE,
        colorbar: { title: { text: "P" } },
      },
    ],
    layout: baseLayout({
      title,
      height: 420,
      scene: { xaxis: { title: { text: names[j] } }, yaxis: { title: { text: names[i] } }, zaxis: { title: { text: "P" } } },
    }),
  };
}

/**
 * Fallback without WebGL (no viser, no plotly 3-D): the distribution as bubbles in every pair of objectives
 * (SVG only). With all atom probabilities (`probs`, 3+ objectives) each pair is the exact 2-D marginal;
 * otherwise the one pair of the joint heatmap is shown.
 */
export function projectionsFigure(dist, a) {
  const action = dist.actions[a];
  const names = dist.objective_names;
  const panels = [];
  if (action.probs && names.length >= 3) {
    const values = atomValues(dist.support);
    const n = dist.support.n_atoms;
    for (let k = 0; k < names.length; k++) {
      for (let l = k + 1; l < names.length && panels.length < 3; l++) {
        const mass = new Map();
        action.probs.forEach((p, atom) => {
          if (p <= 0) return;
          const index = atomIndex(atom, n);
          const key = `${index[k]},${index[l]}`;
          mass.set(key, (mass.get(key) || 0) + p);
        });
        const points = [...mass.entries()].map(([key, p]) => {
          const [ik, il] = key.split(",").map(Number);
          return { x: values[l][il], y: values[k][ik], p };
        });
        panels.push({ xName: names[l], yName: names[k], points });
      }
    }
  } else {
    const points = [];
    action.joint.forEach((row, r) => row.forEach((p, c) => p > 0 && points.push({ x: dist.axes[1][c], y: dist.axes[0][r], p })));
    panels.push({ xName: names[dist.pair[1]], yName: names[dist.pair[0]], points });
  }
  const peak = Math.max(1e-12, ...panels.flatMap((panel) => panel.points.map((pt) => pt.p)));
  const data = panels.map((panel, m) => {
    const kept = panel.points.filter((pt) => pt.p > 1e-3 * peak);
    return {
      type: "scatter",
      mode: "markers",
      x: kept.map((pt) => pt.x),
      y: kept.map((pt) => pt.y),
      xaxis: m === 0 ? "x" : `x${m + 1}`,
      yaxis: m === 0 ? "y" : `y${m + 1}`,
      marker: {
        size: kept.map((pt) => 3 + 15 * Math.sqrt(pt.p / peak)),
        opacity: 0.85,
        color: kept.map((pt) => pt.p),
        colorscale: HEAT_SCALE,
        cmin: 0,
        cmax: peak,
        showscale: m === 0,
        colorbar: { title: { text: "P" }, thickness: 12 },
        line: { width: 0 },
      },
      hovertemplate: `${panel.xName} %{x}<br>${panel.yName} %{y}<br>P %{marker.color:.4f}<extra></extra>`,
      showlegend: false,
    };
  });
  const layout = baseLayout({
    title: { text: `${action.name}: probability mass in each pair of objectives`, x: 0.02, font: { size: 14 } },
    grid: { rows: 1, columns: panels.length, pattern: "independent", xgap: 0.15 },
    height: 360,
  });
  panels.forEach((panel, m) => {
    const suffix = m === 0 ? "" : String(m + 1);
    layout[`xaxis${suffix}`] = { title: { text: panel.xName } };
    layout[`yaxis${suffix}`] = { title: { text: panel.yName } };
  });
  return { data, layout };
}
