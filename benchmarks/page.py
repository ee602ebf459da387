"""What a user of the dashboard waits for: the first load, and the heatmaps following a dragged slider.

    python benchmarks/page.py [--agent dst-deadlines] [--agent dst-conditioned] [--param deadline] [--inputs 40]
                              [--interval-ms 50] [--repeats 1]

Each repeat starts the browser tests' live server (uvicorn and viser in this process, the shipped agents)
and drives Debian's Chromium headless through Playwright, with the browser tests' arguments:

  first load   a fresh browser context (empty cache) opens /?agent=<id>; "heatmaps" is the time from the
               navigation to the first #heatmaps[data-rendered] (the first heatmaps drawn), "ready" to the
               first body[data-ready] (every panel drawn); "bytes" the transfer sizes of the navigation and
               every resource (Resource Timing) by then. "reload" is the same page opened again in that
               context (plotly.js revalidated, not fetched again).
  drag         the utility's `--param` slider (default: deadline, else the utility's first) is dragged:
               `--inputs` input events, one every `--interval-ms`, from its value one position (its own
               step) at a time, turning at its ends. The inputs are
               dispatched by timers in the page at their due times; a timer that fires late (the page busy)
               moves the slider to the latest due position only, as a browser coalesces the pointer moves
               it could not deliver. An input counts as shown when the heatmaps drawn are the answer to it
               or to a later input (the frame after #heatmaps' data-rendered: the answer drawn is told by
               the joint array the cards drew); its latency runs from its due time. "table" is the same
               for the decision summary: the frame after the answer was read (the summary is drawn
               from it in that task, or showed an equal decision already). "longest task" is the longest
               main-thread task (PerformanceObserver 'longtask') from the first input until the page
               showed the last one; "requests" the /distribution requests of the drag and the most in
               flight at once.
  API alone    the same utilities (one per input, in order) POSTed one after the other with urllib to a
               second live server whose caches are as cold as the first one's were for the page: the
               latency of the API without the page.

Targets (issue 21): the first heatmaps within 1.5 s of the navigation, input -> heatmaps p95 under
150 ms, no long task over 100 ms. Figures on a shared machine are noisy: the table says the load average.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import statistics
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.browser.conftest import CHROMIUM, CHROMIUM_ARGS, LiveServer  # noqa: E402  (the browser tests' own set-up)

# Installed before the page's own scripts: the long tasks (buffered) and the first ready signals.
FIRST_LOAD_JS = """
(() => {
  const bench = window.__bench = { marks: {}, longtasks: [] };
  new PerformanceObserver((list) => {
    for (const e of list.getEntries()) bench.longtasks.push([e.startTime, e.duration]);
  }).observe({ type: "longtask", buffered: true });
  const mark = (name) => { if (!(name in bench.marks)) bench.marks[name] = performance.now(); };
  new MutationObserver((records) => {
    for (const r of records) {
      if (r.target.id === "heatmaps" && r.attributeName === "data-rendered") mark("heatmaps");
      if (r.target === document.body && r.attributeName === "data-ready" && /^\\d+$/.test(document.body.dataset.ready || "")) mark("ready");
    }
  }).observe(document, { subtree: true, attributes: true, attributeFilter: ["data-rendered", "data-ready"] });
})();
"""

BYTES_JS = """() => {
  const entries = [...performance.getEntriesByType("navigation"), ...performance.getEntriesByType("resource")];
  return { transfer: entries.reduce((n, e) => n + (e.transferSize || 0), 0),
           decoded: entries.reduce((n, e) => n + (e.decodedBodySize || 0), 0), count: entries.length };
}"""

# Which input each /distribution request carries (the page reads the store when it sends, and an input
# handler has updated the store by then), which answer the heatmap cards drew (by the identity
# of its joint arrays), and when each panel has drawn.
DRAG_JS = """
async ({ param, values, interval }) => {
  const bench = window.__bench;
  const slider = document.querySelector(`#utility-form input[type="range"][data-param="${param}"]`);
  const drag = bench.drag = { due: [], applied: [], heat: [], table: [], requests: 0, inFlight: 0, maxInFlight: 0, end: null };
  let current = -1; // the latest input applied to the slider
  let parsed = -1; // the input of the latest /distribution answer parsed
  let reacted = -1; // the input of the latest answer the heatmap cards drew
  const sentBy = new WeakMap(); // Response -> input
  const jointOf = new WeakMap(); // an answer's first joint array -> input
  const shown = (list, input) => requestAnimationFrame(() => list.push([performance.now(), input]));
  const fetch0 = window.fetch;
  window.fetch = async function (resource, init) {
    const url = typeof resource === "string" ? resource : resource.url;
    if (!url.endsWith("/distribution")) return fetch0.call(this, resource, init);
    const input = current;
    drag.requests += 1;
    drag.inFlight += 1;
    drag.maxInFlight = Math.max(drag.maxInFlight, drag.inFlight);
    try {
      const response = await fetch0.call(this, resource, init);
      sentBy.set(response, input);
      return response;
    } finally {
      drag.inFlight -= 1;
    }
  };
  const json0 = Response.prototype.json;
  Response.prototype.json = async function () {
    const body = await json0.call(this);
    if (sentBy.has(this)) {
      parsed = sentBy.get(this);
      const joint = body?.actions?.[0]?.joint;
      if (joint && typeof joint === "object") jointOf.set(joint, parsed);
      // the summary is drawn from it in this task (or showed an equal decision already)
      shown(drag.table, parsed);
    }
    return body;
  };
  const observer = new MutationObserver((records) => {
    for (const r of records) {
      if (r.target.id === "heatmaps" && r.target.dataset.rendered !== undefined) {
        // the answer drawn: the card keeps the figure it drew (its first trace's z is the answer's joint array)
        const z = document.getElementById("heatmap-0")?.data?.[0]?.z;
        reacted = (z && jointOf.get(z)) ?? parsed;
        shown(drag.heat, reacted);
      }
    }
  });
  observer.observe(document.body, { subtree: true, attributes: true, attributeFilter: ["data-rendered"] });
  bench.stopDrag = () => { observer.disconnect(); window.fetch = fetch0; Response.prototype.json = json0; };

  const t0 = performance.now() + 20;
  values.forEach((_, k) => drag.due.push(t0 + k * interval));
  await new Promise((resolve) => {
    const tick = () => {
      const due = Math.min(values.length - 1, Math.floor((performance.now() - t0) / interval));
      if (due > current) {
        current = due;
        slider.value = String(values[due]);
        slider.dispatchEvent(new Event("input", { bubbles: true }));
        drag.applied.push([performance.now(), due]);
      }
      if (current >= values.length - 1) {
        slider.dispatchEvent(new Event("change", { bubbles: true })); // the pointer let go
        resolve();
        return;
      }
      setTimeout(tick, Math.max(0, t0 + (current + 1) * interval - performance.now()));
    };
    setTimeout(tick, Math.max(0, t0 - performance.now()));
  });
  return { t0, applied: drag.applied.length };
}
"""


def percentile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    k = max(0, min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1)))))
    return xs[k]


def slider_walk(lo: float, hi: float, step: float, start: float, n: int) -> list[float]:
    """n slider positions from `start`, one step at a time, towards the farther end first, turning at the ends."""
    count = int(round((hi - lo) / step))
    k = int(round((start - lo) / step))
    direction = 1 if count - k >= k else -1
    positions = []
    for _ in range(n):
        if not 0 <= k + direction <= count:
            direction = -direction
        k += direction
        positions.append(round(lo + k * step, 10))
    return positions


def post_json(url: str, body: dict) -> dict:
    request = urllib.request.Request(url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}, method="POST")
    with urllib.request.urlopen(request, timeout=300) as response:
        return json.loads(response.read())


def served(due: list[float], shown: list[list[float]]) -> list[float]:
    """Per input k: ms from its due time until a drawing of input k or a later one was shown."""
    out = []
    for k, t in enumerate(due):
        times = [when for when, input_ in shown if input_ >= k and when >= t]
        out.append(min(times) - t if times else float("nan"))
    return out


def wait_ready(page, before: str | None = None, timeout: float = 300_000) -> str:
    page.wait_for_function(
        "before => /^\\d+$/.test(document.body.dataset.ready || '') && document.body.dataset.ready !== before "
        "&& document.querySelector('[data-pending]:not(#view3d)') === null",
        arg=before, timeout=timeout)
    return page.evaluate("document.body.dataset.ready")


def first_load(page, url: str) -> dict:
    page.goto(url)
    wait_ready(page)
    marks = page.evaluate("window.__bench.marks")
    size = page.evaluate(BYTES_JS)
    return {"heatmaps": marks.get("heatmaps", float("nan")), "ready": marks.get("ready", float("nan")), "bytes": size["transfer"]}


def slider_param(page, wanted: str | None) -> str:
    """The utility parameter whose slider is dragged: `wanted`, else deadline, else the form's first."""
    params = page.eval_on_selector_all('#utility-form input[type="range"][data-param]', "els => els.map((e) => e.dataset.param)")
    if wanted is not None and wanted not in params:
        sys.exit(f"--param: the utility shown has no {wanted!r} slider; it has {', '.join(params) or 'none'}")
    if not params:
        sys.exit("--param: the utility shown has no slider to drag")
    return wanted or ("deadline" if "deadline" in params else params[0])


def drag(page, server: LiveServer, agent: str, inputs: int, interval_ms: float, param: str | None = None) -> dict:
    param = slider_param(page, param)
    slider = page.locator(f'#utility-form input[type="range"][data-param="{param}"]')
    lo, hi, step = (float(slider.get_attribute(k)) for k in ("min", "max", "step"))
    values = slider_walk(lo, hi, step, float(slider.input_value()), inputs)
    before = page.evaluate("document.body.dataset.ready")
    result = page.evaluate(DRAG_JS, {"param": param, "values": values, "interval": interval_ms})
    last = inputs - 1
    page.wait_for_function(f"() => window.__bench.drag.heat.some(([, k]) => k === {last})", timeout=300_000)
    wait_ready(page, before)
    data = page.evaluate("(() => { const d = window.__bench.drag; window.__bench.stopDrag(); return d; })()")
    heat = served(data["due"], data["heat"])
    table = served(data["due"], data["table"])
    end = max(when for when, k in data["heat"] if k == last)
    tasks = [d for start, d, *_ in page.evaluate("window.__bench.longtasks") if result["t0"] <= start <= end]
    return {"param": param, "values": values, "step": step, "heat": heat, "table": table, "longest": max(tasks, default=0.0),
            "long_tasks": len(tasks), "requests": data["requests"], "max_in_flight": data["maxInFlight"],
            "wall": end - result["t0"], "applied": result["applied"]}


@contextlib.contextmanager
def live_server():
    """The browser tests' live server, its banners (viser's) kept off the table."""
    with contextlib.redirect_stdout(io.StringIO()):
        server = LiveServer(Path(tempfile.mkdtemp()))
    try:
        yield server
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def api_alone(agent: str, values: list[float], param: str = "deadline") -> list[float]:
    """ms per /distribution for each `param` value of the drag, one after the other, on a fresh server."""
    with live_server() as server:
        info = next(a for a in server.api("/api/agents") if a["id"] == agent)
        states = server.api(f"/api/agents/{agent}/states")
        start = next(s for s in states["states"] if states["start"] in (s["id"], s["state"]))
        params = dict(info["utility"]["params"])
        url = f"{server.url}/api/agents/{agent}/distribution"
        times = []
        name, _, index = param.rpartition("-")
        vector = index.isdigit() and isinstance(params.get(name), list)   # a weight's slider, "w-0": one entry of w
        for value in values:
            edited = {**params, name: [value if k == int(index) else x for k, x in enumerate(params[name])]} if vector \
                else {**params, param: value}
            body = {"state": start["state"], "accrued": start["accrued"], "t": start["t"],
                    "utility": {"name": info["utility"]["name"], "params": edited},
                    "learner": None, "objectives": [0, 1], "include_probs": False}
            t = time.perf_counter()
            post_json(url, body)
            times.append(1000 * (time.perf_counter() - t))
        return times


def run_once(browser, agent: str, inputs: int, interval_ms: float, param: str | None = None) -> dict:
    with live_server() as server:
        context = browser.new_context(viewport={"width": 1440, "height": 1000})
        context.add_init_script(FIRST_LOAD_JS)
        page = context.new_page()
        url = f"{server.url}/?agent={agent}"
        cold = first_load(page, url)
        warm = first_load(page, url)
        moved = drag(page, server, agent, inputs, interval_ms, param)
        context.close()
    moved["api"] = api_alone(agent, moved["values"], moved["param"])
    return {"cold": cold, "warm": warm, "drag": moved}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--agent", action="append", help="shipped agent to open (repeatable; default dst-deadlines)")
    parser.add_argument("--inputs", type=int, default=40, help="input events in the drag")
    parser.add_argument("--interval-ms", type=float, default=50.0, help="ms between inputs")
    parser.add_argument("--param", default=None, help="the utility parameter whose slider is dragged (default: deadline, "
                        "else the utility's first)")
    parser.add_argument("--repeats", type=int, default=1, help="runs per agent, each on a fresh server and browser context")
    args = parser.parse_args()
    agents = args.agent or ["dst-deadlines"]
    if not CHROMIUM.is_file():
        sys.exit(f"no Chromium at {CHROMIUM} (apt-get install -y chromium)")
    from playwright.sync_api import sync_playwright

    rows: dict[str, list] = {}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        for agent in agents:
            rows[agent] = [run_once(browser, agent, args.inputs, args.interval_ms, args.param) for _ in range(args.repeats)]
        browser.close()

    load = os.getloadavg()
    print(f"\npage benchmark: {args.inputs} inputs every {args.interval_ms:g} ms on a utility slider at the start state; "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (nproc {os.cpu_count()})")
    for agent, runs in rows.items():
        d0 = runs[0]["drag"]
        print(f"\n{agent}: the {d0['param']} slider, step {d0['step']:g}, positions {', '.join(f'{v:g}' for v in d0['values'][:6])}, ...")
        header = f"{'':44}" + "".join(f"{f'run {k + 1}':>12}" for k in range(len(runs))) + f"{'target':>12}"
        print(header)

        def row(label, values, fmt="{:.0f}", target=""):
            print(f"{label:44}" + "".join(f"{fmt.format(v):>12}" for v in values) + f"{target:>12}")

        row("first load (cold): first heatmaps, ms", [r["cold"]["heatmaps"] for r in runs], target="< 1500")
        row("first load (cold): every panel, ms", [r["cold"]["ready"] for r in runs])
        row("first load (cold): bytes transferred", [r["cold"]["bytes"] for r in runs], "{:,.0f}")
        row("reload (cached): first heatmaps, ms", [r["warm"]["heatmaps"] for r in runs])
        row("reload (cached): bytes transferred", [r["warm"]["bytes"] for r in runs], "{:,.0f}")
        row("drag: input -> heatmaps p50, ms", [statistics.median(r["drag"]["heat"]) for r in runs])
        row("drag: input -> heatmaps p95, ms", [percentile(r["drag"]["heat"], 95) for r in runs], target="< 150")
        row("drag: input -> table p50, ms", [statistics.median(r["drag"]["table"]) for r in runs])
        row("drag: input -> table p95, ms", [percentile(r["drag"]["table"], 95) for r in runs])
        row("drag: longest task, ms", [r["drag"]["longest"] for r in runs], target="< 100")
        row("drag: long tasks (> 50 ms)", [r["drag"]["long_tasks"] for r in runs])
        row("drag: first input to the last shown, ms", [r["drag"]["wall"] for r in runs])
        row("drag: inputs the page handled (coalesced)", [r["drag"]["applied"] for r in runs])
        row("drag: /distribution requests", [r["drag"]["requests"] for r in runs])
        row("drag: most requests in flight", [r["drag"]["max_in_flight"] for r in runs])
        row("API alone: /distribution p50, ms", [statistics.median(r["drag"]["api"]) for r in runs])
        row("API alone: /distribution p95, ms", [percentile(r["drag"]["api"], 95) for r in runs])
        row("API alone: the drag's utilities in turn, ms", [sum(r["drag"]["api"]) for r in runs])


if __name__ == "__main__":
    main()
