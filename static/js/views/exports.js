// The export panel (#export-panel): the PNG scale every plot's PNG button uses, and the distribution's
// CSV/JSON from POST /export. (The Figure 2 buttons belong to the composite view.)
import { downloadBlob } from "../download.js";
import { $ } from "./dom.js";

export function mountExports(store, actions) {
  store.subscribe(["pngScale"], ({ pngScale }) => {
    if (Number($("png-scale").value) !== pngScale) $("png-scale").value = String(pngScale);
  });
  $("png-scale").addEventListener("change", (e) => actions.setPngScale(e.target.value));
  for (const format of ["csv", "json"]) {
    $(`export-${format}`).addEventListener("click", async () => {
      const file = await actions.exportDistribution(format);
      if (file) downloadBlob(file.blob, file.filename);
    });
  }
}
