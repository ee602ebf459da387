"""The dashboard in a real browser against the live API: what the page shows must be what the API answers.

Each test opens the page on the DST agent (see conftest.py), acts as a user would (select, click, type,
download, reload) and ends by asserting that the page logged no console error.
"""
from __future__ import annotations

import csv
import io
import json
import os
import shutil
import struct
import urllib.error
import urllib.parse
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from tests.browser.conftest import ConsoleLog

# A whole test's limit, not a wait: on a loaded 2-core machine the page's computations (distributions,
# sweeps, the oracle) can take 3-4 times as long as on an idle one. Each wait below is on one of the page's
# own ready signals (document.body.dataset.ready, a panel's data-rendered / data-pending), never on time.
pytestmark = pytest.mark.timeout(900)

#: A wait on a real computation behind the page (the API answering, plotly drawing many traces).
COMPUTE_MS = 180_000

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "screenshot.png"


# ----------------------------------------------------------------------------- helpers


def ready_token(page) -> str | None:
    return page.evaluate("document.body.dataset.ready ?? null")


def wait_update(page, before: str | None) -> str:
    """Wait until every panel has drawn a distribution newer than `before` (the page's own signal,
    document.body.dataset.ready: the request sequence drawn); fail on a shown API error."""
    page.wait_for_function(
        "before => document.body.dataset.ready !== undefined && document.body.dataset.ready !== before",
        arg=before, timeout=COMPUTE_MS,
    )
    token = ready_token(page)
    assert token != "error", page.inner_text("#messages")
    return token


def rendered(page, selector: str) -> str | None:
    """A panel's ready signal: the store revision its latest finished drawing shows."""
    return page.get_attribute(selector, "data-rendered")


def wait_rendered(page, selector: str, before: str | None) -> str:
    """Wait until the panel at `selector` has finished a drawing newer than `before` (and none is pending)."""
    page.wait_for_function(
        """([selector, before]) => {
            const el = document.querySelector(selector);
            return el && el.dataset.rendered !== undefined && el.dataset.rendered !== before && el.dataset.pending === undefined;
        }""",
        arg=[selector, before], timeout=COMPUTE_MS,
    )
    return rendered(page, selector)


def wait_composite(page) -> str:
    """Wait until the Figure 2 composite shows the latest revision: it is drawn lazily (once the latest
    answer is drawn, at once when on screen, else when the page is idle), not within body[data-ready]."""
    page.wait_for_function(
        "() => { const el = document.getElementById('composite-plot');"
        " return el.dataset.rendered !== undefined && el.dataset.pending === undefined; }", timeout=COMPUTE_MS)
    return rendered(page, "#composite-plot")


def wait_settled(page) -> None:
    """Wait until no panel is drawing (no data-pending anywhere): before a screenshot, say."""
    page.wait_for_function("() => document.querySelector('[data-pending]') === null", timeout=COMPUTE_MS)


def open_dashboard(page, server, query: str = "") -> str:
    page.goto(f"{server.url}/{query}")
    token = wait_update(page, None)
    if not query:
        # Pick the DST agent through its selector, as a user would.
        if page.input_value("#agent-select") != server.dst_agent:
            page.select_option("#agent-select", server.dst_agent)
            token = wait_update(page, token)
    return token


def agent_info(server) -> dict:
    return next(a for a in server.api("/api/agents") if a["id"] == server.dst_agent)


def shown_view(page) -> dict:
    return {k: v[0] for k, v in urllib.parse.parse_qs(urllib.parse.urlparse(page.url).query).items()}


def api_distribution(server, view: dict) -> dict:
    """The distribution the API gives for the view in the page's URL (the page's own request, redone)."""
    body = {
        "state": [int(x) for x in view["state"].split(",")],
        "accrued": [float(x) for x in view["accrued"].split(",")],
        "t": int(view["t"]),
        "utility": view["utility"],
        "learner": int(view["learner"]) if "learner" in view else None,
        "objectives": [int(x) for x in view["pair"].split(",")],
    }
    return server.api(f"/api/agents/{view['agent']}/distribution", body)


def wait_sweep(page, points: int) -> None:
    """Wait until the sweep plot has drawn an answer of `points` points (a real computation: one
    distribution and one exact optimum per point)."""
    page.wait_for_function(
        """(points) => {
            const plot = document.getElementById('sweep-plot');
            return plot.dataset.points === String(points) && plot.dataset.pending === undefined;
        }""",
        arg=points, timeout=COMPUTE_MS,
    )


def assert_no_console_errors(page):
    assert page.console_log.errors == [], "\n".join(page.console_log.errors)


def deadline_pair(server, state: list[int], accrued: list[float], t: int) -> tuple[float, float]:
    """Two deadlines under which the agent's greedy rollout from `state` differs (asked of the API)."""
    rollouts = {}
    for deadline in (19, 15, 17, 16, 18, 12, 25, 10, 30):
        utility = {"name": "dst-debt", "params": {"debt": 20, "deadline": deadline, "fee": 1, "penalty": -100}}
        r = server.api(f"/api/agents/{server.dst_agent}/distribution",
                       {"state": state, "accrued": accrued, "t": t, "utility": utility, "objectives": [0, 1]})
        key = (r["greedy_action"], tuple(tuple(s["state"]) for s in r["rollout"]["steps"]))
        for other, other_key in rollouts.items():
            if other_key != key:
                return other, deadline
        rollouts[deadline] = key
    pytest.fail(f"no two deadlines give different greedy rollouts from {state}: {rollouts}")


# ----------------------------------------------------------------------------- tests


def test_heatmap_per_action_with_labelled_axes_and_colour_bar(page, live_server):
    token = open_dashboard(page, live_server)
    info = agent_info(live_server)
    states = live_server.api(f"/api/agents/{live_server.dst_agent}/states")
    # Click a state other than the start: a sea cell on the second row.
    target = next(s for s in states["states"] if s["state"] == [1, 1]) if any(
        s["state"] == [1, 1] for s in states["states"]) else states["states"][1]
    page.click(f'#env-view .state[data-state="{target["id"]}"]')
    wait_update(page, token)
    assert page.inner_text("#state-label").startswith(target["label"])
    assert shown_view(page)["state"] == target["id"]
    assert page.input_value("#t-input") == str(target["t"])

    cards = page.locator("#heatmaps .heatmap-card")
    assert cards.count() == info["n_actions"]
    for a in range(info["n_actions"]):
        card = cards.nth(a)
        # the page's own SVG figure (views/svgfigure.js): cells as vector rectangles, no raster image
        assert card.locator("svg.svg-figure").count() == 1
        assert card.locator("svg.svg-figure .heatmap rect.cell").count() >= 1, "the action's cells with mass drawn"
        assert card.locator("svg.svg-figure image").count() == 0
        assert card.locator(".xtitle").text_content() == f"return on {info['objectives'][1]}"
        assert card.locator(".ytitle").text_content() == f"return on {info['objectives'][0]}"
        assert card.locator(".colorbar").count() == 1
        assert info["action_names"][a] in card.locator("svg.svg-figure .title").text_content()

    api = api_distribution(live_server, shown_view(page))
    greedy = api["greedy_action"]
    assert page.get_attribute("#greedy-action", "data-action") == str(greedy)
    assert "greedy" in (cards.nth(greedy).get_attribute("class") or "")
    for a, action in enumerate(api["actions"]):
        row = page.locator(f'#actions-table tbody tr[data-action="{a}"] td')
        assert float(row.nth(2).inner_text()) == pytest.approx(action["expected_utility"], rel=1e-3, abs=1e-3)
        # a column per threshold of the utility: the learned chance of passing it, the true one in brackets
        for k, th in enumerate(api["thresholds"]):
            learned, true = row.nth(3 + k).inner_text().rstrip(")").split(" (")
            assert float(learned) == pytest.approx(th["learned"][a], abs=1e-3) and float(true) == pytest.approx(th["true"][a], abs=1e-3)
    assert page.locator("#actions-table thead th").all_inner_texts()[3:] == [th["text"] for th in api["thresholds"]]
    assert len(api["thresholds"]) == 2
    assert page.get_attribute("#answered-by", "data-answered-by") == api["answered_by"]
    assert page.locator("#marginals-plot .barlayer").count() == len(info["objectives"])
    wait_composite(page)
    assert page.locator("#composite-plot .heatmaplayer image").count() == info["n_actions"]
    assert_no_console_errors(page)


def test_utility_contours_are_the_apis_utility_map_and_follow_an_edit(page, live_server):
    """Each legal action's heatmap carries the utility's level lines, whose grid is the API's
    utility_map; editing the deadline moves them; the toggle takes them off and puts them back."""
    token = open_dashboard(page, live_server)

    def contours():
        # the level sets are drawn over the heatmap's cells from its customdata, the API's grid
        return page.evaluate("""() => [...document.querySelectorAll('#heatmaps .heatmap-plot')].map(
            (p) => ((p.data || []).some((d) => d.meta && d.meta.level) ? [p.data[0].customdata] : []))""")

    api = api_distribution(live_server, shown_view(page))
    assert api["utility_map"]["kind"] == "exact"
    drawn = contours()
    for action, lines in zip(api["actions"], drawn):
        assert lines == ([api["utility_map"]["grid"]] if action["legal"] else [])
    assert page.locator("#heatmaps .heatmap-card .legend .traces").count() > 0

    page.locator('#utility-form input.param-number[data-param="deadline"]').fill("16")
    token = wait_update(page, token)
    edited = api_distribution(live_server, shown_view(page))
    assert edited["utility_map"]["grid"] != api["utility_map"]["grid"]
    assert contours()[0] == [edited["utility_map"]["grid"]]
    # hovering a cell reads its utility: the heatmap's customdata is the same grid
    custom = page.evaluate("() => document.querySelector('#heatmaps .heatmap-plot').data[0].customdata")
    assert custom == edited["utility_map"]["grid"]

    before = rendered(page, "#heatmaps")
    page.uncheck("#utility-contours")
    before = wait_rendered(page, "#heatmaps", before)
    assert contours() == [[] for _ in edited["actions"]] and "contours=0" in page.url
    page.check("#utility-contours")
    wait_rendered(page, "#heatmaps", before)
    assert contours()[0] == [edited["utility_map"]["grid"]]
    assert_no_console_errors(page)


def test_true_distribution_is_drawn_on_each_heatmap_as_the_api_gives_it(page, live_server):
    """The 'true distribution' toggle: open circles at the API's truth points (merged over the shown
    pair), the total variation in each title, the zoom grown to hold them; off again removes them."""
    agents = {a["id"] for a in live_server.api("/api/agents")}
    if "toy-product" not in agents:
        pytest.skip("the shipped toy-product agent is not in agents/")
    open_dashboard(page, live_server, "?agent=toy-product&state=0")
    api = api_distribution(live_server, shown_view(page))
    before = rendered(page, "#heatmaps")
    page.check("#truth")
    before = wait_rendered(page, "#heatmaps", before)

    def drawn():
        return page.evaluate("""() => [...document.querySelectorAll('#heatmaps .heatmap-plot')].map((p) => ({
            truth: (p.data || []).filter((d) => d.name === 'true distribution').map((d) => ({
                x: d.customdata.map((c) => c[2]), y: d.customdata.map((c) => c[1]), p: d.customdata.map((c) => c[0])})),
            title: p.layout.title.text}))""")

    for true, shown in zip(api["truth"]["actions"], drawn()):
        (t,) = shown["truth"]
        pairs = sorted(zip(t["y"], t["x"], t["p"]))
        assert pairs == sorted((z[0], z[1], pytest.approx(p)) for z, p in zip(true["points"], true["probs"]))
        shown_tv = float(shown["title"].split("total variation to the truth ")[1].split("<")[0])
        assert shown_tv == pytest.approx(true["tv"], rel=5e-3, abs=1e-12)
    assert "truth=1" in page.url
    page.reload()                                   # part of the link
    wait_update(page, None)
    assert page.is_checked("#truth") and all(shown["truth"] for shown in drawn())
    before = rendered(page, "#heatmaps")
    page.uncheck("#truth")
    wait_rendered(page, "#heatmaps", before)
    assert all(not shown["truth"] and "total variation" not in shown["title"] for shown in drawn())
    assert "truth=1" not in page.url
    assert_no_console_errors(page)


def test_policy_map_marks_each_state_as_the_api_says_and_follows_the_utility(page, live_server):
    """The policy map: one mark per listed state, green where POST /policy calls the greedy action
    optimal, red where not; an edited deadline asks again; it is part of the link."""
    token = open_dashboard(page, live_server)
    with page.expect_response(lambda r: r.url.endswith("/policy"), timeout=COMPUTE_MS) as response:
        page.check("#policy-map")
    api = response.value.json()
    assert response.value.request.post_data_json["utility"] == api_distribution(live_server, shown_view(page))["utility"]
    page.wait_for_selector("#policy-summary[data-optimal]", timeout=COMPUTE_MS)

    def marks():
        return page.evaluate("""() => Object.fromEntries([...document.querySelectorAll('#env-view .policy [data-state]')]
            .map((m) => [m.dataset.state, m.dataset.optimal === 'true']))""")

    assert marks() == {row["id"]: row["optimal"] for row in api["states"]}
    summary = api["summary"]
    assert f"optimal at {summary['optimal']} of {summary['states']} states" in page.inner_text("#policy-summary")
    assert f"at {summary['worst_critic_state']}." in page.inner_text("#policy-summary")
    assert "policy=1" in page.url

    with page.expect_response(lambda r: r.url.endswith("/policy"), timeout=COMPUTE_MS) as response:
        page.locator('#utility-form input.param-number[data-param="deadline"]').fill("16")
        token = wait_update(page, token)
    edited = response.value.json()
    assert "deadline=16" in edited["utility_spec"]
    page.wait_for_function(f"() => document.getElementById('policy-summary').dataset.optimal === '{edited['summary']['optimal']}'",
                           timeout=COMPUTE_MS)
    assert marks() == {row["id"]: row["optimal"] for row in edited["states"]}

    with page.expect_download() as download:
        page.click("#policy-csv")
    rows = list(csv.reader(io.StringIO(Path(download.value.path()).read_text())))
    assert rows[0][:8] == ["state", "accrued", "t", "greedy_action", "optimal", "optimal_actions", "regret", "critic_tv"]
    assert rows[0][8:] == [f"q_{n}" for n in edited["action_names"]]
    assert [float(r[7]) for r in rows[1:]] == pytest.approx([row["critic_tv"] for row in edited["states"]])
    assert [r[0] for r in rows[1:]] == [row["id"] for row in edited["states"]]
    assert [r[4] for r in rows[1:]] == [str(row["optimal"]).lower() for row in edited["states"]]
    assert [float(r[6]) for r in rows[1:]] == pytest.approx([row["regret"] for row in edited["states"]])
    # the environment view, paths and policy marks included, as stand-alone SVG and as PNG
    with page.expect_download() as download:
        page.click('#env-export button[data-export="svg"]')
    svg = Path(download.value.path()).read_text()
    assert download.value.suggested_filename.endswith("-policy.svg")
    root = ET.fromstring(svg)
    assert root.tag.endswith("svg") and "class=" not in svg
    marks_in_file = [n for n in root.iter() if n.get("data-state") and n.get("data-optimal")]
    assert len(marks_in_file) == len(edited["states"])
    assert all(("rgb(21, 128, 61)" if n.get("data-optimal") == "true" else "rgb(220, 38, 38)") in n.get("style") for n in marks_in_file)
    with page.expect_download() as download:
        page.click('#env-export button[data-export="png"]')
    png = Path(download.value.path()).read_bytes()
    assert png.startswith(PNG_SIGNATURE) and png_size(png)[0] > 300

    page.reload()
    page.wait_for_selector("#policy-summary[data-optimal]", timeout=COMPUTE_MS)
    assert page.is_checked("#policy-map") and marks() == {row["id"]: row["optimal"] for row in edited["states"]}
    before = rendered(page, "#env-view")
    page.uncheck("#policy-map")
    wait_rendered(page, "#env-view", before)
    assert marks() == {} and "policy=1" not in page.url
    assert_no_console_errors(page)


def test_deadline_edit_updates_greedy_action_and_path_as_the_api_says(page, live_server, artifacts_dir):
    token = open_dashboard(page, live_server)
    view = shown_view(page)
    state = [int(x) for x in view["state"].split(",")]
    accrued = [float(x) for x in view["accrued"].split(",")]
    before_deadline, after_deadline = deadline_pair(live_server, state, accrued, int(view["t"]))

    deadline = page.locator('#utility-form input.param-number[data-param="deadline"]')
    deadline.fill(str(before_deadline))
    token = wait_update(page, token)
    before_text = (page.inner_text("#greedy-action"), page.inner_text("#greedy-path"))
    before_actions = page.get_attribute("#greedy-path", "data-actions")

    deadline.fill(str(after_deadline))
    wait_update(page, token)
    view = shown_view(page)
    assert f"deadline={after_deadline}" in view["utility"]
    after_text = (page.inner_text("#greedy-action"), page.inner_text("#greedy-path"))
    assert after_text != before_text, "the displayed greedy action or path must change with the deadline"
    assert page.get_attribute("#greedy-path", "data-actions") != before_actions

    api = api_distribution(live_server, view)
    assert page.get_attribute("#greedy-action", "data-action") == str(api["greedy_action"])
    assert page.inner_text("#greedy-action").startswith(api["action_names"][api["greedy_action"]])
    assert page.get_attribute("#greedy-path", "data-actions") == ",".join(str(s["action"]) for s in api["rollout"]["steps"])
    # The path drawn on the map and the optimum beside it are the API's too.
    steps = [",".join(str(x) for x in s["state"]) for s in api["rollout"]["steps"]]
    assert page.get_attribute("#greedy-path", "data-path").split()[: len(steps)] == steps
    assert float(page.get_attribute("#optimum", "data-value")) == pytest.approx(api["optimum"]["value"])
    assert page.get_attribute("#attains", "data-attains") == str(api["attains"]).lower()
    assert ("attains the exact optimum" in page.inner_text("#attains")) is api["attains"]
    assert page.locator("#env-view polyline.path-greedy, #env-view circle.path-greedy").count() == 1
    assert page.locator("#env-view polyline.path-optimum, #env-view circle.path-optimum").count() == 1

    wait_settled(page)  # every panel has finished drawing before the picture
    page.screenshot(path=str(artifacts_dir / "dashboard.png"), full_page=False)
    if os.environ.get("MOCDQN_UPDATE_SCREENSHOT"):
        shutil.copyfile(artifacts_dir / "dashboard.png", DOCS_SCREENSHOT)
    assert_no_console_errors(page)


def png_size(data: bytes) -> tuple[int, int]:
    return struct.unpack(">II", data[16:24])


def test_exports_png_svg_csv_json_and_composite(page, live_server, tmp_path):
    open_dashboard(page, live_server)
    info = agent_info(live_server)
    page.select_option("#png-scale", "3")
    card = page.locator("#heatmaps .heatmap-card").first
    card_width = card.locator(".heatmap-plot").bounding_box()["width"]

    with page.expect_download() as download:
        card.locator('button[data-export="png"]').click()
    png = Path(download.value.path()).read_bytes()
    assert png.startswith(PNG_SIGNATURE) and len(png) > 10_000
    width, _ = png_size(png)
    assert width >= 2.5 * card_width, "PNG rasterised at the chosen scale"

    with page.expect_download() as download:
        card.locator('button[data-export="svg"]').click()
    svg = ET.fromstring(Path(download.value.path()).read_bytes())
    assert svg.tag.endswith("svg")
    text = " ".join(t for t in svg.itertext())
    assert info["objectives"][0] in text and info["objectives"][1] in text, "axis titles are in the SVG"

    with page.expect_download() as download:
        page.click("#composite-svg")
    composite = ET.fromstring(Path(download.value.path()).read_bytes())
    assert composite.tag.endswith("svg")
    composite_text = " ".join(composite.itertext())
    assert all(name in composite_text for name in info["action_names"]) and "E[u]" in composite_text

    with page.expect_download() as download:
        page.click("#composite-png")
    assert Path(download.value.path()).read_bytes().startswith(PNG_SIGNATURE)

    with page.expect_download() as download:
        page.click("#export-json")
    exported = json.loads(Path(download.value.path()).read_text())
    api = api_distribution(live_server, shown_view(page))
    assert exported["greedy_action"] == api["greedy_action"]
    assert [a["expected_utility"] for a in exported["actions"]] == pytest.approx([a["expected_utility"] for a in api["actions"]])

    with page.expect_download() as download:
        page.click("#export-csv")
    csv_text = Path(download.value.path()).read_text()
    assert info["objectives"][0] in csv_text.splitlines()[0]
    assert_no_console_errors(page)


def test_viser_view_renders_in_an_iframe_and_follows_the_action(page, live_server):
    open_dashboard(page, live_server)
    assert page.evaluate("document.body.dataset.webgl") == "true", "headless Chromium should have WebGL (SwiftShader)"
    assert page.get_attribute("#viser-frame", "src") is None, "viser loads only when scrolled to"
    # the scene of the view opened is drawn first (POST /view3d; the panel's signal: data-rendered)
    page.wait_for_selector("#view3d[data-rendered]", state="attached", timeout=COMPUTE_MS)
    page.locator("#view3d").scroll_into_view_if_needed()
    page.wait_for_selector("#viser-frame[data-loaded]", state="attached", timeout=COMPUTE_MS)
    frame = page.frame_locator("#viser-frame")
    frame.locator("canvas").first.wait_for(state="attached", timeout=COMPUTE_MS)
    before = rendered(page, "#view3d")
    with page.expect_response(lambda r: r.url.endswith("/api/view3d") and r.request.method == "POST"
                              and (r.request.post_data_json or {}).get("action") == 1, timeout=COMPUTE_MS) as response:
        page.locator('#actions-table tbody tr[data-action="1"]').click()
    assert response.value.ok and response.value.json()["ok"] is True
    body = response.value.request.post_data_json
    assert body["action"] == 1 and body["agent"] == live_server.dst_agent
    assert body["state"] == [int(x) for x in shown_view(page)["state"].split(",")]
    wait_rendered(page, "#view3d", before)
    assert page.get_attribute("#view3d", "data-action") == "1"
    assert shown_view(page)["action"] == "1"
    assert_no_console_errors(page)


def test_url_round_trip_restores_the_view(page, live_server):
    token = open_dashboard(page, live_server)
    info = agent_info(live_server)
    states = live_server.api(f"/api/agents/{live_server.dst_agent}/states")
    target = next(s for s in states["states"] if not s["terminal"] and s["id"] != states["start"])
    page.click(f'#env-view .state[data-state="{target["id"]}"]')
    token = wait_update(page, token)
    page.fill("#t-input", "3")
    token = wait_update(page, token)
    page.locator('#utility-form input.param-number[data-param="deadline"]').fill("17.5")
    token = wait_update(page, token)
    if len(info["learners"]) > 1:
        page.select_option("#compare-select", f"{live_server.dst_agent}:{info['learners'][-1]['index']}")
        token = wait_update(page, token)
        assert page.is_visible("#compare-card")
    page.locator('#heatmaps .heatmap-card[data-action="2"]').click()
    url = page.url
    shown = {sel: page.inner_text(sel) for sel in ("#greedy-action", "#greedy-path", "#optimum", "#answered-by", "#state-label")}

    page.reload()
    wait_update(page, None)
    assert page.url == url
    assert {sel: page.inner_text(sel) for sel in shown} == shown
    assert page.input_value("#t-input") == "3"
    assert page.input_value('#utility-form input.param-number[data-param="deadline"]') == "17.5"
    assert "chosen" in page.get_attribute('#heatmaps .heatmap-card[data-action="2"]', "class")
    if len(info["learners"]) > 1:
        assert page.is_visible("#compare-card")
        assert page.input_value("#compare-select") == f"{live_server.dst_agent}:{info['learners'][-1]['index']}"

    # A shared link opened in a fresh page restores the same view.
    other = page.context.new_page()
    other.goto(url)
    wait_update(other, None)
    assert {sel: other.inner_text(sel) for sel in shown} == shown
    other.close()
    assert_no_console_errors(page)


def test_timeline_slider_scrubs_snapshots(page, live_server):
    info = agent_info(live_server)
    if not info["has_timeline"]:
        pytest.skip(f"{info['id']} has no timeline.safetensors")
    open_dashboard(page, live_server)
    timeline = live_server.api(f"/api/agents/{info['id']}/timeline?objectives=0,1&learner=0")
    page.wait_for_selector("#timeline-card:not([hidden]) #timeline-heatmaps .heatmaplayer image", timeout=COMPUTE_MS)
    slider = page.locator("#timeline-slider")
    assert slider.get_attribute("max") == str(len(timeline["snapshots"]) - 1)
    before = wait_rendered(page, "#timeline-card", None)
    slider.fill("0")
    wait_rendered(page, "#timeline-card", before)
    assert f"{timeline['snapshots'][0]['steps']} steps" in page.inner_text("#timeline-label")
    assert page.locator("#timeline-heatmaps .heatmaplayer image").count() == info["n_actions"]
    assert_no_console_errors(page)


def test_timeline_follows_the_learner_and_utility_shown_and_says_which_state_it_holds(page, live_server):
    """The timeline scores its snapshots with the learner and utility the main card answers with (at the
    last snapshot, the trained network: the same greedy action and E[u]); another state is named as not
    the one its snapshots hold."""
    info = agent_info(live_server)
    if not info["has_timeline"]:
        pytest.skip(f"{info['id']} has no timeline.safetensors")
    spec = "dst-debt:debt=20,deadline=19"
    open_dashboard(page, live_server, f"?agent={info['id']}&utility=dst-debt%3Adebt%3D20%2Cdeadline%3D19")
    dist = live_server.api(f"/api/agents/{info['id']}/distribution", {"state": [0, 0], "utility": spec})
    page.wait_for_selector(f"#timeline-card[data-utility='{dist['utility_spec']}']:not([hidden])", timeout=COMPUTE_MS)
    timeline = live_server.api(f"/api/agents/{info['id']}/timeline?objectives=0,1&learner={dist['learner']}"
                               f"&utility=dst-debt%3Adebt%3D20%2Cdeadline%3D19")
    last = timeline["snapshots"][-1]
    assert last["greedy_action"] == dist["greedy_action"]
    eu = [a["expected_utility"] for a in dist["actions"]]
    assert [a["expected_utility"] for a in last["actions"]] == pytest.approx(eu, rel=1e-3, abs=1e-3)  # float32 sums in another order
    label = page.inner_text("#timeline-label")
    assert dist["utility_spec"] in label and "not for state" not in label
    # another state: the snapshots stay the start's, and the label says so
    other = next(st for st in live_server.api(f"/api/agents/{info['id']}/states")["states"] if st["state"] != [0, 0])
    before = rendered(page, "#timeline-card")
    page.goto(f"{live_server.url}/?agent={info['id']}&state={other['id']}&utility=dst-debt%3Adebt%3D20%2Cdeadline%3D19")
    wait_update(page, None)
    page.wait_for_function("() => document.querySelector('#timeline-label').textContent.includes('not for state')",
                           timeout=COMPUTE_MS)
    assert f"state {other['id']}" in page.inner_text("#timeline-label") and before is not None
    assert_no_console_errors(page)


def test_api_errors_are_shown_with_their_detail(page, live_server):
    open_dashboard(page, live_server)
    page.fill("#load-path", "../outside")
    with page.expect_response(lambda r: r.url.endswith("/api/agents/load")) as response:
        page.click("#load-form button[type=submit]")
    detail = response.value.json()["detail"]
    page.wait_for_selector("#messages .message.error", timeout=COMPUTE_MS)
    assert detail in page.inner_text("#messages")
    # The failed request is logged by Chromium itself ("Failed to load resource"); nothing else may be.
    assert [e for e in page.console_log.errors if "Failed to load resource" not in e] == []


def test_the_training_form_offers_what_the_environments_declare(page, live_server):
    """The form is built from GET /api/environments (no environment is named in the page): each
    environment's maps, whether it keeps a subset of objectives, the utility it suggests."""
    open_dashboard(page, live_server)
    environments = live_server.api("/api/environments")
    page.wait_for_selector(f"#train-panel[data-environments='{len(environments)}']")
    assert page.eval_on_selector_all("#train-env option", "os => os.map(o => o.value)") == [e["name"] for e in environments]
    for env in environments:
        page.select_option("#train-env", env["name"])
        assert page.input_value("#train-utility") == env["default_utility"]
        assert page.is_disabled("#train-map") == (not env["maps"])
        assert page.eval_on_selector_all("#train-map option", "os => os.map(o => o.textContent)") == env["maps"]
        assert page.is_disabled("#train-objectives") == (not env["any_objectives"])
    assert_no_console_errors(page)


def test_training_run_streams_progress_and_cancels(page, live_server):
    open_dashboard(page, live_server)
    page.wait_for_selector("#train-panel[data-environments]")
    page.select_option("#train-env", "deep-sea-treasure")
    page.fill("#train-utility", "dst-debt:debt=20,deadline=19")
    page.fill("#train-steps", "200000")
    with page.expect_response(lambda r: r.url.endswith("/api/runs") and r.request.method == "POST") as response:
        page.click("#train-start")
    assert response.value.status == 202
    run_id = response.value.json()["id"]
    page.wait_for_selector("#curve-card:not([hidden]) #curve-plot .main-svg", timeout=COMPUTE_MS)
    page.wait_for_function("document.querySelector('#run-status').textContent.includes('running')", timeout=COMPUTE_MS)
    assert page.is_enabled("#train-cancel")
    page.click("#train-cancel")
    page.wait_for_function("document.querySelector('#run-status').textContent.includes('cancelled')", timeout=COMPUTE_MS)
    assert live_server.api(f"/api/runs/{run_id}")["status"] == "cancelled"
    assert page.is_enabled("#train-start")
    assert_no_console_errors(page)


def test_expression_utility_rescalarises_and_matches_the_api(page, live_server):
    token = open_dashboard(page, live_server)
    page.select_option("#utility-family", "expr")
    token = wait_update(page, token)
    page.fill("#utility-expr", "where(r0 >= 10, r0 + r1, -50)")
    wait_update(page, token)
    view = shown_view(page)
    assert view["utility"] == "expr:where(r0 >= 10, r0 + r1, -50)"
    api = api_distribution(live_server, view)
    assert api["answered_by"] == "rescalarised"
    assert page.get_attribute("#answered-by", "data-answered-by") == "rescalarised"
    assert "may miss the new optimum" in page.inner_text("#answered-by")
    assert page.get_attribute("#greedy-action", "data-action") == str(api["greedy_action"])
    assert float(page.get_attribute("#optimum", "data-value")) == pytest.approx(api["optimum"]["value"])
    assert_no_console_errors(page)


def test_view_state_codec_round_trips(page, live_server):
    """url.js in the page itself: every view the page writes reads back identically. The utility travels
    as the text it is (the page never parses a compact spec: the backend does); JSON reads back as JSON."""
    page.goto(f"{live_server.url}/static/index.html")
    result = page.evaluate("""async () => {
        const s = await import('/static/js/url.js');
        const utilities = [
            'dst-debt:debt=20,deadline=17.5,fee=1,penalty=-100',
            'ideal-distance:w=0.25,0.75,ideal=10,12.5',
            'product',
            'expr:min(r0, 2*r1) - c; c=1',
            {name: 'dst-debt', params: {debt: 20, deadline: 17.5}},
        ];
        const sweeps = [
            null,
            {param: 'deadline', from: 12, to: 22.5, n: 11, param2: null, from2: null, to2: null, n2: null},
            {param: 'deadline', from: -3, to: 2, n: 2, param2: 'debt', from2: 19.9, to2: 23.7, n2: 101},
        ];
        const out = [];
        utilities.forEach((utility, i) => {
            const view = {...s.emptyView(), agent: 'a', learner: 3, state: '2,1', accrued: [8.2, -2], t: 3,
                          pair: [0, 1], utility, action: 1, compare: {agent: 'b', learner: null}, sweep: sweeps[i % 3],
                          policy: i % 2 === 1, contours: i !== 2, truth: i === 3};
            out.push([view, s.viewFromQuery(s.queryFromView(view)), s.queryFromView(view)]);
        });
        // malformed sweeps are dropped, not thrown: too many values, not a number, a second axis repeating the first
        const dropped = ['sweep=deadline:1:2:102', 'sweep=deadline:1:x:5', 'sweep=1bad:1:2:5', 'sweep=deadline:1:2']
            .map((q) => s.viewFromQuery(q).sweep);
        const repeated = s.viewFromQuery('sweep=debt:1:2:5&sweep2=debt:3:4:5').sweep;
        // a link made before: the compact spec kept verbatim, JSON parsed, malformed JSON dropped
        const linked = ['utility=dst-debt%3Adebt%3D20%2Cdeadline%3D17', 'utility=%7B%22name%22%3A%22product%22%7D', 'utility=%7Bnope']
            .map((q) => s.viewFromQuery(q).utility);
        return {out, dropped, repeated, linked, parser: 'parseCompact' in s || 'toCompact' in s};
    }""")
    for written, read, query in result["out"]:
        assert read == written, query
    assert "utility=dst-debt%3Adebt%3D20%2Cdeadline%3D17.5%2Cfee%3D1%2Cpenalty%3D-100" in result["out"][0][2]
    assert result["dropped"] == [None, None, None, None]
    assert result["repeated"] == {"param": "debt", "from": 1, "to": 2, "n": 5, "param2": None, "from2": None, "to2": None, "n2": None}
    assert result["linked"] == ["dst-debt:debt=20,deadline=17", {"name": "product", "params": {}}, None]
    assert result["parser"] is False, "the compact grammar lives in the backend only"


def test_toy_graph_greys_the_illegal_action(page, live_server):
    agents = {a["id"]: a for a in live_server.api("/api/agents")}
    if "toy-product" not in agents:
        pytest.skip("the shipped toy-product agent is not in agents/")
    token = open_dashboard(page, live_server, "?agent=toy-product")
    assert page.locator("#env-view .node.state").count() == 6
    page.click('#env-view .state[data-state="1"]')  # s1: a single legal action (paper Fig. 1)
    wait_update(page, token)
    api = api_distribution(live_server, shown_view(page))
    legal = [a["legal"] for a in api["actions"]]
    assert legal.count(False) == 1
    illegal = legal.index(False)
    card = page.locator(f'#heatmaps .heatmap-card[data-action="{illegal}"]')
    assert "illegal" in card.get_attribute("class")
    assert "(illegal)" in card.locator("svg.svg-figure .title").text_content()
    assert "illegal" in page.get_attribute(f'#actions-table tbody tr[data-action="{illegal}"]', "class")
    assert page.get_attribute("#greedy-action", "data-action") == str(legal.index(True))
    assert_no_console_errors(page)


def test_plot_builders_on_a_worked_example(page, live_server):
    """plots/ is pure: a 2-action, 3 x 4 example checked against Figure 2's conventions."""
    page.goto(f"{live_server.url}/static/index.html")
    out = page.evaluate("""async () => {
        const p = await import('/static/js/plots/index.js');
        const zeros = () => [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]];
        const a0 = zeros(); a0[2][1] = 1;                 // all mass at (y = 20, x = 1)
        const a1 = zeros(); a1[0][3] = 0.5; a1[1][0] = 0.5;
        const dist = {
            pair: [0, 1], objective_names: ['treasure', 'time'], action_names: ['up', 'down'],
            axes: [[0, 10, 20], [0, 1, 2, 3]], greedy_action: 1,
            support: {v_min: [0, 0], v_max: [20, 3], n_atoms: [3, 4]},
            actions: [
                {action: 0, name: 'up', legal: true, expected_return: [20, 1], expected_utility: 2.5, joint: a0,
                 marginals: [[0, 0, 1], [0, 1, 0, 0]]},
                {action: 1, name: 'down', legal: true, expected_return: [5, 1.5], expected_utility: 3.25, joint: a1,
                 marginals: [[0.5, 0.5, 0], [0.5, 0, 0, 0.5]]},
            ],
        };
        const heat = p.heatmapFigure(dist, 1, {box: p.massBox(dist.actions, 1e-3, 0)});
        const composite = p.compositeFigure(dist);
        return {
            box: p.massBox(dist.actions, 1e-3, 0),
            zmax: p.jointMax(dist.actions),
            x: heat.data[0].x, y: heat.data[0].y, z: heat.data[0].z,
            xtitle: heat.layout.xaxis.title.text, ytitle: heat.layout.yaxis.title.text,
            yrange: heat.layout.yaxis.range, title: heat.layout.title.text,
            marker: (({x, y}) => [x[0], y[0]])(heat.data.find((t) => (t.hovertemplate || '').startsWith('E[Z]'))),
            compositeHeatmaps: composite.data.filter((t) => t.type === 'heatmap').map((t) => [t.coloraxis, t.xaxis, t.yaxis]),
            compositeTitles: composite.layout.annotations.map((a) => a.text),
            cmax: composite.layout.coloraxis.cmax,
            atoms: p.atomValues(dist.support),
            // a far penalty (-100), however many cells it covers, is its own level; a 1-2-5 step above it
            levels: p.utilityLevels([...Array(30).fill(-100), ...Array.from({length: 40}, (_, k) => -5 + k * 0.25)]).bins.map((b) => b.lo),
            even: p.utilityLevels(Array.from({length: 21}, (_, k) => k * 0.3)).bins.map((b) => b.lo),
            flat: p.utilityLevels([3, 3, 3]),
            // truth over a pair of three objectives: points merged by the shown two, the box grown to hold them
            truth: (() => {
                const t0 = {points: [[20, 1, 5], [20, 1, 7], [0, 3, 1]], probs: [0.25, 0.25, 0.5], tv: 0.5};
                const d = {...dist, truth: {actions: [t0, null]}};
                const t = p.truthTrace(d, 0);
                const far = p.truthTrace({...dist, truth: {actions: [{points: [[-7, 1, 0], [10, 9, 0]], probs: [0.5, 0.5], tv: 1}]}}, 0);
                return {x: t.x, y: t.y, p: t.customdata.map((c) => c[0]), none: p.truthTrace(d, 1),
                        box: p.withTruth([[2, 2], [1, 1]], d, 0), far: {x: far.x, y: far.y, symbols: far.marker.symbol}};
            })(),
            withMap: (() => {
                const grid = [[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]];
                const d = {...dist, utility_map: {kind: 'exact', grid, per_action: null}};
                const f = p.heatmapFigure(d, 0, {contours: true});
                const off = p.heatmapFigure(d, 0, {});
                return {types: f.data.map((t) => t.type), levels: f.data.filter((t) => t.meta?.level).map((t) => t.name),
                        custom: f.data[0].customdata, hover: f.data[0].hovertemplate, offTypes: off.data.map((t) => t.type)};
            })(),
        };
    }""")
    assert out["box"] == [[0, 2], [0, 3]]
    assert out["zmax"] == 1
    # Figure 2: Y is the pair's first objective (rows of `joint`), X its second.
    assert out["y"] == [0, 10, 20] and out["x"] == [0, 1, 2, 3]
    assert out["ytitle"] == "return on treasure" and out["xtitle"] == "return on time"
    assert out["yrange"] == [-5, 25]
    assert "down" in out["title"] and "greedy" in out["title"] and "3.25" in out["title"]
    assert out["marker"] == [1.5, 5], "E[Z] marked at (x = time, y = treasure)"
    assert out["compositeHeatmaps"] == [["coloraxis", "x", "y"], ["coloraxis", "x2", "y2"]]
    assert "E[u] = 2.5" in out["compositeTitles"][0] and "greedy" in out["compositeTitles"][1]
    assert out["cmax"] == 1
    assert out["atoms"] == [[0, 10, 20], [0, 1, 2, 3]]
    assert out["levels"] == [-100, -6, -4, -2, 0, 2, 4]
    assert out["flat"] is None
    assert out["even"] == [0, 2, 4, 6]
    grid = [[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]]
    # heatmap, the mass cells' outline, a boundary per level below the top (few values: each its own), E[Z]
    assert out["withMap"]["types"] == ["heatmap"] + ["scatter"] * 7
    assert out["withMap"]["levels"] == ["u = 0", "u = 1", "u = 2", "u = 3", "u = 4"]
    assert out["withMap"]["custom"] == grid and "u = %{customdata" in out["withMap"]["hover"]
    assert out["withMap"]["offTypes"] == ["heatmap", "scatter", "scatter"]
    assert out["truth"]["x"] == [1, 3] and out["truth"]["y"] == [20, 0] and out["truth"]["p"] == [0.5, 0.5]
    assert out["truth"]["none"] is None and out["truth"]["box"] == [[0, 2], [1, 3]]
    # beyond the support (y in 0..20, x in 0..3): drawn on its edge as a diamond
    assert out["truth"]["far"] == {"x": [1, 3], "y": [0, 10], "symbols": ["diamond-open", "diamond-open"]}


def test_threshold_sliders_follow_the_support_and_values_beyond_it_are_flagged(page, live_server):
    """The debt slider spans the treasure the agent's support represents; a debt outside it is
    answered with the API's caveat, shown beside the decision."""
    token = open_dashboard(page, live_server)
    info = agent_info(live_server)
    lo, hi = info["support"]["v_min"][0], info["support"]["v_max"][0]
    slider = page.locator('#utility-form input[type="range"][data-param="debt"]')
    assert float(slider.get_attribute("min")) == pytest.approx(min(lo, 20.0))
    assert float(slider.get_attribute("max")) == pytest.approx(max(hi, 20.0))
    assert page.locator("#caveats").is_hidden()

    debt = page.locator('#utility-form input.param-number[data-param="debt"]')
    outside = lo - 1.0
    debt.fill(str(outside))
    wait_update(page, token)
    api = api_distribution(live_server, shown_view(page))
    assert api["caveats"] and f"debt={outside:g}" in api["caveats"][0]
    assert page.locator("#caveats").is_visible()
    assert page.locator("#caveats li").all_inner_texts() == api["caveats"]
    assert_no_console_errors(page)


def test_parameter_sweep_plots_what_the_api_says_and_exports_it(page, live_server, artifacts_dir):
    """Sweeping the deadline: one point per value, the greedy and optimum lines as the API gives
    them, the summary's count of values that attain the optimum, PNG/SVG/CSV exports, and the
    plot marked stale when the view moves on."""
    token = open_dashboard(page, live_server)
    view = shown_view(page)
    page.select_option("#sweep-param", "deadline")
    info = agent_info(live_server)
    lo, hi = -info["support"]["v_max"][1], -info["support"]["v_min"][1]
    assert float(page.input_value("#sweep-from")) == pytest.approx(lo)
    assert float(page.input_value("#sweep-to")) == pytest.approx(hi)
    page.fill("#sweep-from", "12")
    page.fill("#sweep-to", "22")
    page.fill("#sweep-n", "11")
    page.click("#sweep-run")
    wait_sweep(page, 11)

    values = [float(v) for v in range(12, 23)]
    api = live_server.api(f"/api/agents/{live_server.dst_agent}/sweep", {
        "state": [int(x) for x in view["state"].split(",")], "accrued": [float(x) for x in view["accrued"].split(",")],
        "t": int(view["t"]), "utility": view["utility"], "learner": None, "param": "deadline", "values": values})
    traces = page.evaluate("() => document.getElementById('sweep-plot').data.map(d => ({name: d.name, x: d.x, y: d.y}))")
    by_name = {t["name"]: t for t in traces}
    assert by_name["greedy policy"]["x"] == values
    assert by_name["greedy policy"]["y"] == pytest.approx([p["policy_value"] for p in api["points"]])
    assert by_name["exact optimum"]["y"] == pytest.approx([p["optimum_value"] for p in api["points"]])
    missed = [p["value"] for p in api["points"] if p["attains"] is False]
    assert by_name["misses the optimum"]["x"] == missed
    hits = sum(bool(p["attains"]) for p in api["points"])
    assert f"attains the exact optimum at {hits} of 11 values of deadline" in page.inner_text("#sweep-summary")
    wait_settled(page)
    page.locator("#sweep-card").screenshot(path=str(artifacts_dir / "sweep.png"))

    with page.expect_download() as download:
        page.click("#sweep-csv")
    rows = Path(download.value.path()).read_text().splitlines()
    assert rows[0].startswith("value,utility,learner,answered_by,greedy_action,policy_value,rollout_utility,optimum_value")
    assert len(rows) == 12 and [float(r.split(",")[0]) for r in rows[1:]] == values
    for fmt in ("png", "svg"):
        with page.expect_download() as download:
            page.click(f'#sweep-card button[data-export="{fmt}"]')
        data = Path(download.value.path()).read_bytes()
        assert data.startswith(PNG_SIGNATURE) if fmt == "png" else b"deadline" in data

    # another state: the sweep no longer describes the view
    states = live_server.api(f"/api/agents/{live_server.dst_agent}/states")
    other = next(s for s in states["states"] if s["id"] != view["state"] and not s["terminal"])
    page.click(f'#env-view .state[data-state="{other["id"]}"]')
    wait_update(page, token)
    assert page.get_attribute("#sweep-summary", "data-stale") == "true"
    assert_no_console_errors(page)


def test_sweep_travels_in_the_link_and_runs_again(page, live_server):
    """The page URL carries the sweep last run: reloading it (or opening it elsewhere) fills the form and
    plots the same points; a link naming a parameter the utility lacks says so."""
    open_dashboard(page, live_server)
    page.select_option("#sweep-param", "deadline")
    page.select_option("#sweep-param2", "debt")
    for field, value in (("sweep-from", "14"), ("sweep-to", "18"), ("sweep-n", "5"),
                         ("sweep-from2", "20"), ("sweep-to2", "22"), ("sweep-n2", "3")):
        page.fill(f"#{field}", value)
    page.click("#sweep-run")
    wait_sweep(page, 15)
    query = urllib.parse.parse_qs(urllib.parse.urlparse(page.url).query)
    assert query["sweep"] == ["deadline:14:18:5"] and query["sweep2"] == ["debt:20:22:3"]
    heat = "() => document.getElementById('sweep-plot').data.map(d => ({name: d.name, x: d.x, y: d.y, z: d.z}))"
    traces, summary = page.evaluate(heat), page.inner_text("#sweep-summary")

    url = page.url
    other = page.context.new_page()
    other.console_log = ConsoleLog(other)
    other.goto(url)
    wait_sweep(other, 15)
    assert other.evaluate(heat) == traces
    assert other.inner_text("#sweep-summary") == summary
    assert [other.input_value(f"#{f}") for f in ("sweep-param", "sweep-from", "sweep-to", "sweep-n")] == ["deadline", "14", "18", "5"]
    assert other.input_value("#sweep-param2") == "debt"
    assert other.url == url
    assert_no_console_errors(other)

    other.goto(url.replace("sweep=deadline", "sweep=nosuch"))
    other.wait_for_selector("#messages .message.error", timeout=COMPUTE_MS)
    message = other.inner_text("#messages")
    assert "sweep nosuch from the link" in message and "deadline" in message
    assert "sweep=" not in other.url
    other.close()


def test_parameter_map_over_debt_and_deadline_is_the_api_grid(page, live_server, artifacts_dir):
    """Two parameters: both heatmaps (greedy rollout, exact optimum) are the API's returns on the
    first shown objective, row by row, with a cross at every miss."""
    open_dashboard(page, live_server)
    view = shown_view(page)
    page.select_option("#sweep-param", "deadline")
    page.select_option("#sweep-param2", "debt")
    assert page.locator("#sweep-from2").is_visible()
    page.fill("#sweep-from", "14")
    page.fill("#sweep-to", "20")
    page.fill("#sweep-n", "7")
    page.fill("#sweep-from2", "20")
    page.fill("#sweep-to2", "23")
    page.fill("#sweep-n2", "4")
    page.click("#sweep-run")
    wait_sweep(page, 28)

    values, values2 = [float(v) for v in range(14, 21)], [20.0, 21.0, 22.0, 23.0]
    api = live_server.api(f"/api/agents/{live_server.dst_agent}/sweep", {
        "state": [int(x) for x in view["state"].split(",")], "accrued": [float(x) for x in view["accrued"].split(",")],
        "t": int(view["t"]), "utility": view["utility"], "learner": None,
        "param": "deadline", "values": values, "param2": "debt", "values2": values2})
    traces = page.evaluate(
        "() => document.getElementById('sweep-plot').data.map(d => ({name: d.name, type: d.type, x: d.x, y: d.y, z: d.z}))")
    by_name = {t["name"]: t for t in traces}
    for name, key in (("greedy rollout", "rollout_return"), ("exact optimum", "optimum_return")):
        heat = by_name[name]
        assert heat["type"] == "heatmap" and heat["x"] == values and heat["y"] == values2
        expected = [[api["points"][r * 7 + c][key][0] for c in range(7)] for r in range(4)]
        assert heat["z"] == [pytest.approx(row) for row in expected]
    missed = [(p["value"], p["value2"]) for p in api["points"] if p["attains"] is False]
    assert list(zip(by_name["misses the optimum"]["x"], by_name["misses the optimum"]["y"])) == missed
    hits = sum(bool(p["attains"]) for p in api["points"])
    assert f"attains the exact optimum at {hits} of 28 points of (deadline, debt)" in page.inner_text("#sweep-summary")
    with page.expect_download() as download:
        page.click("#sweep-csv")
    rows = Path(download.value.path()).read_text().splitlines()
    assert rows[0].startswith("value,value2,utility") and len(rows) == 29
    wait_settled(page)
    page.locator("#sweep-card").screenshot(path=str(artifacts_dir / "sweep-map.png"))
    assert_no_console_errors(page)


def test_a_change_redraws_only_the_panels_that_depend_on_it(page, live_server):
    """The store calls a panel only when a key it depends on changed: toggling the contours redraws the
    heatmaps (with the same numbers) and the composite (which draws them too), not the decision, marginals
    or environment; choosing an action marks it without redrawing any plot."""
    token = open_dashboard(page, live_server)
    others = [".summary-card", "#marginals-plot", "#env-view"]
    before = {sel: rendered(page, sel) for sel in others}
    assert all(before.values()), before
    heat, composite = rendered(page, "#heatmaps"), wait_composite(page)
    page.uncheck("#utility-contours")
    heat = wait_rendered(page, "#heatmaps", heat)
    composite = wait_rendered(page, "#composite-plot", composite)
    assert {sel: rendered(page, sel) for sel in others} == before
    assert ready_token(page) == token, "no new request for a drawing option"
    api = api_distribution(live_server, shown_view(page))
    z = page.evaluate("() => [...document.querySelectorAll('#heatmaps .heatmap-plot')].map((p) => p.data[0].z)")
    assert z == [a["joint"] for a in api["actions"]]

    page.locator('#heatmaps .heatmap-card[data-action="1"]').click()
    page.wait_for_selector('#actions-table tbody tr[data-action="1"].chosen')
    assert "chosen" in page.get_attribute('#heatmaps .heatmap-card[data-action="1"]', "class")
    assert rendered(page, "#heatmaps") == heat and {sel: rendered(page, sel) for sel in others} == before
    assert rendered(page, "#composite-plot") == composite
    assert shown_view(page)["action"] == "1"
    assert_no_console_errors(page)


def test_a_typed_spec_is_parsed_by_the_backend_and_a_refused_one_keeps_the_view(page, live_server):
    """The page sends a typed compact spec as it is: the sliders then show the parameters the API parsed,
    the link carries the text; a spec the API refuses is named with the API's own detail and the view
    (and its link) stay as they were."""
    token = open_dashboard(page, live_server)
    page.fill("#utility-spec", "dst-debt: debt=20, deadline=17")
    page.press("#utility-spec", "Enter")
    token = wait_update(page, token)
    view = shown_view(page)
    assert view["utility"] == "dst-debt: debt=20, deadline=17"
    api = api_distribution(live_server, view)
    assert api["utility"]["params"]["deadline"] == 17
    deadline = page.locator('#utility-form input.param-number[data-param="deadline"]')
    assert float(deadline.input_value()) == 17
    assert float(page.locator('#utility-form input.param-number[data-param="fee"]').input_value()) == api["utility"]["params"]["fee"]
    assert page.get_attribute("#greedy-action", "data-action") == str(api["greedy_action"])
    assert float(page.get_attribute("#optimum", "data-value")) == pytest.approx(api["optimum"]["value"])

    bad = "dst-debt:debt=20,deadline=seventeen"
    try:
        live_server.api(f"/api/agents/{live_server.dst_agent}/distribution",
                        {"state": [int(x) for x in view["state"].split(",")], "utility": bad})
        pytest.fail("the API accepted a deadline that is not a number")
    except urllib.error.HTTPError as error:
        detail = json.loads(error.read())["detail"]
    url = page.url
    page.fill("#utility-spec", bad)
    page.press("#utility-spec", "Enter")
    page.wait_for_selector('#messages .message.error[data-key="utility"]', timeout=COMPUTE_MS)
    assert detail in page.inner_text("#messages")
    assert page.url == url and float(deadline.input_value()) == 17
    assert page.input_value("#utility-spec") == bad, "the refused text stays there to be corrected"
    # an edit from there goes on from the view kept
    deadline.fill("16")
    wait_update(page, ready_token(page))
    assert "deadline=16" in shown_view(page)["utility"]
    assert [e for e in page.console_log.errors if "Failed to load resource" not in e] == []


def test_a_new_pair_redraws_the_heatmaps_not_the_decision(page, live_server):
    """Another pair of objectives is a new request whose decision (E[u], greedy action, paths, marginals)
    is the same: the heatmaps are redrawn with the API's joints of the new pair, the decision, marginals
    and environment are not redrawn."""
    agents = {a["id"]: a for a in live_server.api("/api/agents")}
    if "fruit-tree-3-product" not in agents:
        pytest.skip("the shipped fruit-tree-3-product agent is not in agents/")
    info = agents["fruit-tree-3-product"]
    token = open_dashboard(page, live_server, "?agent=fruit-tree-3-product")
    others = [".summary-card", "#marginals-plot", "#env-view"]
    before = {sel: rendered(page, sel) for sel in others}
    heat = rendered(page, "#heatmaps")
    page.select_option("#pair-j", "2")
    wait_update(page, token)
    view = shown_view(page)
    assert view["pair"] == "0,2"
    assert rendered(page, "#heatmaps") != heat
    assert {sel: rendered(page, sel) for sel in others} == before
    api = api_distribution(live_server, view)
    card = page.locator("#heatmaps .heatmap-card").first
    assert card.locator(".xtitle").text_content() == f"return on {info['objectives'][2]}"
    z = page.evaluate("() => [...document.querySelectorAll('#heatmaps .heatmap-plot')].map((p) => p.data[0].z)")
    assert z == [a["joint"] for a in api["actions"]]
    assert page.get_attribute("#greedy-action", "data-action") == str(api["greedy_action"])
    assert_no_console_errors(page)
