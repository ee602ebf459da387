"""Operating the dashboard (issue 21, "Hard to operate"): target sizes, keyboard, a phone's width, what the
exports are called and say, colours that tell outcomes apart.

Like test_dashboard.py, every wait is on one of the page's own ready signals (body[data-ready], a panel's
data-rendered), never on time.
"""
from __future__ import annotations

import itertools
import math
import urllib.parse
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from tests.browser.conftest import ConsoleLog
from tests.browser.test_dashboard import (
    COMPUTE_MS,
    api_distribution,
    assert_no_console_errors,
    open_dashboard,
    shown_view,
    wait_composite,
    wait_sweep,
    wait_update,
)

pytestmark = pytest.mark.timeout(900)

TREE_AGENT = "fruit-tree-3-product"  # depth 7: 255 states, 128 leaves
TARGET_PX = 24  # WCAG 2.2 target size (minimum)


@pytest.fixture
def phone(browser):
    """A page at a phone's width (390 px), in a context of its own."""
    context = browser.new_context(viewport={"width": 390, "height": 844}, accept_downloads=True)
    page = context.new_page()
    page.console_log = ConsoleLog(page)
    page.set_default_timeout(90_000)
    yield page
    context.close()


def open_agent(page, server, agent: str) -> str:
    return open_dashboard(page, server, "?" + urllib.parse.urlencode({"agent": agent}))


def tree_agent(server) -> str:
    ids = [a["id"] for a in server.api("/api/agents")]
    if TREE_AGENT not in ids:
        pytest.skip(f"the shipped {TREE_AGENT} agent is not in agents/")
    return TREE_AGENT


def turn_policy_map_on(page) -> None:
    page.check("#policy-map")
    page.wait_for_selector("#policy-summary[data-optimal]", timeout=COMPUTE_MS)


def download(page, click) -> tuple[str, Path]:
    with page.expect_download() as info:
        click()
    return info.value.suggested_filename, Path(info.value.path())


# ----------------------------------------------------------------------------- a phone's width


def test_at_390_px_the_page_does_not_scroll_sideways_and_plots_fit(phone, live_server):
    """At 390 px nothing is wider than the screen (the fruit tree's wide drawing scrolls inside its card),
    and the plots are drawn at their card's width."""
    for agent in (live_server.dst_agent, tree_agent(live_server)):
        open_agent(phone, live_server, agent)
        wait_composite(phone)
        sizes = phone.evaluate("""() => ({
            scroll: document.documentElement.scrollWidth,
            plots: ['marginals-plot', 'composite-plot'].map((id) => {
                const plot = document.getElementById(id);
                return [plot.clientWidth, plot.querySelector('.main-svg').getBoundingClientRect().width];
            }),
            env: document.getElementById('env-view').getBoundingClientRect().right,
        })""")
        assert sizes["scroll"] <= 390, f"{agent}: the page is {sizes['scroll']} px wide at a 390 px viewport"
        assert sizes["env"] <= 390
        for card, drawn in sizes["plots"]:
            assert 0 < drawn <= card + 1, f"{agent}: a plot {drawn} px wide in a {card} px card"
    assert_no_console_errors(phone)


# ----------------------------------------------------------------------------- the environment view


TARGETS_JS = """() => {
    const boxes = [...document.querySelectorAll('#env-view .state')].map((node) => {
        const r = node.getBoundingClientRect();
        return { id: node.dataset.state, w: r.width, h: r.height, x: r.x + r.width / 2, y: r.y + r.height / 2 };
    });
    let closest = Infinity;
    // spacing (WCAG 2.5.8): no two targets' centres nearer than the target size
    for (let i = 0; i < boxes.length; i++) for (let j = i + 1; j < boxes.length; j++)
        closest = Math.min(closest, Math.hypot(boxes[i].x - boxes[j].x, boxes[i].y - boxes[j].y));
    return { count: boxes.length, smallest: Math.min(...boxes.map((b) => Math.min(b.w, b.h))), closest };
}"""


def test_every_state_of_the_environment_view_is_a_24_px_target(page, live_server):
    """On every layout (DST's grid, the fruit tree, the toy graph) each clickable state's hit area is
    24 x 24 px or more on screen, and no two are nearer than that."""
    agents = [live_server.dst_agent, tree_agent(live_server)]
    agents += [a["id"] for a in live_server.api("/api/agents") if a["id"] == "toy-product"]
    for agent in agents:
        open_agent(page, live_server, agent)
        targets = page.evaluate(TARGETS_JS)
        assert targets["count"] == len(live_server.api(f"/api/agents/{agent}/states")["states"])
        assert targets["smallest"] >= TARGET_PX, (agent, targets)
        assert targets["closest"] >= TARGET_PX, (agent, targets)
        if agent == TREE_AGENT:
            # a node reached by scrolling the drawing (the last one above the leaves) is clicked and selected
            node = page.locator("#env-view .state:not(.leaf)").last
            token = page.evaluate("document.body.dataset.ready")
            node.click()
            wait_update(page, token)
            assert shown_view(page)["state"] == node.get_attribute("data-state")
    assert_no_console_errors(page)


MARK_JS = """() => {
    const svg = document.querySelector('#env-view svg');
    const selected = svg.querySelector('.state.selected').dataset.state;
    const mark = svg.querySelector('.markers > *');
    const policy = svg.querySelector(`.policy [data-state="${CSS.escape(selected)}"]`);
    const after = (a, b) => Boolean(b.compareDocumentPosition(a) & Node.DOCUMENT_POSITION_FOLLOWING);
    const box = (el) => { const r = el.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; };
    const painted = [...svg.querySelectorAll('.policy > *, .paths > *, .state')];
    return {
        selected,
        mark: box(mark),
        policy: policy ? box(policy) : null,
        markOnTop: painted.every((el) => after(mark, el)),
        labelsOverPaths: [...svg.querySelectorAll('.treasure-value')].every((label) =>
            [...svg.querySelectorAll('.paths > *')].every((path) => after(label, path))),
        labels: svg.querySelectorAll('.treasure-value').length,
    };
}"""


@pytest.mark.parametrize("which", ["dst", "tree"])
def test_the_selected_states_mark_is_drawn_on_top_around_its_policy_mark(page, live_server, which):
    """With the policy map on, the selected state's mark is painted after every path, state and policy
    mark, encloses the state's own policy mark and is a target's size; treasure values sit above the paths."""
    agent = live_server.dst_agent if which == "dst" else tree_agent(live_server)
    open_agent(page, live_server, agent)
    turn_policy_map_on(page)
    found = page.evaluate(MARK_JS)
    assert found["markOnTop"], found
    assert found["policy"] is not None, f"no policy mark at the selected state {found['selected']}"
    (ml, mt, mr, mb), (pl, pt, pr, pb) = found["mark"], found["policy"]
    assert ml <= pl and mt <= pt and mr >= pr and mb >= pb, \
        f"the selected mark {found['mark']} does not enclose its policy mark {found['policy']}"
    assert min(mr - ml, mb - mt) >= TARGET_PX, found
    if which == "dst":
        assert found["labels"] > 0 and found["labelsOverPaths"], "treasure values must be painted above the paths"
    assert_no_console_errors(page)


# ----------------------------------------------------------------------------- the keyboard


FOCUSED_STATE_JS = "() => document.activeElement?.closest?.('#env-view .state')?.dataset.state ?? null"


def test_tab_reaches_the_environment_view_once_arrows_move_and_enter_selects(page, live_server):
    """The drawing is one Tab stop (the selected state); the arrow keys move between states; Enter selects
    the focused one; Tab then leaves the drawing."""
    token = open_dashboard(page, live_server)
    selected = shown_view(page)["state"]
    page.focus('#env-export button[data-export="svg"]')  # the control just before the drawing
    page.keyboard.press("Tab")
    assert page.evaluate(FOCUSED_STATE_JS) == selected
    for key in ("ArrowDown", "ArrowRight", "ArrowDown"):
        before = page.evaluate(FOCUSED_STATE_JS)
        page.keyboard.press(key)
        now = page.evaluate(FOCUSED_STATE_JS)
        if now not in (None, before):
            break
    assert now not in (None, selected), "the arrow keys move the focus to a neighbouring state"
    page.keyboard.press("Enter")
    wait_update(page, token)
    assert shown_view(page)["state"] == now
    assert page.evaluate(FOCUSED_STATE_JS) == now, "the focus stays on the state selected"
    page.keyboard.press("Tab")
    assert page.evaluate(FOCUSED_STATE_JS) is None, "Tab leaves the drawing (one stop, not one per state)"
    page.keyboard.press("Shift+Tab")
    assert page.evaluate(FOCUSED_STATE_JS) == now, "Shift+Tab comes back to the state selected"
    assert_no_console_errors(page)


def test_tab_walks_every_enabled_control_of_the_page(page, live_server):
    """Tab from the top reaches every visible enabled control (buttons, fields, toggles, the policy map,
    the sweep form, the run form, the plots' export buttons), and the environment view exactly once."""
    open_dashboard(page, live_server)
    expected = page.evaluate("""() => [...document.querySelectorAll(
            'button, input, select, textarea, a[href], [tabindex]:not([tabindex="-1"])')]
        .filter((el) => !el.disabled && el.getClientRects().length && getComputedStyle(el).visibility !== 'hidden'
            && !el.closest('#env-view') && el.tabIndex >= 0)
        .map((el) => el.id || el.outerHTML.slice(0, 120))""")
    page.evaluate("document.activeElement?.blur()")
    page.evaluate("window.focus()")
    reached, env_stops = [], 0
    seen = set()
    for _ in range(len(expected) + 200):
        page.keyboard.press("Tab")
        key, in_env = page.evaluate("""() => {
            const el = document.activeElement;
            return [el === document.body ? null : el.id || el.outerHTML.slice(0, 120), Boolean(el.closest('#env-view'))];
        }""")
        if key is None or in_env:
            env_stops += in_env
            if key is None and reached:
                break
            continue
        if key in seen and key == reached[0]:
            break  # round the page once
        if key not in seen:
            seen.add(key)
            reached.append(key)
    missing = [k for k in expected if k not in seen]
    assert not missing, f"not reachable by Tab: {missing}"
    assert env_stops == 1, f"the environment view took {env_stops} Tab stops"
    assert_no_console_errors(page)


# ----------------------------------------------------------------------------- exports


def test_every_export_follows_one_name_scheme_that_carries_the_utility(page, live_server):
    """Figure 2 under two utilities gets two names, each with its utility; every export (env, heatmap,
    composite, marginals) and the API's CSV share one scheme: agent, learner, state, t, accrued, utility,
    panel."""
    token = open_dashboard(page, live_server)
    first, _ = download(page, lambda: page.click("#composite-png"))
    page.locator('#utility-form input.param-number[data-param="deadline"]').fill("16")
    token = wait_update(page, token)
    second, _ = download(page, lambda: page.click("#composite-png"))
    assert first != second
    assert "deadline=16" in second and "deadline=16" not in first

    view = shown_view(page)
    api = api_distribution(live_server, view)
    csv_name, _ = download(page, lambda: page.click("#export-csv"))
    assert csv_name.endswith("_distribution.csv")
    prefix = csv_name.removesuffix("_distribution.csv")
    acc = "-".join(str(int(x)) if float(x).is_integer() else str(x) for x in api["accrued"])
    assert prefix.startswith(f"{api['agent']}_learner-{api['learner']}_state-{'-'.join(map(str, api['state']))}_t{api['t']}_acc-{acc}_")
    assert prefix.endswith(api["utility_spec"].replace(":", "_"))
    assert second == f"{prefix}_figure2.png"

    names = {
        "composite-svg": download(page, lambda: page.click("#composite-svg"))[0],
        "env": download(page, lambda: page.click('#env-export button[data-export="svg"]'))[0],
        "marginals": download(page, lambda: page.click('.plot-buttons[data-for="marginals-plot"] button[data-export="png"]'))[0],
        "heatmap": download(page, lambda: page.locator('#heatmaps .heatmap-card button[data-export="png"]').first.click())[0],
    }
    assert names["composite-svg"] == f"{prefix}_figure2.svg"
    assert names["env"] == f"{prefix}_environment.svg"
    assert names["marginals"] == f"{prefix}_marginals.png"
    assert names["heatmap"].startswith(f"{prefix}_heatmap-{api['action_names'][0]}-")
    assert len(set(names.values())) == len(names)
    assert_no_console_errors(page)


def test_the_environment_svg_says_what_it_shows(page, live_server):
    """The saved environment view has a title (agent, state, t, utility) and a legend (paths, policy marks,
    treasures) inside the file."""
    open_dashboard(page, live_server)
    turn_policy_map_on(page)
    api = api_distribution(live_server, shown_view(page))
    name, path = download(page, lambda: page.click('#env-export button[data-export="svg"]'))
    assert name.endswith("_environment-policy.svg")
    svg = path.read_text()
    root = ET.fromstring(svg)
    assert "class=" not in svg
    text = " ".join(t.strip() for t in root.itertext() if t.strip())
    assert api["agent"] in text and f"t = {api['t']}" in text and api["utility_spec"] in text
    for label in ("greedy rollout", "oracle optimum", "policy: greedy action", "treasure"):
        assert label in text, f"no {label!r} in the exported SVG's text"
    width, height = float(root.get("width")), float(root.get("height"))
    view = [float(x) for x in root.get("viewBox").split()]
    assert width > 0 and height > 0 and view[2] / view[3] == pytest.approx(width / height, rel=0.02)
    assert_no_console_errors(page)


# ----------------------------------------------------------------------------- the sweep map's colours


def colour_at(colorscale, t: float) -> tuple[float, float, float]:
    """The colour plotly gives position t in [0, 1] of a colorscale ([[pos, "#rrggbb" | "rgb(...)"], ...])."""
    def rgb(c: str) -> tuple[float, float, float]:
        c = c.strip()
        if c.startswith("#"):
            return tuple(int(c[k:k + 2], 16) for k in (1, 3, 5))
        return tuple(float(x) for x in c[c.index("(") + 1:c.index(")")].split(",")[:3])
    for (p0, c0), (p1, c1) in itertools.pairwise(colorscale):
        if p0 <= t <= p1 and p1 > p0:
            f = (t - p0) / (p1 - p0)
            return tuple(a + f * (b - a) for a, b in zip(rgb(c0), rgb(c1)))
    return rgb(colorscale[-1][1])


def test_the_sweep_maps_outcomes_get_distinct_colours_with_a_legend(page, live_server):
    """Over (deadline, debt) from the start the returns on the treasure range over 0..23.7; every distinct
    return (20.3, 22.4 and 23.7 included) gets a colour clearly apart from every other one, and a legend
    entry."""
    open_dashboard(page, live_server)
    page.select_option("#sweep-param", "deadline")
    page.select_option("#sweep-param2", "debt")
    for field, value in (("#sweep-from", "8"), ("#sweep-to", "24"), ("#sweep-n", "9"),
                         ("#sweep-from2", "5"), ("#sweep-to2", "23"), ("#sweep-n2", "4")):
        page.fill(field, value)
    page.click("#sweep-run")
    wait_sweep(page, 36)
    traces = page.evaluate("""() => document.getElementById('sweep-plot')._fullData.map((d) => ({
        name: d.name, type: d.type, z: d.z, zmin: d.zmin, zmax: d.zmax, colorscale: d.colorscale,
        legend: d.showlegend, colour: d.marker?.color ?? null}))""")
    heats = [t for t in traces if t["type"] == "heatmap"]
    values = sorted({z for t in heats for row in t["z"] for z in row})
    assert len(values) >= 3, f"too few outcomes on this map to compare colours: {values}"
    heat = heats[0]
    colours = [colour_at(heat["colorscale"], (v - heat["zmin"]) / (heat["zmax"] - heat["zmin"])) for v in values]
    closest = min(math.dist(a, b) for a, b in itertools.combinations(colours, 2))
    assert closest >= 60, f"two outcomes' colours are only {closest:.0f} apart (RGB): {dict(zip(values, colours))}"
    # a legend entry per outcome, in the outcome's colour
    legend = {t["name"]: t["colour"] for t in traces if t["type"] == "scatter" and t["legend"] and t["colour"]}
    for v, c in zip(values, colours):
        entry = next((n for n in legend if n.endswith(f" {float(f'{v:.4g}'):g}")), None)
        assert entry is not None, f"no legend entry for {v:.4g}: {sorted(legend)}"
        assert math.dist(colour_at([[0, legend[entry]], [1, legend[entry]]], 0), c) < 1
    assert_no_console_errors(page)
