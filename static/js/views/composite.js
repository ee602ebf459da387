// "Figure 2 composite" (#composite-plot): every action's heatmap in one print-sized figure, drawn as the
// heatmap cards are (where the mass is or the full support, linear or log, the utility's level sets), and
// the "Figure 2 PNG/SVG" buttons of the export panel that save it.
//
// Drawn lazily: one plotly task of 160-500 ms, so never during a drag and never before the main panels.
// A change marks the panel data-pending at once; it is drawn only once no /distribution request is
// outstanding (`busy` false: the latest answer is drawn), and then in the next task when the card is on
// screen (or within 300 px of it), else when the page has been quiet for QUIET_MS and is idle
// (requestIdleCallback). data-rendered is set once the latest revision is drawn. Not part of the store's
// idle(): body[data-ready] does not wait for it. An export draws it first if it is not drawn yet.
import { compositeFigure, massScale, sharedBox } from "../plots/index.js";
import { downloadPlot, exportName } from "../download.js";
import { $, react } from "./dom.js";

const QUIET_MS = 500;
const idle = (fn) => (window.requestIdleCallback ? window.requestIdleCallback(fn, { timeout: 2000 }) : setTimeout(fn, 0));

export function mountComposite(store, actions) {
  const plot = $("composite-plot");

  let wanted = null; // {rev, s}: the drawing owed, or null when the latest one is drawn (or under way)
  let drawing = null; // the promise of the drawing under way
  let visible = false;
  let timer = null;

  function figure(s) {
    const { dist, compareDist, agentInfo, heatmap } = s;
    const label = s.stateById.get(s.state)?.label || s.state;
    const title = `${agentInfo.id} · state ${label} · t = ${dist.t ?? s.t}<br><sup>${dist.utility_spec ?? ""}</sup>`;
    const maxColumns = s.compare && compareDist ? 2 : 4; // half the width when compared
    const log = Boolean(heatmap?.log);
    const scale = massScale(dist.actions, { log });
    const box = sharedBox(dist, compareDist, { scale, full: Boolean(heatmap?.full) });
    return compositeFigure(dist, { box, title, maxColumns, log, contours: s.contours !== false });
  }

  /** Draw what is owed now; resolves when it (and any drawing it waited for) is done. */
  function drawNow() {
    clearTimeout(timer);
    timer = null;
    if (!wanted) return drawing ?? Promise.resolve();
    if (drawing) return drawing.then(drawNow); // one plotly drawing of the div at a time
    const { rev, s } = wanted;
    wanted = null;
    const mark = String(rev);
    drawing = Promise.resolve()
      .then(() => react(plot, figure(s)))
      .catch((error) => actions.showError(error, "Figure 2 composite"))
      .finally(() => {
        drawing = null;
        if (plot.dataset.pending !== mark) return; // a newer drawing is owed
        delete plot.dataset.pending;
        plot.dataset.rendered = mark; // as dom.js drawn(): done, even when plotly failed (the banner says so)
      });
    return drawing;
  }

  /** Draw what is owed when the page allows: not while an answer is outstanding, soon when in view. */
  function schedule() {
    clearTimeout(timer);
    timer = null;
    if (!wanted || store.get("busy")) return; // the follow-up's `busy` false calls again
    const rev = wanted.rev;
    const go = () => {
      if (wanted?.rev === rev && !store.get("busy")) drawNow();
    };
    if (visible) timer = setTimeout(go, 0);
    else timer = setTimeout(() => idle(go), QUIET_MS);
  }

  store.subscribe(["dist", "compareDist", "compare", "contours", "heatmap"], (s, _changed, rev) => {
    const { dist, agentInfo } = s;
    if (!dist || dist.agent !== agentInfo?.id) return null;
    wanted = { rev, s };
    plot.dataset.pending = String(rev);
    schedule();
    return null;
  });
  store.subscribe(["busy"], schedule);

  new IntersectionObserver((entries) => {
    visible = entries.some((e) => e.isIntersecting);
    schedule();
  }, { rootMargin: "300px" }).observe(plot);

  const save = async (format) => {
    const s = store.get();
    if (!s.dist) return;
    try {
      await drawNow();
      await downloadPlot(plot, format, { scale: s.pngScale, filename: exportName(s, "figure2") });
    } catch (error) {
      actions.showError(error, "export");
    }
  };
  $("composite-png").addEventListener("click", () => save("png"));
  $("composite-svg").addEventListener("click", () => save("svg"));
}
