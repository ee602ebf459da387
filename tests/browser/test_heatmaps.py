"""The heatmap cards and the Figure 2 composite: a colour scale from white, the utility's level sets drawn
as boundaries along the cell edges (no interpolation across the penalty's jump), the log and full-support
toggles, true vector SVG exports, and a card chosen by keyboard.

Each test opens the page as test_dashboard.py does and waits on the page's own ready signals.
"""
from __future__ import annotations

import math
import re
import urllib.parse
from pathlib import Path

import pytest

from tests.browser.test_dashboard import (
    COMPUTE_MS,
    api_distribution,
    assert_no_console_errors,
    open_dashboard,
    rendered,
    shown_view,
    wait_composite,
    wait_rendered,
    wait_update,
)

pytestmark = pytest.mark.timeout(900)

DST_VIEW = "state=0,0&utility=" + urllib.parse.quote("dst-debt:debt=20,deadline=17", safe="")

# every card's figure as plotly holds it: its traces (the level sets carry meta.level) and axis ranges
CARDS_JS = """() => [...document.querySelectorAll('#heatmaps .heatmap-plot')].map((p) => ({
    heat: (({colorscale, zmin, zmax, z, xgap, ygap, colorbar}) => ({colorscale, zmin, zmax, z, xgap, ygap, colorbar}))(p.data[0]),
    levels: p.data.filter((d) => d.meta && d.meta.level).map((d) => ({name: d.name, x: d.x, y: d.y, level: d.meta.level,
                                                                      showlegend: d.showlegend})),
    types: p.data.map((d) => d.type),
    xrange: p.layout.xaxis.range, yrange: p.layout.yaxis.range}))"""


def open_dst(page, server) -> str:
    return open_dashboard(page, server, f"?agent={server.dst_agent}&{DST_VIEW}")


def cards(page) -> list[dict]:
    return page.evaluate(CARDS_JS)


def edges(axis: list[float]) -> list[float]:
    """The cell edges around atoms `axis`: half an atom either side of each."""
    step = axis[1] - axis[0]
    return [axis[0] - step / 2] + [(a + b) / 2 for a, b in zip(axis, axis[1:])] + [axis[-1] + step / 2]


def segments(trace: dict) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """A null-broken line trace's segments, each as ((x0, y0), (x1, y1))."""
    out, run = [], []
    for x, y in zip(trace["x"] + [None], trace["y"] + [None]):
        if x is None:
            assert len(run) in (0, 2), f"a boundary segment is one straight edge: {run}"
            if run:
                out.append((run[0], run[1]))
            run = []
        else:
            run.append((x, y))
    return out


def index_of(edge_values: list[float], v: float) -> int:
    hits = [k for k, e in enumerate(edge_values) if abs(e - v) < 1e-6]
    assert hits, f"{v} is not a cell edge {edge_values}"
    return hits[0]


def check_boundaries_on_cell_edges(api: dict, drawn: list[dict], grids: list) -> None:
    """Every level-set boundary runs along cell edges (x, y at half-atom offsets), axis-aligned, and every
    unit edge of it separates a cell of its level (lo..hi) from one of a higher level."""
    ys, xs = api["axes"]
    xe, ye = edges(xs), edges(ys)
    for card, grid, action in zip(drawn, grids, api["actions"]):
        if not action["legal"] or grid is None:
            assert card["levels"] == []
            continue
        assert card["levels"], f"{action['name']}: no level-set boundary drawn"
        for trace in card["levels"]:
            lo, hi, kind = trace["level"]["lo"], trace["level"]["hi"], trace["level"]["kind"]

            def inside(u, lo=lo, hi=hi, kind=kind, floor=trace["level"]["floor"]):
                if kind == "distinct" or floor:
                    return lo - 1e-9 <= u <= hi + 1e-9
                return lo - 1e-9 <= u < hi - 1e-9

            for (x0, y0), (x1, y1) in segments(trace):
                assert x0 == x1 or y0 == y1, "boundaries run along cell edges, never across a cell"
                if x0 == x1:  # vertical: between columns c - 1 and c, over rows r0..r1 - 1
                    c = index_of(xe, x0)
                    r0, r1 = sorted((index_of(ye, y0), index_of(ye, y1)))
                    pairs = [(grid[r][c - 1], grid[r][c]) for r in range(r0, r1)]
                else:
                    r = index_of(ye, y0)
                    c0, c1 = sorted((index_of(xe, x0), index_of(xe, x1)))
                    pairs = [(grid[r - 1][c], grid[r][c]) for c in range(c0, c1)]
                for u, v in pairs:
                    low, high = sorted((u, v))
                    assert inside(low) and not inside(high) and high > low, (trace["name"], u, v)


def test_colour_scale_maps_zero_to_white_and_draws_no_gridlines(page, live_server):
    """The mass colour scale starts from white at P = 0 (an empty cell is the background), gets darker
    with the probability, is shared by the cards and the composite, and draws no gaps between cells."""
    open_dst(page, live_server)
    api = api_distribution(live_server, shown_view(page))
    peak = max(p for a in api["actions"] if a["legal"] for row in a["joint"] for p in row)

    def luminance(colour: str) -> float:
        r, g, b = (int(colour[k:k + 2], 16) for k in (1, 3, 5))
        return 0.2126 * r + 0.7152 * g + 0.0722 * b

    for card, action in zip(cards(page), api["actions"]):
        heat = card["heat"]
        assert heat["colorscale"][0] == [0, "#ffffff"] and heat["zmin"] == 0
        assert heat["zmax"] == pytest.approx(peak)
        shades = [luminance(c) for _, c in heat["colorscale"]]
        assert shades == sorted(shades, reverse=True), "sequential: darker with more mass"
        assert not heat["xgap"] and not heat["ygap"], "no white gridlines between the cells"
        assert heat["z"] == action["joint"]
    wait_composite(page)
    composite = page.evaluate("() => document.getElementById('composite-plot').layout.coloraxis")
    assert composite["colorscale"][0] == [0, "#ffffff"] and composite["cmin"] == 0
    assert composite["cmax"] == pytest.approx(peak)
    assert_no_console_errors(page)


def test_level_sets_lie_on_cell_edges_and_the_penalty_jump_adds_no_levels(page, live_server):
    """DST's debt utility is known per cell; its level sets' boundaries run along the cell edges, the
    penalty floor (-100 below the debt) is its own level, and no level lies in the jump above it: every
    level in the legend holds cells shown, each level once, in order."""
    open_dst(page, live_server)
    api = api_distribution(live_server, shown_view(page))
    grid = api["utility_map"]["grid"]
    drawn = cards(page)
    assert all("contour" not in card["types"] for card in drawn), "no interpolating contour trace"
    check_boundaries_on_cell_edges(api, drawn, [grid] * len(api["actions"]))

    ys, xs = api["axes"]
    card = drawn[api["greedy_action"]]
    step_y, step_x = ys[1] - ys[0], xs[1] - xs[0]
    r0 = round((card["yrange"][0] + step_y / 2 - ys[0]) / step_y)
    r1 = round((card["yrange"][1] - step_y / 2 - ys[0]) / step_y)
    c0 = round((card["xrange"][0] + step_x / 2 - xs[0]) / step_x)
    c1 = round((card["xrange"][1] - step_x / 2 - xs[0]) / step_x)
    shown = sorted({grid[r][c] for r in range(r0, r1 + 1) for c in range(c0, c1 + 1)})
    assert shown[0] == -100 and shown[1] > -100, "the view holds both sides of the debt"
    levels = [t["level"] for t in card["levels"]]
    names = [t["name"] for t in card["levels"]]
    assert len(set(names)) == len(names) and all(t["showlegend"] for t in card["levels"]), "each level once, in the legend"
    assert levels[0] == {"lo": -100, "hi": -100, "floor": True, "kind": levels[0]["kind"]}
    assert names[0] == "u = -100 (floor)"
    assert all(a["hi"] <= b["lo"] + 1e-9 for a, b in zip(levels, levels[1:])), "levels in order"
    for level in levels[1:]:
        held = [u for u in shown if level["lo"] - 1e-9 <= u < level["hi"] - 1e-9 or (level["kind"] == "distinct" and u == level["lo"])]
        assert held, f"{level}: a level no cell shown holds (interpolated across the jump?)"
    # the floor's edge is the debt line: a horizontal boundary between the -100 row and the first row above
    debt_rows = [r for r in range(len(ys)) if all(u == -100 for u in grid[r])]
    debt_edge = edges(ys)[max(debt_rows) + 1]
    floor_segments = segments(card["levels"][0])
    assert any(y0 == y1 == pytest.approx(debt_edge) for (_, y0), (_, y1) in floor_segments)
    assert_no_console_errors(page)


def test_conditional_expected_utility_is_drawn_as_level_sets_too(page, live_server):
    """With three objectives the map is E[u | cell], per action: its level sets over the cells holding
    mass, on one set of levels for every card, along cell edges."""
    agents = {a["id"] for a in live_server.api("/api/agents")}
    if "fruit-tree-3-product" not in agents:
        pytest.skip("the shipped fruit-tree-3-product agent is not in agents/")
    open_dashboard(page, live_server, "?agent=fruit-tree-3-product")
    api = api_distribution(live_server, shown_view(page))
    assert api["utility_map"]["kind"] == "conditional"
    drawn = cards(page)
    check_boundaries_on_cell_edges(api, drawn, api["utility_map"]["per_action"])
    by_name = {}
    for card in drawn:
        for trace in card["levels"]:
            assert by_name.setdefault(trace["name"], trace["level"]) == trace["level"], "one level, one name in every card"
    assert all("contour" not in card["types"] for card in drawn)
    assert_no_console_errors(page)


def test_log_and_full_support_toggles_change_the_colour_bar_and_the_ranges(page, live_server):
    """'log scale': log10 P with a colour bar ticked in probabilities, an empty cell still empty (white);
    'full support': every atom in view; both in the link and restored from it; the cards say they are
    drawn only once every card shows the toggle's drawing."""
    open_dst(page, live_server)
    api = api_distribution(live_server, shown_view(page))
    ys, xs = api["axes"]
    full_x = [xs[0] - (xs[1] - xs[0]) / 2, xs[-1] + (xs[1] - xs[0]) / 2]
    full_y = [ys[0] - (ys[1] - ys[0]) / 2, ys[-1] + (ys[1] - ys[0]) / 2]
    linear = cards(page)
    zoom_x = linear[0]["xrange"]
    assert full_x[0] - 1e-9 <= zoom_x[0] and zoom_x[1] <= full_x[1] + 1e-9 and zoom_x != pytest.approx(full_x), \
        "the mass is shown where it is, not over the whole support"

    # at the moment the cards say they are drawn, every card is drawn on the log scale
    page.evaluate("""() => {
        const el = document.getElementById('heatmaps');
        window.__heatmapsAtRendered = [];
        new MutationObserver(() => {
            if (el.dataset.pending !== undefined) return;
            window.__heatmapsAtRendered.push([...el.querySelectorAll('.heatmap-plot')].map((p) => p.data[0].colorbar.title.text));
        }).observe(el, {attributes: true, attributeFilter: ['data-rendered']});
    }""")
    before = rendered(page, "#heatmaps")
    page.check("#heatmap-log")
    before = wait_rendered(page, "#heatmaps", before)
    assert page.evaluate("window.__heatmapsAtRendered") == [["P (log)"] * len(api["actions"])]
    logged = cards(page)
    for card, action in zip(logged, api["actions"]):
        heat = card["heat"]
        ticks = [float(t) for t in heat["colorbar"]["ticktext"]]
        assert ticks == pytest.approx([10 ** v for v in heat["colorbar"]["tickvals"]]), "ticks in probabilities"
        assert all(t > 0 and t <= 1 for t in ticks) and len(ticks) >= 3
        floor = 10 ** heat["zmin"]
        for row, zrow in zip(action["joint"], heat["z"]):
            for p, z in zip(row, zrow):
                assert (z is None) if p < floor else z == pytest.approx(math.log10(p))
        assert heat["colorscale"][0][1] != "#ffffff", "white is zero's only"
    wait_composite(page)
    composite = page.evaluate("() => document.getElementById('composite-plot').layout.coloraxis")
    assert composite["cmin"] == logged[0]["heat"]["zmin"] and composite["cmax"] == logged[0]["heat"]["zmax"]
    assert "heatmap=log" in page.url
    # the log view shows down to its floor: its zoom holds every cell coloured
    assert logged[0]["xrange"][0] <= zoom_x[0] + 1e-9

    page.check("#heatmap-full")
    wait_rendered(page, "#heatmaps", before)
    for card in cards(page):
        assert card["xrange"] == pytest.approx(full_x) and card["yrange"] == pytest.approx(full_y)
    assert re.search(r"heatmap=full(%2C|,)log", page.url)
    page.reload()
    wait_update(page, None)
    assert page.is_checked("#heatmap-full") and page.is_checked("#heatmap-log")
    assert all(card["xrange"] == pytest.approx(full_x) and card["heat"]["colorbar"]["title"]["text"] == "P (log)" for card in cards(page))
    wait_composite(page)
    composite_range = page.evaluate("() => document.getElementById('composite-plot').layout.xaxis.range")
    assert composite_range == pytest.approx(full_x)

    before = rendered(page, "#heatmaps")
    page.uncheck("#heatmap-full")
    before = wait_rendered(page, "#heatmaps", before)
    page.uncheck("#heatmap-log")
    wait_rendered(page, "#heatmaps", before)
    back = cards(page)
    assert back[0]["xrange"] == pytest.approx(zoom_x) and back[0]["heat"]["colorscale"][0] == [0, "#ffffff"]
    assert "heatmap=" not in page.url
    assert_no_console_errors(page)


def test_svg_exports_of_a_card_and_of_figure_2_hold_no_raster_image(page, live_server):
    """An SVG export is vector throughout: the heatmap cells are filled shapes, not plotly's <image>."""
    open_dst(page, live_server)
    n_actions = len(api_distribution(live_server, shown_view(page))["actions"])
    card = page.locator("#heatmaps .heatmap-card").first
    with page.expect_download() as download:
        card.locator('button[data-export="svg"]').click()
    svg = Path(download.value.path()).read_text()
    assert "<svg" in svg and "<image" not in svg
    assert len(re.findall(r'<rect [^>]*fill="#(?!ffffff)[0-9a-f]{6}"', svg)) >= 1, "the cells as filled vector shapes"
    assert "return on" in svg and "u = -100 (floor)" in svg, "axis titles and the level sets' legend"

    with page.expect_download() as download:
        page.click("#composite-svg")
    composite = Path(download.value.path()).read_text()
    assert "<svg" in composite and "<image" not in composite
    assert len(re.findall(r'class="js-fill"', composite)) >= n_actions, "every action's cells"
    # the page itself still draws heatmaps (the vector cells are for the file only)
    assert page.locator("#composite-plot .heatmaplayer image").count() == n_actions
    assert_no_console_errors(page)


def test_a_card_is_focusable_and_enter_or_space_chooses_its_action(page, live_server):
    """Each card is a button for the keyboard: focusable, named by its action and E[u], a visible focus
    ring, Enter or Space chooses its action (as a click does)."""
    open_dst(page, live_server)
    api = api_distribution(live_server, shown_view(page))
    cards_ = page.locator("#heatmaps .heatmap-card")
    for a, action in enumerate(api["actions"]):
        card = cards_.nth(a)
        assert card.get_attribute("tabindex") == "0" and card.get_attribute("role") == "button"
        label = card.get_attribute("aria-label")
        assert action["name"] in label and "E[u] = " in label
        assert float(label.split("E[u] = ")[1].split(",")[0]) == pytest.approx(action["expected_utility"], rel=1e-3, abs=1e-3)

    target = 2 if len(api["actions"]) > 2 else 1
    # reach the card by the keyboard: Tab from the last control of the card before it
    cards_.nth(target - 1).locator('button[data-export="svg"]').focus()
    page.keyboard.press("Tab")
    assert page.evaluate("() => document.activeElement.dataset.action") == str(target)
    ring = page.evaluate("""() => { const s = getComputedStyle(document.activeElement);
        return {style: s.outlineStyle, width: parseFloat(s.outlineWidth), visible: document.activeElement.matches(':focus-visible')}; }""")
    assert ring["visible"] and ring["style"] == "solid" and ring["width"] >= 2, ring
    page.keyboard.press("Enter")
    page.wait_for_selector(f'#actions-table tbody tr[data-action="{target}"].chosen', timeout=COMPUTE_MS)
    assert "chosen" in cards_.nth(target).get_attribute("class")
    assert shown_view(page)["action"] == str(target)

    cards_.nth(0).focus()
    page.keyboard.press(" ")
    page.wait_for_selector('#actions-table tbody tr[data-action="0"].chosen', timeout=COMPUTE_MS)
    assert cards_.nth(0).get_attribute("aria-pressed") == "true" and cards_.nth(target).get_attribute("aria-pressed") == "false"
    assert_no_console_errors(page)


def test_level_set_builders_on_a_worked_example(page, live_server):
    """plots/heatmaps.js is pure: the level sets of a 3 x 4 utility with a penalty floor, worked by hand."""
    page.goto(f"{live_server.url}/static/index.html")
    out = page.evaluate("""async () => {
        const p = await import('/static/js/plots/index.js');
        const grid = [[-100, -100, -100, -100], [-100, 0, 1, 1], [0, 1, 2, 2]];
        const joint = [[0, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 0.5, 0]];
        const dist = {
            pair: [0, 1], objective_names: ['treasure', 'time'], action_names: ['up'], axes: [[0, 10, 20], [0, 1, 2, 3]],
            greedy_action: 0, utility_map: {kind: 'exact', grid, per_action: null},
            actions: [{action: 0, name: 'up', legal: true, expected_return: [15, 1.5], expected_utility: 0.5, joint}],
        };
        const levels = p.utilityLevels(grid.flat());
        const traces = p.levelSetTraces(dist, 0, {box: [[0, 2], [0, 3]]});
        const nice = p.utilityLevels([...Array(30).fill(-100), ...Array.from({length: 40}, (_, k) => -5 + k * 0.25)]);
        // DST's penalty over the full support: -100, then -65 .. 3.7 in steps of 0.1
        const dst = p.utilityLevels([-100, ...Array.from({length: 688}, (_, k) => Math.round(-650 + k) / 10)]);
        const scale = p.massScale(dist.actions, {log: true});
        return {
            levels: levels.bins.map((b) => b.label), kind: levels.kind,
            traces: traces.map((t) => ({name: t.name, x: t.x, y: t.y})),
            nice: nice.bins.map((b) => b.label), niceIndex: [-100, -5, -4, 4.75].map((u) => p.levelIndex(nice, u)),
            dstFloor: dst.bins[0].label, dstBins: dst.bins.length,
            flat: p.utilityLevels([3, 3, 3]),
            log: {cmin: scale.cmin, cmax: scale.cmax, ticks: scale.colorbar.ticktext, z: p.massValues(joint, scale)[1]},
            white: p.colourAt(p.MASS_SCALE, 0), edges: p.cellEdges([0, 10, 20]),
            vector: p.vectorHeatmap({z: [[0, 1], [null, 0.5]], x: [0, 1], y: [0, 10]},
                                    {colorscale: p.MASS_SCALE, cmin: 0, cmax: 1, showscale: true, colorbar: {}}, {bins: 4})
                .map((t) => ({mode: t.mode, fill: t.fill || null, colour: t.fillcolor || null, x: t.x})),
        };
    }""")
    assert out["kind"] == "distinct" and out["levels"] == ["u = -100 (floor)", "u = 0", "u = 1", "u = 2"]

    def segs(trace):
        return sorted(segments(trace))

    drawn = {t["name"]: segs(t) for t in out["traces"]}
    assert drawn == {
        # the debt line: the floor's upper edge, along the cells' edges (x at half atoms, y at 5 and 15)
        "u = -100 (floor)": sorted([((0.5, 5), (0.5, 15)), ((0.5, 5), (3.5, 5)), ((-0.5, 15), (0.5, 15))]),
        "u = 0": sorted([((0.5, 15), (0.5, 25)), ((1.5, 5), (1.5, 15)), ((0.5, 15), (1.5, 15))]),
        "u = 1": sorted([((1.5, 15), (1.5, 25)), ((1.5, 15), (3.5, 15))]),
    }, "the top level has no upper edge"
    # many values: 1-2-5 bins over the values above the floor; nothing between the floor and them
    assert out["nice"] == ["u = -100 (floor)", "-6 ≤ u < -4", "-4 ≤ u < -2", "-2 ≤ u < 0", "0 ≤ u < 2", "2 ≤ u < 4", "4 ≤ u < 6"]
    assert out["niceIndex"] == [0, 1, 2, 6]
    assert out["dstFloor"] == "u = -100 (floor)" and out["dstBins"] == 6
    assert out["flat"] is None
    assert out["log"]["ticks"] == ["0.0001", "0.001", "0.01", "0.1"] and out["log"]["z"] == [None, pytest.approx(-0.30103), None, None]
    assert out["white"] == "#ffffff" and out["edges"] == [-5, 5, 15, 25]
    # vector cells: the empty (white) cell and the missing one are not drawn; one filled trace a colour, then the colour bar
    fills = [t for t in out["vector"] if t["fill"] == "toself"]
    assert len(fills) == 2 and all(t["colour"] != "#ffffff" for t in fills)
    assert sorted(len([x for x in t["x"] if x is None]) for t in fills) == [1, 1]
    assert out["vector"][-1]["mode"] == "markers"
