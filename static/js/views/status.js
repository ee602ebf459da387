// The top bar: the "updating…" mark, the version, "Copy link"; and the page's own ready signal,
// document.body.dataset.ready: the request sequence of the distribution every panel has drawn (or "error").
import { $ } from "./dom.js";

export function mountStatus(store, actions) {
  store.subscribe(["busy"], ({ busy }) => {
    $("busy").hidden = !busy;
  });
  store.subscribe(["ready"], ({ ready }) => {
    if (ready === null || ready === undefined) delete document.body.dataset.ready;
    else document.body.dataset.ready = String(ready);
  });
  store.subscribe(["config"], ({ config }) => {
    $("version").textContent = config?.version ? `v${config.version}` : "";
  });
  $("copy-link").addEventListener("click", async () => {
    try {
      await navigator.clipboard.writeText(window.location.href);
      actions.showMessage("link to this view copied", "info");
    } catch {
      actions.showMessage(`link to this view: ${window.location.href}`, "info");
    }
  });
}
