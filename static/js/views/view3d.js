// "3-D view" (#view3d-card): the viser scene in an iframe (redrawn by POST /view3d), or without viser a
// plotly 3-D figure, or without WebGL the distribution's mass in each pair of objectives.
// Ready signals: #view3d carries data-rendered (store revision) and data-action (the action drawn) once
// the scene or figure of the latest change is drawn; the iframe data-loaded once viser's page has loaded.
import { projectionsFigure, view3dFigure } from "../plots/index.js";
import { $, drawn, react } from "./dom.js";

const QUIET_MS = 500;
const idle = (fn) => (window.requestIdleCallback ? window.requestIdleCallback(fn, { timeout: 2000 }) : setTimeout(fn, 0));

function hasWebGL() {
  try {
    const canvas = document.createElement("canvas");
    return Boolean(canvas.getContext("webgl2") || canvas.getContext("webgl"));
  } catch {
    return false;
  }
}

export function mountView3d(store, actions) {
  const container = $("view3d");
  const note = $("view3d-note");
  let observe = null; // starts watching for the iframe to come into view (once)

  function setup(config) {
    const webgl = hasWebGL();
    let use3d;
    if (config?.viser_url && webgl) {
      const frame = document.createElement("iframe");
      frame.id = "viser-frame";
      frame.title = "viser 3-D view of the joint return distribution";
      frame.addEventListener("load", () => {
        if (frame.src) frame.dataset.loaded = "true";
      });
      container.replaceChildren(frame);
      // Loaded when scrolled near: a WebGL scene redraws continuously, which costs a CPU-rendered browser dearly.
      const observer = new IntersectionObserver(
        (entries) => {
          if (entries.some((e) => e.isIntersecting)) {
            frame.src = config.viser_url;
            observer.disconnect();
          }
        },
        { rootMargin: "300px" },
      );
      // Observed once the plots above it are drawn (before that, the empty page puts it in view).
      observe = () => {
        observer.observe(frame);
        observe = null;
      };
      note.textContent = "viser scene of the chosen action (click a heatmap or a table row to choose); redrawn on every change";
      use3d = "viser";
    } else {
      const div = document.createElement("div");
      div.id = "view3d-plot";
      div.className = "plot";
      container.replaceChildren(div);
      if (webgl) {
        note.textContent = "the viser server is not running: plotly 3-D view instead";
        use3d = "plotly";
      } else {
        // plotly's 3-D traces need WebGL as much as viser does: fall back to SVG projections.
        note.textContent =
          "WebGL is not available in this browser, so neither viser nor a 3-D plot can draw here: " +
          "showing the distribution's mass in each pair of objectives instead";
        use3d = "projections";
      }
    }
    document.body.dataset.webgl = String(webgl);
    actions.setUse3d(use3d, webgl);
  }

  store.subscribe(["config"], ({ config }) => {
    if (config && !store.get("use3d")) setup(config);
  });

  store.subscribe(["ready"], ({ ready }) => {
    if (ready !== null && ready !== "error") observe?.();
  });

  // The viser scene: asked for the latest answer only (not while a /distribution request is outstanding, so
  // a drag posts one scene at its end, not one per answer: viser runs in the API's process), at once when
  // the card is on screen (or within 300 px), else once the page has been quiet for QUIET_MS and is idle.
  let sceneFor = null; // {decision, action}: the scene asked last
  let sceneWanted = null; // {rev, decision, action}: the scene owed
  let sceneTimer = null;
  let visible = false;
  function askScene() {
    clearTimeout(sceneTimer);
    sceneTimer = null;
    if (!sceneWanted || store.get("busy")) return; // `busy` false calls again
    const wanted = sceneWanted;
    const post = () => {
      if (sceneWanted !== wanted || store.get("busy")) return;
      sceneWanted = null;
      sceneFor = { decision: wanted.decision, action: wanted.action };
      // Not part of the page's idle(): the scene is drawn by another server, in its own time.
      const mark = String(wanted.rev);
      container.dataset.pending = mark;
      actions.drawViser().then((done) => {
        if (container.dataset.pending !== mark) return; // a newer scene is on its way
        delete container.dataset.pending;
        if (done?.ok) {
          container.dataset.rendered = mark;
          container.dataset.action = String(wanted.action);
        }
      });
    };
    sceneTimer = visible ? setTimeout(post, 0) : setTimeout(() => idle(post), QUIET_MS);
  }
  new IntersectionObserver((entries) => {
    visible = entries.some((e) => e.isIntersecting);
    askScene();
  }, { rootMargin: "300px" }).observe(container);
  store.subscribe(["busy"], askScene);

  store.subscribe(["dist", "decision", "action", "use3d"], (s, changed, rev) => {
    const { dist, agentInfo, use3d } = s;
    if (!dist || dist.agent !== agentInfo?.id || !use3d) return null;
    const action = s.action ?? dist.greedy_action ?? 0; // no greedy action (an undefined E[u]): the first
    if (use3d === "viser") {
      // the scene shows every objective: the pair shown (dist alone changing) does not change it
      if (sceneFor && sceneFor.decision === s.decision && sceneFor.action === action) {
        sceneWanted = null;
        return null;
      }
      sceneWanted = { rev, decision: s.decision, action };
      askScene();
      return null;
    }
    let draw;
    try {
      draw = react("view3d-plot", use3d === "plotly" ? view3dFigure(dist, action) : projectionsFigure(dist, action));
    } catch (error) {
      note.textContent += ` (plotly could not draw either: ${error.message})`;
      return null;
    }
    container.dataset.action = String(action);
    return drawn(container, rev, draw);
  });
}
