// Draws an agent's environment as SVG from the states endpoint's Layout (grid | graph | tree), lets the
// user click a state (or reach it by keyboard: the drawing is one Tab stop, the arrow keys move between
// states, Enter or Space selects), and overlays the greedy rollout path and the oracle's optimal path.
//
// Every state's hit area is at least TARGET px across on screen (WCAG 2.2 target size): the SVG is given a
// minimum width at which its smallest hit area reaches it, and scrolls inside its card when wider.

const SVG_NS = "http://www.w3.org/2000/svg";
const CELL = 30;
const GRID_MOVES = { up: [-1, 0], down: [1, 0], left: [0, -1], right: [0, 1] };
const TARGET = 26; // px: the smallest hit area on screen, a margin above WCAG's 24
const TREE_SPACING = 28; // viewBox units (drawn 1:1 or larger) between neighbouring leaves
const GRAPH_HIT = 22; // radius of a graph node's hit area (its circle is 18)
const KEY_DIRECTIONS = { ArrowUp: [0, -1], ArrowDown: [0, 1], ArrowLeft: [-1, 0], ArrowRight: [1, 0] };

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
    this.svg = el("svg", { class: `env-svg env-${layout.kind}`, role: "group",
      "aria-label": `environment (${layout.kind}): arrow keys move between states, Enter selects` }, this.container);
    const draw = { grid: () => this.drawGrid(), graph: () => this.drawGraph(), tree: () => this.drawTree(),
      embedding: () => this.drawEmbedding() }[layout.kind];
    if (!draw) {
      this.container.textContent = `unknown layout kind ${layout.kind}`;
      return;
    }
    const hitSize = draw(); // the smallest hit area, in viewBox units
    const width = Number(this.svg.getAttribute("viewBox").split(/\s+/)[2]);
    this.svg.style.minWidth = `${Math.ceil((width * TARGET) / hitSize)}px`;
    this.pathLayer = el("g", { class: "paths" }, this.svg);
    // On graphs and trees the nodes (and their labels) sit above the paths; on the grid paths go over cells.
    if (layout.kind !== "grid") for (const node of [...this.svg.querySelectorAll("g.node")]) this.svg.appendChild(node);
    this.policyLayer = el("g", { class: "policy" }, this.svg);
    // Painted above the paths and policy marks, so that an arrowhead never hides a treasure's value.
    this.labelLayer = el("g", { class: "labels" }, this.svg);
    for (const [x, y, text] of this.labels) el("text", { x, y, class: "treasure-value" }, this.labelLayer).textContent = text;
    // The selected state's mark last: above everything else.
    this.markerLayer = el("g", { class: "markers" }, this.svg);
    this.addArrowDefs();
    this.nodes = new Map([...this.svg.querySelectorAll(".state")].map((node) => [node.dataset.state, node]));
    this.setTabStop(this.selected && this.nodes.has(this.selected) ? this.selected : this.nodes.keys().next().value);
    if (layout.kind === "embedding") this.drawVisitedList();
    if (this.selected) this.setSelected(this.selected);
  }

  /**
   * A task without an exact model: its visited states as points of their 2-D embedding (the first two
   * principal components of the network's encoding of the observations), coloured by time.
   */
  drawEmbedding() {
    const [W, H, pad] = [520, 320, 16];
    this.svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    this.labels = [];
    const points = this.layout.points || [];
    const xs = points.map((p) => p.x);
    const ys = points.map((p) => p.y);
    const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
    const sx = (x) => (x1 > x0 ? pad + ((x - x0) / (x1 - x0)) * (W - 2 * pad) : W / 2);
    const sy = (y) => (y1 > y0 ? H - pad - ((y - y0) / (y1 - y0)) * (H - 2 * pad) : H / 2);
    const tMax = Math.max(1, ...points.map((p) => p.t));
    const byId = new Map(this.states.map((s) => [s.id, s]));
    const [e1, e2] = (this.layout.explained || [0, 0]).map((e) => Math.round(100 * e));
    el("text", { x: pad, y: 12, class: "embedding-axis" }, this.svg).textContent =
      `PCA of the visited observations: PC1 ${e1} %, PC2 ${e2} % of the variance; colour: time step`;
    for (const p of points) {
      const [x, y] = [sx(p.x), sy(p.y)];
      this.positions.set(p.id, [x, y]);
      const g = el("g", { class: "node embedding-point" }, this.svg);
      el("circle", { cx: x, cy: y, r: 9, class: "hit" }, g);
      const hue = 220 - Math.round((200 * p.t) / tMax);
      el("circle", { cx: x, cy: y, r: 4.5, class: "body", style: `fill: hsl(${hue} 70% 50%)` }, g);
      const state = byId.get(p.id);
      if (state) this.selectable(g, p.id, state.label);
    }
    return 18;
  }

  /** The visited states as a searchable list (by id, observation, time): the keyboard's and the search's way in. */
  drawVisitedList() {
    const box = document.createElement("div");
    box.className = "visited-list";
    const search = document.createElement("input");
    Object.assign(search, { type: "search", id: "visited-search", placeholder: "search visited states (id, numbers, t = 3)" });
    search.setAttribute("aria-label", "search the visited states");
    const list = document.createElement("select");
    Object.assign(list, { id: "visited-states", size: 8 });
    list.setAttribute("aria-label", "visited states");
    const fill = () => {
      const q = search.value.trim().toLowerCase();
      list.replaceChildren();
      for (const s of this.states) {
        if (q && !s.label.toLowerCase().includes(q) && s.id !== q) continue;
        const option = document.createElement("option");
        option.value = s.id;
        option.textContent = `${s.label} · accrued ${s.accrued.map((x) => Number(x.toPrecision(3))).join(", ")}`;
        if (s.id === this.selected) option.selected = true;
        list.append(option);
      }
      list.dataset.count = String(list.options.length);
    };
    search.addEventListener("input", fill);
    list.addEventListener("change", () => list.value && this.onSelect(list.value));
    const note = document.createElement("p");
    note.className = "visited-note";
    note.textContent = this.layout.note || "";
    box.append(note, search, list);
    this.container.append(box);
    this.visitedList = list;
    fill();
  }

  /** The one state of the drawing that Tab reaches (a roving tabindex: the others are reached by arrow keys). */
  setTabStop(stateId) {
    if (stateId === undefined || !this.nodes.has(stateId)) return;
    for (const [id, node] of this.nodes) node.setAttribute("tabindex", id === stateId ? "0" : "-1");
    this.tabStop = stateId;
  }

  /** The state nearest to `from` in a key's direction (on screen), or null: works for every layout. */
  neighbour(from, [dx, dy]) {
    const [x0, y0] = this.positions.get(from);
    let best = null;
    let bestScore = Infinity;
    for (const id of this.nodes.keys()) {
      const pos = this.positions.get(id);
      if (id === from || !pos) continue;
      const along = (pos[0] - x0) * dx + (pos[1] - y0) * dy;
      const across = Math.abs((pos[0] - x0) * dy) + Math.abs((pos[1] - y0) * dx);
      if (along <= 0 || across > 2 * along) continue; // not in that direction (a 2:1 cone)
      const score = along + 2 * across;
      if (score < bestScore) [best, bestScore] = [id, score];
    }
    return best;
  }

  focusState(stateId) {
    if (!stateId) return;
    this.setTabStop(stateId);
    this.nodes.get(stateId).focus();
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
    node.setAttribute("tabindex", "-1");
    node.setAttribute("role", "button");
    node.setAttribute("aria-label", label);
    title(node, label);
    node.addEventListener("click", () => this.onSelect(stateId));
    node.addEventListener("focus", () => this.setTabStop(stateId));
    node.addEventListener("keydown", (e) => {
      if (e.key === "Enter" || e.key === " ") {
        e.preventDefault();
        this.onSelect(stateId);
      } else if (KEY_DIRECTIONS[e.key]) {
        e.preventDefault();
        this.focusState(this.neighbour(stateId, KEY_DIRECTIONS[e.key]));
      } else if (e.key === "Home" || e.key === "End") {
        e.preventDefault();
        const ids = [...this.nodes.keys()];
        this.focusState(e.key === "Home" ? ids[0] : ids[ids.length - 1]);
      }
    });
  }

  drawGrid() {
    const { rows, cols, cells } = this.layout;
    this.svg.setAttribute("viewBox", `-22 -18 ${cols * CELL + 28} ${rows * CELL + 24}`);
    const byCell = new Map(cells.map((c) => [`${c.row},${c.col}`, c]));
    const stateById = new Map(this.states.map((s) => [s.id, s]));
    this.labels = [];
    for (let c = 0; c < cols; c++) el("text", { x: c * CELL + CELL / 2, y: -5, class: "axis-label" }, this.svg).textContent = c;
    for (let r = 0; r < rows; r++) el("text", { x: -8, y: r * CELL + CELL / 2 + 4, class: "axis-label" }, this.svg).textContent = r;
    for (let r = 0; r < rows; r++) {
      for (let c = 0; c < cols; c++) {
        const cell = byCell.get(`${r},${c}`) || { type: "sea" };
        const id = `${r},${c}`;
        const g = el("g", { class: `cell cell-${cell.type}` }, this.svg);
        el("rect", { x: c * CELL, y: r * CELL, width: CELL, height: CELL, class: "hit" }, g);
        if (cell.type === "treasure") this.labels.push([c * CELL + CELL / 2, r * CELL + CELL / 2 + 4, cell.value]);
        this.positions.set(id, [c * CELL + CELL / 2, r * CELL + CELL / 2]);
        const state = stateById.get(id);
        if (state) {
          this.selectable(g, id, `${state.label || id} · t=${state.t} · accrued ${JSON.stringify(state.accrued)}`);
          if (state.on_greedy_path) el("circle", { cx: c * CELL + 5, cy: r * CELL + 5, r: 2, class: "trained-path-dot" }, g);
        }
      }
    }
    return CELL;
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
    this.labels = [];
    this.drawEdges(scaled, { labels: true });
    for (const node of this.layout.nodes) {
      const [x, y] = scaled.get(String(node.id));
      const id = this.stateIdOfNode(node);
      this.positions.set(id, [x, y]);
      const g = el("g", { class: "node" }, this.svg);
      el("circle", { cx: x, cy: y, r: GRAPH_HIT, class: "hit" }, g);
      el("circle", { cx: x, cy: y, r: 18, class: "body" }, g);
      el("text", { x, y: y + 4, class: "node-label" }, g).textContent = node.label ?? node.id;
      if (this.states.some((s) => s.id === id)) this.selectable(g, id, node.label ?? id);
    }
    return 2 * GRAPH_HIT;
  }

  drawTree() {
    const leaves = this.layout.nodes.filter((x) => x.leaf).length || 1;
    const pad = 16;
    // Leaves TREE_SPACING apart at 1:1: a deep tree is wider than its card and scrolls inside it.
    const [W, H] = [Math.max(560, (leaves - 1) * TREE_SPACING + 2 * pad), 340];
    this.svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    const scaled = this.scaledNodes(W, H, pad);
    this.labels = [];
    this.drawEdges(scaled, { labels: false });
    const hit = TREE_SPACING / 2 - 1;
    for (const node of this.layout.nodes) {
      const [x, y] = scaled.get(String(node.id));
      const id = this.stateIdOfNode(node);
      this.positions.set(id, [x, y]);
      const g = el("g", { class: node.leaf ? "node leaf" : "node" }, this.svg);
      el("circle", { cx: x, cy: y, r: hit, class: "hit" }, g);
      el("circle", { cx: x, cy: y, r: node.leaf ? 5 : 6, class: "body" }, g);
      const label = node.leaf && node.fruit ? `leaf ${id}: fruit ${JSON.stringify(node.fruit)}` : `node ${id}`;
      if (this.states.some((s) => s.id === id)) this.selectable(g, id, label);
      else title(g, label);
    }
    return 2 * hit;
  }

  setSelected(stateId) {
    this.selected = stateId;
    if (this.visitedList && this.visitedList.value !== stateId) this.visitedList.value = stateId;
    if (!this.svg) return;
    for (const node of this.svg.querySelectorAll(".state.selected")) node.classList.remove("selected");
    const node = this.svg.querySelector(`.state[data-state="${CSS.escape(stateId)}"]`);
    if (node) node.classList.add("selected");
    if (node && this.nodes) this.setTabStop(stateId);
    this.markerLayer?.replaceChildren();
    const pos = this.positions.get(stateId);
    if (pos && this.markerLayer) {
      // around the state's policy mark (grid arrow, ring), on a white halo: visible on any colour
      const r = this.layout.kind === "grid" ? CELL / 2 - 1 : this.layout.kind === "tree" ? TREE_SPACING / 2 - 1
        : this.layout.kind === "embedding" ? 9 : 27;
      const mark = el("g", { class: "selected-mark", "data-state": stateId }, this.markerLayer);
      el("circle", { cx: pos[0], cy: pos[1], r, class: "selected-halo" }, mark);
      el("circle", { cx: pos[0], cy: pos[1], r, class: "selected-ring" }, mark);
    }
    if (node) this.reveal(node);
  }

  /** Scroll a drawing wider than its card (a deep tree) so that `node` is in sight, centred when it was not. */
  reveal(node) {
    const box = this.container.getBoundingClientRect();
    const at = node.getBoundingClientRect();
    if (this.container.scrollWidth <= this.container.clientWidth || (at.left >= box.left && at.right <= box.right)) return;
    this.container.scrollLeft += at.left + at.width / 2 - (box.left + box.width / 2);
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
      const unjudged = row.optimal === null || row.optimal === undefined;   // no exact model to judge by
      const kind = unjudged ? "unjudged" : row.optimal ? "ok" : "miss";
      const greedy = actionNames[row.greedy_action] ?? `a${row.greedy_action}`;
      const best = (row.optimal_actions || []).map((a) => actionNames[a] ?? `a${a}`).join(" or ");
      const critic = row.critic_tv === null || row.critic_tv === undefined ? "" : `; critic's TV to the truth ${Number(row.critic_tv.toPrecision(2))}`;
      const text = unjudged ? `${row.id}: greedy ${greedy} (no exact model to judge it by)`
        : (row.optimal ? `${row.id}: greedy ${greedy} is optimal` : `${row.id}: greedy ${greedy}, optimal ${best} (regret ${Number(row.regret.toPrecision(3))})`) + critic;
      let mark;
      if (this.layout.kind === "grid") {
        // centred in the cell, inside the selected state's ring
        mark = el("text", { x: pos[0], y: pos[1] + 6, class: `policy-mark ${kind}` }, this.policyLayer);
        mark.textContent = glyph[greedy] ?? greedy.slice(0, 1);
      } else {
        const r = this.layout.kind === "tree" ? 9 : this.layout.kind === "embedding" ? 7 : 23;
        mark = el("circle", { cx: pos[0], cy: pos[1], r, class: `policy-ring ${kind}` }, this.policyLayer);
      }
      mark.dataset.state = row.id;
      mark.dataset.optimal = String(row.optimal);
      title(mark, text);
    }
  }

  /** What the drawing's marks mean, for a saved file's legend (download.js standaloneSvg): what is drawn now. */
  legend() {
    const items = [
      { label: "greedy rollout", kind: "line", colour: "#2563eb" },
      { label: "oracle optimum", kind: "line", colour: "#ea580c", dash: "6 4" },
    ];
    const marks = [...(this.policyLayer?.children || [])];
    const glyph = this.layout.kind === "grid" ? "→" : null;
    for (const [optimal, colour, label] of [["true", "#15803d", "policy: greedy action optimal"], ["false", "#dc2626", "policy: greedy action not optimal"]]) {
      if (!marks.some((m) => m.dataset.optimal === optimal)) continue;
      items.push(glyph ? { label, kind: "glyph", glyph, colour } : { label, kind: "ring", colour, dash: optimal === "true" ? null : "3 2" });
    }
    if (this.layout.kind === "grid" && this.layout.cells.some((c) => c.type === "treasure")) {
      items.push({ label: "treasure (its value)", kind: "swatch", colour: "#facc15" });
    }
    if (this.layout.kind === "tree") items.push({ label: "leaf (fruit)", kind: "swatch", colour: "#dcfce7" });
    if (this.selected) items.push({ label: "selected state", kind: "ring", colour: "#111827" });
    return items;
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
