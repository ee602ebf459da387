// Draws an agent's environment as SVG from the states endpoint's Layout (grid | graph | tree), lets the
// user click a state, and overlays the greedy rollout path and the oracle's optimal path.

const SVG_NS = "http://www.w3.org/2000/svg";
const CELL = 30;
const GRID_MOVES = { up: [-1, 0], down: [1, 0], left: [0, -1], right: [0, 1] };

function el(name, attrs = {}, parent = null) {
  const node = document.createElementNS(SVG_NS, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (parent) parent.appendChild(node);
  return node;
}

function title(node, text) {
  el("title", {}, node).textContent = text;
}

export const stateKey = (state) => (Array.isArray(state) ? state.join(",") : String(state));

/**
 * The state reached by `action` from `stateId`, read off the layout (used to draw a path's last move,
 * whose successor is not a step of its own). null when the layout cannot tell.
 */
export function successor(layout, stateId, action, actionNames) {
  if (layout.kind === "grid") {
    const [row, col] = stateId.split(",").map(Number);
    const move = GRID_MOVES[actionNames[action]];
    if (!move) return null;
    const r = row + move[0];
    const c = col + move[1];
    const cell = layout.cells.find((x) => x.row === r && x.col === c);
    if (r < 0 || c < 0 || r >= layout.rows || c >= layout.cols || !cell || cell.type === "rock") return stateId;
    return `${r},${c}`;
  }
  const edges = (layout.edges || []).filter((e) => String(e.from) === stateId && (e.action === undefined || e.action === action));
  if (edges.length) {
    edges.sort((x, y) => (y.prob ?? 1) - (x.prob ?? 1));
    return String(edges[0].to);
  }
  if (layout.kind === "tree") {
    const [row, index] = stateId.split(",").map(Number);
    return row < layout.depth ? `${row + 1},${2 * index + action}` : null;
  }
  return null;
}

/** Path of state ids from a list of steps ({state, action}) plus the successor of the last step. */
export function pathFromSteps(layout, steps, actionNames) {
  const ids = steps.map((s) => stateKey(s.state));
  const last = steps[steps.length - 1];
  if (last) {
    const next = successor(layout, stateKey(last.state), last.action, actionNames);
    if (next !== null && next !== ids[ids.length - 1]) ids.push(next);
  }
  return ids;
}

/** Optimal path ids from either trajectory shape of an optimum: [{state, action}] or {states, actions}. */
export function optimumPath(layout, optimum, actionNames) {
  const trajectory = optimum?.trajectory;
  if (!trajectory) return [];
  if (Array.isArray(trajectory)) return pathFromSteps(layout, trajectory, actionNames);
  const states = (trajectory.states || []).map(stateKey);
  const actions = trajectory.actions || [];
  if (states.length && actions.length >= states.length) {
    const next = successor(layout, states[states.length - 1], actions[states.length - 1], actionNames);
    if (next !== null && next !== states[states.length - 1]) states.push(next);
  }
  return states;
}

export class EnvView {
  /** container: an element to draw into; onSelect(stateId) is called when a state is clicked. */
  constructor(container, { onSelect }) {
    this.container = container;
    this.onSelect = onSelect;
    this.layout = null;
    this.states = [];
    this.positions = new Map(); // state id -> [x, y] centre
    this.svg = null;
    this.pathLayer = null;
    this.selected = null;
  }

  setEnvironment(layout, states) {
    this.layout = layout;
    this.states = states;
    this.positions.clear();
    this.container.replaceChildren();
    this.svg = el("svg", { class: "env-svg", role: "img", "aria-label": `environment (${layout.kind})` }, this.container);
    const draw = { grid: () => this.drawGrid(), graph: () => this.drawGraph(), tree: () => this.drawTree() }[layout.kind];
    if (!draw) {
      this.container.textContent = `unknown layout kind ${layout.kind}`;
      return;
    }
    draw();
    this.pathLayer = el("g", { class: "paths" }, this.svg);
    // On graphs and trees the nodes (and their labels) sit above the paths; on the grid paths go over cells.
    if (layout.kind !== "grid") for (const node of [...this.svg.querySelectorAll("g.node")]) this.svg.appendChild(node);
    this.policyLayer = el("g", { class: "policy" }, this.svg);
    this.markerLayer = el("g", { class: "markers" }, this.svg);
    this.addArrowDefs();
    if (this.selected) this.setSelected(this.selected);
  }

  addArrowDefs() {
    const defs = el("defs", {}, this.svg);
    for (const [id, colour] of [
      ["arrow-greedy", "#2563eb"],
      ["arrow-optimum", "#ea580c"],
      ["arrow-edge", "#9aa1ad"],
    ]) {
      const marker = el("marker", { id, viewBox: "0 0 10 10", refX: 8, refY: 5, markerWidth: 6, markerHeight: 6, orient: "auto-start-reverse" }, defs);
      el("path", { d: "M 0 0 L 10 5 L 0 10 z", fill: colour }, marker);
    }
  }

  selectable(node, stateId, label) {
    node.classList.add("state");
    node.dataset.state = stateId;
    node.setAttribute("tabindex", "0");
    title(node, label);
    node.addEventListener("click", () => this.onSelect(stateId));
    node.addEventListener("keydown", (e) => {
      if (e.key === "Enter" || e.key === " ") {
        e.preventDefault();
        this.onSelect(stateId);
      }
    });
  }

  drawGrid() {
    const { rows, cols, cells } = this.layout;
    this.svg.setAttribute("viewBox", `-22 -18 ${cols * CELL + 28} ${rows * CELL + 24}`);
    const byCell = new Map(cells.map((c) => [`${c.row},${c.col}`, c]));
    const stateById = new Map(this.states.map((s) => [s.id, s]));
    for (let c = 0; c < cols; c++) el("text", { x: c * CELL + CELL / 2, y: -5, class: "axis-label" }, this.svg).textContent = c;
    for (let r = 0; r < rows; r++) el("text", { x: -8, y: r * CELL + CELL / 2 + 4, class: "axis-label" }, this.svg).textContent = r;
    for (let r = 0; r < rows; r++) {
      for (let c = 0; c < cols; c++) {
        const cell = byCell.get(`${r},${c}`) || { type: "sea" };
        const id = `${r},${c}`;
        const g = el("g", { class: `cell cell-${cell.type}` }, this.svg);
        el("rect", { x: c * CELL, y: r * CELL, width: CELL, height: CELL }, g);
        if (cell.type === "treasure") {
          el("text", { x: c * CELL + CELL / 2, y: r * CELL + CELL / 2 + 4, class: "treasure-value" }, g).textContent = cell.value;
        }
        this.positions.set(id, [c * CELL + CELL / 2, r * CELL + CELL / 2]);
        const state = stateById.get(id);
        if (state) {
          this.selectable(g, id, `${state.label || id} · t=${state.t} · accrued ${JSON.stringify(state.accrued)}`);
          if (state.on_greedy_path) el("circle", { cx: c * CELL + 5, cy: r * CELL + 5, r: 2, class: "trained-path-dot" }, g);
        }
      }
    }
  }

  /** Node coordinates of graph/tree layouts scaled into a box of the given width and height. */
  scaledNodes(width, height, pad) {
    const nodes = this.layout.nodes;
    const xs = nodes.map((n) => n.x);
    const ys = nodes.map((n) => n.y);
    const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
    const sx = x1 > x0 ? (width - 2 * pad) / (x1 - x0) : 1;
    const sy = y1 > y0 ? (height - 2 * pad) / (y1 - y0) : 1;
    return new Map(nodes.map((n) => [String(n.id), [pad + (n.x - x0) * sx, pad + (n.y - y0) * sy]]));
  }

  stateIdOfNode(node) {
    const id = String(node.id);
    const match = this.states.find((s) => s.id === id || stateKey(s.state) === id);
    return match ? match.id : id;
  }

  drawEdges(scaled, { labels }) {
    const layer = el("g", { class: "edges" }, this.svg);
    for (const edge of this.layout.edges || []) {
      const a = scaled.get(String(edge.from));
      const b = scaled.get(String(edge.to));
      if (!a || !b) continue;
      const line = el("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], class: "edge", "marker-end": labels ? "url(#arrow-edge)" : "" }, layer);
      if (labels) {
        const text = edge.label ?? `a${edge.action}${edge.prob !== undefined && edge.prob < 1 ? ` p=${edge.prob}` : ""}`;
        title(line, text);
        el("text", { x: (a[0] + b[0]) / 2, y: (a[1] + b[1]) / 2 - 6, class: "edge-label" }, layer).textContent = text;
      }
    }
  }

  drawGraph() {
    const [W, H] = [520, 300];
    this.svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    const scaled = this.scaledNodes(W, H, 44);
    this.drawEdges(scaled, { labels: true });
    for (const node of this.layout.nodes) {
      const [x, y] = scaled.get(String(node.id));
      const id = this.stateIdOfNode(node);
      this.positions.set(id, [x, y]);
      const g = el("g", { class: "node" }, this.svg);
      el("circle", { cx: x, cy: y, r: 18 }, g);
      el("text", { x, y: y + 4, class: "node-label" }, g).textContent = node.label ?? node.id;
      if (this.states.some((s) => s.id === id)) this.selectable(g, id, node.label ?? id);
    }
  }

  drawTree() {
    const n = this.layout.nodes.length;
    const leaves = this.layout.nodes.filter((x) => x.leaf).length || 1;
    const [W, H] = [Math.max(560, leaves * 7), 320];
    this.svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    const scaled = this.scaledNodes(W, H, 14);
    this.drawEdges(scaled, { labels: false });
    const radius = n > 100 ? 3.2 : 6;
    for (const node of this.layout.nodes) {
      const [x, y] = scaled.get(String(node.id));
      const id = this.stateIdOfNode(node);
      this.positions.set(id, [x, y]);
      const g = el("g", { class: node.leaf ? "node leaf" : "node" }, this.svg);
      el("circle", { cx: x, cy: y, r: node.leaf ? radius * 0.8 : radius }, g);
      const label = node.leaf && node.fruit ? `leaf ${id}: fruit ${JSON.stringify(node.fruit)}` : `node ${id}`;
      if (this.states.some((s) => s.id === id)) this.selectable(g, id, label);
      else title(g, label);
    }
  }

  setSelected(stateId) {
    this.selected = stateId;
    if (!this.svg) return;
    for (const node of this.svg.querySelectorAll(".state.selected")) node.classList.remove("selected");
    const node = this.svg.querySelector(`.state[data-state="${CSS.escape(stateId)}"]`);
    if (node) node.classList.add("selected");
    this.markerLayer?.replaceChildren();
    const pos = this.positions.get(stateId);
    if (pos && this.markerLayer) {
      const r = this.layout.kind === "grid" ? CELL / 2 - 2 : this.layout.kind === "tree" ? 7 : 22;
      el("circle", { cx: pos[0], cy: pos[1], r, class: "selected-ring" }, this.markerLayer);
    }
  }

  /**
   * The policy map (POST /policy rows): per state, the greedy action, green where the oracle calls it
   * optimal and red (with the regret) where not; on the grid as the action's arrow in the cell, on
   * graphs and trees as a ring. null clears it.
   */
  setPolicy(rows, actionNames) {
    if (!this.policyLayer) return;
    this.policyLayer.replaceChildren();
    if (!rows) return;
    const glyph = { up: "↑", down: "↓", left: "←", right: "→" };
    for (const row of rows) {
      const pos = this.positions.get(row.id);
      if (!pos) continue;
      const kind = row.optimal ? "ok" : "miss";
      const greedy = actionNames[row.greedy_action] ?? `a${row.greedy_action}`;
      const best = row.optimal_actions.map((a) => actionNames[a] ?? `a${a}`).join(" or ");
      const critic = row.critic_tv === null || row.critic_tv === undefined ? "" : `; critic's TV to the truth ${Number(row.critic_tv.toPrecision(2))}`;
      const text = (row.optimal ? `${row.id}: greedy ${greedy} is optimal` : `${row.id}: greedy ${greedy}, optimal ${best} (regret ${Number(row.regret.toPrecision(3))})`) + critic;
      let mark;
      if (this.layout.kind === "grid") {
        mark = el("text", { x: pos[0] + CELL / 2 - 7, y: pos[1] + CELL / 2 - 3, class: `policy-mark ${kind}` }, this.policyLayer);
        mark.textContent = glyph[greedy] ?? greedy.slice(0, 1);
      } else {
        const r = this.layout.kind === "tree" ? (this.layout.nodes.length > 100 ? 5 : 9) : 23;
        mark = el("circle", { cx: pos[0], cy: pos[1], r, class: `policy-ring ${kind}` }, this.policyLayer);
      }
      mark.dataset.state = row.id;
      mark.dataset.optimal = String(row.optimal);
      title(mark, text);
    }
  }

  /** paths: {greedy: [state ids], optimum: [state ids]}; each drawn as an arrowed polyline. */
  setPaths({ greedy = [], optimum = [] }) {
    if (!this.pathLayer) return;
    this.pathLayer.replaceChildren();
    const offset = this.layout.kind === "grid" ? 4 : 3;
    this.drawPath(optimum, "path-optimum", "arrow-optimum", offset);
    this.drawPath(greedy, "path-greedy", "arrow-greedy", -offset);
  }

  drawPath(ids, cls, arrow, offset) {
    const points = ids.map((id) => this.positions.get(id)).filter(Boolean);
    if (points.length < 2) {
      if (points.length === 1) el("circle", { cx: points[0][0] + offset, cy: points[0][1] + offset, r: 4, class: cls }, this.pathLayer);
      return;
    }
    const text = points.map(([x, y]) => `${x + offset},${y + offset}`).join(" ");
    el("polyline", { points: text, class: cls, "marker-end": `url(#${arrow})` }, this.pathLayer);
  }
}
