"""A dragged utility slider: the page asks at most one /distribution at a time, shows every answer (the
summary, the paths and the heatmap cards; the plotly panels the latest only), and ends on exactly the last
position's answer.

Requests are counted in the page (its fetch wrapped before its scripts run): from the call to the answer's
arrival. Where the order of answers matters, the test holds the requests (page.route) and lets them go
one by one; every wait is on the page's own ready signals or on those counts, never on time.
"""
from __future__ import annotations

import pytest

from tests.browser.test_dashboard import (
    COMPUTE_MS,
    api_distribution,
    assert_no_console_errors,
    open_dashboard,
    rendered,
    shown_view,
    wait_update,
)

pytestmark = pytest.mark.timeout(900)

SLIDER = '#utility-form input[type="range"][data-param="deadline"]'
NUMBER = '#utility-form input.param-number[data-param="deadline"]'

# Before the page's scripts: every /distribution request counted while it is on its way, and what it asked.
COUNT_REQUESTS_JS = """
(() => {
  const d = window.__dist = { started: 0, inFlight: 0, maxInFlight: 0, deadlines: [] };
  const fetch0 = window.fetch;
  window.fetch = async function (resource, init) {
    const url = typeof resource === "string" ? resource : resource.url;
    if (!url.endsWith("/distribution")) return fetch0.call(this, resource, init);
    d.started += 1;
    d.inFlight += 1;
    d.maxInFlight = Math.max(d.maxInFlight, d.inFlight);
    d.deadlines.push(JSON.parse(init.body).utility?.params?.deadline ?? null);
    try {
      return await fetch0.call(this, resource, init);
    } finally {
      d.inFlight -= 1;
    }
  };
})();
"""

# The panels' draws as they happen: each .summary-card / #heatmaps data-rendered, in order.
WATCH_JS = """
() => {
  const seen = window.__drawn = { summary: [], heatmaps: [] };
  new MutationObserver((records) => {
    for (const r of records) {
      const el = r.target;
      if (el.dataset.rendered === undefined) continue;
      if (el.id === "heatmaps") seen.heatmaps.push(el.dataset.rendered);
      else if (el.classList.contains("summary-card")) seen.summary.push(el.dataset.rendered);
    }
  }).observe(document.body, { subtree: true, attributes: true, attributeFilter: ["data-rendered"] });
}
"""


def slide(page, value: float) -> None:
    """Move the deadline slider to `value` as a drag does: one input event (no change event yet)."""
    page.evaluate("""([selector, value]) => {
        const slider = document.querySelector(selector);
        slider.value = String(value);
        slider.dispatchEvent(new Event("input", { bubbles: true }));
    }""", [SLIDER, value])


def requests(page) -> dict:
    return page.evaluate("window.__dist")


def pump_until(page, condition, what: str) -> None:
    """Let Playwright deliver its events (route handlers) until condition() holds, a frame at a time."""
    for _ in range(20_000):
        if condition():
            return
        page.evaluate("() => new Promise(requestAnimationFrame)")
    pytest.fail(f"never: {what}")


def assert_shows(page, server, deadline: float) -> None:
    """The page's URL, heatmaps, table and controls all show the answer for `deadline`."""
    view = shown_view(page)
    assert f"deadline={deadline:g}," in view["utility"] + ",", view["utility"]
    api = api_distribution(server, view)
    assert api["utility"]["params"]["deadline"] == deadline
    z = page.evaluate("() => [...document.querySelectorAll('#heatmaps .heatmap-plot')].map((p) => p.data[0].z)")
    assert z == [a["joint"] for a in api["actions"]]
    assert page.get_attribute("#greedy-action", "data-action") == str(api["greedy_action"])
    assert float(page.get_attribute("#optimum", "data-value")) == pytest.approx(api["optimum"]["value"])
    assert float(page.input_value(NUMBER)) == deadline and float(page.input_value(SLIDER)) == deadline


def test_an_answer_overtaken_by_an_edit_is_drawn_and_then_the_follow_up(page, live_server):
    """Requests held and let go one by one: an edit made while the first is on its way waits for it (one in
    flight); the first answer, overtaken by then, is drawn all the same, summary and heatmaps (the cards
    are the page's own SVG, a few ms: every answer of a drag is shown); the follow-up (the last position
    only) redraws both, and the page then shows exactly that position."""
    page.add_init_script(COUNT_REQUESTS_JS)
    token = open_dashboard(page, live_server)
    page.evaluate(WATCH_JS)
    held = []
    page.route("**/api/agents/*/distribution", held.append)
    summary, heat = rendered(page, ".summary-card"), rendered(page, "#heatmaps")
    started = requests(page)["started"]

    slide(page, 17)
    pump_until(page, lambda: len(held) == 1, "the first edit's request")
    slide(page, 21)
    slide(page, 12)
    assert requests(page)["inFlight"] == 1 and len(held) == 1, "the later edits wait for the request on its way"

    held[0].continue_()
    pump_until(page, lambda: len(held) == 2, "the follow-up request")
    page.wait_for_function("""([summary, heat]) => {
        const cards = document.getElementById('heatmaps');
        return document.querySelector('.summary-card').dataset.rendered !== summary &&
            cards.dataset.rendered !== heat && cards.dataset.pending === undefined; }""", arg=[summary, heat], timeout=COMPUTE_MS)
    counts = requests(page)
    assert counts["started"] - started == 2 and counts["deadlines"][-2:] == [17, 12], counts
    # the summary and the heatmaps show the first answer (deadline 17), while the follow-up is on its way
    first = api_distribution(live_server, {**shown_view(page), "utility": "dst-debt:debt=20,deadline=17,fee=1,penalty=-100"})
    assert float(page.get_attribute("#optimum", "data-value")) == pytest.approx(first["optimum"]["value"])
    assert page.get_attribute("#greedy-action", "data-action") == str(first["greedy_action"])
    z = page.evaluate("() => [...document.querySelectorAll('#heatmaps .heatmap-plot')].map((p) => p.data[0].z)")
    assert z == [a["joint"] for a in first["actions"]]
    first_heat = rendered(page, "#heatmaps")

    held[1].continue_()
    wait_update(page, token)
    assert rendered(page, "#heatmaps") not in (heat, first_heat)
    drawn = page.evaluate("window.__drawn")
    assert len(drawn["summary"]) >= 2 and len(drawn["heatmaps"]) == 2, drawn
    assert requests(page)["maxInFlight"] == 1
    assert_shows(page, live_server, 12)
    page.unroute("**/api/agents/*/distribution")
    assert_no_console_errors(page)


def test_a_forty_input_drag_asks_one_at_a_time_answers_live_and_ends_on_the_last_position(page, live_server):
    """Forty input events, one every 50 ms (and on, turning at the slider's ends, until the decision summary
    has shown two answers while the slider was still moving): never two requests in flight, the
    summary redrawn during the drag, fewer requests than inputs, and the page ends on the last position."""
    page.add_init_script(COUNT_REQUESTS_JS)
    token = open_dashboard(page, live_server)
    page.evaluate(WATCH_JS)
    started = requests(page)["started"]
    moved = page.evaluate("""async (selector) => {
        const slider = document.querySelector(selector);
        const [lo, hi, step] = ["min", "max", "step"].map((k) => Number(slider[k]));
        let value = Number(slider.value);
        let direction = hi - value >= value - lo ? 1 : -1;
        const values = [];
        const during = () => window.__drawn.summary.length;
        // 40 inputs at least, and on until two answers were shown mid-drag (a cap for a page that never
        // answers while the slider moves)
        while (values.length < 40 || (during() < 2 && values.length < 400)) {
          if (value + direction * step > hi + 1e-9 || value + direction * step < lo - 1e-9) direction = -direction;
          value = Math.round((value + direction * step) * 1e6) / 1e6;
          slider.value = String(value);
          slider.dispatchEvent(new Event("input", { bubbles: true }));
          values.push(value);
          await new Promise((resolve) => setTimeout(resolve, 50));
        }
        slider.dispatchEvent(new Event("change", { bubbles: true }));
        return { values, summaryDuring: during() };
    }""", SLIDER)
    wait_update(page, token)
    page.wait_for_function("() => document.querySelector('[data-pending]:not(#view3d)') === null", timeout=COMPUTE_MS)
    values = moved["values"]
    assert moved["summaryDuring"] >= 2, "the decision summary must follow the slider while it moves"
    counts = requests(page)
    asked = counts["started"] - started
    assert counts["maxInFlight"] == 1, counts
    assert 2 <= asked < len(values), (asked, len(values))
    # each request asks for the slider's position when it left: the drag's positions, in order, the last one last
    sent = counts["deadlines"][-asked:]
    positions = [values.index(v) if v in values else -1 for v in sent]
    assert -1 not in positions and sent[-1] == values[-1], sent
    # the heatmap cards follow the answers too (the summary redraws only when the decision changed): at
    # most one drawing per answer, an answer held while the cards were drawing replaced by the next one
    drawn = page.evaluate("window.__drawn")
    assert 1 <= len(drawn["heatmaps"]) <= asked, (drawn, asked)
    assert_shows(page, live_server, values[-1])
    assert_no_console_errors(page)


def test_the_deadline_slider_steps_by_whole_steps_with_finer_steps_on_request(page, live_server):
    """DST counts time in whole steps (undiscounted, -1 a step): the deadline slider steps by 1 from a whole
    minimum; "fine steps" gives it the finer step the other sliders have; the number field takes any value.
    The debt, compared with fractional treasures, keeps its fine step."""
    token = open_dashboard(page, live_server)
    info = next(a for a in live_server.api("/api/agents") if a["id"] == live_server.dst_agent)
    assert info["gamma"][1] == 1.0
    slider = page.locator(SLIDER)
    assert slider.get_attribute("step") == "1"
    assert float(slider.get_attribute("min")).is_integer() and float(slider.get_attribute("max")).is_integer()
    debt = page.locator('#utility-form input[type="range"][data-param="debt"]')
    assert float(debt.get_attribute("step")) < 1
    assert page.get_attribute(NUMBER, "step") == "any"

    page.check("#utility-fine")
    fine = float(slider.get_attribute("step"))
    assert 0 < fine < 1
    slide(page, 16 + fine)
    token = wait_update(page, token)
    assert f"deadline={16 + fine:g}," in shown_view(page)["utility"] + ","
    page.uncheck("#utility-fine")
    assert slider.get_attribute("step") == "1"
    page.fill(NUMBER, "16.3")  # the number field: any value
    wait_update(page, token)
    assert "deadline=16.3," in shown_view(page)["utility"] + ","
    assert_no_console_errors(page)
