// Boot: the store, the actions, every panel's view, the address bar; then the start-up requests.
// (store.js holds the state, actions.js changes it and asks the API, views/ draw it, plots/ build figures.)
import * as api from "./api.js";
import { createActions, initialState } from "./actions.js";
import { createStore } from "./store.js";
import { syncUrl, viewFromQuery } from "./url.js";
import { mountAgent } from "./views/agent.js";
import { mountAllObjectives } from "./views/allobjectives.js";
import { mountCompare } from "./views/compare.js";
import { mountComposite } from "./views/composite.js";
import { mountConditioning } from "./views/conditioning.js";
import { mountEnv } from "./views/env.js";
import { mountExports } from "./views/exports.js";
import { mountHeatmaps } from "./views/heatmaps.js";
import { mountMarginals } from "./views/marginals.js";
import { mountMessages } from "./views/messages.js";
import { mountPolicy } from "./views/policy.js";
import { mountRuns } from "./views/runs.js";
import { mountStatus } from "./views/status.js";
import { mountSummary } from "./views/summary.js";
import { mountSweep } from "./views/sweep.js";
import { mountTimeline } from "./views/timeline.js";
import { mountUtility } from "./views/utility.js";
import { mountView3d } from "./views/view3d.js";
import { plotlyReady } from "./views/dom.js";

const store = createStore(initialState(viewFromQuery(window.location.search)));
const actions = createActions(store, api);

// plotly.js loads alongside (index.html: async): the start-up requests leave now, and the plots are drawn
// once it is there (dom.js react waits for it).
// The order is the order panels draw in within one change: the comparison's layout first (the plots
// beside it are drawn at their final width).
for (const mount of [mountMessages, mountStatus, mountCompare, mountAgent, mountConditioning, mountUtility, mountEnv, mountPolicy,
  mountSummary, mountHeatmaps, mountMarginals, mountAllObjectives, mountComposite, mountSweep, mountView3d, mountTimeline, mountRuns, mountExports]) {
  mount(store, actions);
}
syncUrl(store);
actions.init();
plotlyReady.catch(() => actions.showMessage("plotly.js did not load from /vendor/plotly.min.js; the plots cannot be drawn"));
