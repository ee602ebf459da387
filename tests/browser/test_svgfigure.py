"""The heatmap cards' own SVG renderer (static/js/views/svgfigure.js): a plotly-format figure drawn as
vector cells, lines, markers, axes, colour bar, title and legend; its tooltip; and the cards drawn with
plotly.js absent (they do not wait for it)."""
from __future__ import annotations

import urllib.parse

import pytest

from tests.browser.test_dashboard import api_distribution, assert_no_console_errors, open_dashboard, shown_view

pytestmark = pytest.mark.timeout(600)

DST_VIEW = "state=0,0&utility=" + urllib.parse.quote("dst-debt:debt=20,deadline=17", safe="")

WORKED_EXAMPLE_JS = """async () => {
    const f = await import('/static/js/views/svgfigure.js');
    const c = await import('/static/js/plots/common.js');
    const div = document.createElement('div');
    div.style.width = '420px';
    div.id = 'worked-example';
    document.body.append(div);
    const z = [[0, 0.5, null], [1, 0.25, 0]];
    const figure = {
        data: [
            { type: 'heatmap', x: [0, 1, 2], y: [10, 20], z, colorscale: c.MASS_SCALE, zmin: 0, zmax: 1,
              colorbar: { title: { text: 'P' } }, hovertemplate: 'x = %{x}<br>P = %{z:.4f}<extra>up</extra>' },
            { type: 'scatter', mode: 'lines', name: 'level A', legendgroup: 'level A', showlegend: true,
              x: [0.5, 0.5, null, 1.5, 2.5], y: [5, 15, null, 15, 15], line: { width: 1.5, color: '#57106e' } },
            { type: 'scatter', mode: 'markers', x: [1], y: [20], marker: { symbol: 'x', size: 10, color: '#111827' },
              showlegend: false },
        ],
        layout: { title: { text: 'up ★ greedy<br><sup>a subtitle</sup>' }, height: 360,
                  xaxis: { title: { text: 'return on time' }, range: [-0.5, 2.5] },
                  yaxis: { title: { text: 'return on treasure' }, range: [5, 25] }, showlegend: true,
                  legend: { entrywidth: 0.32, entrywidthmode: 'fraction' } },
    };
    await f.drawSvgFigure(div, figure);
    const cells = [...div.querySelectorAll('svg .heatmap rect.cell')].map((r) => ({
        x: +r.getAttribute('x'), y: +r.getAttribute('y'), w: +r.getAttribute('width'), h: +r.getAttribute('height'),
        fill: r.getAttribute('fill') }));
    const hex = (s) => [1, 3, 5].map((k) => parseInt(s.slice(k, k + 2), 16));
    const expected = [0.5, 1, 0.25].map((v) => hex(c.colourAt(c.MASS_SCALE, v)));
    const lineBefore = div.querySelectorAll('svg path.trace.line').length;
    const lineD = div.querySelector('svg path.trace.line').getAttribute('d');
    const legend = div.querySelector('svg .legend .traces');
    const legendText = legend.textContent;
    legend.dispatchEvent(new MouseEvent('click', { bubbles: true }));
    const afterClick = { lines: div.querySelectorAll('svg path.trace.line').length, visible: div.data[1].visible,
                         stillInLegend: div.querySelectorAll('svg .legend .traces').length };
    div.querySelector('svg .legend .traces').dispatchEvent(new MouseEvent('click', { bubbles: true }));
    const again = div.querySelectorAll('svg path.trace.line').length;
    return {
        cells, fills: cells.map((cell) => hex(cell.fill)), expected, lineBefore, lineD, legendText, afterClick, again,
        title: [...div.querySelectorAll('svg .title text')].map((t) => t.textContent),
        xtitle: div.querySelector('svg .xtitle').textContent, ytitle: div.querySelector('svg .ytitle').textContent,
        colorbar: div.querySelector('svg .colorbar-title').textContent, markers: div.querySelectorAll('svg .markers path').length,
        images: div.querySelectorAll('image').length, keepsFigure: div.data === figure.data || div.data.length === 3,
        ticks: f.niceTicks(0, 1, 5),
        template: f.fillTemplate('x = %{x}<br>P = %{z:.4f}<br>u = %{customdata[1]:.4g}<extra>up</extra>',
                                 { x: 2, z: 0.123456, customdata: [0, -1.23456] }),
    };
}"""


def test_a_worked_example_is_drawn_as_vector_cells_lines_markers_and_a_legend(page, live_server):
    page.goto(f"{live_server.url}/static/index.html")
    out = page.evaluate(WORKED_EXAMPLE_JS)
    # three cells with a value above the white of zero (0 and null are not drawn), in z's row order
    assert len(out["cells"]) == 3
    for got, want in zip(out["fills"], out["expected"]):
        assert max(abs(g - w) for g, w in zip(got, want)) <= 2, (got, want)
    cell_05, cell_1, cell_025 = out["cells"]
    # equal cells a third of the plot's width each; row 1 (y = 20) above row 0 (y = 10); x = 1 right of x = 0
    assert cell_05["w"] == pytest.approx(cell_1["w"], abs=0.02) == pytest.approx(cell_025["w"], abs=0.02)
    assert cell_1["y"] < cell_05["y"] and cell_025["x"] == pytest.approx(cell_05["x"], abs=0.02)
    assert cell_05["x"] == pytest.approx(cell_1["x"] + cell_1["w"], abs=0.02)
    # the line's null break starts a new sub-path; the legend entry toggles it
    assert out["lineBefore"] == 1 and out["lineD"].count("M") == 2
    assert out["legendText"] == "level A"
    assert out["afterClick"] == {"lines": 0, "visible": "legendonly", "stillInLegend": 1}
    assert out["again"] == 1
    assert out["title"] == ["up ★ greedy", "a subtitle"]
    assert out["xtitle"] == "return on time" and out["ytitle"] == "return on treasure" and out["colorbar"] == "P"
    assert out["markers"] >= 1 and out["images"] == 0
    assert out["ticks"] == [0, 0.2, 0.4, 0.6, 0.8, 1]
    assert out["template"] == ["x = 2", "P = 0.1235", "u = -1.235", "up"]
    assert_no_console_errors(page)


def test_hovering_a_cell_shows_its_probability_and_utility(page, live_server):
    open_dashboard(page, live_server, f"?agent={live_server.dst_agent}&{DST_VIEW}")
    api = api_distribution(live_server, shown_view(page))
    a = api["greedy_action"]
    joint = api["actions"][a]["joint"]
    # the darkest cell of the greedy action's card: its most probable return
    i, j = max(((i, j) for i, row in enumerate(joint) for j, _ in enumerate(row)), key=lambda c: joint[c[0]][c[1]])
    card = page.locator(f"#heatmap-{a}")
    card.scroll_into_view_if_needed()
    rects = card.locator("svg .heatmap rect.cell")
    boxes = [rects.nth(k).bounding_box() for k in range(rects.count())]
    fills = [rects.nth(k).get_attribute("fill") for k in range(rects.count())]
    darkest = min(range(len(fills)), key=lambda k: sum(int(fills[k][m:m + 2], 16) for m in (1, 3, 5)))
    box = boxes[darkest]
    # inside the cell by its corner: its centre holds the E[Z] mark, whose own tooltip wins there
    page.mouse.move(box["x"] + 1, box["y"] + 1)
    tooltip = card.locator(".svg-tooltip")
    tooltip.wait_for(state="visible")
    lines = tooltip.inner_text().splitlines()
    names = api["objective_names"]
    assert f"P = {joint[i][j]:.4f}" in lines
    value = {line.split(" = ")[0]: line.split(" = ")[1] for line in lines if " = " in line}
    assert float(value[names[0]]) == pytest.approx(api["axes"][0][i], abs=1e-4)  # the rows' objective
    assert float(value[names[1]]) == pytest.approx(api["axes"][1][j], abs=1e-4)  # the columns'
    u = api["utility_map"]["grid"][i][j]
    assert any(line.startswith("u = ") and float(line.split(" = ")[1]) == pytest.approx(u, rel=1e-3, abs=1e-3) for line in lines)
    assert lines[-1] == api["actions"][a]["name"]
    page.mouse.move(0, 0)
    tooltip.wait_for(state="hidden")
    assert_no_console_errors(page)


def test_the_heatmaps_are_drawn_without_plotly_js(browser, live_server):
    """plotly.js refused: the heatmap cards are still drawn (they never wait for it), and the page says the
    other plots cannot be."""
    context = browser.new_context(viewport={"width": 1440, "height": 1000})
    try:
        page = context.new_page()
        page.route("**/vendor/plotly.min.js", lambda route: route.abort())
        page.goto(f"{live_server.url}/?agent={live_server.dst_agent}&{DST_VIEW}")
        page.wait_for_selector("#heatmaps[data-rendered]", state="attached")
        assert page.locator("#heatmaps .heatmap-card svg.svg-figure").count() == 4
        assert page.locator("#heatmaps svg.svg-figure .heatmap rect.cell").count() >= 4
        page.wait_for_function("() => document.getElementById('messages').innerText.includes('plotly.js did not load')")
        assert page.evaluate("() => typeof Plotly") == "undefined"
    finally:
        context.close()
